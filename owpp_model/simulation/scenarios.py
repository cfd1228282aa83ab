"""Disturbance scenarios: input steps and three-phase faults, with the paper's presets."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..model.dynamics import FAULTS
from ..model.variables import INPUTS


class ScenarioError(ValueError):
    """A scenario, step or fault that cannot be simulated (the message says why)."""

STEP_INPUTS: tuple[str, ...] = ("Pm", "Pw", "Qw", "M1", "delta1", "M2", "delta2", "Vref", "Upss",
                               "Efd_ref")
"""Inputs a :class:`Step` may change (additive change, input units)."""


@dataclass(frozen=True)
class Step:
    """An additive step of one input at time ``t``.

    Attributes
    ----------
    t : float
        Time of the step, s.
    input : str
        One of :data:`STEP_INPUTS`.
    value : float
        Change added to the input's operating value (pu or rad).
    """

    t: float
    input: str
    value: float

    def __post_init__(self) -> None:
        if self.input not in STEP_INPUTS:
            raise ScenarioError(f"unknown step input {self.input!r}; choose one of {STEP_INPUTS}")
        if not (math.isfinite(self.t) and math.isfinite(self.value)):
            raise ScenarioError(f"step of {self.input} needs a finite time and value, got t={self.t}, "
                             f"value={self.value}")
        if self.t < 0:
            raise ScenarioError(f"step of {self.input} at t = {self.t} s: times must be >= 0")


@dataclass(frozen=True)
class Fault:
    """A bolted three-phase short circuit starting at ``t`` for ``cycles`` cycles of f0.

    Attributes
    ----------
    t : float
        Fault inception, s.
    location : {"infinite_bus", "pcc"}
        At the infinite-bus end of the line or at the PCC.
    cycles : float
        Duration in cycles of the system frequency f0 (> 0).
    """

    t: float
    location: str = "infinite_bus"
    cycles: float = 7.0

    def __post_init__(self) -> None:
        if self.location not in FAULTS:
            raise ScenarioError(f"unknown fault location {self.location!r}; choose one of {FAULTS}")
        if not (math.isfinite(self.t) and math.isfinite(self.cycles)):
            raise ScenarioError(f"fault needs a finite time and duration, got t={self.t}, "
                             f"cycles={self.cycles}")
        if self.t < 0:
            raise ScenarioError(f"fault at t = {self.t} s: times must be >= 0")
        if self.cycles <= 0:
            raise ScenarioError(f"fault duration must be > 0 cycles, got {self.cycles}")

    def duration(self, f0: float) -> float:
        """Duration in seconds at system frequency ``f0`` (Hz)."""
        return self.cycles / f0


@dataclass(frozen=True)
class Scenario:
    """A disturbance sequence to simulate.

    Attributes
    ----------
    events : tuple of Step and Fault
    t_end : float
        Simulated time, s (> 0).
    dt : float
        Integration step, s (RK4; 0.01 s keeps δ and Δω within 1e-6 of a
        tight solve_ivp reference, see benchmarks/accuracy.py); the
        controller's sample period must be a multiple of it.
    name : str
    """

    events: tuple = field(default_factory=tuple)
    t_end: float = 20.0
    dt: float = 0.01
    name: str = "custom"

    def __post_init__(self) -> None:
        object.__setattr__(self, "events", tuple(self.events))
        if not (math.isfinite(self.t_end) and self.t_end > 0):
            raise ScenarioError(f"t_end must be a finite time > 0 s, got {self.t_end}")
        if not (math.isfinite(self.dt) and 0 < self.dt <= min(0.05, self.t_end)):
            raise ScenarioError(f"dt must lie in (0, min(0.05 s, t_end)], got {self.dt}")
        if self.t_end / self.dt > 2_000_000:
            raise ScenarioError(f"t_end / dt = {self.t_end / self.dt:.0f} steps exceeds 2e6")
        for ev in self.events:
            if not isinstance(ev, (Step, Fault)):
                raise ScenarioError(f"events must be Step or Fault, got {ev!r}")
            if ev.t >= self.t_end:
                raise ScenarioError(f"{type(ev).__name__} at t = {ev.t} s is not before the end "
                                 f"t_end = {self.t_end} s")

    def check_faults(self, f0: float) -> None:
        """Raise ValueError if a fault outlasts the run or two faults overlap."""
        faults = sorted((e for e in self.events if isinstance(e, Fault)), key=lambda e: e.t)
        for a in faults:
            if a.t + a.duration(f0) > self.t_end:
                raise ScenarioError(f"fault at t = {a.t} s lasting {a.cycles} cycles clears after "
                                 f"t_end = {self.t_end} s")
        for a, b in zip(faults, faults[1:], strict=False):
            if b.t < a.t + a.duration(f0):
                raise ScenarioError(f"faults at t = {a.t} s and t = {b.t} s overlap")


def paper_linear(t_end: float = 10.0) -> Scenario:
    """Paper's linear-model study: ΔM2 = 0.01 pu at 0 s and ΔPw = 0.1 pu at 5 s."""
    return Scenario((Step(0.0, "M2", 0.01), Step(5.0, "Pw", 0.1)), t_end=t_end, name="paper_linear")


def paper_nonlinear_heavy(t_end: float = 20.0) -> Scenario:
    """Paper's nonlinear study (heavy condition): ΔPm = 0.05 pu at 0 s, then a
    three-phase fault at the infinite bus at 10 s lasting 7 cycles."""
    return Scenario((Step(0.0, "Pm", 0.05), Fault(10.0, "infinite_bus", 7.0)), t_end=t_end,
                    name="paper_nonlinear_heavy")


def step_M2(value: float = 0.01, t_end: float = 10.0) -> Scenario:
    """ΔM2 step at 0 s alone."""
    return Scenario((Step(0.0, "M2", value),), t_end=t_end, name="step_M2")


def step_Pw(value: float = 0.1, t_end: float = 10.0) -> Scenario:
    """ΔPw step at 0 s alone."""
    return Scenario((Step(0.0, "Pw", value),), t_end=t_end, name="step_Pw")


def step_Pm(value: float = 0.05, t_end: float = 10.0) -> Scenario:
    """ΔPm step at 0 s alone."""
    return Scenario((Step(0.0, "Pm", value),), t_end=t_end, name="step_Pm")


def fault(location: str = "infinite_bus", cycles: float = 7.0, t: float = 1.0,
          t_end: float = 10.0) -> Scenario:
    """A three-phase fault alone."""
    return Scenario((Fault(t, location, cycles),), t_end=t_end, name=f"fault_{location}")


PRESETS = {
    "paper_linear": paper_linear,
    "paper_nonlinear_heavy": paper_nonlinear_heavy,
    "step_M2": step_M2,
    "step_Pw": step_Pw,
    "step_Pm": step_Pm,
    "fault": fault,
}
"""Named scenario factories (the paper's four disturbances and their combinations)."""

assert set(STEP_INPUTS) <= set(INPUTS)
