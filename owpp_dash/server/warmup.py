"""Work done once when the server starts, so that the first page does not wait for it.

viser 1.1.1 reads each GUI icon from its ``tabler-icons.zip`` (about 4,300
files), opening and indexing the whole archive for every icon it has not
read before (:func:`owpp_dash.viser_compat.svg_from_icon`, cached per icon afterwards). The
dashboard uses about fifteen icons, so the first page after a start paid
fifteen archive openings inside its session's construction: 0.5 s on a quiet
machine and, measured with the machine's two cores shared by five agents,
18 s of that page's 21 s on the server. :func:`warm_icons` reads them in a
background thread when the server starts.
"""

from __future__ import annotations

import logging
import re
import threading
from pathlib import Path

import viser

from owpp_dash import viser_compat

__all__ = ["used_icons", "warm_icons", "start"]

log = logging.getLogger(__name__)

_ICON_RE = re.compile(r"\bIcon\.([A-Z][A-Z0-9_]*)\b")
_PACKAGE = Path(__file__).resolve().parents[1]


def used_icons(package: Path = _PACKAGE) -> list[viser.Icon]:
    """The ``viser.Icon`` members the package's source files name, sorted by name.

    Parameters
    ----------
    package : Path
        Folder whose ``*.py`` files (recursively) are searched for ``Icon.NAME``.
    """
    names: set[str] = set()
    for path in package.rglob("*.py"):
        if path.resolve() != Path(__file__).resolve():      # not this module's own text
            names.update(_ICON_RE.findall(path.read_text(encoding="utf-8")))
    return [getattr(viser.Icon, n) for n in sorted(names) if hasattr(viser.Icon, n)]


def warm_icons(icons: list[viser.Icon] | None = None) -> int:
    """Read ``icons`` (default :func:`used_icons`) into viser's icon cache; how many."""
    todo = used_icons() if icons is None else icons
    for icon in todo:
        viser_compat.svg_from_icon(icon)
    return len(todo)


def start() -> threading.Thread:
    """Warm the caches in a daemon thread (errors are logged: a cold cache is only slower)."""

    def run() -> None:
        try:
            warm_icons()
        except Exception:  # noqa: BLE001 - an optimisation must never stop the server
            log.exception("warm-up of viser's icon cache failed")

    th = threading.Thread(target=run, name="owpp-warmup", daemon=True)
    th.start()
    return th
