"""Reference integration of the nonlinear model with scipy's solve_ivp (a test oracle).

Used to check the fixed-step simulator (``tests/test_simulate.py``,
``benchmarks/accuracy.py``): the same equations, events, actuator limits
(:mod:`owpp_model.model.actuators`, protocol v2 through
:func:`owpp_model.simulation.result.drive`) and zero-order-hold controller,
integrated with DOP853 at rtol 1e-11 segment by segment between every
controller sample and event, so no discontinuity lies inside a segment. Slow
(about a second for 20 s); not for interactive use.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from ..model.actuators import increment_range
from ..model.dynamics import derivatives, outputs, saturate_modulation
from ..model.equilibrium import OperatingPoint
from ..model.variables import I_DELTA, I_OMEGA, INPUTS
from ..simulation.result import drive
from ..simulation.scenarios import Scenario, Step

__all__ = ["compare", "reference"]


def _with_ctrl(u: list[float], name: str | None, value: float) -> list[float]:
    """Inputs with the controller's increment added to input ``name``."""
    u = list(u)
    if name:
        u[INPUTS.index(name)] += value
    return u


def _actions(sc: Scenario, f0: float) -> list[tuple[float, Any]]:
    """(time, action) of every event: a Step, ("on", location) or ("off", None) of a fault."""
    acts: list[tuple[float, Any]] = []
    for e in sc.events:
        if isinstance(e, Step):
            acts.append((e.t, e))
        else:
            acts += [(e.t, ("on", e.location)), (e.t + e.duration(f0), ("off", None))]
    return acts


def _on_grid(t0: float, h: float, t_end: float) -> bool:
    """Whether t0 is a point k·h of the simulator's output grid (or its end)."""
    return abs(t0 - t_end) < 1e-12 or abs(t0 / h - round(t0 / h)) < 1e-9


def reference(op: OperatingPoint, sc: Scenario, controller: Any = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """δ and Δω on the simulator's grid, integrated by DOP853 between all breakpoints.

    Parameters
    ----------
    op, sc
        ``OperatingPoint`` (it carries the params and options) and ``Scenario``, as for
        ``simulate``.
    controller : DampingController, optional

    Returns
    -------
    t, delta, omega : ndarray, shape (n,)
        Times (s) of the grid points k·dt (plus t_end), δ (rad), Δω (pu).
    """
    p, o, h = op.params, op.options, sc.dt
    grid = np.minimum(np.arange(int(math.ceil(sc.t_end / h - 1e-9)) + 1) * h, sc.t_end)
    grid_end = float(grid[-1])
    acts = _actions(sc, p.f0)
    brk = sorted(set(grid.tolist()) | {a[0] for a in acts})
    base, fault, x, u_ctrl = list(op.u0), None, op.x0.copy(), 0.0
    ki = controller.input if controller else None
    if controller:
        controller.reset()
    # the measurement delay, written out here as a list of the samples not yet delivered
    n_late = int(round(float(getattr(controller, "Td", 0.0)) / controller.Ts)) if controller else 0
    late: list[tuple[float, float]] = [(0.0, 0.0)] * n_late
    out: list[tuple[float, float, float]] = []
    for t0, t1 in zip(brk[:-1], brk[1:], strict=True):
        for ta, act in acts:
            if abs(ta - t0) < 1e-12:
                if isinstance(act, Step):
                    base[INPUTS.index(act.input)] += act.value
                else:
                    fault = act[1] if act[0] == "on" else None
        if controller and abs(t0 / controller.Ts - round(t0 / controller.Ts)) < 1e-9:
            u_now = saturate_modulation(_with_ctrl(base, ki, u_ctrl), p.M_max)
            y = outputs(tuple(x), tuple(u_now), p, o, fault)
            k = INPUTS.index(ki)
            lo, hi = increment_range(op, ki, -math.inf, math.inf, base[k])
            late.append((y[controller.output] - op.y[controller.output], x[I_OMEGA]))
            y_seen, w_seen = late.pop(0)
            _, u_ctrl = drive(controller, y_seen, w_seen, lo, hi)
        ut = tuple(saturate_modulation(_with_ctrl(base, ki, u_ctrl) if controller else base, p.M_max))
        if _on_grid(t0, h, grid_end):
            out.append((t0, x[I_DELTA], x[I_OMEGA]))
        sol = solve_ivp(lambda t, xx, ut=ut, fl=fault: derivatives(tuple(xx), ut, p, o, fl), (t0, t1), x,
                        method="DOP853", rtol=1e-11, atol=1e-12)
        x = sol.y[:, -1]
    out.append((brk[-1], x[I_DELTA], x[I_OMEGA]))
    t, d, w = (np.array(c) for c in zip(*out, strict=True))
    return t, d, w


def compare(op: OperatingPoint, sc: Scenario, controller: Any = None) -> tuple[float, float, str]:
    """Largest difference between :func:`owpp_model.simulate` and :func:`reference`.

    Returns
    -------
    err_delta : float
        max |δ_rk4 - δ_ref| over the common times, rad.
    err_omega : float
        max |Δω_rk4 - Δω_ref|, pu.
    status : str
        Status of the fixed-step run (the comparison covers what it returned).
    """
    from ..simulation.nonlinear import simulate

    r = simulate(op, sc, controller=controller)
    tr, dr, wr = reference(op, sc, controller)
    keep = np.isin(np.round(r.t, 9), np.round(tr, 9))
    t = r.t[keep]
    idx = np.searchsorted(np.round(tr, 9), np.round(t, 9))
    return (float(np.max(np.abs(r.y["delta"][keep] - dr[idx]))),
            float(np.max(np.abs(r.y["omega"][keep] - wr[idx]))), r.status)
