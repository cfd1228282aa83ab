"""Writing a report so that it is never half-done: build in a sibling directory, then swap.

A report killed mid-run used to leave a mix in an existing ``--out``: the new
run's pages beside the old run's ``index.html`` and ``summary.json``, and
nothing said so. :func:`staged_output` gives the runner a fresh sibling
directory ``.<name>.partial-<pid>`` to write into; only when every file is
written does it move the old report aside (``.<name>.old-<pid>``), rename the
new one into place and delete the old one. A kill before the swap leaves the
old report untouched (and a ``.partial`` directory that the next run removes);
a kill between the two renames leaves the old report complete in ``.old``.

The swap replaces only a directory that is empty or holds a previous
``owpp-report`` output (its ``summary.json`` says ``"generated_by":
"owpp-report"``); any other non-empty directory is refused, so that a mistyped
``--out ~`` cannot delete a person's files.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

__all__ = ["NotAReportDirectoryError", "staged_output", "is_report_dir"]


class NotAReportDirectoryError(ValueError):
    """``--out`` is a non-empty directory that no ``owpp-report`` wrote."""


def is_report_dir(path: Path) -> bool:
    """True if ``path`` holds an ``owpp-report`` output (its ``summary.json`` says so)."""
    try:
        summary = json.loads((path / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(summary, dict) and summary.get("generated_by") == "owpp-report"


def _check_replaceable(out: Path) -> None:
    if out.exists() and any(out.iterdir()) and not is_report_dir(out):
        raise NotAReportDirectoryError(
            f"{out} is not empty and holds no owpp-report output (no summary.json written by "
            "owpp-report); choose an empty or new directory for --out, so that nothing in it "
            "is replaced")


def _remove_stale(out: Path) -> None:
    """Delete ``.partial`` / ``.old`` siblings of earlier runs whose process has gone."""
    for p in out.parent.glob(f".{out.name}.*-*"):
        kind, _, pid = p.name[len(out.name) + 2:].partition("-")
        if kind not in ("partial", "old") or not pid.isdigit() or not p.is_dir():
            continue
        try:
            os.kill(int(pid), 0)
            continue                     # that run is still going
        except ProcessLookupError:
            pass
        except PermissionError:
            continue
        shutil.rmtree(p, ignore_errors=True)


@contextlib.contextmanager
def staged_output(out: Path) -> Iterator[Path]:
    """Yield a fresh directory to write the report into; swap it in for ``out`` on success.

    Parameters
    ----------
    out : Path
        The report directory the person asked for (may not exist yet).

    Yields
    ------
    Path
        The staging directory, a sibling of ``out`` (same file system, so the
        swap is two renames).

    Raises
    ------
    NotAReportDirectoryError
        If ``out`` is a non-empty directory that no owpp-report wrote.
    OSError
        If the staging directory cannot be made (e.g. the parent is not
        writable) or the swap fails.
    """
    out = Path(out).absolute()
    _check_replaceable(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale(out)
    staging = out.parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    old = out.parent / f".{out.name}.old-{os.getpid()}"
    if out.exists():
        os.replace(out, old)
    os.replace(staging, out)
    shutil.rmtree(old, ignore_errors=True)
