"""Bound the per-user cache of unpacked clients (:mod:`owpp_dash.server.served_client`).

Each unpacked client is a directory ``<cache>/viser-client/<viser version>-<hash>``
of about 3 MB. The hash covers viser's page, the loader, the GUI send interval
and the splash (the defaults' bars, :mod:`owpp_dash.views.splash`), so a new viser,
a new owpp-dash or other BLAS kernels (the splash's last digits) each make a
new one; without pruning they pile up.

Policy: a server touches its directory's ``index.html`` when it starts
(:func:`mark_used`), and :func:`prune` then removes the other directories
beyond the :data:`KEEP` most recently used, but only those unused for at
least :data:`MIN_AGE_S`: a server still running from another directory keeps
its page unless four newer ones were used since and it started over a day ago.
Only names of the form ``<version>-<16 hex digits>`` (and their leftover
temporary copies) are touched; anything else in the directory is left alone.
"""

from __future__ import annotations

import logging
import os
import re
import shutil
import time
from pathlib import Path

__all__ = ["KEEP", "MIN_AGE_S", "mark_used", "prune"]

log = logging.getLogger(__name__)

KEEP = 4
"""Unpacked clients kept however old (the most recently used)."""
MIN_AGE_S = 86_400.0
"""A directory unused for less than this (s) is never removed."""
_NAME_RE = re.compile(r"^[^/]+-[0-9a-f]{16}(\.[A-Za-z0-9_]+)?$")


def mark_used(target: Path) -> None:
    """Record that a server serves ``target`` now (its ``index.html``'s modification time)."""
    os.utime(target / "index.html")


def _last_use(d: Path) -> float:
    """When ``d`` was last used (s since the epoch): its page's mtime, else the directory's."""
    page = d / "index.html"
    return (page if page.is_file() else d).stat().st_mtime


def prune(base: Path, current: Path, *, keep: int = KEEP, min_age_s: float = MIN_AGE_S,
          now: float | None = None) -> list[Path]:
    """Remove old unpacked clients from ``base``; never ``current``.

    Parameters
    ----------
    base : Path
        ``<cache>/viser-client``.
    current : Path
        The directory this server serves.
    keep : int
        The most recently used directories kept whatever their age (``current`` among them).
    min_age_s : float
        Directories used within this many seconds are kept too.
    now : float, optional
        The present time, s since the epoch (default: the clock).

    Returns
    -------
    list of Path
        The directories removed. One that cannot be removed is logged and skipped.
    """
    now = time.time() if now is None else now
    used = []
    for d in base.iterdir():
        if d != current and _NAME_RE.match(d.name) and d.is_dir():
            try:
                used.append((_last_use(d), d))
            except OSError:         # removed meanwhile (another server pruning)
                continue
    used.sort(reverse=True)
    removed = []
    for t, d in used[max(keep - 1, 0):]:
        if now - t < min_age_s:
            continue
        try:
            shutil.rmtree(d)
        except OSError as exc:
            log.warning("could not remove the old unpacked client %s: %s", d, exc)
            continue
        removed.append(d)
    if removed:
        log.info("removed %d old unpacked client(s) from %s", len(removed), base)
    return removed
