"""The atlas page: claim 3 over the operating range (docs/reproduction.md, claim 3).

Around each Table 1 point (Pw × P, the controllers designed there): the
small-signal maps of the Atlas tab (ζ_min per controller, re-designed minus
fixed) and the CCT maps, drawn with the dashboard's figure builders, and the
tables of :func:`owpp_model.paper.claim3_atlas.verdict_tables`. ``--quick`` uses
16 × 16 and 4 × 4 grids instead of 40 × 40 and 12 × 12.
"""

from __future__ import annotations

import html

from owpp_dash.figures.atlas import ATLAS_MAPS, atlas_figure, map_values
from owpp_dash.views.atlas_cct import CCT_MAPS, cct_figure
from owpp_dash.views.atlas_view import AXIS_LABELS
from owpp_model.jsonsafe import json_safe
from owpp_model.paper.claim3_atlas import POINTS, atlas_verdict, verdict_tables

from .claim3 import table_html
from .context import ReportContext, SectionResult

__all__ = ["TITLES", "section_atlas"]

TITLES = {"ss": "ζ_min over the map around each Table 1 point (share of feasible cells)",
          "gain": "Re-designing the lead-lag in every cell against the fixed design, and the PSS",
          "cct": "Transient critical clearing time (first and back swing; three-phase fault at the "
                 "infinite bus at 1 s) and the post-fault equilibrium's small-signal stability",
          "window": "The CCT against the simulation window: synchronism to t_end (before issue 21) "
                    "and the transient CCT"}
"""Heading of each table."""

_INTRO = ("<p>Each controller designed once at a Table 1 point (◆) and run over the Pw × P grid "
          "around it, against the M2 → δ lead-lag re-designed in every cell (the best adapting "
          "design of that structure, small-signal). ✕: no operating point (hover names the "
          "limit). What it says about claim 3 is in docs/reproduction.md.</p>")


def _ss_figures(m, label_point: str) -> list[dict]:
    g = m.grid
    at = POINTS[label_point]
    out = []
    for label in ATLAS_MAPS:
        spec = atlas_figure(g.x, g.y, map_values(m.zeta_min, m.controllers, label), m.limit,
                            m.feasible, x_label=AXIS_LABELS["Pw"], y_label=AXIS_LABELS["P"],
                            title=f"{label_point}: {label}", current=(at.Pw, at.P),
                            design=(at.Pw, at.P), difference=len(ATLAS_MAPS[label]) == 2)
        spec["layout"]["height"] = 520
        out.append(spec)
    return out


def _cct_figures(tm, label_point: str) -> list[dict]:
    from owpp_dash.pipeline.analysis import DashInputs

    at = POINTS[label_point]
    now = DashInputs(Pw=at.Pw, Qw=at.Qw, P=at.P, Vt=at.Vt)
    out = []
    for label in CCT_MAPS:
        spec = cct_figure(tm, label, now, x_label=AXIS_LABELS["Pw"], y_label=AXIS_LABELS["P"])
        spec["layout"]["title"]["text"] = f"{label_point}: {label}"
        spec["layout"]["height"] = 520
        out.append(spec)
    return out


def section_atlas(ctx: ReportContext) -> SectionResult:
    """Compute the atlas at both Table 1 points and write its page."""
    v = atlas_verdict(ctx.params, n_ss=16 if ctx.quick else 40, n_cct=4 if ctx.quick else 12,
                      window=not ctx.quick)
    tabs = verdict_tables(v)
    figs = [f for name, m in v.small_signal.items() for f in _ss_figures(m, name)]
    figs += [f for name, tm in v.cct.items() for f in _cct_figures(tm, name)]
    parts = [f"<h2>{html.escape(TITLES[k])}</h2>" + table_html(t) for k, t in tabs.items()]
    files = [ctx.write_page("atlas", "Claim 3 over the operating range: the robustness atlas",
                            figs, intro=_INTRO, tables=parts)]
    summary = {"tables": {k: {"columns": list(c), "rows": [list(r) for r in rows]}
                          for k, (c, rows) in tabs.items()},
               "seconds": v.seconds,
               "zeta_min": {n: {"controllers": list(m.controllers), "Pw": json_safe(m.grid.x),
                                "P": json_safe(m.grid.y), "values": json_safe(m.zeta_min)}
                            for n, m in v.small_signal.items()},
               "cct_s": {n: {"controllers": list(tm.controllers), "Pw": json_safe(tm.grid.x),
                             "P": json_safe(tm.grid.y), "values": json_safe(tm.cct_s)}
                         for n, tm in v.cct.items()}}
    gain = {r[0]: r[3] for r in tabs["gain"][1]}
    return SectionResult(files, summary, caption="Cells where re-designing the lead-lag gains "
                         "≥ 0.05 in ζ_min: " + "; ".join(f"{k}: {g}" for k, g in gain.items()))
