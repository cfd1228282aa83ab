"""Root locus in the controller gain: the closed-loop modes as K goes from 0 to a multiple of its design.

The loop is the one that runs (:mod:`owpp_model.controllers.sampled_loop`: the
linear model held over ``Ts``, the controller's Tustin realisation, its measurement
delay ``Td``); each loop matrix is
:func:`~owpp_model.controllers.sampled_loop.sampled_loop_matrix` with the
controller's output matrices scaled by ``g`` (the time constants kept), all of them
through the batched eigen kernel (:func:`owpp_model.analysis.eigen.eigen`) in one call, the
eigenvalues ``μ`` mapped to ``λ = ln μ / Ts`` (1/s).

The EM mode is **followed**, not picked: at ``g = 0`` the loop is open and the EM
mode is the plant's own (:attr:`owpp_model.ModalAnalysis.em`); from one gain to the
next the branch is continued (:func:`~owpp_model.controllers.sampled_loop.follow_branch`,
the step refined where two modes are close), so at ``g = 1`` the locus gives exactly
the design's ``em_closed_loop``. ``switched`` marks the gains where the largest-δ+ω-
participation rule would pick another eigenvalue than the followed branch (another
mode has taken over most of the δ and ω participation), so a figure or a reader can
see that the rule and the branch disagree there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..analysis.eigen import eigen, em_index
from ..analysis.modal import ModalAnalysis, modal_analysis
from ..model.linear import LinearModel
from .lead_lag.controller import pair_matrices
from .sampled_loop import delay_samples, follow_branch, s_plane, sampled_loop_matrix, zoh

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
        Every closed-loop eigenvalue, 1/s, sorted as in :func:`owpp_model.analysis.eigen.eigen`.
    em_index : ndarray of int, shape (G,)
        Column of ``em`` in ``eigenvalues`` (-1 where ``em`` is NaN).
    participation : ndarray, shape (G, N, N)
        Closed-loop participation factors (NaN where defective).
    defective : ndarray of bool, shape (G,)
    switched : ndarray of bool, shape (G,)
        The participation rule would pick, at this gain, another eigenvalue than
        the followed EM branch (False at the first gain).
    states : tuple of str
        Plant states, then the controller's and the loop's (:func:`controller_states`).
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
    """Names of a lead-lag's (or PSS's) states in the sampled loop's order: the washout, each
    stage, the held command and the delayed measurements."""
    n = delay_samples(float(getattr(ctrl, "Td", 0.0)), ctrl.Ts)
    return ("washout", *(f"stage {i}" for i in range(1, len(ctrl.stage_list) + 1)), "held command",
            *(f"measurement {k} samples old" for k in range(1, n + 1)))


def closed_loop_stack(lin: LinearModel, ctrl, gains: np.ndarray) -> np.ndarray:
    """Sampled-loop transition matrices with the controller's gain scaled by each of ``gains``.

    Parameters
    ----------
    lin : LinearModel
    ctrl : LeadLagController or PSSController
        Anything with ``input``, ``output``, ``Ts``, ``Td`` and ``discrete_ss()``.
    gains : ndarray, shape (G,)
        Multiples of the controller's gain.

    Returns
    -------
    ndarray, shape (G, N, N)
        Discrete-time (their eigenvalues are μ; ``s_plane`` maps them to 1/s).
    """
    A, b, c, d = pair_matrices(lin, ctrl.input, ctrl.output)
    Phi, Gamma = zoh(A, b, ctrl.Ts)
    Ad, Bd, Cd, Dd = ctrl.discrete_ss()
    nd = delay_samples(float(getattr(ctrl, "Td", 0.0)), ctrl.Ts)
    return np.stack([sampled_loop_matrix(Phi, Gamma, c, d, Ad, Bd, g * Cd, g * Dd, nd)
                     for g in np.asarray(gains, float)])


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
        Negative or non-finite gain multiples, or an empty set of gains.
    """
    g = np.asarray(gains, dtype=float).ravel()
    if g.size == 0 or not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ValueError(f"gain multiples must be finite numbers >= 0, got {g}")
    m = eigen(closed_loop_stack(lin, ctrl, g), strict=False)
    ev = s_plane(m.eigenvalues, ctrl.Ts)
    kd, kw = lin.states.index("delta"), lin.states.index("omega")
    rule = np.asarray(em_index(ev, m.participation, kd, kw)).copy()
    plant = modes if modes is not None else modal_analysis(lin)
    em = np.empty(g.size, complex)
    idx = np.empty(g.size, int)
    switched = np.zeros(g.size, bool)
    order = np.argsort(g, kind="stable")
    mu_prev, g_prev = complex(np.exp(complex(plant.em) * ctrl.Ts)), 0.0
    for i in order:
        if g[i] != g_prev:
            lo, hi = g_prev, g[i]
            mu_prev, _ = follow_branch(lambda ks, lo=lo, hi=hi: closed_loop_stack(
                lin, ctrl, lo + ks * (hi - lo)), mu_prev, steps=2)
            g_prev = g[i]
        em[i] = complex(plant.em) if g[i] == 0 else complex(s_plane(mu_prev, ctrl.Ts))
        idx[i] = int(np.argmin(np.abs(ev[i] - em[i])))
        switched[i] = g[i] > 0 and not m.defective[i] and rule[i] != idx[i] and abs(
            ev[i][rule[i]] - em[i]) > 1e-9 * max(1.0, abs(em[i]))
    return GainLocus(g, float(ctrl.K), em, ev, idx, m.participation, m.defective, switched,
                     (*lin.states, *controller_states(ctrl)))
