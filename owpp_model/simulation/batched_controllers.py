"""Lead-lag and PSS controllers batched over scenarios, and their actuation.

:class:`LeadLagBatch` steps S discrete lead-lags (each with its own
parameters, structure and limits) with one set of array operations, using the
Tustin matrices each :class:`~owpp_model.controllers.lead_lag.controller.LeadLagController`
computed for itself, the same summation order as its ``step`` and the same
back-calculation anti-windup as its ``applied``; a PSS is a lead-lag on Upss.
:class:`BatchActuation` is the batched :class:`~owpp_model.simulation.result.Actuation`:
the command clipped to the controller's own limits and the actuator's headroom
(:func:`owpp_model.model.actuators.increment_range`), recomputed when the input's
base value changes. Scenarios without a controller carry zeros and are never
sampled. Neural controllers are stepped by
:class:`~owpp_model.simulation.batched_neural.NeuralRows` (grouped by
structure, each group a :class:`~owpp_model.controllers.neural.batched.NeuralBatch`)
and are inert rows of the lead-lag batch; one batch may mix all of them.
Array shapes: ``(S,)`` per scenario; controller states ``(n, S)``, ``n`` the
largest lead-lag order in the batch (smaller ones padded with zeros).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..controllers.lead_lag.controller import LeadLagController
from ..controllers.sampled_loop import delay_samples
from ..model.actuators import increment_range
from ..model.equilibrium import OperatingPoint
from ..model.variables import INPUTS
from .batched_neural import NeuralRows, is_neural


class UnsupportedBatchControllerError(ValueError):
    """A controller the batched simulator cannot step (it steps lead-lag, PSS and neural ones)."""


def batch_refusal(controller: object) -> str | None:
    """Why the batched simulator cannot step ``controller`` (a sentence), or None if it can.

    It steps None, a :class:`LeadLagController` (a PSS is one) and a
    :class:`~owpp_model.controllers.neural.adaptive.NeuralDampingController`
    with the numpy backend and the SGD or Adam optimiser.
    """
    if controller is None or isinstance(controller, LeadLagController):
        return None
    if is_neural(controller):
        from ..controllers.neural.batched import NeuralBatchError, check_batchable

        try:
            check_batchable(controller)
        except NeuralBatchError as exc:
            return str(exc)
        return None
    return (f"the batched simulator steps lead-lag, PSS and neural controllers only, got a "
            f"{type(controller).__name__}; simulate it with owpp_model.simulate one run at a time")


def check_controllers(controllers: Sequence[object]) -> None:
    """Raise :class:`UnsupportedBatchControllerError` for the first controller the batch cannot step."""
    for k, c in enumerate(controllers):
        why = batch_refusal(c)
        if why is not None:
            raise UnsupportedBatchControllerError(f"controllers[{k}]: {why}")


class LeadLagBatch:
    """S discrete lead-lag controllers stepped together (``None`` entries are inert rows).

    Parameters
    ----------
    controllers : sequence of LeadLagController or None, length S
        Read, never modified (their own ``reset``/``step`` state is untouched).
        (:class:`BatchActuation` passes None for its neural rows.)
    """

    def __init__(self, controllers: Sequence[LeadLagController | None]) -> None:
        S = len(controllers)
        for c in controllers:
            if c is not None and not isinstance(c, LeadLagController):
                raise UnsupportedBatchControllerError(
                    f"the batched simulator steps lead-lag and PSS controllers only, got a "
                    f"{type(c).__name__}; simulate it with owpp_model.simulate one run at a time")
        ss = [None if c is None else c.discrete_ss() for c in controllers]
        n = max((d[1].size for d in ss if d is not None), default=1)
        self.Ad = np.zeros((n, n, S))
        self.Bd = np.zeros((n, S))
        self.Cd = np.zeros((n, S))
        self.Dd = np.zeros(S)
        self.K = np.ones(S)
        self.gain = np.zeros(S)        # anti-windup: min(Ts/Tt, 1), 0 where it is off
        self.unrolled = np.zeros(S, dtype=bool)   # order 3: the controller's unrolled sum order
        for s, (c, d) in enumerate(zip(controllers, ss, strict=True)):
            if c is None:
                continue
            m = d[1].size
            self.Ad[:m, :m, s], self.Bd[:m, s], self.Cd[:m, s], self.Dd[s] = d
            self.K[s] = c.K if c.K != 0.0 else 1.0
            self.gain[s] = min(c.Ts / c.Tt, 1.0) if (c.anti_windup and c.K != 0.0) else 0.0
            self.unrolled[s] = m == 3
        self.any_unrolled = bool(self.unrolled.any())
        self.all_unrolled = bool(self.unrolled.all())
        self.reset()

    def reset(self) -> None:
        """Zero every controller's states."""
        self.z = np.zeros_like(self.Bd)
        self.raw = np.zeros_like(self.Dd)

    def keep(self, rows: np.ndarray) -> None:
        """Keep only the scenarios ``rows`` (indices or a boolean mask), in that order."""
        self.Ad, self.Bd, self.Cd = self.Ad[:, :, rows], self.Bd[:, rows], self.Cd[:, rows]
        self.Dd, self.K, self.gain = self.Dd[rows], self.K[rows], self.gain[rows]
        self.unrolled, self.z, self.raw = self.unrolled[rows], self.z[:, rows], self.raw[rows]

    def step(self, y: np.ndarray) -> np.ndarray:
        """One sample of every row: output deviations ``y`` (S,) in, commands (S,) out.

        The sums run in the order :meth:`LeadLagController.step` uses (its
        unrolled order-3 form or its general one), so each row is that
        controller's step to the last bit.
        """
        z, n = self.z, self.z.shape[0]
        dy = self.Dd * y
        raw = None
        if self.any_unrolled:           # ((D y + c1 z1) + c2 z2) + c3 z3, as the order-3 step
            raw = dy
            for j in range(n):
                raw = raw + self.Cd[j] * z[j]
        if not self.all_unrolled:       # D y + (c1 z1 + c2 z2 + ...), as the general step
            acc = self.Cd[0] * z[0]
            for j in range(1, n):
                acc = acc + self.Cd[j] * z[j]
            raw = dy + acc if raw is None else np.where(self.unrolled, raw, dy + acc)
        znew = np.empty_like(z)
        for i in range(n):
            acc = self.Ad[i, 0] * z[0]
            for j in range(1, n):
                acc = acc + self.Ad[i, j] * z[j]
            znew[i] = acc + self.Bd[i] * y
        self.z, self.raw = znew, raw
        return raw

    def applied(self, u: np.ndarray) -> None:
        """The increments that reached the actuators (S,): back-calculation on the washout state."""
        e = self.raw - u
        self.z[0] = np.where((self.gain != 0.0) & (e != 0.0), self.z[0] + self.gain * e / self.K,
                             self.z[0])


class BatchActuation:
    """S controllers (or none) acting through their actuators, as :class:`Actuation` does for one.

    Parameters
    ----------
    controllers : sequence of LeadLagController, NeuralDampingController or None, length S
    ops : sequence of OperatingPoint, length S
        Give each actuator's range and each controller's reference ``op.y[output]``.
    n_per_sample : sequence of int, length S
        Integration steps per controller sample (0 without a controller).
    actuator_limits : bool
        As in :func:`owpp_model.simulate`.
    capacity : int
        Expected number of controller samples (sizes the neural learning traces; 0 keeps none).

    Attributes
    ----------
    u, u_cmd : ndarray, shape (S,)
        Applied and commanded increments (input units), 0 without a controller.
    k_in : ndarray of int, shape (S,)
        Position of each controller's input in the input vector (:data:`~owpp_model.model.variables.INPUTS`,
        then the vector control's ``id_sup, iq_sup``: ``options.input_vector()``).
    neural : NeuralRows
        The neural controllers (falsy when there are none).
    """

    def __init__(self, controllers: Sequence[object], ops: Sequence[OperatingPoint],
                 n_per_sample: Sequence[int], actuator_limits: bool = True,
                 capacity: int = 2048) -> None:
        check_controllers(controllers)
        self.ctrl = LeadLagBatch([None if is_neural(c) else c for c in controllers])
        self.neural = NeuralRows(controllers, n_per_sample, capacity)
        self.ops = list(ops)
        self.limits = bool(actuator_limits)
        self.has = np.array([c is not None for c in controllers])
        self.names = [c.input if c is not None else "" for c in controllers]
        self.output = [c.output if c is not None else "" for c in controllers]
        names = ops[0].options.input_vector() if ops else INPUTS
        self.k_in = np.array([names.index(c.input) if c is not None else 0 for c in controllers])
        self.y_ref = np.array([op.y[c.output] if c is not None else 0.0
                               for c, op in zip(controllers, ops, strict=True)])
        self.own = [(float(c.u_min), float(c.u_max)) if c is not None else (0.0, 0.0)
                    for c in controllers]
        self.nps = np.array([max(int(n), 1) for n in n_per_sample])
        S = len(controllers)
        # measurement delays (whole samples) and their queues, newest first (Actuation's)
        self.n_delay = np.array([0 if c is None else
                                 delay_samples(float(getattr(c, "Td", 0.0)), float(c.Ts))
                                 for c in controllers], dtype=int)
        depth = int(self.n_delay.max(initial=0))
        self.queue_y, self.queue_w = np.zeros((depth, S)), np.zeros((depth, S))
        self.u, self.u_cmd = np.zeros(S), np.zeros(S)
        self.lo, self.hi = np.zeros(S), np.zeros(S)
        self.range_base = np.full(S, math.nan)
        self._index()

    def _index(self) -> None:
        """Derived index arrays (after construction and after :meth:`keep`)."""
        self.rows_with = np.nonzero(self.has)[0]
        self.cols = np.arange(len(self.has))
        self.every_step = bool(np.all(self.nps[self.has] == 1))

    def keep(self, rows: np.ndarray) -> None:
        """Keep only the scenarios ``rows`` (integer indices), in that order."""
        self.ctrl.keep(rows)
        self.neural.keep(rows)
        self.ops = [self.ops[r] for r in rows]
        self.names = [self.names[r] for r in rows]
        self.output = [self.output[r] for r in rows]
        self.own = [self.own[r] for r in rows]
        for a in ("has", "k_in", "y_ref", "nps", "u", "u_cmd", "lo", "hi", "range_base", "n_delay"):
            setattr(self, a, getattr(self, a)[rows])
        self.queue_y, self.queue_w = self.queue_y[:, rows], self.queue_w[:, rows]
        self._index()

    def due(self, k: int) -> np.ndarray:
        """Which scenarios sample their controller at integration step ``k`` (S,) bool."""
        return self.has if self.every_step else self.has & (k % self.nps == 0)

    def sample(self, y: np.ndarray, omega: np.ndarray, base: np.ndarray, mask: np.ndarray,
               k: int) -> np.ndarray:
        """Step the controllers of the rows in ``mask``; returns the rows whose command is not finite.

        Parameters
        ----------
        y : ndarray, shape (S,)
            Each controller's measured output (absolute, not yet a deviation).
        omega : ndarray, shape (S,)
            Speed deviation Δω, pu (what a neural controller also receives).
        base : ndarray, shape (10, S)
            The inputs without the controllers (operating values plus scenario steps).
        mask : ndarray of bool, shape (S,)
            :meth:`due` at ``k``.
        k : int
            Integration step (a neural group is due where ``k`` is a multiple of its samples).
        """
        b = base[self.k_in, self.cols]
        for r in np.nonzero(mask & (b != self.range_base))[0]:
            self.range_base[r] = b[r]
            lo, hi = self.own[r]
            self.lo[r], self.hi[r] = (increment_range(self.ops[r], self.names[r], lo, hi, float(b[r]))
                                      if self.limits else (lo, hi))
        z, raw = self.ctrl.z, self.ctrl.raw
        dy = y - self.y_ref
        if self.queue_y.shape[0]:
            dy, omega = self._delayed(dy, omega, mask)
        cmd = self.ctrl.step(dy)
        if self.neural:
            self.neural.step(k, dy, omega, cmd)
        bad = mask & ~np.isfinite(cmd)
        u = np.minimum(np.maximum(cmd, self.lo), self.hi)
        self.ctrl.applied(u)
        if self.neural:
            self.neural.applied(k, u)
        # rows without a controller are inert (zero matrices, zero limits: u = u_cmd = 0);
        # rows whose controller is not due keep their state and hold their output
        if not self.every_step:
            self.ctrl.z = np.where(mask, self.ctrl.z, z)
            self.ctrl.raw = np.where(mask, self.ctrl.raw, raw)
            u, cmd = np.where(mask, u, self.u), np.where(mask, cmd, self.u_cmd)
        self.u, self.u_cmd = u, cmd
        return bad

    def _delayed(self, dy: np.ndarray, omega: np.ndarray, mask: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The measurements each row's controller receives: ``n_delay`` samples old (the rows in
        ``mask`` push this sample's into their queues)."""
        nd, cols = self.n_delay, self.cols
        late = np.maximum(nd - 1, 0)
        out_y = np.where(nd > 0, self.queue_y[late, cols], dy)
        out_w = np.where(nd > 0, self.queue_w[late, cols], omega)
        push = mask[None, :]
        self.queue_y = np.where(push, np.concatenate([dy[None], self.queue_y[:-1]]), self.queue_y)
        self.queue_w = np.where(push, np.concatenate([omega[None], self.queue_w[:-1]]), self.queue_w)
        return out_y, out_w

    def add_to(self, U: np.ndarray) -> None:
        """Add the applied increments to the inputs ``U`` (10, S) in place."""
        h = self.rows_with
        U[self.k_in[h], h] += self.u[h]


__all__ = ["BatchActuation", "LeadLagBatch", "UnsupportedBatchControllerError", "batch_refusal",
           "check_controllers"]
