"""The online loop: :class:`NeuralDampingController`, the damping controller itself.

It implements the damping-controller protocol v2 (``docs/architecture.md``):
``input``, ``output``, ``Ts``, ``u_min``, ``u_max``, ``reset()``,
``step(y, omega) -> u`` (the *commanded* increment) and ``applied(u)`` (the
increment that actually reached the actuator this sample, after the
simulator's headroom clip). The identifier's input features hold the applied
values: a command the actuator could not follow is not what moved the plant.
Without ``applied`` calls the command is taken as applied.

What happens in one sample is in :mod:`.updates` (numpy fast path or the
autograd reference), when adaptation stops in :mod:`.guardrails`, and the
learning traces are kept by :class:`~.trace.LearningTrace`.

**The measurement delay.** A controller with ``Td = n Ts`` (a wide-area
signal: a PMU and a link) receives at sample ``k`` the measurement of sample
``j = k - n`` (the simulators delay it, :mod:`owpp_model.controllers.sampled_loop`).
The measurement is time-stamped and the controller knows its own outputs, so
its learning pairs each received Δω(j) with the inputs applied at ``j``: the
identifier's regressor at ``k`` is ``[Δω(j), Δω(j-1), ..., a(j), a(j-1), ...]``
predicting the next received sample Δω(j+1), and the controller is updated on
the cost of its output at ``j``, recomputed with the present weights at its
input of then ``x_co(j)`` (kept ``n`` samples). Fed Δω(j) beside u(k) instead,
the paper's one-step identifier would learn (correctly) that u(k) does not move
the next received sample, and the controller would get no gradient
(``tests/test_neural.py``). With ``n = 0`` this is the paper's loop, unchanged.
The output at ``k`` is the network's at ``x_co(k)``, which holds the received
``y(j), y(j-1), ...`` and the controller's own past outputs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from owpp_model.controllers.neural.fastpath import FastNet
from owpp_model.controllers.neural.features import (
    FEATURE_BASES,
    OUTPUT_SCALES,
    STATE_OUTPUTS,
    difference_basis,
)
from owpp_model.controllers.neural.guardrails import check_step
from owpp_model.controllers.neural.networks import (
    NeuralConfigError,
    NeuralController,
    NeuralIdentifier,
)
from owpp_model.controllers.neural.state import ConfigState
from owpp_model.controllers.neural.trace import LearningTrace
from owpp_model.controllers.neural.updates import AutogradRule, NumpyRule
from owpp_model.controllers.sampled_loop import delay_samples

__all__ = ["NeuralDampingController"]

_BACKENDS = {"numpy": NumpyRule, "autograd": AutogradRule}


def _check_args(Ts: float, u_min: float, u_max: float, omega_scale: float, optimizer: str,
                backend: str, features: tuple[str, str]) -> None:
    """Raise :class:`NeuralConfigError` for an out-of-range constructor argument."""
    if not (Ts > 0 and omega_scale > 0):
        raise NeuralConfigError(f"Ts and omega_scale must be positive, got Ts={Ts}, "
                                f"omega_scale={omega_scale}")
    if not (u_max > 0 and u_min < 0 and math.isfinite(u_max) and math.isfinite(u_min)):
        raise NeuralConfigError(f"the output limits must satisfy u_min < 0 < u_max (finite), "
                                f"got u_min={u_min}, u_max={u_max}")
    if optimizer not in ("sgd", "adam"):
        raise NeuralConfigError(f"optimizer must be 'sgd' or 'adam', got {optimizer!r}")
    if backend not in _BACKENDS:
        raise NeuralConfigError(f"backend must be 'numpy' or 'autograd', got {backend!r}")
    for f in features:
        if f not in FEATURE_BASES:
            raise NeuralConfigError(f"features must be 'diff' or 'raw', got {f!r}")


class NeuralDampingController(ConfigState):
    """Adaptive neural damping controller (identifier + recurrent controller).

    Implements the damping-controller protocol v2: ``reset()``,
    ``step(y, omega) -> u`` once per sample ``Ts`` and ``applied(u)`` right
    after each ``step``.

    Parameters
    ----------
    input : str
        Actuator the increment is added to (e.g. ``"M2"``).
    output : str
        Measured signal ``y`` fed to the controller (e.g. ``"delta"``).
    Ts : float
        Sample period in s.
    u_max : float
        Upper output limit in the input's unit (> 0); ``u <= u_max`` always.
    u_min : float, optional
        Lower output limit (< 0); default ``-u_max``. ``u_min <= u`` always.
        The network output (minus its output at rest, so 0 at the operating
        point: :class:`~.networks.NeuralController`) is scaled by
        ``u_scale = max(u_max, -u_min)`` (``u_max`` for symmetric limits) and
        then clipped to the limits.
    eta_id, eta_co : float
        Learning rates of the identifier and controller (on normalised
        signals, per sample). The defaults suit *pre-trained* networks
        (:mod:`owpp_model.controllers.pretrain`): the identifier only tracks
        slow changes (a larger ``eta_id`` lets closed-loop data, in which ``u``
        is a function of the state, corrupt its sensitivity to ``u``). Learning
        from scratch online needs ``eta_id`` ≈ 0.05 and is unreliable.
    seed : int
        Seeds the initial weights (identifier ``seed``, controller ``seed + 1``)
        and the exploration signal. Same seed, same traces.
    optimizer : {"sgd", "adam"}
        Plain gradient descent (the paper) or Adam.
    n, m : int
        Identifier regressor: past Δω samples and past inputs (3 and 3).
    n_y, n_u : int
        Controller input: samples of ``y`` and own past outputs (3 and 2).
    hidden : int
        Hidden ``tanh`` neurons of both networks (paper: 4).
    residual : bool
        Identifier predicts Δω(k) plus a learned change (see
        :class:`NeuralIdentifier`).
    omega_scale : float
        Normalisation of Δω in pu (default 1e-3).
    y_scale : float, optional
        Normalisation of ``y`` in its unit; default ``OUTPUT_SCALES[output]``.
    features : {"diff", "raw"}
        Basis of the identifier's Δω history (see the module docstring).
    y_features : {"diff", "raw"}, optional
        Basis of the controller's ``y`` history; default ``"diff"`` for the
        states ``delta`` and ``omega``, ``"raw"`` for algebraic outputs.
    f_mode : float
        Frequency in Hz that scales the difference features (default 1.5;
        use the EM mode's frequency).
    weight_bound : float
        A weight with ``|w| > weight_bound`` counts as divergence.
    error_bound : float
        A normalised identifier error ``|Δω − Δω̂| / omega_scale`` above this
        counts as divergence.
    backend : {"numpy", "autograd"}
        Fast hand-written gradients (default) or the torch-autograd reference.
    identifier, controller : nn.Module, optional
        Pre-trained networks to start from (they are used, not copied);
        their sizes override ``n, m, n_y, n_u, hidden``.
    weights : Mapping, optional
        A state dict from :meth:`state_dict` or ``pretrain.load_weights`` to
        start from; its configuration must match.
    adapt_identifier, adapt_controller : bool
        Whether each network learns online.
    act : bool
        Whether the controller's output is applied (``False`` with
        ``excitation > 0`` is the paper's Fig. 7 phase: the plant and the
        identifier are driven by a random input only).
    excitation : float
        Amplitude (input unit) of a seeded random signal, piecewise constant
        over ``excitation_hold`` samples, added to the output (before the
        limits). 0 in normal operation.
    excitation_hold : int
        Samples each random excitation level is held.
    effort : float
        Weight ρ of a control-effort term: the controller minimises
        ``½ (Δω̂(k+1)/omega_scale)² + ½ ρ (u/u_scale)²``. 0 (default) is the
        paper's cost.
    learn_range : float
        Learning is suspended (the controller still acts) at samples where a
        normalised network input or Δω exceeds this: there the ``tanh`` units
        saturate, their gradients carry no information about the plant, and
        the large errors of a growing oscillation would wreck a good model.
    warmup : int
        The controller neither acts nor learns for the first ``warmup``
        samples (its output is 0), letting an untrained identifier settle.
    Td : float
        Measurement delay, s (a whole number of samples ``Ts``; default 0): the
        simulators hand :meth:`step` the measurement (``y`` and Δω together)
        ``Td`` late, as for the lead-lag
        (:mod:`owpp_model.controllers.sampled_loop`). The controller itself is
        unchanged by it: both networks learn from what they receive, the
        delayed samples. Part of :meth:`config` (the weights are trained with
        the delay they run with; :func:`~owpp_model.controllers.pretrain.pretrained_controller`
        defaults it to :func:`~owpp_model.controllers.sampled_loop.default_delay`).

    Attributes
    ----------
    identifier : NeuralIdentifier
    controller : NeuralController
    u_scale : float
        Normalisation of ``u``: ``max(u_max, -u_min)``.
    status : str
        ``"ok"``, ``"nan"`` or ``"diverged"`` (see :mod:`.guardrails`).
    fault_message : str
        Empty while ``status == "ok"``.
    fault_step : int or None
        Sample index of the fault; ``fault_time = fault_step * Ts`` in s.
    n_delay : int
        ``Td / Ts``, samples.

    Raises
    ------
    NeuralConfigError
        For an out-of-range option.
    DelayError
        For a ``Td`` that is negative, not finite or not a whole number of samples.
    """

    def __init__(
        self,
        input: str = "M2",
        output: str = "delta",
        Ts: float = 0.01,
        u_max: float = 0.1,
        *,
        u_min: float | None = None,
        eta_id: float = 0.005,
        eta_co: float = 0.05,
        seed: int = 0,
        optimizer: str = "sgd",
        n: int = 3,
        m: int = 3,
        n_y: int = 3,
        n_u: int = 2,
        hidden: int = 4,
        residual: bool = True,
        omega_scale: float = 1e-3,
        y_scale: float | None = None,
        features: str = "diff",
        y_features: str | None = None,
        f_mode: float = 1.5,
        weight_bound: float = 100.0,
        error_bound: float = 1000.0,
        backend: str = "numpy",
        identifier: NeuralIdentifier | None = None,
        controller: NeuralController | None = None,
        weights: Mapping[str, Any] | None = None,
        adapt_identifier: bool = True,
        adapt_controller: bool = True,
        act: bool = True,
        excitation: float = 0.0,
        excitation_hold: int = 5,
        warmup: int = 0,
        effort: float = 0.0,
        learn_range: float = 20.0,
        Td: float = 0.0,
    ) -> None:
        u_min = -float(u_max) if u_min is None else float(u_min)
        if y_features is None:
            y_features = "diff" if output in STATE_OUTPUTS else "raw"
        _check_args(Ts, u_min, u_max, omega_scale, optimizer, backend, (features, y_features))
        if y_scale is None:
            if output not in OUTPUT_SCALES:
                raise NeuralConfigError(f"no default y_scale for output {output!r}; pass y_scale")
            y_scale = OUTPUT_SCALES[output]
        self.input, self.output, self.Ts = input, output, float(Ts)
        self.n_delay = delay_samples(float(Td), self.Ts)   # DelayError for a bad Td
        self.Td = float(Td)
        self.u_max, self.u_min = float(u_max), u_min
        self.u_scale = max(self.u_max, -self.u_min)
        self._lo, self._hi = self.u_min / self.u_scale, self.u_max / self.u_scale
        self.eta_id, self.eta_co = float(eta_id), float(eta_co)
        self.seed, self.optimizer, self.backend = int(seed), optimizer, backend
        self.omega_scale, self.y_scale = float(omega_scale), float(y_scale)
        self.features, self.y_features, self.f_mode = features, y_features, float(f_mode)
        self.weight_bound, self.error_bound = float(weight_bound), float(error_bound)
        self.adapt_identifier, self.adapt_controller = bool(adapt_identifier), bool(adapt_controller)
        self.act = bool(act)
        self.excitation, self.excitation_hold = float(excitation), int(excitation_hold)
        self.warmup, self.effort, self.learn_range = int(warmup), float(effort), float(learn_range)
        self.identifier = identifier if identifier is not None else NeuralIdentifier(
            n, m, hidden, seed=seed, residual=residual)
        self.controller = controller if controller is not None else NeuralController(
            n_y, n_u, hidden, seed=seed + 1)
        for net in (self.identifier, self.controller):
            if not net.shares_storage():
                raise NeuralConfigError("identifier/controller must be this package's network "
                                        "classes (parameters sharing one flat buffer)")
        if weights is not None:
            self.load_state_dict(weights)
        self._baseline = self._snapshot()
        self.reset()

    # ---------------------------------------------------------------- config
    # ---------------------------------------------------------------- protocol
    def reset(self) -> None:
        """Return to the t = 0 state: baseline weights, empty histories, no fault."""
        self.identifier.flat_numpy()[:] = self._baseline[0]
        self.controller.flat_numpy()[:] = self._baseline[1]
        n, m = self.identifier.n, self.identifier.m
        n_y, n_u = self.controller.n_y, self.controller.n_u
        self._Tw = difference_basis(n, self.Ts, self.f_mode, self.features)
        self._Ty = difference_basis(n_y, self.Ts, self.f_mode, self.y_features)
        self._wh = np.zeros(n)          # normalised Δω(k), Δω(k-1), ...
        self._yh = np.zeros(n_y)        # normalised y(k), y(k-1), ...
        self._xid = np.zeros(n + m)     # identifier regressor (applied inputs in slots n..)
        self._xco = np.zeros(n_y + n_u)  # controller input
        self._hid = np.zeros(self.identifier.hidden)
        self._yhat = 0.0                # normalised prediction of Δω(k+1)
        self._prev_yhat = 0.0           # the prediction of Δω(k), for the history
        self._xi = 0.0                  # current normalised excitation level
        self._rng = np.random.default_rng([self.seed, 7])
        self._k = 0
        self._u_cmd = 0.0               # the last commanded increment
        nd = self.n_delay               # what the delay-aligned learning keeps (module docstring)
        self._aq = np.zeros(nd)         # normalised applied inputs a(k-1), ..., a(k-nd)
        self._xcoq = np.zeros((nd, n_y + n_u))  # controller inputs x_co(k-1), ..., x_co(k-nd)
        self._xiq = np.zeros(nd)        # excitation levels xi(k-1), ..., xi(k-nd)
        self._inrange = False
        self.status = "ok"
        self.fault_message = ""
        self.fault_step: int | None = None
        self.fault_time: float | None = None
        self._fid = FastNet(self.identifier)
        self._fco = FastNet(self.controller)
        self._rule = _BACKENDS[self.backend](self)
        self._trace = LearningTrace(self.identifier.hidden, self.controller.hidden)

    def step(self, y: float, omega: float) -> float:
        """One control sample: learn, then return the commanded increment.

        Parameters
        ----------
        y : float
            Deviation of the measured output from its operating value (its unit).
        omega : float
            Speed deviation Δω in pu.

        Returns
        -------
        float
            Commanded increment of the input, ``u_min <= u <= u_max``; 0 after
            a fault.
        """
        k = self._k
        self._k = k + 1
        if self.status != "ok":
            self._record(k, y, omega, 0.0, math.nan, math.nan, math.nan, math.nan)
            return 0.0
        y = float(y)
        omega = float(omega)
        if not (math.isfinite(y) and math.isfinite(omega)):
            return self._fault(k, y, omega, "nan", f"non-finite input y={y}, omega={omega}")
        try:
            a, err, e_co_n, gain = self._rule.learn(k, omega / self.omega_scale, y / self.y_scale)
        except FloatingPointError as exc:  # only if the caller enabled np.seterr(raise)
            return self._fault(k, y, omega, "nan", f"floating-point error: {exc}")
        bad = check_step(a, self._yhat, err, (self._fid.flat, self._fco.flat),
                         error_bound=self.error_bound, weight_bound=self.weight_bound)
        if bad is not None:
            return self._fault(k, y, omega, *bad)
        s = self.omega_scale
        e_id = 0.5 * (s * err) ** 2 if k >= 1 else math.nan
        u = min(max(self.u_scale * a, self.u_min), self.u_max)   # exact limits (no rounding past them)
        self._u_cmd = u
        omega_hat = s * self._prev_yhat if k >= 1 else math.nan
        self._record(k, y, omega, u, omega_hat, e_id, 0.5 * (s * s) * e_co_n,
                     s * gain / self.u_scale)
        return u

    def applied(self, u: float) -> None:
        """The increment that reached the actuator at the last :meth:`step`.

        It replaces the command in the identifier's regressor, and the
        prediction Δω̂(k+1) that the next identifier update is measured
        against is recomputed with it. Call it right after :meth:`step`
        (skipping it means "applied as commanded").

        Parameters
        ----------
        u : float
            Applied increment, input unit (the command after the actuator's
            headroom clip). A non-finite value stops adaptation (status ``"nan"``).
        """
        k = self._k - 1
        if k < 0:
            raise RuntimeError("applied() was called before the first step()")
        u = float(u)
        self._trace.set(k, "u_applied", u)
        if self.status != "ok":
            return
        if not math.isfinite(u):
            self._set_fault(k, "nan", f"non-finite applied input u={u}")
            self._trace.set(k, "in_range", 0.0)
            return
        if u == self._u_cmd:  # applied as commanded: the regressor already holds it
            return
        if self.n_delay:      # it enters the regressor n_delay samples from now
            self._aq[0] = u / self.u_scale
            return
        n = self.identifier.n
        self._xid[n] = u / self.u_scale
        z, h = self._fid.forward(self._xid)
        self._yhat = z + self._xid[0] if self.identifier.residual else z
        self._hid = h

    # ---------------------------------------------------------------- internals
    def _excite(self, k: int) -> float:
        if self.excitation > 0.0 and k % self.excitation_hold == 0:
            self._xi = float(self._rng.uniform(-1.0, 1.0)) * self.excitation / self.u_scale
        return self._xi if self.excitation > 0.0 else 0.0

    def _shift_in(self, k: int, w: float, yn: float) -> None:
        """Advance the sample histories to sample k and build the ω/y features."""
        n = self.identifier.n
        wh, yh, xid = self._wh, self._yh, self._xid
        if k == 0:
            wh[:] = w
            yh[:] = yn
        else:
            wh[1:] = wh[:-1]
            wh[0] = w
            yh[1:] = yh[:-1]
            yh[0] = yn
            xid[n + 1:] = xid[n:-1]  # applied inputs: slot n is refilled with u(k - n_delay)
        if self.n_delay:
            xid[n] = self._aq[-1]    # a(j), j = k - n_delay: the input applied when Δω(j) was
        np.dot(self._Tw, wh, out=xid[:n])
        np.dot(self._Ty, yh, out=self._xco[: self.controller.n_y])

    def _at_stamp(self, k: int, xi: float) -> tuple[np.ndarray, float, bool]:
        """The controller input, excitation and "acting or learning" flag of sample
        ``j = k - n_delay``, the time stamp of the measurement received at ``k``."""
        nd = self.n_delay
        if nd == 0:
            return self._xco, xi, k >= self.warmup
        return self._xcoq[-1], float(self._xiq[-1]), k - nd >= self.warmup

    def _finish(self, v: float, xi: float, acting: bool) -> float:
        """Limit, predict Δω(k+1) for the next identifier update, push v."""
        a = min(self._hi, max(self._lo, (v if acting else 0.0) + xi))
        n, n_y = self.identifier.n, self.controller.n_y
        xco = self._xco
        if self.n_delay:       # a(k) enters the regressor n_delay samples later
            self._aq[1:] = self._aq[:-1]
            self._aq[0] = a
            self._xcoq[1:] = self._xcoq[:-1]
            self._xcoq[0] = xco
            self._xiq[1:] = self._xiq[:-1]
            self._xiq[0] = xi
        else:
            self._xid[n] = a
        self._prev_yhat = self._yhat
        z, h = self._fid.forward(self._xid)
        self._yhat = z + self._xid[0] if self.identifier.residual else z
        self._hid = h
        if self.controller.n_u:
            xco[n_y + 1:] = xco[n_y:-1]
            xco[n_y] = v
        return a

    def _set_fault(self, k: int, status: str, msg: str) -> None:
        self.status = status
        self.fault_step = k
        self.fault_time = k * self.Ts
        self.fault_message = f"step {k} (t = {k * self.Ts:.3f} s): {msg}; adaptation stopped, output 0"

    def _fault(self, k: int, y: float, omega: float, status: str, msg: str) -> float:
        self._set_fault(k, status, msg)
        self._record(k, y, omega, 0.0, math.nan, math.nan, math.nan, math.nan)
        return 0.0

    def _record(self, k: int, y: float, omega: float, u: float, omega_hat: float,
                e_id: float, e_co: float, gain: float) -> None:
        self._trace.record(k, (k * self.Ts, y, omega, u, omega_hat, e_id, e_co, gain,
                               1.0 if self._inrange and self.status == "ok" else 0.0),
                           self._fid.w2, self._fco.w2)

    @property
    def history(self) -> dict[str, np.ndarray]:
        """Learning traces since the last reset, one row per sample (copies).

        Keys, shapes and units: :meth:`.trace.LearningTrace.history`.
        """
        return self._trace.history(self._k)

    def __repr__(self) -> str:
        return (f"NeuralDampingController({self.output}->{self.input}, Ts={self.Ts}, Td={self.Td}, "
                f"u_min={self.u_min}, u_max={self.u_max}, optimizer={self.optimizer!r}, "
                f"status={self.status!r})")
