"""The live diagram's public face: :class:`SystemScene`.

:class:`SystemScene` builds a :class:`~owpp_dash.scene.diagram.Diagram` (the
viser nodes), keeps a :class:`~owpp_dash.scene.motion.Motion` (the animation,
plain data) and runs a :class:`~owpp_dash.scene.playback.Playback` (the update
thread) between them; it also adds and syncs the playback GUI.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import viser

from owpp_dash.scene import controls as ctl
from owpp_dash.scene.camera import CAMERA_LOOK_AT, guard_widget_keys, reset_view, set_initial_camera
from owpp_dash.scene.controls import PlaybackControls
from owpp_dash.scene.diagram import HIDDEN_HINT, SCREEN_LABEL_SCALE, Diagram
from owpp_dash.scene.motion import SPEEDS, Frame, Motion
from owpp_dash.scene.page import wait_for_page
from owpp_dash.scene.playback import Playback
from owpp_dash.scene.playback_gui import PlaybackGui
from owpp_dash.scene.state import Run, SceneInputError, SceneState

__all__ = ["SystemScene"]

#: Least wall-clock time (s) between two writes of the playhead to the sliders while playing.
_SLIDER_PERIOD_S = 0.1


class SystemScene(PlaybackGui):
    """The system drawn under ``/diagram`` in a viser scene, live.

    Parameters
    ----------
    server : viser.ViserServer or viser.ClientHandle
        Where to draw: a server's scene (shared by all its clients) or one
        client's own scene (``client.scene``; a per-browser diagram).
    fps : float, optional
        Frame rate of the update loop while something moves.
    idle_motion : bool, optional
        If True (default), turbine rotors and flow markers keep moving at the
        displayed state's powers when no run is playing (until :meth:`pause`).
        If False, the scene only moves during playback and otherwise sends an
        update only when :meth:`show_state` or :meth:`seek` changes it.
    set_camera : bool, optional
        Point the camera at the whole diagram (:func:`set_initial_camera`:
        the server's initial camera, or the client's camera).
    guard_keys : bool, optional
        Keep the arrow keys of focused GUI widgets from turning the camera
        (:func:`~owpp_dash.scene.camera.guard_widget_keys`).
    root : str, optional
        Scene-tree name of the diagram's root frame.
    label_size : {"scene", "screen"}, optional
        ``"scene"``: labels sized in the scene (they scale with the diagram and
        stay apart in every framing; legible when the diagram has the canvas).
        ``"screen"``: a fixed ~12 px on screen (legible in a small canvas, but
        they can overlap there). The dashboard uses ``"screen"``: its diagram
        sits in a narrow gap between the panels, where scene-sized labels are
        a few pixels tall.
    defer_build : bool, optional
        Add the nodes (and set lights, camera, key guard) only on the first
        frame: the first :meth:`show_state`, :meth:`load_run`, :meth:`seek` or
        :meth:`play`, and (a client's scene) after that browser applied all
        sent before. A page then draws its controls and plots before the
        diagram's first WebGL frames (shader compilation: seconds in software).
    shadows : bool, optional
        Let the default light cast shadows. Off by default: the diagram is a
        schematic, and the three cascaded 1024² shadow maps drawn each frame
        are 25 times the pixels of the dashboard's 152 x 800 px canvas.

    Notes
    -----
    All handle updates are made by one daemon thread inside
    ``server.atomic()``; :meth:`show_state`, :meth:`seek` and the playback
    methods only store the request and wake the thread, so they return at
    once and coalesce (latest wins) when called faster than ``fps``. While
    paused, or with nothing moving, the thread blocks on an event and sends
    nothing (see :class:`~owpp_dash.scene.playback.Playback`).
    """

    SPEEDS: tuple[float, ...] = SPEEDS

    def __init__(
        self,
        server: viser.ViserServer | viser.ClientHandle,
        *,
        fps: float = 30.0,
        idle_motion: bool = True,
        set_camera: bool = True,
        guard_keys: bool = True,
        root: str = "/diagram",
        label_size: str = "scene",
        defer_build: bool = False,
        shadows: bool = False,
    ) -> None:
        if not fps > 0:
            raise SceneInputError(f"fps must be positive, got {fps}")
        self.server = server
        self.root = root.rstrip("/") or "/diagram"
        self._diagram = Diagram(server.scene, self.root, label_size, build=False)
        #: Handles of the diagram's nodes, by name (see :class:`Diagram`; empty
        #: until they are built, see ``defer_build``).
        self.nodes: dict[str, Any] = self._diagram.nodes
        self._motion = Motion(self._diagram.path_names, [p.length for p in self._diagram.paths])
        self._controls: list[PlaybackControls] = []
        self._last_gui_sync = 0.0
        self._setup = (set_camera, guard_keys, shadows)
        self._deferred = defer_build
        self._setup_lock = threading.Lock()
        self._set_up = False
        self._page_ready = False
        self._want_visible = True
        self._hint: Any = None        # the "hidden here" label, made when first needed
        if not defer_build:
            self.build()
        self._playback = Playback(self._diagram, server.atomic, self._motion, fps=fps,
                                  idle_motion=idle_motion, on_drawn=self._on_drawn,
                                  on_playing=self._on_playing, prepare=self.build,
                                  draw_at_start=not defer_build)
        self._lock = self._playback.lock
        self._playback.start()

    def _setup_page(self) -> None:
        """Lights, camera and key guard: once, before the first node (under ``_setup_lock``)."""
        if self._page_ready:
            return
        set_camera, guard_keys, shadows = self._setup
        if self._deferred:
            wait_for_page(self.server)
        self.server.scene.configure_default_lights(enabled=True, cast_shadow=shadows)
        if set_camera:
            self.set_initial_camera()
        if guard_keys:
            guard_widget_keys(self.server)
        self._page_ready = True

    def build(self) -> None:
        """Set the lights, camera and key guard, add the nodes: once, thread-safe
        (by the constructor, or with ``defer_build`` before the first frame that is
        shown: a diagram hidden from the start is not built until it is shown)."""
        with self._setup_lock:
            if self._set_up:
                return
            self._setup_page()
            self._diagram.build()
            self.nodes["root"].visible = self._want_visible
            self._set_up = True

    @property
    def built(self) -> bool:
        """Whether the diagram's nodes are in the scene (see ``defer_build``)."""
        return self._diagram.built

    def set_initial_camera(self) -> None:
        """Point the camera at the whole diagram (see :func:`set_initial_camera`).

        On a per-client scene this re-frames that browser's view for its
        current viewport (e.g. behind a "reset diagram view" button).
        """
        set_initial_camera(self.server)

    def reset_view(self, client: viser.ClientHandle | None = None) -> None:
        """Reframe the whole diagram (:func:`~owpp_dash.scene.camera.reset_view`).

        Parameters
        ----------
        client : viser.ClientHandle, optional
            Whose camera; default: this scene's client, or (a server's scene)
            every connected client's.
        """
        reset_view(self.server if client is None else client)

    @property
    def visible(self) -> bool:
        """Whether the diagram is shown (e.g. hidden by a layout that needs the space)."""
        return self._want_visible

    @visible.setter
    def visible(self, on: bool) -> None:
        on = bool(on)
        self._want_visible = on
        if on:
            self._playback.set_hidden(False)       # the latest state is drawn (built first)
        if self.built:
            self.nodes["root"].visible = on
        self._show_hint(not on)
        if not on:
            self._playback.set_hidden(True)        # no scene messages while hidden

    def _show_hint(self, on: bool) -> None:
        """Show or hide :data:`~owpp_dash.scene.diagram.HIDDEN_HINT` where the diagram would be."""
        with self._setup_lock:
            if self._hint is None:
                if not on:
                    return
                self._setup_page()
                self._hint = self.server.scene.add_label(
                    f"{self.root}_hidden_hint", HIDDEN_HINT, position=CAMERA_LOOK_AT,
                    anchor="center-center", font_size_mode="screen",
                    font_screen_scale=SCREEN_LABEL_SCALE, visible=on)
            else:
                self._hint.visible = on

    @property
    def hint(self) -> Any:
        """The "hidden here" label's handle, or None before the diagram was first hidden."""
        return self._hint

    # -------------------------------------------------------------- state read
    @property
    def state(self) -> SceneState:
        """The state currently displayed (set by :meth:`show_state` or playback)."""
        with self._lock:
            return self._motion.state

    @property
    def run(self) -> Run | None:
        """The loaded run, if any."""
        return self._motion.run

    @property
    def time(self) -> float:
        """Playhead time, s (0 without a run)."""
        with self._lock:
            return self._motion.playhead

    @property
    def playing(self) -> bool:
        """Whether the playhead is advancing."""
        with self._lock:
            return self._motion.playing

    @property
    def paused(self) -> bool:
        """Whether all motion is frozen (after :meth:`pause`, until :meth:`play`)."""
        with self._lock:
            return self._motion.paused

    @property
    def speed(self) -> float:
        """Playback speed factor."""
        with self._lock:
            return self._motion.speed

    @property
    def rotor_angle(self) -> float:
        """Turbine rotor angle, rad (advances with Pw while moving)."""
        with self._lock:
            return self._motion.rotor_angle

    @property
    def flow_phases(self) -> np.ndarray:
        """Arc-length phase (scene units) of the flow markers on each path."""
        with self._lock:
            return self._motion.phases.copy()

    @property
    def path_names(self) -> tuple[str, ...]:
        """Names of the flow paths, in the order of :attr:`flow_phases`."""
        return self._diagram.path_names

    @property
    def alive(self) -> bool:
        """Whether the update thread is running."""
        return self._playback.alive

    @property
    def fps(self) -> float:
        """Frame rate of the update loop while something moves."""
        return self._playback.fps

    @property
    def idle_motion(self) -> bool:
        """Whether a displayed state animates when no run plays."""
        return self._playback.idle_motion

    @property
    def frames(self) -> int:
        """Frames drawn so far (for tests and benchmarks)."""
        return self._playback.frames

    @property
    def render_seconds(self) -> float:
        """Wall-clock time spent drawing those frames, s."""
        return self._playback.render_seconds

    # ---------------------------------------------------------------- commands
    def show_state(self, s: SceneState) -> None:
        """Display a static operating point (e.g. after a slider moves).

        Stops the playhead (the loaded run stays, so :meth:`seek` and
        :meth:`play` return to it) and returns at once; the update thread
        draws the state on its next frame.

        Parameters
        ----------
        s : SceneState
            The state to draw.
        """
        if not isinstance(s, SceneState):
            raise TypeError("show_state expects a SceneState")
        self._playback.change(self._motion.show, s)

    def load_run(
        self,
        t: np.ndarray | Sequence[float],
        states: Sequence[SceneState] | Mapping[str, Any],
        *,
        base: SceneState | None = None,
        autoplay: bool = False,
    ) -> Run:
        """Load a simulation for playback and show its first sample.

        Parameters
        ----------
        t : array_like, shape (n,)
            Sample times, s.
        states : list of SceneState or mapping of str to array_like
            See :class:`Run`; a simulator's output dict with a ``"fault"``
            entry can be passed directly.
        base : SceneState, optional
            Values for fields a mapping lacks; defaults to the state shown now.
        autoplay : bool, optional
            Start playing at once.

        Returns
        -------
        Run
            The loaded run.
        """
        with self._lock:
            run = Run(t, states, base=self._motion.state if base is None else base)
            self._playback.change(self._motion.load, run)
            controls = list(self._controls)
        for c in controls:
            ctl.configure_slider(c, run)
        if autoplay:
            self.play()
        return run

    def play(self) -> None:
        """Start (or resume) motion and, if a run is loaded, playback.

        At the end of a run, playback restarts from its beginning.
        """
        self._playback.change(self._motion.play)

    def pause(self) -> None:
        """Freeze everything: playback, rotors, flows, fault flashing.

        No updates are sent while paused, except for :meth:`show_state` and
        :meth:`seek`, which still redraw once.
        """
        self._playback.change(self._motion.pause)

    def seek(self, t: float) -> None:
        """Move the playhead to time ``t`` (clipped to the run) and show that instant.

        Parameters
        ----------
        t : float
            Time, s. Numeric fields are interpolated between samples.
        """
        self._seek(t, from_gui=False)

    def _seek(self, t: float, *, from_gui: bool) -> None:
        # A scrubber drag must not be written back to the slider it came from.
        self._playback.change(self._motion.seek, t, sync_slider=not from_gui)

    def set_speed(self, x: float) -> None:
        """Set the playback speed factor (0.25 to 4).

        Parameters
        ----------
        x : float
            Simulated seconds per wall-clock second.
        """
        self._playback.change(self._motion.set_speed, x, redraw=False)

    def wait_idle(self, timeout: float = 5.0) -> bool:
        """Block until everything requested so far is drawn and the update thread sleeps.

        For tests and headless harnesses: after it returns True the scene
        sends nothing until it is told to change. False if it still moved
        (playing, or idle motion) or had a redraw pending after ``timeout`` s.
        """
        return self._playback.wait_idle(timeout)

    def close(self) -> None:
        """Stop the update thread (idempotent). The nodes stay in the scene."""
        self._playback.close()

    def remove(self) -> None:
        """Stop the thread and remove the diagram from the scene (if it was built)."""
        self.close()
        if self.built:
            self.nodes["root"].remove()
        if self._hint is not None:
            self._hint.remove()

    def __enter__(self) -> SystemScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------- called by the thread
    def _on_drawn(self, frame: Frame, sync_slider: bool) -> None:
        """After a frame: move the sliders (at most every 0.1 s while playing)."""
        if sync_slider and (
            not self.playing or time.perf_counter() - self._last_gui_sync >= _SLIDER_PERIOD_S
        ):
            self._sync_slider(frame.playhead)

    def _on_playing(self, playing: bool) -> None:
        """Playback started or stopped: relabel the buttons, place the sliders."""
        self._sync_buttons()
        if self._motion.run is not None:
            self._sync_slider(self.time)
