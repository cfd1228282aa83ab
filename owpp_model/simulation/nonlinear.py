"""Nonlinear time-domain simulation.

Fixed-step classical Runge-Kutta (RK4) on the state equations, the network
re-solved at every stage (so through a fault), steps split exactly at event
times, and the damping controller sampled every ``Ts`` with a zero-order hold
through its actuator (:class:`~owpp_model.simulation.result.Actuation`).

Cost: four network solutions per step (and one per controller sample: a damping controller
measures before its command is applied): a sample's record solves the network
once for the outputs and the derivatives, and those are the next step's first
RK4 stage, as in the batched simulator. A sample is written as one row of a
(samples, 1 + signals) array. Under vector control: four per RK4 sub-step
(:func:`substeps`), one more per step and event for the converter voltage limit (three
where it binds), one per sample for the record.

A run ends ``"ok"``, ``"pole_slip"``, ``"diverged"``, ``"dc_voltage_collapse"`` (Vdc fell
to zero or below, outside the model), ``"offshore_voltage_collapse"`` (the
offshore power flow lost its solution: :class:`~owpp_model.model.network_parts.OffshoreVoltageCollapseError`
raised inside, caught here), ``"controller_fault"`` or ``"cancelled"``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..model.actuators import S_WIND, actuator_range
from ..model.call_forms import require_operating_point, takes_only
from ..model.dynamics import derivatives, evaluate_model, outputs
from ..model.equilibrium import OperatingPoint
from ..model.linear import linearize
from ..model.network_parts import (
    OFFSHORE_COLLAPSE,
    OffshoreVoltageCollapseError,
    infinite_bus_voltage,
    line_power,
)
from ..model.options import ModelOptions, VectorControl
from ..model.params import SystemParams
from ..model.vector_control import (
    at_current_limit,
    clamp_current,
    clamp_modulation,
    gains,
    limited_derivatives,
    outputs_and_signals,
)
from .exciter import at_limit, ceiling, clamp_state, limit_rates, limited
from .result import (
    BLOWUP,
    POLE_SLIP_RAD,
    Actuation,
    Cancelled,
    ControllerFault,
    DampingController,
    ProgressFn,
    SimResult,
    check_controller,
    controller_name,
    learning_of,
    run_metrics,
    signal_names,
)
from .scenarios import Fault, Scenario, ScenarioError, Step


def event_times(sc: Scenario, f0: float) -> list[tuple[float, int, Any]]:
    """(time, order, action) sorted; a fault gives an 'on' and an 'off' action."""
    acts: list[tuple[float, int, Any]] = []
    for ev in sc.events:
        if isinstance(ev, Step):
            acts.append((ev.t, 1, ev))
        elif isinstance(ev, Fault):
            acts.append((ev.t, 0, ("on", ev.location)))
            acts.append((ev.t + ev.duration(f0), 0, ("off", ev.location)))
    return sorted(acts, key=lambda a: (a[0], a[1]))


def rk4(x: tuple, u: tuple, hh: Any, p: SystemParams, o: ModelOptions, fault: Any,
        f: Callable[..., tuple] = derivatives, k1: tuple | None = None) -> tuple:
    """One classical RK4 step of length ``hh`` (s) with inputs ``u`` held.

    ``f(x, u, p, o, fault)`` is the right-hand side: :func:`derivatives` on
    floats for one run; the batched simulator passes its per-scenario-fault
    version over arrays (``hh`` then an array of step lengths, shape (S,)).
    ``k1``, when given, is ``f(x, u, p, o, fault)`` already evaluated.
    """
    d, w, e, fd, v = x
    a1, b1, c1, d1, e1 = f(x, u, p, o, fault) if k1 is None else k1
    q = 0.5 * hh
    a2, b2, c2, d2, e2 = f((d + q * a1, w + q * b1, e + q * c1, fd + q * d1, v + q * e1), u, p, o, fault)
    a3, b3, c3, d3, e3 = f((d + q * a2, w + q * b2, e + q * c2, fd + q * d2, v + q * e2), u, p, o, fault)
    a4, b4, c4, d4, e4 = f((d + hh * a3, w + hh * b3, e + hh * c3, fd + hh * d3, v + hh * e3),
                           u, p, o, fault)
    r = hh / 6.0
    return (d + r * (a1 + 2 * (a2 + a3) + a4), w + r * (b1 + 2 * (b2 + b3) + b4),
            e + r * (c1 + 2 * (c2 + c3) + c4), fd + r * (d1 + 2 * (d2 + d3) + d4),
            v + r * (e1 + 2 * (e2 + e3) + e4))


def rk4_n(x: tuple, u: tuple, hh: Any, p: SystemParams, o: ModelOptions, fault: Any,
          f: Callable[..., tuple] = derivatives) -> tuple:
    """:func:`rk4` for a state vector of any length (the vector-controlled model's 11
    states); the same arithmetic per component."""
    k1 = f(x, u, p, o, fault)
    q = 0.5 * hh
    k2 = f(tuple(a + q * b for a, b in zip(x, k1, strict=True)), u, p, o, fault)
    k3 = f(tuple(a + q * b for a, b in zip(x, k2, strict=True)), u, p, o, fault)
    k4 = f(tuple(a + hh * b for a, b in zip(x, k3, strict=True)), u, p, o, fault)
    r = hh / 6.0
    return tuple(a + r * (b1 + 2 * (b2 + b3) + b4)
                 for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True))


def check_vector_steps(sc: Scenario, o: ModelOptions) -> None:
    """Raise :class:`ScenarioError` for a step on M2 or δ2 under vector control (there the
    inverter's voltage follows from its current controller: they are not inputs)."""
    if not o.vector_control:
        return
    for ev in sc.events:
        if isinstance(ev, Step) and ev.input in ("M2", "delta2"):
            raise ScenarioError(
                f"a step on {ev.input} has no effect under vector control: the inverter's voltage "
                "follows from its current controller; step Pw, Qw, Pm, Vref or Upss instead")


def dc_protection_time_constant(p: SystemParams, o: ModelOptions) -> float:
    """Shortest time constant of the DC link under its chopper and the farm's fault
    ride-through, s (``inf`` without either).

    Both take power out of the link as Vdc rises: at most ``G = P_chopper (1 / ΔV_ch +
    2 / V_ch_full) + S_WIND / ΔV_frt`` pu per pu Vdc (``ΔV``: the width of each band, pu),
    so ``Cdc Vdc dVdc/dt = 1.5 ΔP`` gives ``τ = Cdc V_ch_on / (1.5 G)``: 0.34 ms with the
    base-admittance ``Cdc``, 0.11 s with the paper's.
    """
    vc = o.vector if o.vector is not None else VectorControl()
    G = 0.0
    if vc.P_chopper > 0.0:
        G += vc.P_chopper * (1.0 / (vc.chopper_full - vc.chopper_on) + 2.0 / vc.chopper_full)
    if vc.frt:
        G += S_WIND / (vc.frt_full - vc.frt_on)
    if G == 0.0:
        return math.inf
    v_on = min(vc.chopper_on if vc.P_chopper > 0.0 else math.inf,
               vc.frt_on if vc.frt else math.inf)
    return p.Cdc * v_on * p.Vdc_ref / (1.5 * G / p.Vdc_ref)


def substeps(o: ModelOptions, p: SystemParams | None = None) -> float:
    """Longest RK4 sub-step (s) the model's fastest loop allows: ``inf`` for the open-loop
    converter; under vector control the current loop's ``T_i``, a tenth of the PLL's
    period and twice the DC protection's time constant (RK4 on a lag of time constant T is
    stable up to 2.8 T and, at 2 T, still monotone: its factor 1/3 > 0 against e^-2; without
    ``p`` the DC protection is left out)."""
    if not o.vector_control:
        return math.inf
    vc = o.vector if o.vector is not None else VectorControl()
    h = min(vc.T_i, 0.1 / vc.f_pll)
    return h if p is None else min(h, 2.0 * dc_protection_time_constant(p, o))


class _Run:
    """The state of one nonlinear run (buffers, inputs, events, controller)."""

    def __init__(self, op: OperatingPoint, sc: Scenario, controller: DampingController | None,
                 actuator_limits: bool = True) -> None:
        self.p, self.o, self.op, self.sc = op.params, op.options, op, sc
        self.n_per_sample = check_controller(controller, sc.dt, self.o.inputs(), self.o.outputs())
        self.ctrl = controller
        self.act = Actuation(controller, op, actuator_limits) if controller else None
        self.actuator_limits = bool(actuator_limits)
        self.k_ctrl = self.o.input_vector().index(controller.input) if controller else -1
        self.h_max = substeps(self.o, self.p)
        self.y_ref = op.y[controller.output] if controller else 0.0
        self.events = event_times(sc, self.p.f0)
        self.n_steps = int(math.ceil(sc.t_end / sc.dt - 1e-9))
        cap = self.n_steps + 2 * len(self.events) + 2
        self.ceil = ceiling(self.o)          # the exciter ceiling (lo, hi), or None
        self.I_max = self.o.I_max                  # the inverter current limit, or None
        # the converter voltage limit (vector control): the current kept where M2 <= M_max
        self.mod = self.o.vector_control and gains(self.p, self.o).modulation_limit
        base_rhs = limited_derivatives if self.o.vector_control else derivatives
        self.rhs = base_rhs if self.ceil is None else limited(base_rhs, *self.ceil)
        self.names = signal_names(self.o)
        self.out_names = list(self.o.outputs())
        self.rows = np.empty((cap, 1 + len(self.names)))   # one row per sample: t, then names
        self.base = list(op.u0)
        self.x = tuple(float(v) for v in op.x0)
        self.fault: str | None = None
        self.n_rec = 0
        self.ie = 0
        self.t = 0.0
        # dx/dt at (x, u, fault) as record() found it: the next RK4 step's first stage
        self.k1: tuple[tuple, tuple, str | None, tuple] | None = None
        m2 = (-math.inf, math.inf) if self.o.vector_control else None   # M2 inert there
        self.m_range = ((actuator_range(op, "M1"), m2 or actuator_range(op, "M2")) if self.o.hvdc
                        else None)
        if controller:
            controller.reset()
        self.u = self.inputs_now()

    def inputs_now(self) -> tuple:
        """Inputs: base plus the applied increment, M1/M2 inside their range (HVDC, actuator limits on)."""
        u = list(self.base)
        if self.act is not None:
            u[self.k_ctrl] += self.act.u
        # the modulation indices' range (owpp_model.model.actuators), even without a controller
        if self.o.hvdc and self.actuator_limits:
            (a, b), (c, d) = self.m_range
            u[0] = min(max(u[0], a), b)
            u[2] = min(max(u[2], c), d)
        return tuple(u)

    def record(self) -> None:
        if self.h_max == math.inf:      # one network solve gives the outputs and the next k1
            _n, rates, yv = evaluate_model(self.x, self.u, self.p, self.o, self.fault)
            k1 = rates if self.ceil is None else limit_rates(self.x, rates, *self.ceil)
            self.k1 = (self.x, self.u, self.fault, k1)
        else:      # vector control: the outputs and its own signals from one network solve
            yv, vs = outputs_and_signals(self.x, self.u, self.p, self.o, self.fault)
        act = self.act
        row = [self.t, *[yv[k] for k in self.out_names],       # in signal_names' order
               self.x[2], self.x[3], act.u if act else 0.0, act.u_cmd if act else 0.0,
               1.0 if self.fault else 0.0, infinite_bus_voltage(self.p, self.fault),
               line_power(yv["Pe"], yv.get("Phvdc", 0.0))]
        if self.ceil is not None:
            row.append(at_limit(self.x[3], *self.ceil))
        if self.I_max is not None:
            row.append(at_current_limit(self.x, self.u, self.p, self.o, self.fault))
        if self.o.vector_control:
            row.extend(vs)
        self.rows[self.n_rec] = row
        self.n_rec += 1

    def apply_events(self) -> None:
        """Apply every event due at the present time."""
        ev = self.events
        if not (self.ie < len(ev) and ev[self.ie][0] <= self.t + 1e-12):
            return
        while self.ie < len(ev) and ev[self.ie][0] <= self.t + 1e-12:
            act = ev[self.ie][2]
            if isinstance(act, Step):
                self.base[self.o.input_vector().index(act.input)] += act.value
            else:
                self.fault = act[1] if act[0] == "on" else None
            self.ie += 1
        self.u = self.inputs_now()
        if self.mod:        # a fault's start or end moves the PCC voltage at once
            self.x = clamp_modulation(self.x, self.u, self.p, self.o, self.fault)

    def control(self) -> None:
        yv = outputs(self.x, self.u, self.p, self.o, self.fault)
        c = self.ctrl
        self.act.sample(yv[c.output] - self.y_ref, self.x[1], self.base[self.k_ctrl])
        self.u = self.inputs_now()

    def step(self, hh: float) -> None:
        """One RK4 step of ``hh`` s from the present state (Efd kept inside its ceiling, if any)."""
        if self.h_max == math.inf:
            c = self.k1
            k1 = (c[3] if c is not None and c[0] is self.x and c[1] is self.u
                  and c[2] == self.fault else None)
            x = rk4(self.x, self.u, hh, self.p, self.o, self.fault, self.rhs, k1)
        else:
            n = max(1, math.ceil(hh / self.h_max - 1e-9))
            x = self.x
            for _ in range(n):
                x = rk4_n(x, self.u, hh / n, self.p, self.o, self.fault, self.rhs)
        x = x if self.ceil is None else clamp_state(x, *self.ceil)
        x = clamp_modulation(x, self.u, self.p, self.o, self.fault) if self.mod else x
        self.x = x if self.I_max is None else clamp_current(x, self.I_max)

    def advance(self, k: int) -> None:
        """Integrate from t to the next grid point, splitting at events inside the step."""
        t_next = min((k + 1) * self.sc.dt, self.sc.t_end)
        ev = self.events
        while self.ie < len(ev) and ev[self.ie][0] < t_next - 1e-12:
            te = ev[self.ie][0]
            if te > self.t + 1e-12:
                self.step(te - self.t)
                self.t = te
            self.apply_events()
            self.record()
        self.step(t_next - self.t)
        self.t = t_next
        self.apply_events()

    def check(self) -> tuple[str, str] | None:
        """(status, message) when the state is invalid or out of step, else None."""
        d, w, e, fd, v = self.x[:5]
        B = BLOWUP
        if not (-B < d < B and -B < w < B and -B < e < B and -B < fd < B and -B < v < B
                and all(-B < z < B for z in self.x[5:])):
            return "diverged", f"the state became non-finite or > {B:g} at t = {self.t:.3f} s"
        if self.o.hvdc and not v > 0.0:
            return DC_COLLAPSE, dc_collapse_message(v, self.t)
        if d > POLE_SLIP_RAD or d < -POLE_SLIP_RAD:
            self.record()
            return "pole_slip", f"loss of synchronism: |delta| passed 180 deg at t = {self.t:.3f} s"
        return None

    def views(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        n = self.n_rec
        r = self.rows[:n]
        return r[:, 0], {k: r[:, j] for j, k in enumerate(self.names, start=1)}

    def loop(self, progress: ProgressFn | None, cancel: Any, every: float) -> tuple[str, str]:
        """Run all steps; returns (status, message)."""
        next_progress = every
        self.apply_events()
        for k in range(self.n_steps):
            if self.act is not None and k % self.n_per_sample == 0:
                try:
                    self.control()
                except ControllerFault as exc:
                    return "controller_fault", f"{exc} at t = {self.t:.3f} s"
            self.record()
            self.advance(k)
            bad = self.check()
            if bad is not None:
                return bad
            if self.t >= next_progress - 1e-12:
                next_progress += every
                if cancel is not None and cancel.is_set():
                    return "cancelled", f"cancelled at t = {self.t:.3f} s"
                if progress is not None:
                    progress(self.t / self.sc.t_end, *self.views())
        self.record()
        return "ok", "completed"


DC_COLLAPSE = "dc_voltage_collapse"
"""Status of a run whose DC-link voltage fell to zero or below: the model's equations hold for
Vdc > 0 only (the DC equation divides by it; a real converter's diodes would conduct)."""


def dc_collapse_message(Vdc: float, t: float) -> str:
    """The sentence of a run that ends with status :data:`DC_COLLAPSE`."""
    return (f"DC voltage collapse: the DC-link voltage fell to {Vdc:.3g} pu, outside the model "
            f"(Vdc > 0) at t = {t:.3f} s")


def collapse_message(t: float) -> str:
    """The sentence of a run that ends with status
    :data:`~owpp_model.model.network_parts.OFFSHORE_COLLAPSE`."""
    return ("offshore voltage collapse: the rectifier's AC voltage 0.5 M1 Vdc could no longer "
            "carry the wind farm's power through X1 (the offshore power flow has no solution) "
            f"at t = {t:.3f} s")


@takes_only("simulate(op, scenario, controller=None, *, progress=None, cancel=None, "
            "progress_every=0.25, actuator_limits=True)")
def simulate(op: OperatingPoint, scenario: Scenario, controller: DampingController | None = None, *,
             progress: ProgressFn | None = None, cancel: Any = None, progress_every: float = 0.25,
             actuator_limits: bool = True) -> SimResult:
    """Simulate the nonlinear model from an operating point: ``simulate(op, scenario, controller)``.

    Parameters
    ----------
    op : OperatingPoint
        Initial steady state (also the reference of the controller's signals);
        it carries the params and options. The old form ``simulate(params, op,
        scenario, controller, options)`` was removed: it raises
        :class:`~owpp_model.model.call_forms.CallFormError` (a TypeError) naming this call.
    scenario : Scenario
    controller : DampingController, optional
        Sampled every ``controller.Ts`` with the deviation of its output from
        ``op.y`` and Δω; its command is clipped to its limits and the
        actuator's headroom, held, and added to its input.
    progress : callable, optional
        ``progress(fraction, t, y)`` every ``progress_every`` simulated seconds
        with views of everything computed so far (for streaming).
    cancel : object with ``is_set()``, optional
        Checked at each progress interval; a set flag ends the run with status
        ``"cancelled"``.
    actuator_limits : bool
        True (default): the actuators as they are, the command clipped to the
        headroom of :mod:`owpp_model.model.actuators` and M1/M2 kept in
        ``[M_MIN, M_max]`` even without a controller. False: a study option
        that removes every actuator range (the controller's own ``[u_min,
        u_max]`` stays), e.g. to measure what the modulation limit costs.

    Returns
    -------
    SimResult
    """
    op = require_operating_point(op, "simulate(op, scenario, controller=None)")
    sc = scenario
    sc.check_faults(op.params.f0)
    check_vector_steps(sc, op.options)
    run = _Run(op, sc, controller, actuator_limits)
    try:
        status, message = run.loop(progress, cancel, progress_every)
    except Cancelled:
        status, message = "cancelled", f"cancelled at t = {run.t:.3f} s"
    except OffshoreVoltageCollapseError:
        status, message = OFFSHORE_COLLAPSE, collapse_message(run.t)
    tt, yy = run.views()
    tt, yy = tt.copy(), {k: v.copy() for k, v in yy.items()}
    res = SimResult(tt, yy, status, message, scenario=sc.name, controller=controller_name(controller),
                    learning=learning_of(controller))
    if progress is not None and status != "cancelled":
        progress(1.0 if status == "ok" else run.t / sc.t_end, tt, yy)
    if status == "ok":
        res.metrics = run_metrics(res, sc, linearize(op), controller)
    return res


__all__ = ["DC_COLLAPSE", "collapse_message", "dc_collapse_message", "dc_protection_time_constant",
           "event_times", "rk4", "rk4_n", "simulate", "substeps"]
