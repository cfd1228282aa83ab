"""Export of the dashboard's current results: CSV, JSON and self-contained HTML figures.

All functions are pure: they take the results the session holds and return
text or bytes. :func:`bundle` puts everything in one zip that the browser
downloads; every CSV column header carries its unit:

``settings.json``
    How the results were made: the shareable link (when given), the
    analysis's inputs, and for the simulations their inputs, the whole
    disturbance (:func:`owpp_dash.pipeline.run_info.disturbance_dict`) and each
    controller's parameters.
``analysis.json``
    Settings, operating point, eigenvalues, all measures (paper, scale-aware,
    residues) and the ranking.
``modes.csv``, ``measures_inputs.csv``, ``measures_outputs.csv``, ``ranking.csv``
    The same as tables.
``sweep.csv``
    The Fig. 3 sweep (when computed).
``runs.csv``, ``runs.json``
    Every simulation trace in the page's units (long format, rounded and, for
    long runs, decimated as its comment lines say; :mod:`.export_runs`) and
    the runs' status, metrics and controller parameters.
``figures.html``
    The settings and the metrics table, then every figure, interactive, with
    plotly.js embedded (opens offline; :mod:`.export_html`).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from owpp_dash.export.html import (
    figures_html,
    figures_html_parts,
    header_html,
    input_unit,
    plotly_part,
    share_url,
    warm_up,
)
from owpp_dash.export.runs import runs_csv, runs_json, simulation_figures
from owpp_dash.export.zipwrite import ZipWriter
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import run_info
from owpp_dash.pipeline import runs as pr
from owpp_dash.views.metrics_view import metrics_data
from owpp_model.jsonsafe import json_safe
from owpp_model.simulation.result import Cancelled

ZIP_LEVEL = 3
"""zlib level of the members built per export (plotly.js, compressed once, uses 6): on the
traces' CSV 7× faster than level 6 for 7 % more bytes (0.07 s vs 0.48 s for 1 MB, measured)."""

EXPORT_MAX_BYTES = 4_000_000
"""The largest zip an export makes, bytes: at most one run per controller kind (4), each at
most :data:`~owpp_dash.controls.number_field.T_END_MAX` long and written with at most
:data:`~owpp_dash.export.runs.MAX_SAMPLES` samples per signal, plus plotly.js (1.5 MB
compressed). Worst case, with incompressible (random) traces: 3.2 MB, built in 0.2-0.6 s
(tests/test_resource_bounds.py pins it below this cap)."""

__all__ = [
    "EXPORT_MAX_BYTES",
    "ZIP_LEVEL",
    "warm_up",
    "analysis_dict",
    "settings_dict",
    "modes_csv",
    "measures_csv",
    "ranking_csv",
    "sweep_csv",
    "runs_csv",
    "runs_json",
    "figures_html",
    "simulation_figures",
    "bundle",
]


def analysis_dict(a: pa.Analysis) -> dict[str, Any]:
    """Everything of one analysis as a JSON-friendly dict.

    Parameters
    ----------
    a : owpp_dash.pipeline.analysis.Analysis

    Returns
    -------
    dict
        Keys ``settings, operating_point, modes, measures, ranking`` (SI/pu,
        radians; eigenvalues as ``[re, im]`` in 1/s).
    """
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


def modes_csv(a: pa.Analysis) -> str:
    """One row per eigenvalue: real (1/s), imag (rad/s), f (Hz), ζ, EM flag, dominant states."""
    m = a.modes
    dom = pa.dominant_labels(m)
    rows: list[list[Any]] = [["real (1/s)", "imag (rad/s)", "f (Hz)", "zeta (-)",
                              "is_em (1 = EM mode)", "dominant states (participation)"]]
    for k, lam in enumerate(m.eigenvalues):
        rows.append([float(lam.real), float(lam.imag), float(m.freq_hz[k]),
                     float(m.damping[k]), int(k == m.em_index), dom[k]])
    return _csv(rows)


def _r_unit(output: str | None, input: str | None) -> str:  # noqa: A002 - the model's word
    """Unit of a residue of ``output / input``: output unit per input unit per s."""
    out = input_unit(output) if output else "output unit"
    inp = input_unit(input) if input else "input unit"
    return f"{out}/{inp}/s"


def measures_csv(a: pa.Analysis, which: str) -> str:
    """Per-input (``which="inputs"``) or per-output measures at the EM mode.

    Columns: name, the paper's σ_min, the scale-aware cosine (both
    dimensionless, on the per-unit model) and (per input) the residue
    magnitude with each output, or (per output) with each input, in output
    unit per input unit per second.
    """
    me = a.measures
    R = np.abs(me.residues)
    if which == "inputs":
        rows: list[list[Any]] = [["input", "pbh_sigma_min (-)", "ctrl_geom (-)",
                                  *[f"abs_R_{o} ({_r_unit(o, None)})" for o in me.outputs]]]
        for i, name in enumerate(me.inputs):
            rows.append([name, float(me.controllability[i]), float(me.ctrl_geom[i]),
                         *[float(v) for v in R[:, i]]])
        return _csv(rows)
    if which == "outputs":
        rows = [["output", "pbh_sigma_min (-)", "obs_geom (-)",
                 *[f"abs_R_{i} ({_r_unit(None, i)})" for i in me.inputs]]]
        for j, name in enumerate(me.outputs):
            rows.append([name, float(me.observability[j]), float(me.obs_geom[j]),
                         *[float(v) for v in R[j, :]]])
        return _csv(rows)
    raise ValueError(f"which must be 'inputs' or 'outputs', got {which!r}")


def ranking_csv(a: pa.Analysis) -> str:
    """All pairs best first: rank, input, output, joint, paper product, |R|, ∠R (deg)."""
    r = a.ranking
    rows: list[list[Any]] = [["rank", "input", "output", "joint (-)", "paper_product (-)",
                              "residue_abs (output unit/input unit/s)", "residue_angle (deg)"]]
    for k, (i, o) in enumerate(r.pairs):
        rows.append([k + 1, i, o, float(r.joint[k]), float(r.paper[k]),
                     float(r.residue_abs[k]), float(r.residue_deg[k])])
    return _csv(rows)


def sweep_csv(sw: Mapping[str, Any]) -> str:
    """The sweep as a table: x, feasible, EM mode (1/s, rad/s), ζ, every measure, reason."""
    ctrl = sw["controllability"]
    obs = sw["observability"]
    var = sw.get("var", "x")
    head = [f"{var} ({input_unit(var) or '-'})", "feasible (1 = yes)", "em_real (1/s)",
            "em_imag (rad/s)", "em_zeta (-)", *[f"ctrl_{k} (-)" for k in ctrl],
            *[f"obs_{k} (-)" for k in obs], "infeasible_reason"]
    rows: list[list[Any]] = [head]
    for k, x in enumerate(sw["x"]):
        em = sw["em"][k]
        rows.append([float(x), int(bool(sw["feasible"][k])), float(em.real), float(em.imag),
                     float(sw["damping"][k]), *[float(v[k]) for v in ctrl.values()],
                     *[float(v[k]) for v in obs.values()], sw["reasons"][k]])
    return _csv(rows)


def settings_dict(a: pa.Analysis | None, runs: Mapping[str, pr.RunRecord], *,
                  disturbance: pr.DisturbanceSpec | None = None,
                  runs_inputs: pa.DashInputs | None = None, share_query: str | None = None,
                  base_url: str | None = None) -> dict[str, Any]:
    """How the exported results were made (``settings.json``).

    Parameters
    ----------
    a : Analysis or None
        The analysis shown.
    runs : mapping of kind to RunRecord
    disturbance : DisturbanceSpec, optional
        The disturbance the runs were simulated on.
    runs_inputs : DashInputs, optional
        The inputs the runs were computed at (they may differ from ``a``'s
        while the page marks the runs STALE).
    share_query, base_url : str, optional
        The dashboard's settings as a URL query and the address it is served
        at; together the shareable link.

    Returns
    -------
    dict
        ``share`` (``query`` and ``url``, or None), ``analysis_inputs`` and
        ``simulations`` (``inputs``, ``disturbance``, ``controllers`` by run
        label), JSON-safe.
    """
    share = (None if not share_query else
             {"query": share_query, "url": share_url(share_query, base_url), "base_url": base_url})
    sims: dict[str, Any] | None = None
    if runs:
        f0 = (runs_inputs.params().f0 if runs_inputs is not None
              else a.params.f0 if a is not None else None)
        sims = {"inputs": dataclasses.asdict(runs_inputs) if runs_inputs is not None else None,
                "disturbance": (run_info.disturbance_dict(disturbance, f0)
                                if disturbance is not None and f0 is not None else None),
                "controllers": {r.spec.label(): r.controller for r in runs.values()}}
    return json_safe({"share": share,
                      "analysis_inputs": dataclasses.asdict(a.inputs) if a is not None else None,
                      "simulations": sims})


def _html(runs: Mapping[str, pr.RunRecord], specs: Mapping[str, Mapping[str, Any]],
          settings: Mapping[str, Any]) -> tuple[str, str]:
    """``figures.html`` around plotly.js (:func:`figures_html_parts`)."""
    sims = settings["simulations"] or {}
    header = header_html(share=(settings["share"] or {}).get("url"),
                         inputs=settings["analysis_inputs"], runs_inputs=sims.get("inputs"),
                         disturbance=sims.get("disturbance"), controllers=sims.get("controllers"),
                         metrics=metrics_data(runs) if runs else None)
    return figures_html_parts({**specs, **simulation_figures(runs)}, header=header)


def _check(cancel: Any) -> None:
    """Raise :class:`~owpp_model.simulate.Cancelled` when ``cancel`` is set."""
    if cancel is not None and cancel.is_set():
        raise Cancelled("export cancelled")


def bundle(
    a: pa.Analysis | None,
    sweep: Mapping[str, Any] | None,
    runs: Mapping[str, pr.RunRecord],
    specs: Mapping[str, Mapping[str, Any]],
    *,
    disturbance: pr.DisturbanceSpec | None = None,
    runs_inputs: pa.DashInputs | None = None,
    share_query: str | None = None,
    base_url: str | None = None,
    cancel: Any = None,
) -> bytes:
    """A zip of everything (see the module docstring).

    Parameters
    ----------
    a : Analysis or None
        The last valid analysis.
    sweep : mapping or None
        The last sweep (from :func:`owpp_dash.pipeline.analysis.sweep`, plus ``var``).
    runs : mapping of kind to RunRecord
    specs : mapping of name to plotly figure spec
        The analysis figures; the simulation figures are drawn from ``runs``
        (:func:`simulation_figures`).
    disturbance, runs_inputs, share_query, base_url
        See :func:`settings_dict`.
    cancel : object with ``is_set()``, optional
        Checked between the members (the largest takes about 0.1 s).

    Returns
    -------
    bytes
        The zip file.

    Raises
    ------
    ValueError
        If there is nothing to export.
    owpp_model.simulate.Cancelled
        When ``cancel`` was set (nothing is returned).
    """
    if a is None and not runs:
        raise ValueError("nothing to export yet: no valid analysis and no simulation run")
    settings = settings_dict(a, runs, disturbance=disturbance, runs_inputs=runs_inputs,
                             share_query=share_query, base_url=base_url)
    head = []
    if runs_inputs is not None:
        head.append(f"Computed at {runs_inputs.describe()}.")
    if disturbance is not None:
        head.append(f"Disturbance: {pr.DISTURBANCES.get(disturbance.preset, disturbance.preset)}"
                    f" ({disturbance.model} model); the whole scenario is in settings.json.")
    z = ZipWriter(ZIP_LEVEL)
    z.add("settings.json", json.dumps(settings, indent=2, allow_nan=False))
    if a is not None:
        z.add("analysis.json", json.dumps(analysis_dict(a), indent=2))
        z.add("modes.csv", modes_csv(a))
        z.add("measures_inputs.csv", measures_csv(a, "inputs"))
        z.add("measures_outputs.csv", measures_csv(a, "outputs"))
        z.add("ranking.csv", ranking_csv(a))
    if sweep is not None:
        z.add("sweep.csv", sweep_csv(sweep))
    _check(cancel)
    if runs:
        z.add("runs.csv", runs_csv(runs, header=head))
        _check(cancel)
        z.add("runs.json", runs_json(runs))
    if specs or runs:
        before, after = _html(runs, specs, settings)
        _check(cancel)
        z.add_parts("figures.html", [before.encode(), plotly_part(), after.encode()])
    return z.getvalue()
