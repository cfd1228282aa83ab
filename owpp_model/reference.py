"""Reference integration of the nonlinear model with scipy's solve_ivp.

Used to check the fixed-step simulator (tests, ``benchmarks/accuracy.py``): the
same equations, events, saturation and zero-order-hold controller, integrated
with DOP853 at rtol 1e-11 segment by segment between every controller sample
and event, so no discontinuity lies inside a segment. Slow (about a second for
20 s); not for interactive use.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from .dynamics import derivatives, outputs
from .params import INPUTS
from .scenarios import Step


def with_ctrl(u, name, value):
    """Inputs with the controller's increment added to input ``name``."""
    u = list(u)
    if name:
        u[INPUTS.index(name)] += value
    return u


def clip(u, p):
    """Modulation indices saturated to [0, M_max], as in the simulator."""
    u = list(u)
    u[0] = min(max(u[0], 0.0), p.M_max)
    u[2] = min(max(u[2], 0.0), p.M_max)
    return tuple(u)


def reference(params, op, sc, controller=None):
    """δ and Δω on the simulator's grid, integrated by DOP853 between all breakpoints.

    Parameters
    ----------
    params, op, sc
        ``SystemParams``, ``OperatingPoint``, ``Scenario`` as for ``simulate``.
    controller : DampingController, optional

    Returns
    -------
    t, delta, omega : ndarray, shape (n,)
        Times (s) of the grid points k·dt (plus t_end), δ (rad), Δω (pu).
    """
    p, o = params, op.options
    h = sc.dt
    n = int(math.ceil(sc.t_end / h - 1e-9))
    grid = np.minimum(np.arange(n + 1) * h, sc.t_end)
    acts = []
    for e in sc.events:
        if isinstance(e, Step):
            acts.append((e.t, e))
        else:
            acts += [(e.t, ("on", e.location)), (e.t + e.duration(p.f0), ("off", None))]
    brk = sorted(set(grid.tolist()) | {a[0] for a in acts})
    base = list(op.u0)
    fault = None
    x = op.x0.copy()
    u_ctrl = 0.0
    Ts = controller.Ts if controller else None
    if controller:
        controller.reset()
    out_t, out_d, out_w = [], [], []
    ki = controller and controller.input
    for t0, t1 in zip(brk[:-1], brk[1:], strict=True):
        for ta, act in acts:
            if abs(ta - t0) < 1e-12:
                if isinstance(act, Step):
                    base[INPUTS.index(act.input)] += act.value
                else:
                    fault = act[1] if act[0] == "on" else None
        u = list(base)
        if controller and abs(t0 / Ts - round(t0 / Ts)) < 1e-9:
            y = outputs(tuple(x), clip(with_ctrl(u, ki, u_ctrl), p), p, o, fault)
            u_ctrl = controller.step(y[controller.output] - op.y[controller.output], x[1])
        if controller:
            u = with_ctrl(u, ki, u_ctrl)
        u = list(clip(u, p))
        if any(abs(t0 - g) < 1e-12 for g in grid[-1:]) or abs(t0 / h - round(t0 / h)) < 1e-9:
            out_t.append(t0)
            out_d.append(x[0])
            out_w.append(x[1])
        ut = tuple(u)
        sol = solve_ivp(lambda t, xx, ut=ut, fl=fault: derivatives(tuple(xx), ut, p, o, fl), (t0, t1), x,
                        method="DOP853", rtol=1e-11, atol=1e-12)
        x = sol.y[:, -1]
    out_t.append(brk[-1])
    out_d.append(x[0])
    out_w.append(x[1])
    return np.array(out_t), np.array(out_d), np.array(out_w)


def compare(params, op, sc, controller=None):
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
    from .simulate import simulate

    r = simulate(params, op, sc, controller=controller)
    tr, dr, wr = reference(params, op, sc, controller)
    keep = np.isin(np.round(r.t, 9), np.round(tr, 9))
    t = r.t[keep]
    idx = np.searchsorted(np.round(tr, 9), np.round(t, 9))
    return (float(np.max(np.abs(r.y["delta"][keep] - dr[idx]))),
            float(np.max(np.abs(r.y["omega"][keep] - wr[idx]))), r.status)
