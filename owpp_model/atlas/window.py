"""The CCT against the simulation window: the transient criterion and synchronism to ``t_end``.

Two criteria for "the machine survives a fault of this duration":

- ``"transient"`` (the atlas's, :mod:`owpp_model.atlas.swing`): the run passes the first
  swing and the back swing after clearing;
- ``"window"`` (the atlas's before issue 21): the run keeps synchronism up to ``t_end``.

Where the post-fault equilibrium is small-signal unstable, the second one is no property of
the fault: the oscillation that any fault leaves grows until it slips a pole, so the longer
the window the shorter the "CCT", towards 0. :func:`window_ccts` computes both at several
windows so the difference can be shown (``docs/reproduction.md``, the window table).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from ..model.equilibrium import OperatingPoint
from .grid import AtlasError
from .transient import CCT_TOL_S, FaultSpec, Job, RunMany, critical_clearing_times, run_batched

__all__ = ["CRITERIA", "WINDOWS_S", "window_ccts", "window_run_many"]

WINDOWS_S: tuple[float, ...] = (10.0, 20.0, 30.0)
"""The simulation windows (``t_end``, s) of the comparison."""
CRITERIA = ("transient", "window")
"""The survival criteria compared (module docstring)."""


def window_run_many(run_many: RunMany = run_batched) -> RunMany:
    """A :data:`~owpp_model.atlas.transient.RunMany` whose runs count as stable when they keep
    synchronism to ``t_end`` (the ``"window"`` criterion), for :func:`critical_clearing_times`."""

    def run(jobs: Sequence[Job]) -> list[dict]:
        return [{**r, "transient_stable": r["synchronism"]} for r in run_many(list(jobs))]

    return run


def window_ccts(pairs: list[tuple[OperatingPoint, object]], fault: FaultSpec, *,
                windows: Sequence[float] = WINDOWS_S, tol: float = CCT_TOL_S, upper: float = 2.0,
                criteria: Sequence[str] = CRITERIA) -> dict[tuple[str, float], list[dict]]:
    """CCTs of ``pairs`` with each criterion and window.

    Parameters
    ----------
    pairs : list of (OperatingPoint, DampingController or None)
    fault : FaultSpec
        Its ``t_end`` is replaced by each window.
    windows : sequence of float
        ``t_end`` values, s (each > ``fault.t + upper``).
    tol, upper : float
        The search's tolerance and upper bound, s.
    criteria : sequence of str
        Of :data:`CRITERIA`.

    Returns
    -------
    dict
        ``(criterion, window) ->`` the :func:`critical_clearing_times` dicts, one per pair.

    Raises
    ------
    AtlasError
        For an unknown criterion, or (from the search) a window too short for ``upper``.
    """
    bad = [c for c in criteria if c not in CRITERIA]
    if bad:
        raise AtlasError(f"unknown survival criterion {bad[0]!r}; choose of {', '.join(CRITERIA)}")
    out = {}
    for crit in criteria:
        many = run_batched if crit == "transient" else window_run_many()
        for T in windows:
            f = dataclasses.replace(fault, t_end=float(T))
            out[(crit, float(T))] = critical_clearing_times(pairs, f, tol=tol, upper=upper,
                                                            run_many=many)
    return out
