"""Run a script in the page: the one place that sends viser's ``RunJavascriptMessage``.

viser itself uses this message to load plotly.js; the dashboard uses it for
its page scripts (the plotly bundle and purge guard, the fold keys, the
camera's key guard, the atlas click). It is viser's private API: if viser
changes it, this module is the one to follow.
"""

from __future__ import annotations

from typing import Any

__all__ = ["run_script"]


def run_script(target: Any, source: str) -> None:
    """Queue ``source`` (JavaScript) on ``target``'s GUI connection.

    Parameters
    ----------
    target : viser.ViserServer or viser.ClientHandle
        A server's goes to every client, present and future; a client's to that browser.
    source : str
        The script; it runs once per browser, in order with the other messages.
    """
    from viser import _messages

    target.gui._websock_interface.queue_message(  # type: ignore[attr-defined]
        _messages.RunJavascriptMessage(source=source))
