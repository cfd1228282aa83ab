"""``owpp-report``: regenerate the paper's input-output selection and time-domain results.

Writes, into ``--out DIR`` and nowhere else, one self-contained HTML page per
section (plotly.js embedded, or once beside the pages with ``--plotlyjs
directory``, so no network is needed to view them), an ``index.html``
linking them and ``summary.json`` with every number drawn.

Usage::

    owpp-report --out report/            # everything
    owpp-report --out /tmp/r --quick     # fewer sweep points and studies
    owpp-report --out /tmp/r --only fig9,fig10
    owpp-report --list
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from owpp_model.model.options import ModelOptions

from .context import ReportContext, Section, check_sections
from .runner import run_report
from .sections import SECTIONS
from .staging import NotAReportDirectoryError

__all__ = ["main", "parser"]


def parser() -> argparse.ArgumentParser:
    """The command-line interface of ``owpp-report``."""
    ap = argparse.ArgumentParser(
        prog="owpp-report",
        description="Regenerate the paper's Figs. 9-10, the Fig. 3 sweeps and the time-domain "
        "studies as self-contained HTML plus summary.json.")
    ap.add_argument("--out", type=Path, help="output directory (created if missing)")
    ap.add_argument("--quick", action="store_true", help="21 sweep points instead of 101")
    ap.add_argument("--points", type=int, default=None,
                    help="sweep points (overrides --quick; 2..2001)")
    ap.add_argument("--only", type=str, default=None,
                    help="comma-separated section keys to run (see --list)")
    ap.add_argument("--list", action="store_true", help="list the sections and exit")
    ap.add_argument("--frame", choices=("machine", "network", "vector"), default="machine",
                    help="converter model: the paper's open-loop inverter with its angle in the "
                    "rotor frame (machine, default) or from the infinite bus (network), or the "
                    "vector-controlled inverter (vector: PLL, current loop; docs/model.md)")
    ap.add_argument("--wind", choices=("constant_power", "constant_impedance"),
                    default="constant_power", help="wind-farm model (default: constant_power)")
    ap.add_argument("--plotlyjs", choices=("inline", "directory"), default="inline",
                    help="embed plotly.js in every page (default) or write plotly.min.js once")
    return ap


def _only(ap: argparse.ArgumentParser, text: str | None, sections: Sequence[Section]) -> list[str] | None:
    if text is None:
        return None
    only = [k.strip() for k in text.split(",") if k.strip()]
    keys = [s.key for s in sections]
    bad = [k for k in only if k not in keys]
    if not only or bad:
        ap.error(f"--only: unknown section(s) {bad or [text]}; available: {', '.join(keys)}")
    return only


def _why(e: OSError, out: Path) -> str:
    """What stopped the write, in words (a parent that is a file says so, not "File exists")."""
    where = Path(e.filename) if e.filename else out
    if where.exists() and not where.is_dir() and where != out:
        return f"{where} is a file, not a directory"
    return f"{e.strerror or e} ({where})"


def main(argv: Sequence[str] | None = None, sections: Sequence[Section] = SECTIONS) -> int:
    """Console entry point ``owpp-report``; returns the exit code.

    0 when every section ran, 1 when one failed (the others still run), 2 for
    bad arguments (argparse exits with ``SystemExit(2)`` and a message).
    ``sections`` replaces the registry (for tests and extensions).
    """
    check_sections(sections)
    ap = parser()
    args = ap.parse_args(argv)
    if args.list:
        for s in sections:
            print(f"{s.key:12s} {s.title}")
        return 0
    if args.out is None:
        ap.error("--out DIR is required")
    if args.out.exists() and not args.out.is_dir():
        ap.error(f"--out {args.out} exists and is not a directory")
    only = _only(ap, args.only, sections)
    n = args.points if args.points is not None else (21 if args.quick else 101)
    if not 2 <= n <= 2001:
        ap.error(f"--points must be between 2 and 2001, got {n}")
    vector = args.frame == "vector"
    ctx = ReportContext(out=args.out, options=ModelOptions(
                            converter_frame="machine" if vector else args.frame,
                            converter_control="vector" if vector else "open_loop",
                            wind_model=args.wind),
                        quick=args.quick, n_sweep=n, plotlyjs=args.plotlyjs)
    try:
        summary = run_report(ctx, only, sections=sections)
    except NotAReportDirectoryError as e:
        print(f"owpp-report: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"owpp-report: cannot write the report to {args.out}: {_why(e, args.out)}",
              file=sys.stderr)
        return 1
    return 1 if summary["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
