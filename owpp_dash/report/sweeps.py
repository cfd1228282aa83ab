"""Sections over a range of operating points: the Fig. 3 sweeps (wind power, SG
loading) and the EM-mode root locus over both."""

from __future__ import annotations

from typing import Any

import numpy as np

from owpp_dash.figures import em_locus, panels, sweep_figure
from owpp_model.analysis.sweep import SweepResult, sweep
from owpp_model.analysis.sweep_ranges import wind_ramp
from owpp_model.jsonsafe import json_safe
from owpp_model.model.params import OperatingConditions

from .context import CONDITIONS, ZERO_TOL, ReportContext, SectionResult, opts_text

__all__ = ["P_SWEEP_WIND", "P_SWEEP_MAX", "pw_sweeps", "p_sweeps", "report_sweep_figure",
           "section_sweep_pw", "section_sweep_p", "section_root_locus"]

P_SWEEP_WIND: dict[str, OperatingConditions] = {
    **CONDITIONS, "low wind": OperatingConditions(P=0.4, Vt=1.0, Pw=0.3, Qw=0.03)}
"""Wind conditions of the SG-loading sweeps; the low-wind one reaches nominal SG loading."""
P_SWEEP_MAX = 1.2
"""Upper end of the SG-loading sweeps, pu (P = 0 ... P_SWEEP_MAX)."""

_PANELS = ("controllability σ_min per input (paper)", "observability σ_min per output (paper)",
           "|R(ω, i)| per input (state-coordinate free)",
           "EM mode damping ratio ζ (%) and frequency (Hz)")


def pw_sweeps(ctx: ReportContext) -> dict[str, SweepResult]:
    """Pw (and Qw in proportion) from 0 to each Table 1 condition's value (cached)."""
    def make() -> dict[str, SweepResult]:
        out = {}
        for cname, cond in CONDITIONS.items():
            pw, qw = wind_ramp(cond, ctx.n_sweep)
            out[cname] = sweep(ctx.params, cond, ctx.options, Pw=pw, Qw=qw)
        return out

    return ctx.cached("pw_sweeps", make)


def p_sweeps(ctx: ReportContext) -> dict[str, SweepResult]:
    """SG loading P from 0 to :data:`P_SWEEP_MAX` at each of :data:`P_SWEEP_WIND` (cached)."""
    def make() -> dict[str, SweepResult]:
        P = np.linspace(0.0, P_SWEEP_MAX, ctx.n_sweep)
        return {c: sweep(ctx.params, cond, ctx.options, P=P) for c, cond in P_SWEEP_WIND.items()}

    return ctx.cached("p_sweeps", make)


def report_sweep_figure(sw: SweepResult, title: str) -> dict[str, Any]:
    """The dashboard's sweep figure with the report's extras: residues, frequency, log axes."""
    jw = sw.outputs.index("omega")
    nbad = int((~sw.feasible).sum())
    spec = sweep_figure(
        sw.x, dict(zip(sw.inputs, sw.controllability.T, strict=True)),
        dict(zip(sw.outputs, sw.observability.T, strict=True)), sw.em_damping, sw.feasible,
        x_title=f"{sw.axis} (pu)", residues=dict(zip(sw.inputs, np.abs(sw.residues[:, jw, :]).T,
                                                     strict=True)),
        freq_hz=sw.em_freq_hz, errors=list(sw.errors), log_y=True, zero_atol=ZERO_TOL,
        panel_titles=_PANELS,
        title=f"{title}<br><sub>{len(sw)} points, {nbad} infeasible (shaded, hover the x for the "
        "reason); inputs with exactly zero measure are not drawn</sub>")
    spec["layout"].update(height=1150)
    spec["layout"]["margin"]["t"] = 100
    return spec


def section_sweep_pw(ctx: ReportContext) -> SectionResult:
    """Measures and EM mode while Pw (and Qw in proportion) ramps from 0 to Table 1's value."""
    sws = pw_sweeps(ctx)
    figs = [report_sweep_figure(sw, f"Fig. 3 sweep to the {c} condition: Pw 0 → {CONDITIONS[c].Pw}, "
                                f"Qw 0 → {CONDITIONS[c].Qw} pu, SG loading P = {CONDITIONS[c].P} pu")
            for c, sw in sws.items()]
    f = ctx.write_page("sweep_pw", "Fig. 3 sweep over the wind farm's power", figs)
    return SectionResult([f], {c: sw.as_dict() for c, sw in sws.items()},
                         caption="The paper's algorithm: every measure along the wind ramp.")


def section_sweep_p(ctx: ReportContext) -> SectionResult:
    """Measures and EM mode over the SG's loading P at the Table 1 wind conditions."""
    sws = p_sweeps(ctx)
    figs = [report_sweep_figure(sw, f"SG loading P 0 → {P_SWEEP_MAX} pu at the {c} condition "
                                f"(Pw = {P_SWEEP_WIND[c].Pw}, Qw = {P_SWEEP_WIND[c].Qw} pu)")
            for c, sw in sws.items()]
    f = ctx.write_page("sweep_p", "Sweep over the SG loading", figs,
                       intro="<p>Shaded: no steady state (the inverter's modulation index or the "
                       "line X3 limit); the reason is in summary.json and on hover.</p>")
    return SectionResult([f], {c: sw.as_dict() for c, sw in sws.items()},
                         caption="Where the wind inputs' controllability goes as the SG is loaded, "
                         "and where no operating point exists.")


def section_root_locus(ctx: ReportContext) -> SectionResult:
    """The EM eigenvalue's path in the complex plane across both sweeps."""
    groups = {"over Pw (wind ramp)": pw_sweeps(ctx), "over SG loading P": p_sweeps(ctx)}
    specs, summary = [], {}
    for gname, sws in groups.items():
        paths = {c: (sw.x, np.where(sw.feasible, sw.em, np.nan)) for c, sw in sws.items()}
        axis = next(iter(sws.values())).axis
        specs.append(em_locus(paths, title=gname, x_name=axis, colorbar_title="Pw or P (pu)",
                              color_range=(0.0, P_SWEEP_MAX)))
        if len(specs) > 1:      # one colour bar for the figure (both panels share the scale)
            for tr in specs[-1]["data"]:
                tr.get("marker", {}).pop("showscale", None)
        summary[gname] = {c: {"axis": sw.axis, "x": json_safe(sw.x), "em_re": json_safe(sw.em.real),
                              "em_im": json_safe(sw.em.imag), "feasible": sw.feasible.tolist()}
                          for c, sw in sws.items()}
    fig = panels(specs, cols=2, height=700, title="EM-mode root locus over the operating point "
                 f"<br><sub>{opts_text(ctx.options)}; right of the red line = unstable</sub>")
    fig["layout"]["margin"]["t"] = 90
    fig["layout"]["legend"] = {"orientation": "h", "y": -0.15}
    f = ctx.write_page("root_locus", "EM-mode root locus over the operating point", [fig])
    return SectionResult([f], summary, caption="The EM eigenvalue across the wind ramp and the "
                         "loading sweep.")
