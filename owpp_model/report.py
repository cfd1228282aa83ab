"""``owpp-report``: regenerate the paper's input-output selection results.

Writes, into ``--out DIR``, one self-contained HTML page per section (plotly
with plotly.js embedded, so no network is needed to view them), an
``index.html`` linking them and ``summary.json`` with every number drawn.

Sections are registered functions ``f(ctx: ReportContext) -> SectionResult``
(see :data:`SECTIONS` and :func:`register_section`); time-domain sections
(simulations, controllers) are added the same way without touching the rest::

    @register_section("sim", "Nonlinear fault simulation")
    def _sim(ctx: ReportContext) -> SectionResult:
        ...
        return SectionResult(files=[ctx.write_page("sim", title, [fig])], summary={...})

Usage::

    owpp-report --out report/            # everything (about 2 s)
    owpp-report --out /tmp/r --quick     # fewer sweep points
    owpp-report --out /tmp/r --only fig9,fig10
    owpp-report --list
"""

from __future__ import annotations

import argparse
import dataclasses
import html
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from .equilibrium import solve_operating_point
from .jsonsafe import json_safe
from .linear import LinearModel, linearize
from .modal import ModalAnalysis, modal_analysis
from .params import HEAVY, LIGHT, ModelOptions, OperatingConditions, SystemParams
from .selection import PBHMeasures, pbh_measures, rank_pairs, rescale, scaling_demo
from .sweep import SweepResult, sweep, wind_ramp

CONDITIONS: dict[str, OperatingConditions] = {"light": LIGHT, "heavy": HEAVY}
"""Table 1 operating conditions the figures are drawn for."""

OPTION_VARIANTS: dict[str, ModelOptions] = {
    "machine frame, constant-power wind": ModelOptions(),
    "network frame, constant-power wind": ModelOptions(converter_frame="network"),
    "machine frame, constant-impedance wind": ModelOptions(wind_model="constant_impedance"),
    "network frame, constant-impedance wind": ModelOptions(converter_frame="network",
                                                           wind_model="constant_impedance"),
}
"""The two model options that change the ranking, in all four combinations."""

P_SWEEP_WIND: dict[str, OperatingConditions] = {
    **CONDITIONS, "low wind": OperatingConditions(P=0.4, Vt=1.0, Pw=0.3, Qw=0.03)}
"""Wind conditions of the SG-loading sweeps; the low-wind one reaches nominal SG loading."""
P_SWEEP_MAX = 1.2
"""Upper end of the SG-loading sweeps, pu (P = 0 ... P_SWEEP_MAX)."""

ZERO_TOL = 1e-9
"""Measures below this are drawn as structural zeros. For an input with b_i = 0 the
paper's measure is σ_min(λI - A), which is round-off: about eps ||A|| ≈ 1e-12 here
(||A|| ≈ 1e4 from KA/TA); every genuine measure of this model is above 1e-6."""

_PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
            "#7f7f7f", "#bcbd22", "#17becf")


def _color(names: Sequence[str], name: str) -> str:
    return _PALETTE[list(names).index(name) % len(_PALETTE)]


@dataclass
class ReportContext:
    """Everything a section needs: where to write, what model, shared results.

    Attributes
    ----------
    out : Path
        Output directory (exists).
    params : SystemParams
    options : ModelOptions
        The base model options of the report.
    quick : bool
        Fewer sweep points (for tests and a fast look).
    n_sweep : int
        Points per sweep.
    plotlyjs : {"inline", "directory"}
        Embed plotly.js in every page, or write ``plotly.min.js`` once beside them.
    cache : dict
        Results shared between sections (e.g. a sweep drawn twice); use :meth:`cached`.
    log : callable
        ``log(message)`` for progress lines.
    """

    out: Path
    params: SystemParams = field(default_factory=SystemParams)
    options: ModelOptions = field(default_factory=ModelOptions)
    quick: bool = False
    n_sweep: int = 101
    plotlyjs: str = "inline"
    cache: dict[str, Any] = field(default_factory=dict)
    log: Callable[[str], None] = print

    def cached(self, key: str, make: Callable[[], Any]) -> Any:
        """``make()`` once per report, shared by every section asking for ``key``."""
        if key not in self.cache:
            self.cache[key] = make()
        return self.cache[key]

    def point(self, cond: OperatingConditions, options: ModelOptions | None = None
              ) -> tuple[LinearModel, ModalAnalysis, PBHMeasures]:
        """Linear model, modes and EM-mode measures at one operating point."""
        o = options or self.options
        key = f"point:{cond!r}:{o!r}"

        def make() -> tuple[LinearModel, ModalAnalysis, PBHMeasures]:
            lin = linearize(self.params, solve_operating_point(self.params, cond, o))
            modes = modal_analysis(lin)
            return lin, modes, pbh_measures(lin, modes.em, modes)

        return self.cached(key, make)

    def write_page(self, name: str, title: str, figures: Sequence[Any], intro: str = "",
                   tables: Sequence[str] = ()) -> str:
        """Write ``name.html`` with the figures (plotly) and HTML tables; returns the file name."""
        parts = []
        if self.plotlyjs == "directory" and figures and not (self.out / "plotly.min.js").exists():
            from plotly.offline import get_plotlyjs

            (self.out / "plotly.min.js").write_text(get_plotlyjs(), encoding="utf-8")
        for k, fig in enumerate(figures):
            if self.plotlyjs == "inline":
                js: bool | str = k == 0
            else:
                js = "directory" if k == 0 else False
            parts.append(fig.to_html(full_html=False, include_plotlyjs=js,
                                     default_height="560px"))
        body = "\n".join(parts) + "\n".join(tables)
        page = _PAGE.format(title=html.escape(title), intro=intro, body=body)
        fname = f"{name}.html"
        (self.out / fname).write_text(page, encoding="utf-8")
        return fname


@dataclass
class SectionResult:
    """What a section produced.

    Attributes
    ----------
    files : list of str
        Pages written (relative to the output directory).
    summary : dict
        JSON-serialisable numbers, stored under the section's key in summary.json.
    caption : str
        One or two sentences for index.html (HTML allowed).
    """

    files: list[str]
    summary: dict[str, Any]
    caption: str = ""


@dataclass(frozen=True)
class Section:
    """A registered report section."""

    key: str
    title: str
    func: Callable[[ReportContext], SectionResult]


SECTIONS: list[Section] = []
"""The report's sections in order; :func:`register_section` appends."""


def register_section(key: str, title: str) -> Callable[[Callable[[ReportContext], SectionResult]],
                                                       Callable[[ReportContext], SectionResult]]:
    """Decorator adding ``f(ctx) -> SectionResult`` to :data:`SECTIONS` under ``key``."""

    def deco(func: Callable[[ReportContext], SectionResult]) -> Callable[[ReportContext], SectionResult]:
        if any(s.key == key for s in SECTIONS):
            raise ValueError(f"report section {key!r} is already registered")
        SECTIONS.append(Section(key, title, func))
        return func

    return deco


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>body{{font-family:sans-serif;max-width:1200px;margin:1em auto;padding:0 1em}}
table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #ccc;padding:2px 8px;
text-align:right}}th{{background:#f4f4f4}}td:first-child,th:first-child{{text-align:left}}</style>
</head><body><p><a href="index.html">&larr; index</a></p><h1>{title}</h1>
{intro}
{body}
</body></html>
"""


# --------------------------------------------------------------------------- helpers


def _point_summary(lin: LinearModel, modes: ModalAnalysis, meas: PBHMeasures,
                   cond: OperatingConditions) -> dict[str, Any]:
    k = modes.em_index
    d = meas.as_dict()
    d.update(conditions=dataclasses.asdict(cond), em_damping=float(modes.damping[k]),
             em_freq_hz=float(modes.freq_hz[k]),
             operating_point={kk: float(v) for kk, v in lin.op.u.items()})
    return d


def _fmt(v: float) -> str:
    return "0" if abs(v) < ZERO_TOL else f"{v:.3g}"


def _bar_panel(fig: Any, row: int, names: Sequence[str], values: dict[str, np.ndarray],
               ytitle: str) -> None:
    """Grouped log-scale bars (one group per condition); structural zeros labelled."""
    import plotly.graph_objects as go

    colors = {"light": "#1f77b4", "heavy": "#d62728"}
    for cname, vals in values.items():
        vals = np.asarray(vals, float)
        shown = np.where(vals < ZERO_TOL, np.nan, vals)
        fig.add_trace(go.Bar(x=list(names), y=shown, name=cname, legendgroup=cname,
                             showlegend=row == 1, marker_color=colors.get(cname),
                             text=[_fmt(v) for v in vals], textposition="outside",
                             hovertemplate="%{x}: %{text}<extra>" + cname + "</extra>"),
                      row=row, col=1)
    fig.update_yaxes(type="log", title_text=ytitle, row=row, col=1)
    yref = "y domain" if row == 1 else f"y{row} domain"
    xref = "x" if row == 1 else f"x{row}"
    for k, name in enumerate(names):
        zero = [c for c, vals in values.items() if abs(float(np.asarray(vals)[k])) < ZERO_TOL]
        if zero:
            label = "= 0" if len(zero) == len(values) else " & ".join(zero) + " = 0"
            fig.add_annotation(x=name, y=0.08, xref=xref, yref=yref, text=label, showarrow=False,
                               font={"color": "#555"})


def _measure_figure(kind: str, ctx: ReportContext) -> tuple[Any, dict[str, Any]]:
    from plotly.subplots import make_subplots

    pts = {c: ctx.point(cond) for c, cond in CONDITIONS.items()}
    meas0 = next(iter(pts.values()))[2]
    if kind == "ctrl":
        names = meas0.inputs
        jw = meas0.outputs.index("omega")
        panels = [
            ("σ_min([λI−A, b_i]) (paper)", {c: m.controllability for c, (_, _, m) in pts.items()}),
            ("|w b_i| / (‖w‖‖b_i‖)", {c: m.ctrl_geom for c, (_, _, m) in pts.items()}),
            ("|R(ω, i)| (1/s per unit input)", {c: np.abs(m.residues[jw]) for c, (_, _, m) in pts.items()}),
        ]
        title = "Fig. 9: controllability of the EM mode through each input"
    else:
        names = meas0.outputs
        iM = meas0.inputs.index("M2")
        panels = [
            ("σ_min([λI−A; c_j]) (paper)", {c: m.observability for c, (_, _, m) in pts.items()}),
            ("|c_j v| / (‖c_j‖‖v‖)", {c: m.obs_geom for c, (_, _, m) in pts.items()}),
            ("|R(j, M2)| (output unit per unit M2 per s)",
             {c: np.abs(m.residues[:, iM]) for c, (_, _, m) in pts.items()}),
        ]
        title = "Fig. 10: observability of the EM mode through each output"
    fig = make_subplots(rows=3, cols=1, shared_xaxes=True, vertical_spacing=0.06,
                        subplot_titles=[p[0] for p in panels])
    for r, (_title, vals) in enumerate(panels, start=1):
        _bar_panel(fig, r, names, vals, ("σ_min", "cosine", "|R|")[r - 1])
    em = "; ".join(f"{c}: λ = {m.em.real:.3f} {m.em.imag:+.3f}j 1/s, ζ = {m.damping[m.em_index]:.3f}"
                   for c, (_, m, _) in pts.items())
    fig.update_layout(title=f"{title}<br><sub>{_opts_text(ctx.options)}<br>{em}<br>"
                      "'= 0': exactly zero up to round-off (cannot be drawn on a log axis)</sub>",
                      barmode="group", height=980, margin={"t": 175})
    summary = {c: _point_summary(lin, m, meas, CONDITIONS[c]) for c, (lin, m, meas) in pts.items()}
    return fig, summary


_DEG = math.pi / 180.0


def _order(names: Sequence[str], values: Sequence[float]) -> list[str]:
    """Names sorted by descending value, structural zeros left out."""
    v = np.asarray(values, float)
    return [names[i] for i in np.argsort(-v, kind="stable") if v[i] >= ZERO_TOL]


def _opts_text(o: ModelOptions) -> str:
    return (f"converter angles in the {o.converter_frame} frame, {o.wind_model.replace('_', '-')} "
            f"wind farm, inverter holds {o.inverter_target.replace('_', ' ')}")


def _infeasible_spans(sw: SweepResult) -> list[tuple[float, float, str]]:
    """Contiguous runs of infeasible points as (x_start, x_end, first message)."""
    spans: list[tuple[float, float, str]] = []
    k = 0
    n = len(sw)
    while k < n:
        if sw.feasible[k]:
            k += 1
            continue
        j = k
        while j + 1 < n and not sw.feasible[j + 1]:
            j += 1
        spans.append((float(sw.x[k]), float(sw.x[j]), sw.errors[k]))
        k = j + 1
    return spans


def _mark_infeasible(fig: Any, sw: SweepResult, rows: Sequence[int]) -> None:
    import plotly.graph_objects as go

    for x0, x1, msg in _infeasible_spans(sw):
        pad = 0.5 * (sw.x[1] - sw.x[0]) if len(sw) > 1 else 0.01
        for r in rows:
            fig.add_vrect(x0=x0 - pad, x1=x1 + pad, fillcolor="#bbbbbb", opacity=0.35,
                          line_width=0, row=r, col=1)
        fig.add_trace(go.Scatter(x=[0.5 * (x0 + x1)], y=[0], mode="markers",
                                 marker={"symbol": "x", "color": "black", "size": 10},
                                 name="infeasible", showlegend=False,
                                 hovertext=[html.escape(msg)], hoverinfo="text"), row=rows[-1], col=1)


def _sweep_figure(sw: SweepResult, title: str) -> Any:
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=4, cols=1, shared_xaxes=True, vertical_spacing=0.05,
                        subplot_titles=["controllability σ_min per input (paper)",
                                        "observability σ_min per output (paper)",
                                        "|R(ω, i)| per input (state-coordinate free)",
                                        "EM mode damping ratio ζ (%) and frequency (Hz)"])
    for i, name in enumerate(sw.inputs):
        y = np.where(sw.controllability[:, i] < ZERO_TOL, np.nan, sw.controllability[:, i])
        fig.add_trace(go.Scatter(x=sw.x, y=y, mode="lines", name=name, legendgroup="in",
                                 line={"color": _color(sw.inputs, name)}), 1, 1)
    for j, name in enumerate(sw.outputs):
        fig.add_trace(go.Scatter(x=sw.x, y=sw.observability[:, j], mode="lines", name=name,
                                 legendgroup="out",
                                 line={"dash": "dot", "color": _color(sw.outputs, name)}), 2, 1)
    jw = sw.outputs.index("omega")
    for i, name in enumerate(sw.inputs):
        r = np.abs(sw.residues[:, jw, i])
        fig.add_trace(go.Scatter(x=sw.x, y=np.where(r < ZERO_TOL, np.nan, r), mode="lines",
                                 name=f"|R(ω,{name})|", legendgroup="in", showlegend=False,
                                 line={"color": _color(sw.inputs, name)}), 3, 1)
    fig.add_trace(go.Scatter(x=sw.x, y=100 * sw.em_damping, name="EM ζ (%)", mode="lines+markers",
                             marker={"size": 4}, line={"color": "black"}), 4, 1)
    fig.add_trace(go.Scatter(x=sw.x, y=sw.em_freq_hz, name="EM f (Hz)", mode="lines",
                             line={"dash": "dash", "color": "#555"}), 4, 1)
    for r in (1, 2, 3):
        fig.update_yaxes(type="log", row=r, col=1)
    _mark_infeasible(fig, sw, rows=[1, 2, 3, 4])
    fig.update_xaxes(title_text=f"{sw.axis} (pu)", row=4, col=1)
    nbad = int((~sw.feasible).sum())
    fig.update_layout(title=f"{title}<br><sub>{len(sw)} points, {nbad} infeasible (grey, hover the "
                      "x for the reason); inputs with exactly zero measure are not drawn</sub>",
                      height=1150, margin={"t": 100})
    return fig


def _sweep_summary(sw: SweepResult) -> dict[str, Any]:
    return sw.as_dict()


# --------------------------------------------------------------------------- sections


@register_section("fig9", "Fig. 9: controllability per input (light and heavy)")
def section_fig9(ctx: ReportContext) -> SectionResult:
    """Paper's Fig. 9: the EM mode's controllability through each input."""
    fig, summary = _measure_figure("ctrl", ctx)
    f = ctx.write_page("fig9", "Fig. 9: controllability of the EM mode", [fig],
                       intro="<p>Table 1 conditions; σ_min is the paper's measure, the cosine and "
                       "the residue are the scale-aware ones (docs/selection.md).</p>")
    light = summary["light"]
    order = sorted(zip(light["inputs"], light["controllability"], strict=True), key=lambda t: -t[1])
    return SectionResult([f], summary, caption="Light-condition ranking by σ_min: "
                         + " &gt; ".join(f"{n} ({_fmt(v)})" for n, v in order))


@register_section("fig10", "Fig. 10: observability per output (light and heavy)")
def section_fig10(ctx: ReportContext) -> SectionResult:
    """Paper's Fig. 10: the EM mode's observability through each output."""
    fig, summary = _measure_figure("obs", ctx)
    f = ctx.write_page("fig10", "Fig. 10: observability of the EM mode", [fig])
    light = summary["light"]
    order = sorted(zip(light["outputs"], light["observability"], strict=True), key=lambda t: -t[1])
    return SectionResult([f], summary, caption="Light-condition ranking by σ_min: "
                         + " &gt; ".join(f"{n} ({_fmt(v)})" for n, v in order))


@register_section("options", "Model options: converter frame and wind-farm model")
def section_options(ctx: ReportContext) -> SectionResult:
    """The paper's measure under the four combinations of the two options that matter."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=2, cols=1, subplot_titles=[f"{c} condition" for c in CONDITIONS],
                        vertical_spacing=0.12)
    summary: dict[str, Any] = {}
    for r, (cname, cond) in enumerate(CONDITIONS.items(), start=1):
        summary[cname] = {}
        for vname, o in OPTION_VARIANTS.items():
            lin, modes, meas = ctx.point(cond, o)
            vals = np.asarray(meas.controllability)
            fig.add_trace(go.Bar(x=list(meas.inputs), y=np.where(vals < ZERO_TOL, np.nan, vals),
                                 name=vname, legendgroup=vname, showlegend=r == 1,
                                 marker_color=_color(list(OPTION_VARIANTS), vname),
                                 text=[_fmt(v) for v in vals], textposition="outside"), r, 1)
            k = modes.em_index
            # The same measure with the converter angles in degrees, and with ω in rad/s:
            # the paper does not state its units, and the ranking depends on them.
            m_deg = pbh_measures(rescale(lin, inputs={"delta1": _DEG, "delta2": _DEG}), modes.em)
            m_rad = pbh_measures(rescale(lin, outputs={"omega": ctx.params.omega0}), modes.em)
            summary[cname][vname] = {
                "options": dataclasses.asdict(o), "em": [modes.em.real, modes.em.imag],
                "em_damping": float(modes.damping[k]), "em_freq_hz": float(modes.freq_hz[k]),
                "inputs": list(meas.inputs), "controllability": vals.tolist(),
                "controllability_angles_deg": m_deg.controllability.tolist(),
                "observability": meas.observability.tolist(), "outputs": list(meas.outputs),
                "observability_omega_rad_s": m_rad.observability.tolist(),
                "ranking_inputs": _order(meas.inputs, vals),
                "ranking_inputs_angles_deg": _order(meas.inputs, m_deg.controllability),
                "ranking_outputs": _order(meas.outputs, meas.observability),
                "ranking_outputs_omega_rad_s": _order(meas.outputs, m_rad.observability),
                "best_pair_paper": list(rank_pairs(meas, by="paper").pairs[0]),
                "best_pair_paper_angles_deg": list(rank_pairs(m_deg, by="paper").pairs[0]),
                "best_pair_residue": list(rank_pairs(meas, by="residue").pairs[0]),
            }
        fig.update_yaxes(type="log", title_text="σ_min (paper)", row=r, col=1)
    fig.update_layout(barmode="group", height=900, title="Controllability σ_min under the model "
                      "options<br><sub>constant-power wind: M1, δ1, Qw are exactly zero; "
                      "constant-impedance wind gives M1 and Qw a path through |V1|</sub>")
    gt = " &gt; "
    rows = "".join(
        f"<tr><td>{html.escape(c)}</td><td>{html.escape(v)}</td>"
        f"<td>{d['em'][0]:.3f} {d['em'][1]:+.3f}j</td><td>{d['em_damping']:.4f}</td>"
        f"<td>{gt.join(d['ranking_inputs'])}</td><td>{gt.join(d['ranking_inputs_angles_deg'])}</td>"
        f"<td>{gt.join(d['ranking_outputs'][:3])} … {d['ranking_outputs'][-1]}</td>"
        f"<td>{gt.join(d['ranking_outputs_omega_rad_s'][:3])} …</td>"
        f"<td>{' → '.join(d['best_pair_paper'][::-1])}</td>"
        f"<td>{' → '.join(d['best_pair_paper_angles_deg'][::-1])}</td>"
        f"<td>{' → '.join(d['best_pair_residue'][::-1])}</td></tr>"
        for c, dd in summary.items() for v, d in dd.items())
    table = ("<table><tr><th>condition</th><th>options</th><th>EM λ (1/s)</th><th>ζ</th>"
             "<th>inputs by σ_min (rad)</th><th>inputs by σ_min (angles in degrees)</th>"
             "<th>outputs by σ_min (ω in pu)</th><th>outputs by σ_min (ω in rad/s)</th>"
             "<th>best pair, σ_min product</th><th>the same, angles in degrees</th>"
             "<th>best pair, |R|</th></tr>"
             f"{rows}</table>")
    f = ctx.write_page("options", "Model options and the ranking", [fig], tables=[table])
    return SectionResult([f], summary, caption="How the converter-angle frame and the wind-farm "
                         "model change the EM mode and the input ranking.")


def _pw_sweeps(ctx: ReportContext) -> dict[str, SweepResult]:
    def make() -> dict[str, SweepResult]:
        out = {}
        for cname, cond in CONDITIONS.items():
            pw, qw = wind_ramp(cond, ctx.n_sweep)
            out[cname] = sweep(ctx.params, cond, ctx.options, Pw=pw, Qw=qw)
        return out

    return ctx.cached("pw_sweeps", make)


def _p_sweeps(ctx: ReportContext) -> dict[str, SweepResult]:
    def make() -> dict[str, SweepResult]:
        P = np.linspace(0.0, P_SWEEP_MAX, ctx.n_sweep)
        return {cname: sweep(ctx.params, cond, ctx.options, P=P) for cname, cond in P_SWEEP_WIND.items()}

    return ctx.cached("p_sweeps", make)


@register_section("sweep_pw", "Fig. 3 sweep over the wind farm's power")
def section_sweep_pw(ctx: ReportContext) -> SectionResult:
    """Measures and EM mode while Pw (and Qw in proportion) ramps from 0 to Table 1's value."""
    sws = _pw_sweeps(ctx)
    figs = [_sweep_figure(sw, f"Fig. 3 sweep to the {c} condition: Pw 0 → {CONDITIONS[c].Pw}, "
                          f"Qw 0 → {CONDITIONS[c].Qw} pu, SG loading P = {CONDITIONS[c].P} pu")
            for c, sw in sws.items()]
    f = ctx.write_page("sweep_pw", "Fig. 3 sweep over the wind farm's power", figs)
    return SectionResult([f], {c: _sweep_summary(sw) for c, sw in sws.items()},
                         caption="The paper's algorithm: every measure along the wind ramp.")


@register_section("sweep_p", "Sweep over the SG loading")
def section_sweep_p(ctx: ReportContext) -> SectionResult:
    """Measures and EM mode over the SG's loading P at the Table 1 wind conditions."""
    sws = _p_sweeps(ctx)
    figs = [_sweep_figure(sw, f"SG loading P 0 → {P_SWEEP_MAX} pu at the {c} condition "
                          f"(Pw = {P_SWEEP_WIND[c].Pw}, Qw = {P_SWEEP_WIND[c].Qw} pu)")
            for c, sw in sws.items()]
    f = ctx.write_page("sweep_p", "Sweep over the SG loading", figs,
                       intro="<p>Grey: no steady state (the inverter's modulation index or the "
                       "line X3 limit); the reason is in summary.json and on hover.</p>")
    return SectionResult([f], {c: _sweep_summary(sw) for c, sw in sws.items()},
                         caption="Where the wind inputs' controllability goes as the SG is loaded, "
                         "and where no operating point exists.")


@register_section("root_locus", "EM-mode root locus over Pw and over the SG loading")
def section_root_locus(ctx: ReportContext) -> SectionResult:
    """The EM eigenvalue's path in the complex plane across both sweeps."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    groups = {"over Pw (wind ramp)": _pw_sweeps(ctx), "over SG loading P": _p_sweeps(ctx)}
    fig = make_subplots(rows=1, cols=2, subplot_titles=list(groups))
    summary: dict[str, Any] = {}
    for col, (gname, sws) in enumerate(groups.items(), start=1):
        for cname, sw in sws.items():
            ok = sw.feasible
            fig.add_trace(go.Scatter(
                x=sw.em.real[ok], y=sw.em.imag[ok], mode="lines+markers", name=f"{cname}, {gname}",
                marker={"color": sw.x[ok], "colorscale": "Viridis", "size": 6,
                        "cmin": 0.0, "cmax": P_SWEEP_MAX,
                        "symbol": {"light": "circle", "heavy": "diamond"}.get(cname, "square"),
                        "showscale": col == 1 and cname == "light",
                        "colorbar": {"title": "Pw or P (pu)", "x": 1.02}},
                line={"color": "#999", "width": 1},
                text=[f"{sw.axis} = {v:.3f}" for v in sw.x[ok]],
                hovertemplate="%{text}<br>λ = %{x:.4f} %{y:+.4f}j<extra></extra>"), 1, col)
            if ok.any():
                k0, k1 = np.flatnonzero(ok)[[0, -1]]
                for k, pos in ((k0, "top left"), (k1, "bottom left")):
                    fig.add_trace(go.Scatter(
                        x=[sw.em.real[k]], y=[sw.em.imag[k]], mode="text", showlegend=False,
                        text=[f"{cname}: {sw.axis}={sw.x[k]:.2f}"], textposition=pos,
                        hoverinfo="skip", textfont={"size": 10}), 1, col)
            summary.setdefault(gname, {})[cname] = {
                "axis": sw.axis, "x": json_safe(sw.x), "em_re": json_safe(sw.em.real),
                "em_im": json_safe(sw.em.imag), "feasible": sw.feasible.tolist()}
        fig.add_vline(x=0, line_dash="dash", line_color="red", row=1, col=col)
        fig.update_xaxes(title_text="Re λ (1/s)", row=1, col=col)
    fig.update_yaxes(title_text="Im λ (rad/s)", row=1, col=1)
    fig.update_layout(height=700, legend={"orientation": "h", "y": -0.15},
                      title="EM-mode root locus over the operating point "
                      f"<br><sub>{_opts_text(ctx.options)}; right of the red line = unstable</sub>")
    f = ctx.write_page("root_locus", "EM-mode root locus over the operating point", [fig])
    return SectionResult([f], summary, caption="The EM eigenvalue across the wind ramp and the "
                         "loading sweep.")


@register_section("ranking", "Input-output pairs ranked three ways")
def section_ranking(ctx: ReportContext) -> SectionResult:
    """Top pairs by the paper's σ_min product, the geometric product and the residue."""
    summary: dict[str, Any] = {}
    tables = []
    for cname, cond in CONDITIONS.items():
        _, _, meas = ctx.point(cond)
        summary[cname] = {}
        for by in ("paper", "geometric", "residue"):
            r = rank_pairs(meas, by=by)
            summary[cname][by] = {"pairs": [list(p) for p in r.pairs[:10]],
                                  "paper": r.paper[:10].tolist(), "joint": r.joint[:10].tolist(),
                                  "residue_abs": r.residue_abs[:10].tolist(),
                                  "residue_deg": r.residue_deg[:10].tolist()}
        rows = []
        for k in range(10):
            cells = []
            for by in ("paper", "geometric", "residue"):
                d = summary[cname][by]
                val = {"paper": d["paper"], "geometric": d["joint"], "residue": d["residue_abs"]}[by][k]
                cells.append(f"<td>{d['pairs'][k][1]} → {d['pairs'][k][0]}</td><td>{val:.3g}</td>")
            rows.append(f"<tr><td>{k + 1}</td>{''.join(cells)}</tr>")
        tables.append(f"<h2>{cname} condition</h2><table><tr><th>#</th><th>σ_min product</th><th></th>"
                      "<th>cosine product</th><th></th><th>|R| (pu, rad)</th><th></th></tr>"
                      + "".join(rows) + "</table>")
    f = ctx.write_page("ranking", "Input-output pairs ranked three ways", [],
                       intro="<p>Pairs are written output → input. The three criteria disagree "
                       "because each depends on a different arbitrary choice: σ_min on the units "
                       "and the state coordinates, the cosines on the state coordinates, the "
                       "residue on the units (docs/selection.md).</p>", tables=tables)
    best = {c: {by: summary[c][by]["pairs"][0] for by in summary[c]} for c in summary}
    return SectionResult([f], summary, caption="Best pair (output → input), light: " + ", ".join(
        f"{by}: {p[1]} → {p[0]}" for by, p in best["light"].items()))


CDC_VALUES: tuple[float, ...] = (1.0, 0.3, 0.1, 0.03, 0.01)
"""DC-link capacitances of the sensitivity section (the paper's is 1)."""


@register_section("dc_link", "Sensitivity to the DC-link capacitance")
def section_dc_link(ctx: ReportContext) -> SectionResult:
    """Residues |R(ω, i)| and σ_min at the light point for smaller, more realistic Cdc.

    With ``Cdc Vdc dVdc/dt = 1.5 ΔP`` the link stores ``Cdc Vdc^2 / 3`` pu·s at
    rated voltage: 1.33 s for the paper's Cdc = 1, 13 ms for Cdc = 0.01 (the
    order of real VSC-HVDC links).
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    rows: dict[str, Any] = {}
    for C in CDC_VALUES:
        p = dataclasses.replace(ctx.params, Cdc=C)
        lin = linearize(p, solve_operating_point(p, LIGHT, ctx.options))
        modes = modal_analysis(lin)
        meas = pbh_measures(lin, modes.em, modes)
        jw = meas.outputs.index("omega")
        rows[f"{C:g}"] = {
            "Cdc": C, "stored_energy_s": C * p.Vdc_ref ** 2 / 3.0,
            "em": [modes.em.real, modes.em.imag], "em_damping": float(modes.damping[modes.em_index]),
            "inputs": list(meas.inputs), "controllability": meas.controllability.tolist(),
            "residue_omega_abs": np.abs(meas.residues[jw]).tolist(),
            "ranking_residue": _order(meas.inputs, np.abs(meas.residues[jw])),
        }
    fig = make_subplots(rows=1, cols=2, subplot_titles=["|R(ω, i)| (1/s per unit input)",
                                                        "σ_min (paper)"])
    names = rows[f"{CDC_VALUES[0]:g}"]["inputs"]
    for i, name in enumerate(names):
        r = np.array([d["residue_omega_abs"][i] for d in rows.values()])
        sgm = np.array([d["controllability"][i] for d in rows.values()])
        if np.all(r < ZERO_TOL):
            continue
        for col, y in ((1, r), (2, sgm)):
            fig.add_trace(go.Scatter(x=list(CDC_VALUES), y=y, mode="lines+markers", name=name,
                                     legendgroup=name, showlegend=col == 1,
                                     line={"color": _color(names, name)}), 1, col)
    for col in (1, 2):
        fig.update_xaxes(type="log", title_text="Cdc (paper's convention; 1 = 1.33 s of storage)",
                         row=1, col=col)
        fig.update_yaxes(type="log", row=1, col=col)
    fig.update_layout(height=560, title="Light point: controllability against the DC-link "
                      f"capacitance<br><sub>{_opts_text(ctx.options)}; M1, δ1, Qw are zero "
                      "throughout (constant-power wind)</sub>")
    body = "".join(
        f"<tr><td>{d['Cdc']:g}</td><td>{1e3 * d['stored_energy_s']:.0f}</td>"
        f"<td>{d['em'][0]:.3f} {d['em'][1]:+.3f}j</td><td>{d['em_damping']:.3f}</td>"
        f"<td>{' &gt; '.join(d['ranking_residue'])}</td></tr>" for d in rows.values())
    table = ("<table><tr><th>Cdc</th><th>stored energy (ms at rated power)</th><th>EM λ (1/s)</th>"
             f"<th>ζ</th><th>inputs by |R(ω, i)|</th></tr>{body}</table>")
    f = ctx.write_page("dc_link", "Sensitivity to the DC-link capacitance", [fig], tables=[table])
    small = rows[f"{CDC_VALUES[-1]:g}"]["ranking_residue"]
    return SectionResult([f], rows, caption="The paper's Cdc stores 1.33 s of rated power; at "
                         f"Cdc = {CDC_VALUES[-1]:g} (13 ms) the residue ranking is "
                         + " &gt; ".join(small) + ".")


@register_section("scaling", "How units and state coordinates change each measure")
def section_scaling(ctx: ReportContext) -> SectionResult:
    """The numeric demonstration of docs/selection.md at the light condition."""
    lin, modes, _ = ctx.point(LIGHT)
    rows = scaling_demo(lin, modes.em, modes)
    body = "".join(
        f"<tr><td>{html.escape(r.case)}</td><td>{r.signal}</td><td>{r.sigma_min:.4g}</td>"
        f"<td>{r.bound:.4g}</td><td>{r.limit:.4g}</td><td>{r.geometric:.4g}</td>"
        f"<td>{r.residue:.4g}</td></tr>" for r in rows)
    table = ("<table><tr><th>case</th><th>signal</th><th>σ_min (paper)</th><th>|wb|/‖w‖ or "
             "|cv|/‖v‖</th><th>lim σ_min (gain → ∞)</th><th>cosine</th><th>|R| (with ω or M2)</th>"
             f"</tr>{body}</table>")
    f = ctx.write_page("scaling", "Units, state coordinates and the measures", [],
                       intro="<p>Light condition. Inputs are paired with the output ω for the "
                       "residue, outputs with the input M2.</p>", tables=[table])
    return SectionResult([f], {"condition": "light", "rows": [dataclasses.asdict(r) for r in rows]},
                         caption="The numbers behind docs/selection.md.")


# --------------------------------------------------------------------------- driver


def _index(ctx: ReportContext, done: list[tuple[Section, SectionResult | None, str, float]]) -> None:
    items = []
    for sec, res, err, dt in done:
        if res is None:
            items.append(f"<li><b>{html.escape(sec.title)}</b>: <span style='color:#b00'>failed: "
                         f"{html.escape(err)}</span></li>")
            continue
        links = ", ".join(f"<a href='{html.escape(fn)}'>{html.escape(fn)}</a>" for fn in res.files)
        items.append(f"<li><b>{html.escape(sec.title)}</b> ({links}, {dt:.2f} s)<br>{res.caption}</li>")
    body = (f"<p>{_opts_text(ctx.options)}. Parameters: paper Appendix B "
            "(<code>SystemParams()</code>), Table 1 conditions with SG loading light P = "
            f"{LIGHT.P}, heavy P = {HEAVY.P} pu. All numbers: <a href='summary.json'>summary.json</a>."
            f"{' Quick mode: ' + str(ctx.n_sweep) + ' sweep points.' if ctx.quick else ''}</p>"
            f"<ul>{''.join(items)}</ul>")
    page = _PAGE.format(title="owpp-report: input-output selection for the EM mode", intro="",
                        body=body).replace('<p><a href="index.html">&larr; index</a></p>', "")
    (ctx.out / "index.html").write_text(page, encoding="utf-8")


def run_report(ctx: ReportContext, only: Sequence[str] | None = None,
               stream: TextIO | None = None) -> dict[str, Any]:
    """Run the selected sections, write index.html and summary.json.

    Parameters
    ----------
    ctx : ReportContext
    only : sequence of str, optional
        Section keys to run (default: all, in registry order).
    stream : file, optional
        Where progress goes (default ``sys.stderr``).

    Returns
    -------
    dict
        The summary written to ``summary.json``; ``summary["failed"]`` lists
        sections that raised (their traceback message is in ``summary["errors"]``).
    """
    stream = stream or sys.stderr
    keys = [s.key for s in SECTIONS]
    chosen = [s for s in SECTIONS if only is None or s.key in only]
    unknown = [k for k in (only or []) if k not in keys]
    if unknown:
        raise ValueError(f"unknown report section(s) {unknown}; available: {keys}")
    ctx.out.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {
        "generated_by": "owpp-report", "quick": ctx.quick, "n_sweep": ctx.n_sweep,
        "params": dataclasses.asdict(ctx.params), "options": dataclasses.asdict(ctx.options),
        "conditions": {c: dataclasses.asdict(v) for c, v in CONDITIONS.items()},
        "sections": {}, "failed": [], "errors": {},
    }
    done: list[tuple[Section, SectionResult | None, str, float]] = []
    t_all = time.perf_counter()
    for n, sec in enumerate(chosen, start=1):
        print(f"[{n}/{len(chosen)}] {sec.key}: {sec.title} ...", end="", file=stream, flush=True)
        t0 = time.perf_counter()
        try:
            res = sec.func(ctx)
        except Exception as e:  # noqa: BLE001 - a failed section is reported, the rest still run
            dt = time.perf_counter() - t0
            msg = f"{type(e).__name__}: {e}"
            print(f" FAILED ({msg})", file=stream, flush=True)
            summary["failed"].append(sec.key)
            summary["errors"][sec.key] = msg
            done.append((sec, None, msg, dt))
            continue
        dt = time.perf_counter() - t0
        print(f" done in {dt:.2f} s -> {', '.join(res.files) or '(no page)'}", file=stream, flush=True)
        summary["sections"][sec.key] = json_safe(res.summary)
        done.append((sec, res, "", dt))
    _index(ctx, done)
    (ctx.out / "summary.json").write_text(json.dumps(json_safe(summary), indent=1, allow_nan=False),
                                          encoding="utf-8")
    print(f"wrote {len(chosen)} section(s), index.html and summary.json to {ctx.out} "
          f"in {time.perf_counter() - t_all:.1f} s", file=stream, flush=True)
    return summary


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="owpp-report",
        description="Regenerate the paper's Figs. 9-10 and the Fig. 3 sweeps as self-contained "
        "HTML plus summary.json.")
    ap.add_argument("--out", type=Path, help="output directory (created if missing)")
    ap.add_argument("--quick", action="store_true", help="21 sweep points instead of 101")
    ap.add_argument("--points", type=int, default=None,
                    help="sweep points (overrides --quick; 2..2001)")
    ap.add_argument("--only", type=str, default=None,
                    help="comma-separated section keys to run (see --list)")
    ap.add_argument("--list", action="store_true", help="list the sections and exit")
    ap.add_argument("--frame", choices=("machine", "network"), default="machine",
                    help="converter angle reference (default: machine, as in the paper)")
    ap.add_argument("--wind", choices=("constant_power", "constant_impedance"),
                    default="constant_power", help="wind-farm model (default: constant_power)")
    ap.add_argument("--plotlyjs", choices=("inline", "directory"), default="inline",
                    help="embed plotly.js in every page (default) or write plotly.min.js once")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point ``owpp-report``; returns the exit code (2 for bad arguments)."""
    ap = _parser()
    args = ap.parse_args(argv)          # argparse exits with code 2 on malformed options
    if args.list:
        for s in SECTIONS:
            print(f"{s.key:12s} {s.title}")
        return 0
    if args.out is None:
        ap.error("--out DIR is required")
    if args.out.exists() and not args.out.is_dir():
        ap.error(f"--out {args.out} exists and is not a directory")
    only = None
    if args.only is not None:
        only = [k.strip() for k in args.only.split(",") if k.strip()]
        keys = [s.key for s in SECTIONS]
        bad = [k for k in only if k not in keys]
        if not only or bad:
            ap.error(f"--only: unknown section(s) {bad or [args.only]}; available: {', '.join(keys)}")
    n = args.points if args.points is not None else (21 if args.quick else 101)
    if not 2 <= n <= 2001:
        ap.error(f"--points must be between 2 and 2001, got {n}")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        ap.error(f"cannot create --out {args.out}: {e}")
    ctx = ReportContext(out=args.out, options=ModelOptions(converter_frame=args.frame,
                                                           wind_model=args.wind),
                        quick=args.quick, n_sweep=n, plotlyjs=args.plotlyjs)
    summary = run_report(ctx, only)
    return 1 if summary["failed"] else 0


# Time-domain sections register themselves on import (kept in their own module).
from . import report_time  # noqa: E402,F401

if __name__ == "__main__":
    sys.exit(main())

