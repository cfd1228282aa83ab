"""The viser application: one independent dashboard per browser connection.

Shared versus per-client state
------------------------------
**Everything a user can change is per client.** Every browser tab that
connects gets its own :class:`Session`: its own controls (built on
``client.gui``), its own :class:`~owpp_dash.session.state.SessionModel` (last valid
analysis, warm start, runs), its own two worker threads (analysis and
simulation) and its own 3D scene. Moving a slider in one browser never changes
what another browser shows; a student's simulation never cancels another
student's. The reason is the product: a class of students opens the same
server and each explores on their own.

What is shared by the process: the server itself, the theme, and read-only
things (the model's code, the in-memory cache of pre-trained neural weights).
Reloading a page gives a fresh session with the defaults.

Layers of a session
-------------------
:mod:`~owpp_dash.controls.panel` builds the control handles and reads them into
plain values; :mod:`~owpp_dash.session.state` holds the plain state (one lock);
:mod:`~owpp_dash.session.jobs` runs the analysis and the simulations on latest-wins
workers; :mod:`~owpp_dash.views.render` turns results into handle updates. This
module only wires them: small callbacks that read the controls once and hand
the values to a job.

Threads
-------
viser runs plain callbacks on a 32-thread pool where they may overlap and
arrive out of order. A callback reads *all* analysis controls and submits the
job while holding the model's lock, so the last submitted job always carries
the final control values (a later read sees every earlier update). Errors in
either worker become a notification in that browser; the server keeps serving.
"""

from __future__ import annotations

import logging
import threading

import viser

from owpp_dash import scene as sc
from owpp_dash.controls.panel import (  # noqa: F401  (re-exported: the old public names)
    DIST_KEYS,
    FAULT_CHOICES,
    FRAME_CHOICES,
    MEASURE_CHOICES,
    SIM_MODELS,
    SLIDERS,
    SWEEP_CHOICES,
    TARGET_CHOICES,
    WIND_CHOICES,
    Controls,
    analysis_handles,
    build_controls,
    read_controller,
    read_display,
    read_disturbance,
    read_inputs,
)
from owpp_dash.scene.diagram_layout import DIAGRAM_MIN_PX, DiagramLayout  # noqa: F401  (re-exported)
from owpp_dash.server import client_input, origin, served_client, warmup
from owpp_dash.session.session import Session
from owpp_dash.views import splash

__all__ = [
    "DashboardApp",
]

log = logging.getLogger(__name__)


class DashboardApp:
    """The dashboard server: one :class:`Session` per connected browser.

    Parameters
    ----------
    host : str
        Address to bind.
    port : int
        Requested port (0: any free one); viser takes the next free one if it
        is busy (see :attr:`port`).
    verbose : bool
        Let viser print its own log lines.
    animate_idle : bool
        Animate the 3D diagram (turbines, power flows) also while no run plays
        back. Off by default: the diagram then draws a frame only when the
        operating point changes or during playback, which keeps the page
        responsive on machines that render WebGL in software.
    allow_origins : tuple of str
        Web origins besides this server's own whose pages may open a session
        (``--allow-origin``; same-origin only by default, see
        :mod:`owpp_dash.server.origin`).
    stock_client : bool
        Serve viser's own single-file page instead of the unpacked copy in the
        per-user cache (:mod:`owpp_dash.server.served_client`; ``--stock-client``).

    Attributes
    ----------
    client_dir : Path or None
        The directory of the client pages get (None: viser's own build).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, *,
                 verbose: bool = False, animate_idle: bool = False,
                 allow_origins: tuple[str, ...] = (), stock_client: bool = False) -> None:
        self.animate_idle = animate_idle
        self.allow_origins = tuple(origin.normalise_origin(o) for o in allow_origins)
        warmup.start()          # viser's icon cache, before the first page needs it
        root = None if stock_client else served_client.prepare(splash=splash.splash_html())
        with served_client.serving(root) as served:
            self.server = viser.ViserServer(host=host, port=port, label="owpp-dash",
                                            verbose=verbose)
        self.client_dir = root if served.served else None
        if self.client_dir is not None:
            served_client.warm(host, self.server.get_port(), self.client_dir)
        origin.disable_share_tunnel(self.server)
        client_input.guard_server(self.server)    # message shapes checked from the first one
        self._sessions: dict[int, Session] = {}
        self._cond = threading.Condition()
        self._closed = False
        # Initial camera of new connections; each session then frames its own view.
        sc.set_initial_camera(self.server)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)

    @property
    def port(self) -> int:
        """The port actually served."""
        return self.server.get_port()

    @property
    def sessions(self) -> dict[int, Session]:
        """Live sessions by client id (a copy)."""
        with self._cond:
            return dict(self._sessions)

    def wait_for_session(self, client_id: int, timeout: float = 30.0) -> Session:
        """Block until the session of ``client_id`` exists (it is built on connect).

        Raises
        ------
        TimeoutError
            If it does not appear within ``timeout`` seconds.
        """
        with self._cond:
            if not self._cond.wait_for(lambda: client_id in self._sessions, timeout):
                raise TimeoutError(f"no session for client {client_id} within {timeout} s")
            return self._sessions[client_id]

    def _on_connect(self, client: viser.ClientHandle) -> None:
        if self._closed or not self._origin_ok(client.client_id):
            return
        session = Session(client, animate_idle=self.animate_idle)
        with self._cond:
            self._sessions[client.client_id] = session
            self._cond.notify_all()
        session.start()

    def _origin_ok(self, client_id: int) -> bool:
        """Same-origin policy (:mod:`owpp_dash.server.origin`); a refused client is closed."""
        try:
            org, host = origin.handshake_headers(self.server, client_id)
        except LookupError:
            log.warning("client %s: no handshake headers; refused", client_id)
            origin.refuse(self.server, client_id, "origin unknown")
            return False
        if origin.origin_allowed(org, host, self.allow_origins):
            return True
        log.warning("client %s refused: Origin %r is not this server (%r) nor an "
                    "--allow-origin", client_id, org, host)
        origin.refuse(self.server, client_id, "origin not allowed")
        return False

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._cond:
            session = self._sessions.pop(client.client_id, None)
            self._cond.notify_all()
        if session is not None:
            session.close()

    def close(self) -> None:
        """Stop every session's workers and the server."""
        self._closed = True
        with self._cond:
            sessions = list(self._sessions.values())
            self._sessions.clear()
        for s in sessions:
            s.close()
        self.server.stop()
