"""Running a report: the chosen sections in order, then ``index.html`` and ``summary.json``."""

from __future__ import annotations

import dataclasses
import html
import json
import sys
import time
import traceback
from collections.abc import Sequence
from typing import Any, TextIO

from owpp_model.jsonsafe import json_safe
from owpp_model.model.params import HEAVY, LIGHT

from . import html as page_html
from .context import CONDITIONS, ReportContext, Section, SectionResult, check_sections, opts_text
from .sections import SECTIONS
from .staging import staged_output

__all__ = ["UnknownSectionError", "run_report", "select_sections"]


class UnknownSectionError(ValueError):
    """A section key that the report does not have."""


Done = tuple[Section, SectionResult | None, str, float]


def select_sections(sections: Sequence[Section], only: Sequence[str] | None) -> list[Section]:
    """The sections whose keys are in ``only`` (all if None), in registry order."""
    check_sections(sections)
    keys = [s.key for s in sections]
    unknown = [k for k in (only or []) if k not in keys]
    if unknown:
        raise UnknownSectionError(f"unknown report section(s) {unknown}; available: {keys}")
    return [s for s in sections if only is None or s.key in only]


def _index(ctx: ReportContext, done: list[Done]) -> None:
    items = []
    for sec, res, err, dt in done:
        if res is None:
            items.append(f"<li><b>{html.escape(sec.title)}</b>: <span style='color:#b00'>failed: "
                         f"{html.escape(err)}</span></li>")
            continue
        links = ", ".join(f"<a href='{html.escape(fn)}'>{html.escape(fn)}</a>" for fn in res.files)
        items.append(f"<li><b>{html.escape(sec.title)}</b> ({links}, {dt:.2f} s)<br>{res.caption}</li>")
    body = (f"<p>{opts_text(ctx.options)}. Parameters: paper Appendix B "
            "(<code>SystemParams()</code>), Table 1 conditions with SG loading light P = "
            f"{LIGHT.P}, heavy P = {HEAVY.P} pu. All numbers: <a href='summary.json'>summary.json</a>."
            f"{' Quick mode: ' + str(ctx.n_sweep) + ' sweep points.' if ctx.quick else ''}</p>"
            f"<ul>{''.join(items)}</ul>")
    page_html.write_text(ctx.out, "index.html", page_html.page(
        "owpp-report: input-output selection for the EM mode", body, back=False))


def _run_one(ctx: ReportContext, sec: Section, label: str, stream: TextIO) -> Done:
    print(f"{label} {sec.key}: {sec.title} ...", end="", file=stream, flush=True)
    t0 = time.perf_counter()
    try:
        res = sec.func(ctx)
    except Exception as e:  # noqa: BLE001 - a failed section is reported, the rest still run
        msg = f"{type(e).__name__}: {e}"
        print(f" FAILED ({msg})", file=stream, flush=True)
        traceback.print_exc(file=stream)
        return sec, None, msg, time.perf_counter() - t0
    dt = time.perf_counter() - t0
    print(f" done in {dt:.2f} s -> {', '.join(res.files) or '(no page)'}", file=stream, flush=True)
    return sec, res, "", dt


def run_report(ctx: ReportContext, only: Sequence[str] | None = None,
               stream: TextIO | None = None, sections: Sequence[Section] = SECTIONS) -> dict[str, Any]:
    """Run the selected sections, write index.html and summary.json under ``ctx.out``.

    Parameters
    ----------
    ctx : ReportContext
    only : sequence of str, optional
        Section keys to run (default: all, in registry order).
    stream : file, optional
        Where progress goes (default ``sys.stderr``).
    sections : sequence of Section
        The registry (default :data:`owpp_dash.report.sections.SECTIONS`).

    Returns
    -------
    dict
        The summary written to ``summary.json``; ``summary["failed"]`` lists
        sections that raised (their message is in ``summary["errors"]``).

    Raises
    ------
    NotAReportDirectoryError
        ``ctx.out`` is a non-empty directory that no owpp-report wrote.

    Notes
    -----
    Everything is written into a sibling staging directory and swapped in for
    ``ctx.out`` at the end (:mod:`owpp_dash.report.staging`): a run killed
    midway leaves the previous report as it was.
    """
    stream = stream or sys.stderr
    chosen = select_sections(sections, only)
    with staged_output(ctx.out) as staging:
        summary = _run_all(dataclasses.replace(ctx, out=staging), chosen, stream)
    print(f"wrote {len(chosen)} section(s), index.html and summary.json to {ctx.out}",
          file=stream, flush=True)
    return summary


def _run_all(ctx: ReportContext, chosen: Sequence[Section], stream: TextIO) -> dict[str, Any]:
    """Run ``chosen`` into ``ctx.out`` (the staging directory); return the summary."""
    summary: dict[str, Any] = {
        "generated_by": "owpp-report", "quick": ctx.quick, "n_sweep": ctx.n_sweep,
        "params": dataclasses.asdict(ctx.params), "options": dataclasses.asdict(ctx.options),
        "conditions": {c: dataclasses.asdict(v) for c, v in CONDITIONS.items()},
        "sections": {}, "failed": [], "errors": {}, "not_applicable": {},
    }
    done: list[Done] = []
    t_all = time.perf_counter()
    for n, sec in enumerate(chosen, start=1):
        if sec.open_loop_only and ctx.options.converter_control == "vector":
            why = ("the paper's study of the open-loop inverter's M2 and δ2, which are not "
                   "inputs of the vector-controlled inverter")
            summary["not_applicable"][sec.key] = why
            print(f"[{n}/{len(chosen)}] {sec.key}: not applicable ({why})", file=stream, flush=True)
            continue
        done.append(_run_one(ctx, sec, f"[{n}/{len(chosen)}]", stream))
        res, err = done[-1][1], done[-1][2]
        if res is None:
            summary["failed"].append(sec.key)
            summary["errors"][sec.key] = err
        else:
            summary["sections"][sec.key] = json_safe(res.summary)
    _index(ctx, done)
    page_html.write_text(ctx.out, "summary.json",
                         json.dumps(json_safe(summary), indent=1, allow_nan=False))
    print(f"ran {len(chosen)} section(s) in {time.perf_counter() - t_all:.1f} s",
          file=stream, flush=True)
    return summary
