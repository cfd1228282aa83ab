"""The live diagram: :class:`SystemScene`, its public API and its update thread.

:class:`SystemScene` ties a :class:`~owpp_dash.scene.diagram.Diagram` (the
viser nodes) to a :class:`~owpp_dash.scene.motion.Motion` (the animation, plain
data) with one daemon thread that redraws at about ``fps`` frames a second
while something moves and sleeps on an event otherwise.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import viser

from owpp_dash.scene import controls as ctl
from owpp_dash.scene.camera import set_initial_camera
from owpp_dash.scene.controls import PlaybackControls
from owpp_dash.scene.diagram import Diagram
from owpp_dash.scene.motion import SPEEDS, Frame, Motion
from owpp_dash.scene.state import Run, SceneInputError, SceneState

__all__ = ["SystemScene"]

_log = logging.getLogger(__name__)
#: Least wall-clock time (s) between two writes of the playhead to the sliders while playing.
_SLIDER_PERIOD_S = 0.1


class SystemScene:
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
    root : str, optional
        Scene-tree name of the diagram's root frame.

    Notes
    -----
    All handle updates are made by one daemon thread inside
    ``server.atomic()``; :meth:`show_state`, :meth:`seek` and the playback
    methods only store the request and wake the thread, so they return at
    once and coalesce (latest wins) when called faster than ``fps``. While
    paused, or with nothing moving, the thread blocks on an event and sends
    nothing. One lock guards the :class:`Motion` and the flags below.
    """

    SPEEDS: tuple[float, ...] = SPEEDS

    def __init__(
        self,
        server: viser.ViserServer | viser.ClientHandle,
        *,
        fps: float = 30.0,
        idle_motion: bool = True,
        set_camera: bool = True,
        root: str = "/diagram",
    ) -> None:
        if not fps > 0:
            raise SceneInputError(f"fps must be positive, got {fps}")
        self.server = server
        self.fps = float(fps)
        self.idle_motion = bool(idle_motion)
        self.root = root.rstrip("/") or "/diagram"
        self._lock = threading.RLock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._diagram = Diagram(server.scene, self.root)
        #: Handles of the diagram's nodes, by name (see :class:`Diagram`).
        self.nodes: dict[str, Any] = self._diagram.nodes
        self._motion = Motion(self._diagram.path_names, [p.length for p in self._diagram.paths])
        self._dirty = True
        self._slider_pending = False
        self._controls: list[PlaybackControls] = []
        self._last_gui_sync = 0.0
        #: Counters for tests and benchmarks.
        self.frames = 0
        self.render_seconds = 0.0
        if set_camera:
            self.set_initial_camera()
        self._thread = threading.Thread(target=self._loop, name="owpp-scene", daemon=True)
        self._thread.start()

    def set_initial_camera(self) -> None:
        """Point the camera at the whole diagram (see :func:`set_initial_camera`).

        On a per-client scene this re-frames that browser's view for its
        current viewport (e.g. behind a "reset diagram view" button).
        """
        set_initial_camera(self.server)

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
        return self._thread.is_alive()

    # ---------------------------------------------------------------- commands
    def _command(self, fn: Any, *args: Any) -> None:
        """Apply ``fn(*args)`` to the motion under the lock, mark dirty, wake the thread."""
        with self._lock:
            fn(*args)
            self._dirty = True
        self._wake.set()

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
        self._command(self._motion.show, s)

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
            self._motion.load(run)
            self._dirty = True
            controls = list(self._controls)
        for c in controls:
            ctl.configure_slider(c, run)
        if autoplay:
            self.play()
        else:
            self._wake.set()
        return run

    def play(self) -> None:
        """Start (or resume) motion and, if a run is loaded, playback.

        At the end of a run, playback restarts from its beginning.
        """
        self._command(self._motion.play)

    def pause(self) -> None:
        """Freeze everything: playback, rotors, flows, fault flashing.

        No updates are sent while paused, except for :meth:`show_state` and
        :meth:`seek`, which still redraw once.
        """
        self._command(self._motion.pause)

    def seek(self, t: float) -> None:
        """Move the playhead to time ``t`` (clipped to the run) and show that instant.

        Parameters
        ----------
        t : float
            Time, s. Numeric fields are interpolated between samples.
        """
        self._seek(t, from_gui=False)

    def _seek(self, t: float, *, from_gui: bool) -> None:
        with self._lock:
            self._motion.seek(t)
            self._dirty = True
            # A scrubber drag must not be written back to the slider it came from.
            self._slider_pending = self._slider_pending or not from_gui
        self._wake.set()

    def set_speed(self, x: float) -> None:
        """Set the playback speed factor (0.25 to 4).

        Parameters
        ----------
        x : float
            Simulated seconds per wall-clock second.
        """
        with self._lock:
            self._motion.set_speed(x)
        self._wake.set()

    def close(self) -> None:
        """Stop the update thread (idempotent). The nodes stay in the scene."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)

    def remove(self) -> None:
        """Stop the thread and remove the diagram from the scene."""
        self.close()
        self.nodes["root"].remove()

    def __enter__(self) -> SystemScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------- GUI
    def add_playback_gui(self, gui: Any, *, container: Any = None) -> PlaybackControls:
        """Add Play/Pause, a time scrubber and a speed dropdown to a GUI.

        Parameters
        ----------
        gui : viser.GuiApi or container handle
            ``server.gui`` or ``client.gui``; or a folder/tab handle, in which
            case the controls go into it on ``server.gui``.
        container : folder or tab handle, optional
            A container of ``gui`` to place the controls in.

        Returns
        -------
        PlaybackControls
            The handles. Several GUIs (e.g. one per client) stay in sync.
        """
        if not hasattr(gui, "add_button"):
            container, gui = gui, self.server.gui
        if container is not None:
            with container:
                return self._make_controls(gui)
        return self._make_controls(gui)

    def _make_controls(self, gui: Any) -> PlaybackControls:
        controls = ctl.make_controls(
            gui, run=self._motion.run, speeds=self.SPEEDS, speed=self.speed,
            on_play_pause=self._toggle, on_scrub=self._scrub, on_speed=self.set_speed)
        with self._lock:
            self._controls.append(controls)
        return controls

    def _toggle(self) -> None:
        """The Play/Pause button: pause if playing, else play."""
        if self.playing:
            self.pause()
        else:
            self.play()
        self._sync_buttons()

    def _scrub(self, t: float) -> None:
        """A person moved a time scrubber."""
        if self._motion.run is not None:
            self._seek(t, from_gui=True)

    def _sync_buttons(self) -> None:
        ctl.show_playing(list(self._controls), self.playing)

    def _sync_slider(self, t: float) -> None:
        """Write the playhead to the time sliders (skipped by their callbacks)."""
        self._last_gui_sync = time.perf_counter()
        ctl.show_time(list(self._controls), t)

    # ------------------------------------------------------------ update loop
    def _next_frame(self, dt: float, now: float) -> tuple[Frame | None, bool, bool, bool]:
        """Under the lock: advance the motion and take the frame to draw, if any.

        Returns
        -------
        frame : Frame or None
            None when nothing moved and nothing changed.
        sync_slider : bool
            Whether the frame's playhead goes to the sliders.
        moving, playing : bool
        """
        with self._lock:
            m = self._motion
            moving = m.moving(now, self.idle_motion)
            frame = None
            sync = False
            if moving or self._dirty:
                m.advance(dt if moving else 0.0, now, moving)
                self._dirty = False
                frame = m.frame(now, moving)
                sync = m.playing or self._slider_pending
                self._slider_pending = False
            return frame, sync, moving, m.playing

    def _render(self, frame: Frame, sync_slider: bool) -> bool:
        """Draw a frame; False if drawing failed (the loop then stops)."""
        t0 = time.perf_counter()
        try:
            self._diagram.draw(frame, self.server.atomic)
        except Exception:  # e.g. the nodes were removed or the client left
            _log.exception("scene: drawing failed; the update loop stops")
            self._stop.set()
            return False
        self.render_seconds += time.perf_counter() - t0
        self.frames += 1
        if sync_slider and (
            not self.playing or time.perf_counter() - self._last_gui_sync >= _SLIDER_PERIOD_S
        ):
            self._sync_slider(frame.playhead)
        return True

    def _loop(self) -> None:
        period = 1.0 / self.fps
        last = time.perf_counter()
        last_render = 0.0
        was_playing = False
        while not self._stop.is_set():
            self._wake.clear()
            now = time.perf_counter()
            dt = min(now - last, 0.25)
            last = now
            frame, sync_slider, moving, playing = self._next_frame(dt, now)
            if frame is not None:
                last_render = time.perf_counter()
                if not self._render(frame, sync_slider):
                    break
            if playing != was_playing:
                self._sync_buttons()
                if self._motion.run is not None:
                    self._sync_slider(self.time)
                was_playing = playing
            if moving:
                self._stop.wait(max(0.0, last_render + period - time.perf_counter()))
            else:
                self._wake.wait()
                # Coalesce bursts (e.g. a slider drag) to at most fps redraws.
                self._stop.wait(max(0.0, last_render + period - time.perf_counter()))
                last = time.perf_counter()

