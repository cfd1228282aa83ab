"""Sections on the EM mode's measures at the Table 1 points: Figs. 9 and 10, the model options."""

from __future__ import annotations

import dataclasses
import html
import math
from typing import Any

import numpy as np

from owpp_dash.figures import measure_bars, panels
from owpp_model.analysis.modal import ModalAnalysis
from owpp_model.analysis.selection import PBHMeasures, pbh_measures, rank_pairs, rescale
from owpp_model.model.linear import LinearModel
from owpp_model.model.options import ModelOptions
from owpp_model.model.params import OperatingConditions

from .context import CONDITIONS, ZERO_TOL, ReportContext, SectionResult, fmt, opts_text, order

__all__ = ["OPTION_VARIANTS", "section_fig9", "section_fig10", "section_options", "point_summary"]

OPTION_VARIANTS: dict[str, ModelOptions] = {
    "machine frame, constant-power wind": ModelOptions(),
    "network frame, constant-power wind": ModelOptions(converter_frame="network"),
    "machine frame, constant-impedance wind": ModelOptions(wind_model="constant_impedance"),
    "network frame, constant-impedance wind": ModelOptions(converter_frame="network",
                                                           wind_model="constant_impedance"),
}
"""The two model options that change the ranking, in all four combinations."""

CONDITION_COLORS = {"light": "#1f77b4", "heavy": "#d62728"}
_DEG = math.pi / 180.0


def point_summary(lin: LinearModel, modes: ModalAnalysis, meas: PBHMeasures,
                  cond: OperatingConditions) -> dict[str, Any]:
    """The measures at one point, its EM mode and operating inputs (for summary.json)."""
    k = modes.em_index
    d = meas.as_dict()
    d.update(conditions=dataclasses.asdict(cond), em_damping=float(modes.damping[k]),
             em_freq_hz=float(modes.freq_hz[k]),
             operating_point={kk: float(v) for kk, v in lin.op.u.items()})
    return d


def _bars(names: Any, kind: str, panel_list: list[tuple[str, str, dict]]) -> list[dict]:
    return [measure_bars(names, vals, title=t, y_title=yt, kind=kind, log_y=True,
                         zero_atol=ZERO_TOL, group_colors=CONDITION_COLORS)
            for t, yt, vals in panel_list]


def measure_figure(kind: str, ctx: ReportContext) -> tuple[dict, dict[str, Any]]:
    """Fig. 9 (``kind="ctrl"``) or Fig. 10 (``"obs"``): three measures, light and heavy."""
    pts = {c: ctx.point(cond) for c, cond in CONDITIONS.items()}
    meas0 = next(iter(pts.values()))[2]
    if kind == "ctrl":
        jw = meas0.outputs.index("omega")
        specs = _bars(meas0.inputs, "input", [
            ("σ_min([λI−A, b_i]) (paper)", "σ_min", {c: m.controllability for c, (_, _, m) in pts.items()}),
            ("|w b_i| / (‖w‖‖b_i‖)", "cosine", {c: m.ctrl_geom for c, (_, _, m) in pts.items()}),
            ("|R(ω, i)| (1/s per unit input)", "|R|",
             {c: np.abs(m.residues[jw]) for c, (_, _, m) in pts.items()})])
        title = "Fig. 9: controllability of the EM mode through each input"
    else:
        iM = meas0.inputs.index("M2")
        specs = _bars(meas0.outputs, "output", [
            ("σ_min([λI−A; c_j]) (paper)", "σ_min", {c: m.observability for c, (_, _, m) in pts.items()}),
            ("|c_j v| / (‖c_j‖‖v‖)", "cosine", {c: m.obs_geom for c, (_, _, m) in pts.items()}),
            ("|R(j, M2)| (output unit per unit M2 per s)", "|R|",
             {c: np.abs(m.residues[:, iM]) for c, (_, _, m) in pts.items()})])
        title = "Fig. 10: observability of the EM mode through each output"
    em = "; ".join(f"{c}: λ = {m.em.real:.3f} {m.em.imag:+.3f}j 1/s, ζ = {m.damping[m.em_index]:.3f}"
                   for c, (_, m, _) in pts.items())
    fig = panels(specs, shared_x=True, height=980, title=(
        f"{title}<br><sub>{opts_text(ctx.options)}<br>{em}<br>"
        "'= 0': exactly zero up to round-off (cannot be drawn on a log axis)</sub>"))
    fig["layout"]["margin"]["t"] = 150
    summary = {c: point_summary(lin, m, meas, CONDITIONS[c]) for c, (lin, m, meas) in pts.items()}
    return fig, summary


def section_fig9(ctx: ReportContext) -> SectionResult:
    """Paper's Fig. 9: the EM mode's controllability through each input."""
    fig, summary = measure_figure("ctrl", ctx)
    f = ctx.write_page("fig9", "Fig. 9: controllability of the EM mode", [fig],
                       intro="<p>Table 1 conditions; σ_min is the paper's measure, the cosine and "
                       "the residue are the scale-aware ones (docs/selection.md).</p>")
    light = summary["light"]
    ranked = sorted(zip(light["inputs"], light["controllability"], strict=True), key=lambda t: -t[1])
    return SectionResult([f], summary, caption="Light-condition ranking by σ_min: "
                         + " &gt; ".join(f"{n} ({fmt(v)})" for n, v in ranked))


def section_fig10(ctx: ReportContext) -> SectionResult:
    """Paper's Fig. 10: the EM mode's observability through each output."""
    fig, summary = measure_figure("obs", ctx)
    f = ctx.write_page("fig10", "Fig. 10: observability of the EM mode", [fig])
    light = summary["light"]
    ranked = sorted(zip(light["outputs"], light["observability"], strict=True), key=lambda t: -t[1])
    return SectionResult([f], summary, caption="Light-condition ranking by σ_min: "
                         + " &gt; ".join(f"{n} ({fmt(v)})" for n, v in ranked))


def _variant_summary(ctx: ReportContext, cond: OperatingConditions, o: ModelOptions) -> dict[str, Any]:
    """The paper's measure under one option set, and with the angles in degrees / ω in rad/s.

    The paper does not state its units, and the ranking depends on them.
    """
    lin, modes, meas = ctx.point(cond, o)
    k = modes.em_index
    m_deg = pbh_measures(rescale(lin, inputs={"delta1": _DEG, "delta2": _DEG}), modes.em)
    m_rad = pbh_measures(rescale(lin, outputs={"omega": ctx.params.omega0}), modes.em)
    vals = np.asarray(meas.controllability)
    return {
        "options": dataclasses.asdict(o), "em": [modes.em.real, modes.em.imag],
        "em_damping": float(modes.damping[k]), "em_freq_hz": float(modes.freq_hz[k]),
        "inputs": list(meas.inputs), "controllability": vals.tolist(),
        "controllability_angles_deg": m_deg.controllability.tolist(),
        "observability": meas.observability.tolist(), "outputs": list(meas.outputs),
        "observability_omega_rad_s": m_rad.observability.tolist(),
        "ranking_inputs": order(meas.inputs, vals),
        "ranking_inputs_angles_deg": order(meas.inputs, m_deg.controllability),
        "ranking_outputs": order(meas.outputs, meas.observability),
        "ranking_outputs_omega_rad_s": order(meas.outputs, m_rad.observability),
        "best_pair_paper": list(rank_pairs(meas, by="paper").pairs[0]),
        "best_pair_paper_angles_deg": list(rank_pairs(m_deg, by="paper").pairs[0]),
        "best_pair_residue": list(rank_pairs(meas, by="residue").pairs[0]),
    }


def _options_table(summary: dict[str, dict[str, dict[str, Any]]]) -> str:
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
    return ("<table><tr><th>condition</th><th>options</th><th>EM λ (1/s)</th><th>ζ</th>"
            "<th>inputs by σ_min (rad)</th><th>inputs by σ_min (angles in degrees)</th>"
            "<th>outputs by σ_min (ω in pu)</th><th>outputs by σ_min (ω in rad/s)</th>"
            "<th>best pair, σ_min product</th><th>the same, angles in degrees</th>"
            f"<th>best pair, |R|</th></tr>{rows}</table>")


def section_options(ctx: ReportContext) -> SectionResult:
    """The paper's measure under the four combinations of the two options that matter."""
    summary = {c: {v: _variant_summary(ctx, cond, o) for v, o in OPTION_VARIANTS.items()}
               for c, cond in CONDITIONS.items()}
    specs = [measure_bars(next(iter(s.values()))["inputs"],
                          {v: d["controllability"] for v, d in s.items()},
                          title=f"{c} condition", y_title="σ_min (paper)", log_y=True,
                          zero_atol=ZERO_TOL) for c, s in summary.items()]
    fig = panels(specs, height=900, gap=(0.08, 0.18), title="Controllability σ_min under the model "
                 "options<br><sub>constant-power wind: M1, δ1, Qw are exactly zero; "
                 "constant-impedance wind gives M1 and Qw a path through |V1|</sub>")
    fig["layout"]["margin"]["t"] = 90
    f = ctx.write_page("options", "Model options and the ranking", [fig], tables=[_options_table(summary)])
    return SectionResult([f], summary, caption="How the converter-angle frame and the wind-farm "
                         "model change the EM mode and the input ranking.")
