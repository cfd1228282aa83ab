"""A reference plant for testing the neural controller: a test oracle, not a power-system model.

:class:`ToyOscillator` is a negatively damped swing-equation oscillator with
an EM-like mode, discretised exactly; :func:`toy_problem` wraps it as a
:class:`~owpp_model.controllers.pretrain.PretrainProblem`. Used by the tests,
the benchmarks and ``owpp-pretrain --plant toy``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from owpp_model.controllers.pretrain.problems import PretrainProblem
from owpp_model.controllers.sampled_loop import delay_samples
from owpp_model.simulation.result import DampingController

__all__ = ["ToyOscillator", "ToyPlantError", "toy_problem"]

_Controller = DampingController


class ToyPlantError(ValueError):
    """An argument of the toy plant is out of range."""


class ToyOscillator:
    """A negatively damped swing-equation oscillator, exactly discretised (ZOH).

    Not a model of the power system: a reference plant with an EM-like mode
    for testing the neural controller. ``δ̇ = ω0 Δω``,
    ``M Δω̇ = −K δ − D Δω + b u + ΔPm(t)``, with ``K`` and ``D`` chosen to give
    the mode frequency ``f_hz`` and damping ratio ``zeta``.

    Parameters
    ----------
    f_hz : float
        Mode frequency in Hz.
    zeta : float
        Damping ratio (negative: growing oscillation).
    M : float
        Inertia 2H in s.
    f0 : float
        Nominal frequency in Hz (ω0 = 2π f0).
    b : float
        Input gain: power (pu) per unit of ``u``.
    Ts : float
        Sample period in s.
    output : {"delta", "omega"}
        The measured signal passed as ``y``.
    u_limits : (float, float), optional
        Actuator range ``(lo, hi)`` of the increment ``u`` (lo < 0 < hi): the
        command is clipped to it, and the clipped value is what acts on the
        plant and what ``controller.applied`` receives (protocol v2). Default:
        no limit.
    """

    def __init__(self, *, f_hz: float = 1.5, zeta: float = -0.02, M: float = 12.0,
                 f0: float = 50.0, b: float = 1.0, Ts: float = 0.01,
                 output: str = "delta", u_limits: tuple[float, float] | None = None) -> None:
        if output not in ("delta", "omega"):
            raise ToyPlantError(f"the toy plant measures 'delta' or 'omega', not {output!r}")
        if u_limits is not None and not u_limits[0] < 0.0 < u_limits[1]:
            raise ToyPlantError(f"u_limits must be (lo, hi) with lo < 0 < hi, got {u_limits}")
        self.u_limits = None if u_limits is None else (float(u_limits[0]), float(u_limits[1]))
        from scipy.linalg import expm

        self.f_hz, self.zeta, self.M, self.f0, self.b = f_hz, zeta, M, f0, b
        self.Ts, self.output = float(Ts), output
        w0, wn = 2 * math.pi * f0, 2 * math.pi * f_hz
        self.K = wn**2 * M / w0
        self.D = 2 * zeta * wn * M
        A = np.array([[0.0, w0], [-self.K / M, -self.D / M]])
        B = np.array([[0.0, 0.0], [b / M, 1.0 / M]])  # columns: u, ΔPm
        E = expm(np.block([[A, B], [np.zeros((2, 4))]]) * Ts)
        self.Ad, self.Bd = E[:2, :2], E[:2, 2:]

    def params(self) -> dict[str, Any]:
        """The parameters, for ``cache_key`` (``u_limits`` only when set)."""
        out: dict[str, Any] = {"plant": "ToyOscillator", "f_hz": self.f_hz, "zeta": self.zeta,
                               "M": self.M, "f0": self.f0, "b": self.b, "Ts": self.Ts,
                               "output": self.output}
        if self.u_limits is not None:
            out["u_limits"] = self.u_limits
        return out

    def run(self, controller: _Controller | None, *, t_end: float = 20.0,
            pulse: float = 0.3, t_on: float = 0.1, duration: float = 0.14,
            step: float = 0.0, x0: tuple[float, float] = (0.0, 0.0),
            reset: bool = True) -> dict[str, np.ndarray]:
        """Simulate with ``controller`` in the loop (``None``: open loop).

        The disturbance is a ΔPm pulse of ``pulse`` pu from ``t_on`` lasting
        ``duration`` s (fault-like; 7 cycles at 50 Hz by default) plus a step
        of ``step`` pu at t = 0. A controller with a measurement delay ``Td``
        receives the sample of ``Td`` before, as in the simulators.

        Returns
        -------
        dict
            ``t`` (s), ``delta`` (rad), ``omega`` (pu), ``u`` (the applied
            increment, input unit), ``u_cmd`` (the commanded one), all shape
            (N,), N = round(t_end / Ts).
        """
        N = int(round(t_end / self.Ts))
        if controller is not None and reset:
            controller.reset()
        (a00, a01), (a10, a11) = self.Ad
        (b0u, b0d), (b1u, b1d) = self.Bd
        d, w = float(x0[0]), float(x0[1])
        ds, ws, us, uc = np.empty(N), np.empty(N), np.empty(N), np.empty(N)
        k_on, k_off = int(round(t_on / self.Ts)), int(round((t_on + duration) / self.Ts))
        meas_delta = self.output == "delta"
        lo, hi = self.u_limits if self.u_limits is not None else (-math.inf, math.inf)
        report = getattr(controller, "applied", None)
        # a controller's measurement delay, as the simulators apply it (zeros before the start)
        late = delay_samples(float(getattr(controller, "Td", 0.0)), self.Ts) if controller is not None else 0
        queue = [(0.0, 0.0)] * late
        for k in range(N):
            p = step + (pulse if k_on <= k < k_off else 0.0)
            meas = (d if meas_delta else w, w)
            if late:
                queue.append(meas)
                meas = queue.pop(0)
            c = controller.step(*meas) if controller is not None else 0.0
            u = c if self.u_limits is None else min(hi, max(lo, c))
            if report is not None:
                report(u)
            ds[k], ws[k], us[k], uc[k] = d, w, u, c
            d, w = (a00 * d + a01 * w + b0u * u + b0d * p,
                    a10 * d + a11 * w + b1u * u + b1d * p)
        return {"t": np.arange(N) * self.Ts, "delta": ds, "omega": ws, "u": us, "u_cmd": uc}


def toy_problem(*, output: str = "delta", input: str = "M2", u_max: float = 0.1,
                t_end: float = 20.0, **plant_kwargs: Any) -> PretrainProblem:
    """A :class:`PretrainProblem` on :class:`ToyOscillator`.

    Episode ``i`` applies a fault-like ΔPm pulse whose amplitude (0.15-0.4 pu),
    sign and start time (0.1-1 s) are drawn from a generator seeded by ``i``.
    """
    plant = ToyOscillator(output=output, **plant_kwargs)

    def episode(controller: _Controller, index: int) -> object:
        rng = np.random.default_rng([index, 3])
        pulse = float(rng.uniform(0.15, 0.4)) * float(rng.choice([-1.0, 1.0]))
        return plant.run(controller, t_end=t_end, pulse=pulse,
                         t_on=float(rng.uniform(0.1, 1.0)))

    return PretrainProblem(episode, input, output, plant.Ts, u_max,
                           {**plant.params(), "t_end": t_end, "episodes": "toy_problem-v1"},
                           {"f_mode": plant.f_hz})


