"""Root locus in the controller gain: the closed-loop modes as K goes from 0 to a multiple of its design.

The loop is the one the lead-lag and PSS designs use
(:func:`~owpp_model.controllers.lead_lag.closed_loop_A`: the linear model with
the continuous, unlimited controller ``H(s)`` in positive feedback, plant
states first). Only the gain is scaled, ``K -> g K``, the time constants kept:
each closed-loop matrix is built by
:func:`~owpp_model.controllers.lead_lag.loop_matrix` with the controller's
output matrices scaled by ``g``, and all of them go through the batched
eigen kernel (:func:`owpp_model.eigen.eigen`) in one call.

The EM mode at each gain is chosen by the project's one rule
(:func:`owpp_model.eigen.em_index`: the largest δ + ω participation), the
rule the design reports its closed-loop EM eigenvalue by; so at ``g = 1`` the
locus gives exactly ``ctrl.design["em_closed_loop"]``. At ``g = 0`` the loop
is open: the closed-loop matrix is block triangular, its eigenvalues are the
plant's and the controller's, and the EM mode is the plant's own
(:attr:`owpp_model.ModalAnalysis.em`), used there directly because two
identical lead-lag stages make that matrix defective (a repeated pole).
Where the rule's pick is not the eigenvalue nearest the previous gain's EM
mode, another branch has taken over most of the δ and ω participation:
``switched`` marks it, so that a figure does not draw the jump as a path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..eigen import eigen, em_index
from ..linear import LinearModel
from ..modal import ModalAnalysis, modal_analysis
from .lead_lag import loop_matrix, pair_matrices

__all__ = ["DEFAULT_GAINS", "GainLocus", "closed_loop_stack", "controller_states", "gain_locus"]

DEFAULT_GAINS = np.arange(41) / 20.0
"""0, 0.05, ..., 2 times the design gain (exactly 0, 1 and 2 at indices 0, 20 and 40)."""


@dataclass(frozen=True)
class GainLocus:
    """Closed-loop modes at a set of gain multiples (shapes for G gains, N = n + n_c states).

    Attributes
    ----------
    gains : ndarray, shape (G,)
        Multiples g of the design gain (dimensionless).
    K : float
        The design gain, input unit per output unit (sign included).
    em : ndarray, complex, shape (G,)
        The EM eigenvalue at each gain, 1/s; NaN where the closed-loop matrix
        is defective (no participation, no EM rule).
    eigenvalues : ndarray, complex, shape (G, N)
        Every closed-loop eigenvalue, 1/s, sorted as in :func:`owpp_model.eigen.eigen`.
    em_index : ndarray of int, shape (G,)
        Column of ``em`` in ``eigenvalues`` (-1 where ``em`` is NaN).
    participation : ndarray, shape (G, N, N)
        Closed-loop participation factors (NaN where defective).
    defective : ndarray of bool, shape (G,)
    switched : ndarray of bool, shape (G,)
        The EM rule picked, at this gain, an eigenvalue other than the one
        nearest the previous gain's EM eigenvalue (False at the first gain).
    states : tuple of str
        Plant states, then the controller's (:func:`controller_states`).
    """

    gains: np.ndarray
    K: float
    em: np.ndarray
    eigenvalues: np.ndarray
    em_index: np.ndarray
    participation: np.ndarray
    defective: np.ndarray
    switched: np.ndarray
    states: tuple[str, ...]

    def least_stable_other(self) -> np.ndarray:
        """At each gain, the closed-loop eigenvalue other than the EM pair with the largest real
        part, complex, shape (G,), 1/s (NaN where there is no EM mode or no other mode)."""
        ev = self.eigenvalues
        em = self.em[:, None]
        pair = (np.abs(ev - em) <= 1e-12) | (np.abs(ev - np.conj(em)) <= 1e-12)    # NaN em: False
        re = np.where(pair | ~np.isfinite(em), -np.inf, ev.real)
        k = np.argmax(re, axis=1)
        out = ev[np.arange(ev.shape[0]), k].astype(complex)
        out[~np.isfinite(re.max(axis=1))] = np.nan
        return out

    def at(self, g: float) -> complex:
        """The EM eigenvalue at gain multiple ``g`` (one of :attr:`gains`), 1/s."""
        hit = np.flatnonzero(np.abs(self.gains - g) <= 1e-12)
        if hit.size == 0:
            raise ValueError(f"gain multiple {g} is not on this locus (gains {self.gains.min():g} "
                             f"… {self.gains.max():g})")
        return complex(self.em[hit[0]])


def controller_states(ctrl) -> tuple[str, ...]:
    """Names of a lead-lag's (or PSS's) states in ``continuous_ss`` order: the washout, then each stage."""
    return ("washout", *(f"stage {i}" for i in range(1, len(ctrl.stage_list) + 1)))


def closed_loop_stack(lin: LinearModel, ctrl, gains: np.ndarray) -> np.ndarray:
    """Closed-loop state matrices with the controller's gain scaled by each of ``gains``.

    Parameters
    ----------
    lin : LinearModel
    ctrl : LeadLagController or PSSController
        Anything with ``input``, ``output`` and ``continuous_ss()``.
    gains : ndarray, shape (G,)
        Multiples of the controller's gain.

    Returns
    -------
    ndarray, shape (G, N, N)
        ``closed_loop_A(lin, ctrl)`` at ``g = 1``, bit for bit.
    """
    A, b, c, d = pair_matrices(lin, ctrl.input, ctrl.output)
    Ac, Bc, Cc, Dc = ctrl.continuous_ss()
    return np.stack([loop_matrix(A, b, c, d, Ac, Bc, g * Cc, g * Dc) for g in np.asarray(gains, float)])


def _switches(em: np.ndarray, eigenvalues: np.ndarray) -> np.ndarray:
    """True where ``em[i]`` is not the eigenvalue of gain i nearest ``em[i-1]`` (upper half plane)."""
    out = np.zeros(em.shape, bool)
    if em.size < 2:
        return out
    ev = eigenvalues[1:]
    dist = np.where(ev.imag >= -1e-12, np.abs(ev - em[:-1, None]), np.inf)     # (G-1, N)
    dist = np.where(np.isnan(dist), np.inf, dist)
    nearest = ev[np.arange(ev.shape[0]), np.argmin(dist, axis=1)]
    ok = np.isfinite(em[1:]) & np.isfinite(em[:-1])
    out[1:] = ok & (np.abs(nearest - em[1:]) > 1e-12 * np.maximum(1.0, np.abs(em[1:])))
    return out


def gain_locus(lin: LinearModel, ctrl, gains: np.ndarray = DEFAULT_GAINS,
               modes: ModalAnalysis | None = None) -> GainLocus:
    """The EM mode (and every closed-loop mode) as the controller gain goes through ``gains`` × K.

    Parameters
    ----------
    lin : LinearModel
        The plant the controller was designed on.
    ctrl : LeadLagController or PSSController
        The designed controller (its ``K`` is the 1× gain).
    gains : array_like, shape (G,)
        Gain multiples, >= 0 (default :data:`DEFAULT_GAINS`, 0 … 2 in 41 steps).
    modes : ModalAnalysis, optional
        The plant's modes (its EM mode is the locus at ``g = 0``); computed if omitted.

    Returns
    -------
    GainLocus

    Raises
    ------
    ValueError
        Negative or non-finite gain multiples, an empty set of gains, or an
        algebraic loop (``1 - g Dc D = 0``).
    """
    g = np.asarray(gains, dtype=float).ravel()
    if g.size == 0 or not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ValueError(f"gain multiples must be finite numbers >= 0, got {g}")
    m = eigen(closed_loop_stack(lin, ctrl, g))
    kd, kw = lin.states.index("delta"), lin.states.index("omega")
    idx = np.asarray(em_index(m.eigenvalues, m.participation, kd, kw)).copy()
    em = m.eigenvalues[np.arange(g.size), idx]
    open_loop = g == 0.0
    if open_loop.any():
        plant = modes if modes is not None else modal_analysis(lin)
        em[open_loop] = plant.em
        idx[open_loop] = [int(np.argmin(np.abs(ev - plant.em))) for ev in m.eigenvalues[open_loop]]
    bad = m.defective & ~open_loop
    em[bad] = np.nan
    idx[bad] = -1
    return GainLocus(g, float(ctrl.K), em, m.eigenvalues, idx, m.participation, m.defective,
                     _switches(em, m.eigenvalues), (*lin.states, *controller_states(ctrl)))
