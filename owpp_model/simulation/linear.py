"""Time-domain simulation of the linearised model.

The plant is discretised exactly (zero-order hold, via python-control) at the
integration step; the controller loop and the actuator clip are those of the
nonlinear simulator, so the two give the same result shape. A run whose
oscillation is still growing at the end is reported as ``"unstable"``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model.linear import LinearModel
from ..model.network_parts import line_power
from .metrics import growing
from .result import (
    BLOWUP,
    Actuation,
    ControllerFault,
    DampingController,
    SimResult,
    check_controller,
    controller_name,
    learning_of,
    run_metrics,
)
from .scenarios import Fault, Scenario, ScenarioError


def _check_scenario(lin: LinearModel, sc: Scenario) -> None:
    if any(isinstance(e, Fault) for e in sc.events):
        raise ScenarioError("a three-phase fault is not a small disturbance: simulate it with the "
                         "nonlinear model (simulate), not simulate_linear")
    for e in sc.events:
        if e.input not in lin.inputs:
            raise ScenarioError(f"step input {e.input!r} is not an input of this model {lin.inputs}")
        if abs(e.t / sc.dt - round(e.t / sc.dt)) > 1e-9:
            raise ScenarioError(f"step at t = {e.t} s is not on the dt = {sc.dt} s grid of the linear "
                             "simulation")


def _steps(lin: LinearModel, sc: Scenario) -> dict[int, np.ndarray]:
    """Grid index -> input change vector."""
    out: dict[int, np.ndarray] = {}
    for e in sc.events:
        k = int(round(e.t / sc.dt))
        out.setdefault(k, np.zeros(len(lin.inputs)))[lin.inputs.index(e.input)] += e.value
    return out


CANCEL_EVERY = 100
"""Steps between two looks at the cancel flag (1 s of simulated time at dt = 0.01 s)."""


def _loop(lin: LinearModel, sc: Scenario, act: Actuation | None, n_per: int, cancel: Any = None):
    """The ZOH recursion; returns (Y, X, U, Ucmd, n, status, message)."""
    import control

    h = sc.dt
    sysd = control.c2d(control.ss(lin.A, lin.B, lin.C, lin.D), h, method="zoh")
    Ad, Bd, C, D = np.asarray(sysd.A), np.asarray(sysd.B), lin.C, lin.D
    n_steps = int(math.ceil(sc.t_end / h - 1e-9))
    steps_at = _steps(lin, sc)
    op = lin.op
    ic = lin.input_index(act.name) if act else -1
    jc = lin.output_index(act.c.output) if act else -1
    jw = lin.outputs.index("omega")
    dx, du = np.zeros(len(lin.states)), np.zeros(len(lin.inputs))
    Y = np.empty((n_steps + 1, len(lin.outputs)))
    X = np.empty((n_steps + 1, len(lin.states)))
    U, Uc = np.zeros(n_steps + 1), np.zeros(n_steps + 1)
    u_app = 0.0
    for k in range(n_steps + 1):
        if cancel is not None and k % CANCEL_EVERY == 0 and cancel.is_set():
            return Y, X, U, Uc, k, "cancelled", f"cancelled at t = {k * h:.3f} s"
        if k in steps_at:
            du = du + steps_at[k]
        dut = du.copy()
        if act is not None:
            dut[ic] += u_app
            if k % n_per == 0 and k < n_steps:
                dy = C @ dx + D @ dut
                try:
                    u_app = act.sample(float(dy[jc]), float(dy[jw]), op.u[act.name] + du[ic])
                except ControllerFault as exc:
                    return Y, X, U, Uc, k, "controller_fault", str(exc)
                dut = du.copy()
                dut[ic] += u_app
            U[k], Uc[k] = u_app, act.u_cmd
        Y[k], X[k] = C @ dx + D @ dut, dx
        if not np.all(np.isfinite(dx)) or np.max(np.abs(dx)) > BLOWUP:
            return Y, X, U, Uc, k, "diverged", f"the state became non-finite or > {BLOWUP:g}"
        dx = Ad @ dx + Bd @ dut
    return Y, X, U, Uc, n_steps + 1, "ok", "completed"


def simulate_linear(lin: LinearModel, scenario: Scenario,
                    controller: DampingController | None = None, *,
                    actuator_limits: bool = True, cancel: Any = None) -> SimResult:
    """Simulate the linearised model (absolute values y0 + Δy, like :func:`simulate`).

    Parameters
    ----------
    lin : LinearModel
    scenario : Scenario
        Steps only: a fault is not a small disturbance (ValueError).
    controller : DampingController, optional
        Clipped to its limits and the actuator's headroom as in the nonlinear run.
    actuator_limits : bool
        False drops the actuator's headroom clip (the controller's own limits
        stay), as in :func:`owpp_model.simulation.nonlinear.simulate`.
    cancel : object with ``is_set()``, optional
        Checked every :data:`CANCEL_EVERY` steps; a set flag ends the run with
        status ``"cancelled"`` (the samples so far are kept).

    Returns
    -------
    SimResult
        ``status`` is ``"unstable"`` when |Δω| is still growing at the end
        (:func:`owpp_model.simulation.metrics.growing`); metrics are then computed too.
    """
    sc = scenario
    _check_scenario(lin, sc)
    n_per = check_controller(controller, sc.dt, lin.inputs, lin.outputs)
    act = None
    if controller is not None:
        controller.reset()
        act = Actuation(controller, lin.op, actuator_limits)
    Y, X, U, Uc, n, status, message = _loop(lin, sc, act, n_per, cancel)
    op = lin.op
    n_steps = int(math.ceil(sc.t_end / sc.dt - 1e-9))
    T = np.arange(n_steps + 1) * sc.dt
    T[-1] = min(T[-1], sc.t_end)
    y0 = np.array([op.y[k] for k in lin.outputs])
    y = {name: y0[j] + Y[:n, j] for j, name in enumerate(lin.outputs)}
    for s in ("Eq_prime", "Efd"):
        y[s] = op.x[s] + X[:n, lin.states.index(s)]
    y["u"], y["u_cmd"], y["fault"] = U[:n].copy(), Uc[:n].copy(), np.zeros(n)
    y["VB"] = np.full(n, lin.op.params.VB)                   # steps only: the bus is never faulted
    y["Pline"] = line_power(y["Pe"], y.get("Phvdc", 0.0))
    res = SimResult(T[:n].copy(), y, status, message, scenario=sc.name,
                    controller=controller_name(controller), learning=learning_of(controller))
    if status == "ok":
        res.metrics = run_metrics(res, sc, lin, controller)
        if growing(res.t, res.y["omega"]):
            res.status = "unstable"
            res.message = "the oscillation is still growing at the end of the run"
    return res


__all__ = ["simulate_linear"]
