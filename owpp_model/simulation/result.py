"""What every simulator shares: the controller protocol, the result, the actuation step.

The DampingController protocol (v2, docs/control.md)::

    input: str; output: str; Ts: float
    u_min: float   # controller's own lower output limit (< 0), input units
    u_max: float   # controller's own upper output limit (> 0), input units
    def reset(self) -> None
    def step(self, y: float, omega: float) -> float   # the COMMANDED increment
    def applied(self, u: float) -> None               # the increment that reached the actuator

The simulator clips the command to ``[max(u_min, -down), min(u_max, up)]``
(:func:`owpp_model.model.actuators.increment_range`), records both (``y["u_cmd"]``,
``y["u"]``) and calls ``applied(u)`` right after ``step``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..analysis.eigen import damping_ratio, em_mode
from ..controllers.sampled_loop import delay_samples, sampled_loop
from ..model.actuators import increment_range
from ..model.equilibrium import OperatingPoint
from ..model.linear import LinearModel
from ..model.options import ModelOptions
from ..model.vector_control import VECTOR_SIGNALS
from .exciter import EXCITER_SIGNAL, time_at_limit
from .metrics import response_metrics
from .scenarios import Fault, Scenario, ScenarioError

POLE_SLIP_RAD = math.pi
"""|δ| beyond π (180° from the infinite bus) is loss of synchronism."""
BLOWUP = 1e3

ProgressFn = Callable[[float, np.ndarray, dict[str, np.ndarray]], Any]


class DampingController(Protocol):
    """What the simulator needs of a damping controller (protocol v2, module docstring)."""

    input: str
    output: str
    Ts: float
    u_min: float
    u_max: float

    def reset(self) -> None: ...

    def step(self, y: float, omega: float) -> float: ...

    def applied(self, u: float) -> None: ...


class Cancelled(Exception):
    """Raised inside the loop when the cancel flag is set (the project's one cancellation exception)."""


class ControllerFault(Exception):
    """A controller returned a non-finite command (ends the run with status ``controller_fault``)."""


@dataclass(frozen=True)
class Learning:
    """What an adaptive (neural) controller did during one run: its learning traces and status.

    Attributes
    ----------
    history : dict[str, ndarray]
        One row per controller sample: the keys, shapes and units of
        :attr:`NeuralDampingController.history` (``t``, ``y``, ``omega``,
        ``u``, ``u_applied``, ``omega_hat``, ``e_id``, ``e_co``, ``id_gain``,
        ``in_range`` (K,), ``id_w_out``, ``co_w_out`` (K, hidden)).
    status : str
        The controller's ``status`` at the end (``"ok"``, ``"nan"``, ``"diverged"``).
    message : str
        Its ``fault_message`` (empty while ``status == "ok"``).
    fault_step : int or None
        Sample index at which adaptation stopped.
    """

    history: dict[str, np.ndarray]
    status: str
    message: str
    fault_step: int | None


def learning_of(controller: Any) -> Learning | None:
    """The :class:`Learning` of a controller that keeps a learning history (None otherwise)."""
    hist = getattr(controller, "history", None)
    if not isinstance(hist, dict) or not hasattr(controller, "status"):
        return None
    return Learning(dict(hist), str(controller.status), str(getattr(controller, "fault_message", "")),
                    getattr(controller, "fault_step", None))


@dataclass
class SimResult:
    """A simulated trajectory.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time, s.
    y : dict[str, ndarray]
        Outputs (``delta, omega, Pe, Vt, ...``), the states ``Eq_prime, Efd``,
        ``u`` (the increment that reached the actuator, 0 without a
        controller), ``u_cmd`` (the controller's command before the
        actuator's clip), ``fault`` (1 while a fault is on), ``VB`` (the
        infinite-bus voltage, 0 while it is faulted) and ``Pline`` (the active
        power over X3 into the infinite bus), each shape (n,); with an exciter
        ceiling also ``Efd_limit`` (+1 at Efd_max, -1 at Efd_min, 0 inside); with the
        inverter's current limit ``I2_limit``; under vector control ``M2`` (the converter's
        modulation index), ``M2_limit`` (1 while the converter voltage limit moves a current
        reference), ``chopper`` (the DC chopper's power, pu) and ``P_frt`` (the wind farm's
        power after its fault ride-through, pu).
    status : str
        ``"ok"``, ``"pole_slip"``, ``"diverged"`` (NaN/inf or |x| > 1e3),
        ``"offshore_voltage_collapse"`` (the offshore power flow lost its solution,
        docs/model.md "Offshore side"), ``"dc_voltage_collapse"`` (Vdc fell to zero or below,
        outside the model), ``"unstable"`` (a linear run still growing at its
        end), ``"controller_fault"`` or ``"cancelled"``. Only valid samples are kept:
        the trajectory stops before the first invalid one.
    message : str
    metrics : dict[str, float]
        :func:`owpp_model.simulation.metrics.response_metrics` of a finished run.
    scenario, controller : str
    learning : Learning or None
        The neural controller's learning traces and status over the run
        (copies, taken when the run ended); None for other controllers.
    """

    t: np.ndarray
    y: dict[str, np.ndarray]
    status: str
    message: str
    metrics: dict[str, float] = field(default_factory=dict)
    scenario: str = ""
    controller: str = "none"
    learning: Learning | None = None

    @property
    def u(self) -> np.ndarray:
        """Applied control increment, shape (n,)."""
        return self.y["u"]

    @property
    def u_cmd(self) -> np.ndarray:
        """Commanded control increment, shape (n,)."""
        return self.y["u_cmd"]


class Actuation:
    """One controller acting through one actuator: step, clip to limits and headroom, report back.

    Parameters
    ----------
    controller : DampingController
    op : OperatingPoint
        Gives the actuator's range (:mod:`owpp_model.model.actuators`).
    actuator_limits : bool
        Clip to the actuator's headroom as well as to the controller's own
        limits (default). False keeps only ``[u_min, u_max]``: the
        "no modulation limit" study (``simulate(..., actuator_limits=False)``).

    Notes
    -----
    A controller with a measurement delay ``Td`` (an attribute, a whole number
    ``n`` of samples) receives at sample ``k`` the measurement of sample ``k - n``
    (its output deviation and Δω together, zero before the run starts, as at rest):
    the loop :func:`owpp_model.controllers.sampled_loop.sampled_loop` analyses.

    Legacy (protocol v1) controllers without ``u_min`` get ``-u_max``; without
    ``applied`` they are simply not told the applied value (``hasattr``
    check). Both are accepted only so that v1 controllers keep running until
    they implement v2.
    """

    def __init__(self, controller: DampingController, op: OperatingPoint,
                 actuator_limits: bool = True) -> None:
        self.c = controller
        self.actuator_limits = bool(actuator_limits)
        self.op = op
        self.name = controller.input
        self.u_max = float(controller.u_max)
        self.u_min = float(getattr(controller, "u_min", -self.u_max))   # legacy v1: symmetric
        self._applied = controller.applied if hasattr(controller, "applied") else None  # legacy v1
        self.u_cmd = 0.0
        self.u = 0.0
        self._base = math.nan
        self._range = (-math.inf, math.inf)
        self.n_delay = delay_samples(float(getattr(controller, "Td", 0.0)), float(controller.Ts))
        self._queue: list[tuple[float, float]] = [(0.0, 0.0)] * self.n_delay

    def sample(self, y: float, omega: float, base: float) -> float:
        """Step the controller and return the applied increment (also kept in ``self.u``).

        ``base`` is the input's present value without the controller (op value
        plus scenario steps), which sets the headroom. Raises ControllerFault
        for a non-finite command.
        """
        if base != self._base:   # the range changes only with the base (scenario steps)
            self._base = base
            self._range = (increment_range(self.op, self.name, self.u_min, self.u_max, base)
                           if self.actuator_limits else (self.u_min, self.u_max))
        lo, hi = self._range
        if self.n_delay:
            self._queue.append((y, omega))
            y, omega = self._queue.pop(0)
        cmd = float(self.c.step(y, omega))
        if not math.isfinite(cmd):
            raise ControllerFault(f"controller returned {cmd}")
        u = min(max(cmd, lo), hi)
        if self._applied is not None:
            self._applied(u)
        self.u_cmd, self.u = cmd, u
        return u


def drive(controller: DampingController, y: float, omega: float, lo: float = -math.inf,
          hi: float = math.inf) -> tuple[float, float]:
    """One protocol-v2 sample outside the simulators (a toy plant, a reference integrator).

    Steps the controller, clips its command to its own limits and to ``[lo,
    hi]`` (the actuator's increment range, e.g. from
    :func:`owpp_model.model.actuators.increment_range`), reports the applied value
    with ``applied(u)``.

    Returns
    -------
    (u_cmd, u) : (float, float)
        Commanded and applied increment.
    """
    cmd = float(controller.step(y, omega))
    u_max = float(controller.u_max)
    u_min = float(getattr(controller, "u_min", -u_max))
    u = min(max(cmd, max(u_min, lo)), min(u_max, hi))
    if hasattr(controller, "applied"):
        controller.applied(u)
    return cmd, u


def check_controller(controller: DampingController | None, dt: float, names_in, names_out) -> int:
    """Samples of ``dt`` per controller period (0 without a controller); ValueError for bad names/Ts."""
    if controller is None:
        return 0
    if controller.input not in names_in:
        raise ScenarioError(f"controller input {controller.input!r} is not an input of this model "
                         f"{tuple(names_in)}")
    if controller.output not in names_out:
        raise ScenarioError(f"controller output {controller.output!r} is not an output of this model "
                         f"{tuple(names_out)}")
    ratio = controller.Ts / dt
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9:
        raise ScenarioError(f"controller sample period Ts = {controller.Ts} s must be a multiple of "
                         f"dt = {dt} s")
    return n


def controller_name(controller: DampingController | None) -> str:
    """``"none"`` or ``"Type(output->input)"``."""
    if controller is None:
        return "none"
    return f"{type(controller).__name__}({controller.output}->{controller.input})"


def eigen_damping(lin: LinearModel, controller: DampingController | None) -> dict[str, float]:
    """Closed-loop damping from eigenvalues: ``zeta_em_cl`` (EM mode) and ``zeta_min_cl`` (all modes).

    The loop is the one that runs: the linear model held over the controller's
    ``Ts`` with its discrete realisation and measurement delay
    (:func:`~owpp_model.controllers.sampled_loop.sampled_loop`; lead-lag, PSS);
    without a controller the open loop. NaN for a controller that is not
    linear time-invariant (the neural one).
    """
    if controller is None:
        em, ev = em_mode(lin.A, lin.states.index("delta"), lin.states.index("omega"))
        return {"zeta_em_cl": float(damping_ratio(em)), "zeta_min_cl": float(damping_ratio(ev).min())}
    if not hasattr(controller, "discrete_ss"):
        return {"zeta_em_cl": math.nan, "zeta_min_cl": math.nan}
    loop = sampled_loop(lin, controller)
    return {"zeta_em_cl": loop.zeta_em, "zeta_min_cl": loop.zeta_min}


def eigen_damping_many(lins: list[LinearModel], controllers: list) -> list[dict[str, float]]:
    """:func:`eigen_damping` of many loops (the batched simulator's runs), length S."""
    return [eigen_damping(lin, c) for lin, c in zip(lins, controllers, strict=True)]


def last_event_time(sc: Scenario, f0: float) -> float:
    """End of the last disturbance (a fault's clearing time), s."""
    ends = [e.t + e.duration(f0) if isinstance(e, Fault) else e.t for e in sc.events]
    return max(ends, default=0.0)


def run_metrics(res: SimResult, sc: Scenario, lin: LinearModel,
                controller: DampingController | None,
                damping: dict[str, float] | None = None) -> dict[str, float]:
    """Metrics of a finished run (:func:`owpp_model.simulation.metrics.response_metrics`) plus
    eigenvalue damping.

    ``damping``: the loop's :func:`eigen_damping` when already computed (the batched simulator
    solves them as stacks with :func:`eigen_damping_many`).
    """
    m = response_metrics(res.t, res.y["delta"], res.y["omega"], res.y["u"],
                         last_event_time(sc, lin.op.params.f0), u_cmd=res.y["u_cmd"])
    m["time_at_exciter_limit_s"] = time_at_limit(res.t, res.y.get(EXCITER_SIGNAL))
    m["time_at_current_limit_s"] = time_at_limit(res.t, res.y.get(CURRENT_SIGNAL))
    if MODULATION_SIGNAL in res.y:                  # vector control: its fault ride-through
        m["time_at_modulation_limit_s"] = time_at_limit(res.t, res.y[MODULATION_SIGNAL])
        m["peak_chopper"] = float(np.max(res.y[CHOPPER_SIGNAL])) if len(res.t) else 0.0
    m.update(eigen_damping(lin, controller) if damping is None else damping)
    return m


CURRENT_SIGNAL = "I2_limit"
"""Name of the recorded signal of a run with the inverter current limit: 1 while the limit
clips a current reference, 0 otherwise."""
MODULATION_SIGNAL = "M2_limit"
"""Name of the recorded signal of a vector-control run: 1 while the converter voltage limit
moves a current reference, 0 otherwise (:data:`~owpp_model.model.vector_control.VECTOR_SIGNALS`)."""
CHOPPER_SIGNAL = "chopper"
"""Name of the recorded DC chopper power of a vector-control run, pu."""


def signal_names(o: ModelOptions) -> list[str]:
    """Every signal a nonlinear run records with model options ``o``, in :attr:`SimResult.y` order."""
    extra = ([EXCITER_SIGNAL] if o.exciter_ceiling else []) + (
        [CURRENT_SIGNAL] if o.current_limit else []) + (
        list(VECTOR_SIGNALS) if o.vector_control else [])
    return [*o.outputs(), "Eq_prime", "Efd", "u", "u_cmd", "fault", "VB", "Pline", *extra]


__all__ = ["BLOWUP", "CHOPPER_SIGNAL", "CURRENT_SIGNAL", "MODULATION_SIGNAL", "POLE_SLIP_RAD",
           "Actuation", "Cancelled", "ControllerFault",
           "DampingController", "Learning", "ProgressFn", "SimResult", "check_controller",
           "controller_name", "drive", "learning_of",
           "eigen_damping", "eigen_damping_many", "last_event_time", "run_metrics", "signal_names"]
