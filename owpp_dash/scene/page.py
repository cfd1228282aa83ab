"""How a per-browser diagram waits for its page: :func:`wait_for_page`."""

from __future__ import annotations

import logging
from typing import Any

__all__ = ["PAGE_SYNC_TIMEOUT_S", "wait_for_page"]

_log = logging.getLogger(__name__)

#: Longest wait (s) of a deferred diagram for its page to catch up (see :func:`wait_for_page`).
PAGE_SYNC_TIMEOUT_S = 60.0


def wait_for_page(target: Any) -> None:
    """Block until one browser has applied every message sent to it so far.

    A round trip through the page's message queue, which viser applies in
    order: ``local_storage.get_item`` is answered only after everything queued
    before it. A deferred diagram waits for it so that its nodes reach the page
    after the controls and the bars, not in the same batch (on a slow page the
    bars would otherwise wait for the diagram's first WebGL frame). A server's
    shared scene, a browser without localStorage or one that does not answer
    within :data:`PAGE_SYNC_TIMEOUT_S` is not waited for.
    """
    storage = getattr(target, "local_storage", None)
    if storage is None:
        return
    try:
        storage.get_item("owpp-dash-sync", timeout=PAGE_SYNC_TIMEOUT_S)
    except (RuntimeError, TimeoutError) as exc:
        _log.info("diagram built without waiting for the page: %s", exc)
