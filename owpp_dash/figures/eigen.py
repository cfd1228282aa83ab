"""Eigenvalues in the complex plane: the eigen map and the EM-mode root locus.

Both draw the same plane (constant-damping rays, the imaginary axis in red as
the stability limit, σ in 1/s and ω in rad/s): :func:`eigen_map` every mode at
one operating point, :func:`em_locus` the EM mode's path over a sweep.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from owpp_model.analysis.eigen import damping_ratio, frequency_hz

from .base import GRID, PALETTE, STALE_COLOR, FigureSpec, base_layout, finite_list

__all__ = ["eigen_map", "em_locus", "DAMPING_LINES"]

DAMPING_LINES: tuple[float, ...] = (0.0, 0.05, 0.1, 0.15, 0.3)
"""Damping ratios ζ whose rays are drawn by default."""

_LOCUS_COLOR = "#38a169"


def _check_damping(damping_lines: Sequence[float]) -> None:
    for z in damping_lines:
        if not 0.0 <= z < 1.0:
            raise ValueError(f"damping ratio {z} outside [0, 1)")


def _rays(damping_lines: Sequence[float], r: float) -> list[dict[str, Any]]:
    """Rays ``σ = -ζ |λ|`` of length ``r`` (ζ = 0, the stability limit, in red)."""
    out = []
    for z in damping_lines:
        s, w = -z * r, math.sqrt(1.0 - z * z) * r
        out.append({"type": "scatter", "mode": "lines", "name": f"ζ = {z:g}",
                    "x": [s, 0.0, s], "y": [w, 0.0, -w],
                    "line": {"dash": "dot", "width": 1, "color": "#e53e3e" if z == 0 else "#a0aec0"},
                    "hoverinfo": "skip", "showlegend": False})
    return out


def _ray_labels(damping_lines: Sequence[float], height: float) -> list[dict[str, Any]]:
    """"ζ=…" beside each ray, at staggered heights so that close rays' labels do not overlap."""
    ann = []
    for k, z in enumerate(zz for zz in damping_lines if zz > 0):
        yk = height * (0.95 - 0.08 * (k % 3))
        ann.append({"text": f"ζ={z:g}", "x": -z * yk / math.sqrt(1 - z * z), "y": yk,
                    "showarrow": False, "xanchor": "right", "font": {"size": 10, "color": "#718096"}})
    return ann


def _plane_axes(layout: dict[str, Any], x_range: Sequence[float], y_range: Sequence[float]) -> None:
    layout["xaxis"] = {"title": {"text": "real part σ (1/s)"}, "range": list(x_range),
                       "zeroline": True, "zerolinecolor": "#4a5568", "gridcolor": GRID}
    layout["yaxis"] = {"title": {"text": "imaginary part ω (rad/s)"}, "range": list(y_range),
                       "zeroline": True, "zerolinecolor": "#4a5568", "gridcolor": GRID}


def _mode_traces(lam: np.ndarray, em: complex, hover: list[str], stale: bool) -> list[dict]:
    """Trace 0: every eigenvalue; trace 1: the EM pair, circled."""
    return [{
        "type": "scatter", "mode": "markers", "name": "modes",
        "x": finite_list(lam.real), "y": finite_list(lam.imag), "text": hover,
        "marker": {"symbol": "x", "size": 9, "color": "#2d3748" if not stale else STALE_COLOR},
        "hovertemplate": "σ=%{x:.3f} 1/s, ω=%{y:.3f} rad/s<br>%{text}<extra></extra>",
    }, {
        "type": "scatter", "mode": "markers", "name": "EM mode",
        "x": [float(em.real), float(em.real)], "y": [float(em.imag), float(-em.imag)],
        "marker": {"symbol": "circle-open", "size": 16, "line": {"width": 3},
                   "color": "#e53e3e" if not stale else STALE_COLOR},
        "hovertemplate": "EM mode σ=%{x:.4f}, ω=%{y:.3f}<extra></extra>",
    }]


def _em_annotation(em: complex) -> dict[str, Any]:
    zeta = float(damping_ratio(em))
    return {"text": f"EM mode: {em.real:.3f} ± j{abs(em.imag):.3f}  (f = {float(frequency_hz(em)):.3f}"
                    f" Hz, ζ = {zeta * 100:.2f} %)",
            "xref": "paper", "yref": "paper", "x": 0.01, "y": 0.99, "xanchor": "left",
            "yanchor": "top", "showarrow": False, "bgcolor": "rgba(255,255,255,0.85)",
            "font": {"color": "#c53030" if em.real > 0 else "#2f855a"}}


def eigen_map(
    eigenvalues: np.ndarray,
    *,
    em_index: int,
    state_labels: Sequence[str] | None = None,
    damping_lines: Sequence[float] = DAMPING_LINES,
    extra: Mapping[str, np.ndarray] | None = None,
    stale: bool = False,
) -> FigureSpec:
    """Eigenvalues in the complex plane with constant-damping rays.

    Parameters
    ----------
    eigenvalues : ndarray of complex, shape (n,)
        Eigenvalues of the linearised model, 1/s.
    em_index : int
        Index of the electromechanical mode (drawn large, red, with its conjugate).
    state_labels : sequence of str, optional
        Hover label for each eigenvalue (e.g. its dominant state).
    damping_lines : sequence of float
        Damping ratios ζ whose rays ``σ = -ζ |λ|`` are drawn.
    extra : mapping of str to ndarray of complex, optional
        Further named point sets (e.g. the EM mode over a sweep).
    stale : bool
        Mark the figure stale.

    Returns
    -------
    dict
        Plotly figure spec; trace 0 holds all eigenvalues, trace 1 the EM pair.
    """
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    if not 0 <= em_index < lam.size:
        raise ValueError(f"em_index {em_index} outside 0..{lam.size - 1}")
    _check_damping(damping_lines)
    em = lam[em_index]
    hover = list(state_labels) if state_labels is not None else [""] * lam.size
    # A view that shows the EM mode well; faster modes sit to the left (zoom out).
    wmax = max(abs(em.imag) * 1.6, 2.0)
    x_lo, x_hi = min(-4.0, em.real * 2.0 - 1.0), max(1.0, em.real * 1.5 + 0.5)
    n_far = int(np.sum((lam.real < x_lo) | (np.abs(lam.imag) > wmax)))
    data = _mode_traces(lam, em, hover, stale) + _rays(damping_lines, math.hypot(x_lo, wmax) * 1.5)
    for name, pts in (extra or {}).items():
        p = np.asarray(pts, dtype=complex).ravel()
        data.append({"type": "scatter", "mode": "lines+markers", "name": name,
                     "x": finite_list(p.real), "y": finite_list(p.imag),
                     "marker": {"symbol": "circle", "size": 4, "color": _LOCUS_COLOR},
                     "line": {"width": 1, "color": _LOCUS_COLOR},
                     "hovertemplate": name + ": σ=%{x:.3f}, ω=%{y:.3f}<extra></extra>"})
    layout = base_layout("Eigenvalues (EM mode circled)", stale=stale)
    if extra:
        layout["showlegend"] = True
        layout["legend"] = {"x": 0.01, "y": 0.92, "xanchor": "left", "yanchor": "top",
                            "bgcolor": "rgba(255,255,255,0.85)", "font": {"size": 10}}
    ann = layout.setdefault("annotations", [])
    ann.append(_em_annotation(em))
    ann.extend(_ray_labels(damping_lines, wmax))
    if n_far:
        ann.append({"text": f"{n_far} faster mode(s) outside the view: zoom out",
                    "xref": "paper", "yref": "paper", "x": 0.01, "y": 0.01,
                    "xanchor": "left", "yanchor": "bottom", "showarrow": False,
                    "font": {"size": 10, "color": "#718096"}})
    _plane_axes(layout, (x_lo, x_hi), (-wmax, wmax))
    return {"data": data, "layout": layout}


_SYMBOLS = ("circle", "diamond", "square", "triangle-up", "cross")


def _locus_traces(k: int, name: str, x: np.ndarray, em: np.ndarray, x_name: str,
                  crange: tuple[float, float], cbar: str) -> list[dict[str, Any]]:
    """The path (markers coloured by the swept value) and its two end labels."""
    path = {"type": "scatter", "mode": "lines+markers", "name": name,
            "x": finite_list(em.real), "y": finite_list(em.imag),
            "text": [f"{x_name} = {v:.3f}" for v in x],
            "marker": {"color": finite_list(x), "colorscale": "Viridis", "size": 6,
                       "cmin": crange[0], "cmax": crange[1], "symbol": _SYMBOLS[k % len(_SYMBOLS)],
                       "showscale": k == 0, "colorbar": {"title": {"text": cbar}}},
            "line": {"color": PALETTE[k % len(PALETTE)], "width": 1},
            "hovertemplate": "%{text}<br>λ = %{x:.4f} %{y:+.4f}j<extra>" + name + "</extra>"}
    ends = [{"type": "scatter", "mode": "text", "showlegend": False, "hoverinfo": "skip",
             "x": [float(em[i].real)], "y": [float(em[i].imag)],
             "text": [f"{name}: {x_name}={x[i]:.2f}"], "textposition": pos, "textfont": {"size": 10}}
            for i, pos in ((0, "top left"), (-1, "bottom left"))]
    return [path, *ends]


def em_locus(
    paths: Mapping[str, tuple[np.ndarray, np.ndarray]],
    *,
    title: str,
    x_name: str,
    damping_lines: Sequence[float] = DAMPING_LINES,
    color_range: tuple[float, float] | None = None,
    colorbar_title: str | None = None,
) -> FigureSpec:
    """The EM mode's path in the complex plane over a sweep (a root locus).

    Parameters
    ----------
    paths : mapping of str to (x, em)
        Name -> swept values ``x``, shape (n,), and the EM eigenvalue at each,
        complex, shape (n,), 1/s. Points with a non-finite eigenvalue (no
        operating point there) are left out.
    title : str
    x_name : str
        Name (and unit) of the swept quantity, for the colour bar and hover.
    damping_lines : sequence of float
        Damping ratios ζ whose rays are drawn (ζ = 0 is the stability limit).
    color_range : (float, float), optional
        Swept values at the two ends of the colour scale (default: their range).
    colorbar_title : str, optional
        Title of the colour bar (default ``x_name``).

    Returns
    -------
    dict
        Plotly spec: the rays, then per path one trace of markers coloured by
        ``x`` and two text traces labelling its ends.
    """
    _check_damping(damping_lines)
    kept = {}
    for name, (x, em) in paths.items():
        x, em = np.asarray(x, float).ravel(), np.asarray(em, complex).ravel()
        if x.shape != em.shape:
            raise ValueError(f"path {name!r}: {x.size} swept values but {em.size} eigenvalues")
        ok = np.isfinite(em)
        if ok.any():
            kept[name] = (x[ok], em[ok])
    allx = np.concatenate([x for x, _ in kept.values()]) if kept else np.zeros(1)
    alle = np.concatenate([e for _, e in kept.values()]) if kept else np.array([-1 + 1j])
    crange = color_range or (float(allx.min()), float(allx.max()))
    re_lo, re_hi = min(float(alle.real.min()), 0.0), max(float(alle.real.max()), 0.0)
    im_lo, im_hi = min(float(alle.imag.min()), 0.0), float(alle.imag.max())
    pad_re, pad_im = 0.15 * (re_hi - re_lo) + 0.05, 0.15 * (im_hi - im_lo) + 0.2
    x_range, y_range = (re_lo - pad_re, re_hi + pad_re), (max(im_lo - pad_im, 0.0), im_hi + pad_im)
    data = _rays(damping_lines, 2.0 * math.hypot(x_range[0], y_range[1]))
    for k, (name, (x, em)) in enumerate(kept.items()):
        data.extend(_locus_traces(k, name, x, em, x_name, crange, colorbar_title or x_name))
    layout = base_layout(title)
    layout["showlegend"] = True
    layout.setdefault("annotations", []).extend(_ray_labels(damping_lines, y_range[1]))
    _plane_axes(layout, x_range, y_range)
    return {"data": data, "layout": layout}
