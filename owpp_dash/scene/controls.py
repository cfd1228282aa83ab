"""The playback GUI: a Play/Pause button, a time scrubber, a speed dropdown and "Reset view".

The handles are built by :func:`make_controls` and wired to callbacks, so this
module knows nothing of the scene; :func:`show_playing` and :func:`show_time`
write the scene's state back to the handles.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import viser

from owpp_dash.scene.state import Run

__all__ = ["PlaybackControls", "configure_slider", "make_controls", "show_playing", "show_time"]


@dataclass
class PlaybackControls:
    """GUI handles made by :meth:`~owpp_dash.scene.SystemScene.add_playback_gui`."""

    play_button: Any
    time_slider: Any
    speed_dropdown: Any
    reset_view_button: Any = None


def make_controls(
    gui: Any,
    *,
    run: Run | None,
    speeds: Sequence[float],
    speed: float,
    on_play_pause: Callable[[], None],
    on_scrub: Callable[[float], None],
    on_speed: Callable[[float], None],
    on_reset_view: Callable[[Any], None] | None = None,
) -> PlaybackControls:
    """Add the three controls to ``gui`` (in its current container).

    Parameters
    ----------
    gui : viser.GuiApi
        ``server.gui`` or ``client.gui``.
    run : Run or None
        The loaded run (the scrubber is disabled without one).
    speeds : sequence of float
        Speed factors offered; ``speed`` is selected.
    speed : float
    on_play_pause : callable
        Called on a click of the button.
    on_scrub : callable of (t,)
        Called with the time (s) when a person moves the scrubber (not when
        the playback writes it).
    on_speed : callable of (factor,)
        Called with the chosen speed factor.
    on_reset_view : callable of (client,), optional
        Called with the clicking client (a ``viser.ClientHandle``) on a click
        of "Reset view"; without it there is no such button.

    Returns
    -------
    PlaybackControls
    """
    t_start = run.t_start if run is not None else 0.0
    t_end = run.t_end if run is not None else 1.0
    button = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY,
                            hint="Play / pause the simulation in the diagram")
    slider = gui.add_slider("Time (s)", min=t_start, max=max(t_end, t_start + 1e-3),
                            step=0.01, initial_value=t_start, disabled=run is None)
    dropdown = gui.add_dropdown("Speed", options=tuple(f"{s:g}x" for s in speeds),
                                initial_value=f"{speed:g}x")

    reset = None
    if on_reset_view is not None:
        reset = gui.add_button("Reset view", icon=viser.Icon.HOME,
                               hint="Frame the whole diagram again (after turning or zooming it)")

        @reset.on_click
        def _(event: Any) -> None:
            on_reset_view(event.client)

    @button.on_click
    def _(_: Any) -> None:
        on_play_pause()

    @slider.on_update
    def _(event: Any) -> None:
        if event.client is None:  # our own playback writing the slider
            return
        on_scrub(float(slider.value))

    @dropdown.on_update
    def _(_: Any) -> None:
        on_speed(float(str(dropdown.value).rstrip("x")))

    return PlaybackControls(button, slider, dropdown, reset)


def configure_slider(c: PlaybackControls, run: Run) -> None:
    """Fit a time slider to a run (1 ms steps for runs under 0.5 s) and put it at the start."""
    s = c.time_slider
    step = 0.01 if run.t_end - run.t_start >= 0.5 else 0.001
    s.min = run.t_start
    s.max = max(run.t_end, run.t_start + step)
    s.step = step
    s.value = run.t_start
    s.disabled = False


def show_playing(controls: Sequence[PlaybackControls], playing: bool) -> None:
    """Label the buttons "Pause" while playing and "Play" otherwise."""
    for c in controls:
        c.play_button.label = "Pause" if playing else "Play"
        c.play_button.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY


def show_time(controls: Sequence[PlaybackControls], t: float) -> None:
    """Put the scrubbers at ``t`` s (rounded to 1 ms; their callbacks skip this write)."""
    for c in controls:
        c.time_slider.value = round(float(t), 3)
