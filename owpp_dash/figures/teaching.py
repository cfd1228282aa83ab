"""Figures and tables of the *Mode & controller* tab: mode shape, participation, gain locus, parameters.

Plain numbers in (computed by ``owpp_model``: :mod:`owpp_model.analysis.mode_shape`,
:mod:`owpp_model.controllers.locus`), plotly specs or markdown out; no physics.

- :func:`mode_shape_compass`: the EM mode's normalised right eigenvector as
  arrows on a compass (length ``|v_k|``, angle the phase relative to δ);
- :func:`participation_bars`: the EM mode's participation factor per state;
- :func:`gain_locus_figure`: the EM eigenvalue as the controller gain goes
  from 0 to 2× its design, the other closed-loop modes faint, ζ rays;
- :func:`mode_shape_table`, :func:`eigen_table`, :func:`key_value_table`,
  :func:`params_table`: the markdown beside them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from owpp_model.analysis.eigen import damping_ratio

from .bars import measure_bars
from .base import GRID, STALE_COLOR, FigureSpec, base_layout, finite_list
from .eigen import DAMPING_LINES, _check_damping, _plane_axes, _ray_labels, _rays

__all__ = ["mode_shape_compass", "participation_bars", "gain_locus_figure", "mode_shape_table",
           "eigen_table", "key_value_table", "params_table", "RADIAL_TITLE", "GAIN_TITLE"]

RADIAL_TITLE = "|vₖ| / max |v| (units differ per state)"
"""Radial axis title of the compass (the magnitudes are in each state's own unit)."""
GAIN_TITLE = "gain / design gain"
"""Colour-bar title of the gain locus (a dimensionless multiple of K)."""
STATE_COLORS = ("#2b6cb0", "#c53030", "#2f855a", "#dd6b20", "#6b46c1", "#319795", "#97266d")
"""Arrow colour of the k-th state (distinct hues; δ blue, Δω red, E'q green, Efd orange, Vdc violet)."""
_TIP_MIN = 0.12
"""Arrows shorter than this (of the longest) get no tip label: the centre would be a blur."""
MARKS = ((0.0, "open loop (0×)", "square", "#2d3748"), (1.0, "design (1×)", "star", "#c05621"),
         (2.0, "2× design", "diamond", "#6b46c1"))
"""Gain multiples marked on the locus: (g, label, marker symbol, colour)."""


def _deg(angle: float, decimals: int = 0) -> str:
    """A signed angle in degrees without a negative zero, e.g. ``"+84°"``, ``"0°"``."""
    text = f"{angle:+.{decimals}f}"
    return (text[1:] if float(text) == 0 else text) + "°"


def _zeta(lam: complex) -> float:
    return float(damping_ratio(lam))


def mode_shape_compass(labels: Sequence[str], shape: np.ndarray, *, eigenvalue: complex,
                       reference: str = "δ", stale: bool = False) -> FigureSpec:
    """The mode shape as a compass: one arrow per state from the origin.

    Drawn on cartesian axes of equal scale (``x = |v| cos θ``, ``y = |v| sin θ``)
    with polar grid circles and 45° rays as layout shapes: the page's plotly
    bundle has the cartesian traces only (see :mod:`owpp_dash.page.plotly_bundle`).

    Parameters
    ----------
    labels : sequence of str
        Display name of each state, length n.
    shape : ndarray, complex, shape (n,)
        Normalised right eigenvector (largest magnitude 1, the reference at 0°).
    eigenvalue : complex
        The mode, 1/s (in the title).
    reference : str
        Display name of the state at 0°.
    stale : bool
        Grey arrows and a STALE title.

    Returns
    -------
    dict
        Plotly spec: one ``scatter`` trace per state, in state order, from the
        origin to ``(Re v_k, Im v_k)``; its ``customdata`` is
        ``[[0, 0], [|v_k|, arg v_k in degrees]]``; named with magnitude and angle.
    """
    v = np.asarray(shape, dtype=complex).ravel()
    if len(labels) != v.size:
        raise ValueError(f"{len(labels)} labels but {v.size} components")
    mag, ang = np.abs(v), np.degrees(np.angle(v))
    data = []
    for k, (lab, r, th) in enumerate(zip(labels, mag, ang, strict=True)):
        color = STALE_COLOR if stale else STATE_COLORS[k % len(STATE_COLORS)]
        x, y = float(r * math.cos(math.radians(th))), float(r * math.sin(math.radians(th)))
        data.append({"type": "scatter", "mode": "lines+markers+text",
                     "name": f"{lab}: {r:.3g} ∠ {_deg(th)}",
                     "x": [0.0, x], "y": [0.0, y],
                     "customdata": [[0.0, 0.0], [float(r), float(th)]],
                     "text": ["", lab if r >= _TIP_MIN else ""], "textposition": "top center",
                     "textfont": {"size": 12, "color": color},
                     "line": {"color": color, "width": 3},
                     "marker": {"size": [0, 9], "color": color, "symbol": "circle"},
                     "hovertemplate": (f"{lab}: |v| = %{{customdata[0]:.4g}}, "
                                       "angle %{customdata[1]:.1f}°<extra></extra>")})
    title = (f"EM mode shape λ = {eigenvalue.real:.3f} ± j{abs(eigenvalue.imag):.3f} 1/s "
             f"(right eigenvector, {reference} at 0°)")
    layout = base_layout(title, stale=stale)
    layout["showlegend"] = True
    layout["legend"] = {"x": 1.02, "y": 1.0, "xanchor": "left", "font": {"size": 11},
                        "title": {"text": "state: |v| ∠ angle"}}
    layout["margin"] = {"l": 40, "r": 10, "t": 48, "b": 40}
    lim = [-COMPASS_LIMIT, COMPASS_LIMIT]
    layout["plot_bgcolor"] = "#f7f9fc"
    layout["xaxis"] = {"range": lim, "domain": [0.0, 0.66], "showgrid": False, "zeroline": False,
                       "showticklabels": False, "fixedrange": True}
    # equal scale: a circle is a circle, angles are true
    layout["yaxis"] = {"range": lim, "scaleanchor": "x", "scaleratio": 1.0, "showgrid": False,
                       "zeroline": False, "showticklabels": False, "fixedrange": True,
                       "title": {"text": RADIAL_TITLE, "font": {"size": 10}}}
    layout["shapes"] = _compass_grid()
    annotations = layout.setdefault("annotations", [])
    annotations.extend(_compass_labels())
    annotations.append({
        "text": f"angle: phase relative to {reference} (°), counter-clockwise = leads",
        "xref": "paper", "yref": "paper", "x": 0.33, "y": -0.07, "xanchor": "center",
        "yanchor": "top", "showarrow": False, "font": {"size": 11, "color": "#4a5568"}})
    return {"data": data, "layout": layout}


COMPASS_RINGS = (0.25, 0.5, 0.75, 1.0)
"""Radii of the compass' grid circles (of the longest arrow)."""
COMPASS_RAY_DEG = 45
"""Angle between the compass' grid rays, degrees."""
COMPASS_LIMIT = 1.3
"""Half-width of the compass' square axes (room for the angle labels outside r = 1)."""


def _compass_grid() -> list[dict[str, Any]]:
    """Grid circles and rays of the compass, as plotly layout shapes (drawn below the arrows)."""
    line = {"color": GRID, "width": 1}
    out: list[dict[str, Any]] = [
        {"type": "circle", "xref": "x", "yref": "y", "x0": -r, "y0": -r, "x1": r, "y1": r,
         "line": line, "layer": "below"} for r in COMPASS_RINGS]
    for deg in range(0, 360, COMPASS_RAY_DEG):
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        out.append({"type": "line", "xref": "x", "yref": "y", "x0": 0.0, "y0": 0.0,
                    "x1": c, "y1": s, "line": line, "layer": "below"})
    return out


def _compass_labels() -> list[dict[str, Any]]:
    """Angle labels outside the unit circle and radius labels on the 90° ray."""
    out = []
    for deg in range(0, 360, COMPASS_RAY_DEG):
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        text = f"{deg if deg <= 180 else deg - 360}°"
        out.append({"text": text, "x": 1.15 * c, "y": 1.12 * s, "xref": "x", "yref": "y",
                    "showarrow": False, "font": {"size": 10, "color": "#4a5568"}})
    for r in COMPASS_RINGS[1::2]:
        out.append({"text": f"{r:g}", "x": 0.0, "y": r, "xref": "x", "yref": "y",
                    "xanchor": "left", "yanchor": "bottom", "showarrow": False,
                    "font": {"size": 9, "color": "#718096"}})
    return out


def participation_bars(labels: Sequence[str], participation: np.ndarray, *,
                       stale: bool = False) -> FigureSpec:
    """The mode's participation factor per state (the largest highlighted).

    Parameters
    ----------
    labels : sequence of str
        State labels, length n.
    participation : ndarray, shape (n,)
        ``p_k``, dimensionless, summing to 1.
    stale : bool

    Returns
    -------
    dict
        Plotly spec (:func:`~owpp_dash.figures.bars.measure_bars`) with an x-axis title.
    """
    p = np.asarray(participation, dtype=float).ravel()
    spec = measure_bars(list(labels), p, title="Participation of each state in the EM mode",
                        y_title="participation pₖ (no unit, Σ = 1)",
                        kind="state", highlight=labels[int(np.argmax(p))] if p.size else None,
                        stale=stale)
    spec["layout"]["xaxis"]["title"] = {"text": "state (unit of its variable)"}
    return spec


def _em_segments(g: np.ndarray, em: np.ndarray, switched: np.ndarray
                 ) -> tuple[list[float | None], list[float | None], list[float | None]]:
    """x, y, colour of the EM path with a gap before every branch switch (and NaN point)."""
    xs: list[float | None] = []
    ys: list[float | None] = []
    cs: list[float | None] = []
    for gi, lam, sw in zip(g, em, switched, strict=True):
        if sw and xs:
            xs.append(None)
            ys.append(None)
            cs.append(None)
        ok = np.isfinite(lam)
        xs.append(float(lam.real) if ok else None)
        ys.append(float(lam.imag) if ok else None)
        cs.append(float(gi))
    return xs, ys, cs


def _view(em: np.ndarray, switched: np.ndarray) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis ranges that show the EM path up to its first branch switch (all of it without one),
    the imaginary axis and the upper half plane."""
    first = np.flatnonzero(switched)
    shown = em[:first[0]] if first.size else em
    ok = shown[np.isfinite(shown)]
    ok = ok if ok.size else np.array([-1.0 + 1.0j])
    re_lo, re_hi = min(float(ok.real.min()), 0.0), max(float(ok.real.max()), 0.0)
    im_hi = float(np.abs(ok.imag).max())
    pad_re, pad_im = 0.15 * (re_hi - re_lo) + 0.1, 0.15 * im_hi + 0.2
    return (re_lo - pad_re, re_hi + pad_re), (0.0, im_hi + pad_im)


def _unstable_note(g: np.ndarray, least_stable: np.ndarray, y: float) -> dict[str, Any] | None:
    """A warning when a closed-loop mode other than the EM mode is unstable at some gain."""
    bad = np.flatnonzero(np.isfinite(least_stable) & (least_stable.real > 1e-9))
    if bad.size == 0:
        return None
    end = complex(least_stable[-1])
    where = (f" (at {g[-1]:g}×: {end.real:.2f} ± j{abs(end.imag):.2f} 1/s)"
             if bad[-1] == g.size - 1 else "")
    return {"text": f"⚠ another closed-loop mode is unstable from {g[bad[0]]:g}×{where}",
            "xref": "paper", "yref": "paper", "x": 0.01, "y": y, "xanchor": "left",
            "yanchor": "bottom", "showarrow": False, "bgcolor": "rgba(255,255,255,0.9)",
            "font": {"size": 11, "color": "#c53030"}}


def _switch_note(g: np.ndarray, em: np.ndarray, switched: np.ndarray) -> dict[str, Any]:
    """The annotation saying where the EM rule changed branch and where the path went on."""
    i = int(np.flatnonzero(switched)[0])
    end = complex(em[-1])
    return {"text": (f"From {g[i]:g}× another branch carries most of the δ, Δω participation and the "
                     f"EM rule follows it,<br>out of this view (at {g[-1]:g}×: {end.real:.2f} "
                     f"± j{abs(end.imag):.2f} 1/s): zoom out to see it"),
            "xref": "paper", "yref": "paper", "x": 0.01, "y": 0.02, "xanchor": "left",
            "yanchor": "bottom", "showarrow": False, "align": "left",
            "bgcolor": "rgba(255,255,255,0.9)", "font": {"size": 10, "color": "#4a5568"}}


def _mark_traces(g: np.ndarray, em: np.ndarray, K: float, k_unit: str) -> list[dict[str, Any]]:
    out = []
    for gm, label, symbol, color in MARKS:
        hit = np.flatnonzero(np.abs(g - gm) <= 1e-12)
        if hit.size == 0 or not np.isfinite(em[hit[0]]):
            continue
        lam = complex(em[hit[0]])
        name = f"{label}: K = {gm * K + 0.0:.3g} {k_unit}, ζ = {_zeta(lam):.3f}"
        out.append({"type": "scatter", "mode": "markers+text", "name": name,
                    "x": [lam.real], "y": [lam.imag], "text": [f"<b>{gm:g}×</b>"],
                    "textposition": "top right", "textfont": {"size": 13, "color": color},
                    "marker": {"symbol": symbol, "size": 15, "color": color,
                               "line": {"width": 1, "color": "#ffffff"}},
                    "hovertemplate": f"{label}<br>λ = %{{x:.4f}} %{{y:+.4f}}j<extra></extra>"})
    return out


def gain_locus_figure(gains: np.ndarray, em: np.ndarray, eigenvalues: np.ndarray,
                      switched: np.ndarray, *, K: float, k_unit: str,
                      least_stable: np.ndarray | None = None,
                      damping_lines: Sequence[float] = DAMPING_LINES,
                      stale: bool = False) -> FigureSpec:
    """Root locus of the EM mode in the controller gain, 0 … 2× the design.

    Parameters
    ----------
    gains : ndarray, shape (G,)
        Gain multiples g (dimensionless).
    em : ndarray, complex, shape (G,)
        The EM eigenvalue at each, 1/s (NaN: none, drawn as a gap).
    eigenvalues : ndarray, complex, shape (G, N)
        Every closed-loop eigenvalue at each gain (drawn faint).
    switched : ndarray of bool, shape (G,)
        The EM rule changed branch at this gain: the path is broken there.
    K : float
        The design gain (1×), in ``k_unit``.
    least_stable : ndarray, complex, shape (G,), optional
        The other closed-loop mode with the largest real part at each gain
        (``GainLocus.least_stable_other()``): a warning says from which gain
        one is unstable.
    k_unit : str
        Unit of K, e.g. ``"pu/rad"``.
    damping_lines : sequence of float
        ζ of the rays drawn.
    stale : bool

    Returns
    -------
    dict
        Plotly spec: the ζ rays, the other closed-loop modes, the EM path
        coloured by g, then one marker trace per mark of :data:`MARKS` present.
    """
    _check_damping(damping_lines)
    g = np.asarray(gains, dtype=float).ravel()
    em = np.asarray(em, dtype=complex).ravel()
    ev = np.asarray(eigenvalues, dtype=complex)
    sw = np.asarray(switched, dtype=bool).ravel()
    if not (g.shape == em.shape == sw.shape and ev.shape[0] == g.size):
        raise ValueError(f"gains {g.shape}, em {em.shape}, switched {sw.shape} and eigenvalues "
                         f"{ev.shape} do not match")
    x_range, y_range = _view(em, sw)
    data = _rays(damping_lines, 2.0 * math.hypot(x_range[0], y_range[1]))
    others = ev[(ev.imag >= -1e-12) & ~(np.abs(ev - em[:, None]) <= 1e-12)]
    data.append({"type": "scatter", "mode": "markers", "name": "other closed-loop modes",
                 "x": finite_list(others.real), "y": finite_list(others.imag),
                 "marker": {"size": 4, "color": "#a0aec0", "symbol": "circle"},
                 "hovertemplate": "other mode σ=%{x:.3f}, ω=%{y:.3f}<extra></extra>"})
    xs, ys, cs = _em_segments(g, em, sw)
    data.append({"type": "scatter", "mode": "lines+markers", "name": "EM mode (EM rule)",
                 "x": xs, "y": ys, "text": [f"g = {c:.2f}×" if c is not None else "" for c in cs],
                 "line": {"color": "#c53030" if not stale else STALE_COLOR, "width": 2},
                 "marker": {"size": 7, "color": [0.0 if c is None else c for c in cs],
                            "colorscale": "Viridis", "cmin": float(g.min()), "cmax": float(g.max()),
                            "showscale": True,
                            "colorbar": {"title": {"text": GAIN_TITLE}, "thickness": 12}},
                 "hovertemplate": "%{text}: λ = %{x:.4f} %{y:+.4f}j<extra></extra>"})
    data.extend(_mark_traces(g, em, K, k_unit))
    layout = base_layout("Root locus of the EM mode in the controller gain (0 … 2× design)",
                         stale=stale)
    layout["showlegend"] = True
    layout["legend"] = {"orientation": "h", "x": 0.0, "y": -0.18, "yanchor": "top",
                        "font": {"size": 11}}
    layout["margin"] = {"l": 58, "r": 14, "t": 40, "b": 40}
    ann = layout.setdefault("annotations", [])
    ann.extend(_ray_labels(damping_lines, y_range[1]))
    if sw.any():
        ann.append(_switch_note(g, em, sw))
    warn = (None if least_stable is None else
            _unstable_note(g, np.asarray(least_stable, complex).ravel(), 0.14 if sw.any() else 0.02))
    if warn is not None:
        ann.append(warn)
    _plane_axes(layout, x_range, y_range)
    return {"data": data, "layout": layout}


def _esc(text: str) -> str:
    return text.replace("|", "\\|")


def mode_shape_table(labels: Sequence[str], units: Sequence[str], shape: np.ndarray,
                     participation: np.ndarray) -> str:
    """Markdown: per state the normalised |v_k| (in its own unit), the angle and p_k."""
    v = np.asarray(shape, dtype=complex).ravel()
    p = np.asarray(participation, dtype=float).ravel()
    lines = ["| state (unit) | \\|vₖ\\| / max \\|v\\| | angle vs δ | participation pₖ |",
             "|---|---|---|---|"]
    for lab, u, vk, pk in zip(labels, units, v, p, strict=True):
        lines.append(f"| {_esc(lab)} ({u}) | {abs(vk):.3g} | {_deg(math.degrees(np.angle(vk)), 1)} | "
                     f"{pk:.3f} |")
    lines.append(f"| **sum** | | | {p.sum():.3f} |")
    return "\n".join(lines)


def eigen_table(eigenvalues: np.ndarray, dominant: Sequence[str], *, em_index: int) -> str:
    """Markdown: closed-loop modes (one of each pair), least damped first, the EM mode marked.

    Parameters
    ----------
    eigenvalues : ndarray, complex, shape (N,)
        1/s.
    dominant : sequence of str, length N
        The dominant states of each mode.
    em_index : int
        Column of the EM mode.
    """
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    em = lam[em_index]
    keep = [i for i in range(lam.size) if lam[i].imag >= -1e-12]
    keep.sort(key=lambda i: _zeta(lam[i]))
    lines = ["| | eigenvalue (1/s) | f (Hz) | ζ | dominant states |", "|---|---|---|---|---|"]
    for i in keep:
        v = lam[i]
        mark = "**EM**" if abs(v - em) <= 1e-12 * max(1.0, abs(em)) else ""
        eig = f"{v.real:.3f} ± j{v.imag:.3f}" if v.imag > 1e-12 else f"{v.real:.3f}"
        f = f"{abs(v.imag) / (2 * math.pi):.3f}" if v.imag > 1e-12 else "–"
        lines.append(f"| {mark} | {eig} | {f} | {_zeta(v):.3f} | "
                     f"{_esc(dominant[i])} |")
    return "\n".join(lines)


def key_value_table(title: str, rows: Sequence[tuple[str, str]]) -> str:
    """Markdown: a two-column table with a bold title row."""
    lines = [f"| **{_esc(title)}** | |", "|---|---|"]
    lines += [f"| {_esc(k)} | {_esc(v)} |" for k, v in rows]
    return "\n".join(lines)


def params_table(rows: Sequence[tuple[str, float, str, str, bool]]) -> str:
    """Markdown: one row per parameter (name, value, unit, meaning), changed ones marked.

    Parameters
    ----------
    rows : sequence of (name, value, unit, meaning, changed)
        ``changed``: the value differs from the paper's default (shown bold, with a ✎).
    """
    lines = ["| parameter | value | unit | meaning |", "|---|---|---|---|"]
    for name, value, unit, meaning, changed in rows:
        val = f"{value:.4g}"
        val = f"**{val}** ✎" if changed else val
        lines.append(f"| `{name}` | {val} | {unit} | {_esc(meaning)} |")
    return "\n".join(lines)
