"""Wait until a browser has painted what it was sent: the page's first picture comes first.

viser's client applies the messages it has received once per animation frame,
all of them at once, and paints after. A new page receives about 300 messages
(every control and view); applying them takes it about half a second on this
machine, and the first bars wait for all of it. The dashboard therefore sends
the status line and the Selection bars first, waits until the page has
*painted* them, and only then builds the rest of the page. Measured A/B
(interleaved, 8 fresh pages each, load average about 3) against the page
before this and the SVG bars: first bars 2.23 s against 3.10 s.

:func:`request` adds a hidden text box and sends a page script that, after the
next paint (an animation frame, then a task), sets that box through the
client's own message path (``sendMessage`` of viser's test hook,
:data:`owpp_dash.viser_compat.VISER_MUTABLE_JS`: if it is missing the page
sends nothing). :meth:`FirstPaint.wait` blocks until the box changes or a
timeout passes; a page that does not answer (viser changed, or a client that
runs no JavaScript) is only slower.
"""

from __future__ import annotations

import logging
import re
import threading
from typing import Any

from owpp_dash import viser_compat
from owpp_dash.page.page_script import run_script

__all__ = ["FIRST_PAINT_TIMEOUT_S", "FirstPaint", "PAINTED", "ack_uuid", "request"]

log = logging.getLogger(__name__)

FIRST_PAINT_TIMEOUT_S = 3.0
"""Longest wait for a page's answer (s); then the page is built anyway."""
PAINTED = "painted"
"""The value the page sets the hidden box to."""
_JS = """/*owpp-first-paint:{uuid}*/ requestAnimationFrame(() => setTimeout(() => {{
  {after_paint}
  const m = VISER_MUTABLE;
  if (m && typeof m.sendMessage === 'function')
    m.sendMessage({{type: 'GuiUpdateMessage', uuid: '{uuid}', updates: {{value: '{painted}'}}}});
}}, 0));""".replace("VISER_MUTABLE", viser_compat.VISER_MUTABLE_JS)
_UUID_RE = re.compile(r"/\*owpp-first-paint:([^*]+)\*/")


def ack_uuid(source: str) -> str | None:
    """The box uuid a first-paint script answers to (None for another script).

    For clients that run no JavaScript but answer as a browser would (the tests' harness).
    """
    m = _UUID_RE.match(source)
    return None if m is None else m.group(1)


class FirstPaint:
    """One pending "has the page painted?" question (made by :func:`request`)."""

    def __init__(self, box: Any) -> None:
        self._box = box
        self._painted = threading.Event()
        box.on_update(lambda _event: self._on_answer())

    def _on_answer(self) -> None:
        if self._box.value == PAINTED:
            self._painted.set()

    def wait(self, timeout: float = FIRST_PAINT_TIMEOUT_S) -> bool:
        """Block until the page painted (True) or ``timeout`` seconds passed (False)."""
        ok = self._painted.wait(timeout)
        if not ok:
            log.info("the page did not report its first paint within %.1f s; "
                     "building the rest of it anyway", timeout)
        return ok


def request(client: Any, after_paint: str = "") -> FirstPaint:
    """Ask one browser (a ``viser.ClientHandle``) to say when it has painted what it got.

    Call it after the messages to be painted first, then flush and
    :meth:`FirstPaint.wait`.

    Parameters
    ----------
    client : viser.ClientHandle
    after_paint : str, optional
        JavaScript statements the page runs once it has painted, before it
        answers (the session removes the page's splash, :mod:`owpp_dash.views.splash`).
    """
    box = client.gui.add_text("first paint", "", visible=False)
    pending = FirstPaint(box)
    run_script(client, _JS.format(uuid=viser_compat.element_uuid(box), painted=PAINTED,
                                  after_paint=after_paint))
    return pending
