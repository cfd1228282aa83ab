"""Regressors and normalisation shared by the online loop and the offline training.

Normalisation (all learning happens on numbers of order one):

* speed deviation: ``Δω / omega_scale`` (default ``1e-3`` pu);
* measured signal: ``y / y_scale`` (default from :data:`OUTPUT_SCALES`, e.g.
  0.1 rad for ``delta``, 0.01 pu for voltages);
* control: ``u / u_scale`` (``u_scale = max(u_max, -u_min)``, ``u_max`` for
  symmetric limits) so that the network's ``tanh`` output lies in ``(-1, 1)``
  (the controller's output, that minus its value at rest, within 1 + |g(0)| of 0).

Sample histories are fed to the networks in a *difference basis* by default
(:func:`difference_basis`): the samples ``s(k), s(k-1), ..., s(k-n+1)`` become
``s(k)`` and the first differences ``g (s(k-j+1) - s(k-j))``, with
``g = 1 / (2π f_mode Ts)``, so that each feature is of order one for an
oscillation at ``f_mode`` (set it to the EM mode's frequency). This is an
invertible linear map of the same samples (the networks see exactly the
information the paper gives them); it only conditions the problem so that
plain gradient descent with a single learning rate works. The identifier's
Δω history uses it (``features``); the controller's ``y`` history uses it by
default only for the states ``delta`` and ``omega`` (``y_features``): an
algebraic output such as ``Vt`` jumps with the controller's own output through
the network, and amplified differences of those jumps make the loop chatter,
so it is fed raw.
"""

from __future__ import annotations

import math

import numpy as np

from owpp_model.controllers.neural.networks import NeuralConfigError

__all__ = [
    "FEATURE_BASES",
    "OUTPUT_SCALES",
    "STATE_OUTPUTS",
    "difference_basis",
    "identifier_regressors",
]

#: Default normalisation scale of each measured output (its typical deviation
#: in a disturbance, in the output's unit: rad for ``delta``, pu otherwise).
OUTPUT_SCALES: dict[str, float] = {
    "delta": 0.1,
    "omega": 1e-3,
    "Pe": 0.1,
    "Vt": 0.01,
    "Vm": 0.01,
    "V1": 0.01,
    "Vdc": 0.01,
    "Phvdc": 0.1,
    "Qhvdc": 0.1,
}

#: Outputs that are states (no direct feed-through from any input).
STATE_OUTPUTS = ("delta", "omega")


#: Accepted names of the sample-history bases.
FEATURE_BASES = ("diff", "raw")


def difference_basis(n: int, Ts: float, f_mode: float = 1.5, features: str = "diff") -> np.ndarray:
    """Matrix mapping the last ``n`` samples to the networks' features.

    Parameters
    ----------
    n : int
        Number of samples ``s(k), s(k-1), ..., s(k-n+1)``.
    Ts : float
        Sample period in s.
    f_mode : float
        Frequency in Hz at which the difference features are of order one
        (the EM mode).
    features : {"diff", "raw"}
        ``"diff"``: the features are ``s(k)`` and the first differences
        ``g (s(k-j+1) - s(k-j))``, j = 1..n-1, with ``g = 1 / (2π f_mode Ts)``
        (for a sinusoid at ``f_mode`` a difference times ``g`` has the
        sinusoid's amplitude); ``"raw"``: the identity.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        ``features = T @ samples`` (samples newest first). Invertible
        (triangular with non-zero diagonal).

    Notes
    -----
    Only first differences are used: higher ones would need ``g**j``, and a
    kink in an algebraic output (a step of the input, the controller's own
    output acting through a direct feed-through) would make them huge.
    """
    if features == "raw":
        return np.eye(n)
    if features != "diff":
        raise NeuralConfigError(f"features must be 'diff' or 'raw', got {features!r}")
    g = 1.0 / (2.0 * math.pi * f_mode * Ts)
    T = np.zeros((n, n))
    T[0, 0] = 1.0
    for j in range(1, n):
        T[j, j - 1] = g
        T[j, j] = -g
    return T


def identifier_regressors(
    omega: np.ndarray, u: np.ndarray, *, n: int, m: int, omega_scale: float, u_max: float,
    basis: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Series-parallel regressors and targets from one recorded sequence.

    Samples before the start are taken equal to the first sample for ``Δω``
    (steady state before the record) and 0 for ``u`` (no control before the
    start), the same convention the online loop
    (:meth:`~owpp_model.controllers.neural.adaptive.NeuralDampingController.step`) uses.

    Parameters
    ----------
    omega : numpy.ndarray, shape (N,)
        Speed deviation Δω(k) in pu, one value per control sample.
    u : numpy.ndarray, shape (N,)
        Input increment that reached the actuator over sample ``k`` (the
        *applied* value, after any actuator clip), in the input's unit.
    n, m : int
        Number of past outputs and inputs.
    omega_scale, u_max : float
        Normalisation scales (pu, input unit); ``u_max`` is the controller's
        ``u_scale``.
    basis : numpy.ndarray, shape (n, n)
        From :func:`difference_basis`.

    Returns
    -------
    X : numpy.ndarray, shape (N - 1, n + m)
        Row ``k`` is the regressor at sample ``k``.
    target : numpy.ndarray, shape (N - 1,)
        ``Δω(k+1) / omega_scale``.
    """
    omega = np.asarray(omega, dtype=float).ravel()
    u = np.asarray(u, dtype=float).ravel()
    if omega.shape != u.shape:
        raise NeuralConfigError(f"omega and u differ in length: {omega.shape} vs {u.shape}")
    N = omega.size
    if N < 2:
        raise NeuralConfigError("need at least two samples")
    w = np.concatenate([np.full(n - 1, omega[0]), omega]) / omega_scale
    uu = np.concatenate([np.zeros(m - 1), u]) / u_max
    # lagged[k, j] = w(k - j)
    W = np.stack([w[n - 1 - j : n - 1 - j + N] for j in range(n)], axis=1)
    U = np.stack([uu[m - 1 - j : m - 1 - j + N] for j in range(m)], axis=1)
    X = np.concatenate([W @ basis.T, U], axis=1)
    return X[:-1], omega[1:] / omega_scale

