"""The time-domain section: the paper's disturbances with and without damping
controllers, every controller overlaid, with a metrics table.

The controllers compared are one list, :data:`CONTROLLERS`, of
:class:`ControllerChoice` (a name and a factory ``make(ctx, lin, cond_name)``
returning a controller built through ``owpp_model``, or None for no control).
A new controller (a PSS, a tuned lead-lag) is one more entry::

    CONTROLLERS = (*CONTROLLERS, ControllerChoice("PSS ω→Upss", lambda ctx, lin, c: design_pss(lin)))

Runs that lose synchronism are drawn up to the pole slip and marked as such.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from owpp_dash.figures import PALETTE, panels, time_series_figure
from owpp_model.controllers.lead_lag.design import design_lead_lag
from owpp_model.controllers.lead_lag.tuning import tune_lead_lag
from owpp_model.controllers.pss import design_pss
from owpp_model.model.actuators import headroom, headroom_warning
from owpp_model.model.equilibrium import solve_operating_point
from owpp_model.model.linear import LinearModel, linearize
from owpp_model.model.params import HEAVY, LIGHT, OperatingConditions
from owpp_model.simulation import scenarios as S
from owpp_model.simulation.linear import simulate_linear
from owpp_model.simulation.nonlinear import simulate
from owpp_model.simulation.result import SimResult
from owpp_model.simulation.scenarios import Scenario

from .context import ReportContext, SectionResult

__all__ = ["PAIRS", "ControllerChoice", "CONTROLLERS", "lead_lag_choice", "neural_choice",
           "optimised_choice", "pss_choice", "headroom_html", "Study",
           "STUDIES", "QUICK_STUDIES", "METRIC_COLUMNS", "run_study", "section_time_domain"]

PAIRS: tuple[tuple[str, str], ...] = (("delta", "M2"), ("Vt", "M2"))
"""(output, input) pairs the paper compares."""

METRIC_COLUMNS = (("overshoot_pct", "overshoot %"), ("peak_ddelta_deg", "peak |Δδ| °"),
                  ("peak_domega", "peak |Δω| pu"),
                  ("settling_time_s", "2 % settling s"), ("itae_omega", "ITAE Δω"),
                  ("zeta_est", "ζ from response"), ("peak_u", "peak |u| applied"),
                  ("peak_u_cmd", "peak |u| commanded"), ("time_at_limit_pct", "time at limit %"))


@dataclass(frozen=True)
class ControllerChoice:
    """One controller of the comparison.

    Attributes
    ----------
    name : str
        Label in the legend, the table and summary.json.
    make : callable
        ``make(ctx, lin, cond_name) -> controller or None``: builds the
        controller for the linear model ``lin`` at the named Table 1 condition.
        A ``ValueError`` (a pair the design refuses) is reported, not plotted.
    """

    name: str
    make: Callable[[ReportContext, LinearModel, str], Any]


def lead_lag_choice(output: str, input: str) -> ControllerChoice:
    """The residue-phase lead-lag of ``owpp_model`` on one pair."""
    return ControllerChoice(f"lead-lag residue {output}→{input}",
                            lambda ctx, lin, cond: design_lead_lag(lin, input, output))


def optimised_choice(output: str, input: str) -> ControllerChoice:
    """The optimised lead-lag (``tune_lead_lag``: largest smallest closed-loop damping) on one pair."""
    return ControllerChoice(f"lead-lag optimised {output}→{input}",
                            lambda ctx, lin, cond: tune_lead_lag([lin], input, output))


def pss_choice(signal: str = "omega") -> ControllerChoice:
    """The conventional PSS on Upss (``design_pss``, ζ target 0.15)."""
    return ControllerChoice(f"PSS {signal}→Upss", lambda ctx, lin, cond: design_pss(lin, signal))


def neural_choice(output: str, input: str) -> ControllerChoice:
    """The pre-trained adaptive neural controller on one pair.

    Weights come from ``pretrained_controller`` with ``save=False``: shipped or
    cached weights are read, a miss is pre-trained in memory, and nothing is
    written outside ``--out``. One controller per condition and pair is shared
    by every study of the report (each run starts from ``reset()``).
    """
    def make(ctx: ReportContext, lin: LinearModel, cond: str) -> Any:
        from owpp_model.controllers.pretrain import pretrained_controller

        return ctx.cached(f"neural:{cond}:{output}:{input}", lambda: pretrained_controller(
            ctx.params, lin.op, output=output, input=input, save=False))

    return ControllerChoice(f"neural {output}→{input}", make)


CONTROLLERS: tuple[ControllerChoice, ...] = (
    ControllerChoice("none", lambda ctx, lin, cond: None),
    pss_choice("omega"),
    *(lead_lag_choice(y, u) for y, u in PAIRS),
    *(optimised_choice(y, u) for y, u in PAIRS),
    *(neural_choice(y, u) for y, u in PAIRS),
)
"""The controllers overlaid on every page, in legend order (the one place to add one)."""


@dataclass(frozen=True)
class Study:
    """One disturbance study: page key, title, condition, scenario factory, linear model or not."""

    key: str
    title: str
    cond_name: str
    scenario: Callable[[], Scenario]
    linear: bool = False


STUDIES: tuple[Study, ...] = (
    Study("linear_study", "Linear model, light: ΔM2 = 0.01 at 0 s, ΔPw = 0.1 at 5 s", "light",
          S.paper_linear, True),
    Study("linear_study_nl", "Same disturbances on the nonlinear model, light", "light", S.paper_linear),
    Study("nonlinear_heavy", "Nonlinear, heavy: ΔPm = 0.05 at 0 s, 7-cycle fault at the infinite bus "
          "at 10 s", "heavy", S.paper_nonlinear_heavy),
    Study("step_M2", "ΔM2 = 0.01 pu alone (nonlinear, light)", "light", S.step_M2),
    Study("step_Pw", "ΔPw = 0.1 pu alone (nonlinear, light)", "light", S.step_Pw),
    Study("step_Pm", "ΔPm = 0.05 pu alone (nonlinear, heavy)", "heavy", S.step_Pm),
    Study("fault", "7-cycle fault at the infinite bus alone (nonlinear, heavy)", "heavy",
          lambda: S.fault("infinite_bus", 7.0, t=1.0, t_end=15.0)),
)
"""The paper's four disturbances and its two combined studies."""

QUICK_STUDIES: tuple[str, ...] = ("linear_study", "nonlinear_heavy")
"""The studies run with ``--quick``."""

_CONDITIONS: dict[str, OperatingConditions] = {"light": LIGHT, "heavy": HEAVY}


def run_study(ctx: ReportContext, study: Study, controllers: Sequence[ControllerChoice] = CONTROLLERS
              ) -> dict[str, SimResult | str]:
    """Simulate ``study`` once per controller: name -> result, or the reason it was not designed."""
    op = solve_operating_point(ctx.params, _CONDITIONS[study.cond_name], ctx.options)
    lin = linearize(op)
    runs: dict[str, SimResult | str] = {}
    for choice in controllers:
        try:
            ctrl = choice.make(ctx, lin, study.cond_name)
        except ValueError as e:
            runs[choice.name] = f"not designed: {e}"
            continue
        if ctrl is not None:
            ctrl.reset()
        sc = study.scenario()
        runs[choice.name] = simulate_linear(lin, sc, ctrl) if study.linear else simulate(
            op, sc, ctrl)
    return runs


_SIGNALS = (("delta", "rotor angle δ", "deg", 180 / math.pi), ("omega", "speed deviation Δω", "pu", 1.0),
            ("Pe", "SG power Pe", "pu", 1.0),
            ("u", "control signal u: applied (solid), commanded (dotted)", "input unit", 1.0))
"""(signal, panel title, unit, scale from the simulator's unit) of the time figure."""


def headroom_html(op: Any, inputs: Sequence[str] = ("M2", "Upss")) -> str:
    """The actuators' value and headroom (down, up) at the point, with the warning sentence."""
    rows = []
    for name in inputs:
        down, up = headroom(op, name)
        warn = headroom_warning(op, name, *((-0.05, 0.1) if name == "Upss" else (-0.1, 0.1)))
        rows.append(f"<tr><td>{name}</td><td>{op.u[name]:.4g}</td><td>{down:.3g}</td>"
                    f"<td>{up:.3g}</td><td>{html.escape(warn or 'enough room both ways')}</td></tr>")
    return ("<table><tr><th>actuator</th><th>value</th><th>down-headroom</th><th>up-headroom</th>"
            f"<th>note</th></tr>{''.join(rows)}</table>")


def _label(name: str, r: SimResult) -> str:
    return name if r.status == "ok" else f"{name} ({r.status.replace('_', ' ')} at {r.t[-1]:.2f} s)"


def time_figure(runs: dict[str, SimResult | str], title: str) -> dict[str, Any]:
    """δ, Δω, Pe and u of every run, 2 x 2 panels (the dashboard's time-series builder)."""
    sims = {name: r for name, r in runs.items() if not isinstance(r, str)}
    colors = {_label(n, r): PALETTE[k % len(PALETTE)] for k, (n, r) in enumerate(runs.items())
              if not isinstance(r, str)}
    specs = [time_series_figure(t, unit, {_label(n, r): (r.t, r.y[sig] * scale) for n, r in sims.items()},
                                colors) for sig, t, unit, scale in _SIGNALS]
    cmd = time_series_figure("", "", {_label(n, r) + " commanded": (r.t, r.y["u_cmd"])
                                      for n, r in sims.items()},
                             {k + " commanded": c for k, c in colors.items()})
    for tr in cmd["data"]:
        tr["line"] = {**tr.get("line", {}), "dash": "dot"}
        tr["showlegend"] = False
    specs[-1]["data"] = [*specs[-1]["data"], *cmd["data"]]
    fig = panels(specs, cols=2, shared_x=True, height=620, title=title)
    fig["layout"]["legend"] = {"orientation": "h", "y": -0.12}
    fig["layout"]["margin"]["t"] = 70
    return fig


def _fmt(v: float | None) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if math.isinf(v):
        return "not settled"
    return f"{v:.4g}"


def metrics_html(runs: dict[str, SimResult | str]) -> str:
    """The runs' metrics as an HTML table (failed designs and lost runs say why)."""
    head = "".join(f"<th>{html.escape(c)}</th>" for _, c in METRIC_COLUMNS)
    rows = []
    for name, r in runs.items():
        if isinstance(r, str):
            rows.append(f"<tr><td>{html.escape(name)}</td><td colspan='{len(METRIC_COLUMNS) + 1}'>"
                        f"{html.escape(r)}</td></tr>")
            continue
        if r.status != "ok":
            cells = f"<td colspan='{len(METRIC_COLUMNS)}'>{html.escape(r.message)}</td>"
        else:
            cells = "".join(f"<td>{_fmt(r.metrics[k])}</td>" for k, _ in METRIC_COLUMNS)
        rows.append(f"<tr><td>{html.escape(name)}</td><td>{r.status}</td>{cells}</tr>")
    return f"<table><tr><th>controller</th><th>status</th>{head}</tr>{''.join(rows)}</table>"


def _summary(runs: dict[str, SimResult | str]) -> dict[str, Any]:
    return {name: ({"error": r} if isinstance(r, str) else
                   {"status": r.status, "message": r.message, "metrics": r.metrics,
                    "t_end": float(r.t[-1]) if r.t.size else 0.0})
            for name, r in runs.items()}


def _lowest_itae(summary: dict[str, dict[str, Any]]) -> dict[str, str | None]:
    best = {}
    for key, runs in summary.items():
        ok = {n: r["metrics"]["itae_omega"] for n, r in runs.items()
              if "metrics" in r and r["status"] == "ok" and np.isfinite(r["metrics"]["itae_omega"])}
        best[key] = min(ok, key=ok.get) if ok else None
    return best


_INTRO = ("<p>Controllers designed on the linear model at this operating point (PSS on Δω and "
          "lead-lag residue: <code>design_pss</code> / <code>design_lead_lag</code>, target ζ = 0.15, "
          "the optimiser at the target where the residue design misses; lead-lag optimised: "
          "<code>tune_lead_lag</code>; neural: pre-trained identifier and controller, learning "
          "online). The control signal is drawn twice: what reached the actuator (applied, "
          "solid) and what the controller asked for (commanded, dotted); they differ where the "
          "actuator's headroom or the controller's limit clips.</p>")


def section_time_domain(ctx: ReportContext, controllers: Sequence[ControllerChoice] = CONTROLLERS,
                        studies: Sequence[Study] = STUDIES) -> SectionResult:
    """The paper's four disturbances and its two combined studies, every controller overlaid."""
    files, summary, tables = [], {}, {}
    for st in studies:
        if ctx.quick and st.key not in QUICK_STUDIES:
            continue
        ctx.log(f"  simulating {st.key} ...")
        runs = run_study(ctx, st, controllers)
        tables[st.key] = metrics_html(runs)
        op = solve_operating_point(ctx.params, _CONDITIONS[st.cond_name], ctx.options)
        intro = _INTRO + f"<h3>Actuator headroom at the {st.cond_name} point</h3>" + headroom_html(op)
        files.append(ctx.write_page(f"time_{st.key}", st.title, [time_figure(runs, st.title)],
                                    intro=intro, tables=[tables[st.key]]))
        summary[st.key] = _summary(runs)
    overview = [f"<h2><a href='time_{st.key}.html'>{html.escape(st.title)}</a></h2>" + tables[st.key]
                for st in studies if st.key in tables]
    files.insert(0, ctx.write_page(
        "time_domain", "Time responses: none vs lead-lag vs neural", [],
        intro="<p>Metrics of every study; each heading links to its overlaid traces.</p>",
        tables=overview))
    best = _lowest_itae(summary)
    summary["lowest_itae"] = best
    return SectionResult(files, summary, caption="Lowest ITAE of Δω per study: " + "; ".join(
        f"{k}: {v}" for k, v in best.items()))
