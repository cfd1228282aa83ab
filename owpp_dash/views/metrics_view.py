"""The runs' metrics as the page shows them: a table with names, units and the best marked.

Pure markdown builders (nothing here knows about viser or threads).

Two kinds of row are not like the others:

* **Limit rows** (time at the exciter ceiling, at the inverter current limit)
  appear only when a run modelled that limit (its flag was recorded, i.e. the
  model option is on). Without a ceiling the library reports 0 s, and a table
  saying "0 s at the ceiling" would tell a student that a limit which does not
  exist never acted.
* **Control-effort rows** (peak |applied u|, peak |commanded u|) are in the unit
  of each run's own input (Upss in pu of the exciter's reference, M2 as a
  modulation index, δ2 in rad): a best is marked only among runs on the same
  input, never across inputs, and *none* (no controller, no u) shows no value.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from owpp_dash.content import names
from owpp_dash.pipeline.runs import RunRecord
from owpp_model.simulation.exciter import EXCITER_SIGNAL
from owpp_model.simulation.metrics import METRIC_LABELS, best_runs
from owpp_model.simulation.result import CHOPPER_SIGNAL, CURRENT_SIGNAL, MODULATION_SIGNAL

__all__ = ["INPUT_ROWS", "LIMIT_ROWS", "METRIC_ROWS", "MetricsData", "metrics_data", "metrics_table",
           "status_words"]

METRIC_ROWS = ("itae_omega", "peak_domega", "peak_ddelta_deg", "overshoot_pct", "settling_time_s",
               "zeta_est", "zeta_em_cl", "zeta_min_cl", "peak_u", "peak_u_cmd", "time_at_limit_pct",
               "time_at_exciter_limit_s", "time_at_current_limit_s", "time_at_modulation_limit_s",
               "peak_chopper")
"""The metrics the table shows, in order (keys of :data:`owpp_model.simulation.metrics.METRIC_LABELS`);
the response's damping estimate sits beside the closed-loop eigenvalues' one."""
LIMIT_ROWS = {"time_at_exciter_limit_s": EXCITER_SIGNAL, "time_at_current_limit_s": CURRENT_SIGNAL,
              "time_at_modulation_limit_s": MODULATION_SIGNAL, "peak_chopper": CHOPPER_SIGNAL}
"""Rows of a limit only some models have -> the flag a run records when it models it."""
INPUT_ROWS = ("peak_u", "peak_u_cmd")
"""Rows in the unit of each run's input: compared only among runs on the same input."""
INPUT_ROW_WHAT = "in its input's unit, compared on the same input; lower is better"
"""The unit note of an :data:`INPUT_ROWS` row."""


def status_words(rec: RunRecord) -> str:
    """A run's status for a person: ``"pole slip at t = 8.8 s"``, ``"unstable (…)"``, ..."""
    t_end = float(rec.t[-1]) if rec.t.size else 0.0
    words = {
        "ok": "ok",
        "running": f"running (t = {t_end:.1f} s)",
        "pole_slip": f"pole slip at t = {t_end:.1f} s",
        "unstable": "unstable: the oscillation still grows at the end",
        "cancelled": f"stopped at t = {t_end:.1f} s",
        "diverged": f"diverged at t = {t_end:.1f} s",
        "controller_fault": f"controller fault at t = {t_end:.1f} s",
        "offshore_voltage_collapse": f"offshore voltage collapse at t = {t_end:.1f} s",
        "dc_voltage_collapse": f"DC voltage collapse at t = {t_end:.1f} s",
    }
    z = rec.metrics.get("zeta_est", math.nan) if rec.status == "ok" else math.nan
    if z < 0:    # no pole slip (yet), but a nonlinear run's swing grows: never just "ok"
        return f"no pole slip by t = {t_end:.1f} s, but the swing grows (ζ ≈ {z:.2f})"
    return words.get(rec.status, f"{rec.status}: {rec.message}")


def _cell(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, float) and math.isinf(v):
        return "∞"
    return f"{v:.3g}"


@dataclasses.dataclass(frozen=True)
class MetricsData:
    """The metrics table of the finished runs, as the page shows it (cells already formatted).

    Attributes
    ----------
    labels : tuple of str
        The runs' labels (one column each).
    status : tuple of str
        Each run's status in words (:func:`status_words`).
    rows : tuple of (str, str, tuple of str, tuple of bool)
        Per metric: its name, ``"<unit>; lower is better"`` (or higher), the
        cells (``"–"`` for none) and which cells are the best of the row.
    """

    labels: tuple[str, ...]
    status: tuple[str, ...]
    rows: tuple[tuple[str, str, tuple[str, ...], tuple[bool, ...]], ...]


def _marks(key: str, labels: tuple[str, ...], cells: tuple[str, ...],
           ok: Mapping[str, Mapping[str, float]], best: Mapping[str, str]) -> tuple[bool, ...]:
    """The best cells of a row among the ``ok`` runs (ties as shown all marked; none with one);
    ``best`` is :func:`~owpp_model.simulation.metrics.best_runs` of ``ok``."""
    top = _cell(ok[best[key]][key]) if key in best and len(ok) > 1 else None
    return tuple(top is not None and lab in ok and c == top
                 for lab, c in zip(labels, cells, strict=True))


def _input_row(key: str, labels: tuple[str, ...], done: Mapping[str, RunRecord],
               ok: Mapping[str, Mapping[str, float]]) -> tuple[tuple[str, ...], tuple[bool, ...]]:
    """Cells with the input's unit and marks per input (runs with a controller only)."""
    def value(r: RunRecord) -> str:
        shown = r.status in ("ok", "unstable") and r.spec.kind != "none"
        return _cell(r.metrics.get(key) if shown else None)

    values = tuple(value(done[lab]) for lab in labels)
    marks = [False] * len(labels)
    for inp in {done[lab].spec.input for lab in ok if done[lab].spec.kind != "none"}:
        group = {lab: m for lab, m in ok.items()
                 if done[lab].spec.kind != "none" and done[lab].spec.input == inp}
        for i, m in enumerate(_marks(key, labels, values, group, best_runs(group))):
            marks[i] = marks[i] or m
    cells = tuple(v if v == "–" else f"{v} {names.unit(done[lab].spec.input)}".rstrip()
                  for lab, v in zip(labels, values, strict=True))
    return cells, tuple(marks)


def metrics_data(runs: Mapping[str, RunRecord]) -> MetricsData | None:
    """The metrics of the finished runs (None when none has finished).

    The best of each row among the runs that finished ``"ok"`` is marked
    (:func:`owpp_model.simulation.metrics.best_runs` knows if lower or higher is better;
    ties as shown all marked; none with one ok run), for the control effort
    among the runs on the same input only (:data:`INPUT_ROWS`). Runs that lost
    synchronism or were stopped show no metrics; a limit's row is there only
    when a run modelled that limit (:data:`LIMIT_ROWS`).
    """
    done = {r.spec.label(): r for r in runs.values() if r.status != "running"}
    if not done:
        return None
    ok = {lab: r.metrics for lab, r in done.items() if r.status == "ok" and r.metrics}
    labels = tuple(done)
    best = best_runs(ok)
    rows = []
    for key in METRIC_ROWS:
        if key in LIMIT_ROWS and not any(LIMIT_ROWS[key] in r.y for r in done.values()):
            continue
        name, unit, better = METRIC_LABELS[key]
        if key in INPUT_ROWS:
            cells, marks = _input_row(key, labels, done, ok)
            rows.append((name, INPUT_ROW_WHAT, cells, marks))
            continue
        cells = tuple(_cell((done[lab].metrics if done[lab].status in ("ok", "unstable")
                             else {}).get(key)) for lab in labels)
        what = f"{unit}; {better} is better" if unit not in ("", "–") else f"{better} is better"
        rows.append((name, what, cells, _marks(key, labels, cells, ok, best)))
    return MetricsData(labels, tuple(status_words(done[lab]) for lab in labels), tuple(rows))


def metrics_table(runs: Mapping[str, RunRecord]) -> str:
    """Markdown: one column per finished run, one row per metric (label and unit).

    The data of :func:`metrics_data`; the best of each row bold with a ★.
    """
    d = metrics_data(runs)
    if d is None:
        return "_No finished run yet._"
    lines = ["| metric | " + " | ".join(_esc(x) for x in d.labels) + " |",
             "|---" * (len(d.labels) + 1) + "|", "| status | " + " | ".join(d.status) + " |"]
    for name, what, cells, marks in d.rows:
        shown = [f"**{c} ★**" if m else c for c, m in zip(cells, marks, strict=True)]
        lines.append(f"| {_esc(name)} ({what}) | " + " | ".join(shown) + " |")
    return "\n".join(lines)


def _esc(text: str) -> str:
    """Escape ``|`` for a markdown table cell."""
    return text.replace("|", "\\|")
