"""The transient atlas cell: one fault run's metrics and the critical clearing time (CCT).

Everything here goes through :func:`transient_cell`, one nonlinear run of
:func:`owpp_model.simulate`, or through a ``run_many(jobs)`` callable
(:data:`RunMany`) that takes all the runs of one step at once. Two are given:
:func:`run_each`, a loop of ``transient_cell`` (the reference), and
:func:`run_batched` (the default of :func:`critical_clearing_times` and of the
study), which gives the same dict per job from :func:`owpp_model.simulate_batch`
calls, one per group of jobs that can share a batch:

- jobs are grouped by what one batch must share (the operating points'
  ``params`` and ``options``, the scenarios' ``dt`` and ``t_end``), in order of
  first appearance; a group larger than ``max_batch`` is split, which bounds
  the memory (the four recorded signals and the time take 5 x 8 B per sample
  and run: 40 kB per 10 s run at dt = 10 ms, 80 MB for a batch of 2,048);
- a job whose controller the batched simulator does not step (anything but
  None, a lead-lag, a PSS or a neural controller with the numpy backend,
  :func:`owpp_model.simulation.batched_controllers.batch_refusal`) runs alone
  through ``transient_cell``; neural controllers share the batch with the
  others (each run starts from its controller's reset state, as ``simulate``
  does, so one controller object may serve many jobs);
- a batch records only δ, ω, u and u_cmd, skips the runs' eigenvalue
  metrics (``metrics=False``) and keeps no neural learning traces
  (``learning=False``); a cell's three metrics come from the run's
  traces through :func:`owpp_model.simulation.metrics.response_metrics` with the
  arguments ``simulate`` gives it, so they are the same numbers (the batch's
  traces equal ``simulate``'s bit for bit on this machine,
  ``tests/test_batched.py``; the cells, ``tests/test_atlas_batched.py``).
  One difference in what can fail: ``simulate`` also solves each finished
  run's closed-loop eigenvalue problem and raises if that fails; the cells do
  not need it, so ``run_batched`` does not solve it.

Definitions (``docs/atlas.md``):

- *synchronism kept*: the run ends with status ``"ok"`` (|δ| stayed below 180°
  and the state finite up to ``t_end``). This depends on the window: where the
  post-fault equilibrium is small-signal unstable (the open loop, ζ < 0) every
  fault ends in a pole slip if ``t_end`` is long enough;
- *transiently stable* (``transient_stable``): the rotor passes the forward
  swing's and the back swing's extremum after clearing without losing
  synchronism (:func:`owpp_model.atlas.swing.swing_verdict`); decided within
  about one swing period after clearing, so independent of ``t_end``;
- *ITAE of Δω*: ∫ t |Δω| dt over the run, pu·s²; *peak |Δδ|*: the largest
  rotor-angle excursion from its initial value, degrees; *time at the
  actuator limit*: seconds during which the command was clipped. All three
  NaN when synchronism is lost;
- *CCT*: the longest fault duration for which the run is transiently stable
  (first swing and back swing), found by
  bisection on the duration between 0 and an upper bound ``upper`` until the
  bracket is at most ``tol`` wide; the value reported is the bracket's stable
  end, so a fault ``tol`` longer is not transiently stable (if stability is monotone in
  the duration, which bisection assumes). When the machine survives a fault
  of ``upper`` the CCT is reported as ``upper`` with bound ``"upper"`` (it is at
  least that); when it does not survive one of ``tol`` it is 0 with bound
  ``"lower"``. A run the window cannot decide (it ends before the first
  extremum) counts as not stable and is counted in ``cct_undecided``.
  Whether the oscillation then decays is the post-fault equilibrium's
  small-signal question (:mod:`owpp_model.atlas.post_fault`), reported beside it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..model.equilibrium import OperatingPoint
from ..simulation.batched import simulate_batch
from ..simulation.batched_controllers import batch_refusal
from ..simulation.metrics import response_metrics
from ..simulation.nonlinear import simulate
from ..simulation.result import last_event_time
from ..simulation.scenarios import Fault, Scenario
from .grid import AtlasError
from .swing import swing_verdict

__all__ = ["CCT_TOL_S", "CCT_UPPER_S", "MAX_BATCH", "TRANSIENT_KEYS", "FaultSpec", "Job", "Run",
           "RunMany", "batch_groups", "critical_clearing_time", "critical_clearing_times",
           "run_batched", "run_each", "transient_cell"]

CCT_TOL_S = 0.005
"""Default CCT tolerance, s (a quarter of a 50 Hz cycle)."""
CCT_UPPER_S = 0.5
"""Default upper bound of the CCT search, s (25 cycles at 50 Hz)."""
TRANSIENT_KEYS: tuple[str, ...] = ("synchronism", "itae_omega", "peak_ddelta_deg", "time_at_limit_s",
                                   "transient_stable", "swing_t_s")
"""The numeric results of :func:`transient_cell` (``status`` is the run's status string)."""
_METRIC_KEYS = TRANSIENT_KEYS[1:4]
"""The run metrics, NaN when synchronism is lost."""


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
        (pu·s²), ``peak_ddelta_deg`` (°), ``time_at_limit_s`` (s), the metrics
        NaN when synchronism is lost; ``transient_stable`` (1.0, 0.0, NaN undecided) and
        ``swing_t_s`` (s), :func:`owpp_model.atlas.swing.swing_verdict`.
    """
    res = simulate(op, scenario, controller)
    out = {"status": res.status, "synchronism": 1.0 if res.status == "ok" else 0.0}
    for key in _METRIC_KEYS:
        out[key] = float(res.metrics[key]) if res.status == "ok" else math.nan
    out.update(_swing(res.t, res.y["omega"], last_event_time(scenario, op.params.f0), res.status))
    return out


def _swing(t, omega, t_clear: float, status: str) -> dict:
    """``transient_stable`` and ``swing_t_s`` of a run (:func:`~owpp_model.atlas.swing.swing_verdict`)."""
    v = swing_verdict(t, omega, t_clear, status)
    return {"transient_stable": v["transient_stable"], "swing_t_s": v["swing_t_s"]}


Job = tuple[OperatingPoint, Scenario, object]
"""One run: ``(operating point, scenario, controller or None)``."""
Run = Callable[[OperatingPoint, Scenario, object], dict]
"""``run(op, scenario, controller) -> dict`` with at least ``transient_stable`` (:func:`transient_cell`)."""
RunMany = Callable[[list[Job]], list[dict]]
"""``run_many(jobs) -> results``: many :data:`Run` calls at once (a batched simulator's shape)."""


def run_each(jobs: list[Job]) -> list[dict]:
    """:data:`RunMany` by :func:`transient_cell`, one job after the other."""
    return [transient_cell(op, sc, ctrl) for op, sc, ctrl in jobs]


MAX_BATCH = 2048
"""Default largest number of runs in one ``simulate_batch`` call of :func:`run_batched`."""

_SIGNALS = ("delta", "omega", "u", "u_cmd")
"""What the cell metrics read (``response_metrics``' arguments)."""


def _batchable(controller: object) -> bool:
    """True for a controller ``simulate_batch`` steps (None, a lead-lag, a PSS, a neural one)."""
    return batch_refusal(controller) is None


def batch_groups(jobs: Sequence[Job]) -> tuple[list[list[int]], list[int]]:
    """The indices of ``jobs`` that can share one batch, and those that must run alone.

    Returns
    -------
    groups : list of list of int
        Per group of jobs with equal ``params``, ``options``, ``dt`` and ``t_end`` and a
        batchable controller, their indices in order; groups in order of first appearance.
    alone : list of int
        The jobs with a controller the batched simulator does not step.
    """
    keys: list[tuple] = []
    groups: list[list[int]] = []
    alone: list[int] = []
    for k, (op, sc, ctrl) in enumerate(jobs):
        if not _batchable(ctrl):
            alone.append(k)
            continue
        key = (op.params, op.options, sc.dt, sc.t_end)
        for g, known in enumerate(keys):       # a few groups at most: a linear search
            if known == key:
                groups[g].append(k)
                break
        else:
            keys.append(key)
            groups.append([k])
    return groups, alone


def _cells(jobs: list[Job]) -> list[dict]:
    """One ``simulate_batch`` call over ``jobs`` (one group) and each run's cell dict."""
    ops, scs, ctrls = (list(v) for v in zip(*jobs, strict=True))
    res = simulate_batch(ops, scs, ctrls, metrics=False, signals=_SIGNALS, learning=False)
    out = []
    for k, (op, sc, _) in enumerate(jobs):
        status = res.status[k]
        cell = {"status": status, "synchronism": 1.0 if status == "ok" else 0.0}
        run = res.run(k)                     # contiguous copies, as simulate's arrays are
        t_clear = last_event_time(sc, op.params.f0)
        if status == "ok":
            m = response_metrics(run.t, run.y["delta"], run.y["omega"], run.y["u"],
                                 t_clear, u_cmd=run.y["u_cmd"])
            cell.update({key: float(m[key]) for key in _METRIC_KEYS})
        else:
            cell.update({key: math.nan for key in _METRIC_KEYS})
        cell.update(_swing(run.t, run.y["omega"], t_clear, status))
        out.append(cell)
    return out


def run_batched(jobs: Sequence[Job], *, max_batch: int = MAX_BATCH) -> list[dict]:
    """:data:`RunMany` by ``simulate_batch``: one call per group of jobs.

    Parameters
    ----------
    jobs : sequence of (OperatingPoint, Scenario, DampingController or None)
        The runs, as :func:`run_each` takes them.
    max_batch : int
        Largest number of runs in one integrator call (>= 1); a larger group is split.

    Returns
    -------
    list of dict
        Per job, in order, what :func:`transient_cell` returns:
        ``status``, ``synchronism``, ``itae_omega`` (pu·s²), ``peak_ddelta_deg`` (°),
        ``time_at_limit_s`` (s), ``transient_stable``, ``swing_t_s`` (s).

    Raises
    ------
    AtlasError
        For ``max_batch`` < 1.
    ScenarioError
        As ``simulate`` raises it (a fault that outlasts the run, a controller whose names or
        sample time do not fit the model).
    """
    if not (isinstance(max_batch, int) and max_batch >= 1):
        raise AtlasError(f"max_batch must be a whole number of runs >= 1, got {max_batch!r}")
    jobs = list(jobs)
    out: list[dict | None] = [None] * len(jobs)
    groups, alone = batch_groups(jobs)
    for idx in groups:
        for a in range(0, len(idx), max_batch):
            part = idx[a:a + max_batch]
            for k, cell in zip(part, _cells([jobs[k] for k in part]), strict=True):
                out[k] = cell
    for k in alone:
        out[k] = transient_cell(*jobs[k])
    return out  # type: ignore[return-value]


def _check_search(fault: FaultSpec, tol: float, upper: float) -> None:
    if not (math.isfinite(tol) and tol > 0):
        raise AtlasError(f"the CCT tolerance must be a positive number of seconds, got {tol}")
    if not (math.isfinite(upper) and tol < upper and fault.t + upper < fault.t_end):
        raise AtlasError(f"the CCT upper bound must lie in ({tol:g}, {fault.t_end - fault.t:g}) s "
                         f"(above the tolerance, clearing before t_end), got {upper}")


def critical_clearing_times(jobs: list[tuple[OperatingPoint, object]], fault: FaultSpec, *,
                            tol: float = CCT_TOL_S, upper: float = CCT_UPPER_S,
                            run_many: RunMany = run_batched) -> list[dict]:
    """The critical clearing times of many (operating point, controller) pairs, bisected in lockstep.

    A duration is stable when its run is transiently stable (``transient_stable`` = 1: first
    swing and back swing, :mod:`owpp_model.atlas.swing`), not when it keeps synchronism to
    ``t_end``, so the CCT does not depend on the window (``docs/atlas.md``).

    Every pair's bracket halves at each step, so all take the same number of
    steps: each step is one ``run_many`` call over the pairs still searching
    (first the upper bound for all, then one midpoint each). With the default
    ``run_many``, :func:`run_batched`, each step is one integrator call (per
    group of pairs that share a model); :func:`run_each` gives the same
    results from a loop of single runs.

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
        :data:`RunMany`; default :func:`run_batched`.

    Returns
    -------
    list of dict
        Per pair ``cct_s`` (s), ``cct_bound`` (``""``, ``"upper"`` or
        ``"lower"``, see the module docstring), ``cct_runs`` (simulations used),
        ``cct_undecided`` (runs of the search the window could not decide: counted as not
        transiently stable; 0 when ``t_end`` holds every run's back swing).

    Raises
    ------
    AtlasError
        For ``tol`` or ``upper`` out of range.
    """
    _check_search(fault, tol, upper)

    n = len(jobs)
    undecided = [0] * n

    def stable(idx: list[int], durations: list[float]) -> list[bool]:
        res = run_many([(jobs[k][0], fault.scenario(jobs[k][0].params.f0, dur), jobs[k][1])
                        for k, dur in zip(idx, durations, strict=True)])
        for k, r in zip(idx, res, strict=True):
            undecided[k] += int(math.isnan(r["transient_stable"]))
        return [r["transient_stable"] == 1.0 for r in res]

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
    for k in range(n):
        out[k]["cct_undecided"] = undecided[k]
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
