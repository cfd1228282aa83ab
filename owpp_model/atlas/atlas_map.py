"""The small-signal atlas in one call, in memory: what a live view (the dashboard's) asks for.

:func:`small_signal_atlas` builds the grid, solves every cell, designs the
fixed controllers (unless given) and computes the batched map, returning the
results as arrays on the grid, ``(controller, n_x, n_y)``. A study
(:mod:`owpp_model.study`) computes the same per chunk and writes a file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..analysis.eigen import damping_ratio
from ..model.options import ModelOptions
from ..model.params import OperatingConditions, SystemParams
from .grid import AtlasGrid, atlas_grid, solve_cells
from .small_signal import SMALL_SIGNAL_CONTROLLERS, AtlasDesign, design_controllers, small_signal_map

__all__ = ["AtlasMap", "small_signal_atlas"]


@dataclass(frozen=True)
class AtlasMap:
    """A small-signal atlas on its grid (``n_c`` controllers, ``n_x`` × ``n_y`` cells).

    Attributes
    ----------
    grid : AtlasGrid
    design : AtlasDesign
    controllers : tuple of str
    feasible : ndarray of bool, shape (n_x, n_y)
    limit : ndarray of str, shape (n_x, n_y)
        Short limit name of each infeasible cell (``""`` where feasible).
    zeta_min : ndarray, shape (n_c, n_x, n_y)
        Smallest closed-loop damping ratio; NaN where infeasible.
    em : ndarray, complex, shape (n_c, n_x, n_y)
        Closed-loop EM eigenvalue, 1/s.
    redesign_reached : ndarray of bool, shape (n_x, n_y)
        The per-cell lead-lag re-design reached its target.
    """

    grid: AtlasGrid
    design: AtlasDesign
    controllers: tuple[str, ...]
    feasible: np.ndarray
    limit: np.ndarray
    zeta_min: np.ndarray
    em: np.ndarray
    redesign_reached: np.ndarray

    @property
    def em_damping(self) -> np.ndarray:
        """ζ of the closed-loop EM eigenvalue, shape (n_c, n_x, n_y)."""
        return damping_ratio(self.em)

    def difference(self, a: str, b: str) -> np.ndarray:
        """ζ_min of controller ``a`` minus that of ``b``, shape (n_x, n_y) (e.g. adaptive minus fixed)."""
        i, j = self.controllers.index(a), self.controllers.index(b)
        return self.zeta_min[i] - self.zeta_min[j]


def small_signal_atlas(params: SystemParams, base: OperatingConditions,
                       options: ModelOptions | None = None, *, x: str = "Pw", y: str = "P",
                       n_x: int = 40, n_y: int = 40, x_range: tuple[float, float] | None = None,
                       y_range: tuple[float, float] | None = None, design: AtlasDesign | None = None,
                       controllers: tuple[str, ...] = SMALL_SIGNAL_CONTROLLERS, zeta: float = 0.15
                       ) -> AtlasMap:
    """ζ_min and the EM eigenvalue of each controller over a grid around ``base``.

    Parameters
    ----------
    params, base, options
        The system, the base point (the conditions not stepped), the options.
    x, y, n_x, n_y, x_range, y_range
        The grid, as :func:`owpp_model.atlas.atlas_grid`.
    design : AtlasDesign, optional
        Controllers designed earlier (kept while the base point moves); default:
        designed at ``base`` with target ``zeta``.
    controllers : tuple of str
        Of :data:`~owpp_model.atlas.small_signal.KNOWN_CONTROLLERS`; with ``neural_frozen``
        the design made here includes the frozen neural controller (a given
        ``design`` must have it).

    Returns
    -------
    AtlasMap

    Raises
    ------
    AtlasError
        A bad grid, an unknown controller, or a base point where no design exists.
    """
    o = options or ModelOptions()
    grid = atlas_grid(params, base, o, x=x, y=y, n_x=n_x, n_y=n_y, x_range=x_range, y_range=y_range)
    design = design or design_controllers(params, base, o, zeta=zeta,
                                          neural="neural_frozen" in controllers)
    states = solve_cells(params, o, grid.conditions())
    m = small_signal_map(params, o, states, design, controllers)
    shape = grid.shape
    return AtlasMap(grid, design, m.controllers, states.ok.reshape(shape),
                    np.array(states.limits, dtype=str).reshape(shape),
                    m.zeta_min.reshape((-1,) + shape), m.em.reshape((-1,) + shape),
                    m.redesign.reached.reshape(shape))
