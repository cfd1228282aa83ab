"""Modal analysis: eigenvalues, damping, frequency, participation, EM mode."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linear import LinearModel


@dataclass(frozen=True)
class ModalAnalysis:
    """Eigen-structure of ``A``.

    Attributes
    ----------
    eigenvalues : ndarray, shape (n,), complex, 1/s
        Sorted by descending imaginary part, then real part.
    damping : ndarray, shape (n,)
        Damping ratio ζ = -Re λ / |λ| (1 for a real negative λ, -1 for a real
        positive one).
    freq_hz : ndarray, shape (n,)
        Damped frequency |Im λ| / 2π, Hz.
    right : ndarray, shape (n, n), complex
        Right eigenvectors (mode shapes) as columns, unit 2-norm.
    left : ndarray, shape (n, n), complex
        Left eigenvectors as rows, ``left @ right = I``.
    participation : ndarray, shape (n_states, n_modes)
        p_ki = |v_ki w_ik|, normalised so each mode's column sums to 1.
    em_index : int
        Index of the electromechanical mode: the mode with Im λ >= 0 whose
        participation of δ and ω together is largest.
    states : tuple of str
    """

    eigenvalues: np.ndarray
    damping: np.ndarray
    freq_hz: np.ndarray
    right: np.ndarray
    left: np.ndarray
    participation: np.ndarray
    em_index: int
    states: tuple[str, ...]

    @property
    def em(self) -> complex:
        """The EM eigenvalue λ_EM, 1/s."""
        return complex(self.eigenvalues[self.em_index])

    def dominant_states(self, k: int, n: int = 2) -> list[str]:
        """Names of the ``n`` states participating most in mode ``k``."""
        order = np.argsort(-self.participation[:, k])[:n]
        return [self.states[i] for i in order]


def modal_analysis(lin: LinearModel) -> ModalAnalysis:
    """Eigen-analysis of a linear model.

    Parameters
    ----------
    lin : LinearModel

    Returns
    -------
    ModalAnalysis

    Raises
    ------
    ValueError
        If A contains non-finite entries or its eigenvectors are defective
        (numerically singular), so that left eigenvectors do not exist.
    """
    A = lin.A
    if not np.all(np.isfinite(A)):
        raise ValueError("A contains NaN or inf; no modal analysis is possible")
    lam, V = np.linalg.eig(A)
    order = np.lexsort((lam.real, -lam.imag))
    lam, V = lam[order], V[:, order]
    if np.linalg.cond(V) > 1e12:
        raise ValueError("A is (numerically) defective: its eigenvectors are not independent")
    W = np.linalg.inv(V)
    P = np.abs(V * W.T)
    P = P / P.sum(axis=0, keepdims=True)
    mag = np.abs(lam)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(mag > 0, -lam.real / np.where(mag > 0, mag, 1.0), 0.0)
    freq = np.abs(lam.imag) / (2 * np.pi)
    idx = [lin.states.index(s) for s in ("delta", "omega")]
    score = P[idx].sum(axis=0)
    score = np.where(lam.imag >= -1e-12, score, -np.inf)
    em = int(np.argmax(score))
    return ModalAnalysis(lam, zeta, freq, V, W, P, em, lin.states)
