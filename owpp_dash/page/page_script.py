"""Run a script in the page: the one place the dashboard's page scripts are sent from.

They go with the message viser itself loads plotly.js with
(:func:`owpp_dash.viser_compat.run_javascript`): the
plotly bundle and purge guard, the fold keys, the camera's key guard, the
atlas click.
"""

from __future__ import annotations

from typing import Any

from owpp_dash import viser_compat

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
    viser_compat.run_javascript(target, source)
