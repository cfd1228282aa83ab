"""Who may open a dashboard session: the same-origin policy and no share tunnel.

A web page on another site can open a websocket to ``ws://127.0.0.1:8080``
from the user's browser (the browser sends that page's address in the
``Origin`` header, and websockets are not covered by CORS). viser accepts it
and, on a ``ShareUrlRequest`` message, opens its public share tunnel even
though the page hides the share button. So:

- :func:`origin_allowed` (pure) accepts a connection whose ``Origin`` names
  the host and port the browser connected to (the ``Host`` header: the page
  was served by this server), one of the origins given with
  ``--allow-origin``, or no ``Origin`` at all (not a browser: a script on the
  machine, which the origin policy cannot and need not stop; see the threat
  model in ``docs/architecture.md``);
- :func:`refuse` closes a refused connection (code 1008, policy violation)
  before any session is built for it;
- :func:`disable_share_tunnel` makes the server ignore share-tunnel requests.

viser 1.1.1 does not expose the handshake's headers on its ``ClientHandle``;
:func:`handshake_headers` reads them from the websocket connection viser keeps
per client (:func:`owpp_dash.viser_compat.live_connections`, viser's private
API, checked by ``tests/test_origin.py`` and ``tests/test_viser_compat.py``).
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Iterable
from typing import Any
from urllib.parse import urlsplit

from owpp_dash import viser_compat

__all__ = ["origin_allowed", "normalise_origin", "handshake_headers", "refuse",
           "disable_share_tunnel"]

log = logging.getLogger(__name__)


def normalise_origin(origin: str) -> str:
    """``scheme://host:port`` in lower case with the default port made explicit.

    Raises
    ------
    ValueError
        If ``origin`` is not an http(s) origin such as ``https://example.org``.
    """
    parts = urlsplit(origin.strip())
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise ValueError(f"an origin is http(s)://host[:port], got {origin!r}")
    port = parts.port or (443 if parts.scheme == "https" else 80)
    return f"{parts.scheme}://{parts.hostname.lower()}:{port}"


def origin_allowed(origin: str | None, host: str | None, allowed: Iterable[str] = ()) -> bool:
    """Whether a websocket handshake with these headers may open a session.

    Parameters
    ----------
    origin : str or None
        The ``Origin`` header (None: absent, i.e. not sent by a browser).
    host : str or None
        The ``Host`` header: ``host:port`` the client connected to.
    allowed : iterable of str
        Extra origins accepted (``--allow-origin``), e.g. ``https://lab.example.org``.

    Returns
    -------
    bool
    """
    if origin is None:
        return True
    try:
        o = urlsplit(origin.strip())
        same = (host is not None and o.scheme in ("http", "https")
                and o.netloc.lower() == host.strip().lower())
        return same or normalise_origin(origin) in {normalise_origin(a) for a in allowed}
    except ValueError:          # "null", garbage, a bad port: not an allowed origin
        return False


def handshake_headers(server: Any, client_id: int) -> tuple[str | None, str | None]:
    """(Origin, Host) of the websocket handshake of ``client_id`` on a viser server.

    Raises
    ------
    LookupError
        If viser keeps no connection for the client (it left, or viser's
        internals changed: then every connection must be refused).
    """
    conns = viser_compat.live_connections(server)
    if conns is None or client_id not in conns:
        raise LookupError(f"no websocket connection recorded for client {client_id}")
    headers = conns[client_id].request.headers
    return headers.get("Origin"), headers.get("Host")


def refuse(server: Any, client_id: int, reason: str) -> None:
    """Close the websocket of ``client_id`` with code 1008 (policy violation)."""
    conn = viser_compat.live_connections(server).get(client_id)  # type: ignore[union-attr]
    if conn is None:
        return
    loop = viser_compat.event_loop(server)
    coro = conn.close(code=1008, reason=reason[:120])
    try:
        running = asyncio.get_running_loop()
    except RuntimeError:
        running = None
    if running is loop:
        loop.create_task(coro)
    else:
        asyncio.run_coroutine_threadsafe(coro, loop)


def disable_share_tunnel(server: Any) -> None:
    """Make ``server`` ignore share-tunnel requests from clients (and log them).

    viser's handler for ``ShareUrlRequest`` calls ``server.request_share_url``
    when the message arrives; an instance attribute of that name wins.
    """
    def _ignored(*_args: Any, **_kwargs: Any) -> None:
        log.warning("ignored a request to open the public share tunnel "
                    "(owpp-dash never publishes a dashboard)")
        return None

    server.request_share_url = _ignored
