"""Results -> figures and texts: the pure builders the :class:`~owpp_dash.views.render.Renderer` shows.

Every function here is a pure function of results (analysis, sweep, runs) and
display choices; none touches a GUI handle.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from owpp_dash import figures as fg
from owpp_dash.content import names
from owpp_dash.controls.panel import SLIDERS, SWEEP_TITLES, Display
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.views.panel import CEILING_SERIES, SIM_SIGNALS, U_CMD
from owpp_model.simulation.metrics import METRIC_LABELS

__all__ = ["METRIC_UNITS", "SWEEP_MEASURE_UNITS", "SCENE_DELAY", "status_text", "ranking_text",
           "analysis_figures", "bar_figures", "mode_views", "sweep_grid", "sweep_figures",
           "u_traces", "efd_traces", "current_traces"]

METRIC_UNITS = {k: unit for k, (_name, unit, _better) in METRIC_LABELS.items()}
"""Metric key -> unit (from ``owpp_model.simulation.metrics.METRIC_LABELS``)."""
SWEEP_MEASURE_UNITS = {"paper": "σ_min (units of b, c)", "geometric": "cos ∠ (–)",
                       "residue": "|R| (output/input)"}
"""The y-axis wording of each bar measure on the sweep's measure panels."""
SCENE_DELAY = 0.3
"""Seconds the operating point must stay put before the 3D diagram follows it."""


# ------------------------------------------------------------------ pure builders
def status_text(result: pa.Analysis | pa.Infeasible, valid: pa.Analysis | None) -> str:
    """The status line above the controls (markdown)."""
    if isinstance(result, pa.Infeasible):
        return ("### ⚠ Infeasible setting\n"
                f"**{result.stage}:** {result.message}\n\n"
                f"_Views show the last valid result"
                f"{' (' + valid.inputs.describe() + ')' if valid else ''}, marked **STALE**._")
    em = result.em
    zeta = float(result.modes.damping[result.modes.em_index])
    verdict = "grows (unstable)" if em.real > 0 else "decays"
    return (f"**EM mode** {em.real:+.3f} ± j{abs(em.imag):.3f} 1/s — "
            f"f = {abs(em.imag) / (2 * math.pi):.3f} Hz, ζ = {zeta * 100:.2f} % "
            f"({verdict})  \n"
            f"<small>{result.inputs.describe()} · computed in "
            f"{result.seconds * 1e3:.1f} ms</small>")


_META_KEYS = ("Pw", "Qw", "P", "Vt", "hvdc", "KA", "D", "X3", "dc_link", "converter_frame",
              "inverter_target", "wind_model")


def _meta(inputs: pa.DashInputs, stale: bool) -> dict[str, Any]:
    return {"inputs": {k: getattr(inputs, k) for k in _META_KEYS}, "stale": stale}


def _shown_title(title: str) -> str:
    """An axis title of :func:`~owpp_dash.pipeline.analysis.bar_values` with its trailing signal key
    (``"|R| with output delta"``) shown by its display name."""
    head, _, last = title.rpartition(" ")
    return f"{head} {names.display(last)}" if head and last in names.SIGNALS else title


def ranking_text(a: pa.Analysis, *, stale: bool = False, sort: str = "joint") -> str:
    """The Ranking tab's table of every pair, in the chosen order (markdown)."""
    r = a.ranking
    return fg.ranking_table(r.pairs, r.joint, r.residue_abs, r.residue_deg, stale=stale,
                            sort=sort)


def _request_meta(result: pa.Analysis | pa.Infeasible, a: pa.Analysis) -> dict[str, Any]:
    stale = isinstance(result, pa.Infeasible)
    meta = _meta(result.inputs if stale else a.inputs, stale)
    meta["result_inputs"] = _meta(a.inputs, False)["inputs"]
    return meta


def bar_figures(result: pa.Analysis | pa.Infeasible, a: pa.Analysis,
                display: Display) -> dict[str, Any]:
    """The Selection bars of the last valid analysis ``a`` (see :func:`analysis_figures`).

    Returns
    -------
    dict
        ``ctrl_bars, obs_bars`` (plotly specs).
    """
    stale = isinstance(result, pa.Infeasible)
    meta = _request_meta(result, a)
    kind = display.kind
    ins, cv, outs, ov, ct, ot = pa.bar_values(a, kind, pair_input=display.pair_input,
                                             pair_output=display.pair_output)
    ct, ot = (_shown_title(t) for t in (ct, ot))
    f1 = fg.measure_bars(ins, cv, title="Controllability of the EM mode per input",
                         y_title=ct, kind="input", stale=stale,
                         highlight=ins[int(np.argmax(cv))] if len(cv) else None)
    f1["layout"]["meta"] = {**meta, "id": "ctrl_bars", "kind": kind}
    f2 = fg.measure_bars(outs, ov, title="Observability of the EM mode per output",
                         y_title=ot, kind="output", stale=stale,
                         highlight=outs[int(np.argmax(ov))] if len(ov) else None)
    f2["layout"]["meta"] = {**meta, "id": "obs_bars", "kind": kind}
    return {"ctrl_bars": f1, "obs_bars": f2}


def mode_views(result: pa.Analysis | pa.Infeasible, a: pa.Analysis) -> dict[str, Any]:
    """The eigenvalue map and the tables of ``a`` (see :func:`analysis_figures`).

    Returns
    -------
    dict
        ``eig_map`` (plotly spec) and ``modes_md, op_md`` (markdown).
    """
    stale = isinstance(result, pa.Infeasible)
    dom = names.dominant_labels(a.modes.states, a.modes.participation)
    f3 = fg.eigen_map(a.modes.eigenvalues, em_index=a.modes.em_index, state_labels=dom,
                      stale=stale)
    f3["layout"]["meta"] = {**_request_meta(result, a), "id": "eig_map"}
    vals, units = pa.operating_point_summary(a)
    return {
        "eig_map": f3,
        "modes_md": fg.modes_table(a.modes.eigenvalues, a.modes.damping, a.modes.freq_hz, dom,
                                   em_index=a.modes.em_index, stale=stale),
        "op_md": (("**STALE** (last valid result)\n\n" if stale else "")
                  + fg.operating_point_table(vals, units)),
    }


def analysis_figures(result: pa.Analysis | pa.Infeasible, a: pa.Analysis,
                     display: Display) -> dict[str, Any]:
    """Bars, eigenvalue map and tables of the last valid analysis ``a``.

    ``layout.meta`` of each figure names the inputs of the request
    (``inputs``), those of the shown result (``result_inputs``), ``stale``
    (``result`` is infeasible), the figure ``id`` and the measure ``kind``.

    Returns
    -------
    dict
        ``ctrl_bars, obs_bars, eig_map`` (plotly specs) and ``modes_md,
        ranking_md, op_md`` (markdown): :func:`bar_figures`, :func:`mode_views` and
        :func:`ranking_text`.
    """
    return {**bar_figures(result, a, display), **mode_views(result, a),
            "ranking_md": ranking_text(a, stale=isinstance(result, pa.Infeasible))}


def sweep_grid(a: pa.Analysis, var: str, n: int = 41) -> np.ndarray:
    """The swept values around the current point: ±40 % of the slider range, clipped."""
    lo, hi = SLIDERS[var][1], SLIDERS[var][2]
    centre = float(getattr(a.inputs, var))
    span = 0.4 * (hi - lo)
    return np.linspace(max(lo, centre - span), min(hi, centre + span), n)


def sweep_figures(a: pa.Analysis, sw: dict[str, Any], display: Display) -> dict[str, Any]:
    """The Fig. 3 sweep figure and the eigenvalue map with the EM mode's path."""
    var = display.sweep_var
    meta = _meta(a.inputs, False)
    spec = fg.sweep_figure(sw["x"], sw["controllability"], sw["observability"],
                           sw["damping"], sw["feasible"], x_title=SWEEP_TITLES[var],
                           current_x=float(getattr(a.inputs, var)),
                           measure_name=display.measure_label,
                           measure_unit=SWEEP_MEASURE_UNITS[display.kind])
    spec["layout"]["meta"] = {**meta, "id": "sweep", "var": var, "kind": display.kind}
    out: dict[str, Any] = {"sweep": spec}
    ok = sw["feasible"]
    if ok.any():
        f3 = fg.eigen_map(a.modes.eigenvalues, em_index=a.modes.em_index,
                          state_labels=names.dominant_labels(a.modes.states,
                                                             a.modes.participation),
                          extra={f"EM mode over the {var} sweep": sw["em"][ok]})
        f3["layout"]["meta"] = {**meta, "id": "eig_map", "result_inputs": meta["inputs"]}
        out["eig_map"] = f3
    return out


def efd_traces(runs: dict[str, pr.RunRecord], present: set[str], t_grid: np.ndarray,
               inputs: pa.DashInputs | None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The Efd chart's traces in :func:`~owpp_dash.views.panel.efd_series` order: one per controller
    kind, then the exciter ceiling's upper and lower limit (zeros, hidden, when it is off)."""
    zero = (t_grid, np.zeros_like(t_grid))
    out = {kind: (runs[kind].t, SIM_SIGNALS["Efd"][1](runs[kind].y)) if kind in present else zero
           for kind in pr.CONTROLLER_KINDS}
    o = inputs.options() if inputs is not None and inputs.exciter_ceiling else None
    for name in CEILING_SERIES:
        value = getattr(o, name) if o is not None else None
        out[name] = zero if value is None else (t_grid, np.full_like(t_grid, float(value)))
    return out


def current_traces(runs: dict[str, pr.RunRecord], present: set[str], t_grid: np.ndarray,
                   inputs: pa.DashInputs | None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The |I2| chart's traces: one per controller kind (NaN, not drawn, for a model without
    the vector-controlled inverter), then the current limit (zeros, hidden, when it is off)."""
    zero = (t_grid, np.zeros_like(t_grid))
    out = {kind: (runs[kind].t, SIM_SIGNALS["I2"][1](runs[kind].y)) if kind in present else zero
           for kind in pr.CONTROLLER_KINDS}
    i_max = inputs.options().I_max if inputs is not None else None
    out["I_max"] = zero if i_max is None else (t_grid, np.full_like(t_grid, float(i_max)))
    return out


def u_traces(runs: dict[str, pr.RunRecord], present: set[str],
             t_grid: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The ``u`` chart's traces in :func:`~owpp_dash.views.panel.u_series` order: applied, commanded."""
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    zero = (t_grid, np.zeros_like(t_grid))
    for kind in pr.CONTROLLER_KINDS[1:]:
        r = runs.get(kind)
        ok = r is not None and kind in present
        out[f"{kind} applied"] = (r.t, SIM_SIGNALS["u"][1](r.y)) if ok else zero  # type: ignore[union-attr]
        out[f"{kind} commanded"] = (r.t, U_CMD[1](r.y)) if ok else zero  # type: ignore[union-attr]
    return out


# ------------------------------------------------------------------ the renderer
