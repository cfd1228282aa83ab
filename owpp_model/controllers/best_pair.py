"""Best input-output pair by what a controller achieves on it.

The σ_min/cosine/residue measures (``owpp_model.analysis.selection``) are screening,
not the verdict. Here every pair that can act (non-zero residue at the EM
mode) gets a controller and is judged by what it does:

1. **screen** (all acting pairs, a few ms each): the smallest closed-loop
   damping a lead-lag reaches on the linear model within the effort bound
   (:func:`~owpp_model.controllers.lead_lag.tuning.screen_lead_lag`);
2. **design** the best ``n_design`` of them as the dashboard would
   (:func:`~owpp_model.controllers.pss.design_pss` on Upss from Δω/Pe, else
   :func:`~owpp_model.controllers.lead_lag.design.design_lead_lag`, which hands over
   to the optimiser when the residue design misses) and evaluate the
   closed-loop damping at the point and at neighbouring operating points
   (P ± 0.05 pu, Pw ± 0.1 pu, the feasible ones): robustness;
3. **simulate** the best ``n_simulate`` designs (by their worst damping; by
   default all six) on the given disturbance with the nonlinear model and the
   real actuator limits, more if none of them keeps synchronism (up to all
   designed ones).

Ranking: the pairs whose controller keeps synchronism first, by the cost

    ITAE(Δω) x (1 + time at limit / run) x (1 + shortfall of the worst ζ below the target / target)

(lower is better: what the controller achieves, its headroom use, its
robustness); then the pairs that lost synchronism (the later the better); then
those not simulated (by screening damping); then those that cannot act. So
the pick never loses synchronism in the run when another simulated pair keeps
it. Run time at the defaults: about 1–2 s unloaded (docs/control.md).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

from ..analysis.modal import modal_analysis
from ..model.actuators import UPSS_MAX, UPSS_MIN
from ..model.equilibrium import InfeasibleOperatingPointError, OperatingPoint, solve_operating_point
from ..model.linear import LinearModel, linearize
from ..model.variables import CANDIDATE_INPUTS
from ..simulation.nonlinear import simulate
from ..simulation.result import Cancelled
from ..simulation.scenarios import Scenario
from .lead_lag.controller import describe_loop, require_oscillatory
from .lead_lag.design import design_lead_lag
from .lead_lag.tuning import screen_lead_lag
from .pss import PSS_SIGNALS, design_pss


class NoActingPairError(ValueError):
    """No input-output pair can act on the EM mode (every residue is zero)."""


@dataclass(frozen=True)
class PairScore:
    """One pair's place in the ranking and why.

    Attributes
    ----------
    input, output : str
    place : int
        1-based.
    reason : str
        One sentence for a person.
    stage : str
        ``"simulated"``, ``"designed"`` (not simulated), ``"screened"`` or ``"cannot act"``.
    screen_zeta : float
        Screening estimate of the achievable smallest damping (NaN if it cannot act).
    zeta_design, zeta_neighbours : float
        Smallest closed-loop damping of all modes at the point and the worst
        over the neighbouring points (NaN when not designed).
    status : str
        The nonlinear run's status (``"ok"``, ``"pole_slip"``...) or ``"not simulated"``.
    itae, time_at_limit_pct, peak_u, cost : float
        From the run (NaN when not simulated).
    controller : object or None
    """

    input: str
    output: str
    place: int
    reason: str
    stage: str
    screen_zeta: float = math.nan
    zeta_design: float = math.nan
    zeta_neighbours: float = math.nan
    status: str = "not simulated"
    itae: float = math.nan
    time_at_limit_pct: float = math.nan
    peak_u: float = math.nan
    cost: float = math.nan
    t_end: float = math.nan
    controller: Any = None


@dataclass(frozen=True)
class BestPair:
    """The ranking. ``pick`` is its first entry, ``reason`` that entry's sentence."""

    ranking: tuple[PairScore, ...]
    scenario: str
    target_zeta: float
    seconds: float

    @property
    def pick(self) -> PairScore:
        return self.ranking[0]

    @property
    def reason(self) -> str:
        return self.ranking[0].reason


def _limits(inp: str, u_max: float) -> tuple[float, float]:
    return (UPSS_MIN, UPSS_MAX) if inp == "Upss" else (-u_max, u_max)


def _design(lin: LinearModel, inp: str, out: str, zeta: float, u_max: float):
    lo, hi = _limits(inp, u_max)
    if inp == "Upss" and out in PSS_SIGNALS:
        return design_pss(lin, out, zeta)
    return design_lead_lag(lin, inp, out, zeta, u_max=hi, u_min=lo)


def neighbours(op: OperatingPoint, dP: float = 0.05, dPw: float = 0.1) -> list[LinearModel]:
    """Linear models at the feasible ones of P ± dP and Pw ± dPw around ``op``."""
    c = op.conditions
    out = []
    for ch in ({"P": c.P - dP}, {"P": c.P + dP}, {"Pw": c.Pw - dPw}, {"Pw": c.Pw + dPw}):
        try:
            o = solve_operating_point(op.params, dataclasses.replace(c, **ch), op.options)
        except InfeasibleOperatingPointError:
            continue
        out.append(linearize(o))
    return out


def _zeta_min(lin: LinearModel, ctrl) -> float:
    """Smallest damping ratio of all closed-loop modes of ``ctrl`` on ``lin``."""
    return describe_loop(lin, ctrl)["zeta_min"]


def _screen(lin: LinearModel, inputs, outputs, u_max: float) -> tuple[list, list]:
    """(acting pairs sorted by screening damping as (z, inp, out), pairs that cannot act)."""
    acting, dead = [], []
    for out in outputs:
        for inp in inputs:
            lo, hi = _limits(inp, u_max)
            try:
                acting.append((screen_lead_lag(lin, inp, out, u_min=lo, u_max=hi), inp, out))
            except ValueError:
                dead.append((inp, out))
    acting.sort(key=lambda a: -a[0])
    return acting, dead


def _cost(m: dict, z_worst: float, zeta: float) -> float:
    short = max(0.0, zeta - z_worst) / zeta
    return m["itae_omega"] * (1.0 + m["time_at_limit_pct"] / 100.0) * (1.0 + short)


def _check(cancel: Any) -> None:
    """Raise :class:`Cancelled` when ``cancel`` (an object with ``is_set()``) is set."""
    if cancel is not None and cancel.is_set():
        raise Cancelled("best-pair ranking cancelled")


def _evaluate(cand: dict, op: OperatingPoint, sc: Scenario, zeta: float,
              cancel: Any = None) -> None:
    res = simulate(op, sc, cand["controller"], cancel=cancel)
    if res.status == "cancelled":
        raise Cancelled("best-pair ranking cancelled")
    cand["status"], cand["t_end"] = res.status, float(res.t[-1])
    if res.status == "ok":
        m = res.metrics
        cand.update(itae=m["itae_omega"], time_at_limit_pct=m["time_at_limit_pct"],
                    peak_u=m["peak_u"], cost=_cost(m, min(cand["zeta_design"],
                                                          cand["zeta_neighbours"]), zeta))
    cand["stage"] = "simulated"


def _reason(c: dict, best: dict | None, sc: Scenario) -> str:
    name = f"{c['output']} → {c['input']}"
    if c["stage"] == "cannot act":
        return f"{name} cannot act: its residue at the EM mode is zero."
    if c["stage"] == "screened":
        return (f"{name} was not designed: its screening damping ζ ≈ {c['screen_zeta']:.2f} ranks "
                f"below the pairs that were (ζ ≥ {c['cut']:.2f}).")
    if c["stage"] == "designed":
        return (f"{name} was designed (ζ {c['zeta_design']:.2f}, {c['zeta_neighbours']:.2f} at the "
                "worst neighbouring point) but not simulated: pairs with a larger worst-case "
                "damping were, and one of them keeps synchronism.")
    if c["status"] != "ok":
        return (f"{name}: its controller loses synchronism ({c['status']}) at {c['t_end']:.1f} s "
                f"in '{sc.name}'.")
    what = (f"ITAE of Δω {c['itae']:.3g}, at its limit {c['time_at_limit_pct']:.0f} % of the run, "
            f"ζ {c['zeta_design']:.2f} here and {c['zeta_neighbours']:.2f} at the worst neighbouring point")
    if best is c:
        return f"{name} keeps synchronism in '{sc.name}' with the lowest cost ({c['cost']:.3g}): {what}."
    return f"{name} keeps synchronism but costs more ({c['cost']:.3g} vs {best['cost']:.3g}): {what}."


def _order(cands: list[dict]) -> list[dict]:
    stage_rank = {"simulated": 0, "designed": 1, "screened": 2, "cannot act": 3}

    def key(c):
        if c["stage"] == "simulated":
            return (0, 0 if c["status"] == "ok" else 1,
                    c["cost"] if c["status"] == "ok" else -c["t_end"])
        if c["stage"] == "designed":
            return (1, 0, -min(c["zeta_design"], c["zeta_neighbours"]))
        return (stage_rank[c["stage"]], 0, -(c["screen_zeta"] if c["stage"] == "screened" else 0.0))

    return sorted(cands, key=key)


def best_pair(op: OperatingPoint, scenario: Scenario, *, lin: LinearModel | None = None,
              zeta: float = 0.15, inputs: tuple[str, ...] | None = None,
              outputs: tuple[str, ...] | None = None, u_max: float = 0.1, n_design: int = 6,
              n_simulate: int = 6, cancel: Any = None) -> BestPair:
    """Rank the input-output pairs by what their controller achieves (module docstring).

    Parameters
    ----------
    op : OperatingPoint
    scenario : Scenario
        The disturbance the candidates are simulated on (nonlinear model).
    lin : LinearModel, optional
        ``linearize(op)`` when not given.
    zeta : float
        Target damping ratio of the designs, in (0, 1).
    inputs, outputs : tuple of str, optional
        Candidates (default: the model's control inputs and all its outputs).
    u_max : float
        Controllers' output limit on the HVDC inputs (Upss uses the exciter limits).
    n_design, n_simulate : int
        Pairs designed and pairs simulated (more are simulated while none keeps synchronism).
    cancel : object with ``is_set()``, optional
        E.g. a :class:`threading.Event`: checked before every design and passed to
        every simulation, so a set event ends the ranking within one design or one
        simulation's cancel check.

    Returns
    -------
    BestPair

    Raises
    ------
    NoActingPairError
        No pair can act on the EM mode.
    NonOscillatoryModeError
        The EM mode is real: there is no swing to damp.
    Cancelled
        ``cancel`` was set (nothing is returned).
    """
    t0 = time.perf_counter()
    lin = lin or linearize(op)
    inputs = inputs or tuple(i for i in CANDIDATE_INPUTS if i in lin.inputs)
    outputs = outputs or lin.outputs
    require_oscillatory(modal_analysis(lin).em)   # else every pair "fails" for that reason
    acting, dead = _screen(lin, inputs, outputs, u_max)
    if not acting:
        raise NoActingPairError("no input-output pair acts on the EM mode at this operating point "
                                "(every residue is zero)")
    near = neighbours(op)
    cands = [{"input": i, "output": o, "screen_zeta": z, "stage": "screened"} for z, i, o in acting]
    for c in cands[:n_design]:
        _check(cancel)
        ctrl = _design(lin, c["input"], c["output"], zeta, u_max)
        zn = min((_zeta_min(nl, ctrl) for nl in near), default=math.nan)
        c.update(controller=ctrl, zeta_design=_zeta_min(lin, ctrl), zeta_neighbours=zn,
                 stage="designed")
    for c in cands[n_design:]:
        c["cut"] = cands[min(n_design, len(cands)) - 1]["screen_zeta"]
    designed = sorted(cands[:n_design], key=lambda c: -min(c["zeta_design"], c["zeta_neighbours"]))
    for k, c in enumerate(designed):
        if k >= n_simulate and any(d.get("status") == "ok" for d in designed[:k]):
            break
        _check(cancel)
        _evaluate(c, op, scenario, zeta, cancel)
    cands += [{"input": i, "output": o, "stage": "cannot act"} for i, o in dead]
    ranked = _order(cands)
    best = ranked[0] if ranked[0]["stage"] == "simulated" and ranked[0]["status"] == "ok" else None
    fields = {f.name for f in dataclasses.fields(PairScore)}
    out = tuple(PairScore(place=k + 1, reason=_reason(c, best, scenario),
                          **{kk: v for kk, v in c.items() if kk in fields})
                for k, c in enumerate(ranked))
    return BestPair(out, scenario.name, zeta, time.perf_counter() - t0)


__all__ = ["BestPair", "NoActingPairError", "PairScore", "best_pair", "neighbours"]
