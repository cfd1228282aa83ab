"""The simulation runs as files: traces in the page's units (CSV), what each run was (JSON).

:func:`runs_csv` writes every run's traces in long format, one row per run
and sample, each column headed by its signal and unit. The units are the
page's: a signal the Simulation tab plots is converted as the tab converts it
(:data:`owpp_dash.views.panel.SIM_SIGNALS`, e.g. δ in degrees), every other signal
is in its model unit (:func:`owpp_dash.content.names.unit`). Values are rounded to
:data:`SIG_DIGITS` significant digits and a run longer than
:data:`MAX_SAMPLES` samples is decimated (every k-th sample kept, the last
always); the comment lines at the top of the file say both, run by run, so
nothing is dropped silently. :func:`simulation_figures` draws the same
(decimated) traces for ``figures.html``. :func:`runs_json` gives each run's
status, metrics (from the full traces) and controller parameters.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from owpp_dash import figures as fg
from owpp_dash.content import names
from owpp_dash.pipeline import runs as pr
from owpp_dash.views.metrics_view import status_words
from owpp_dash.views.panel import KIND_COLORS, SIM_SIGNALS, SIM_UNITS, U_CMD
from owpp_model.jsonsafe import json_safe

__all__ = ["MAX_SAMPLES", "SIG_DIGITS", "FIG_DIGITS", "keep_index", "signal_unit",
           "signal_values", "runs_csv", "runs_json", "simulation_figures"]

MAX_SAMPLES = 4001
"""Samples per run kept in ``runs.csv`` and ``figures.html``: 40 s at the simulator's
0.01 s step in full; a longer run is decimated to at most this many (and says so)."""
SIG_DIGITS = 7
"""Significant digits of the values in ``runs.csv``."""
FIG_DIGITS = 5
"""Significant digits of the values drawn in ``figures.html`` (a drawing needs fewer)."""


def keep_index(n: int, max_samples: int = MAX_SAMPLES) -> tuple[np.ndarray, int]:
    """The samples kept of a trace of ``n``: every ``step``-th and the last.

    Parameters
    ----------
    n : int
        Samples in the trace.
    max_samples : int
        At most this many are kept (≥ 2).

    Returns
    -------
    index : ndarray of int
        Increasing sample indices, the first and the last included.
    step : int
        1 when every sample is kept.
    """
    if max_samples < 2:
        raise ValueError(f"max_samples must be at least 2, got {max_samples}")
    if n <= max_samples:
        return np.arange(n), 1
    step = math.ceil((n - 1) / (max_samples - 2))      # room for the last sample
    idx = np.arange(0, n, step)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx, step


def _input_unit(inputs: Sequence[str]) -> str:
    units = sorted({names.unit(i) for i in inputs if i})
    if len(units) == 1:
        return units[0]
    return "pu or rad: the run's input unit" if units else "input unit"


def signal_unit(key: str, inputs: Sequence[str] = ()) -> str:
    """The unit a signal is exported in: the page's (:data:`SIM_UNITS`), else the model's.

    ``u`` and ``u_cmd`` are in the unit of the runs' inputs (``inputs``);
    ``fault`` is a flag (1 while the fault is on).
    """
    if key in ("u", "u_cmd"):
        return _input_unit(inputs)
    if key == "fault":
        return "1 = on"
    if key in SIM_UNITS:
        return SIM_UNITS[key]
    return names.unit(key) or "-"


def signal_values(key: str, y: Mapping[str, np.ndarray]) -> np.ndarray:
    """A recorded signal converted as the page converts it (δ to degrees), else as recorded."""
    if key in SIM_SIGNALS:
        return np.asarray(SIM_SIGNALS[key][1](dict(y)), dtype=float)
    return np.asarray(y[key], dtype=float)


def _signals(runs: Mapping[str, pr.RunRecord]) -> list[str]:
    out: list[str] = []
    for r in runs.values():
        out += [k for k in r.y if k not in out]
    return out


def _quote_row(row: Sequence[str]) -> str:
    """One CSV row (quoted where needed), no line end."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow(list(row))
    return buf.getvalue()


def _comment(runs: Mapping[str, pr.RunRecord], kept: Mapping[str, tuple[int, int, int]],
             header: Sequence[str]) -> list[str]:
    lines = ["# owpp-dash simulation traces: one row per run and sample (long format).",
             "# Units in each column header: the page's (delta in degrees as the Simulation tab "
             "shows it), the model's for the signals the page does not plot.",
             f"# Values rounded to {SIG_DIGITS} significant digits; empty cells are signals a "
             "run does not have.", *[f"# {h}" for h in header]]
    for label, (n, m, step) in kept.items():
        if step == 1:
            lines.append(f"# {label}: all {n} samples.")
        else:
            r = next(r for r in runs.values() if r.spec.label() == label)
            dt = float(r.t[step] - r.t[0]) if r.t.size > step else float("nan")
            lines.append(f"# {label}: DECIMATED, {m} of {n} samples kept (one in {step}, "
                         f"Δt = {dt:.3g} s, and the last); peaks between them are not in this "
                         "file, the metrics in runs.json are from the full trace.")
    return lines


def runs_csv(runs: Mapping[str, pr.RunRecord], *, max_samples: int = MAX_SAMPLES,
             header: Sequence[str] = ()) -> str:
    """Every run's traces in long format: run, ``t (s)``, then every signal with its unit.

    Parameters
    ----------
    runs : mapping of kind to RunRecord
    max_samples : int
        Samples kept per run (:func:`keep_index`).
    header : sequence of str
        Extra comment lines (e.g. the setting and disturbance of the runs).

    Returns
    -------
    str
        ``#`` comment lines (units, rounding, decimation per run), then the
        CSV (read it with ``pandas.read_csv(path, comment="#")``).
    """
    keys = _signals(runs)
    inputs = [r.spec.input for r in runs.values() if r.spec.kind != "none"]
    head = ["run", "t (s)", *[f"{k} ({signal_unit(k, inputs)})" for k in keys]]
    fmt = ",".join([f"%.{SIG_DIGITS}g"] * (1 + len(keys)))
    blocks: list[str] = []
    kept: dict[str, tuple[int, int, int]] = {}
    for r in runs.values():
        label = r.spec.label()
        idx, step = keep_index(r.t.size, max_samples)
        kept[label] = (r.t.size, idx.size, step)
        if idx.size == 0:
            continue
        cols = [np.asarray(r.t, dtype=float)[idx]]
        cols += [signal_values(k, r.y)[idx] if k in r.y else np.full(idx.size, np.nan)
                 for k in keys]
        numbers = "\n".join(fmt % tuple(row) for row in np.column_stack(cols).tolist())
        prefix = _quote_row([label]) + ","
        blocks.append(prefix + numbers.replace("nan", "").replace("\n", "\n" + prefix))
    lines = [*_comment(runs, kept, header), _quote_row(head), *blocks]
    return "\n".join(lines) + "\n"


def runs_json(runs: Mapping[str, pr.RunRecord], *, max_samples: int = MAX_SAMPLES) -> str:
    """Each run's status (also in words), message, metrics and controller parameters.

    Keyed by run label; ``parameters`` is the controller as designed or
    pre-trained (:func:`owpp_dash.pipeline.run_info.controller_parameters`),
    ``samples``/``samples_exported`` say how many samples the run has and how
    many ``runs.csv`` holds. No traces.
    """
    out = {}
    for r in runs.values():
        idx, _step = keep_index(r.t.size, max_samples)
        out[r.spec.label()] = {
            "controller": r.spec.kind, "input": r.spec.input, "output": r.spec.output,
            "design": r.spec.design, "target_zeta": r.spec.zeta, "status": r.status,
            "status_words": status_words(r) if r.t.size else r.status, "message": r.message,
            "t_end_s": float(r.t[-1]) if r.t.size else None, "samples": int(r.t.size),
            "samples_exported": int(idx.size), "metrics": r.metrics, "parameters": r.controller}
    return json.dumps(json_safe(out), indent=2, allow_nan=False)


def _round(x: np.ndarray, digits: int) -> np.ndarray:
    """``x`` rounded to ``digits`` significant digits (NaN/inf kept)."""
    x = np.asarray(x, dtype=float)
    finite = np.isfinite(x) & (x != 0.0)
    mag = np.zeros_like(x)
    mag[finite] = np.floor(np.log10(np.abs(x[finite])))
    e = (digits - 1 - mag).astype(int)
    out = x.copy()
    pos = finite & (e >= 0)
    out[pos] = np.round(x[pos] * 10.0 ** e[pos]) / 10.0 ** e[pos]
    neg = finite & (e < 0)
    out[neg] = np.round(x[neg] / 10.0 ** -e[neg]) * 10.0 ** -e[neg]
    return out


def simulation_figures(runs: Mapping[str, pr.RunRecord], *,
                       max_samples: int = MAX_SAMPLES) -> dict[str, dict[str, Any]]:
    """The Simulation tab's charts as static line figures (decimated as ``runs.csv``).

    One figure per plotted signal (:data:`SIM_SIGNALS`) and one of the
    commanded u (:data:`U_CMD`), every run a line in its kind's colour, the
    values rounded to :data:`FIG_DIGITS` significant digits.
    """
    if not runs:
        return {}
    colors = {r.spec.label(): KIND_COLORS[k] for k, r in runs.items() if k in KIND_COLORS}
    kept = {k: keep_index(r.t.size, max_samples)[0] for k, r in runs.items()}
    specs = {}
    for key, (label, fn) in {**SIM_SIGNALS, "u_cmd": U_CMD}.items():
        traces = {r.spec.label(): (_round(r.t[kept[k]], FIG_DIGITS),
                                   _round(np.asarray(fn(r.y), dtype=float)[kept[k]], FIG_DIGITS))
                  for k, r in runs.items()}
        specs[f"simulation {key}"] = fg.time_series_figure(label, label, traces, colors)
    return specs
