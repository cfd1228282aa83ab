"""Where an operating point exists: the feasible range of one condition, the others held.

For one of the operating conditions (``Pw``, ``Qw``, ``P`` or ``Vt``) and a
search range ``[lo, hi]``, :func:`feasible_set` finds the values for which
:func:`owpp_model.solve_operating_point` finds a steady state while the other
three conditions, the parameters and the options stay as given. It solves a
grid of ``n`` points at once with the sweep's solver loop (warm-started from
the previous feasible point, infeasible points kept with the solver's
message), then refines every edge between a feasible and an infeasible grid
point by bisection until the two are at most ``tol`` apart. The edge reported
is the feasible side, so a value at the edge is feasible and a value ``tol``
beyond it is not.

The feasible set need not be one interval: every run of feasible grid points
is a piece of :attr:`FeasibleSet.pieces`, and :attr:`FeasibleSet.interval`
is the piece that holds the current value. A piece narrower than the grid
spacing ``(hi - lo) / (n - 1)`` that falls between two infeasible grid points
can be missed; the grid spacing is the resolution of that search, ``tol``
the accuracy of the edges found.

"Feasible" means that the steady state exists (every limit of
:func:`~owpp_model.solve_operating_point`: line and transformer transfer,
positive E'q, modulation indices, KA > 0); whether the EM mode is then stable
is a separate question.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..model.equilibrium import InfeasibleOperatingPointError, solve_operating_point
from ..model.options import ModelOptions
from ..model.params import OperatingConditions, SystemParams
from .sweep import _solve_points

__all__ = ["FEASIBLE_NAMES", "FeasibleSet", "SearchStopped", "feasible_set", "feasible_interval",
           "feasible_box", "feasible_pieces"]

FEASIBLE_NAMES: tuple[str, ...] = ("Pw", "Qw", "P", "Vt")
"""The operating conditions whose feasible range can be searched."""

Predicate = Callable[[np.ndarray], tuple[np.ndarray, list[str]]]
"""``check(values) -> (feasible, reasons)`` for an increasing array of values."""
Stop = Callable[[], bool] | None
"""``stop() -> True`` asks a running search to give up (e.g. ``threading.Event.is_set``)."""


class SearchStopped(Exception):
    """Raised by a search whose ``stop()`` returned True (nothing is returned)."""


@dataclass(frozen=True)
class FeasibleSet:
    """The feasible values of one operating condition, the others held fixed.

    Attributes
    ----------
    name : {"Pw", "Qw", "P", "Vt"}
        The condition searched.
    lo, hi : float
        The search range, pu.
    current : float
        The condition's value in the given operating conditions, pu.
    pieces : tuple of (float, float)
        Every feasible piece found, increasing; each edge is feasible and lies
        within ``tol`` of an infeasible value (or is ``lo``/``hi``).
    interval : (float, float) or None
        The piece holding ``current``; None when ``current`` is infeasible.
    reasons : (str, str)
        Why ``interval`` ends below and above: the solver's message just
        beyond each edge, ``""`` where the edge is the end of the range (and
        both ``""`` when ``interval`` is None).
    tol : float
        Accuracy of the edges, pu.
    spacing : float
        Grid spacing of the search, pu: narrower pieces can be missed.
    """

    name: str
    lo: float
    hi: float
    current: float
    pieces: tuple[tuple[float, float], ...]
    interval: tuple[float, float] | None
    reasons: tuple[str, str]
    tol: float
    spacing: float

    @property
    def several(self) -> bool:
        """True when the feasible set has more than one piece in ``[lo, hi]``."""
        return len(self.pieces) > 1


def _bisect(check: Predicate, good: float, bad: float, reason: str, tol: float,
            stop: Stop = None) -> tuple[float, float, str]:
    """Narrow a feasible/infeasible pair to ``|good - bad| <= tol``.

    ``reason`` is the message of ``bad``.

    Returns
    -------
    good, bad : float
        The last feasible and infeasible values.
    reason : str
        The message of ``bad``.
    """
    while abs(bad - good) > tol:
        if stop is not None and stop():
            raise SearchStopped
        mid = 0.5 * (good + bad)
        ok, why = check(np.array([mid]))
        if ok[0]:
            good = mid
        else:
            bad, reason = mid, why[0]
    return good, bad, reason


def _runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges ``(i, j)`` (inclusive) of consecutive True entries."""
    runs: list[tuple[int, int]] = []
    start = None
    for k, v in enumerate(ok):
        if v and start is None:
            start = k
        if not v and start is not None:
            runs.append((start, k - 1))
            start = None
    if start is not None:
        runs.append((start, len(ok) - 1))
    return runs


def feasible_pieces(check: Predicate, lo: float, hi: float, current: float, *, n: int = 17,
                    tol: float = 1e-3, stop: Stop = None
                    ) -> tuple[list[tuple[float, float]], list[tuple[str, str]]]:
    """The feasible pieces of ``[lo, hi]`` under any feasibility predicate.

    The search behind :func:`feasible_set`, separated from the model so that
    it can be checked on a known set.

    Parameters
    ----------
    check : callable
        ``check(values) -> (feasible, reasons)``; ``values`` increasing, shape
        (k,); ``feasible`` bool (k,); ``reasons`` k strings (why infeasible).
    lo, hi : float
        The search range, ``lo < hi``.
    current : float
        Added to the grid when inside ``[lo, hi]``.
    n : int
        Grid points, at least 2.
    tol : float
        Accuracy of the edges, > 0.
    stop : callable, optional
        Polled between solves; when it returns True the search raises
        :class:`SearchStopped`.

    Returns
    -------
    pieces : list of (float, float)
        Feasible pieces, increasing, edges feasible.
    reasons : list of (str, str)
        Per piece, the message just below and just above it ("" at lo, hi).
    """
    grid = np.linspace(lo, hi, n)
    if lo < current < hi:
        grid = np.unique(np.append(grid, current))
    if stop is not None and stop():
        raise SearchStopped
    ok, why = check(grid)
    pieces, reasons = [], []
    for i, j in _runs(np.asarray(ok, dtype=bool)):
        a, r_lo = float(grid[i]), ""
        if i > 0:
            a, _bad, r_lo = _bisect(check, a, float(grid[i - 1]), why[i - 1], tol, stop)
        b, r_hi = float(grid[j]), ""
        if j < grid.size - 1:
            b, _bad, r_hi = _bisect(check, b, float(grid[j + 1]), why[j + 1], tol, stop)
        pieces.append((a, b))
        reasons.append((r_lo, r_hi))
    return pieces, reasons


def _check_args(name: str, lo: float, hi: float, n: int, tol: float) -> None:
    if name not in FEASIBLE_NAMES:
        raise ValueError(f"cannot search the feasible range of {name!r}; use one of "
                         f"{FEASIBLE_NAMES}")
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"the search range of {name} must be finite with lo < hi, got "
                         f"[{lo}, {hi}]")
    if int(n) < 2:
        raise ValueError(f"the search grid needs at least 2 points, got n = {n}")
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"the edge tolerance must be a positive number, got tol = {tol}")


def _model_check(params: SystemParams, cond: OperatingConditions, o: ModelOptions,
                 name: str) -> Predicate:
    """Feasibility of ``cond`` with ``name`` replaced, by the operating-point solver."""
    def check(values: np.ndarray) -> tuple[np.ndarray, list[str]]:
        conds = [dataclasses.replace(cond, **{name: float(v)}) for v in values]
        if len(conds) > 1:
            _x0, _u0, ok, errors = _solve_points(params, conds, o)
            return ok, errors
        try:
            solve_operating_point(params, conds[0], o)
        except InfeasibleOperatingPointError as exc:
            return np.array([False]), [str(exc)]
        return np.array([True]), [""]
    return check


def feasible_set(params: SystemParams, conditions: OperatingConditions,
                 options: ModelOptions | None, name: str, lo: float, hi: float, *,
                 n: int = 17, tol: float = 1e-3, stop: Stop = None) -> FeasibleSet:
    """The values of one operating condition for which a steady state exists.

    Parameters
    ----------
    params : SystemParams
    conditions : OperatingConditions
        The point; ``name`` is varied, the other three are held.
    options : ModelOptions or None
        None for ``ModelOptions()``.
    name : {"Pw", "Qw", "P", "Vt"}
    lo, hi : float
        The search range, pu (e.g. the dashboard slider's range).
    n : int
        Grid points of the search (its spacing is the resolution at which
        separate pieces are found).
    tol : float
        Accuracy of the edges, pu.
    stop : callable, optional
        Polled between solves (see :func:`feasible_pieces`).

    Returns
    -------
    FeasibleSet

    Raises
    ------
    ValueError
        For an unknown name, a bad range, ``n < 2`` or ``tol <= 0``.
    SearchStopped
        When ``stop()`` returned True.
    """
    _check_args(name, lo, hi, n, tol)
    o = options or ModelOptions()
    current = float(getattr(conditions, name))
    pieces, reasons = feasible_pieces(_model_check(params, conditions, o, name), float(lo),
                                      float(hi), current, n=int(n), tol=float(tol), stop=stop)
    k = next((i for i, (a, b) in enumerate(pieces) if a <= current <= b), None)
    return FeasibleSet(name=name, lo=float(lo), hi=float(hi), current=current,
                       pieces=tuple(pieces), interval=None if k is None else pieces[k],
                       reasons=("", "") if k is None else reasons[k], tol=float(tol),
                       spacing=(float(hi) - float(lo)) / (int(n) - 1))


def feasible_interval(params: SystemParams, conditions: OperatingConditions,
                      options: ModelOptions | None, name: str, lo: float, hi: float, *,
                      n: int = 17, tol: float = 1e-3) -> tuple[float, float] | None:
    """The feasible interval of ``name`` that holds its current value, or None.

    :func:`feasible_set` without the other pieces and reasons; same parameters.

    Returns
    -------
    (float, float) or None
        ``(a, b)`` in pu, edges feasible and within ``tol`` of an infeasible
        value (or at ``lo``/``hi``); None when the current value is infeasible.
    """
    return feasible_set(params, conditions, options, name, lo, hi, n=n, tol=tol).interval


def feasible_box(params: SystemParams, conditions: OperatingConditions,
                 options: ModelOptions | None, ranges: dict[str, tuple[float, float]], *,
                 n: int = 17, tol: float = 1e-3, stop: Stop = None) -> dict[str, FeasibleSet]:
    """:func:`feasible_set` of several conditions, each with the others at ``conditions``.

    Parameters
    ----------
    ranges : dict of str to (float, float)
        Search range of each condition, e.g. ``{"Pw": (0, 1.6), "P": (0, 1.5)}``.
    n, tol, stop
        As for :func:`feasible_set`.

    Returns
    -------
    dict of str to FeasibleSet
        In the order of ``ranges``.
    """
    return {k: feasible_set(params, conditions, options, k, lo, hi, n=n, tol=tol, stop=stop)
            for k, (lo, hi) in ranges.items()}
