"""Pre-control phase of the neural damping controller, and its weight cache.

The paper trains the networks before they go online (its pre-control phase):

1. simulate the plant without a damping controller and train the identifier
   offline on the record (:func:`record_episode`, :func:`train_identifier_offline`);
2. drive the plant and the identifier together with a random input, the
   identifier learning sample by sample (the paper's Fig. 7);
3. train the controller in cascade with the identifier (Fig. 8), the plant
   running in closed loop with the learning controller
   (:func:`train_controller_offline`).

Everything here is a pure function of recorded data or of a *plant episode
callable*: ``episode(controller, index)`` runs the plant for one episode with
``controller`` (anything implementing the damping-controller protocol of
``docs/architecture.md``) in the loop, for the ``index``-th disturbance.
:func:`plant_problem` builds it on the model (linearised at the operating
point, as the paper designs its controllers, or nonlinear);
:class:`ToyOscillator` / :func:`toy_problem` provide a reference plant for
tests and benchmarks.

Weight cache: :func:`cache_key` hashes everything the weights depend on (plant
parameters, operating conditions, options, network sizes, seed, Ts, the
pre-training options), :func:`save_weights` stores the weights with that key
and :func:`load_weights` refuses a file whose key differs
(:class:`StaleWeightsError`). :func:`pretrained_controller` is the one call
the report and the dashboard need: cache hit, or pre-train and store.
``owpp-pretrain`` (:func:`main`) fills the same cache from the command line.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import enum
import functools
import hashlib
import importlib
import json
import math
import os
import sys
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from owpp_model.controllers.neural import (
    NeuralDampingController,
    NeuralIdentifier,
    difference_basis,
    identifier_regressors,
)
from owpp_model.simulate import DampingController

__all__ = [
    "ControllerFit",
    "IdentifierFit",
    "PretrainProblem",
    "PretrainResult",
    "Recording",
    "RecordingController",
    "StaleWeightsError",
    "ToyOscillator",
    "cache_key",
    "controller_from_state",
    "default_weights_path",
    "itae",
    "load_controller",
    "load_weights",
    "main",
    "model_problem",
    "plant_problem",
    "pretrain",
    "pretrain_key",
    "pretrained_controller",
    "record_episode",
    "save_weights",
    "toy_problem",
    "train_controller_offline",
    "train_identifier_offline",
]

WEIGHTS_FORMAT = "owpp-neural-weights"
WEIGHTS_VERSION = 1
#: Bump when the pre-training procedure changes, so that cached weights are retrained.
PRETRAIN_VERSION = 1


_Controller = DampingController


#: ``episode(controller, index)``: run the plant for one episode (the
#: ``index``-th disturbance) with ``controller`` called once per sample.
Episode = Callable[[_Controller, int], object]


@dataclass(frozen=True)
class PretrainProblem:
    """What pre-training needs to know about a plant.

    Attributes
    ----------
    episode : Callable[[controller, int], object]
        Runs one episode with the controller in the loop (return value ignored).
        It must call ``controller.step`` once per sample ``Ts`` from t = 0.
    input, output : str
        The control pair (e.g. ``"M2"``, ``"delta"``).
    Ts : float
        Sample period in s.
    u_max : float
        Output limit of the controller, input unit.
    cache_params : Mapping
        Everything about the plant the weights depend on (parameters,
        operating conditions, model options, scenarios), hashed into the key.
    controller_defaults : Mapping
        Plant-specific :class:`NeuralDampingController` options (e.g.
        ``f_mode``, the EM mode's frequency); explicit keyword arguments to
        :func:`pretrain` override them.
    """

    episode: Episode
    input: str
    output: str
    Ts: float
    u_max: float
    cache_params: Mapping[str, Any] = field(default_factory=dict)
    controller_defaults: Mapping[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------
# recording
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class Recording:
    """Samples seen by a controller during one episode.

    Attributes
    ----------
    y, omega, u : numpy.ndarray, shape (N,)
        Measured-output deviation (its unit), speed deviation Δω (pu) and the
        increment applied over each sample (input unit).
    Ts : float
        Sample period in s.
    """

    y: np.ndarray
    omega: np.ndarray
    u: np.ndarray
    Ts: float


class RecordingController:
    """A protocol-compatible "controller" that records and applies no control or noise.

    Parameters
    ----------
    input, output : str
        The pair (for the protocol).
    Ts, u_max : float
        Sample period (s) and limit of the excitation (input unit).
    amplitude : float
        Amplitude of the seeded random excitation, piecewise constant over
        ``hold`` samples; 0 records the free response.
    hold : int
        Samples per random level.
    seed : int
        Seed of the excitation.
    """

    def __init__(self, input: str, output: str, Ts: float, u_max: float, *,
                 amplitude: float = 0.0, hold: int = 5, seed: int = 0) -> None:
        self.input, self.output, self.Ts, self.u_max = input, output, float(Ts), float(u_max)
        self.amplitude = min(float(amplitude), self.u_max)
        self.hold = int(hold)
        self.seed = int(seed)
        self.reset()

    def reset(self) -> None:
        """Clear the record and restart the excitation sequence."""
        self._rng = np.random.default_rng([self.seed, 11])
        self._y: list[float] = []
        self._w: list[float] = []
        self._u: list[float] = []
        self._level = 0.0

    def step(self, y: float, omega: float) -> float:
        """Record ``y``, ``omega`` and return the excitation."""
        k = len(self._y)
        if self.amplitude > 0.0 and k % self.hold == 0:
            self._level = float(self._rng.uniform(-1.0, 1.0)) * self.amplitude
        self._y.append(float(y))
        self._w.append(float(omega))
        self._u.append(self._level)
        return self._level

    def recording(self) -> Recording:
        """The samples so far."""
        return Recording(np.array(self._y), np.array(self._w), np.array(self._u), self.Ts)


def record_episode(problem: PretrainProblem, index: int = 0, *, amplitude: float = 0.0,
                   hold: int = 5, seed: int = 0) -> Recording:
    """Run one episode with no control (``amplitude=0``) or random excitation.

    Parameters
    ----------
    problem : PretrainProblem
    index : int
        Episode (disturbance) index passed to ``problem.episode``.
    amplitude : float
        Excitation amplitude in the input's unit (clipped to ``u_max``).
    hold : int
        Samples per random level.
    seed : int
        Seed of the excitation.

    Returns
    -------
    Recording
    """
    rec = RecordingController(problem.input, problem.output, problem.Ts, problem.u_max,
                              amplitude=amplitude, hold=hold, seed=seed)
    problem.episode(rec, index)
    out = rec.recording()
    if out.omega.size < 2:
        raise RuntimeError("the episode called controller.step fewer than two times")
    return out


# --------------------------------------------------------------------------
# identifier, offline
# --------------------------------------------------------------------------
@dataclass
class IdentifierFit:
    """Result of :func:`train_identifier_offline`.

    Attributes
    ----------
    identifier : NeuralIdentifier
        The trained network (the epoch with the lowest validation loss).
    train_loss, val_loss : numpy.ndarray, shape (epochs,)
        Mean ``½ (Δω̂ − Δω)²`` per epoch on normalised signals.
    untrained_val_loss : float
        Validation loss of the initial weights.
    persistence_val_loss : float
        Validation loss of the naive predictor Δω̂(k+1) = Δω(k), a yardstick.
    n_train, n_val : int
        Rows in each set.
    """

    identifier: NeuralIdentifier
    train_loss: np.ndarray
    val_loss: np.ndarray
    untrained_val_loss: float
    persistence_val_loss: float
    n_train: int
    n_val: int

    @property
    def best_val_loss(self) -> float:
        """Lowest validation loss reached (that of the returned weights)."""
        return float(np.min(self.val_loss))


def _as_records(x: np.ndarray | Sequence[np.ndarray]) -> list[np.ndarray]:
    if isinstance(x, np.ndarray) and x.ndim == 1:
        return [x]
    return [np.asarray(r, dtype=float).ravel() for r in x]


def train_identifier_offline(
    omega_record: np.ndarray | Sequence[np.ndarray],
    u_record: np.ndarray | Sequence[np.ndarray],
    *,
    Ts: float,
    u_max: float,
    n: int = 3,
    m: int = 3,
    hidden: int = 4,
    residual: bool = True,
    omega_scale: float = 1e-3,
    features: str = "diff",
    f_mode: float = 1.5,
    max_abs: float = 50.0,
    epochs: int = 1500,
    lr: float = 0.02,
    optimizer: str = "adam",
    val_fraction: float = 0.25,
    seed: int = 0,
    identifier: NeuralIdentifier | None = None,
) -> IdentifierFit:
    """Fit the identifier to recorded samples (full-batch gradient descent).

    Parameters
    ----------
    omega_record : numpy.ndarray, shape (N,), or a sequence of them
        Δω per sample in pu; one array per episode (regressors never span two).
    u_record : same shapes as ``omega_record``
        Increment applied over each sample, input unit.
    Ts, u_max : float
        Sample period (s) and input normalisation (input unit).
    n, m, hidden : int
        Identifier sizes.
    residual : bool
        See :class:`~owpp_model.controllers.neural.NeuralIdentifier`.
    omega_scale : float
        Δω normalisation, pu.
    features, f_mode
        Regressor basis, see :func:`~owpp_model.controllers.neural.difference_basis`.
    max_abs : float
        Rows with a normalised regressor entry or target above this are
        dropped: they lie outside the networks' working range (an unstable
        free response grows without bound) and would dominate the fit.
    epochs : int
        Full-batch iterations.
    lr : float
        Learning rate.
    optimizer : {"adam", "sgd"}
    val_fraction : float
        The last fraction of every record is held out for validation.
    seed : int
        Seed of the initial weights (if ``identifier`` is not given).
    identifier : NeuralIdentifier, optional
        Start from (and train in place) this network.

    Returns
    -------
    IdentifierFit
    """
    omegas, us = _as_records(omega_record), _as_records(u_record)
    if len(omegas) != len(us):
        raise ValueError("omega_record and u_record hold different numbers of records")
    ident = identifier if identifier is not None else NeuralIdentifier(
        n, m, hidden, seed=seed, residual=residual)
    basis = difference_basis(ident.n, Ts, f_mode, features)
    Xtr, ttr, Xva, tva, per_va = [], [], [], [], []
    for w, u in zip(omegas, us, strict=True):
        X, t = identifier_regressors(w, u, n=ident.n, m=ident.m, omega_scale=omega_scale,
                                     u_max=u_max, basis=basis)
        cut = int(round(len(t) * (1.0 - val_fraction)))
        if cut < 1 or cut >= len(t):
            raise ValueError(f"record of {len(t) + 1} samples too short for val_fraction "
                             f"{val_fraction}")
        keep = (np.max(np.abs(X), axis=1) <= max_abs) & (np.abs(t) <= max_abs)
        wn = w[:-1] / omega_scale
        tr, va = keep.copy(), keep.copy()
        tr[cut:] = False
        va[:cut] = False
        Xtr.append(X[tr])
        ttr.append(t[tr])
        Xva.append(X[va])
        tva.append(t[va])
        per_va.append(wn[va])
    if sum(len(t) for t in ttr) < 10 or sum(len(t) for t in tva) < 1:
        raise ValueError(f"too few rows within max_abs={max_abs} to train and validate; "
                         "record more or smaller disturbances, or raise omega_scale")
    Xt = torch.from_numpy(np.concatenate(Xtr))
    Tt = torch.from_numpy(np.concatenate(ttr))
    Xv = torch.from_numpy(np.concatenate(Xva))
    Tv = torch.from_numpy(np.concatenate(tva))
    persistence = 0.5 * float(np.mean((np.concatenate(per_va) - Tv.numpy()) ** 2))
    with _torch_threads(1):
        return _fit_identifier(ident, Xt, Tt, Xv, Tv, persistence, epochs=epochs, lr=lr,
                               optimizer=optimizer)


@contextlib.contextmanager
def _torch_threads(n: int) -> Iterator[None]:
    """Run torch on ``n`` intra-op threads (tiny batches: threads only cost)."""
    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def _fit_identifier(ident: NeuralIdentifier, Xt: torch.Tensor, Tt: torch.Tensor,
                    Xv: torch.Tensor, Tv: torch.Tensor, persistence: float, *, epochs: int,
                    lr: float, optimizer: str) -> IdentifierFit:
    def val() -> float:
        with torch.no_grad():
            return 0.5 * float(torch.mean((ident(Xv) - Tv) ** 2))

    untrained = val()
    opt = (torch.optim.Adam(ident.parameters(), lr=lr) if optimizer == "adam"
           else torch.optim.SGD(ident.parameters(), lr=lr))
    tr_loss = np.empty(epochs)
    va_loss = np.empty(epochs)
    best = (math.inf, ident.flat_numpy().copy())
    for e in range(epochs):
        opt.zero_grad()
        loss = 0.5 * torch.mean((ident(Xt) - Tt) ** 2)
        loss.backward()
        opt.step()
        tr_loss[e] = loss.item()
        va_loss[e] = val()
        if not math.isfinite(va_loss[e]):
            raise FloatingPointError(f"identifier training diverged at epoch {e} (lr={lr})")
        if va_loss[e] < best[0]:
            best = (va_loss[e], ident.flat_numpy().copy())
    ident.flat_numpy()[:] = best[1]
    return IdentifierFit(ident, tr_loss, va_loss, untrained, persistence, len(Tt), len(Tv))


# --------------------------------------------------------------------------
# controller, in cascade with the identifier
# --------------------------------------------------------------------------
@dataclass
class ControllerFit:
    """Result of :func:`train_controller_offline`.

    Attributes
    ----------
    controller : NeuralDampingController
        Holds both trained networks; :meth:`reset` returns to them.
    excite_e_id : numpy.ndarray, shape (n_excite,)
        Mean identifier error ½(Δω − Δω̂)² (pu²) per random-input episode.
    cascade_e_co : numpy.ndarray, shape (n_cascade,)
        Mean controller cost ½ Δω̂(k+1)² (pu²) per closed-loop episode.
    cascade_itae : numpy.ndarray, shape (n_cascade,)
        ITAE of Δω (pu·s²) per closed-loop episode.
    faults : list of str
        Guardrail messages of episodes whose weights were discarded.
    """

    controller: NeuralDampingController
    excite_e_id: np.ndarray
    cascade_e_co: np.ndarray
    cascade_itae: np.ndarray
    faults: list[str]


def itae(omega: np.ndarray, Ts: float) -> float:
    """Integral of time-weighted absolute Δω, ``Σ t_k |Δω(k)| Ts``, in pu·s²."""
    omega = np.asarray(omega, dtype=float)
    t = np.arange(omega.size) * Ts
    return float(np.sum(t * np.abs(omega)) * Ts)


def train_controller_offline(
    identifier: NeuralIdentifier,
    problem: PretrainProblem,
    *,
    n_excite: int = 2,
    n_cascade: int = 4,
    excitation: float | None = None,
    excitation_hold: int = 5,
    dither: float = 0.0,
    first_index: int = 0,
    **controller_kwargs: Any,
) -> ControllerFit:
    """Random-input identification, then the controller in cascade with the identifier.

    Stage 1 (Fig. 7): ``n_excite`` episodes in which the plant and the
    identifier are driven by the same random input and the identifier learns
    online. Stage 2 (Fig. 8): ``n_cascade`` closed-loop episodes in which the
    controller acts and learns by back-propagation through the identifier
    (which keeps adapting). After each episode the weights are kept unless the
    guardrail tripped, in which case they are discarded and the fault noted.

    Parameters
    ----------
    identifier : NeuralIdentifier
        Starting identifier (e.g. from :func:`train_identifier_offline`);
        trained in place.
    problem : PretrainProblem
    n_excite, n_cascade : int
        Episodes per stage.
    excitation : float, optional
        Stage-1 amplitude, input unit (default ``problem.u_max``).
    excitation_hold : int
        Samples per random level.
    dither : float
        Random excitation (input unit) kept during stage 2, so that the
        closed-loop data still identify the effect of ``u`` (without it ``u``
        is a function of the state and the identifier's sensitivity to ``u``
        can drift).
    first_index : int
        Episode index of the first episode (indices then increase by one).
    **controller_kwargs
        Passed to :class:`NeuralDampingController` (``eta_id``, ``eta_co``,
        ``optimizer``, ``seed``, ``n_y``, ``n_u``, scales, ...).

    Returns
    -------
    ControllerFit
    """
    ctrl = NeuralDampingController(problem.input, problem.output, problem.Ts, problem.u_max,
                                   identifier=identifier, **controller_kwargs)
    faults: list[str] = []
    idx = first_index
    amp = problem.u_max if excitation is None else float(excitation)

    def run(stage: str) -> dict[str, np.ndarray] | None:
        nonlocal idx
        ctrl.reset()
        problem.episode(ctrl, idx)
        idx += 1
        h = ctrl.history
        if ctrl.status != "ok":
            faults.append(f"{stage} episode {idx - 1}: {ctrl.fault_message}")
            ctrl.reset()  # back to the last good weights
            return None
        ctrl.adopt_weights()
        return h

    e_id = []
    ctrl.adapt_identifier, ctrl.adapt_controller, ctrl.act = True, False, False
    ctrl.excitation, ctrl.excitation_hold = amp, excitation_hold
    for _ in range(n_excite):
        h = run("excite")
        e_id.append(np.nanmean(h["e_id"]) if h is not None else math.nan)
    e_co, itaes = [], []
    ctrl.adapt_identifier, ctrl.adapt_controller, ctrl.act = True, True, True
    ctrl.excitation = float(dither)
    for _ in range(n_cascade):
        h = run("cascade")
        e_co.append(np.nanmean(h["e_co"]) if h is not None else math.nan)
        itaes.append(itae(h["omega"], problem.Ts) if h is not None else math.nan)
    ctrl.excitation = 0.0
    ctrl.reset()
    return ControllerFit(ctrl, np.array(e_id), np.array(e_co), np.array(itaes), faults)


# --------------------------------------------------------------------------
# the whole pre-control phase
# --------------------------------------------------------------------------
@dataclass
class PretrainResult:
    """Result of :func:`pretrain`.

    Attributes
    ----------
    controller : NeuralDampingController
        Ready to use; its reset state is the pre-trained weights.
    identifier_fit : IdentifierFit
    controller_fit : ControllerFit
    key : str
        :func:`cache_key` of everything the weights depend on.
    key_params : dict
        What was hashed.
    """

    controller: NeuralDampingController
    identifier_fit: IdentifierFit
    controller_fit: ControllerFit
    key: str
    key_params: dict[str, Any]


def pretrain(
    problem: PretrainProblem,
    *,
    seed: int = 0,
    n_record: int = 2,
    record_amplitude: float | None = None,
    n_excite: int = 2,
    n_cascade: int = 4,
    dither: float = 0.0,
    identifier_epochs: int = 1500,
    identifier_lr: float = 0.02,
    **controller_kwargs: Any,
) -> PretrainResult:
    """Run the paper's whole pre-control phase on a plant.

    Records one free-response episode plus ``n_record`` randomly excited ones,
    trains the identifier offline on them, then runs
    :func:`train_controller_offline`.

    Parameters
    ----------
    problem : PretrainProblem
    seed : int
        Seeds every random choice (weights, excitation).
    n_record : int
        Randomly excited recording episodes (in addition to the free one).
    record_amplitude : float, optional
        Their excitation amplitude (default ``problem.u_max``).
    n_excite, n_cascade, dither
        See :func:`train_controller_offline`.
    identifier_epochs, identifier_lr
        See :func:`train_identifier_offline`.
    **controller_kwargs
        Passed to :class:`NeuralDampingController`.

    Returns
    -------
    PretrainResult
    """
    controller_kwargs = {**problem.controller_defaults, **controller_kwargs}
    probe = NeuralDampingController(problem.input, problem.output, problem.Ts, problem.u_max,
                                    seed=seed, **controller_kwargs)
    amp = problem.u_max if record_amplitude is None else float(record_amplitude)
    key_params = _key_params(problem, probe, {
        "seed": seed, "n_record": n_record, "record_amplitude": amp, "n_excite": n_excite,
        "n_cascade": n_cascade, "dither": dither, "identifier_epochs": identifier_epochs,
        "identifier_lr": identifier_lr})
    recs = [record_episode(problem, 0)]
    recs += [record_episode(problem, 1 + i, amplitude=amp, seed=seed + i) for i in range(n_record)]
    fit = train_identifier_offline(
        [r.omega for r in recs], [r.u for r in recs], Ts=problem.Ts, u_max=problem.u_max,
        n=probe.n, m=probe.m, hidden=probe.identifier.hidden,
        residual=probe.identifier.residual, omega_scale=probe.omega_scale,
        features=probe.features, f_mode=probe.f_mode, epochs=identifier_epochs,
        lr=identifier_lr, seed=seed)
    cfit = train_controller_offline(fit.identifier, problem, n_excite=n_excite,
                                    n_cascade=n_cascade, dither=dither,
                                    first_index=1 + n_record,
                                    seed=seed, **controller_kwargs)
    assert cfit.controller.config() == probe.config()
    return PretrainResult(cfit.controller, fit, cfit, cache_key(key_params), key_params)


def _key_params(problem: PretrainProblem, probe: NeuralDampingController,
                pretrain_opts: Mapping[str, Any]) -> dict[str, Any]:
    """What pre-trained weights depend on: plant, controller config and options, procedure."""
    return {"plant": dict(problem.cache_params), "controller": probe.config(),
            "options": probe.options(), "pretrain": dict(pretrain_opts),
            "pretrain_version": PRETRAIN_VERSION}


def pretrain_key(problem: PretrainProblem, *, seed: int = 0, n_record: int = 2,
                 record_amplitude: float | None = None, n_excite: int = 2, n_cascade: int = 4,
                 dither: float = 0.0, identifier_epochs: int = 1500,
                 identifier_lr: float = 0.02, **controller_kwargs: Any) -> tuple[str, dict]:
    """The :func:`cache_key` that :func:`pretrain` with these arguments produces.

    Computed without training, so a cache can be checked first.

    Returns
    -------
    key : str
    key_params : dict
        What was hashed.
    """
    controller_kwargs = {**problem.controller_defaults, **controller_kwargs}
    probe = NeuralDampingController(problem.input, problem.output, problem.Ts, problem.u_max,
                                    seed=seed, **controller_kwargs)
    amp = problem.u_max if record_amplitude is None else float(record_amplitude)
    kp = _key_params(problem, probe, {
        "seed": seed, "n_record": n_record, "record_amplitude": amp, "n_excite": n_excite,
        "n_cascade": n_cascade, "dither": dither, "identifier_epochs": identifier_epochs,
        "identifier_lr": identifier_lr})
    return cache_key(kp), kp


# --------------------------------------------------------------------------
# weight cache
# --------------------------------------------------------------------------
class StaleWeightsError(ValueError):
    """Stored weights were trained for different parameters than expected."""


def _canonical(obj: Any) -> Any:
    """JSON-able canonical form: floats exact (repr), mappings sorted, arrays as lists."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__dataclass__": type(obj).__name__,
                **{f.name: _canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, enum.Enum):
        return _canonical(obj.value)
    if isinstance(obj, bool | None | str):
        return obj
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return {"__float__": repr(float(obj))}
    if isinstance(obj, np.ndarray | torch.Tensor):
        arr = obj.detach().cpu().numpy() if isinstance(obj, torch.Tensor) else obj
        return {"__array__": list(arr.shape), "data": [_canonical(v) for v in arr.ravel().tolist()]}
    if isinstance(obj, list | tuple):
        return [_canonical(v) for v in obj]
    raise TypeError(f"cannot hash a {type(obj).__name__} into a cache key: {obj!r}")


def cache_key(params: Mapping[str, Any]) -> str:
    """Hash of everything trained weights depend on.

    Parameters
    ----------
    params : Mapping
        Nested mappings, dataclasses (e.g. ``SystemParams``), numbers, strings,
        sequences and arrays: plant parameters, operating conditions, model
        options, network sizes, seed, Ts, pre-training options. Floats are
        hashed exactly (``repr``), so 1.2 and 1.2000000001 differ.

    Returns
    -------
    str
        64 hex digits (SHA-256 of the canonical JSON form).
    """
    text = json.dumps({"format": WEIGHTS_FORMAT, "version": WEIGHTS_VERSION,
                       "params": _canonical(params)}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def default_weights_path(key: str, directory: str | Path | None = None) -> Path:
    """Where the weights for ``key`` live (``owpp_model/data/neural_<key[:16]>.pt``)."""
    base = Path(directory) if directory is not None else Path(__file__).resolve().parents[1] / "data"
    return base / f"neural_{key[:16]}.pt"


def save_weights(path: str | Path, controller: NeuralDampingController, *, key: str,
                 params: Mapping[str, Any] | None = None,
                 meta: Mapping[str, Any] | None = None) -> Path:
    """Store a controller's weights with the key they were trained for.

    Parameters
    ----------
    path : str or Path
        File to write (parent directories are created).
    controller : NeuralDampingController
        Its current weights and configuration are stored.
    key : str
        :func:`cache_key` of what the weights depend on.
    params : Mapping, optional
        What was hashed; stored as JSON so that a stale-key error can say
        which entries changed.
    meta : Mapping, optional
        Free JSON-able information (loss figures, date), stored as JSON.

    Returns
    -------
    Path
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = controller.state_dict()
    blob = {
        "format": WEIGHTS_FORMAT, "version": WEIGHTS_VERSION, "key": key,
        "config_json": json.dumps(state["config"], sort_keys=True),
        "options_json": json.dumps(state["options"], sort_keys=True),
        "params_json": json.dumps(_canonical(params)) if params is not None else "",
        "meta_json": json.dumps(meta if meta is not None else {}, default=str),
        "identifier": state["identifier"], "controller": state["controller"],
    }
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    torch.save(blob, tmp)
    os.replace(tmp, path)  # atomic: a concurrent reader sees the old or the new file
    return path


def _flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(obj, dict) and "__float__" not in obj and "__array__" not in obj:
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else k))
        return out
    return {prefix: obj}


def load_weights(path: str | Path, expected_key: str | None, *,
                 expected_params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Read weights stored by :func:`save_weights`, refusing stale ones.

    Parameters
    ----------
    path : str or Path
    expected_key : str or None
        The key the caller needs; ``None`` skips the check (inspection only).
    expected_params : Mapping, optional
        What ``expected_key`` was computed from; used only to name the entries
        that differ in the error message.

    Returns
    -------
    dict
        A state dict for :meth:`NeuralDampingController.load_state_dict`
        (``config``, ``identifier``, ``controller``) plus ``key``, ``params``
        (the stored JSON) and ``meta``.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    StaleWeightsError
        The stored key differs from ``expected_key``.
    ValueError
        The file is not a weights file of this format.
    """
    path = Path(path)
    blob = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(blob, dict) or blob.get("format") != WEIGHTS_FORMAT:
        raise ValueError(f"{path} is not an {WEIGHTS_FORMAT} file")
    if blob.get("version") != WEIGHTS_VERSION:
        raise StaleWeightsError(f"{path} has format version {blob.get('version')}, "
                                f"this code reads {WEIGHTS_VERSION}; retrain (owpp-pretrain)")
    stored_params = json.loads(blob["params_json"]) if blob["params_json"] else None
    if expected_key is not None and blob["key"] != expected_key:
        detail = ""
        if stored_params is not None and expected_params is not None:
            a, b = _flatten(stored_params), _flatten(_canonical(expected_params))
            changed = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
            if changed:
                shown = "; ".join(f"{k}: stored {_show(a.get(k))}, now {_show(b.get(k))}"
                                  for k in changed[:8])
                more = f" (+{len(changed) - 8} more)" if len(changed) > 8 else ""
                detail = f"; changed: {shown}{more}"
        raise StaleWeightsError(
            f"stale neural weights in {path}: trained for key {blob['key'][:16]}, "
            f"expected {expected_key[:16]}{detail}. Retrain them (owpp-pretrain) "
            "rather than reuse weights for other parameters.")
    return {
        "config": json.loads(blob["config_json"]),
        "options": json.loads(blob["options_json"]),
        "identifier": blob["identifier"],
        "controller": blob["controller"],
        "key": blob["key"],
        "params": stored_params,
        "meta": json.loads(blob["meta_json"]),
    }


def _show(v: Any) -> str:
    if isinstance(v, dict) and "__float__" in v:
        return v["__float__"]
    return "absent" if v is None else json.dumps(v)


def load_controller(path: str | Path, expected_key: str | None, *,
                    expected_params: Mapping[str, Any] | None = None,
                    cls: type[NeuralDampingController] = NeuralDampingController,
                    **overrides: Any) -> NeuralDampingController:
    """Build a :class:`NeuralDampingController` from a weights file.

    Sizes, scales, pair and Ts come from the file, and so do the run-time
    options (``eta_id``, ``eta_co``, ``optimizer``, bounds) unless given in
    ``overrides`` (which may also set ``backend``, ``excitation``, ...).
    Raises :class:`StaleWeightsError` as :func:`load_weights` does.
    """
    state = load_weights(path, expected_key, expected_params=expected_params)
    return controller_from_state(state, cls=cls, **overrides)


def controller_from_state(state: Mapping[str, Any], *,
                          cls: type[NeuralDampingController] = NeuralDampingController,
                          **overrides: Any) -> NeuralDampingController:
    """Build a controller from a state dict (:meth:`NeuralDampingController.state_dict`).

    The stored configuration fixes sizes, scales, pair and Ts; the stored
    options are defaults that ``overrides`` may change.
    """
    cfg = dict(state["config"])
    fixed = {k: cfg[k] for k in ("input", "output", "Ts", "u_max", "n", "m", "n_y", "n_u",
                                  "residual", "omega_scale", "y_scale", "features",
                                  "y_features", "f_mode", "seed")}
    if cfg["id_hidden"] != cfg["co_hidden"]:
        raise ValueError("differing hidden sizes are not supported by controller_from_state")
    clash = sorted(set(overrides) & set(fixed))
    if clash:
        raise ValueError(f"{clash} are fixed by the weights and cannot be overridden")
    kwargs = {**state.get("options", {}), **overrides}
    return cls(**fixed, hidden=cfg["id_hidden"], weights=state, **kwargs)


# --------------------------------------------------------------------------
# toy plant (tests, benchmarks, `owpp-pretrain --plant toy`)
# --------------------------------------------------------------------------
class ToyOscillator:
    """A negatively damped swing-equation oscillator, exactly discretised (ZOH).

    Not a model of the power system: a reference plant with an EM-like mode
    for testing the neural controller. ``δ̇ = ω0 Δω``,
    ``M Δω̇ = −K δ − D Δω + b u + ΔPm(t)``, with ``K`` and ``D`` chosen to give
    the mode frequency ``f_hz`` and damping ratio ``zeta``.

    Parameters
    ----------
    f_hz : float
        Mode frequency in Hz.
    zeta : float
        Damping ratio (negative: growing oscillation).
    M : float
        Inertia 2H in s.
    f0 : float
        Nominal frequency in Hz (ω0 = 2π f0).
    b : float
        Input gain: power (pu) per unit of ``u``.
    Ts : float
        Sample period in s.
    output : {"delta", "omega"}
        The measured signal passed as ``y``.
    """

    def __init__(self, *, f_hz: float = 1.5, zeta: float = -0.02, M: float = 12.0,
                 f0: float = 50.0, b: float = 1.0, Ts: float = 0.01,
                 output: str = "delta") -> None:
        if output not in ("delta", "omega"):
            raise ValueError(f"the toy plant measures 'delta' or 'omega', not {output!r}")
        from scipy.linalg import expm

        self.f_hz, self.zeta, self.M, self.f0, self.b = f_hz, zeta, M, f0, b
        self.Ts, self.output = float(Ts), output
        w0, wn = 2 * math.pi * f0, 2 * math.pi * f_hz
        self.K = wn**2 * M / w0
        self.D = 2 * zeta * wn * M
        A = np.array([[0.0, w0], [-self.K / M, -self.D / M]])
        B = np.array([[0.0, 0.0], [b / M, 1.0 / M]])  # columns: u, ΔPm
        E = expm(np.block([[A, B], [np.zeros((2, 4))]]) * Ts)
        self.Ad, self.Bd = E[:2, :2], E[:2, 2:]

    def params(self) -> dict[str, Any]:
        """The parameters, for :func:`cache_key`."""
        return {"plant": "ToyOscillator", "f_hz": self.f_hz, "zeta": self.zeta, "M": self.M,
                "f0": self.f0, "b": self.b, "Ts": self.Ts, "output": self.output}

    def run(self, controller: _Controller | None, *, t_end: float = 20.0,
            pulse: float = 0.3, t_on: float = 0.1, duration: float = 0.14,
            step: float = 0.0, x0: tuple[float, float] = (0.0, 0.0),
            reset: bool = True) -> dict[str, np.ndarray]:
        """Simulate with ``controller`` in the loop (``None``: open loop).

        The disturbance is a ΔPm pulse of ``pulse`` pu from ``t_on`` lasting
        ``duration`` s (fault-like; 7 cycles at 50 Hz by default) plus a step
        of ``step`` pu at t = 0.

        Returns
        -------
        dict
            ``t`` (s), ``delta`` (rad), ``omega`` (pu), ``u`` (input unit), all
            shape (N,), N = round(t_end / Ts).
        """
        N = int(round(t_end / self.Ts))
        if controller is not None and reset:
            controller.reset()
        (a00, a01), (a10, a11) = self.Ad
        (b0u, b0d), (b1u, b1d) = self.Bd
        d, w = float(x0[0]), float(x0[1])
        ds, ws, us = np.empty(N), np.empty(N), np.empty(N)
        k_on, k_off = int(round(t_on / self.Ts)), int(round((t_on + duration) / self.Ts))
        meas_delta = self.output == "delta"
        for k in range(N):
            p = step + (pulse if k_on <= k < k_off else 0.0)
            u = controller.step(d if meas_delta else w, w) if controller is not None else 0.0
            ds[k], ws[k], us[k] = d, w, u
            d, w = (a00 * d + a01 * w + b0u * u + b0d * p,
                    a10 * d + a11 * w + b1u * u + b1d * p)
        return {"t": np.arange(N) * self.Ts, "delta": ds, "omega": ws, "u": us}


def toy_problem(*, output: str = "delta", input: str = "M2", u_max: float = 0.1,
                t_end: float = 20.0, **plant_kwargs: Any) -> PretrainProblem:
    """A :class:`PretrainProblem` on :class:`ToyOscillator`.

    Episode ``i`` applies a fault-like ΔPm pulse whose amplitude (0.15-0.4 pu),
    sign and start time (0.1-1 s) are drawn from a generator seeded by ``i``.
    """
    plant = ToyOscillator(output=output, **plant_kwargs)

    def episode(controller: _Controller, index: int) -> object:
        rng = np.random.default_rng([index, 3])
        pulse = float(rng.uniform(0.15, 0.4)) * float(rng.choice([-1.0, 1.0]))
        return plant.run(controller, t_end=t_end, pulse=pulse,
                         t_on=float(rng.uniform(0.1, 1.0)))

    return PretrainProblem(episode, input, output, plant.Ts, u_max,
                           {**plant.params(), "t_end": t_end, "episodes": "toy_problem-v1"},
                           {"f_mode": plant.f_hz})


# --------------------------------------------------------------------------
# the real plant (owpp_model's simulator)
# --------------------------------------------------------------------------
#: Disturbance kinds of :func:`plant_problem`'s episodes and their nominal sizes
#: (the paper's: ΔPm = 0.05 pu, ΔM2 = 0.01 pu, ΔPw = 0.1 pu).
PLANT_EPISODE_STEPS: tuple[tuple[str, float], ...] = (("Pm", 0.05), ("M2", 0.01), ("Pw", 0.1))


def plant_problem(params: Any, op: Any, *, output: str = "delta", input: str = "M2",
                  u_max: float = 0.1, Ts: float = 0.01, t_end: float = 10.0,
                  linear: bool = True) -> PretrainProblem:
    """A :class:`PretrainProblem` on the model of :mod:`owpp_model`.

    As in the paper, the networks are pre-trained on the model linearised at
    the operating point (``linear=True``; ``om.simulate_linear``) and then
    used on the nonlinear one. Episode ``i`` is a step of ``Pm``, ``M2`` or
    ``Pw`` (cycling; see :data:`PLANT_EPISODE_STEPS`) of 0.5-1.5 times the
    nominal size, random sign, at a random time in [0, 1) s, all drawn from a
    generator seeded by ``i``. The controller's ``f_mode`` defaults to the EM
    mode's frequency at ``op``.

    Parameters
    ----------
    params : SystemParams
    op : OperatingPoint
        Operating point (carries its conditions and model options).
    output, input : str
        The control pair.
    u_max : float
        Controller output limit, input unit.
    Ts : float
        Sample period, s (also the integration step of the episodes).
    t_end : float
        Episode length, s.
    linear : bool
        Linearised model (default) or the nonlinear simulator.

    Returns
    -------
    PretrainProblem
    """
    from owpp_model.linear import linearize
    from owpp_model.modal import modal_analysis
    from owpp_model.scenarios import Scenario, Step
    from owpp_model.simulate import simulate, simulate_linear

    lin = linearize(params, op)
    modes = modal_analysis(lin)
    if modes.em_index is None:
        raise ValueError("no electromechanical mode at this operating point: nothing to damp")
    f_mode = float(modes.freq_hz[modes.em_index])
    if not f_mode > 0.0:
        raise ValueError(f"EM mode frequency {f_mode} Hz is not positive")

    def episode(controller: _Controller, index: int) -> object:
        rng = np.random.default_rng([index, 5])
        kind, size = PLANT_EPISODE_STEPS[index % len(PLANT_EPISODE_STEPS)]
        value = size * float(rng.uniform(0.5, 1.5)) * float(rng.choice([-1.0, 1.0]))
        t0 = round(float(rng.uniform(0.0, 1.0)) / Ts) * Ts
        sc = Scenario((Step(t0, kind, value),), t_end=t_end, dt=Ts, name=f"pretrain-{index}")
        if linear:
            return simulate_linear(lin, sc, controller)
        return simulate(params, op, sc, controller, options=op.options)

    cache = {"plant": "owpp_model", "params": params, "conditions": op.conditions,
             "options": op.options, "linear": linear, "t_end": t_end, "Ts": Ts,
             "episodes": ("plant_problem-v1", PLANT_EPISODE_STEPS)}
    return PretrainProblem(episode, input, output, Ts, u_max, cache, {"f_mode": f_mode})


def pretrained_controller(params: Any, op: Any, *, output: str = "delta", input: str = "M2",
                          u_max: float = 0.1, seed: int = 0,
                          cls: type[NeuralDampingController] = NeuralDampingController,
                          cache_dir: str | Path | None = None, retrain: bool = False,
                          save: bool = True, linear: bool = True,
                          **controller_kwargs: Any) -> NeuralDampingController:
    """A neural damping controller pre-trained for this plant and operating point.

    Looks the weights up in the cache (``default_weights_path(key, cache_dir)``)
    by the :func:`cache_key` of everything they depend on; on a miss (or with
    ``retrain=True``) runs :func:`pretrain` on :func:`plant_problem` and, with
    ``save=True``, stores the result. A changed parameter, condition, option,
    size or seed changes the key, so stale weights are never reused.

    Parameters
    ----------
    params, op
        ``SystemParams`` and ``OperatingPoint``.
    output, input : str
        The pair.
    u_max : float
        Output limit, input unit.
    seed : int
    cls : type
        Controller class to build (a subclass of :class:`NeuralDampingController`).
    cache_dir : str or Path, optional
        Default ``owpp_model/data``.
    retrain, save : bool
    linear : bool
        Pre-train on the linearised model (the paper) or the nonlinear one.
    **controller_kwargs
        :class:`NeuralDampingController` options (part of the key).

    Returns
    -------
    NeuralDampingController
        Reset, its reset state being the pre-trained weights.
    """
    problem = plant_problem(params, op, output=output, input=input, u_max=u_max, linear=linear)
    key, key_params = pretrain_key(problem, seed=seed, **controller_kwargs)
    path = default_weights_path(key, cache_dir)
    if path.exists() and not retrain:
        return load_controller(path, key, expected_params=key_params, cls=cls)
    res = pretrain(problem, seed=seed, **controller_kwargs)
    if res.key != key:
        raise RuntimeError("pretrain produced a different key than pretrain_key predicted")
    if save:
        save_weights(path, res.controller, key=key, params=key_params,
                     meta=_summary(res))
    return controller_from_state(res.controller.state_dict(), cls=cls)


def _summary(res: PretrainResult) -> dict[str, Any]:
    fit, cfit = res.identifier_fit, res.controller_fit
    return {"identifier_val_loss": fit.best_val_loss,
            "identifier_untrained_val_loss": fit.untrained_val_loss,
            "identifier_persistence_val_loss": fit.persistence_val_loss,
            "excite_e_id": cfit.excite_e_id.tolist(), "cascade_itae": cfit.cascade_itae.tolist(),
            "faults": list(cfit.faults)}


def model_problem(*, input: str = "M2", output: str = "delta", u_max: float = 0.1,
                  condition: str = "heavy", linear: bool = True) -> PretrainProblem:
    """:func:`plant_problem` at the paper's default parameters and a Table 1 condition."""
    from owpp_model.equilibrium import solve_operating_point
    from owpp_model.params import HEAVY, LIGHT, SystemParams

    conds = {"heavy": HEAVY, "light": LIGHT}
    if condition not in conds:
        raise ValueError(f"condition must be one of {sorted(conds)}, got {condition!r}")
    params = SystemParams()
    op = solve_operating_point(params, conds[condition])
    return plant_problem(params, op, output=output, input=input, u_max=u_max, linear=linear)


# --------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------
def _load_factory(spec: str, condition: str) -> Callable[..., PretrainProblem]:
    if spec == "toy":
        return toy_problem
    if spec == "model":
        return functools.partial(model_problem, condition=condition)
    mod, sep, name = spec.partition(":")
    if not sep:
        raise SystemExit(f"--plant must be 'model', 'toy' or 'module:function', got {spec!r}")
    return getattr(importlib.import_module(mod), name)


def main(argv: Sequence[str] | None = None, *,
         problem_factory: Callable[..., PretrainProblem] | None = None) -> int:
    """``owpp-pretrain``: pre-train the neural controller and cache the weights.

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments (default ``sys.argv[1:]``).
    problem_factory : callable, optional
        ``factory(input=..., output=..., u_max=...) -> PretrainProblem``; if
        given, ``--plant`` and ``--condition`` are ignored. Without it
        ``--plant model`` (the default) pre-trains on ``owpp_model`` linearised
        at the Table 1 ``--condition``, with the key and cache path
        :func:`pretrained_controller` uses for the same plant.

    Returns
    -------
    int
        Exit status (0 on success).
    """
    ap = argparse.ArgumentParser(prog="owpp-pretrain", description=main.__doc__.splitlines()[0])
    ap.add_argument("--plant", default="model",
                    help="'model' (owpp_model linearised at --condition, the default), 'toy', "
                         "or 'module:function' returning a PretrainProblem")
    ap.add_argument("--condition", choices=("heavy", "light"), default="heavy",
                    help="Table 1 condition for --plant model")
    ap.add_argument("--input", default="M2")
    ap.add_argument("--output", default="delta")
    ap.add_argument("--u-max", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--optimizer", choices=("sgd", "adam"), default="sgd")
    ap.add_argument("--eta-id", type=float, default=0.005)
    ap.add_argument("--eta-co", type=float, default=0.05)
    ap.add_argument("--n-cascade", type=int, default=4)
    ap.add_argument("--out", type=Path, default=None,
                    help="weights file (default: owpp_model/data/neural_<key>.pt)")
    args = ap.parse_args(argv)
    factory = problem_factory if problem_factory is not None else _load_factory(
        args.plant, args.condition)
    problem = factory(input=args.input, output=args.output, u_max=args.u_max)
    res = pretrain(problem, seed=args.seed, n_cascade=args.n_cascade, optimizer=args.optimizer,
                   eta_id=args.eta_id, eta_co=args.eta_co)
    fit, cfit = res.identifier_fit, res.controller_fit
    path = args.out if args.out is not None else default_weights_path(res.key)
    save_weights(path, res.controller, key=res.key, params=res.key_params, meta=_summary(res))
    print(f"{problem.output} -> {problem.input}: identifier validation loss "
          f"{fit.untrained_val_loss:.3g} -> {fit.best_val_loss:.3g} "
          f"(persistence predictor {fit.persistence_val_loss:.3g})")
    print("cascade ITAE per episode: " + ", ".join(f"{v:.4g}" for v in cfit.cascade_itae))
    for f in cfit.faults:
        print(f"guardrail: {f}")
    print(f"key {res.key}\nweights written to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
