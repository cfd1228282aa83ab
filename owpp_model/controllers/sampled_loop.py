"""The sampled, delayed loop that runs: plant held by a zero-order hold, controller in discrete time.

A damping controller does not run in continuous time: the simulators sample it
every ``Ts`` (10 ms by default), hold its command (zero-order hold) and, for a
signal measured away from the actuator, hand it the measurement ``Td`` late
(a PMU and a communication link). This module builds that loop exactly, at the
sample instants, and gives its modes; every closed-loop damping ratio the
library reports for a lead-lag or a PSS comes from here.

**The loop (what** :class:`~owpp_model.simulation.result.Actuation` **does).**
At sample ``k`` the plant state is ``x_k`` and the actuator still holds the
previous increment ``u_{k-1}``; the controller measures

    y_k = c x_k + d u_{k-1}

(the output is computed before the new command is applied, so an output that
responds algebraically to the input, ``d != 0``, feeds back one sample late),
receives ``ym_k = y_{k-n}`` with ``n = Td / Ts`` samples of delay, and
commands ``u_k = Cd z_k + Dd ym_k``, ``z_{k+1} = Ad z_k + Bd ym_k`` (its own
Tustin realisation, :meth:`LeadLagController.discrete_ss`); the plant holds
``u_k`` over ``[t_k, t_k + Ts)``:

    x_{k+1} = Phi x_k + Gamma u_k,   Phi = exp(A Ts),  Gamma = ∫_0^Ts exp(A s) ds b.

The state of the loop is ``[x (n_x), z (n_z), u_{k-1}, y_{k-1}, ..., y_{k-n}]``;
its transition matrix ``M`` (:func:`sampled_loop_matrix`) has eigenvalues
``μ``, mapped to the continuous-time equivalents ``λ = ln(μ) / Ts``
(principal branch, ``|Im λ| <= π / Ts``; :func:`s_plane`), whose damping
ratios are the loop's. The hold and delay states sit at ``μ = 0`` without
feedback and move with it; their ``λ`` is large and real.

**The EM mode followed, not guessed.** After closing the loop, two modes can
share the δ and ω participation equally (a participation tie), so the rule
"largest δ + ω participation" may pick either. Here the EM mode of the closed
loop is the end of the branch that starts at the open-loop EM mode:
the controller's output matrices are scaled by ``κ`` from 0 (open loop, where
the EM mode is the plant's own ``exp(λ_em Ts)``) to 1, and the eigenvalue is
followed step by step, the step halved where the nearest eigenvalue is not
clearly nearer than the next (:func:`follow_branch`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..analysis.eigen import damping_ratio
from ..analysis.modal import modal_analysis
from ..model.linear import LinearModel

__all__ = ["ACTUATOR_SITE", "REMOTE_DELAY_S", "SIGNAL_SITE", "TAYLOR_ORDER", "BranchError",
           "DelayError", "HeldPlant", "SampledLoop", "expm_stack", "held_plant", "loop_of",
           "default_delay", "delay_samples", "follow_branch",
           "s_plane", "sampled_loop", "sampled_loop_matrix", "tustin", "zoh"]

Z_TINY = 1e-300
"""|μ| below which a discrete eigenvalue counts as μ = 0 (a dead-beat mode, ζ = 1)."""

SIGNAL_SITE: dict[str, str] = {
    "delta": "generator", "omega": "generator", "Pe": "generator", "Vt": "generator",
    "Vm": "PCC", "Vdc": "PCC", "Phvdc": "PCC", "Qhvdc": "PCC", "V1": "offshore"}
"""Where each measured signal is measured: at the generator, at the onshore converter's
point of common coupling (PCC; the DC voltage and the link's power at its terminals), or at
the offshore converter."""

ACTUATOR_SITE: dict[str, str] = {
    "Upss": "generator", "M2": "PCC", "delta2": "PCC", "id_sup": "PCC", "iq_sup": "PCC",
    "Vdc_ref": "PCC", "P2_ref": "PCC", "M1": "offshore", "delta1": "offshore",
    "Pw": "offshore", "Qw": "offshore"}
"""Where each damping input acts (the controller sits beside its actuator)."""

REMOTE_DELAY_S = 0.02
"""Default measurement delay of a signal measured away from its actuator, s: one 20 ms
reporting frame of a PMU at 50 frames/s plus a fast link (IEEE C37.118; wide-area damping
studies use 20–100 ms). A signal measured where the actuator is has none."""


class DelayError(ValueError):
    """A measurement delay that is negative, not finite, or not a whole number of samples."""


class BranchError(ValueError):
    """The followed eigenvalue branch could not be told apart from another one."""


def default_delay(input: str, output: str) -> float:
    """Default measurement delay Td (s) of a pair: 0 where the signal is measured at its
    actuator's site, :data:`REMOTE_DELAY_S` elsewhere (:data:`SIGNAL_SITE`, :data:`ACTUATOR_SITE`).

    Examples
    --------
    >>> default_delay("Upss", "omega"), default_delay("M2", "Vm"), default_delay("M2", "delta")
    (0.0, 0.0, 0.02)
    """
    a, s = ACTUATOR_SITE.get(input), SIGNAL_SITE.get(output)
    return 0.0 if a is not None and a == s else REMOTE_DELAY_S


def delay_samples(Td: float, Ts: float) -> int:
    """Number of samples ``n = Td / Ts`` of a measurement delay.

    Raises
    ------
    DelayError
        For a negative or non-finite ``Td``, or one that is not a whole number of
        sample periods (the simulators delay by whole samples).

    Examples
    --------
    >>> delay_samples(0.02, 0.01)
    2
    """
    if not (math.isfinite(Td) and Td >= 0):
        raise DelayError(f"the measurement delay Td must be a number ≥ 0 s, got {Td}")
    n = round(Td / Ts)
    if abs(Td - n * Ts) > 1e-9 * max(1.0, Td):
        raise DelayError(f"the measurement delay Td = {Td * 1e3:g} ms must be a whole number of "
                         f"sample periods Ts = {Ts * 1e3:g} ms")
    return int(n)


def tustin(Ac: np.ndarray, Bc: np.ndarray, Cc: np.ndarray, Dc: np.ndarray, Ts: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | float]:
    """Tustin (bilinear) discretisation of single-input, single-output state spaces.

    Parameters
    ----------
    Ac (..., n, n), Bc (..., n, 1), Cc (..., 1, n), Dc (..., 1, 1) or (...) : ndarray
        Continuous controllers (any leading shape), 1/s and input unit per output unit.
    Ts : float
        Sample period, s.

    Returns
    -------
    Ad (..., n, n), Bd (..., n), Cd (..., n), Dd (...) : ndarray (Dd a float for one controller)
        ``z_{k+1} = Ad z_k + Bd y_k``, ``u_k = Cd z_k + Dd y_k``.

    Examples
    --------
    >>> Ad, Bd, Cd, Dd = tustin(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]),
    ...                         np.array([[0.0]]), 0.1)
    >>> round(float(Ad[0, 0]), 6)   # (1 - 0.05) / (1 + 0.05)
    0.904762
    """
    n = Ac.shape[-1]
    a = 0.5 * Ts
    inv = np.linalg.inv(np.eye(n) - a * Ac)
    Dc = np.asarray(Dc, float)
    d0 = Dc.reshape(Dc.shape[:-2]) if Dc.ndim == Ac.ndim else Dc
    Dd = d0 + (Cc @ inv @ Bc)[..., 0, 0] * a
    return (inv @ (np.eye(n) + a * Ac), (inv @ Bc * Ts)[..., 0], (Cc @ inv)[..., 0, :],
            float(Dd) if np.ndim(Dd) == 0 else Dd)


TAYLOR_ORDER = 14
"""Taylor order of :func:`expm_stack` (after scaling to a 1-norm <= 1/2 the remainder is
below 0.5**15 / 15! ≈ 2e-17)."""


def expm_stack(M: np.ndarray) -> np.ndarray:
    """Matrix exponentials of a stack ``(N, n, n)`` by scaling, Taylor series and squaring.

    One scaling for the whole stack (by the largest 1-norm), so every step is one batched
    product: about five times faster than ``scipy.linalg.expm`` on a stack of small matrices,
    and equal to it to round-off (``tests/test_atlas_neural.py``).
    """
    nrm = float(np.abs(M).sum(axis=-2).max()) if M.size else 0.0
    if not math.isfinite(nrm):
        return np.full_like(M, np.nan)
    j = max(0, math.ceil(math.log2(nrm / 0.5))) if nrm > 0 else 0
    X = M / 2.0 ** j
    eye = np.eye(M.shape[-1])
    E = eye + X / TAYLOR_ORDER
    for k in range(TAYLOR_ORDER - 1, 0, -1):
        E = eye + (X @ E) / k
    for _ in range(j):
        E = E @ E
    return E


def zoh(A: np.ndarray, b: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of single-input plants: ``exp([[A, b], [0, 0]] Ts)``.

    Parameters
    ----------
    A : ndarray, shape (n, n) or (N, n, n), 1/s
    b : ndarray, shape (n, 1) or (N, n, 1)
    Ts : float, s

    Returns
    -------
    Phi (..., n, n), Gamma (..., n, 1) : ndarray
        ``x_{k+1} = Phi x_k + Gamma u_k``; one plant by ``scipy.linalg.expm``, a stack by
        :func:`expm_stack` (one exponential of the whole stack).
    """
    n = A.shape[-1]
    M = np.zeros(A.shape[:-2] + (n + 1, n + 1))
    M[..., :n, :n], M[..., :n, n:] = A * Ts, b * Ts
    E = expm(M) if A.ndim == 2 else expm_stack(M)
    return E[..., :n, :n], E[..., :n, n:]


def sampled_loop_matrix(Phi: np.ndarray, Gamma: np.ndarray, c: np.ndarray, d,
                        Ad: np.ndarray, Bd: np.ndarray, Cd: np.ndarray, Dd,
                        n_delay: int) -> np.ndarray:
    """Transition matrix of the sampled loop over one sample (module docstring).

    Every argument may carry a leading stack axis ``N`` (the plant's, the controller's or
    both); the result then has it too.

    Parameters
    ----------
    Phi (..., n, n), Gamma (..., n, 1) : ndarray
        The plant held over ``Ts`` (:func:`zoh`).
    c (..., 1, n) : ndarray; d : float or ndarray (...)
        The measured output's row and feed-through.
    Ad (..., m, m), Bd (..., m), Cd (..., m) : ndarray; Dd : float or ndarray (...)
        The controller's discrete realisation (:func:`tustin`).
    n_delay : int
        Samples of measurement delay.

    Returns
    -------
    ndarray, shape (..., n + m + 1 + n_delay, n + m + 1 + n_delay)
        On ``[x, z, u_{k-1}, y_{k-1}, ..., y_{k-n_delay}]``.
    """
    n, m = Phi.shape[-1], Ad.shape[-1]
    lead = np.broadcast_shapes(Phi.shape[:-2], Ad.shape[:-2], np.shape(d), np.shape(Dd))
    iu, iy = n + m, n + m + 1
    size = iy + n_delay
    ry = np.zeros(lead + (size,))          # y_k as a row over the loop state
    ry[..., :n], ry[..., iu] = c[..., 0, :], d
    if n_delay == 0:
        rm = ry                            # what the controller receives
    else:
        rm = np.zeros(lead + (size,))
        rm[..., iy + n_delay - 1] = 1.0
    ru = np.asarray(Dd)[..., None] * rm
    ru[..., n:iu] += Cd                    # u_k
    M = np.zeros(lead + (size, size))
    M[..., :n, :n] = Phi
    M[..., :n, :] += Gamma * ru[..., None, :]
    M[..., n:iu, n:iu] = Ad
    M[..., n:iu, :] += Bd[..., :, None] * rm[..., None, :]
    M[..., iu, :] = ru
    if n_delay:
        M[..., iy, :] = ry
        M[..., iy + 1:, iy:size - 1] = np.eye(n_delay - 1)
    return M


def s_plane(mu: np.ndarray, Ts: float) -> np.ndarray:
    """``λ = ln(μ) / Ts`` (principal branch, ``|Im λ| <= π / Ts``), 1/s; ``|μ| <= Z_TINY``
    (a dead-beat mode, μ = 0) gives a large real negative λ, so ζ = 1, not NaN."""
    mu = np.asarray(mu)
    r = np.abs(mu)
    return (np.log(np.maximum(r, Z_TINY)) + 1j * np.where(r > Z_TINY, np.angle(mu), 0.0)) / Ts


CONTINUATION_STEPS = 16
"""Initial number of equal gain steps κ = 0 → 1 of :func:`follow_branch`."""
MIN_STEP = 1.0 / 4096
"""Smallest continuation step; below it a still-ambiguous match raises :class:`BranchError`."""
AMBIGUITY = 0.5
"""A match is clear when the nearest eigenvalue is nearer than AMBIGUITY x the second nearest."""


def follow_branch(matrix_at, start: complex, steps: int = CONTINUATION_STEPS,
                  discrete: bool = True) -> tuple[complex, bool]:
    """Follow one eigenvalue of ``matrix_at(κ)`` from ``κ = 0`` (where it is ``start``) to 1.

    Only the upper half plane is searched (``Im ≥ 0``; a complex pair is followed by its
    upper member, so its conjugate is never mistaken for it). Each step's match is the
    eigenvalue nearest the linear prediction from the last two; a step is halved while the
    nearest is not clearly nearer than the next (:data:`AMBIGUITY`).

    Parameters
    ----------
    matrix_at : callable
        ``matrix_at(kappas)`` → ndarray (K, N, N): the matrices at an array of gains.
    start : complex
        The eigenvalue at κ = 0 (``Im ≥ 0``).
    steps : int
        Initial number of equal steps.
    discrete : bool
        The matrices are discrete-time (the less damped of two is the one of larger
        modulus) or continuous-time (of larger real part).

    Returns
    -------
    (eigenvalue, crossing) : (complex, bool)
        The eigenvalue at κ = 1 on the branch that starts at ``start``; ``crossing`` True when
        two branches met on the way closer than :data:`MIN_STEP` can tell apart (a complex
        pair splitting into two real modes on the real axis, or two modes crossing): there the
        less damped of the two was followed, the conservative choice.

    Examples
    --------
    >>> at = lambda ks: np.array([[[-1.0 + k, 0.0], [0.0, -2.0 * k]] for k in ks])
    >>> follow_branch(at, -1.0, discrete=False)
    (0j, False)
    """
    kappas = np.linspace(0.0, 1.0, steps + 1)
    ev = np.linalg.eigvals(matrix_at(kappas))
    cur, prev, k_cur, k_prev = complex(start.real, abs(start.imag)), 0j, 0.0, 0.0
    crossing = False
    j = 1
    while j < len(kappas):
        k = kappas[j]
        pred = cur if k_cur == k_prev else cur + (cur - prev) * (k - k_cur) / (k_cur - k_prev)
        cand = ev[j][ev[j].imag >= -1e-9 * np.maximum(1.0, np.abs(ev[j]))]
        dist = np.abs(cand - pred)
        order = np.argsort(dist)
        near = dist[order[0]]
        second = dist[order[1]] if dist.size > 1 else math.inf
        h = (k - k_cur) / 2
        if near <= AMBIGUITY * second or near < 1e-12 or h < MIN_STEP:
            pick = cand[order[0]]
            if not (near <= AMBIGUITY * second or near < 1e-12):
                crossing = True
                a, b = cand[order[0]], cand[order[1]]
                less = (abs(b) > abs(a)) if discrete else (b.real > a.real)
                pick = b if less else a
            prev, k_prev = cur, k_cur
            cur, k_cur = complex(pick.real, abs(pick.imag)), float(k)
            j += 1
            continue
        finer = np.array([k_cur + h])
        kappas = np.concatenate([kappas[:j], finer, kappas[j:]])
        ev = np.concatenate([ev[:j], np.linalg.eigvals(matrix_at(finer)), ev[j:]])
    return cur, crossing


@dataclass(frozen=True)
class SampledLoop:
    """The modes of one sampled, delayed closed loop (a lead-lag or PSS on a linear model).

    Attributes
    ----------
    Ts, Td : float
        Sample period and measurement delay, s.
    eigenvalues : ndarray, complex, shape (N,)
        Continuous-time equivalents ``ln(μ) / Ts`` of every loop eigenvalue, 1/s.
    em : complex
        The EM mode of the closed loop (followed from the open loop's), 1/s.
    zeta_em : float
        Its damping ratio.
    zeta_min : float
        The smallest damping ratio of every loop mode.
    em_crossing : bool
        The EM branch met another on the way from the open loop (:func:`follow_branch`).
    stable : bool
        Every ``|μ| < 1``.
    spectral_radius : float
        ``max |μ|``.
    """

    Ts: float
    Td: float
    eigenvalues: np.ndarray
    em: complex
    zeta_em: float
    zeta_min: float
    em_crossing: bool
    stable: bool
    spectral_radius: float


@dataclass(frozen=True)
class HeldPlant:
    """One input-output pair of a linear model held over ``Ts``: what every sampled loop on it
    shares (computed once per design by :func:`held_plant`).

    Attributes
    ----------
    Phi (n, n), Gamma (n, 1), c (1, n) : ndarray
    d : float
    Ts : float
    em0 : complex
        The open loop's EM eigenvalue (upper half plane), 1/s: where the EM branch starts.
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    c: np.ndarray
    d: float
    Ts: float
    em0: complex


def held_plant(lin: LinearModel, input: str, output: str, Ts: float) -> HeldPlant:
    """The pair ``input → output`` of ``lin`` held over ``Ts`` (:class:`HeldPlant`)."""
    i, j = lin.input_index(input), lin.output_index(output)
    Phi, Gamma = zoh(lin.A, lin.B[:, [i]], Ts)
    lam = complex(modal_analysis(lin).em)
    return HeldPlant(Phi, Gamma, lin.C[[j], :], float(lin.D[j, i]), float(Ts),
                     complex(lam.real, abs(lam.imag)))


def loop_of(plant: HeldPlant, ctrl, Td: float | None = None) -> SampledLoop:
    """:func:`sampled_loop` on a plant already held (the design searches call it many times)."""
    Td = float(getattr(ctrl, "Td", 0.0)) if Td is None else float(Td)
    nd = delay_samples(Td, ctrl.Ts)
    Ad, Bd, Cd, Dd = ctrl.discrete_ss()
    p = plant

    def at(kappas: np.ndarray) -> np.ndarray:
        k = np.asarray(kappas, float)
        return sampled_loop_matrix(p.Phi, p.Gamma, p.c, p.d, Ad, Bd, k[:, None] * Cd, k * Dd, nd)

    mu = np.linalg.eigvals(at(np.array([1.0]))[0])
    em_mu, crossing = follow_branch(at, complex(np.exp(p.em0 * ctrl.Ts)))
    lam = s_plane(mu, ctrl.Ts)
    em = complex(s_plane(em_mu, ctrl.Ts))
    rho = float(np.max(np.abs(mu)))
    return SampledLoop(ctrl.Ts, Td, lam, em, float(damping_ratio(em)),
                       float(damping_ratio(lam).min()), crossing, rho < 1.0, rho)


def sampled_loop(lin: LinearModel, ctrl, *, Td: float | None = None) -> SampledLoop:
    """The sampled, delayed loop of a lead-lag or PSS on a linear model, and its modes.

    Parameters
    ----------
    lin : LinearModel
    ctrl : LeadLagController or PSSController
        Anything with ``input``, ``output``, ``Ts``, ``discrete_ss()`` and ``Td``.
    Td : float, optional
        Measurement delay, s (default ``ctrl.Td``).

    Returns
    -------
    SampledLoop

    Examples
    --------
    >>> from owpp_model import solve_operating_point, linearize, SystemParams, OperatingConditions
    >>> from owpp_model.controllers.pss import design_pss
    >>> lin = linearize(solve_operating_point(SystemParams(), OperatingConditions()))
    >>> loop = sampled_loop(lin, design_pss(lin, "omega", 0.15))
    >>> loop.stable and loop.zeta_em >= 0.149
    True
    """
    return loop_of(held_plant(lin, ctrl.input, ctrl.output, ctrl.Ts), ctrl, Td)
