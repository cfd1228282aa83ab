"""Markdown tables of the dashboard: modes, ranked pairs, run metrics, the operating point."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from owpp_dash import names

__all__ = ["modes_table", "ranking_table", "metrics_table", "operating_point_table"]


def _md_escape(s: str) -> str:
    return s.replace("|", "\\|")


def modes_table(
    eigenvalues: np.ndarray,
    damping: np.ndarray,
    freq_hz: np.ndarray,
    dominant: Sequence[str],
    *,
    em_index: int,
    stale: bool = False,
) -> str:
    """Markdown table of the modes (one row per complex pair or real mode).

    Parameters
    ----------
    eigenvalues : ndarray of complex, shape (n,)
    damping : ndarray, shape (n,)
        Damping ratios (fraction).
    freq_hz : ndarray, shape (n,)
        Damped frequencies, Hz.
    dominant : sequence of str, length n
        The dominant states of each mode (from the participation factors).
    em_index : int
        Index of the EM mode (marked).
    stale : bool
        Prefix a STALE marker.

    Returns
    -------
    str
        Markdown; conjugates with negative imaginary part are omitted.
    """
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    rows = ["| | eigenvalue (1/s) | f (Hz) | ζ (%) | dominant states |",
            "|---|---|---|---|---|"]
    order = np.argsort(-lam.real)
    for i in order:
        v = lam[i]
        if v.imag < -1e-12:
            continue
        mark = "**EM**" if i == em_index or (abs(lam[i] - np.conj(lam[em_index])) < 1e-12
                                             ) else ""
        eig = f"{v.real:.3f} ± j{v.imag:.3f}" if v.imag > 1e-12 else f"{v.real:.3f}"
        z = damping[i]
        zs = f"{z * 100:.2f}" if math.isfinite(z) else "–"
        rows.append(f"| {mark} | {eig} | {freq_hz[i]:.3f} | {zs} | "
                    f"{_md_escape(dominant[i])} |")
    head = "**STALE** (last valid result)\n\n" if stale else ""
    return head + "\n".join(rows)


def ranking_table(
    pairs: Sequence[tuple[str, str]],
    score: np.ndarray,
    residue_mag: np.ndarray,
    residue_deg: np.ndarray,
    *,
    top: int | None = None,
    stale: bool = False,
) -> str:
    """Markdown table of the input-output pairs, best first (all of them by default).

    Parameters
    ----------
    pairs : sequence of (input, output)
        Pairs in ranked order (best first).
    score : ndarray, shape (n,)
        The joint measure the ranking is by (dimensionless).
    residue_mag, residue_deg : ndarray, shape (n,)
        Residue magnitude and angle (degrees) of each pair at the EM mode.
    top : int, optional
        Rows shown (default: every pair; the page's tab scrolls).
    stale : bool
        Prefix a STALE marker.

    Returns
    -------
    str
        Markdown.
    """
    rows = ["| # | input → output | joint measure | residue \\|R\\| | ∠R (°) |",
            "|---|---|---|---|---|"]
    for k, ((i, o), s, m, a) in enumerate(zip(pairs, score, residue_mag, residue_deg,
                                              strict=True)):
        if top is not None and k >= top:
            break
        rows.append(f"| {k + 1} | {names.pair(i, o)} | {s:.3g} | {m:.3g} | {a:.1f} |")
    head = "**STALE** (last valid result)\n\n" if stale else ""
    return head + "\n".join(rows)


def metrics_table(metrics: Mapping[str, Mapping[str, float]], units: Mapping[str, str]) -> str:
    """Markdown table comparing the runs' metrics.

    Parameters
    ----------
    metrics : mapping of run label to mapping of metric name to value
        E.g. ``{"none": {"overshoot": 0.1, ...}, "lead-lag": {...}}``.
    units : mapping of metric name to unit string
        Column unit shown in the header.

    Returns
    -------
    str
        Markdown table, one row per run.
    """
    if not metrics:
        return "_No finished run yet._"
    names: list[str] = []
    for m in metrics.values():
        for k in m:
            if k not in names:
                names.append(k)
    head = "| run | " + " | ".join(
        f"{k} ({units[k]})" if units.get(k) else k for k in names) + " |"
    rows = [head, "|---" * (len(names) + 1) + "|"]
    for label, m in metrics.items():
        cells = []
        for k in names:
            v = m.get(k)
            if v is None:
                cells.append("–")
            elif isinstance(v, str):
                cells.append(v)
            elif isinstance(v, float) and not math.isfinite(v):
                cells.append("∞" if v > 0 else "–")
            else:
                cells.append(f"{v:.4g}")
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def operating_point_table(values: Mapping[str, float], units: Mapping[str, str]) -> str:
    """Compact two-column markdown table of operating-point quantities.

    Parameters
    ----------
    values : mapping of str to float
        Quantity -> value.
    units : mapping of str to str
        Quantity -> unit.

    Returns
    -------
    str
        Markdown.
    """
    rows = ["| quantity | value |", "|---|---|"]
    for k, v in values.items():
        u = units.get(k, "")
        rows.append(f"| {names.display(k)} | {v:.4g} {u} |")
    return "\n".join(rows)


