"""Modal analysis of a linear model: eigenvalues, damping, frequency, participation, EM mode.

A thin wrapper of the kernel :mod:`owpp_model.analysis.eigen` (where the maths and the
conventions live) that carries the state names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.linear import LinearModel
from .eigen import damping_ratio, eigen, em_index, frequency_hz

__all__ = ["ModalAnalysis", "modal_analysis"]


@dataclass(frozen=True)
class ModalAnalysis:
    """Eigen-structure of ``A``.

    Attributes
    ----------
    eigenvalues : ndarray, shape (n,), complex, 1/s
        Sorted by descending imaginary part, then real part.
    damping : ndarray, shape (n,)
        Damping ratio ζ = -Re λ / |λ| (1 for a real negative λ, -1 for a real
        positive one, 0 at λ = 0); see :func:`owpp_model.analysis.eigen.damping_ratio`.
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
    owpp_model.analysis.eigen.ModalAnalysisError
        (a ValueError) If A contains non-finite entries or its eigenvectors are
        defective (numerically singular), so that left eigenvectors do not exist.
    """
    m = eigen(lin.A, strict=True)
    lam = m.eigenvalues
    em = int(em_index(lam, m.participation, lin.states.index("delta"), lin.states.index("omega")))
    return ModalAnalysis(lam, damping_ratio(lam), frequency_hz(lam), m.right, m.left,
                         m.participation, em, lin.states)
