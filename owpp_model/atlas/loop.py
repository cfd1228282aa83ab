"""Batched closed loops: plant pairs, lead-lag state spaces and closed-loop modes over many cells.

The stacked counterparts of :func:`owpp_model.controllers.lead_lag.controller.series_ss`,
:func:`~owpp_model.controllers.lead_lag.controller.loop_matrix` and
:func:`owpp_model.analysis.eigen.em_mode`, written with the same arithmetic in the same
order, so that a cell of the stack equals the one-cell computation to
round-off (``tests/test_atlas.py`` checks 1e-10). The eigenvalues of a whole
stack come from one call of the eigen kernel (:func:`owpp_model.analysis.eigen.eigen`,
``np.linalg.eig`` on the stack: the EM rule needs the eigenvectors for the
participation factors, so ``eigvals`` alone would not do).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..analysis.eigen import Modes, damping_ratio, eigen, em_index, participation_factors
from ..controllers.sampled_loop import sampled_loop_matrix, tustin
from ..model.linear import UnknownSignalError, batched_jacobians
from ..model.options import ModelOptions
from ..model.params import SystemParams

__all__ = ["LoopModes", "PlantPairs", "lead_lag_ss", "loop_matrices", "loop_modes", "plant_pairs",
           "sampled_loops"]


class PlantPairs(NamedTuple):
    """The plant at ``N`` cells and its input-output pairs.

    Attributes
    ----------
    A : ndarray, shape (N, n, n)
    pairs : dict of (input, output) -> (b (N, n, 1), c (N, 1, n), d (N,))
    """

    A: np.ndarray
    pairs: dict


class LoopModes(NamedTuple):
    """Modes of ``N`` closed (or open) loops.

    Attributes
    ----------
    zeta_min : ndarray, shape (N,)
        Smallest damping ratio of all eigenvalues.
    em : ndarray, complex, shape (N,)
        The EM eigenvalue, 1/s (NaN where the matrix is defective).
    eigenvalues : ndarray, complex, shape (N, n)
    right, left : ndarray, complex, shape (N, n, n)
        Eigenvectors (columns) and their inverse (rows), as :class:`owpp_model.analysis.eigen.Modes`.
    em_index : ndarray of int, shape (N,)
    """

    zeta_min: np.ndarray
    em: np.ndarray
    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray
    em_index: np.ndarray


def plant_pairs(params: SystemParams, options: ModelOptions, x0: np.ndarray, u0: np.ndarray,
                pairs: list[tuple[str, str]]) -> PlantPairs:
    """Plant matrices at ``N`` steady states in one complex-step evaluation.

    Parameters
    ----------
    params, options
    x0 : ndarray, shape (N, nx)
    u0 : ndarray, shape (N, nu)
        ``options.state_vector()`` / ``options.input_vector()`` order.
        Feasible steady states only.
    pairs : list of (input, output)

    Raises
    ------
    UnknownSignalError
        An input or output the model (with these options) does not have.
    """
    for i, o in pairs:
        if i not in options.inputs():
            raise UnknownSignalError(f"unknown input {i!r}; this model has inputs {options.inputs()}")
        if o not in options.outputs():
            raise UnknownSignalError(f"unknown output {o!r}; this model has outputs {options.outputs()}")
    J, Y = batched_jacobians(params, options, np.concatenate([x0, u0], axis=1))
    sv = options.state_vector()
    si = [sv.index(s) for s in options.states()]
    nx = len(sv)
    A = np.ascontiguousarray(J[:, si][:, :, si])
    out = {}
    for i, o in pairs:
        ki, ko = nx + options.input_vector().index(i), options.output_vector().index(o)
        out[(i, o)] = (np.ascontiguousarray(J[:, si, ki][:, :, None]),
                       np.ascontiguousarray(Y[:, ko, si][:, None, :]), Y[:, ko, ki].copy())
    return PlantPairs(A, out)


def lead_lag_ss(K: np.ndarray, Tw: float, stages: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State spaces of ``N`` lead-lags ``K sTw/(1+sTw) prod (1+sT1)/(1+sT2)``.

    Parameters
    ----------
    K : ndarray, shape (N,)
        Gains (sign included).
    Tw : float
        Washout, s.
    stages : ndarray, shape (N, s, 2)
        (T1, T2) of each stage, s.

    Returns
    -------
    Ac (N, 1+s, 1+s), Bc (N, 1+s, 1), Cc (N, 1, 1+s), Dc (N,)
        As :func:`owpp_model.controllers.lead_lag.controller.series_ss`, cell by cell.
    """
    N, s = stages.shape[:2]
    n = 1 + s
    A, B, C = np.zeros((N, n, n)), np.zeros((N, n, 1)), np.zeros((N, 1, n))
    A[:, 0, 0], B[:, 0, 0], C[:, 0, 0] = -1.0 / Tw, 1.0 / Tw, -1.0
    D = np.ones(N)
    for k in range(1, n):
        T1, T2 = stages[:, k - 1, 0], stages[:, k - 1, 1]
        r = T1 / T2
        A[:, k, :k] = C[:, 0, :k] / T2[:, None]
        A[:, k, k] = -1.0 / T2
        B[:, k, 0] = D / T2
        C[:, 0, :k] *= r[:, None]
        C[:, 0, k] = 1.0 - r
        D = D * r
    return A, B, K[:, None, None] * C, K * D


def loop_matrices(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, Ac: np.ndarray,
                  Bc: np.ndarray, Cc: np.ndarray, Dc: np.ndarray) -> np.ndarray:
    """Closed-loop state matrices of ``N`` plants with controllers in positive feedback.

    Shapes: plant ``A (N, n, n), b (N, n, 1), c (N, 1, n), d (N,)``; controller
    ``Ac (N, m, m), Bc (N, m, 1), Cc (N, 1, m), Dc (N,)``, or one controller
    without the leading axis (the same in every cell). Cells with an algebraic
    loop (``1 - Dc d = 0``) are NaN.

    Returns
    -------
    ndarray, shape (N, n + m, n + m)
        Plant states first, as :func:`owpp_model.controllers.lead_lag.controller.loop_matrix`.
    """
    N, n = A.shape[0], A.shape[1]
    Ac, Bc, Cc = (np.broadcast_to(M, (N,) + M.shape[-2:]) for M in (Ac, Bc, Cc))
    dc = np.broadcast_to(np.asarray(Dc, dtype=float).reshape(-1), (N,))
    m = Ac.shape[1]
    den = 1 - dc * d
    singular = np.abs(den) < 1e-12
    g = (1.0 / np.where(singular, 1.0, den))[:, None, None]
    dc3, d3 = dc[:, None, None], d[:, None, None]
    out = np.empty((N, n + m, n + m))
    out[:, :n, :n] = A + g * dc3 * (b @ c)
    out[:, :n, n:] = g * (b @ Cc)
    out[:, n:, :n] = (1 + d3 * g * dc3) * (Bc @ c)
    out[:, n:, n:] = Ac + d3 * g * (Bc @ Cc)
    out[singular] = np.nan
    return out


def sampled_loops(Phi: np.ndarray, Gamma: np.ndarray, c: np.ndarray, d: np.ndarray, Ac: np.ndarray,
                  Bc: np.ndarray, Cc: np.ndarray, Dc: np.ndarray, Ts: float, n_delay: int
                  ) -> np.ndarray:
    """Sampled, delayed loops of ``N`` held plants with lead-lags (one shared, or one per cell).

    Parameters
    ----------
    Phi (N, n, n), Gamma (N, n, 1) : ndarray
        The plants held over ``Ts`` (:func:`owpp_model.controllers.sampled_loop.zoh` of a stack).
    c (N, 1, n), d (N,) : ndarray
    Ac (m, m) or (N, m, m), Bc (.., m, 1), Cc (.., 1, m), Dc : ndarray
        Continuous controllers (:func:`lead_lag_ss`), discretised here by Tustin at ``Ts``.
    Ts : float
    n_delay : int
        Samples of measurement delay.

    Returns
    -------
    ndarray, shape (N, n + m + 1 + n_delay, n + m + 1 + n_delay)
        :func:`owpp_model.controllers.sampled_loop.sampled_loop_matrix` cell by cell; eigenvalues
        are z (map them with ``s_plane``).
    """
    Ad, Bd, Cd, Dd = tustin(Ac, Bc, Cc, np.asarray(Dc, float), Ts)
    return sampled_loop_matrix(Phi, Gamma, c, d, Ad, Bd, Cd, Dd, n_delay)


def _quick_eigen(A: np.ndarray) -> Modes:
    """Unsorted eigen-structure without the defectiveness test (an SVD per matrix): for iterations."""
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    return Modes(lam, V, W, participation_factors(V, W), np.zeros(A.shape[0], dtype=bool))


def loop_modes(Acl: np.ndarray, k_delta: int = 0, k_omega: int = 1, *, quick: bool = False,
               to_s: Callable[[np.ndarray], np.ndarray] | None = None) -> LoopModes:
    """ζ_min and the EM eigenvalue of every matrix of a stack (one eigen call; NaN rows stay NaN).

    Parameters
    ----------
    Acl : ndarray, shape (N, n, n)
        State matrices, plant states first.
    k_delta, k_omega : int
        Rows of δ and ω (the EM rule, :func:`owpp_model.analysis.eigen.em_index`).
    quick : bool
        Skip the sorting and the test for defective matrices (the gain
        iteration of the re-design; the reported results never use it).
    to_s : callable, optional
        Maps the eigenvalues of ``Acl`` to the s-plane before the EM rule and ζ (a
        discrete loop's ``z -> ln z / Ts``); default: they are already in 1/s.
    """
    N, n = Acl.shape[0], Acl.shape[-1]
    good = np.isfinite(Acl).all(axis=(1, 2))
    lam = np.full((N, n), complex(np.nan, np.nan))
    V = np.full((N, n, n), complex(np.nan, np.nan))
    W = V.copy()
    e = np.zeros(N, dtype=int)
    em = np.full(N, complex(np.nan, np.nan))
    zmin = np.full(N, np.nan)
    if good.any():
        modes = _quick_eigen(Acl[good]) if quick else eigen(Acl[good])
        s = modes.eigenvalues if to_s is None else to_s(modes.eigenvalues)
        lam[good], V[good], W[good] = s, modes.right, modes.left
        eg = em_index(s, modes.participation, k_delta, k_omega)
        emg = s[np.arange(eg.size), eg]
        emg[modes.defective] = complex(np.nan, np.nan)
        e[good], em[good] = eg, emg
        zmin[good] = damping_ratio(s).min(axis=-1)
    return LoopModes(zmin, em, lam, V, W, e)
