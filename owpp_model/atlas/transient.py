"""The transient atlas cell: one fault run's metrics and the critical clearing time (CCT).

Everything here goes through :func:`transient_cell`, one nonlinear run of
:func:`owpp_model.simulate`, or through a ``run_many(jobs)`` callable
(:data:`RunMany`, default :func:`run_each`: a loop of ``transient_cell``) that
takes all the runs of one step at once, so a batched simulator can take over
without changing the bisection or the study.

Definitions (``docs/atlas.md``):

- *synchronism kept*: the run ends with status ``"ok"`` (|δ| stayed below 180°
  and the state finite up to ``t_end``);
- *ITAE of Δω*: ∫ t |Δω| dt over the run, pu·s²; *peak |Δδ|*: the largest
  rotor-angle excursion from its initial value, degrees; *time at the
  actuator limit*: seconds during which the command was clipped. All three
  NaN when synchronism is lost;
- *CCT*: the longest fault duration for which synchronism is kept, found by
  bisection on the duration between 0 and an upper bound ``upper`` until the
  bracket is at most ``tol`` wide; the value reported is the bracket's stable
  end, so a fault ``tol`` longer loses synchronism (if stability is monotone in
  the duration, which bisection assumes). When the machine survives a fault
  of ``upper`` the CCT is reported as ``upper`` with bound ``"upper"`` (it is at
  least that); when it does not survive one of ``tol`` it is 0 with bound
  ``"lower"``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ..equilibrium import OperatingPoint
from ..scenarios import Fault, Scenario
from ..simulate import simulate
from .grid import AtlasError

__all__ = ["CCT_TOL_S", "CCT_UPPER_S", "TRANSIENT_KEYS", "FaultSpec", "Run", "RunMany",
           "critical_clearing_time", "critical_clearing_times", "run_each", "transient_cell"]

CCT_TOL_S = 0.005
"""Default CCT tolerance, s (a quarter of a 50 Hz cycle)."""
CCT_UPPER_S = 0.5
"""Default upper bound of the CCT search, s (25 cycles at 50 Hz)."""
TRANSIENT_KEYS: tuple[str, ...] = ("synchronism", "itae_omega", "peak_ddelta_deg", "time_at_limit_s")
"""The numeric results of :func:`transient_cell` (``status`` is the run's status string)."""


@dataclass(frozen=True)
class FaultSpec:
    """The fault of a transient study: a bolted three-phase fault, alone in its scenario.

    Attributes
    ----------
    location : {"infinite_bus", "pcc"}
    t : float
        Inception, s.
    cycles : float
        Duration of the metrics run, cycles of f0.
    t_end : float
        Simulated time, s.
    dt : float
        Integration step, s.
    """

    location: str = "infinite_bus"
    t: float = 1.0
    cycles: float = 7.0
    t_end: float = 10.0
    dt: float = 0.01

    def scenario(self, f0: float, duration_s: float | None = None) -> Scenario:
        """The scenario with this fault, lasting ``cycles`` or ``duration_s`` seconds."""
        cycles = self.cycles if duration_s is None else duration_s * f0
        return Scenario((Fault(self.t, self.location, cycles),), t_end=self.t_end, dt=self.dt,
                        name=f"atlas_fault_{self.location}")


def transient_cell(op: OperatingPoint, scenario: Scenario, controller) -> dict:
    """One nonlinear run and its metrics.

    Parameters
    ----------
    op : OperatingPoint
    scenario : Scenario
    controller : DampingController or None

    Returns
    -------
    dict
        ``status`` (str), ``synchronism`` (1.0 kept, 0.0 lost), ``itae_omega``
        (pu·s²), ``peak_ddelta_deg`` (°), ``time_at_limit_s`` (s); the metrics
        NaN when synchronism is lost.
    """
    res = simulate(op, scenario, controller)
    out = {"status": res.status, "synchronism": 1.0 if res.status == "ok" else 0.0}
    for key in TRANSIENT_KEYS[1:]:
        out[key] = float(res.metrics[key]) if res.status == "ok" else math.nan
    return out


Run = Callable[[OperatingPoint, Scenario, object], dict]
"""``run(op, scenario, controller) -> dict`` with at least ``synchronism`` (:func:`transient_cell`)."""
RunMany = Callable[[list[tuple[OperatingPoint, Scenario, object]]], list[dict]]
"""``run_many(jobs) -> results``: many :data:`Run` calls at once (a batched simulator's shape)."""


def run_each(jobs: list[tuple[OperatingPoint, Scenario, object]]) -> list[dict]:
    """:data:`RunMany` by :func:`transient_cell`, one job after the other."""
    return [transient_cell(op, sc, ctrl) for op, sc, ctrl in jobs]


def _check_search(fault: FaultSpec, tol: float, upper: float) -> None:
    if not (math.isfinite(tol) and tol > 0):
        raise AtlasError(f"the CCT tolerance must be a positive number of seconds, got {tol}")
    if not (math.isfinite(upper) and tol < upper and fault.t + upper < fault.t_end):
        raise AtlasError(f"the CCT upper bound must lie in ({tol:g}, {fault.t_end - fault.t:g}) s "
                         f"(above the tolerance, clearing before t_end), got {upper}")


def critical_clearing_times(jobs: list[tuple[OperatingPoint, object]], fault: FaultSpec, *,
                            tol: float = CCT_TOL_S, upper: float = CCT_UPPER_S,
                            run_many: RunMany = run_each) -> list[dict]:
    """The critical clearing times of many (operating point, controller) pairs, bisected in lockstep.

    Every pair's bracket halves at each step, so all take the same number of
    steps: each step is one ``run_many`` call over the pairs still searching
    (first the upper bound for all, then one midpoint each). With the default
    ``run_many`` that is a loop of single runs; a batched simulator makes
    each step one integrator call.

    Parameters
    ----------
    jobs : list of (OperatingPoint, DampingController or None)
    fault : FaultSpec
        Its location, inception, ``t_end`` and ``dt`` are used; the duration is searched.
    tol : float
        Width of the final bracket, s (> 0).
    upper : float
        Longest duration tried, s (> tol; the fault must clear before ``t_end``).
    run_many : callable
        :data:`RunMany`; default :func:`run_each`.

    Returns
    -------
    list of dict
        Per pair ``cct_s`` (s), ``cct_bound`` (``""``, ``"upper"`` or
        ``"lower"``, see the module docstring), ``cct_runs`` (simulations used).

    Raises
    ------
    AtlasError
        For ``tol`` or ``upper`` out of range.
    """
    _check_search(fault, tol, upper)

    def stable(idx: list[int], durations: list[float]) -> list[bool]:
        res = run_many([(jobs[k][0], fault.scenario(jobs[k][0].params.f0, dur), jobs[k][1])
                        for k, dur in zip(idx, durations, strict=True)])
        return [r["synchronism"] == 1.0 for r in res]

    n = len(jobs)
    out = [{"cct_s": float(upper), "cct_bound": "upper", "cct_runs": 1} for _ in range(n)]
    active = [k for k, ok in zip(range(n), stable(list(range(n)), [float(upper)] * n), strict=True)
              if not ok]
    bounds = {k: [0.0, float(upper)] for k in active}
    width, runs = float(upper), 1       # every bracket has this width: they halve together
    while active and width > tol:
        runs += 1
        mids = [0.5 * (bounds[k][0] + bounds[k][1]) for k in active]
        for k, mid, ok in zip(active, mids, stable(active, mids), strict=True):
            bounds[k][0 if ok else 1] = mid
        width *= 0.5
    for k in active:
        a = bounds[k][0]
        out[k] = {"cct_s": a, "cct_bound": "lower" if a == 0.0 else "", "cct_runs": runs}
    return out


def critical_clearing_time(op: OperatingPoint, fault: FaultSpec, controller, *,
                           tol: float = CCT_TOL_S, upper: float = CCT_UPPER_S,
                           run: Run = transient_cell) -> dict:
    """The critical clearing time of ``fault`` at ``op`` with ``controller``, by bisection.

    One pair of :func:`critical_clearing_times`; ``run`` is one :data:`Run`
    (default :func:`transient_cell`). Same parameters, returns its dict.
    """
    return critical_clearing_times([(op, controller)], fault, tol=tol, upper=upper,
                                   run_many=lambda jobs: [run(*j) for j in jobs])[0]
