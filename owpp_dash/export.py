"""Export of the dashboard's current results: CSV, JSON and self-contained HTML figures.

All functions are pure: they take the results the session holds and return
text or bytes. :func:`bundle` puts everything in one zip that the browser
downloads:

``analysis.json``
    Settings, operating point, eigenvalues, all measures (paper, scale-aware,
    residues) and the ranking.
``modes.csv``, ``measures_inputs.csv``, ``measures_outputs.csv``, ``ranking.csv``
    The same as tables.
``sweep.csv``
    The Fig. 3 sweep (when computed).
``runs.csv``, ``runs.json``
    Every simulation trace (long format: one row per run and sample) and the
    runs' status and metrics.
``figures.html``
    Every figure, interactive, with plotly.js embedded (opens offline).
"""

from __future__ import annotations

import csv
import io
import json
import math
import zipfile
from collections.abc import Mapping
from typing import Any

import numpy as np

from owpp_dash import figures as fg
from owpp_dash import pipeline as pl
from owpp_model.jsonsafe import json_safe

__all__ = [
    "analysis_dict",
    "modes_csv",
    "measures_csv",
    "ranking_csv",
    "sweep_csv",
    "runs_csv",
    "runs_json",
    "figures_html",
    "bundle",
]


def analysis_dict(a: pl.Analysis) -> dict[str, Any]:
    """Everything of one analysis as a JSON-friendly dict.

    Parameters
    ----------
    a : owpp_dash.pipeline.Analysis

    Returns
    -------
    dict
        Keys ``settings, operating_point, modes, measures, ranking`` (SI/pu,
        radians; eigenvalues as ``[re, im]`` in 1/s).
    """
    import dataclasses

    m = a.modes
    r = a.ranking
    return json_safe({
        "settings": dataclasses.asdict(a.inputs),
        "operating_point": {"x": a.op.x, "u": a.op.u, "y": a.op.y, "extra": a.op.extra},
        "modes": {
            "eigenvalues": m.eigenvalues, "damping": m.damping, "freq_hz": m.freq_hz,
            "em_index": m.em_index, "states": list(m.states),
            "participation": m.participation,
        },
        "measures": a.measures.as_dict(),
        "ranking": {"pairs": [list(p) for p in r.pairs], "joint": r.joint, "paper": r.paper,
                    "residue_abs": r.residue_abs, "residue_deg": r.residue_deg},
    })


def _csv(rows: list[list[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for row in rows:
        w.writerow(["" if (isinstance(v, float) and not math.isfinite(v)) else v for v in row])
    return buf.getvalue()


def modes_csv(a: pl.Analysis) -> str:
    """One row per eigenvalue: real, imag (1/s), f (Hz), ζ, EM flag, dominant states."""
    m = a.modes
    dom = pl.dominant_labels(m)
    rows: list[list[Any]] = [["real_1_per_s", "imag_rad_per_s", "freq_hz", "damping", "is_em",
                              "dominant_states"]]
    for k, lam in enumerate(m.eigenvalues):
        rows.append([float(lam.real), float(lam.imag), float(m.freq_hz[k]),
                     float(m.damping[k]), int(k == m.em_index), dom[k]])
    return _csv(rows)


def measures_csv(a: pl.Analysis, which: str) -> str:
    """Per-input (``which="inputs"``) or per-output measures at the EM mode.

    Columns: name, the paper's σ_min, the scale-aware cosine and (per input)
    the residue magnitude with each output, or (per output) with each input.
    """
    me = a.measures
    R = np.abs(me.residues)
    if which == "inputs":
        rows: list[list[Any]] = [["input", "pbh_sigma_min", "ctrl_geom",
                                  *[f"abs_R_{o}" for o in me.outputs]]]
        for i, name in enumerate(me.inputs):
            rows.append([name, float(me.controllability[i]), float(me.ctrl_geom[i]),
                         *[float(v) for v in R[:, i]]])
        return _csv(rows)
    if which == "outputs":
        rows = [["output", "pbh_sigma_min", "obs_geom", *[f"abs_R_{i}" for i in me.inputs]]]
        for j, name in enumerate(me.outputs):
            rows.append([name, float(me.observability[j]), float(me.obs_geom[j]),
                         *[float(v) for v in R[j, :]]])
        return _csv(rows)
    raise ValueError(f"which must be 'inputs' or 'outputs', got {which!r}")


def ranking_csv(a: pl.Analysis) -> str:
    """All pairs best first: rank, input, output, joint, paper product, |R|, ∠R (deg)."""
    r = a.ranking
    rows: list[list[Any]] = [["rank", "input", "output", "joint", "paper_product",
                              "residue_abs", "residue_deg"]]
    for k, (i, o) in enumerate(r.pairs):
        rows.append([k + 1, i, o, float(r.joint[k]), float(r.paper[k]),
                     float(r.residue_abs[k]), float(r.residue_deg[k])])
    return _csv(rows)


def sweep_csv(sw: Mapping[str, Any]) -> str:
    """The sweep as a table: x, feasible, EM mode, ζ, every measure, reason."""
    ctrl = sw["controllability"]
    obs = sw["observability"]
    head = [sw.get("var", "x"), "feasible", "em_real", "em_imag", "em_damping",
            *[f"ctrl_{k}" for k in ctrl], *[f"obs_{k}" for k in obs], "infeasible_reason"]
    rows: list[list[Any]] = [head]
    for k, x in enumerate(sw["x"]):
        em = sw["em"][k]
        rows.append([float(x), int(bool(sw["feasible"][k])), float(em.real), float(em.imag),
                     float(sw["damping"][k]), *[float(v[k]) for v in ctrl.values()],
                     *[float(v[k]) for v in obs.values()], sw["reasons"][k]])
    return _csv(rows)


def runs_csv(runs: Mapping[str, pl.RunRecord]) -> str:
    """Every run's traces in long format: run, t, then every recorded signal."""
    names: list[str] = []
    for r in runs.values():
        for k in r.y:
            if k not in names:
                names.append(k)
    rows: list[list[Any]] = [["run", "t_s", *names]]
    for r in runs.values():
        label = r.spec.label()
        for k, t in enumerate(r.t):
            rows.append([label, float(t), *[float(r.y[n][k]) if n in r.y else float("nan")
                                            for n in names]])
    return _csv(rows)


def runs_json(runs: Mapping[str, pl.RunRecord]) -> str:
    """Status, message, metrics and controller of every run (no traces)."""
    out = {r.spec.label(): {"controller": r.spec.kind, "input": r.spec.input,
                            "output": r.spec.output, "design": r.spec.design,
                            "target_zeta": r.spec.zeta, "status": r.status,
                            "message": r.message, "metrics": r.metrics}
           for r in runs.values()}
    return json.dumps(json_safe(out), indent=2)


def figures_html(specs: Mapping[str, Mapping[str, Any]], *, title: str = "owpp-dash") -> str:
    """One self-contained HTML page with every figure (plotly.js embedded).

    Parameters
    ----------
    specs : mapping of name to plotly figure spec
    title : str
        Page title.

    Returns
    -------
    str
        HTML that renders without network access.
    """
    from plotly.offline import get_plotlyjs

    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{title}</title>",
             f"<script>{get_plotlyjs()}</script>",
             "<style>body{font-family:sans-serif;max-width:1000px;margin:auto}</style>",
             f"</head><body><h1>{title}</h1>"]
    for k, (name, spec) in enumerate(specs.items()):
        div = f"fig{k}"
        payload = fg.PrebuiltFigure(dict(spec)).to_json()
        parts.append(f"<h2>{name}</h2><div id='{div}'></div>"
                     f"<script>(function(){{var f={payload};"
                     f"Plotly.newPlot('{div}', f.data, f.layout, {{responsive: true}});}})();"
                     "</script>")
    parts.append("</body></html>")
    return "".join(parts)


def bundle(
    a: pl.Analysis | None,
    sweep: Mapping[str, Any] | None,
    runs: Mapping[str, pl.RunRecord],
    specs: Mapping[str, Mapping[str, Any]],
) -> bytes:
    """A zip of everything (see the module docstring).

    Parameters
    ----------
    a : Analysis or None
        The last valid analysis.
    sweep : mapping or None
        The last sweep (from :func:`owpp_dash.pipeline.sweep`, plus ``var``).
    runs : mapping of label to RunRecord
    specs : mapping of name to plotly figure spec

    Returns
    -------
    bytes
        The zip file.

    Raises
    ------
    ValueError
        If there is nothing to export.
    """
    if a is None and not runs:
        raise ValueError("nothing to export yet: no valid analysis and no simulation run")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as z:
        if a is not None:
            z.writestr("analysis.json", json.dumps(analysis_dict(a), indent=2))
            z.writestr("modes.csv", modes_csv(a))
            z.writestr("measures_inputs.csv", measures_csv(a, "inputs"))
            z.writestr("measures_outputs.csv", measures_csv(a, "outputs"))
            z.writestr("ranking.csv", ranking_csv(a))
        if sweep is not None:
            z.writestr("sweep.csv", sweep_csv(sweep))
        if runs:
            z.writestr("runs.csv", runs_csv(runs))
            z.writestr("runs.json", runs_json(runs))
        if specs:
            z.writestr("figures.html", figures_html(specs))
    return buf.getvalue()
