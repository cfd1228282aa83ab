"""The transient atlas cell: one fault run's metrics and the critical clearing time (CCT).

Everything here goes through :func:`transient_cell`, one nonlinear run of
:func:`owpp_model.simulate`; a batched simulator can replace it (same
arguments, same dict) without changing the bisection or the study.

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

__all__ = ["CCT_TOL_S", "CCT_UPPER_S", "TRANSIENT_KEYS", "FaultSpec", "critical_clearing_time",
           "transient_cell"]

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


def critical_clearing_time(op: OperatingPoint, fault: FaultSpec, controller, *,
                           tol: float = CCT_TOL_S, upper: float = CCT_UPPER_S,
                           run: Run = transient_cell) -> dict:
    """The critical clearing time of ``fault`` at ``op`` with ``controller``, by bisection.

    Parameters
    ----------
    op : OperatingPoint
    fault : FaultSpec
        Its location, inception, ``t_end`` and ``dt`` are used; the duration is searched.
    controller : DampingController or None
    tol : float
        Width of the final bracket, s (> 0).
    upper : float
        Longest duration tried, s (> tol; the fault must clear before ``t_end``).
    run : callable
        ``run(op, scenario, controller) -> dict`` with ``synchronism``; default
        :func:`transient_cell`.

    Returns
    -------
    dict
        ``cct_s`` (s), ``cct_bound`` (``""``, ``"upper"`` or ``"lower"``, see the
        module docstring), ``cct_runs`` (simulations used).

    Raises
    ------
    AtlasError
        For ``tol`` or ``upper`` out of range.
    """
    if not (math.isfinite(tol) and tol > 0):
        raise AtlasError(f"the CCT tolerance must be a positive number of seconds, got {tol}")
    if not (math.isfinite(upper) and tol < upper and fault.t + upper < fault.t_end):
        raise AtlasError(f"the CCT upper bound must lie in ({tol:g}, {fault.t_end - fault.t:g}) s "
                         f"(above the tolerance, clearing before t_end), got {upper}")
    f0 = op.params.f0

    def stable(duration: float) -> bool:
        return run(op, fault.scenario(f0, duration), controller)["synchronism"] == 1.0

    runs = 1
    if stable(upper):
        return {"cct_s": float(upper), "cct_bound": "upper", "cct_runs": runs}
    lo, hi = 0.0, float(upper)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        runs += 1
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return {"cct_s": lo, "cct_bound": "lower" if lo == 0.0 else "", "cct_runs": runs}
