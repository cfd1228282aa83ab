"""What the dashboard says about a controller, its actuator and its runs (pure markdown builders).

* :func:`headroom_text`: how far the chosen actuator can move at the current
  operating point (both ways, with units) and ``owpp_model``'s warning when it
  can (almost) not move, shown before any run;
* :func:`controller_summary`: the designed controller's parameters, its
  closed-loop eigenvalues and whether the target was reached;
* :func:`metrics_table` (from :mod:`owpp_dash.views.metrics_view`): the runs'
  metrics with ``owpp_model.simulation.metrics``' labels and units, the best value of
  each row marked, the status in words;
* :func:`best_pair_table`, :func:`pair_reason`: the Best pair ranking in the
  dashboard's pair notation; :func:`stale_note`, :func:`data_end`: when the
  simulation charts are STALE and where their x axis ends;
  :func:`learning_data`, :func:`learning_summary`: the neural run's learning
  plots and their summary (the run's status first).

Nothing here knows about viser or threads.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

import owpp_model as om
from owpp_dash.content import names
from owpp_dash.content.messages import user_message
from owpp_dash.pipeline.analysis import Analysis
from owpp_dash.pipeline.runs import (
    LEAD_LAG_DESIGNS,
    ControllerSpec,
    RunRecord,
    actuator_limits,
    make_controller,
)
from owpp_dash.views.metrics_view import status_words
from owpp_model.analysis.eigen import EM_IMAG_TOL, damping_ratio
from owpp_model.controllers.margins import LoopMargins, loop_margins

__all__ = [
    "ANGLE_SIGNALS",
    "best_pair_table",
    "controller_summary",
    "data_end",
    "ERR_SCALE",
    "ERR_UNIT",
    "headroom_text",
    "learning_data",
    "learning_summary",
    "pair_reason",
    "stale_note",
    "unit_of",
]

ANGLE_SIGNALS = ("delta", "delta1", "delta2")
"""Signals measured in rad (every other input and output is in pu)."""
N_MODES = 3
"""Least damped closed-loop modes listed in the controller summary."""
ERR_SCALE = 1e-3
"""The identifier error is shown in multiples of this, pu (its plot and the summary alike)."""
ERR_UNIT = "10⁻³ pu"
"""The unit of the shown identifier error |Δω − Δω̂| (:data:`ERR_SCALE` pu)."""


def unit_of(name: str) -> str:
    """Unit of an input or output: ``"rad"`` for the angles, else ``"pu"``."""
    return "rad" if name in ANGLE_SIGNALS else "pu"


def headroom_text(a: Analysis, spec: ControllerSpec) -> str:
    """The chosen actuator's headroom at ``a``'s operating point and, if small, the warning.

    Returns
    -------
    str
        Markdown; ``""`` for ``kind == "none"`` or an actuator the model lacks (not an
        input of ``a.lin``, e.g. the HVDC inputs without the HVDC link).
    """
    key = spec.input
    if spec.kind == "none" or key not in a.lin.inputs:
        return ""
    u, name = unit_of(key), names.display(key)
    try:
        down, up = om.headroom(a.op, key)
        lo, hi = om.actuator_range(a.op, key)
    except ArithmeticError:
        # owpp_model.model.actuators divides by the converter's modulation index (0 here)
        return (f"**Headroom of {name}**: undefined at this point ({name} = "
                f"{a.op.u[key]:.4g} {u}; the converter's modulation index is 0).")
    c_lo, c_hi = actuator_limits(spec)
    text = (f"**Headroom of {name}** at this point ({name} = {a.op.u[key]:.4g} {u}, range "
            f"{lo:.4g} … {hi:.4g}): **down {down:.3g} {u}, up {up:.3g} {u}**; the controller may "
            f"ask for {c_lo:+.3g} … {c_hi:+.3g} {u}.")
    warn = om.headroom_warning(a.op, key, c_lo, c_hi)
    if warn:
        if warn.startswith(f"{key} = "):        # owpp_model names the key; show its display name
            warn = name + warn[len(key):]
        text += f"\n\n⚠ {warn}"
    return text


def _fmt_eig(lam: complex) -> str:
    return f"{lam.real:+.3f} ± j{abs(lam.imag):.3f} (ζ {float(damping_ratio(lam)):.3f})"


def _least_damped(ev: np.ndarray, n: int = N_MODES) -> list[complex]:
    """The ``n`` least damped eigenvalues, one of each complex pair."""
    ev = np.asarray(ev)
    ev = ev[ev.imag >= -EM_IMAG_TOL]
    z = damping_ratio(ev)
    return [complex(v) for v in ev[np.argsort(z)][:n]]


def margins_text(m: LoopMargins) -> str:
    """Gain, phase and delay margins in one line, with the floors missed."""
    def db(v: float) -> str:
        return "none" if math.isinf(v) else f"{v:+.1f} dB"
    # the classical margin is negative where the open loop is unstable (the EM mode here): then
    # it is a phase lead of that size that destabilises the loop
    pm = ("no crossover" if math.isinf(m.pm_deg)
          else f"{abs(m.pm_deg):.0f}° of {'lead' if m.pm_deg < 0 else 'lag'}")
    dm = "∞" if math.isinf(m.dm_s) else f"{m.dm_s * 1e3:.0f} ms"
    text = f"gain {db(m.gm_up_db)} / {db(m.gm_down_db)}, phase {pm}, delay {dm}"
    return text + ("; " + "; ".join(m.missed) if m.missed else "; every floor met")


def _rows(ctrl: Any, spec: ControllerSpec, lin: om.LinearModel) -> list[tuple[str, str]]:
    d = ctrl.design
    ku = f"{unit_of(spec.input)}/{unit_of(spec.output)}"
    method = d.get("method", "residue")
    rows = [("design", f"{method}" + (" (the residue design missed the target)"
                                      if method == "optimised" and spec.design == "residue" else "")),
            ("gain K", f"{ctrl.K:.4g} {ku}"), ("washout Tw", f"{ctrl.Tw:g} s")]
    for i, (t1, t2) in enumerate(ctrl.stage_list, 1):
        kind = "lead" if t1 > t2 else "lag"
        rows.append((f"stage {i} T1 / T2", f"{t1:.3g} s / {t2:.3g} s ({kind})"))
    u = unit_of(spec.input)
    rows.append(("output limits", f"{ctrl.u_min:+.3g} … {ctrl.u_max:+.3g} {u}"))
    rows.append(("sampling, measurement delay",
                 f"Ts = {ctrl.Ts * 1e3:g} ms, Td = {getattr(ctrl, 'Td', 0.0) * 1e3:g} ms"))
    target, zmin = float(d.get("target_zeta", spec.zeta)), float(d["zeta_min"])
    reached = zmin >= target - 1e-9
    rows.append(("ζ_min, all modes of the sampled loop",
                 f"{zmin:.3f} — target {target:g} {'reached' if reached else '**not reached**'}"))
    if "continuous_zeta_min" in d:
        rows.append(("ζ_min if it ran in continuous time (not what runs)",
                     f"{float(d['continuous_zeta_min']):.3f}"))
    em = complex(d["em_closed_loop"])
    rows.append(("EM mode, sampled closed loop", _fmt_eig(em)))
    m = d.get("margins") or loop_margins(lin, ctrl)
    rows.append(("margins (loop broken at the actuator)", margins_text(m)))
    tol = 1e-9 * max(1.0, abs(em))
    others = [lam for lam in _least_damped(d["closed_loop_eigenvalues"], N_MODES + 1)
              if min(abs(lam - em), abs(lam - em.conjugate())) > tol]
    for k, lam in enumerate(others[:N_MODES - 1], 1):
        rows.append((f"least damped other mode {k}", _fmt_eig(lam)))
    return rows


def controller_summary(a: Analysis, spec: ControllerSpec, ctrl: Any = None) -> str:
    """The chosen controller designed at ``a`` as a small markdown table.

    Lead-lag and PSS: K, the stage time constants, washout, limits, the
    smallest closed-loop damping and whether the target was reached, the EM
    and the least damped closed-loop eigenvalues (the sampled, delayed loop that runs, the
    continuous figure beside it), the loop's margins. The neural controller is not designed here (it is
    pre-trained when it runs) and has no closed-loop eigenvalues. ``ctrl``:
    ``spec`` already designed at ``a`` (designed here when None).
    """
    if spec.kind == "none":
        zeta = float(a.modes.damping[a.modes.em_index])
        return f"_No controller: the open loop's EM mode has ζ = {zeta:.3f}._"
    if spec.kind == "neural":
        lo, hi = actuator_limits(spec)
        return (f"**{spec.label()}**: pre-trained for this point when it runs, "
                f"then learning online; output limits {lo:+.3g} … {hi:+.3g} "
                f"{unit_of(spec.input)}. Not linear time-invariant: no closed-loop eigenvalues.")
    try:
        ctrl = make_controller(spec, a) if ctrl is None else ctrl
    except ValueError as exc:
        return (f"**{spec.label()}** cannot be designed here: "
                f"{user_message(exc, action='The design')}")
    title = spec.label() + (f" — {LEAD_LAG_DESIGNS[spec.design]}" if spec.kind == "lead-lag" else "")
    lines = [f"| **{title}** | |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in _rows(ctrl, spec, a.lin)]
    return "\n".join(lines)


def _num(v: float, fmt: str = ".3g") -> str:
    return "–" if not math.isfinite(v) else format(v, fmt)


def pair_reason(p: Any) -> str:
    """``owpp_model``'s sentence about a ranked pair, its pair in :func:`owpp_dash.content.names.pair`'s
    notation (the model writes it output → input with raw keys)."""
    raw = f"{p.output} → {p.input}"
    return (names.pair(p.input, p.output) + p.reason[len(raw):] if p.reason.startswith(raw)
            else p.reason)


def best_pair_table(bp: om.BestPair, n: int | None = None) -> str:
    """The places of a Best pair ranking (markdown; the first ``n``, default all), the pick's
    reason above it."""
    n = len(bp.ranking) if n is None else n
    lines = [f"**Pick: {names.pair(bp.pick.input, bp.pick.output)}.** {pair_reason(bp.pick)}", "",
             f"_Ranked in {bp.seconds:.1f} s on '{bp.scenario}', design target ζ = "
             f"{bp.target_zeta:g}; lower cost is better._", "",
             "| # | input → output | run | cost | ITAE Δω | at limit % | ζ here / worst nbr |",
             "|---|---|---|---|---|---|---|"]
    for p in bp.ranking[:n]:
        run = p.status if p.stage == "simulated" else p.stage
        lines.append(f"| {p.place} | {names.pair(p.input, p.output)} | {run} | {_num(p.cost)} | "
                     f"{_num(p.itae)} | {_num(p.time_at_limit_pct, '.0f')} | "
                     f"{_num(p.zeta_design, '.2f')} / {_num(p.zeta_neighbours, '.2f')} |")
    dead = sum(p.stage == "cannot act" for p in bp.ranking)
    more = len(bp.ranking) - min(n, len(bp.ranking))
    lines.append(f"\n_{f'{more} more places; ' if more else ''}{dead} pairs cannot act "
                 "(zero residue)._")
    return "\n".join(lines)


def _fmt_value(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def stale_note(run_inputs: Any, now: Any, *, changes: bool = True) -> str:
    """Why the simulation plots no longer show the current setting (``""`` while they do).

    Parameters
    ----------
    run_inputs : owpp_dash.pipeline.analysis.DashInputs or None
        The setting the shown runs were computed for (None: no runs).
    now : owpp_dash.pipeline.analysis.DashInputs or None
        The setting of the latest analysis (feasible or not).
    changes : bool
        Append what changed since. Without it the note stays the same while
        the setting keeps moving (a chart title that changes on every slider
        step would make the browser redraw every chart).

    Returns
    -------
    str
        E.g. ``"STALE: computed at Pw=0.600, Qw=0.000, P=1.000, Vt=1.000 pu; changed since:
        Pw 0.6 → 0.8"``.
    """
    if run_inputs is None or now is None or run_inputs == now:
        return ""
    if not changes:
        return f"STALE: computed at {run_inputs.describe()}"
    changed = [f"{f.name} {_fmt_value(getattr(run_inputs, f.name))} → "
               f"{_fmt_value(getattr(now, f.name))}"
               for f in dataclasses.fields(now) if getattr(run_inputs, f.name) != getattr(now, f.name)]
    return f"STALE: computed at {run_inputs.describe()}; changed since: {', '.join(changed)}"


def data_end(runs: Mapping[str, RunRecord], t_end: float) -> float:
    """Where the simulation charts' x axis ends, s.

    The requested ``t_end`` while a run is still streaming (its data is
    growing towards it), else the last sample of the longest shown run: runs
    that slipped a pole at 8.8 s of 20 s end their charts at 8.8 s. A run
    that reached ``t_end`` (to a relative 1e-9) ends them at ``t_end``.
    """
    shown = [r for r in runs.values() if r.t.size >= 2]
    if not shown or any(r.status == "running" for r in shown):
        return float(t_end)
    end = max(float(r.t[-1]) for r in shown)
    return float(t_end) if end >= t_end * (1.0 - 1e-9) else end


def _error_pu(h: dict[str, np.ndarray]) -> np.ndarray:
    """The identifier error |Δω − Δω̂| per sample, pu (0 where no cost was recorded)."""
    return np.where(np.isfinite(h["e_id"]), np.abs(h["omega"] - h["omega_hat"]), 0.0)


_FAILED = {
    "pole_slip": "with {label} in the loop the generator lost synchronism",
    "unstable": "with {label} in the loop the oscillation still grows at the end",
    "diverged": "the simulation of {label} diverged",
    "controller_fault": "{label} returned an unusable command and the run stopped",
    "offshore_voltage_collapse": "with {label} in the loop the offshore grid's voltage collapsed",
    "dc_voltage_collapse": "with {label} in the loop the DC link's voltage collapsed",
}
"""What a failed run of a controller means, by status (``{label}`` is the run's label)."""


def _run_head(r: RunRecord) -> str:
    """The first sentence of the learning summary: the run's status in words and what it means."""
    label, words = r.spec.label(), status_words(r)
    if r.status == "ok" and not r.metrics.get("zeta_est", 0.0) < 0:
        return (f"**Run status: ok** — {label} kept the generator in synchronism to "
                f"t = {float(r.t[-1]):.1f} s (the Simulation tab's metrics say how well it damped).")
    if r.status == "ok":
        return (f"**Run status: {words}** — {label} kept synchronism to the end of the run, "
                "but its swing is growing, not damped (the response's ζ is negative).")
    if r.status == "running":
        return f"**Run status: {words}** — {label} is still running."
    if r.status == "cancelled":
        return f"**Run status: {words}** — the run was stopped before its end."
    what = _FAILED.get(r.status, "{label} did not finish").format(label=label)
    return (f"**Run status: {words}** — {what}: the run failed. A falling identifier error "
            "only says that the identifier tracks the plant, not that the oscillation is damped.")


def learning_summary(r: RunRecord) -> str:
    """The neural run's learning summary: its status first, then the identifier error.

    Parameters
    ----------
    r : RunRecord
        A neural run (``history`` holds ``omega``, ``omega_hat``, ``e_id``).

    Returns
    -------
    str
        Markdown: the status in words first (e.g. "pole slip at t = 12.2 s"; a
        failed run is called failed), then the identifier error, mean of the
        first and the last tenth of the run, in :data:`ERR_UNIT` like its plot
        (with at least 20 recorded samples).
    """
    head = _run_head(r)
    h = r.history
    e = h.get("e_id", np.zeros(0))
    ok = np.isfinite(e)
    if int(ok.sum()) < 20:
        return head
    err = _error_pu(h)[ok] / ERR_SCALE
    k = max(1, err.size // 10)
    first, last = float(np.mean(err[:k])), float(np.mean(err[-k:]))
    return (f"{head}\n\nIdentifier error |Δω − Δω̂| ({ERR_UNIT}), mean of the first vs the last "
            f"tenth of the run: {first:.3g} → {last:.3g}.")


def learning_data(r: RunRecord) -> dict[str, Any] | None:
    """The neural learning plots' data and summary of one run (None: too short).

    uPlot draws nothing when a series starts with NaN (the identifier has no
    prediction at k = 0): the samples from the first prediction on are shown.
    The identifier error is the recorded difference ``|Δω − Δω̂|`` in
    :data:`ERR_UNIT` (0 where the controller recorded no cost, e.g. after a
    fault); ``text`` is :func:`learning_summary`.
    """
    h = r.history
    ok = np.flatnonzero(np.isfinite(h["omega_hat"]))
    if ok.size < 2:
        return None
    k0 = int(ok[0])
    h = {k: v[k0:] for k, v in h.items()}
    t = h["t"]
    err = _error_pu(h) / ERR_SCALE
    w = np.concatenate([h["id_w_out"], h["co_w_out"]], axis=1)
    return {"omega": (t, h["omega"], h["omega_hat"]), "e_id": (t, err),
            "weights": (t, *(w[:, i] for i in range(w.shape[1]))),
            "u": (t, h["u"]), "text": learning_summary(r)}
