"""``figures.html`` of the export: what was computed (settings, metrics) above every figure.

:func:`figures_html` writes one self-contained page: plotly.js embedded (read
once per process, :func:`plotly_js`; :func:`plotly_part` is the same text
compressed once for :class:`owpp_dash.export.zipwrite.ZipWriter`), then the header
:func:`header_html` builds — the shareable link when there is one, the
operating point and model options, the disturbance, each controller's
parameters and the metrics table (names and units, the best of each row
marked ★, as on the page) — then the figures. :func:`figures_html_parts`
gives the page without plotly.js, as the text before and after it.
"""

from __future__ import annotations

import functools
import html
import threading
from collections.abc import Mapping, Sequence
from typing import Any

from owpp_dash import figures as fg
from owpp_dash.content import names
from owpp_dash.export.zipwrite import Deflated, deflated
from owpp_dash.views.metrics_view import MetricsData

__all__ = ["figures_html", "figures_html_parts", "header_html", "input_unit", "plotly_js",
           "plotly_part", "share_url", "warm_up"]

_INPUT_UNITS = {"P": "pu", "KA": "pu/pu", "D": "pu", "X3": "pu"}
"""Units of the dashboard inputs that are not signals (:mod:`owpp_dash.content.names` has the rest)."""
_DESIGN_KEYS = ("method", "reached", "achieved_zeta", "zeta_min")
"""The entries of a lead-lag's design record shown in the page (the JSON has all)."""
_CSS = ("body{font-family:sans-serif;max-width:1000px;margin:auto}"
        "table{border-collapse:collapse;margin:0.5em 0 1em}"
        "td,th{border:1px solid #cbd5e0;padding:2px 8px;text-align:left;font-size:13px}"
        "td.best{font-weight:bold}")


def input_unit(key: str) -> str:
    """The unit of a dashboard input (``"pu"``, ``"pu/pu"``; ``""`` for a choice)."""
    return _INPUT_UNITS.get(key, names.unit(key))


@functools.cache
def plotly_js() -> str:
    """The plotly.js bundle shipped with the ``plotly`` package (read once per process)."""
    from plotly.offline import get_plotlyjs

    return get_plotlyjs()


_PART_LOCK = threading.Lock()
_PART: list[Deflated] = []


def plotly_part() -> Deflated:
    """:func:`plotly_js` as UTF-8, deflated once per process (a part of ``figures.html``).

    Thread-safe: a second caller waits for the first one's result.
    """
    with _PART_LOCK:
        if not _PART:
            _PART.append(deflated(plotly_js().encode()))
        return _PART[0]


_WARM: list[threading.Thread] = []


def warm_up() -> threading.Thread:
    """Compute :func:`plotly_part` on a daemon thread (once per process), so that the first
    export need not; returns that thread.

    About 0.3-0.6 s of one core on this machine (reading and deflating 4.8 MB;
    zlib runs without the GIL). The dashboard calls it when a simulation has
    finished: off the page-load path, before the download that usually follows.
    """
    with _PART_LOCK:
        if not _WARM:
            _WARM.append(threading.Thread(target=plotly_part, name="export-warm-up", daemon=True))
            _WARM[0].start()
        return _WARM[0]


def share_url(share_query: str | None, base_url: str | None) -> str | None:
    """The shareable link: ``base_url`` with ``share_query`` as its query (None without a query).

    Without a ``base_url`` the query alone is returned, to be appended to the
    dashboard's address.
    """
    if not share_query:
        return None
    q = share_query.lstrip("?")
    if not base_url:
        return "?" + q
    return base_url + ("&" if "?" in base_url else "?") + q


def _text(v: Any) -> str:
    """A value as shown: floats to 6 significant digits, lists item by item, None as "–"."""
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_text(x) for x in v) + "]"
    return str(v)


def _e(v: Any) -> str:
    return html.escape(_text(v), quote=True)


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]],
           best: Sequence[Sequence[bool]] | None = None) -> str:
    out = ["<table><tr>" + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr>"]
    for i, row in enumerate(rows):
        cells = []
        for j, c in enumerate(row):
            mark = best is not None and j > 0 and best[i][j - 1]
            cells.append(f"<td class='best'>{_e(c)} ★</td>" if mark else f"<td>{_e(c)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    return "".join(out) + "</table>"


def _settings_rows(inputs: Mapping[str, Any]) -> list[list[Any]]:
    return [[names.display(k), v, "" if isinstance(v, (bool, str)) else input_unit(k)]
            for k, v in inputs.items()]


def _flat(d: Mapping[str, Any], prefix: str = "") -> list[list[Any]]:
    rows: list[list[Any]] = []
    for k, v in d.items():
        if k == "design" and isinstance(v, Mapping):
            v = {key: v[key] for key in _DESIGN_KEYS if key in v}
        if isinstance(v, Mapping):
            rows += _flat(v, f"{prefix}{k}.")
        else:
            rows.append([f"{prefix}{k}", v])
    return rows


def _controllers(controllers: Mapping[str, Mapping[str, Any]]) -> str:
    """One column per run, one row per parameter (blank where a controller has none)."""
    flat = {label: dict((k, v) for k, v in _flat(p) if k not in ("label", "kind"))
            for label, p in controllers.items() if p}
    keys: list[str] = []
    for d in flat.values():
        keys += [k for k in d if k not in keys]
    rows = [[k, *[d.get(k, "") for d in flat.values()]] for k in keys]
    return _table(["parameter", *flat], rows)


def _metrics(m: MetricsData) -> str:
    rows = [["status", *m.status]] + [[f"{name} ({what})", *cells]
                                      for name, what, cells, _marks in m.rows]
    best = [[False] * len(m.labels)] + [list(marks) for *_x, marks in m.rows]
    return _table(["metric", *m.labels], rows, best)


def _event_text(e: Mapping[str, Any]) -> str:
    if e.get("type") == "step":
        return f"step of {e['input']} by {e['value']:+.4g} {e['unit']}"
    if e.get("type") == "fault":
        return (f"three-phase fault at {e['location']}, {e['cycles']:g} cycles = "
                f"{e['duration_s']:.4g} s, cleared at {e['cleared_at_s']:.4g} s")
    return ", ".join(f"{k} = {v}" for k, v in e.items())


def _disturbance(d: Mapping[str, Any]) -> str:
    events = [[e.get("type"), e.get("t_s"), _event_text(e)] for e in d.get("events", ())]
    return (f"<p>{_e(d.get('description', ''))} — {_e(d.get('model', ''))} model, "
            f"simulated to t = {_e(d.get('t_end_s'))} s (step {_e(d.get('dt_s'))} s).</p>"
            + _table(["event", "t (s)", "what"], events))


def header_html(*, share: str | None = None, inputs: Mapping[str, Any] | None = None,
                runs_inputs: Mapping[str, Any] | None = None,
                disturbance: Mapping[str, Any] | None = None,
                controllers: Mapping[str, Mapping[str, Any]] | None = None,
                metrics: MetricsData | None = None) -> str:
    """The settings and results above the figures, as HTML.

    Parameters
    ----------
    share : str, optional
        The shareable link (:func:`share_url`).
    inputs : mapping, optional
        The analysis's inputs (``dataclasses.asdict(DashInputs)``).
    runs_inputs : mapping, optional
        The inputs the runs were computed at, when they differ from ``inputs``.
    disturbance : mapping, optional
        :func:`owpp_dash.pipeline.run_info.disturbance_dict`.
    controllers : mapping of run label to parameters, optional
        :func:`owpp_dash.pipeline.run_info.controller_parameters` of each run.
    metrics : MetricsData, optional
        :func:`owpp_dash.views.metrics_view.metrics_data` of the runs.
    """
    parts = []
    if share:
        parts.append(f"<p><b>Shareable link</b> (opens the dashboard at these settings): "
                     f"<a href='{_e(share)}'>{_e(share)}</a></p>")
    if inputs:
        parts.append("<h2>Operating point and model options</h2>"
                     + _table(["setting", "value", "unit"], _settings_rows(inputs)))
    if runs_inputs and runs_inputs != inputs:
        parts.append("<h2>The simulations were computed at another setting</h2>"
                     + _table(["setting", "value", "unit"], _settings_rows(runs_inputs)))
    if disturbance:
        parts.append("<h2>Disturbance</h2>" + _disturbance(disturbance))
    if metrics is not None:
        parts.append("<h2>Metrics of the finished runs</h2><p>★ the best of each row.</p>"
                     + _metrics(metrics))
    if controllers:
        parts.append("<h2>Controllers</h2><p>As designed or pre-trained, before each run "
                     "(settings.json has every entry).</p>" + _controllers(controllers))
    return "".join(parts)


def figures_html_parts(specs: Mapping[str, Mapping[str, Any]], *, title: str = "owpp-dash",
                       header: str = "") -> tuple[str, str]:
    """:func:`figures_html` without plotly.js: the text before it and the text after it."""
    before = (f"<!doctype html><html><head><meta charset='utf-8'><title>{_e(title)}</title>"
              "<script>")
    parts = [f"</script><style>{_CSS}</style></head><body><h1>{_e(title)}</h1>", header]
    if specs:
        parts.append("<h2>Figures</h2>")
    for k, (name, spec) in enumerate(specs.items()):
        div = f"fig{k}"
        # "</" would end the script element early
        payload = fg.PrebuiltFigure(dict(spec)).to_json().replace("</", "<\\/")  # type: ignore[arg-type]
        parts.append(f"<h3>{_e(name)}</h3><div id='{div}'></div>"
                     f"<script>(function(){{var f={payload};"
                     f"Plotly.newPlot('{div}', f.data, f.layout, {{responsive: true}});}})();"
                     "</script>")
    parts.append("</body></html>")
    return before, "".join(parts)


def figures_html(specs: Mapping[str, Mapping[str, Any]], *, title: str = "owpp-dash",
                 header: str = "") -> str:
    """One self-contained HTML page: ``header`` (see :func:`header_html`), then every figure.

    Parameters
    ----------
    specs : mapping of name to plotly figure spec
    title : str
        Page title.
    header : str
        HTML placed above the figures.

    Returns
    -------
    str
        HTML that renders without network access (plotly.js embedded).
    """
    before, after = figures_html_parts(specs, title=title, header=header)
    return before + plotly_js() + after
