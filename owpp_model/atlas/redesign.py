"""The lead-lag re-designed at every cell, batched: residue compensation and a gain iteration.

The design is the classical one of
:func:`owpp_model.controllers.lead_lag.controller.residue_lead_lag`, on the sampled, delayed loop that
runs (plants held over ``Ts``, the lead-lag's Tustin realisation, ``Td`` of delay): two identical
stages give ``R H(λ)`` a phase of 180° (the gain's sign flipped when that
needs less compensation), and the gain is the one at which the closed-loop
EM mode reaches the target damping ratio. ``residue_lead_lag`` finds that
gain by a grid and a bisection on one cell (~100 eigen-decompositions); here
it is the root of ``ζ_EM(K) - ζ_target`` found by a secant iteration in
``log K`` from the first-order estimate, on all cells at once (one batched
eigen call per iteration, on the cells not yet converged). Where the residue
design reaches its target, both find the same gain (the first crossing of the
target); where the target cannot be reached (or only with another mode unstable)
the cell is marked ``reached = False`` and gets the gain with the best
``min(ζ_EM, ζ_min)`` among the iterates and a 13-point log grid over ±3
decades refined by a golden-section search between the grid neighbours of
the best point (``residue_lead_lag`` takes the best of 61 grid points, so
there the two may differ). The optimiser fallback of :func:`owpp_model.design_lead_lag` is not
used: it is a per-cell Nelder-Mead search, far too slow for a map.

The *fixed* lead-lag of the atlas is this design at the design point alone,
so at the design point's cell the fixed and the re-designed controllers are
the same.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..analysis.eigen import damping_ratio
from ..controllers.lead_lag.controller import OSCILLATORY_MIN_IMAG
from ..controllers.sampled_loop import delay_samples, s_plane, zoh
from .loop import LoopModes, lead_lag_ss, loop_modes, sampled_loops

__all__ = ["Redesign", "compensation_batched", "redesign_lead_lag"]

GAIN_TOL = 1e-10
"""|ζ_EM(K) - ζ_target| at which the gain iteration stops."""
MAX_ITER = 25
"""Secant iterations at most."""
MAX_LOG_STEP = 1.5
"""Largest change of ln K in one iteration."""
LOG_SPAN = 3 * math.log(10)
"""ln K stays within ±3 decades of the first-order estimate (the span residue_lead_lag searches)."""
GRID_POINTS = 13
"""Gains tried (log-spaced over ±3 decades) where the target is out of reach."""
GOLDEN_STEPS = 20
"""Golden-section steps refining the best grid gain there (the bracket shrinks by 0.618 each)."""


class Redesign(NamedTuple):
    """Lead-lag designs at ``N`` cells (NaN where no design exists).

    Attributes
    ----------
    K : ndarray, shape (N,)
        Gain, sign included.
    T1, T2 : ndarray, shape (N,)
        Stage time constants, s (two identical stages).
    reached : ndarray of bool, shape (N,)
        The EM mode has the target damping and every mode is stable.
    errors : tuple of str
        Why a cell has no design (non-oscillatory EM mode, zero residue), else ``""``.
    """

    K: np.ndarray
    T1: np.ndarray
    T2: np.ndarray
    reached: np.ndarray
    errors: tuple[str, ...]


def compensation_batched(lam: np.ndarray, R: np.ndarray, Tw: float, n: int = 2
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`owpp_model.controllers.lead_lag.controller.compensation` on arrays: (sign, T1, T2),
    each (N,)."""
    wash = lam * Tw / (1 + lam * Tw)
    phi = math.pi - np.angle(R) - np.angle(wash)
    phi = (phi + math.pi) % (2 * math.pi) - math.pi
    flip = np.abs(phi) > math.pi / 2
    sign = np.where(flip, -1.0, 1.0)
    phi = np.where(flip, phi - np.copysign(math.pi, phi), phi)
    wc = np.abs(lam)
    phs = phi / n
    T1 = T2 = 1.0 / wc
    active = np.ones(lam.shape, dtype=bool)
    for _ in range(30):
        sn = np.sin(np.clip(phs, -1.4, 1.4))
        alpha = (1 + sn) / (1 - sn)
        t2 = 1.0 / (wc * np.sqrt(alpha))
        T1, T2 = np.where(active, alpha * t2, T1), np.where(active, t2, T2)
        err = phi - n * np.angle((1 + lam * T1) / (1 + lam * T2))
        active &= ~(np.abs(err) < 1e-10)
        if not active.any():
            break
        phs = np.where(active, phs + err / n, phs)
    return sign, T1, T2


def _evaluate(Phi, Gamma, c, d, K, T1, T2, Tw, Ts, nd) -> tuple[np.ndarray, np.ndarray]:
    """(ζ_EM, ζ_min) of the sampled, delayed loops with gains K (one quick eigen call)."""
    stages = np.stack([np.stack([T1, T2], -1)] * 2, axis=1)
    M = sampled_loops(Phi, Gamma, c, d, *lead_lag_ss(K, Tw, stages), Ts, nd)
    modes = loop_modes(M, quick=True, to_s=lambda z: s_plane(z, Ts))
    return damping_ratio(modes.em), modes.zeta_min


def _residues(A, b, c, open_loop: LoopModes) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """EM eigenvalue, residue R = (c v)(w b)/(w v), and why a cell cannot be designed."""
    ar = np.arange(A.shape[0])
    e = open_loop.em_index
    lam = open_loop.em
    v, w = open_loop.right[ar, :, e], open_loop.left[ar, e, :]
    cv = (c @ v[..., None])[:, 0, 0]
    wb = (w[:, None, :] @ b)[:, 0, 0]
    wv = np.sum(w * v, axis=-1)
    R = cv * wb / wv
    scale = (np.linalg.norm(b[:, :, 0], axis=-1) * np.linalg.norm(c[:, 0, :], axis=-1)
             * np.linalg.norm(v, axis=-1) * np.linalg.norm(w, axis=-1) / np.abs(wv))
    errors = []
    for k in range(A.shape[0]):
        if not np.isfinite(lam[k]):
            errors.append("the open loop is defective: no EM mode to design for")
        elif not abs(lam[k].imag) >= OSCILLATORY_MIN_IMAG:
            errors.append("the EM mode is not oscillatory here: there is no swing to damp")
        elif scale[k] == 0 or abs(R[k]) <= 1e-9 * scale[k]:
            errors.append("the residue is zero: the pair cannot act on the EM mode")
        else:
            errors.append("")
    return lam, R, errors


def redesign_lead_lag(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray,
                      open_loop: LoopModes, zeta: float, Tw: float, *, Ts: float = 0.01,
                      Td: float = 0.0) -> Redesign:
    """Residue lead-lag designs at ``N`` cells at once (see the module docstring).

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
    b : ndarray, shape (N, n, 1)
    c : ndarray, shape (N, 1, n)
    d : ndarray, shape (N,)
        The plant and the pair (input column, output row, feedthrough).
    open_loop : LoopModes
        :func:`~owpp_model.atlas.loop.loop_modes` of ``A``.
    zeta : float
        Target damping ratio of the EM mode, in (0, 1).
    Tw : float
        Washout, s.
    Ts, Td : float
        Sample period and measurement delay, s: the damping ratios are the sampled, delayed
        loop's (:mod:`owpp_model.controllers.sampled_loop`), and the compensated phase includes
        the hold's half sample and the delay (:func:`~owpp_model.controllers.lead_lag.controller.loop_lag`).

    Returns
    -------
    Redesign
    """
    lam, R, errors = _residues(A, b, c, open_loop)
    N = A.shape[0]
    K = np.full(N, np.nan)
    T1, T2, reached = K.copy(), K.copy(), np.zeros(N, dtype=bool)
    ok = np.array([not e for e in errors])
    if not ok.any():
        return Redesign(K, T1, T2, reached, tuple(errors))
    idx = np.flatnonzero(ok)
    lm, Rm = lam[idx], R[idx]
    sign, t1, t2 = compensation_batched(lm, Rm * np.exp(-lm * (Td + 0.5 * Ts)), Tw)
    h1 = sign * (lm * Tw / (1 + lm * Tw)) * ((1 + lm * t1) / (1 + lm * t2)) ** 2
    sigma_t = -zeta * np.abs(lm.imag) / math.sqrt(1 - zeta**2)
    K0 = np.maximum(np.abs(sigma_t - lm.real) / np.abs(Rm * h1), 1e-12)
    Phi, Gamma = zoh(A[idx], b[idx], Ts)
    s = _secant(Phi, Gamma, c[idx], d[idx], K0, sign, t1, t2, zeta, Tw, Ts, delay_samples(Td, Ts))
    K[idx], T1[idx], T2[idx] = sign * np.exp(s[0]), t1, t2
    reached[idx] = s[1]
    return Redesign(K, T1, T2, reached, tuple(errors))


def _secant(Phi, Gamma, c, d, K0, sign, T1, T2, zeta, Tw, Ts, nd) -> tuple[np.ndarray, np.ndarray]:
    """ln|K| with ζ_EM = zeta per cell, and whether the target is reached with all modes stable."""
    lo, hi = np.log(K0) - LOG_SPAN, np.log(K0) + LOG_SPAN

    def f(idx, s):
        z_em, z_min = _evaluate(Phi[idx], Gamma[idx], c[idx], d[idx], sign[idx] * np.exp(s),
                                T1[idx], T2[idx], Tw, Ts, nd)
        return z_em - zeta, np.minimum(z_em, z_min), z_min

    s0 = np.log(K0)
    f0, score0, zmin0 = f(slice(None), s0)
    best_s, best_score = s0.copy(), np.nan_to_num(score0, nan=-np.inf)
    converged = np.abs(f0) < GAIN_TOL
    out, reached = s0.copy(), converged & (zmin0 > 0)
    act = np.flatnonzero(~converged)
    s1 = np.clip(s0 + np.where(f0 < 0, 0.2, -0.2), lo, hi)[act]
    s0, f0 = s0[act], f0[act]
    for _ in range(MAX_ITER):
        if not act.size:
            break
        f1, score1, zmin1 = f(act, s1)
        better = np.nan_to_num(score1, nan=-np.inf) > best_score[act]
        best_s[act[better]], best_score[act[better]] = s1[better], score1[better]
        conv = np.abs(f1) < GAIN_TOL
        converged[act[conv]] = True
        out[act[conv]], reached[act[conv]] = s1[conv], zmin1[conv] > 0
        slope = (f1 - f0) / (s1 - s0)
        usable = np.isfinite(slope) & (slope != 0)
        step = np.where(usable, -f1 / np.where(usable, slope, 1.0), np.where(f1 < 0, 0.5, -0.5))
        step = np.clip(np.nan_to_num(step, nan=0.5), -MAX_LOG_STEP, MAX_LOG_STEP)
        s2 = np.clip(s1 + step, lo[act], hi[act])
        keep = ~conv & np.isfinite(f1) & (s2 != s1)
        act, s0, f0, s1 = act[keep], s1[keep], f1[keep], s2[keep]
    missed = ~reached
    if missed.any():    # the target is out of reach: the best gain of a grid, as residue_lead_lag
        m = np.flatnonzero(missed)
        grid = np.linspace(-LOG_SPAN, LOG_SPAN, GRID_POINTS)
        sg = (np.log(K0[m])[:, None] + grid).ravel()
        cells = np.repeat(m, grid.size)
        _, score, _ = f(cells, sg)
        score = np.nan_to_num(score, nan=-np.inf).reshape(m.size, grid.size)
        k = np.argmax(score, axis=1)
        base = np.log(K0[m])
        left = base + grid[np.maximum(k - 1, 0)]
        right = base + grid[np.minimum(k + 1, grid.size - 1)]
        s_top, top = _golden(lambda s: np.nan_to_num(f(m, s)[1], nan=-np.inf), left, right)
        use = top > best_score[m]
        best_s[m[use]] = s_top[use]
        out[m] = best_s[m]
    return out, reached


def _golden(score, a: np.ndarray, b: np.ndarray, n: int = GOLDEN_STEPS
            ) -> tuple[np.ndarray, np.ndarray]:
    """Batched golden-section search of the maximum of ``score`` on ``[a, b]`` (each cell its own)."""
    r = (math.sqrt(5) - 1) / 2
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = score(c), score(d)
    for _ in range(n):
        left = fc >= fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        c_new, d_new = b - r * (b - a), a + r * (b - a)
        probe = score(np.where(left, c_new, d_new))
        fc, fd = np.where(left, probe, fd), np.where(left, fc, probe)
        c, d = np.where(left, c_new, d), np.where(left, c, d_new)
    best = fc >= fd
    return np.where(best, c, d), np.where(best, fc, fd)
