"""Mode shape and participation of one mode (the EM mode by default), for teaching views.

The right eigenvector ``v`` of a mode says how the states move together in it:
state ``k`` oscillates as ``Re(c v_k e^{λt})``, so ``|v_k|`` is its relative
amplitude and ``arg v_k`` its phase. An eigenvector is defined up to a complex
factor; :func:`mode_shape` fixes it as

    v_norm = v · e^{-j arg v_ref} / max_k |v_k|

(``ref`` the rotor angle δ by default): the largest component has magnitude 1
and δ has phase 0, so every other angle is a phase *relative to δ*. The states
carry different units (δ in rad, the others in pu), so magnitudes compare
only within that unit convention; the angles, and the participation factors
``p_k = |v_k w_k|`` (dimensionless, summing to 1), do not depend on it.

The eigenvectors come from :func:`owpp_model.modal_analysis` (the kernel
:mod:`owpp_model.analysis.eigen`); nothing is recomputed here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .modal import ModalAnalysis

__all__ = ["ModeShape", "mode_shape", "normalise_shape"]


@dataclass(frozen=True)
class ModeShape:
    """One mode's normalised right eigenvector and participation factors.

    Attributes
    ----------
    states : tuple of str
        State names, length n.
    eigenvalue : complex
        The mode λ, 1/s.
    index : int
        Its column in ``ModalAnalysis.right``.
    shape : ndarray, complex, shape (n,)
        ``v`` scaled so that ``max |shape| = 1`` and ``arg shape[ref] = 0``
        (units of each state per unit of the largest component).
    participation : ndarray, shape (n,)
        ``p_k = |v_k w_k|`` normalised to sum 1 (dimensionless).
    reference : str
        The state whose phase is 0.
    """

    states: tuple[str, ...]
    eigenvalue: complex
    index: int
    shape: np.ndarray
    participation: np.ndarray
    reference: str

    @property
    def magnitude(self) -> np.ndarray:
        """|shape_k|, shape (n,), in [0, 1]."""
        return np.abs(self.shape)

    @property
    def phase_deg(self) -> np.ndarray:
        """Phase of each state relative to the reference, degrees in (-180, 180], shape (n,)."""
        return np.degrees(np.angle(self.shape))


def normalise_shape(v: np.ndarray, ref: int) -> np.ndarray:
    """Scale an eigenvector so that its largest component is 1 in magnitude and ``v[ref]`` is real > 0.

    Parameters
    ----------
    v : ndarray, complex, shape (n,)
        A right eigenvector (any scaling).
    ref : int
        Index of the state whose phase becomes 0.

    Returns
    -------
    ndarray, complex, shape (n,)

    Raises
    ------
    ValueError
        If ``v[ref]`` is zero (the reference state does not move in this
        mode, so it cannot fix the phase) or ``v`` is zero.
    """
    v = np.asarray(v, dtype=complex)
    vmax = float(np.max(np.abs(v)))
    if vmax == 0.0 or abs(v[ref]) <= 1e-12 * vmax:
        raise ValueError(f"state {ref} does not move in this mode (|v_ref| = {abs(v[ref]):.2e}): "
                         "it cannot serve as the phase reference")
    return v * (abs(v[ref]) / v[ref]) / vmax


def mode_shape(modes: ModalAnalysis, k: int | None = None, reference: str = "delta") -> ModeShape:
    """Normalised mode shape and participation of mode ``k`` (default: the EM mode).

    Parameters
    ----------
    modes : ModalAnalysis
        From :func:`owpp_model.modal_analysis`.
    k : int, optional
        Column of the mode; default ``modes.em_index``.
    reference : str
        State given phase 0 (default the rotor angle ``"delta"``).

    Returns
    -------
    ModeShape

    Raises
    ------
    ValueError
        Unknown reference state, ``k`` out of range, or a reference that does
        not move in the mode.
    """
    if reference not in modes.states:
        raise ValueError(f"unknown reference state {reference!r}; the states are {modes.states}")
    n = len(modes.eigenvalues)
    k = modes.em_index if k is None else int(k)
    if not 0 <= k < n:
        raise ValueError(f"mode index {k} outside 0..{n - 1}")
    shape = normalise_shape(modes.right[:, k], modes.states.index(reference))
    return ModeShape(modes.states, complex(modes.eigenvalues[k]), k, shape,
                     np.array(modes.participation[:, k], dtype=float), reference)
