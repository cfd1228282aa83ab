"""The playback GUI of a :class:`~owpp_dash.scene.system.SystemScene`: buttons, scrubber, speed.

A mixin: :class:`PlaybackGui` holds the methods that add the controls and
answer them; the scene class provides the state they read and change
(``_motion``, ``_controls``, ``_lock``, ``play``, ``pause``, ``_seek`` ...).
"""

from __future__ import annotations

import time
from typing import Any

import viser

from owpp_dash.scene import controls as ctl
from owpp_dash.scene.controls import PlaybackControls


class PlaybackGui:
    """Play/Pause, a time scrubber, a speed dropdown and *Reset view* for a scene."""

    server: Any
    SPEEDS: Any
    _motion: Any
    _controls: list[PlaybackControls]
    _lock: Any
    _last_gui_sync: float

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
            on_play_pause=self._toggle, on_scrub=self._scrub, on_speed=self.set_speed,
            on_reset_view=self._reset_from_gui)
        with self._lock:
            self._controls.append(controls)
        return controls

    def _reset_from_gui(self, client: viser.ClientHandle | None) -> None:
        """The "Reset view" button: the clicking browser's view (this scene's, if per client)."""
        self.reset_view(None if isinstance(self.server, viser.ClientHandle) else client)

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

