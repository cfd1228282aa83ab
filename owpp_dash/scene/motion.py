"""The diagram's animation as plain data: playhead, rotor angle, flow phases, fault flash.

:class:`Motion` is pure and single-threaded (no viser, no clock of its own):
the caller passes the wall-clock time and step, and reads back a
:class:`Frame`, everything one redraw needs. :class:`~owpp_dash.scene.playback.SystemScene`
owns one and guards it with its lock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from owpp_dash.scene.geometry import FLOW_MIN_POWER, path_powers
from owpp_dash.scene.state import DEFAULT_STATE, Run, SceneInputError, SceneState

__all__ = [
    "FAULT_FLASH_HZ",
    "FAULT_HOLD_S",
    "FLOW_UNITS_PER_S_PER_PU",
    "ROTOR_RAD_PER_S_PER_PU",
    "SPEEDS",
    "Frame",
    "Motion",
    "is_moving",
]

#: Turbine rotor speed per pu of wind power, rad/s.
ROTOR_RAD_PER_S_PER_PU: float = 2.0 * math.pi * 0.5
#: Speed of the flow markers per pu of power, scene units per second.
FLOW_UNITS_PER_S_PER_PU: float = 1.2
#: Fault flash frequency (Hz) and the wall-clock time (s) a flash is held
#: after a fault that playback skipped over or that ended (short faults such
#: as 7 cycles are shorter than a few frames at 1x).
FAULT_FLASH_HZ: float = 4.0
FAULT_HOLD_S: float = 0.35
#: Playback speed factors offered (simulated seconds per wall-clock second).
SPEEDS: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0)


@dataclass(frozen=True)
class Frame:
    """Everything one redraw of the diagram needs.

    Attributes
    ----------
    state : SceneState
        The instant drawn.
    rotor : float
        Turbine rotor angle, rad.
    phases : numpy.ndarray, shape (P,)
        Arc-length phase of the markers on each flow path, scene units.
    powers : numpy.ndarray, shape (P,)
        Signed power along each path, pu.
    fault : {None, "pcc", "infinite_bus"}
        Where a fault flash is shown (the state's fault, or one held).
    flash_scale : float
        Scale of the fault sphere (pulses while moving, 1 otherwise).
    playhead : float
        Playhead time, s.
    """

    state: SceneState
    rotor: float
    phases: np.ndarray
    powers: np.ndarray
    fault: str | None
    flash_scale: float
    playhead: float


def is_moving(s: SceneState) -> bool:
    """Whether an idle (not playing) state animates: some flow or a fault is shown."""
    return (
        (s.hvdc and abs(s.Pw) >= FLOW_MIN_POWER)
        or (s.hvdc and abs(s.Phvdc) >= FLOW_MIN_POWER)
        or abs(s.Pe) >= FLOW_MIN_POWER
        or abs(s.Pline) >= FLOW_MIN_POWER
        or s.fault is not None
    )


class Motion:
    """Displayed state and animation of the diagram (not thread-safe; the owner locks).

    Parameters
    ----------
    path_names : sequence of str
        Flow paths (see :func:`~owpp_dash.scene.geometry.flow_path_points`).
    path_lengths : sequence of float
        Their lengths, scene units (phases wrap at these).
    """

    def __init__(self, path_names: Sequence[str], path_lengths: Sequence[float]) -> None:
        self.path_names = tuple(path_names)
        self.lengths = np.asarray(path_lengths, dtype=float)
        self.state: SceneState = DEFAULT_STATE
        self.run: Run | None = None
        self.playhead = 0.0
        self.playing = False
        self.paused = False
        self.speed = 1.0
        self.rotor_angle = 0.0
        self.phases = np.zeros(len(self.path_names))
        self.flash_t = 0.0
        self.fault_hold_until = 0.0
        self.held_fault: str | None = None

    # ------------------------------------------------------------ commands
    def show(self, s: SceneState) -> None:
        """Display a static state; stops the playhead (the run stays loaded)."""
        self.playing = False
        self.state = s

    def load(self, run: Run) -> None:
        """Load a run, stopped at its first sample."""
        self.run = run
        self.playhead = run.t_start
        self.playing = False
        self.state = run.at(run.t_start)
        self.held_fault = None
        self.fault_hold_until = 0.0

    def play(self) -> None:
        """Unfreeze; with a run, play it (from its start if at its end)."""
        self.paused = False
        if self.run is not None:
            if self.playhead >= self.run.t_end:
                self.playhead = self.run.t_start
            self.playing = True

    def pause(self) -> None:
        """Freeze all motion and stop the playhead."""
        self.paused = True
        self.playing = False

    def seek(self, t: float) -> None:
        """Move the playhead to ``t`` s (clipped to the run) and show that instant."""
        if self.run is None:
            raise RuntimeError("no run loaded; call load_run first")
        tq = min(max(float(t), self.run.t_start), self.run.t_end)
        self.playhead = tq
        self.state = self.run.at(tq)

    def set_speed(self, x: float) -> None:
        """Set the playback speed factor, within ``SPEEDS[0]..SPEEDS[-1]``."""
        x = float(x)
        if not (SPEEDS[0] <= x <= SPEEDS[-1]):
            raise SceneInputError(f"speed must be within {SPEEDS[0]}..{SPEEDS[-1]}, got {x}")
        self.speed = x

    # ------------------------------------------------------------ the clock
    def moving(self, now: float, idle_motion: bool) -> bool:
        """Whether anything animates at wall-clock time ``now`` (s).

        Playing always moves, paused never; otherwise the displayed state
        moves if ``idle_motion`` and it shows a flow or a (held) fault.
        """
        if self.paused:
            return False
        if self.playing:
            return True
        if not idle_motion:
            return False
        return is_moving(self.state) or now < self.fault_hold_until

    def advance(self, dt: float, now: float, moving: bool) -> None:
        """Step the animation by ``dt`` s of wall-clock time ending at ``now``.

        Playback moves the playhead by ``speed * dt`` (stopping at the run's
        end) and remembers a fault it stepped over; rotors and flow markers
        advance at the state's powers if ``moving``.
        """
        skipped_fault: str | None = None
        motion_dt = dt
        if self.playing and self.run is not None:
            run = self.run
            t_prev = self.playhead
            t_new = min(t_prev + self.speed * dt, run.t_end)
            self.playhead = t_new
            self.state = run.at(t_new)
            skipped_fault = run.fault_between(t_prev, t_new)
            motion_dt = self.speed * dt
            if t_new >= run.t_end:
                self.playing = False
        s = self.state
        fault_now = s.fault or skipped_fault
        if fault_now is not None:
            self.held_fault = fault_now
            self.fault_hold_until = now + FAULT_HOLD_S
        if moving and motion_dt > 0.0:
            pw = max(s.Pw, 0.0) if s.hvdc else 0.0
            self.rotor_angle = (self.rotor_angle + ROTOR_RAD_PER_S_PER_PU * pw * motion_dt) % (
                2.0 * math.pi
            )
            step = FLOW_UNITS_PER_S_PER_PU * path_powers(s, self.path_names) * motion_dt
            self.phases = np.mod(self.phases + step, self.lengths)
            self.flash_t += dt

    def frame(self, now: float, moving: bool) -> Frame:
        """What to draw now (a fault ended less than ``FAULT_HOLD_S`` ago is still shown)."""
        s = self.state
        fault = s.fault
        if fault is None and now < self.fault_hold_until:
            fault = self.held_fault
        if fault is not None and moving:
            pulse = 0.5 + 0.5 * math.cos(2.0 * math.pi * FAULT_FLASH_HZ * self.flash_t)
            flash_scale = 0.55 + 0.45 * pulse
        else:
            flash_scale = 1.0
        return Frame(state=s, rotor=self.rotor_angle, phases=self.phases.copy(),
                     powers=path_powers(s, self.path_names), fault=fault,
                     flash_scale=flash_scale, playhead=self.playhead)
