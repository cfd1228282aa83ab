"""The diagram's update thread: advance the :class:`Motion`, draw the :class:`Frame`.

:class:`Playback` owns one daemon thread and one lock. Callers change the
motion through :meth:`Playback.change` (under the lock; it marks a redraw and
wakes the thread), so requests return at once and coalesce (latest wins).
The thread redraws at about ``fps`` frames a second while something moves
and blocks on an event otherwise, sending nothing.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from owpp_dash.scene.diagram import Diagram
from owpp_dash.scene.motion import Frame, Motion

__all__ = ["Playback"]

_log = logging.getLogger(__name__)


class Playback:
    """The update loop of one diagram.

    Parameters
    ----------
    diagram : Diagram
        Where frames are drawn.
    atomic : callable
        ``server.atomic`` (or the client's): a context manager that sends a
        frame's updates together.
    motion : Motion
        The animation; touched only under :attr:`lock`.
    fps : float
        Frame rate while something moves.
    idle_motion : bool
        Whether a displayed state animates when no run plays.
    on_drawn : callable of (frame, sync_slider)
        Called by the thread after each frame; ``sync_slider`` says whether
        the frame's playhead should reach the time sliders (playing, or a
        seek asked for it).
    on_playing : callable of (playing,)
        Called by the thread when playback starts or stops.
    prepare : callable, optional
        Called by the thread before each frame is drawn (e.g. to add the
        diagram's nodes before the first one); should return at once when
        there is nothing left to do.
    draw_at_start : bool, optional
        Draw the motion's first frame as soon as the thread starts (default);
        otherwise the first frame waits for the first :meth:`change`.

    Notes
    -----
    The thread starts with :meth:`start`, so that the owner can finish
    setting itself up before its callbacks run.

    Attributes
    ----------
    lock : threading.RLock
    frames : int
        Frames drawn so far.
    render_seconds : float
        Wall-clock time spent drawing them, s.
    """

    def __init__(self, diagram: Diagram, atomic: Callable[[], Any], motion: Motion, *,
                 fps: float, idle_motion: bool,
                 on_drawn: Callable[[Frame, bool], None],
                 on_playing: Callable[[bool], None],
                 prepare: Callable[[], None] | None = None,
                 draw_at_start: bool = True) -> None:
        self.diagram = diagram
        self.atomic = atomic
        self.motion = motion
        self.fps = float(fps)
        self.idle_motion = bool(idle_motion)
        self.on_drawn = on_drawn
        self.on_playing = on_playing
        self.prepare = prepare
        self.lock = threading.RLock()
        self.frames = 0
        self.render_seconds = 0.0
        self._wake = threading.Event()
        self._stop = threading.Event()
        # Set while the loop sleeps with everything requested drawn (see wait_idle).
        self._idle = threading.Event()
        self._dirty = bool(draw_at_start)
        self._sync_pending = False
        # While hidden, frames are taken (the playhead and its sliders move) but not
        # sent: every scene message makes the browser draw WebGL frames for a while.
        self._hidden = False
        self._missed = False
        self._thread = threading.Thread(target=self._loop, name="owpp-scene", daemon=True)

    def start(self) -> None:
        """Start the thread (once; the callbacks may be called from then on)."""
        self._thread.start()

    @property
    def alive(self) -> bool:
        """Whether the update thread is running."""
        return self._thread.is_alive()

    def change(self, fn: Callable[..., Any], *args: Any, redraw: bool = True,
               sync_slider: bool = False) -> Any:
        """Call ``fn(*args)`` under the lock, then wake the thread.

        Parameters
        ----------
        fn : callable
            Typically a :class:`Motion` method; its result is returned.
        redraw : bool, optional
            Draw a frame even if nothing moves.
        sync_slider : bool, optional
            Also write the next frame's playhead to the time sliders.
        """
        with self.lock:
            out = fn(*args)
            if redraw:
                self._dirty = True
                self._idle.clear()
            self._sync_pending = self._sync_pending or sync_slider
        self._wake.set()
        return out

    def set_hidden(self, hidden: bool) -> None:
        """Stop sending frames while the diagram is hidden; draw the latest on showing it."""
        with self.lock:
            self._hidden = bool(hidden)
            missed, self._missed = self._missed, False
        if not hidden and missed:
            self.change(lambda: None)

    def wait_idle(self, timeout: float = 5.0) -> bool:
        """Block until everything requested so far is drawn and the thread sleeps.

        Returns False if the scene still moved (playing, or idle motion) or
        had a redraw pending after ``timeout`` seconds.
        """
        return self._idle.wait(timeout)

    def close(self) -> None:
        """Stop the thread (idempotent)."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)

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
        with self.lock:
            m = self.motion
            moving = m.moving(now, self.idle_motion)
            frame = None
            sync = False
            if moving or self._dirty:
                m.advance(dt if moving else 0.0, now, moving)
                self._dirty = False
                frame = m.frame(now, moving)
                sync = m.playing or self._sync_pending
                self._sync_pending = False
            return frame, sync, moving, m.playing

    def _render(self, frame: Frame, sync_slider: bool) -> bool:
        """Draw a frame; False if drawing failed (the loop then stops)."""
        t0 = time.perf_counter()
        with self.lock:
            hidden = self._hidden
            self._missed = self._missed or hidden
        try:
            if not hidden:              # a hidden diagram is not even built
                if self.prepare is not None:
                    self.prepare()
                self.diagram.draw(frame, self.atomic)
        except Exception:  # e.g. the nodes were removed or the client left
            _log.exception("scene: drawing failed; the update loop stops")
            self._stop.set()
            return False
        self.render_seconds += time.perf_counter() - t0
        self.frames += 1
        self.on_drawn(frame, sync_slider)
        return True

    def _sleep(self, moving: bool, last_render: float) -> bool:
        """Wait for the next frame (moving) or for a request; True if woken by one."""
        period = 1.0 / self.fps
        if moving:
            self._stop.wait(max(0.0, last_render + period - time.perf_counter()))
            return False
        with self.lock:
            if not self._dirty:
                self._idle.set()
        self._wake.wait()
        # Coalesce bursts (e.g. a slider drag) to at most fps redraws.
        self._stop.wait(max(0.0, last_render + period - time.perf_counter()))
        return True

    def _loop(self) -> None:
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
                self.on_playing(playing)
                was_playing = playing
            if self._sleep(moving, last_render):
                last = time.perf_counter()
