"""Markdown tables of the dashboard: modes, ranked pairs, run metrics, the operating point."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from owpp_dash.content import names

__all__ = ["modes_table", "ranking_table", "ranking_order", "RANKING_SORTS", "metrics_table",
           "operating_point_table"]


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


RANKING_SORTS: dict[str, str] = {
    "joint measure (best first)": "joint",
    "residue |R| (largest first)": "residue",
    "input, then joint measure": "input",
    "output, then joint measure": "output",
}
"""Orders the Ranking tab offers (label -> key of :func:`ranking_table`)."""


def ranking_order(pairs: Sequence[tuple[str, str]], score: np.ndarray, residue_mag: np.ndarray,
                  sort: str = "joint") -> list[int]:
    """Row order of the ranking table for a sort key (indices into ``pairs``).

    Parameters
    ----------
    pairs : sequence of (input, output), length n
        In ranked order (best joint measure first).
    score, residue_mag : ndarray, shape (n,)
    sort : {"joint", "residue", "input", "output"}
        "joint" keeps the ranked order; "residue" sorts by |R| descending;
        "input" / "output" group by the input / output (in the order of
        ``names.SIGNALS``: M1, δ1, M2, δ2, Pw, Qw, Upss) keeping the ranked
        order inside a group.

    Returns
    -------
    list of int
    """
    n = len(pairs)
    if sort == "joint":
        return list(range(n))
    if sort == "residue":
        return sorted(range(n), key=lambda k: (-float(np.nan_to_num(residue_mag[k], nan=-1.0)), k))
    if sort in ("input", "output"):
        side = 0 if sort == "input" else 1
        order = {name: j for j, name in enumerate(names.SIGNALS)}
        return sorted(range(n), key=lambda k: (order.get(pairs[k][side], len(order)), k))
    raise ValueError(f"unknown ranking order {sort!r}; choose one of "
                     f"{', '.join(RANKING_SORTS.values())}")


def ranking_table(
    pairs: Sequence[tuple[str, str]],
    score: np.ndarray,
    residue_mag: np.ndarray,
    residue_deg: np.ndarray,
    *,
    top: int | None = None,
    stale: bool = False,
    sort: str = "joint",
) -> str:
    """Markdown table of the input-output pairs (all of them by default).

    Parameters
    ----------
    pairs : sequence of (input, output)
        Pairs in ranked order (best first); ``#`` is this rank whatever the sort.
    score : ndarray, shape (n,)
        The joint measure the ranking is by (dimensionless).
    residue_mag, residue_deg : ndarray, shape (n,)
        Residue magnitude and angle (degrees) of each pair at the EM mode.
    top : int, optional
        Rows shown (default: every pair; the page's tab scrolls).
    stale : bool
        Prefix a STALE marker.
    sort : str
        Row order, a value of :data:`RANKING_SORTS` (see :func:`ranking_order`).

    Returns
    -------
    str
        Markdown.
    """
    rows = ["| # | input → output | joint measure | residue \\|R\\| | ∠R (°) |",
            "|---|---|---|---|---|"]
    for shown, k in enumerate(ranking_order(pairs, score, residue_mag, sort)):
        if top is not None and shown >= top:
            break
        (i, o), s, m, a = pairs[k], score[k], residue_mag[k], residue_deg[k]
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


