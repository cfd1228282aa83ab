"""Time-domain sections of ``owpp-report``: the paper's disturbances with and
without damping controllers (registered into :data:`owpp_model.report.SECTIONS`).

Each page overlays: no controller, the lead-lag on δ→M2 and on Vt→M2 and the
adaptive neural controller on the same pairs, with a metrics table. Runs that
lose synchronism are drawn up to the pole slip and marked as such.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from . import scenarios as S
from .controllers.lead_lag import design_lead_lag
from .equilibrium import solve_operating_point
from .linear import LinearModel, linearize
from .params import HEAVY, LIGHT, OperatingConditions
from .report import ReportContext, SectionResult, register_section
from .scenarios import Scenario
from .simulate import SimResult, simulate, simulate_linear

PAIRS: tuple[tuple[str, str], ...] = (("delta", "M2"), ("Vt", "M2"))
"""(output, input) pairs the paper compares."""

METRIC_COLUMNS = (("overshoot_pct", "overshoot %"), ("peak_ddelta_deg", "peak |Δδ| °"),
                  ("peak_domega", "peak |Δω| pu"),
                  ("settling_time_s", "2 % settling s"), ("itae_omega", "ITAE Δω"),
                  ("zeta_est", "ζ from response"), ("peak_u", "peak |u|"))

Factory = Callable[[LinearModel], Any]


def controller_factories(ctx: ReportContext, cond_name: str) -> dict[str, Factory | None]:
    """Controllers compared on every page: name -> ``f(lin) -> controller`` (None = no controller)."""
    out: dict[str, Factory | None] = {"none": None}
    for y, u in PAIRS:
        out[f"lead-lag {y}→{u}"] = lambda lin, y=y, u=u: design_lead_lag(lin, u, y)
    for y, u in PAIRS:
        out[f"neural {y}→{u}"] = lambda lin, y=y, u=u: _neural(ctx, lin, u, y, cond_name)
    return out


def _neural(ctx: ReportContext, lin: LinearModel, u: str, y: str, cond_name: str) -> Any:
    from .controllers.neural import NeuralDampingController
    from .controllers.pretrain import pretrained_controller

    return ctx.cached(f"neural:{cond_name}:{y}:{u}", lambda: pretrained_controller(
        ctx.params, lin.op, output=y, input=u, cls=NeuralDampingController))


def _run(ctx: ReportContext, cond: OperatingConditions, cond_name: str, sc: Scenario,
         linear: bool) -> dict[str, SimResult | str]:
    op = solve_operating_point(ctx.params, cond, ctx.options)
    lin = linearize(ctx.params, op)
    runs: dict[str, SimResult | str] = {}
    for name, make in controller_factories(ctx, cond_name).items():
        try:
            ctrl = make(lin) if make else None
        except ValueError as e:   # a pair the design refuses is reported, not plotted
            runs[name] = f"not designed: {e}"
            continue
        if ctrl is not None and hasattr(ctrl, "reset"):
            ctrl.reset()
        runs[name] = simulate_linear(lin, sc, ctrl) if linear else simulate(ctx.params, op, sc, ctrl)
    return runs


def _figure(runs: dict[str, SimResult | str], title: str) -> Any:
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=2, cols=2, shared_xaxes=True, subplot_titles=(
        "rotor angle δ (deg)", "speed deviation Δω (pu)", "SG power Pe (pu)", "control signal u"))
    palette = ("#444444", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd")
    for k, (name, r) in enumerate(runs.items()):
        if isinstance(r, str):
            continue
        label = name if r.status == "ok" else f"{name} ({r.status.replace('_', ' ')} at {r.t[-1]:.2f} s)"
        for (row, col), sig, scale in (((1, 1), "delta", 180 / math.pi), ((1, 2), "omega", 1.0),
                                       ((2, 1), "Pe", 1.0), ((2, 2), "u", 1.0)):
            fig.add_scatter(x=r.t, y=r.y[sig] * scale, name=label, legendgroup=name,
                            showlegend=(row, col) == (1, 1), line={"color": palette[k % 6], "width": 1.5},
                            row=row, col=col)
    fig.update_xaxes(title_text="t (s)", row=2)
    fig.update_layout(title=title, height=620, legend={"orientation": "h", "y": -0.12})
    return fig


def _table(runs: dict[str, SimResult | str]) -> str:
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


def _fmt(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if math.isinf(v):
        return "not settled"
    return f"{v:.4g}"


def _summary(runs: dict[str, SimResult | str]) -> dict[str, Any]:
    return {name: ({"error": r} if isinstance(r, str) else
                   {"status": r.status, "message": r.message, "metrics": r.metrics,
                    "t_end": float(r.t[-1]) if r.t.size else 0.0})
            for name, r in runs.items()}


STUDIES: tuple[tuple[str, str, OperatingConditions, Callable[[], Scenario], bool], ...] = (
    ("linear_study", "Linear model, light: ΔM2 = 0.01 at 0 s, ΔPw = 0.1 at 5 s", LIGHT,
     S.paper_linear, True),
    ("linear_study_nl", "Same disturbances on the nonlinear model, light", LIGHT, S.paper_linear, False),
    ("nonlinear_heavy", "Nonlinear, heavy: ΔPm = 0.05 at 0 s, 7-cycle fault at the infinite bus at 10 s",
     HEAVY, S.paper_nonlinear_heavy, False),
    ("step_M2", "ΔM2 = 0.01 pu alone (nonlinear, light)", LIGHT, S.step_M2, False),
    ("step_Pw", "ΔPw = 0.1 pu alone (nonlinear, light)", LIGHT, S.step_Pw, False),
    ("step_Pm", "ΔPm = 0.05 pu alone (nonlinear, heavy)", HEAVY, S.step_Pm, False),
    ("fault", "7-cycle fault at the infinite bus alone (nonlinear, heavy)", HEAVY,
     lambda: S.fault("infinite_bus", 7.0, t=1.0, t_end=15.0), False),
)
"""(key, title, condition, scenario factory, linear?) of the time-domain studies."""


@register_section("time_domain", "Time responses: none vs lead-lag vs neural (paper Section 5)")
def section_time_domain(ctx: ReportContext) -> SectionResult:
    """The paper's four disturbances and its two combined studies, every controller overlaid."""
    files, summary, tables = [], {}, {}
    for key, title, cond, make_sc, linear in STUDIES:
        if ctx.quick and key not in ("linear_study", "nonlinear_heavy"):
            continue
        cond_name = "light" if cond is LIGHT else "heavy"
        ctx.log(f"  simulating {key} ...")
        runs = _run(ctx, cond, cond_name, make_sc(), linear)
        tables[key] = _table(runs)
        files.append(ctx.write_page(f"time_{key}", title, [_figure(runs, title)],
                                    intro="<p>Controllers designed on the linear model at this "
                                    "operating point (lead-lag: residue phase compensation, target "
                                    "ζ = 0.15; neural: pre-trained identifier and controller, "
                                    "learning online).</p>", tables=[tables[key]]))
        summary[key] = _summary(runs)
    overview = [f"<h2><a href='time_{key}.html'>{html.escape(title)}</a></h2>" + tables[key]
                for key, title, *_ in STUDIES if key in tables]
    files.insert(0, ctx.write_page(
        "time_domain", "Time responses: none vs lead-lag vs neural", [],
        intro="<p>Metrics of every study; each heading links to its overlaid traces.</p>",
        tables=overview))
    best = {}
    for key, runs in summary.items():
        ok = {n: r["metrics"]["itae_omega"] for n, r in runs.items()
              if "metrics" in r and r["status"] == "ok" and np.isfinite(r["metrics"]["itae_omega"])}
        best[key] = min(ok, key=ok.get) if ok else None
    summary["lowest_itae"] = best
    return SectionResult(files, summary, caption="Lowest ITAE of Δω per study: " + "; ".join(
        f"{k}: {v}" for k, v in best.items()))
