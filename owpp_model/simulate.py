"""Time-domain simulation of the nonlinear and the linearised model.

Nonlinear: fixed-step classical Runge-Kutta (RK4) on the state equations, the
network re-solved at every stage (so through a fault), steps split exactly at
event times, and the damping controller sampled every ``Ts`` with a
zero-order hold. Linear: the linearised plant discretised exactly (ZOH, via
python-control) at the integration step, with the same controller loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from .dynamics import derivatives, network, outputs
from .equilibrium import OperatingPoint
from .linear import LinearModel
from .metrics import response_metrics
from .params import INPUTS, STATES, ModelOptions, SystemParams
from .scenarios import Fault, Scenario, Step

POLE_SLIP_RAD = math.pi
"""|δ| beyond π (180° from the infinite bus) is loss of synchronism."""
BLOWUP = 1e3


class DampingController(Protocol):
    """What the simulator needs of a damping controller (docs/architecture.md)."""

    input: str
    output: str
    Ts: float
    u_max: float

    def reset(self) -> None: ...

    def step(self, y: float, omega: float) -> float: ...


class Cancelled(Exception):
    """Raised inside the loop when the cancel flag is set."""


@dataclass
class SimResult:
    """A simulated trajectory.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time, s.
    y : dict[str, ndarray]
        Outputs (``delta, omega, Pe, Vt, ...``), the states ``Eq_prime, Efd``,
        ``u`` (control signal added to the controller's input, 0 without one)
        and ``fault`` (1 while a fault is on), each shape (n,).
    status : str
        ``"ok"``, ``"pole_slip"``, ``"diverged"`` (NaN/inf or |x| > 1e3),
        ``"controller_fault"`` or ``"cancelled"``. Only valid samples are kept:
        the trajectory stops before the first invalid one.
    message : str
    metrics : dict[str, float]
    scenario, controller : str
    """

    t: np.ndarray
    y: dict[str, np.ndarray]
    status: str
    message: str
    metrics: dict[str, float] = field(default_factory=dict)
    scenario: str = ""
    controller: str = "none"

    @property
    def u(self) -> np.ndarray:
        """Control signal, shape (n,)."""
        return self.y["u"]


ProgressFn = Callable[[float, np.ndarray, dict[str, np.ndarray]], Any]


def _check_controller(controller: DampingController | None, dt: float, names_in, names_out) -> int:
    if controller is None:
        return 0
    if controller.input not in names_in:
        raise ValueError(f"controller input {controller.input!r} is not an input of this model "
                         f"{tuple(names_in)}")
    if controller.output not in names_out:
        raise ValueError(f"controller output {controller.output!r} is not an output of this model "
                         f"{tuple(names_out)}")
    ratio = controller.Ts / dt
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9:
        raise ValueError(f"controller sample period Ts = {controller.Ts} s must be a multiple of "
                         f"dt = {dt} s")
    return n


def _event_times(sc: Scenario, f0: float) -> list[tuple[float, int, Any]]:
    """(time, order, action) sorted; a fault gives an 'on' and an 'off' action."""
    acts: list[tuple[float, int, Any]] = []
    for ev in sc.events:
        if isinstance(ev, Step):
            acts.append((ev.t, 1, ev))
        elif isinstance(ev, Fault):
            acts.append((ev.t, 0, ("on", ev.location)))
            acts.append((ev.t + ev.duration(f0), 0, ("off", ev.location)))
    return sorted(acts, key=lambda a: (a[0], a[1]))


def _controller_name(controller: DampingController | None) -> str:
    if controller is None:
        return "none"
    return f"{type(controller).__name__}({controller.output}->{controller.input})"


def simulate(params: SystemParams, op: OperatingPoint, scenario: Scenario,
             controller: DampingController | None = None, options: ModelOptions | None = None,
             progress: ProgressFn | None = None, cancel: Any = None,
             progress_every: float = 0.25) -> SimResult:
    """Simulate the nonlinear model from an operating point.

    Parameters
    ----------
    params : SystemParams
    op : OperatingPoint
        Initial steady state (also the reference of the controller's signals).
    scenario : Scenario
    controller : DampingController, optional
        Sampled every ``controller.Ts`` with the deviation of its output from
        ``op.y`` and Δω; its (limited) result is held and added to its input.
    options : ModelOptions, optional
        Defaults to ``op.options``.
    progress : callable, optional
        ``progress(fraction, t, y)`` every ``progress_every`` simulated seconds
        with views of everything computed so far (for streaming).
    cancel : object with ``is_set()``, optional
        Checked at each progress interval; a set flag ends the run with status
        ``"cancelled"``.

    Returns
    -------
    SimResult
    """
    p = params
    o = options or op.options
    sc = scenario
    sc.check_faults(p.f0)
    h = sc.dt
    n_per_sample = _check_controller(controller, h, o.inputs(), o.outputs())
    k_ctrl = INPUTS.index(controller.input) if controller else -1
    events = _event_times(sc, p.f0)
    n_steps = int(math.ceil(sc.t_end / h - 1e-9))
    cap = n_steps + 2 * len(events) + 2
    names = [*o.outputs(), "Eq_prime", "Efd", "u", "fault"]
    buf = {k: np.empty(cap) for k in names}
    tbuf = np.empty(cap)
    base = list(op.u0)
    y_ref = op.y[controller.output] if controller else 0.0
    hvdc = o.hvdc
    x = tuple(float(v) for v in op.x0)
    if controller:
        controller.reset()
    fault: str | None = None
    u_ctrl = 0.0
    n_rec = 0
    status, message = "ok", "completed"
    m_max = p.M_max
    f = derivatives

    def inputs_now() -> tuple:
        u = list(base)
        if k_ctrl >= 0:
            u[k_ctrl] += u_ctrl
        if hvdc:
            u[0] = min(max(u[0], 0.0), m_max)
            u[2] = min(max(u[2], 0.0), m_max)
        return tuple(u)

    def record(t: float, x: tuple, u: tuple) -> None:
        nonlocal n_rec
        yv = outputs(x, u, p, o, fault)
        i = n_rec
        tbuf[i] = t
        for k, v in yv.items():
            buf[k][i] = v
        buf["Eq_prime"][i] = x[2]
        buf["Efd"][i] = x[3]
        buf["u"][i] = u_ctrl
        buf["fault"][i] = 1.0 if fault else 0.0
        n_rec += 1

    def rk4(x: tuple, u: tuple, hh: float) -> tuple:
        d, w, e, fd, v = x
        a1, b1, c1, d1, e1 = f(x, u, p, o, fault)
        q = 0.5 * hh
        a2, b2, c2, d2, e2 = f((d + q * a1, w + q * b1, e + q * c1, fd + q * d1, v + q * e1), u, p, o, fault)
        a3, b3, c3, d3, e3 = f((d + q * a2, w + q * b2, e + q * c2, fd + q * d2, v + q * e2), u, p, o, fault)
        a4, b4, c4, d4, e4 = f((d + hh * a3, w + hh * b3, e + hh * c3, fd + hh * d3, v + hh * e3),
                               u, p, o, fault)
        r = hh / 6.0
        return (d + r * (a1 + 2 * (a2 + a3) + a4), w + r * (b1 + 2 * (b2 + b3) + b4),
                e + r * (c1 + 2 * (c2 + c3) + c4), fd + r * (d1 + 2 * (d2 + d3) + d4),
                v + r * (e1 + 2 * (e2 + e3) + e4))

    def apply_events(t: float, ie: int) -> int:
        nonlocal fault
        while ie < len(events) and events[ie][0] <= t + 1e-12:
            act = events[ie][2]
            if isinstance(act, Step):
                base[INPUTS.index(act.input)] += act.value
            elif act[0] == "on":
                fault = act[1]
            else:
                fault = None
            ie += 1
        return ie

    next_progress = progress_every
    ie = apply_events(0.0, 0)
    t = 0.0
    u = inputs_now()
    B = BLOWUP
    try:
        for k in range(n_steps):
            if controller and k % n_per_sample == 0:
                yv = outputs(x, u, p, o, fault)
                u_ctrl = float(controller.step(yv[controller.output] - y_ref, x[1]))
                if not math.isfinite(u_ctrl):
                    status, message = "controller_fault", f"controller returned {u_ctrl} at t = {t:.3f} s"
                    break
                u = inputs_now()
                if hasattr(controller, "applied"):  # protocol v2: what reached the actuator
                    controller.applied(u[k_ctrl] - base[k_ctrl])
            record(t, x, u)
            t_next = min((k + 1) * h, sc.t_end)
            # split the step at events strictly inside it
            while ie < len(events) and events[ie][0] < t_next - 1e-12:
                te = events[ie][0]
                if te > t + 1e-12:
                    x = rk4(x, u, te - t)
                    t = te
                ie = apply_events(t, ie)
                u = inputs_now()
                record(t, x, u)
            x = rk4(x, u, t_next - t)
            t = t_next
            if ie < len(events) and events[ie][0] <= t + 1e-12:
                ie = apply_events(t, ie)
                u = inputs_now()
            d, w, e, fd, v = x
            if not (-B < d < B and -B < w < B and -B < e < B and -B < fd < B and -B < v < B):
                status, message = "diverged", f"the state became non-finite or > {B:g} at t = {t:.3f} s"
                break
            if d > POLE_SLIP_RAD or d < -POLE_SLIP_RAD:
                status = "pole_slip"
                message = f"loss of synchronism: |delta| passed 180 deg at t = {t:.3f} s"
                record(t, x, u)
                break
            if t >= next_progress - 1e-12:
                next_progress += progress_every
                if cancel is not None and cancel.is_set():
                    raise Cancelled
                if progress is not None:
                    progress(t / sc.t_end, tbuf[:n_rec], {kk: vv[:n_rec] for kk, vv in buf.items()})
        else:
            record(t, x, u)
    except Cancelled:
        status, message = "cancelled", f"cancelled at t = {t:.3f} s"
    tt = tbuf[:n_rec].copy()
    yy = {kk: vv[:n_rec].copy() for kk, vv in buf.items()}
    res = SimResult(tt, yy, status, message, scenario=sc.name, controller=_controller_name(controller))
    if progress is not None and status != "cancelled":
        progress(1.0 if status == "ok" else t / sc.t_end, tt, yy)
    if status == "ok":
        res.metrics = _metrics(res, sc, p.f0)
    return res


def _metrics(res: SimResult, sc: Scenario, f0: float) -> dict[str, float]:
    """Metrics of a finished run; the damping estimate uses what follows the last event."""
    ends = [e.t + e.duration(f0) if isinstance(e, Fault) else e.t for e in sc.events]
    return response_metrics(res.t, res.y["delta"], res.y["omega"], res.y["u"], max(ends, default=0.0))


def simulate_linear(lin: LinearModel, scenario: Scenario,
                    controller: DampingController | None = None) -> SimResult:
    """Simulate the linearised model (absolute values y0 + Δy, like :func:`simulate`).

    Parameters
    ----------
    lin : LinearModel
    scenario : Scenario
        Steps only: a fault is not a small disturbance (ValueError).
    controller : DampingController, optional

    Returns
    -------
    SimResult
    """
    import control

    sc = scenario
    if any(isinstance(e, Fault) for e in sc.events):
        raise ValueError("a three-phase fault is not a small disturbance: simulate it with the "
                         "nonlinear model (simulate), not simulate_linear")
    for e in sc.events:
        if e.input not in lin.inputs:
            raise ValueError(f"step input {e.input!r} is not an input of this model {lin.inputs}")
    h = sc.dt
    n_per_sample = _check_controller(controller, h, lin.inputs, lin.outputs)
    for e in sc.events:
        if abs(e.t / h - round(e.t / h)) > 1e-9:
            raise ValueError(f"step at t = {e.t} s is not on the dt = {h} s grid of the linear simulation")
    sysd = control.c2d(control.ss(lin.A, lin.B, lin.C, lin.D), h, method="zoh")
    Ad, Bd = np.asarray(sysd.A), np.asarray(sysd.B)
    C, D = lin.C, lin.D
    n_steps = int(math.ceil(sc.t_end / h - 1e-9))
    nu = len(lin.inputs)
    steps_at: dict[int, np.ndarray] = {}
    for e in sc.events:
        k = int(round(e.t / h))
        steps_at.setdefault(k, np.zeros(nu))[lin.inputs.index(e.input)] += e.value
    op = lin.op
    y0 = np.array([op.y[k] for k in lin.outputs])
    x0 = np.array([op.x[s] for s in lin.states])
    ic = lin.input_index(controller.input) if controller else -1
    jc = lin.output_index(controller.output) if controller else -1
    jw = lin.outputs.index("omega")
    dx = np.zeros(len(lin.states))
    du = np.zeros(nu)
    u_ctrl = 0.0
    if controller:
        controller.reset()
    T = np.arange(n_steps + 1) * h
    T[-1] = min(T[-1], sc.t_end)
    Y = np.empty((n_steps + 1, len(lin.outputs)))
    X = np.empty((n_steps + 1, len(lin.states)))
    U = np.zeros(n_steps + 1)
    status, message = "ok", "completed"
    n = n_steps + 1
    for k in range(n_steps + 1):
        if k in steps_at:
            du = du + steps_at[k]
        dut = du.copy()
        if ic >= 0:
            dut[ic] += u_ctrl
        dy = C @ dx + D @ dut
        if controller and k % n_per_sample == 0 and k < n_steps:
            u_ctrl = float(controller.step(float(dy[jc]), float(dy[jw])))
            if not math.isfinite(u_ctrl):
                status, message, n = "controller_fault", f"controller returned {u_ctrl}", k
                break
            dut = du.copy()
            dut[ic] += u_ctrl
            dy = C @ dx + D @ dut
        Y[k], X[k], U[k] = y0 + dy, x0 + dx, u_ctrl
        if not np.all(np.isfinite(dx)) or np.max(np.abs(dx)) > BLOWUP:
            status, message, n = "diverged", f"the state became non-finite or > {BLOWUP:g}", k
            break
        dx = Ad @ dx + Bd @ dut
    y = {name: Y[:n, j].copy() for j, name in enumerate(lin.outputs)}
    for s in ("Eq_prime", "Efd"):
        y[s] = X[:n, lin.states.index(s)].copy()
    y["u"] = U[:n].copy()
    y["fault"] = np.zeros(n)
    res = SimResult(T[:n].copy(), y, status, message, scenario=sc.name,
                    controller=_controller_name(controller))
    if status == "ok":
        res.metrics = _metrics(res, sc, op.params.f0)
    return res


__all__ = ["DampingController", "SimResult", "simulate", "simulate_linear", "STATES", "network"]
