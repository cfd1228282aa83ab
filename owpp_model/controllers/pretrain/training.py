"""Offline training of the two networks: the identifier on records, the controller in cascade.

The paper trains the networks before they go online (its pre-control phase):

1. simulate the plant without a damping controller and train the identifier
   offline on the record (:func:`train_identifier_offline`);
2. drive the plant and the identifier together with a random input, the
   identifier learning sample by sample (the paper's Fig. 7);
3. train the controller in cascade with the identifier (Fig. 8), the plant
   running in closed loop with the learning controller
   (:func:`train_controller_offline` does 2 and 3).

:func:`owpp_model.controllers.pretrain.pretrain` runs all three.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from owpp_model.controllers.neural import (
    NeuralDampingController,
    NeuralIdentifier,
    difference_basis,
    identifier_regressors,
)
from owpp_model.controllers.pretrain.problems import PretrainProblem
from owpp_model.controllers.pretrain.progress import ProgressFn

__all__ = [
    "ControllerFit",
    "IdentifierFit",
    "TrainingDataError",
    "itae",
    "train_controller_offline",
    "train_identifier_offline",
]


class TrainingDataError(ValueError):
    """The recorded data cannot train the identifier (mismatched, too short, out of range)."""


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
    progress: ProgressFn | None = None,
    n_delay: int = 0,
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
    progress : callable, optional
        ``progress(fraction, message)`` with the fraction of the epochs done,
        about a hundred times during the fit; an exception it raises (e.g.
        :class:`~.progress.PretrainCancelled`) stops the fit.
    n_delay : int
        Measurement delay of the records, samples: ``omega_record[k]`` is the
        Δω of sample ``k - n_delay`` (the controller received it ``Td`` late),
        so it is paired with the inputs of its own time stamp, ``u_record[k -
        n_delay]`` (0 before the start), as the online loop pairs them.

    Returns
    -------
    IdentifierFit
    """
    omegas, us = _as_records(omega_record), _as_records(u_record)
    if n_delay:
        us = [np.concatenate([np.zeros(min(n_delay, u.size)), u[:max(u.size - n_delay, 0)]])
              for u in us]
    if len(omegas) != len(us):
        raise TrainingDataError("omega_record and u_record hold different numbers of records")
    ident = identifier if identifier is not None else NeuralIdentifier(
        n, m, hidden, seed=seed, residual=residual)
    basis = difference_basis(ident.n, Ts, f_mode, features)
    Xtr, ttr, Xva, tva, per_va = [], [], [], [], []
    for w, u in zip(omegas, us, strict=True):
        X, t = identifier_regressors(w, u, n=ident.n, m=ident.m, omega_scale=omega_scale,
                                     u_max=u_max, basis=basis)
        cut = int(round(len(t) * (1.0 - val_fraction)))
        if cut < 1 or cut >= len(t):
            raise TrainingDataError(f"record of {len(t) + 1} samples too short for val_fraction "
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
        raise TrainingDataError(f"too few rows within max_abs={max_abs} to train and validate; "
                         "record more or smaller disturbances, or raise omega_scale")
    Xt = torch.from_numpy(np.concatenate(Xtr))
    Tt = torch.from_numpy(np.concatenate(ttr))
    Xv = torch.from_numpy(np.concatenate(Xva))
    Tv = torch.from_numpy(np.concatenate(tva))
    persistence = 0.5 * float(np.mean((np.concatenate(per_va) - Tv.numpy()) ** 2))
    with _torch_threads(1):
        return _fit_identifier(ident, Xt, Tt, Xv, Tv, persistence, epochs=epochs, lr=lr,
                               optimizer=optimizer, progress=progress)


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
                    lr: float, optimizer: str, progress: ProgressFn | None = None) -> IdentifierFit:
    def val() -> float:
        with torch.no_grad():
            return 0.5 * float(torch.mean((ident(Xv) - Tv) ** 2))

    untrained = val()
    opt = (torch.optim.Adam(ident.parameters(), lr=lr) if optimizer == "adam"
           else torch.optim.SGD(ident.parameters(), lr=lr))
    tr_loss = np.empty(epochs)
    va_loss = np.empty(epochs)
    best = (math.inf, ident.flat_numpy().copy())
    every = max(1, epochs // 100)
    if progress is not None:
        progress(0.0, f"identifier epoch 0 of {epochs}")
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
        if progress is not None and ((e + 1) % every == 0 or e + 1 == epochs):
            progress((e + 1) / epochs, f"identifier epoch {e + 1} of {epochs}")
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
        ITAE of Δω (pu·s²) per closed-loop episode, of the Δω the controller
        received (``Td`` late where it has a measurement delay).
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
    progress: ProgressFn | None = None,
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
    progress : callable, optional
        ``progress(fraction, message)`` with the fraction of the episodes
        done, before the first and after every episode; an exception it
        raises stops the training.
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
    n_total = n_excite + n_cascade

    what = {"excite": "random input, the identifier learning",
            "cascade": "the controller in the loop, both networks learning"}

    def report(stage: str) -> None:
        if progress is not None:
            done = idx - first_index
            text = (f"learning episode {done + 1} of {n_total} ({what[stage]})" if stage in what
                    else f"{n_total} learning episodes done")
            progress(done / max(1, n_total), text)

    def run(stage: str) -> dict[str, np.ndarray] | None:
        nonlocal idx
        report(stage)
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
    report("done")
    return ControllerFit(ctrl, np.array(e_id), np.array(e_co), np.array(itaes), faults)

