"""The atlas grid: operating points over two of Pw, Qw, P, Vt, the other two held.

A grid has ``n_x`` values of one condition (the x axis) and ``n_y`` of another
(the y axis); every cell is the base conditions with those two replaced. The
default range of an axis is its feasible interval at the base conditions
(:func:`owpp_model.feasible_set` over the dashboard's slider range,
:data:`SEARCH_RANGES`), so the grid spans the range the dashboard can reach
from the base point; cells whose combination of the two values has no steady
state are kept, with NaN results and the limit that was hit
(:func:`limit_name`). Cells are numbered row-major: ``cell = ix * n_y + iy``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..analysis.feasibility import feasible_set
from ..analysis.sweep import _solve_points
from ..model.options import ModelOptions
from ..model.params import OperatingConditions, SystemParams

__all__ = ["ATLAS_AXES", "LIMITS", "SEARCH_RANGES", "AtlasError", "AtlasGrid", "CellStates",
           "atlas_grid", "axis_range", "limit_name", "solve_cells"]

ATLAS_AXES: tuple[str, ...] = ("Pw", "Qw", "P", "Vt")
"""Operating conditions an atlas axis can step."""

SEARCH_RANGES: dict[str, tuple[float, float]] = {
    "Pw": (0.0, 1.6), "Qw": (-0.6, 0.8), "P": (0.0, 1.5), "Vt": (0.9, 1.1)}
"""Where the default range of each axis is searched, pu (the dashboard's slider ranges)."""

LIMITS: dict[str, str] = {
    "Pw_negative": "wind power Pw",
    "Vt_range": "terminal voltage Vt",
    "transformer_transfer": "transformer Xt",
    "line_transfer": "line X3",
    "Eq_positive": "E'q",
    "M2_range": "inverter modulation index",
    "M1_range": "rectifier modulation index",
    "unity_pf": "unity power factor",
    "defective": "defective",
    "residual": "internal check",
}
"""Short limit name -> the phrase of the solver's message that identifies it (first match wins);
a message matching none is named ``"other"``."""


class AtlasError(ValueError):
    """An atlas grid or study that cannot be built (the message names the argument and its range)."""


def limit_name(message: str) -> str:
    """The short name of the limit an infeasibility message reports (:data:`LIMITS`), ``""`` for ``""``."""
    if not message:
        return ""
    for name, phrase in LIMITS.items():
        if phrase.lower() in message.lower():
            return name
    return "other"


@dataclass(frozen=True)
class AtlasGrid:
    """Operating conditions over two axes.

    Attributes
    ----------
    x_name, y_name : str
        The two conditions stepped (of :data:`ATLAS_AXES`, different).
    x : ndarray, shape (n_x,)
    y : ndarray, shape (n_y,)
        Their values, pu, increasing.
    base : OperatingConditions
        The values of the two conditions held fixed.
    """

    x_name: str
    x: np.ndarray
    y_name: str
    y: np.ndarray
    base: OperatingConditions

    @property
    def shape(self) -> tuple[int, int]:
        """(n_x, n_y)."""
        return int(self.x.size), int(self.y.size)

    @property
    def size(self) -> int:
        """Number of cells."""
        return self.shape[0] * self.shape[1]

    def conditions(self, cells: np.ndarray | None = None) -> list[OperatingConditions]:
        """The conditions of the given flat cell indices (default all), in that order."""
        cells = np.arange(self.size) if cells is None else np.asarray(cells)
        ix, iy = np.divmod(cells, self.shape[1])
        return [dataclasses.replace(self.base, **{self.x_name: float(self.x[i]),
                                                  self.y_name: float(self.y[j])})
                for i, j in zip(ix, iy, strict=True)]

    def cell_of(self, cond: OperatingConditions) -> int | None:
        """Flat index of the cell whose conditions equal ``cond`` (to 1e-12 pu), else None."""
        for name in ATLAS_AXES:
            if name not in (self.x_name, self.y_name) and getattr(cond, name) != getattr(self.base, name):
                return None
        ix = np.flatnonzero(np.abs(self.x - getattr(cond, self.x_name)) <= 1e-12)
        iy = np.flatnonzero(np.abs(self.y - getattr(cond, self.y_name)) <= 1e-12)
        return int(ix[0] * self.shape[1] + iy[0]) if ix.size and iy.size else None


@dataclass(frozen=True)
class CellStates:
    """Steady states of a batch of cells (``N`` cells).

    Attributes
    ----------
    x0 : ndarray, shape (N, 5)
    u0 : ndarray, shape (N, 9)
        States and inputs (NaN rows where infeasible).
    ok : ndarray of bool, shape (N,)
    errors : tuple of str
        The solver's message, ``""`` where feasible.
    limits : tuple of str
        :func:`limit_name` of each message.
    """

    x0: np.ndarray
    u0: np.ndarray
    ok: np.ndarray
    errors: tuple[str, ...]
    limits: tuple[str, ...]


def solve_cells(params: SystemParams, options: ModelOptions, conds: list[OperatingConditions]
                ) -> CellStates:
    """Operating points of the cells (the sweep's solver loop; infeasible cells kept)."""
    x0, u0, ok, errors = _solve_points(params, conds, options)
    return CellStates(x0, u0, ok, tuple(errors), tuple(limit_name(e) for e in errors))


def axis_range(params: SystemParams, base: OperatingConditions, options: ModelOptions | None,
               name: str, search: tuple[float, float] | None = None) -> tuple[float, float]:
    """The default range of an axis: its feasible interval at ``base`` (edges to 1e-3 pu).

    Raises
    ------
    AtlasError
        When ``base`` itself is infeasible along ``name``.
    """
    lo, hi = search or SEARCH_RANGES[name]
    fs = feasible_set(params, base, options, name, lo, hi)
    if fs.interval is None:
        raise AtlasError(f"the base point is infeasible, so {name} has no feasible range around it "
                         f"in [{lo:g}, {hi:g}] pu; choose other base conditions or give the range")
    return fs.interval


def _check_axis(name: str, label: str, n: int, rng: tuple[float, float] | None) -> None:
    if name not in ATLAS_AXES:
        raise AtlasError(f"{label} must be one of {', '.join(ATLAS_AXES)}, got {name!r}")
    if not (isinstance(n, (int, np.integer)) and 2 <= n <= 1000):
        raise AtlasError(f"the number of {label} values must be an integer in [2, 1000], got {n!r}")
    if rng is not None and not (len(rng) == 2 and all(math.isfinite(v) for v in rng) and rng[0] < rng[1]):
        raise AtlasError(f"the {label} range ({name}) must be two finite numbers lo < hi, got {rng!r}")


def atlas_grid(params: SystemParams, base: OperatingConditions, options: ModelOptions | None = None,
               *, x: str = "Pw", y: str = "P", n_x: int = 40, n_y: int = 40,
               x_range: tuple[float, float] | None = None,
               y_range: tuple[float, float] | None = None) -> AtlasGrid:
    """An ``n_x`` × ``n_y`` grid over two operating conditions.

    Parameters
    ----------
    params : SystemParams
    base : OperatingConditions
        The two conditions not stepped are held at their values here.
    options : ModelOptions, optional
    x, y : {"Pw", "Qw", "P", "Vt"}
        The axes (different).
    n_x, n_y : int
        Values per axis, 2 to 1000.
    x_range, y_range : (float, float), optional
        (lo, hi) in pu; default :func:`axis_range` (the feasible interval at ``base``).

    Returns
    -------
    AtlasGrid

    Raises
    ------
    AtlasError
        For an unknown or repeated axis, a count or range out of bounds, or a
        base point without a feasible range.
    """
    _check_axis(x, "x axis", n_x, x_range)
    _check_axis(y, "y axis", n_y, y_range)
    if x == y:
        raise AtlasError(f"the x and y axes must differ, both are {x!r}")
    xr = x_range or axis_range(params, base, options, x)
    yr = y_range or axis_range(params, base, options, y)
    return AtlasGrid(x, np.linspace(*xr, int(n_x)), y, np.linspace(*yr, int(n_y)), base)
