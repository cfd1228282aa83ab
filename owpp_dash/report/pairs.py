"""Sections on the pairs and their sensitivity: the ranking three ways, units and
coordinates (scaling), the DC-link capacitance."""

from __future__ import annotations

import dataclasses
import html
from typing import Any

import numpy as np

from owpp_dash.figures import PALETTE, line_figure, panels
from owpp_model.analysis.modal import modal_analysis
from owpp_model.analysis.selection import pbh_measures, rank_pairs, scaling_demo
from owpp_model.model.equilibrium import solve_operating_point
from owpp_model.model.linear import linearize
from owpp_model.model.params import LIGHT

from .context import CONDITIONS, ZERO_TOL, ReportContext, SectionResult, opts_text, order

__all__ = ["CDC_VALUES", "RANKINGS", "section_ranking", "section_dc_link", "section_scaling"]

CDC_VALUES: tuple[float, ...] = (1.0, 0.3, 0.1, 0.03, 0.01)
"""DC-link capacitances of the sensitivity section (the paper's is 1)."""

RANKINGS: tuple[str, ...] = ("paper", "geometric", "residue")
"""The three criteria of :func:`owpp_model.analysis.selection.rank_pairs` the ranking section compares."""

_SCORE = {"paper": "paper", "geometric": "joint", "residue": "residue_abs"}


def _ranking_table(cname: str, s: dict[str, dict[str, Any]]) -> str:
    rows = []
    for k in range(len(s["paper"]["pairs"])):
        cells = "".join(f"<td>{s[by]['pairs'][k][1]} → {s[by]['pairs'][k][0]}</td>"
                        f"<td>{s[by][_SCORE[by]][k]:.3g}</td>" for by in RANKINGS)
        rows.append(f"<tr><td>{k + 1}</td>{cells}</tr>")
    return (f"<h2>{cname} condition</h2><table><tr><th>#</th><th>σ_min product</th><th></th>"
            "<th>cosine product</th><th></th><th>|R| (pu, rad)</th><th></th></tr>"
            + "".join(rows) + "</table>")


def section_ranking(ctx: ReportContext) -> SectionResult:
    """Top pairs by the paper's σ_min product, the geometric product and the residue."""
    summary: dict[str, Any] = {}
    for cname, cond in CONDITIONS.items():
        _, _, meas = ctx.point(cond)
        summary[cname] = {}
        for by in RANKINGS:
            r = rank_pairs(meas, by=by)
            summary[cname][by] = {"pairs": [list(p) for p in r.pairs[:10]],
                                  "paper": r.paper[:10].tolist(), "joint": r.joint[:10].tolist(),
                                  "residue_abs": r.residue_abs[:10].tolist(),
                                  "residue_deg": r.residue_deg[:10].tolist()}
    f = ctx.write_page("ranking", "Input-output pairs ranked three ways", [],
                       intro="<p>Pairs are written output → input. The three criteria disagree "
                       "because each depends on a different arbitrary choice: σ_min on the units "
                       "and the state coordinates, the cosines on the state coordinates, the "
                       "residue on the units (docs/selection.md).</p>",
                       tables=[_ranking_table(c, s) for c, s in summary.items()])
    best = {c: {by: summary[c][by]["pairs"][0] for by in summary[c]} for c in summary}
    return SectionResult([f], summary, caption="Best pair (output → input), light: " + ", ".join(
        f"{by}: {p[1]} → {p[0]}" for by, p in best["light"].items()))


def _dc_row(ctx: ReportContext, C: float) -> dict[str, Any]:
    p = dataclasses.replace(ctx.params, Cdc=C)
    lin = linearize(solve_operating_point(p, LIGHT, ctx.options))
    modes = modal_analysis(lin)
    meas = pbh_measures(lin, modes.em, modes)
    jw = meas.outputs.index("omega")
    return {"Cdc": C, "stored_energy_s": C * p.Vdc_ref ** 2 / 3.0,
            "em": [modes.em.real, modes.em.imag], "em_damping": float(modes.damping[modes.em_index]),
            "inputs": list(meas.inputs), "controllability": meas.controllability.tolist(),
            "residue_omega_abs": np.abs(meas.residues[jw]).tolist(),
            "ranking_residue": order(meas.inputs, np.abs(meas.residues[jw]))}


def _dc_figure(rows: dict[str, dict[str, Any]], ctx: ReportContext) -> dict:
    names = next(iter(rows.values()))["inputs"]
    res = {n: np.array([d["residue_omega_abs"][i] for d in rows.values()]) for i, n in enumerate(names)}
    sgm = {n: np.array([d["controllability"][i] for d in rows.values()]) for i, n in enumerate(names)}
    drawn = [n for n in names if not np.all(res[n] < ZERO_TOL)]
    colors = {n: PALETTE[names.index(n) % len(PALETTE)] for n in names}
    x_title = "Cdc (paper's convention; 1 = 1.33 s of storage)"
    specs = [line_figure(t, x_title, "", {n: (list(CDC_VALUES), vals[n]) for n in drawn}, colors,
                         log_x=True, log_y=True, markers=True)
             for t, vals in (("|R(ω, i)| (1/s per unit input)", res), ("σ_min (paper)", sgm))]
    fig = panels(specs, cols=2, height=560, title="Light point: controllability against the DC-link "
                 f"capacitance<br><sub>{opts_text(ctx.options)}; M1, δ1, Qw are zero "
                 "throughout (constant-power wind)</sub>")
    fig["layout"]["margin"]["t"] = 90
    return fig


def section_dc_link(ctx: ReportContext) -> SectionResult:
    """Residues |R(ω, i)| and σ_min at the light point for smaller, more realistic Cdc.

    With ``Cdc Vdc dVdc/dt = 1.5 ΔP`` the link stores ``Cdc Vdc^2 / 3`` pu·s at
    rated voltage: 1.33 s for the paper's Cdc = 1, 13 ms for Cdc = 0.01 (the
    order of real VSC-HVDC links).
    """
    rows = {f"{C:g}": _dc_row(ctx, C) for C in CDC_VALUES}
    body = "".join(
        f"<tr><td>{d['Cdc']:g}</td><td>{1e3 * d['stored_energy_s']:.0f}</td>"
        f"<td>{d['em'][0]:.3f} {d['em'][1]:+.3f}j</td><td>{d['em_damping']:.3f}</td>"
        f"<td>{' &gt; '.join(d['ranking_residue'])}</td></tr>" for d in rows.values())
    table = ("<table><tr><th>Cdc</th><th>stored energy (ms at rated power)</th><th>EM λ (1/s)</th>"
             f"<th>ζ</th><th>inputs by |R(ω, i)|</th></tr>{body}</table>")
    f = ctx.write_page("dc_link", "Sensitivity to the DC-link capacitance", [_dc_figure(rows, ctx)],
                       tables=[table])
    small = rows[f"{CDC_VALUES[-1]:g}"]["ranking_residue"]
    return SectionResult([f], rows, caption="The paper's Cdc stores 1.33 s of rated power; at "
                         f"Cdc = {CDC_VALUES[-1]:g} (13 ms) the residue ranking is "
                         + " &gt; ".join(small) + ".")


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
