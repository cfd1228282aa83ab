"""G neural damping controllers stepped together: :class:`NeuralBatch`.

One :class:`~.adaptive.NeuralDampingController` per row, all rows advanced by
one call per sample: the weights of the G identifiers and of the G controllers
are stacked along a leading row axis (:class:`~.batched_nets.NetStack`), the
forward passes, the online back-propagation and the SGD/Adam steps are batched
matrix products, and every branch of the single controller's sample (learning
suspended outside ``learn_range``, warm-up, exploration, the output limits,
the guardrails) is a mask per row, so a row's divergence stops that row only.
Each row does what its controller's :meth:`~.adaptive.NeuralDampingController.step`
and ``applied`` do with the numpy backend (:class:`~.updates.NumpyRule`), in
the same order; the results agree to rounding (BLAS may sum a matrix product
in another order), ``tests/test_batched_neural.py`` checks whole simulations
to 1e-8.

The rows of one batch share their structure (:func:`batch_key`: ``n, m, n_y,
n_u``, hidden sizes, ``residual``, ``optimizer``, ``Ts``, so that they are
all due at the same samples, and the measurement delay ``Td / Ts``); everything
else may differ per row: weights, seeds, input/output names, limits, scales, feature bases, learning rates,
bounds, flags. The simulator groups controllers by that key
(:mod:`owpp_model.simulation.batched_neural`). The controllers handed in are
read, never stepped or reset: the batch starts from each one's reset state
(its baseline weights, empty histories).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from owpp_model.controllers.neural.adaptive import NeuralDampingController
from owpp_model.controllers.neural.batched_nets import (
    AdamStack,
    NetStack,
    SGDStack,
    tanh_scalar,
    within_rows,
)
from owpp_model.controllers.neural.features import difference_basis
from owpp_model.controllers.neural.guardrails import check_step
from owpp_model.controllers.neural.networks import NeuralConfigError
from owpp_model.controllers.neural.trace import HISTORY_SCALARS

__all__ = ["NeuralBatch", "NeuralBatchError", "batch_key", "check_batchable"]

_NS = len(HISTORY_SCALARS)
_F = ("eta_id", "eta_co", "omega_scale", "y_scale", "u_scale", "u_min", "u_max", "_lo", "_hi",
      "learn_range", "error_bound", "weight_bound", "effort", "excitation", "Ts")
"""Float options copied per row (arrays of shape (G,))."""
_B = ("act", "adapt_identifier", "adapt_controller")
_I = ("warmup", "excitation_hold")


class NeuralBatchError(NeuralConfigError):
    """Neural controllers the batch cannot step (another backend or optimiser, mixed structures)."""


def batch_key(c: NeuralDampingController) -> tuple:
    """What the rows of one :class:`NeuralBatch` share: sizes, ``residual``, optimiser, ``Ts``
    and the measurement delay in samples."""
    i, k = c.identifier, c.controller
    return (i.n, i.m, i.hidden, i.residual, k.n_y, k.n_u, k.hidden, c.optimizer, float(c.Ts),
            int(c.n_delay))


def check_batchable(c: object) -> None:
    """Raise :class:`NeuralBatchError` unless ``c`` is a neural controller the batch can step."""
    if not isinstance(c, NeuralDampingController):
        raise NeuralBatchError(f"a NeuralBatch steps NeuralDampingController rows, got {type(c).__name__}")
    if c.backend != "numpy":
        raise NeuralBatchError(f"the batch computes the numpy fast path; a controller with backend "
                               f"{c.backend!r} must be simulated on its own")
    if c.optimizer not in ("sgd", "adam"):
        raise NeuralBatchError(f"the batch steps the optimisers 'sgd' and 'adam', got {c.optimizer!r}")


def _pmax(lo: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Python's ``max(lo, x)`` per element (``lo`` unless ``x > lo``; NaN gives ``lo``)."""
    return np.where(x > lo, x, lo)


def _pmin(hi: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Python's ``min(hi, x)`` per element."""
    return np.where(x < hi, x, hi)


class NeuralBatch:
    """G neural damping controllers of one structure, stepped together.

    Parameters
    ----------
    controllers : sequence of NeuralDampingController, length G
        Read, never modified; all with one :func:`batch_key`.
    capacity : int
        Expected number of samples (the learning-trace buffer grows past it);
        0 keeps no learning traces (:meth:`history` is then empty; a trace
        costs (10 + both hidden sizes) x 8 B per sample and row).

    Attributes
    ----------
    k : int
        Samples stepped so far (the same for every row).
    ok : numpy.ndarray of bool, shape (G,)
        Rows still adapting (status ``"ok"``).
    u_cmd : numpy.ndarray, shape (G,)
        The last commanded increments, input units.

    Raises
    ------
    NeuralBatchError
        For an empty sequence, a controller :func:`check_batchable` refuses, or
        controllers of different :func:`batch_key`.
    """

    def __init__(self, controllers: Sequence[NeuralDampingController], capacity: int = 2048) -> None:
        cs = list(controllers)
        if not cs:
            raise NeuralBatchError("a NeuralBatch needs at least one controller")
        for c in cs:
            check_batchable(c)
        keys = {batch_key(c) for c in cs}
        if len(keys) > 1:
            raise NeuralBatchError(
                "the controllers of one NeuralBatch must share n, m, n_y, n_u, the hidden sizes, "
                f"residual, optimizer, Ts and the delay in samples; got {sorted(keys, key=str)}; "
                "group them by batch_key")
        c0 = cs[0]
        self.n, self.m = c0.identifier.n, c0.identifier.m
        self.n_y, self.n_u = c0.controller.n_y, c0.controller.n_u
        self.residual, self.adam = bool(c0.identifier.residual), c0.optimizer == "adam"
        self.h_id, self.h_co = c0.identifier.hidden, c0.controller.hidden
        self.nd = int(c0.n_delay)
        for name in _F:
            setattr(self, name, np.array([float(getattr(c, name)) for c in cs]))
        for name in _B:
            setattr(self, name, np.array([bool(getattr(c, name)) for c in cs]))
        for name in _I:
            setattr(self, name, np.array([int(getattr(c, name)) for c in cs]))
        self.Tw = np.array([difference_basis(self.n, c.Ts, c.f_mode, c.features) for c in cs])
        self.Ty = np.array([difference_basis(self.n_y, c.Ts, c.f_mode, c.y_features) for c in cs])
        base = [c.baseline_weights() for c in cs]
        self.fid = NetStack(np.array([b[0] for b in base]), self.n + self.m, self.h_id)
        self.fco = NetStack(np.array([b[1] for b in base]), self.n_y + self.n_u, self.h_co)
        make = AdamStack if self.adam else SGDStack
        self.opt_id, self.opt_co = make(self.fid, self.eta_id), make(self.fco, self.eta_co)
        G = len(cs)
        self.rng = [np.random.default_rng([c.seed, 7]) for c in cs]
        self.slot = np.arange(G)          # each live row's column in the trace and results
        self.k = 0
        self.wh, self.yh = np.zeros((G, self.n)), np.zeros((G, self.n_y))
        self.xid, self.xco = np.zeros((G, self.n + self.m)), np.zeros((G, self.n_y + self.n_u))
        self.hid = np.zeros((G, self.h_id))
        self.yhat, self.prev_yhat, self.xi = np.zeros(G), np.zeros(G), np.zeros(G)
        self.u_cmd = np.zeros(G)
        # the delay-aligned learning's memory (NeuralDampingController.reset's _aq, _xcoq, _xiq)
        self.aq, self.xiq = np.zeros((G, self.nd)), np.zeros((G, self.nd))
        self.xcoq = np.zeros((G, self.nd, self.n_y + self.n_u))
        self.inrange = np.zeros(G, dtype=bool)
        self.ok = np.ones(G, dtype=bool)
        self.status, self.message = ["ok"] * G, [""] * G
        self.fault_step: list[int | None] = [None] * G
        self.n_k = np.zeros(G, dtype=int)   # samples recorded per slot
        self.keep_trace = int(capacity) > 0
        self.buf = np.full((max(1, int(capacity)) if self.keep_trace else 0, G,
                            _NS + self.h_id + self.h_co), math.nan)

    # ---------------------------------------------------------------- rows
    def keep(self, rows: np.ndarray) -> None:
        """Keep only the live rows ``rows`` (integer indices), in that order; the others' traces stay."""
        rows = np.asarray(rows, dtype=int)
        self.fid.keep(rows)
        self.fco.keep(rows)
        self.opt_id.keep(rows)
        self.opt_co.keep(rows)
        for name in (*_F, *_B, *_I, "Tw", "Ty", "slot", "wh", "yh", "xid", "xco", "hid", "yhat",
                     "prev_yhat", "xi", "u_cmd", "inrange", "ok", "aq", "xiq", "xcoq"):
            setattr(self, name, getattr(self, name)[rows])
        self.rng = [self.rng[r] for r in rows]

    # ---------------------------------------------------------------- protocol
    def step(self, y: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """One control sample of every live row: learn, then return the commanded increments.

        Parameters
        ----------
        y : numpy.ndarray, shape (G,)
            Deviation of each row's measured output from its operating value (its unit).
        omega : numpy.ndarray, shape (G,)
            Speed deviations Δω, pu.

        Returns
        -------
        numpy.ndarray, shape (G,)
            Commanded increments, ``u_min <= u <= u_max`` per row; 0 for a row whose
            adaptation has stopped.
        """
        k = self.k
        self.k = k + 1
        y, omega = np.asarray(y, dtype=float), np.asarray(omega, dtype=float)
        finite = np.isfinite(y) & np.isfinite(omega)
        for r in np.nonzero(self.ok & ~finite)[0]:
            self._set_fault(r, k, "nan", f"non-finite input y={float(y[r])}, omega={float(omega[r])}")
        live = self.ok.copy()
        a, err, e2, gain = self._learn(k, omega / self.omega_scale, y / self.y_scale, live)
        bad = live & self._bad(a, err)
        for r in np.nonzero(bad)[0]:
            st, msg = check_step(float(a[r]), float(self.yhat[r]), float(err[r]),
                                 (self.fid.flat[r], self.fco.flat[r]),
                                 error_bound=float(self.error_bound[r]),
                                 weight_bound=float(self.weight_bound[r]))
            self._set_fault(r, k, st, msg)
        good = live & ~bad
        x = self.u_scale * a
        u = np.where(good, _pmin_after_max(x, self.u_min, self.u_max), 0.0)
        self.u_cmd = u
        s = self.omega_scale
        nan = np.full_like(u, math.nan)
        first = k >= 1
        omega_hat = np.where(good, s * self.prev_yhat, nan) if first else nan
        e_id = np.where(good, 0.5 * _pysquare(s * err), nan) if first else nan
        e_co = np.where(good, 0.5 * (s * s) * e2, nan)
        g = np.where(good, s * gain / self.u_scale, nan)
        inr = (self.inrange & good).astype(float)
        self._record(k, (k * self.Ts, y, omega, u, omega_hat, e_id, e_co, g, inr, u))
        return u

    def applied(self, u: np.ndarray) -> None:
        """The increments (G,) that reached the actuators at the last :meth:`step`, input units.

        As :meth:`NeuralDampingController.applied` per row: a value other than
        the command replaces it in the identifier's regressor and the
        prediction of Δω(k+1) is recomputed with it; a non-finite one stops that row.
        """
        k = self.k - 1
        if k < 0:
            raise RuntimeError("applied() was called before the first step()")
        u = np.asarray(u, dtype=float)
        if self.keep_trace:
            self.buf[k, self.slot, _NS - 1] = u
        for r in np.nonzero(self.ok & ~np.isfinite(u))[0]:
            self._set_fault(r, k, "nan", f"non-finite applied input u={float(u[r])}")
            if self.keep_trace:
                self.buf[k, self.slot[r], HISTORY_SCALARS.index("in_range")] = 0.0
        ch = self.ok & (u != self.u_cmd)
        if not ch.any():
            return
        if self.nd:      # it enters the regressor nd samples from now
            self.aq[:, 0] = np.where(ch, u / self.u_scale, self.aq[:, 0])
            return
        n = self.n
        self.xid[:, n] = np.where(ch, u / self.u_scale, self.xid[:, n])
        z, h = self.fid.forward(self.xid)
        if self.residual:
            z = z + self.xid[:, 0]
        self.yhat = np.where(ch, z, self.yhat)
        self.hid = np.where(ch[:, None], h, self.hid)

    # ---------------------------------------------------------------- one sample
    def _learn(self, k: int, w: np.ndarray, yn: np.ndarray, live: np.ndarray) -> tuple:
        """:meth:`NumpyRule.learn` per row; updates only the rows in ``live``. Returns (a, err, ŷ², gain)."""
        fid, fco, n, R = self.fid, self.fco, self.n, self.learn_range
        if k >= 1:
            err = self.yhat - w
            upd = live & self.adapt_identifier & (np.abs(w) <= R) & within_rows(self.xid, R)
            if upd.any():
                fid.backward(self.xid, self.hid, err)
                self.opt_id.step(upd)
        else:
            err = np.zeros_like(w)
        self._shift_in(k, w, yn)
        xi = self._excite(k, live)
        nd = self.nd
        xco_j, xi_j = (self.xcoq[:, -1], self.xiq[:, -1]) if nd else (self.xco, xi)
        on_j = k - nd >= self.warmup     # the measurement's time stamp j = k - nd
        self.inrange = within_rows(self.xid, R) & within_rows(xco_j, R)
        on = k >= self.warmup
        acting = self.act & on
        fwd = on & (self.act | self.adapt_controller)
        v = np.zeros_like(w)
        gain = np.full_like(w, math.nan)
        if fwd.any():
            zc, hc = fco.forward(self.xco)
            z0, h0 = fco.rest()
            g, g0 = tanh_scalar(zc), tanh_scalar(z0)
            v = np.where(fwd, g - g0, 0.0)     # the output minus the output at rest
            upd = fwd & self.adapt_controller & self.inrange & live & on_j
            if upd.any():   # the controller through the frozen identifier, straight through the limit
                if nd:      # the output of sample j, recomputed at x_co(j)
                    zj, hj = fco.forward(xco_j)
                    gj = tanh_scalar(zj)
                    vj = gj - g0
                else:
                    hj, gj, vj = hc, g, v
                a_j = self.xid[:, n].copy()
                self.xid[:, n] = np.where(self.act, _pmin(self._hi, _pmax(self._lo, vj + xi_j)), vj)
                z, h = fid.forward(self.xid)
                if self.residual:
                    z = z + self.xid[:, 0]
                gu = fid.dz_dx(h, n)
                dv = z * gu + self.effort * vj
                fco.backward(xco_j, hj, dv * (1.0 - gj * gj))
                fco.subtract_rest(h0, dv * (1.0 - g0 * g0))
                self.opt_co.step(upd)
                self.xid[:, n] = a_j
                zc, _ = fco.forward(self.xco)
                z0, _ = fco.rest()                 # the rest output of the new weights
                v = np.where(upd, tanh_scalar(zc) - tanh_scalar(z0), v)
                gain = np.where(upd, gu, gain)
        a = self._finish(v, xi, acting)
        gain = np.where(np.isfinite(gain), gain, fid.dz_dx(self.hid, n))
        return a, err, self.yhat * self.yhat, gain

    def _shift_in(self, k: int, w: np.ndarray, yn: np.ndarray) -> None:
        """Advance the sample histories to sample ``k`` and build the ω/y features."""
        n = self.n
        if k == 0:
            self.wh[:] = w[:, None]
            self.yh[:] = yn[:, None]
        else:
            self.wh[:, 1:] = self.wh[:, :-1].copy()
            self.wh[:, 0] = w
            self.yh[:, 1:] = self.yh[:, :-1].copy()
            self.yh[:, 0] = yn
            self.xid[:, n + 1:] = self.xid[:, n:-1].copy()
        if self.nd:
            self.xid[:, n] = self.aq[:, -1]
        self.xid[:, :n] = np.matmul(self.Tw, self.wh[:, :, None])[:, :, 0]
        self.xco[:, :self.n_y] = np.matmul(self.Ty, self.yh[:, :, None])[:, :, 0]

    def _excite(self, k: int, live: np.ndarray) -> np.ndarray:
        """The normalised exploration levels (G,): a new seeded draw every ``excitation_hold`` samples."""
        has = self.excitation > 0.0
        if not has.any():
            return np.zeros_like(self.xi)
        for r in np.nonzero(has & live & (k % np.maximum(self.excitation_hold, 1) == 0))[0]:
            self.xi[r] = float(self.rng[r].uniform(-1.0, 1.0)) * self.excitation[r] / self.u_scale[r]
        return np.where(has, self.xi, 0.0)

    def _finish(self, v: np.ndarray, xi: np.ndarray, acting: np.ndarray) -> np.ndarray:
        """Limit, predict Δω(k+1) for the next identifier update, push ``v``; returns ``a`` (G,)."""
        a = _pmin(self._hi, _pmax(self._lo, np.where(acting, v, 0.0) + xi))
        n, n_y = self.n, self.n_y
        if self.nd:       # a(k) enters the regressor nd samples later
            self.aq[:, 1:] = self.aq[:, :-1].copy()
            self.aq[:, 0] = a
            self.xcoq[:, 1:] = self.xcoq[:, :-1].copy()
            self.xcoq[:, 0] = self.xco
            self.xiq[:, 1:] = self.xiq[:, :-1].copy()
            self.xiq[:, 0] = xi
        else:
            self.xid[:, n] = a
        self.prev_yhat = self.yhat
        z, h = self.fid.forward(self.xid)
        self.yhat = z + self.xid[:, 0] if self.residual else z
        self.hid = h
        if self.n_u:
            self.xco[:, n_y + 1:] = self.xco[:, n_y:-1].copy()
            self.xco[:, n_y] = v
        return a

    def _bad(self, a: np.ndarray, err: np.ndarray) -> np.ndarray:
        """Rows where :func:`~.guardrails.check_step` would stop adaptation (G,) bool."""
        fin = np.isfinite(a) & np.isfinite(self.yhat) & np.isfinite(err)
        wb = self.weight_bound
        return ~fin | (np.abs(err) > self.error_bound) | ~(
            within_rows(self.fid.flat, wb) & within_rows(self.fco.flat, wb))

    def _set_fault(self, r: int, k: int, status: str, msg: str) -> None:
        self.ok[r] = False
        s = int(self.slot[r])
        ts = k * float(self.Ts[r])
        self.status[s], self.fault_step[s] = status, k
        self.message[s] = f"step {k} (t = {ts:.3f} s): {msg}; adaptation stopped, output 0"

    def _record(self, k: int, scalars: tuple) -> None:
        """Row ``k`` of every live row's trace: the scalars and both output-layer weights."""
        self.n_k[self.slot] = k + 1
        if not self.keep_trace:
            return
        if k >= self.buf.shape[0]:
            grown = np.full((2 * self.buf.shape[0], *self.buf.shape[1:]), math.nan)
            grown[:k] = self.buf[:k]
            self.buf = grown
        vals = np.empty((len(self.slot), self.buf.shape[2]))
        for j, v in enumerate(scalars):
            vals[:, j] = v
        vals[:, _NS:_NS + self.h_id] = self.fid.w2
        vals[:, _NS + self.h_id:] = self.fco.w2
        self.buf[k, self.slot] = vals

    # ---------------------------------------------------------------- results
    def history(self, slot: int) -> dict[str, np.ndarray]:
        """Learning traces of row ``slot`` (its position when the batch was built), copies.

        The keys, shapes and units of :attr:`NeuralDampingController.history`;
        empty when the batch keeps no traces (``capacity=0``).
        """
        if not self.keep_trace:
            return {}
        K, hi = int(self.n_k[slot]), self.h_id
        b = self.buf[:K, slot]
        out = {name: b[:, i].copy() for i, name in enumerate(HISTORY_SCALARS)}
        out["id_w_out"] = b[:, _NS:_NS + hi].copy()
        out["co_w_out"] = b[:, _NS + hi:].copy()
        return out


def _pysquare(x: np.ndarray) -> np.ndarray:
    """Python's ``x ** 2`` per element (libm ``pow``; numpy's ``x * x`` may differ in the last bit)."""
    return np.fromiter((v ** 2 for v in x.tolist()), dtype=float, count=x.size)


def _pmin_after_max(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Python's ``min(max(x, lo), hi)`` per element (the single controller's exact output limits)."""
    m = np.where(lo > x, lo, x)
    return np.where(hi < m, hi, m)
