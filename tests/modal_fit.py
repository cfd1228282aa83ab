"""Modes identified from a sampled signal by the matrix-pencil method (Hua & Sarkar 1990).

A test oracle that knows nothing of the model: it fits ``y(t_k) = Σ_i r_i exp(λ_i t_k)`` to a
trajectory's samples and returns the λ_i (1/s), so that a damping ratio computed from the
linear model can be checked against what a simulation of the loop actually does.
"""

from __future__ import annotations

import numpy as np


def matrix_pencil(y: np.ndarray, dt: float, order: int, rtol: float = 1e-9
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(λ (M,), amplitudes (M,)) of the modes in uniformly sampled ``y`` (M <= ``order``).

    Parameters
    ----------
    y : ndarray, shape (N,)
        Samples, spaced ``dt`` s.
    order : int
        Largest number of modes kept (singular values below ``rtol`` x the largest are noise).
    """
    y = np.asarray(y, float)
    N = y.size
    L = N // 2
    Y = np.lib.stride_tricks.sliding_window_view(y, L + 1)      # (N - L, L + 1) Hankel
    _, s, Vh = np.linalg.svd(Y, full_matrices=False)
    M = int(min(order, np.sum(s > rtol * s[0])))
    V = Vh[:M].conj().T                                          # (L + 1, M)
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    lam = np.log(z.astype(complex)) / dt
    Z = z[None, :] ** np.arange(N)[:, None]
    amp = np.linalg.lstsq(Z, y.astype(complex), rcond=None)[0]
    return lam, amp
