"""The claim-3 page: tables (a)-(e) of :mod:`owpp_model.paper.claim3` (docs/reproduction.md, claim 3).

``--quick`` computes table (a) (and (c), drawn from it) only; the full report
runs the whole study (about half a minute).
"""

from __future__ import annotations

import html

from owpp_model.paper.claim3 import run_study, tables

from .context import ReportContext, SectionResult

__all__ = ["TITLES", "section_claim3", "table_html"]

TITLES = {"headroom": "M2's headroom at the points of the study",
          "a": "(a) Heavy paper scenario at both Table 1 points, real limits",
          "b": "(b) ζ-target sensitivity of the lead-lag (design_lead_lag 0.15 / 0.2 / 0.3)",
          "c": "(c) Neural controller: learning online vs weights frozen",
          "d": "(d) Off design: designed at one Table 1 point, run at the other and between "
               "(ITAE of Δω or the pole slip; linear ζ_min at the run point)",
          "e": "(e) With and without the actuator's headroom (modulation) limit"}
"""Heading of each table."""


def table_html(table: tuple[tuple[str, ...], list[tuple[str, ...]]]) -> str:
    """One table of :func:`owpp_model.paper.claim3.tables` as HTML."""
    cols, rows = table
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


_INTRO = ("<p>ΔPm = 0.05 pu at 0 s, a 7-cycle fault at the infinite bus at 10 s, 20 s, nonlinear "
          "model. Controllers: none, PSS on Δω (design_pss), lead-lag residue (design_lead_lag at "
          "ζ 0.15, the optimiser at the target where the residue design misses), lead-lag "
          "optimised (tune_lead_lag), neural learning online and with its weights frozen, on "
          "δ→M2 and Vt→M2. The verdict and its reasons are in docs/reproduction.md (claim 3).</p>")


def section_claim3(ctx: ReportContext) -> SectionResult:
    """Run the claim-3 study and write its page."""
    study = run_study(ctx.params, parts="a" if ctx.quick else "abde", log=ctx.log)
    tabs = tables(study)
    parts = [f"<h2>{html.escape(TITLES[k])}</h2>" + table_html(t) for k, t in tabs.items()]
    files = [ctx.write_page("claim3", "Claim 3 redone: which controller damps the EM mode", [],
                            intro=_INTRO, tables=parts)]
    summary = {"tables": {k: {"columns": list(c), "rows": [list(r) for r in rows]}
                          for k, (c, rows) in tabs.items()},
               "seconds": study.seconds}
    best = {}
    for r in study.main:
        if r.status == "ok" and (r.point not in best or r.itae < best[r.point][1]):
            best[r.point] = (f"{r.kind} {r.output}".replace(" –", ""), r.itae)
    summary["lowest_itae"] = {k: v[0] for k, v in best.items()}
    return SectionResult(files, summary, caption="Lowest ITAE of Δω, heavy paper scenario: " + "; ".join(
        f"{k}: {v[0]} ({v[1]:.3g})" for k, v in best.items()))
