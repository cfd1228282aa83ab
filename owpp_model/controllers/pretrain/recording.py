"""Recording plant episodes for the offline identifier fit (no control, or random excitation)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from owpp_model.controllers.pretrain.problems import PretrainProblem
from owpp_model.controllers.sampled_loop import delay_samples

__all__ = ["Recording", "RecordingController", "record_episode"]


@dataclass(frozen=True)
class Recording:
    """Samples seen by a controller during one episode.

    Attributes
    ----------
    y, omega, u : numpy.ndarray, shape (N,)
        Measured-output deviation (its unit), speed deviation Δω (pu) as
        received (``Td`` late where the recorder has a delay) and the
        increment applied over each sample (input unit; what reached the
        actuator where the plant reported it through ``applied``).
    Ts : float
        Sample period in s.
    """

    y: np.ndarray
    omega: np.ndarray
    u: np.ndarray
    Ts: float


class RecordingController:
    """A protocol-compatible "controller" that records and applies no control or noise.

    Parameters
    ----------
    input, output : str
        The pair (for the protocol).
    Ts, u_max : float
        Sample period (s) and limit of the excitation (input unit).
    amplitude : float
        Amplitude of the seeded random excitation, piecewise constant over
        ``hold`` samples; 0 records the free response.
    hold : int
        Samples per random level.
    seed : int
        Seed of the excitation.
    Td : float
        Measurement delay, s (whole samples): the simulators hand it the
        measurement ``Td`` late, as they do the controller it records for, so
        that the record is what that controller will receive.
    """

    def __init__(self, input: str, output: str, Ts: float, u_max: float, *,
                 amplitude: float = 0.0, hold: int = 5, seed: int = 0, Td: float = 0.0) -> None:
        self.input, self.output, self.Ts, self.u_max = input, output, float(Ts), float(u_max)
        delay_samples(float(Td), self.Ts)   # DelayError for a bad Td
        self.Td = float(Td)
        self.u_min = -self.u_max
        self.amplitude = min(float(amplitude), self.u_max)
        self.hold = int(hold)
        self.seed = int(seed)
        self.reset()

    def reset(self) -> None:
        """Clear the record and restart the excitation sequence."""
        self._rng = np.random.default_rng([self.seed, 11])
        self._y: list[float] = []
        self._w: list[float] = []
        self._u: list[float] = []
        self._level = 0.0

    def step(self, y: float, omega: float) -> float:
        """Record ``y``, ``omega`` and return the excitation."""
        k = len(self._y)
        if self.amplitude > 0.0 and k % self.hold == 0:
            self._level = float(self._rng.uniform(-1.0, 1.0)) * self.amplitude
        self._y.append(float(y))
        self._w.append(float(omega))
        self._u.append(self._level)
        return self._level

    def applied(self, u: float) -> None:
        """Record ``u`` (the increment that reached the actuator) instead of the command."""
        if not self._u:
            raise RuntimeError("applied() was called before the first step()")
        self._u[-1] = float(u)

    def recording(self) -> Recording:
        """The samples so far."""
        return Recording(np.array(self._y), np.array(self._w), np.array(self._u), self.Ts)


def record_episode(problem: PretrainProblem, index: int = 0, *, amplitude: float = 0.0,
                   hold: int = 5, seed: int = 0, Td: float = 0.0) -> Recording:
    """Run one episode with no control (``amplitude=0``) or random excitation.

    Parameters
    ----------
    problem : PretrainProblem
    index : int
        Episode (disturbance) index passed to ``problem.episode``.
    amplitude : float
        Excitation amplitude in the input's unit (clipped to ``u_max``).
    hold : int
        Samples per random level.
    seed : int
        Seed of the excitation.
    Td : float
        Measurement delay of the recorder, s (that of the controller to be trained).

    Returns
    -------
    Recording
        The samples as received (``Td`` late).
    """
    rec = RecordingController(problem.input, problem.output, problem.Ts, problem.u_max,
                              amplitude=amplitude, hold=hold, seed=seed, Td=Td)
    problem.episode(rec, index)
    out = rec.recording()
    if out.omega.size < 2:
        raise RuntimeError("the episode called controller.step fewer than two times")
    return out

