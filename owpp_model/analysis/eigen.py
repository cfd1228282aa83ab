"""Eigen-analysis kernel: modes, participation, the EM-mode rule, damping, PBH measures, residues.

Every function works on one state matrix or a stack of them: ``A`` has shape
``(..., n, n)`` and every result carries the same leading axes ``...``. The
single-point pipeline (:func:`owpp_model.modal_analysis`,
:func:`owpp_model.pbh_measures`), the Fig. 3 sweep (:mod:`owpp_model.analysis.sweep`)
and the lead-lag design (:func:`em_mode` on closed-loop matrices) all call
these functions; the maths exists only here.

Conventions
-----------
- Eigenvalues λ (1/s) are sorted by descending imaginary part, then ascending
  real part (so a complex pair appears upper half first).
- Right eigenvectors ``V`` are columns (``A V = V diag(λ)``, unit 2-norm as
  LAPACK returns them); left eigenvectors ``W`` are the rows of ``V^-1``, so
  ``W V = I``.
- Participation ``p_ki = |V_ki W_ik|``, each mode's column normalised to sum 1.
- The electromechanical (EM) mode is the mode with Im λ >= 0 (to
  :data:`EM_IMAG_TOL`) whose participation of the rotor angle δ and speed ω
  together is largest.
- Damping ratio ``ζ = -Re λ / |λ|``; ``ζ = 0`` at λ = 0 (a pole at the origin
  is not damped: it neither decays nor oscillates).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = [
    "DEFECTIVE_COND", "DEFECTIVE_MESSAGE", "EM_IMAG_TOL", "ModalAnalysisError", "ModeMeasures", "Modes",
    "damping_ratio", "eigen", "em_index", "em_mode", "frequency_hz", "mode_measures",
    "participation_factors",
]

EM_IMAG_TOL = 1e-12
"""A mode with Im λ >= -EM_IMAG_TOL (1/s) counts as the upper half plane
(real modes included) when the EM mode is chosen."""

DEFECTIVE_COND = 1e12
"""A matrix whose eigenvector matrix has a 2-norm condition number above this
is treated as defective: its left eigenvectors and participation factors are
not meaningful."""


DEFECTIVE_MESSAGE = "A is (numerically) defective: its eigenvectors are not independent"
"""What :class:`ModalAnalysisError` (and a sweep's infeasible point) says of a defective matrix."""


class ModalAnalysisError(ValueError):
    """The state matrix has no usable eigen-structure (non-finite entries, or defective)."""


@dataclass(frozen=True)
class Modes:
    """Eigen-structure of a stack of state matrices (shapes for ``A`` of shape (..., n, n)).

    Attributes
    ----------
    eigenvalues : ndarray, complex, shape (..., n)
        λ, 1/s, sorted by descending imaginary part, then real part.
    right : ndarray, complex, shape (..., n, n)
        Right eigenvectors as columns, unit 2-norm.
    left : ndarray, complex, shape (..., n, n)
        Left eigenvectors as rows, ``left @ right = I``; NaN where defective.
    participation : ndarray, shape (..., n_states, n_modes)
        Normalised participation factors; NaN where defective.
    defective : ndarray of bool, shape (...)
        The eigenvector matrix is numerically singular (cond > :data:`DEFECTIVE_COND`).
    """

    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray
    participation: np.ndarray
    defective: np.ndarray


def participation_factors(right: np.ndarray, left: np.ndarray) -> np.ndarray:
    """Participation ``p_ki = |V_ki W_ik|``, normalised so each mode's column sums to 1.

    Parameters
    ----------
    right : ndarray, shape (..., n, n)
        Right eigenvectors as columns.
    left : ndarray, shape (..., n, n)
        Left eigenvectors as rows (``left @ right = I``).

    Returns
    -------
    ndarray, shape (..., n_states, n_modes)
    """
    P = np.abs(right * np.swapaxes(left, -1, -2))
    return P / P.sum(axis=-2, keepdims=True)


def eigen(A: np.ndarray, *, strict: bool = False) -> Modes:
    """Sorted eigenvalues, right and left eigenvectors and participation of every matrix.

    Parameters
    ----------
    A : ndarray, shape (..., n, n)
        Real or complex state matrices, 1/s.
    strict : bool
        Raise if any matrix is defective. Otherwise defective matrices are
        flagged in ``Modes.defective`` (their ``left`` and ``participation``
        are NaN).

    Returns
    -------
    Modes

    Raises
    ------
    ModalAnalysisError
        If ``A`` contains NaN or inf, or (``strict``) a matrix is defective.
    """
    A = np.asarray(A)
    if not np.isfinite(A).all():
        raise ModalAnalysisError("A contains NaN or inf; no modal analysis is possible")
    lam, V = np.linalg.eig(A)
    order = np.lexsort((lam.real, -lam.imag), axis=-1)
    if lam.ndim == 1:                       # one matrix: plain indexing is the cheaper same thing
        lam, V = lam[order], V[:, order]
    else:
        lam = np.take_along_axis(lam, order, axis=-1)
        V = np.take_along_axis(V, order[..., None, :], axis=-1)
    s = np.linalg.svd(V, compute_uv=False)
    defective = ~(s[..., 0] <= DEFECTIVE_COND * s[..., -1])     # cond(V) > limit, NaN included
    if not defective.any():
        W = np.linalg.inv(V)
    elif strict:
        raise ModalAnalysisError(DEFECTIVE_MESSAGE)
    else:
        W = np.full(V.shape, np.nan, dtype=V.dtype)
        good = ~defective
        W[good] = np.linalg.inv(V[good])
    return Modes(lam, V, W, participation_factors(V, W), defective)


def em_index(eigenvalues: np.ndarray, participation: np.ndarray, k_delta: int,
             k_omega: int) -> np.ndarray:
    """Index of the EM mode: largest δ + ω participation among the modes with Im λ >= 0.

    Parameters
    ----------
    eigenvalues : ndarray, complex, shape (..., n)
    participation : ndarray, shape (..., n_states, n)
    k_delta, k_omega : int
        Rows of the rotor-angle and speed states in ``participation``.

    Returns
    -------
    ndarray of int, shape (...)
        0-d for a single matrix (use ``int()``).
    """
    score = participation[..., k_delta, :] + participation[..., k_omega, :]
    score = np.where(eigenvalues.imag >= -EM_IMAG_TOL, score, -np.inf)
    return np.argmax(score, axis=-1)


ORIGIN_TOL = 1e-10
"""|λ| (1/s) at or below which an eigenvalue is at the origin to rounding (time constant
above 10^10 s): its damping ratio is 0, not the ±1 its sign of rounding would give."""


def damping_ratio(lam: np.ndarray | complex) -> np.ndarray:
    """Damping ratio ζ = -Re λ / |λ| of eigenvalues (any shape).

    ζ = 1 for a real negative λ, -1 for a real positive one, and by definition
    ζ = 0 at λ = 0 (a pole at the origin is not damped), which includes every
    |λ| ≤ :data:`ORIGIN_TOL` (an eigenvalue at the origin computed as ±1e-16,
    e.g. the DC link's at zero power, is at the origin). NaN stays NaN.

    Parameters
    ----------
    lam : array_like, complex, any shape, 1/s

    Returns
    -------
    ndarray, float, the shape of ``lam`` (0-d for a scalar; use ``float()``)
    """
    lam = np.asarray(lam)
    mag = np.abs(lam)
    zero = mag <= ORIGIN_TOL
    return np.where(zero, 0.0, -lam.real / np.where(zero, 1.0, mag))


def frequency_hz(lam: np.ndarray | complex) -> np.ndarray:
    """Damped frequency |Im λ| / 2π in Hz of eigenvalues λ in 1/s (any shape)."""
    return np.abs(np.asarray(lam).imag) / (2 * np.pi)


def em_mode(A: np.ndarray, k_delta: int, k_omega: int) -> tuple[complex, np.ndarray]:
    """(EM eigenvalue, all eigenvalues) of a (possibly closed-loop) state matrix whose first
    states are the plant's; the EM rule applied to participation of states k_delta and k_omega.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        State matrix, 1/s (plant states first, then e.g. a controller's).
    k_delta, k_omega : int
        Indices of the rotor angle δ and speed ω among the states.

    Returns
    -------
    em : complex
        The EM eigenvalue, 1/s.
    eigenvalues : ndarray, complex, shape (n,)
        All eigenvalues, sorted as in :func:`eigen`.

    Raises
    ------
    ModalAnalysisError
        If ``A`` is non-finite or defective (participation is then undefined).
    """
    modes = eigen(A, strict=True)
    k = int(em_index(modes.eigenvalues, modes.participation, k_delta, k_omega))
    return complex(modes.eigenvalues[k]), modes.eigenvalues


class ModeMeasures(NamedTuple):
    """Input-output measures of one mode per matrix (shapes for ``m`` inputs, ``p`` outputs).

    Attributes
    ----------
    controllability : ndarray, shape (..., m)
        σ_min([λI - A, b_i]) (the paper's measure; units of b_i).
    observability : ndarray, shape (..., p)
        σ_min([λI - A; c_j]) (units of c_j).
    ctrl_geom : ndarray, shape (..., m)
        |w b_i| / (||w|| ||b_i||) in [0, 1]; 0 where b_i = 0.
    obs_geom : ndarray, shape (..., p)
        |c_j v| / (||c_j|| ||v||) in [0, 1]; 0 where c_j = 0.
    residues : ndarray, complex, shape (..., p, m)
        R[j, i] = (c_j v)(w b_i) / (w v): independent of how v and w are scaled.
    """

    controllability: np.ndarray
    observability: np.ndarray
    ctrl_geom: np.ndarray
    obs_geom: np.ndarray
    residues: np.ndarray


def _pbh_sigma_min(lam: np.ndarray, A: np.ndarray, B: np.ndarray,
                   C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """σ_min of ``[λI - A, b_i]`` for every column of B and of ``[λI - A; c_j]`` for every row of C."""
    n = A.shape[-1]
    L = lam[..., None, None] * np.eye(n) - A                       # (..., n, n)
    lead = L.shape[:-2]
    Mc = np.empty(lead + (B.shape[-1], n, n + 1), complex)          # (..., m, n, n+1)
    Mc[..., :n] = L[..., None, :, :]
    Mc[..., n] = np.swapaxes(B, -1, -2)
    Mo = np.empty(lead + (C.shape[-2], n + 1, n), complex)          # (..., p, n+1, n)
    Mo[..., :n, :] = L[..., None, :, :]
    Mo[..., n, :] = C
    return (np.linalg.svd(Mc, compute_uv=False)[..., -1],
            np.linalg.svd(Mo, compute_uv=False)[..., -1])


def _cosine(proj: np.ndarray, vec_norm: np.ndarray, other_norm: np.ndarray) -> np.ndarray:
    """|proj| / (vec_norm other_norm), 0 where ``other_norm`` (a column of B, a row of C) is 0."""
    nz = other_norm > 0
    return np.where(nz, np.abs(proj) / (vec_norm[..., None] * np.where(nz, other_norm, 1.0)), 0.0)


def mode_measures(lam: np.ndarray | complex, v: np.ndarray, w: np.ndarray, A: np.ndarray,
                  B: np.ndarray, C: np.ndarray) -> ModeMeasures:
    """PBH σ_min, geometric cosines and residues of one mode of each matrix.

    Parameters
    ----------
    lam : complex or ndarray, shape (...)
        The mode, 1/s.
    v : ndarray, complex, shape (..., n)
        Its right eigenvector (any scaling).
    w : ndarray, complex, shape (..., n)
        Its left eigenvector (any scaling; ``w v`` need not be 1).
    A : ndarray, shape (..., n, n)
    B : ndarray, shape (..., n, m)
        The input columns b_i evaluated.
    C : ndarray, shape (..., p, n)
        The output rows c_j evaluated.

    Returns
    -------
    ModeMeasures
    """
    ctrl, obs = _pbh_sigma_min(np.asarray(lam), A, B, C)
    wb = (w[..., None, :] @ B)[..., 0, :]                           # (..., m)
    cv = (C @ v[..., None])[..., 0]                                 # (..., p)
    wv = (w[..., None, :] @ v[..., None])[..., 0, 0]                # (...)
    cg = _cosine(wb, np.linalg.norm(w, axis=-1), np.linalg.norm(B, axis=-2))
    og = _cosine(cv, np.linalg.norm(v, axis=-1), np.linalg.norm(C, axis=-1))
    R = cv[..., :, None] * wb[..., None, :] / wv[..., None, None]
    return ModeMeasures(ctrl, obs, cg, og, R)
