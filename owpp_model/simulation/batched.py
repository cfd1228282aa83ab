"""Batched nonlinear simulation: many scenarios advanced by one integrator.

The single-run simulator (:mod:`owpp_model.simulation.nonlinear`) vectorised
over scenarios: the same RK4 step (:func:`~owpp_model.simulation.nonlinear.rk4`)
on arrays of shape (S,), the same right-hand side
(:func:`owpp_model.model.dynamics.derivatives` with ``xp=numpy``), the same event
splitting, controller sampling, actuator clipping, recording and stopping
rules, each applied per scenario. A fault is per scenario: every stage is
evaluated once per fault state present in the batch (no fault, PCC, infinite
bus) and each scenario takes its own. A scenario that slips a pole, diverges
or whose controller fails stops (keeps its status and its trace up to there)
and leaves the batch; the others go on. Each run agrees with
``simulate(op, scenario, controller)`` bit for bit on this machine (the same
floating-point operations in the same order; numpy's and ``math``'s sin, cos
and sqrt agree here), at worst to rounding elsewhere (tests/test_batched.py).
Neural controllers are batched too, bit for bit as well
(:mod:`owpp_model.controllers.neural.batched`, tests/test_batched_neural.py).

Cost (benchmarks/bench_batched.py): four network solutions per step for the
whole batch (the record's solve is the next step's first RK4 stage), and the
traces themselves, 17 signals (18 with an exciter ceiling; under vector control the
outputs I2 and vq_pll and the four of ``VECTOR_SIGNALS`` more) x 8 B per sample and run
(``signals=`` keeps fewer); a neural run adds its learning trace, (10 + 2 hidden) x 8 B
per controller sample (benchmarks/bench_batched_neural.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..model.actuators import actuator_range
from ..model.dynamics import collapsed, evaluate_model
from ..model.equilibrium import OperatingPoint
from ..model.network_parts import OFFSHORE_COLLAPSE, infinite_bus_voltage
from ..model.variables import INPUTS
from ..model.vector_control import (
    at_current_limit,
    clamp_current,
    clamp_modulation,
    gains,
    vector_signals,
)
from .batched_controllers import BatchActuation, UnsupportedBatchControllerError, check_controllers
from .batched_faults import FAULT_OF, Faults, rhs, rhs_current_limited
from .batched_result import BatchInputError, BatchResult, add_metrics, check_batch, record_signals
from .exciter import at_limit, ceiling, clamp_state, limit_rates, limited
from .nonlinear import (
    DC_COLLAPSE,
    check_vector_steps,
    collapse_message,
    dc_collapse_message,
    event_times,
    rk4,
    rk4_n,
    substeps,
)
from .result import (
    BLOWUP,
    POLE_SLIP_RAD,
    Cancelled,
    SimResult,
    check_controller,
    controller_name,
    signal_names,
)
from .scenarios import Scenario, Step


class _Batch:
    """The state of S runs advanced together (live scenarios only; stopped ones leave)."""

    def __init__(self, ops: list[OperatingPoint], scs: list[Scenario], ctrls: list,
                 actuator_limits: bool, signals: list[str], learning: bool = True) -> None:
        self.p, self.o, sc = ops[0].params, ops[0].options, scs[0]
        self.dt, self.t_end = sc.dt, sc.t_end
        self.limits = bool(actuator_limits) and self.o.hvdc
        self.ceil = ceiling(self.o)          # the exciter ceiling (lo, hi), or None
        self.I_max = self.o.I_max              # the inverter current limit, or None
        self.mod = self.o.vector_control and gains(self.p, self.o).modulation_limit
        self.h_max = substeps(self.o, self.p)  # RK4 sub-steps of the vector control, or inf
        base_rhs = rhs_current_limited if self.o.vector_control else rhs
        self.rhs = self._flagged(base_rhs if self.ceil is None else limited(base_rhs, *self.ceil, np))
        self._active: Any = True               # the rows whose evaluations count (see _flagged)
        self._bad = np.zeros(len(ops), dtype=bool)
        S = len(ops)
        self.events = [event_times(s, self.p.f0) for s in scs]
        E = max(len(e) for e in self.events)
        self.ev_t = np.full((S, E + 1), math.inf)
        for s, ev in enumerate(self.events):
            self.ev_t[s, :len(ev)] = [a[0] for a in ev]
        self.n_steps = int(math.ceil(self.t_end / self.dt - 1e-9))
        self.names = signals
        self.pick = [signal_names(self.o).index(n) for n in signals]
        cap = self.n_steps + 2 * E + 2
        self.buf = np.empty((cap, S, len(self.names)))   # sample-major: a record is one block
        self.tbuf = np.empty((cap, S))
        self.n_rec = np.zeros(S, dtype=int)
        self.status, self.message = ["running"] * S, [""] * S
        nps = [check_controller(c, self.dt, self.o.inputs(), self.o.outputs()) for c in ctrls]
        self.act = BatchActuation(ctrls, ops, nps, actuator_limits, self.n_steps + 1 if learning else 0)
        self.live = np.arange(S)
        X = np.array([op.x0 for op in ops]).T
        self.x = tuple(X[i].copy() for i in range(X.shape[0]))
        self.base = np.array([op.u0 for op in ops]).T.copy()     # (10, S)
        self.ie = np.zeros(S, dtype=int)
        self.nxt = self.ev_t[:, 0].copy()
        self.t = np.zeros(S)
        self.faults = Faults(np.zeros(S, dtype=int))
        self.k1: tuple | None = None        # derivatives at the present (x, U, faults), when known
        if self.o.hvdc:       # the modulation indices' range depends on the params only
            m2 = (-math.inf, math.inf) if self.o.vector_control else actuator_range(ops[0], "M2")
            self.m_range = (actuator_range(ops[0], "M1"), m2)
        self._set_y_sources()
        self.U = self.inputs_now()

    def _flagged(self, f: Callable[..., tuple]) -> Callable[..., tuple]:
        """``f`` noting in ``self._bad`` the rows (among ``self._active``) whose offshore power
        flow has no solution at the stage evaluated: where ``simulate`` gets
        :class:`~owpp_model.model.network_parts.OffshoreVoltageCollapseError` from the same evaluation."""
        def rhs_flagged(x: tuple, u: tuple, p: Any, o: Any, faults: Faults) -> tuple:
            self._bad |= self._active & collapsed(x, u, p, o, np)
            return f(x, u, p, o, faults)
        return rhs_flagged

    def _collapse(self, rows: np.ndarray) -> None:
        """End the live scenarios ``rows`` (local indices) with the offshore collapse status at
        their present time."""
        self.stop(rows, OFFSHORE_COLLAPSE, [collapse_message(float(self.t[r])) for r in rows])

    def _drop_collapsed(self, mask: np.ndarray) -> np.ndarray:
        """Stop the live scenarios in ``mask`` whose offshore power flow has no solution at the
        present state and inputs; returns the mask of the others, re-indexed."""
        bad = mask & collapsed(self.x, tuple(self.U), self.p, self.o, np)
        if not bad.any():
            return mask
        keep = ~bad
        self._collapse(np.nonzero(bad)[0])
        return mask[keep]

    # -- inputs, outputs, records ------------------------------------------------------------
    def inputs_now(self) -> np.ndarray:
        """Inputs (10, S): base plus the applied increments, M1/M2 kept in their range."""
        U = self.base.copy()
        self.act.add_to(U)
        if self.limits:
            (a, b), (c, d) = self.m_range
            U[0] = np.minimum(np.maximum(U[0], a), b)
            U[2] = np.minimum(np.maximum(U[2], c), d)
        return U

    def outputs(self) -> dict[str, np.ndarray]:
        """:func:`owpp_model.model.dynamics.outputs` of every live scenario, each with its own fault.

        The same network solve gives the derivatives, kept as the next RK4 step's first stage.
        """
        x, u, p, o = self.x, tuple(self.U), self.p, self.o
        rates, y = self.faults.over(lambda f: evaluate_model(x, u, p, o, f, np)[1:])
        self.k1 = rates if self.ceil is None else limit_rates(x, rates, *self.ceil, np)
        return y

    def record(self, rows: np.ndarray | None = None) -> None:
        """Append the present sample of the live scenarios ``rows`` (local indices; all if None);
        a scenario whose offshore power flow has no solution stops instead."""
        want = np.ones(len(self.live), dtype=bool)
        if rows is not None:
            want[:] = False
            want[rows] = True
        left = self._drop_collapsed(want)
        if len(left) != len(want):
            rows = None if rows is None else np.nonzero(left)[0]
        if len(self.live) == 0 or (rows is not None and rows.size == 0):
            return
        y = self.outputs()
        fault = (self.faults.codes != 0).astype(float)
        vb = np.where(self.faults.codes == FAULT_OF.index("infinite_bus"),
                      infinite_bus_voltage(self.p, "infinite_bus"), infinite_bus_voltage(self.p, None))
        pline = y["Pe"] + (y["Phvdc"] if "Phvdc" in y else 0.0)
        every = [*y.values(), self.x[2], self.x[3], self.act.u, self.act.u_cmd, fault, vb, pline]
        if self.ceil is not None:
            every.append(at_limit(self.x[3], *self.ceil))
        if self.I_max is not None:
            x, u, p, o = self.x, tuple(self.U), self.p, self.o
            every.append(self.faults.over(lambda f: at_current_limit(x, u, p, o, f, np)))
        if self.o.vector_control:
            x, u, p, o = self.x, tuple(self.U), self.p, self.o
            every.extend(self.faults.over(lambda f: vector_signals(x, u, p, o, f, np)))
        vals = np.stack([every[i] for i in self.pick], axis=1)
        ids = self.live if rows is None else self.live[rows]
        if rows is not None:
            vals = vals[rows]
        idx = self.n_rec[ids]
        self.buf[idx, ids] = vals
        self.tbuf[idx, ids] = self.t if rows is None else self.t[rows]
        self.n_rec[ids] += 1

    # -- events ------------------------------------------------------------------------------
    def apply_events(self, rows: np.ndarray) -> None:
        """Apply every event due at each scenario's present time (local indices ``rows``)."""
        rows = rows[self.nxt[rows] <= self.t[rows] + 1e-12]
        if rows.size == 0:
            return
        codes = self.faults.codes.copy()
        for r in rows:
            s, tr = self.live[r], self.t[r]
            ev = self.events[s]
            while self.ie[r] < len(ev) and ev[self.ie[r]][0] <= tr + 1e-12:
                act = ev[self.ie[r]][2]
                if isinstance(act, Step):
                    self.base[INPUTS.index(act.input), r] += act.value
                else:
                    codes[r] = FAULT_OF.index(act[1]) if act[0] == "on" else 0
                self.ie[r] += 1
            self.nxt[r] = self.ev_t[s, self.ie[r]]
        self.faults = Faults(codes)
        self.U = self.inputs_now()
        self.k1 = None
        if self.mod:        # as simulate(), on the runs with an event now (a collapsed one is
            mask = np.zeros(len(self.live), dtype=bool)     # stopped by the next record)
            mask[rows] = True
            mask &= ~collapsed(self.x, tuple(self.U), self.p, self.o, np)
            self.x = self._clamp_modulation(self.x, mask)

    # -- one step ----------------------------------------------------------------------------
    def _set_y_sources(self) -> None:
        """Per measured signal, the live scenarios whose controller measures it."""
        names = self.act.output
        self.y_groups = [(n, np.array([m == n for m in names])) for n in sorted(set(names) - {""})]

    def control(self, k: int) -> None:
        """Sample the controllers due at step ``k``; a non-finite command stops that run."""
        mask = self.act.due(k)
        if not mask.any():
            return
        if self._drop_collapsed(mask).size != mask.size:    # simulate() solves the network here
            mask = self.act.due(k)
            if not mask.any():
                return
        states = {"delta": self.x[0], "omega": self.x[1], "Vdc": self.x[4]}   # outputs that are states
        need = [n for n, m in self.y_groups if n not in states and (m & mask).any()]
        out = self.outputs() if need else {}
        y = np.zeros(len(self.live))
        for n, m in self.y_groups:
            y = np.where(m, states[n] if n in states else out[n], y)
        bad = self.act.sample(y, self.x[1], self.base, mask, k)
        self.U = self.inputs_now()
        self.k1 = None
        if bad.any():
            rows = np.nonzero(bad)[0]
            self.stop(rows, "controller_fault",
                      [f"controller returned {float(self.act.u_cmd[r])} at t = {self.t[r]:.3f} s"
                       for r in rows])

    def _rk4(self, hh: np.ndarray, active: Any = True) -> tuple:
        """One RK4 step of lengths ``hh`` (S,) from the present state (x itself is not changed),
        Efd kept inside its ceiling, if any; ``self._bad`` then marks the rows among ``active``
        (those ``simulate`` would step) whose offshore power flow lost its solution."""
        self._bad = np.zeros(len(self.live), dtype=bool)
        if self.h_max == math.inf:
            self._active = active
            x = rk4(self.x, tuple(self.U), hh, self.p, self.o, self.faults, self.rhs, self.k1)
        else:   # each run its own number of sub-steps, as simulate() takes them
            n = np.maximum(1, np.ceil(hh / self.h_max - 1e-9))
            x, u, h = self.x, tuple(self.U), hh / n
            for j in range(int(n.max())):
                self._active = active & (j < n)
                xn = rk4_n(x, u, h, self.p, self.o, self.faults, self.rhs)
                x = tuple(np.where(j < n, a, b) for a, b in zip(xn, x, strict=True))
        self._active = True
        x = x if self.ceil is None else clamp_state(x, *self.ceil, np)
        if self.mod:      # simulate() solves the network at the new state here
            self._bad |= active & collapsed(x, tuple(self.U), self.p, self.o, np)
            x = self._clamp_modulation(x, ~self._bad)
        return x if self.I_max is None else clamp_current(x, self.I_max, np)

    def _clamp_modulation(self, x: tuple, mask: np.ndarray) -> tuple:
        """``x`` with the current of the runs in ``mask`` moved onto the converter voltage
        limit (:func:`~owpp_model.model.vector_control.clamp_modulation`, each with its fault)."""
        u, p, o = tuple(self.U), self.p, self.o
        xc = self.faults.over(lambda f: clamp_modulation(x, u, p, o, f, np))
        return tuple(np.where(mask, a, b) for a, b in zip(xc, x, strict=True))

    def advance(self, k: int) -> None:
        """Integrate every live scenario to the next grid point, splitting at its own events."""
        if self.live.size == 0:     # all stopped at this step's sample (controller, collapse)
            return
        t_next = min((k + 1) * self.dt, self.t_end)
        while True:
            due = self.nxt < t_next - 1e-12
            if not due.any():
                break
            te = np.where(due, self.nxt, self.t)
            move = due & (te > self.t + 1e-12)
            if move.any():
                xn = self._rk4(np.where(move, te - self.t, 0.0), move)
                if self._bad.any():
                    keep = ~self._bad
                    self._collapse(np.nonzero(self._bad)[0])
                    xn = tuple(a[keep] for a in xn)
                    due, te, move = due[keep], te[keep], move[keep]
                    if self.live.size == 0:
                        return
                self.x = tuple(np.where(move, a, b) for a, b in zip(xn, self.x, strict=True))
                self.t = np.where(move, te, self.t)
                self.k1 = None
            rows = np.nonzero(due)[0]
            self.apply_events(rows)
            self.record(rows)
        x = self._rk4(t_next - self.t)
        if self._bad.any():
            keep = ~self._bad
            self._collapse(np.nonzero(self._bad)[0])
            x = tuple(a[keep] for a in x)
        self.x = x
        self.t = np.full(len(self.live), t_next)
        self.k1 = None
        self.apply_events(np.arange(len(self.live)))

    def check(self) -> None:
        """Stop the scenarios whose state is invalid (diverged) or out of step (pole slip)."""
        B = BLOWUP
        ok = np.abs(self.x[0]) < B                  # as -B < v < B (False for NaN)
        for v in self.x[1:]:
            ok &= np.abs(v) < B
        d = self.x[0]
        dcc = ok & ~(self.x[4] > 0.0) if self.o.hvdc else np.zeros_like(ok)   # Vdc <= 0
        ok &= ~dcc
        slip = ok & ((d > POLE_SLIP_RAD) | (d < -POLE_SLIP_RAD))
        col = slip & collapsed(self.x, tuple(self.U), self.p, self.o, np) if slip.any() else slip
        if slip.any():          # simulate() records the slipped state (its record may collapse)
            rows = np.nonzero(slip & ~col)[0]
            if rows.size:
                self.record(rows)
        dead = ~ok | slip | dcc
        if not dead.any():
            return
        for r in np.nonzero(dead)[0]:
            s, t = self.live[r], self.t[r]
            self.status[s], self.message[s] = (
                (DC_COLLAPSE, dc_collapse_message(float(self.x[4][r]), float(t))) if dcc[r] else
                (OFFSHORE_COLLAPSE, collapse_message(float(t))) if col[r] else
                ("pole_slip", f"loss of synchronism: |delta| passed 180 deg at t = {t:.3f} s")
                if slip[r] else ("diverged", f"the state became non-finite or > {B:g} at t = {t:.3f} s"))
        self.keep(np.nonzero(~dead)[0])

    def stop(self, rows: np.ndarray, status: str, messages: Sequence[str]) -> None:
        """End the runs of the live scenarios ``rows`` with ``status``."""
        for r, msg in zip(rows, messages, strict=True):
            self.status[self.live[r]], self.message[self.live[r]] = status, msg
        keep = np.ones(len(self.live), dtype=bool)
        keep[rows] = False
        self.keep(np.nonzero(keep)[0])

    def keep(self, rows: np.ndarray) -> None:
        """Keep only the live scenarios ``rows`` (local indices), in order."""
        self.live = self.live[rows]
        self.x = tuple(v[rows] for v in self.x)
        self.base, self.U = self.base[:, rows], self.U[:, rows]
        self.ie, self.nxt, self.t = self.ie[rows], self.nxt[rows], self.t[rows]
        self.faults = Faults(self.faults.codes[rows])
        self.act.keep(rows)
        self._set_y_sources()
        self.k1 = None

    # -- the run -----------------------------------------------------------------------------
    def loop(self, progress: Callable[[float], Any] | None, cancel: Any, every: float) -> None:
        """All steps of all scenarios; sets each one's status and message."""
        next_progress = every
        self.apply_events(np.arange(len(self.live)))
        with np.errstate(all="ignore"):
            for k in range(self.n_steps):
                if self.live.size == 0:
                    break
                self.control(k)
                self.record()
                self.advance(k)
                self.check()
                t = min((k + 1) * self.dt, self.t_end)
                if t >= next_progress - 1e-12:
                    next_progress += every
                    if cancel is not None and cancel.is_set():
                        self.stop(np.arange(len(self.live)), "cancelled",
                                  [f"cancelled at t = {t:.3f} s"] * len(self.live))
                        return
                    if progress is not None and not self._report(progress, t / self.t_end, t):
                        return
            if self.live.size:
                self.record()
                self.stop(np.arange(len(self.live)), "ok", ["completed"] * len(self.live))
        if progress is not None:
            self._report(progress, 1.0, self.t_end)

    def _report(self, progress: Callable[[float], Any], fraction: float, t: float) -> bool:
        """Call ``progress(fraction)``; False (the runs still going cancelled) if it raised Cancelled."""
        try:
            progress(fraction)
        except Cancelled:
            self.stop(np.arange(len(self.live)), "cancelled",
                      [f"cancelled at t = {t:.3f} s"] * len(self.live))
            return False
        return True


def simulate_batch(ops: OperatingPoint | Sequence[OperatingPoint],
                   scenarios: Scenario | Sequence[Scenario],
                   controllers: Any = None, *, actuator_limits: bool = True,
                   metrics: bool = True, signals: Sequence[str] | None = None, cancel: Any = None,
                   progress: Callable[[float], Any] | None = None,
                   progress_every: float = 0.25, learning: bool = True) -> BatchResult:
    """Simulate S nonlinear runs in one integrator call.

    Run ``k`` is ``simulate(ops[k], scenarios[k], controllers[k])``: the same
    samples, statuses, messages and metrics (to rounding; tests/test_batched.py
    finds them equal bit for bit on this machine).

    Parameters
    ----------
    ops : OperatingPoint or sequence of S
        Initial steady states (each also its controller's reference). All must
        share one ``params`` and one ``options`` (one model); the operating
        conditions may differ.
    scenarios : Scenario or sequence of S
        Disturbances per run (steps, faults of any location, start and
        duration). All share ``dt`` and ``t_end`` (s).
    controllers : LeadLagController, PSSController, NeuralDampingController, None, or a list/tuple of S
        Each run's damping controller (None: none), mixed freely; each may
        have its own input, output, parameters, order and ``Ts`` (a multiple
        of ``dt``). A single item (not a list or tuple) is used for every run.
        The objects are read, never stepped or reset: each run starts from its
        controller's reset state, as ``simulate`` does (a neural controller
        from its baseline weights), so one object may serve many runs. Neural
        controllers are grouped by structure (sizes, optimiser, ``Ts``), each
        group stepped by one
        :class:`~owpp_model.controllers.neural.batched.NeuralBatch`; their
        learning traces and status are :attr:`BatchResult.learning`.
    actuator_limits : bool
        As in :func:`owpp_model.simulate`: the command clipped to the
        actuator's headroom and M1/M2 kept in range (True, default), or only
        the controller's own limits.
    metrics : bool
        Compute each finished run's :attr:`SimResult.metrics` as ``simulate``
        does (one linearisation and one closed-loop eigenvalue problem per run,
        about 1 ms each); False leaves them empty.
    signals : sequence of str, optional
        Record only these signals (names of :attr:`SimResult.y`; with
        ``metrics`` also ``delta, omega, u, u_cmd``), to save memory: all of
        them take 8 B x 17 x 2,000 samples = 0.27 MB per 20 s run.
    cancel : object with ``is_set()``, optional
        Checked every ``progress_every`` simulated seconds; when set, the runs
        still going end with status ``"cancelled"``.
    progress : callable, optional
        ``progress(fraction)`` at the same instants (fraction of ``t_end``)
        and once at the end; raising :class:`~owpp_model.simulation.result.Cancelled`
        in it cancels as ``cancel`` does.
    learning : bool
        Keep each neural run's learning traces (default); False keeps only
        the controllers' status (:attr:`Learning.history` empty), which saves
        (10 + 2 hidden) x 8 B per controller sample and neural run.

    Returns
    -------
    BatchResult
        Traces as padded arrays (S, n) with each run's length, statuses,
        messages, metrics; ``result.run(k)`` is run ``k`` as a :class:`SimResult`.

    Raises
    ------
    BatchInputError
        (a ValueError) for sequences of different lengths, an empty batch,
        operating points of different models, scenarios with different
        ``dt``/``t_end``, or an unknown signal name.
    UnsupportedBatchControllerError
        (a ValueError) for a controller other than a lead-lag, a PSS or a
        neural controller with the numpy backend and the SGD or Adam optimiser.
    ScenarioError
        As ``simulate`` raises it (faults that overlap or outlast the run, a
        controller whose names or ``Ts`` do not fit).

    Notes
    -----
    Where the offshore power flow loses its solution (e.g. a DC link that
    drifts down at Pw = 0 under the open-loop converter, or a wild controller
    without actuator limits), the run ends with status ``"offshore_voltage_collapse"``
    at the same instant and with the same sentence as ``simulate``; the others are
    not affected.
    """
    ops_l, scs_l, ctrls_l = check_batch(ops, scenarios, controllers)
    check_controllers(ctrls_l)            # refuses other controller types before any work
    for sc in scs_l:
        sc.check_faults(ops_l[0].params.f0)
        check_vector_steps(sc, ops_l[0].options)
    run = _Batch(ops_l, scs_l, ctrls_l, actuator_limits, record_signals(ops_l[0].options, signals, metrics),
                 learning)
    run.loop(progress, cancel, progress_every)
    res = BatchResult(run.tbuf.T, {n: run.buf[:, :, j].T for j, n in enumerate(run.names)},
                      run.n_rec.copy(),
                      run.status, run.message, [sc.name for sc in scs_l],
                      [controller_name(c) for c in ctrls_l], learning=run.act.neural.learning())
    if metrics:
        add_metrics(res, ops_l, scs_l, ctrls_l)
    return res


__all__ = ["BatchInputError", "BatchResult", "SimResult", "UnsupportedBatchControllerError",
           "simulate_batch"]
