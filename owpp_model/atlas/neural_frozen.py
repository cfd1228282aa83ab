"""The neural damping controller frozen at its pre-trained weights and linearised: ``neural_frozen``.

What the controller does at one sample ``k`` (:mod:`owpp_model.controllers.neural`)
with learning off: it receives ``y(k-n_d)`` (the deviation of its output from the
operating value, ``n_d = Td / Ts`` samples late: its measurement delay, 0 for a
local signal), feeds the network

``x(k) = [T (y(k-n_d), ..., y(k-n_d-n_y+1)) / y_scale,  v(k-1), ..., v(k-n_u)]``

(``T`` the difference basis of :func:`~owpp_model.controllers.neural.features.difference_basis`:
the newest sample and scaled first differences), computes
``v(k) = g(x(k)) - g(0)`` with ``g(x) = tanh(w2 · tanh(W1 x + b1) + b2)`` (the
network minus its output at rest) and commands ``u(k) = clip(u_scale v(k))``
to ``[u_min, u_max]``, held over the next ``Ts``. The fed-back ``v`` is the
output before the limit.

**The equilibrium.** At a steady state every input of the network is zero
(the difference features, the newest deviation of ``y`` and the past outputs),
and ``v(0) = 0`` by construction: the operating point is the closed loop's
equilibrium, with the controller commanding nothing. This module linearises
the network there, at ``x = 0``; nothing is neglected. Since ``u_min < 0 < u_max``
the output limits are never active at small signal (nor is the actuator's
headroom, which the simulators apply and this map does not model, as for the
other controllers).

**The linear filter.** To first order

``Δv(k) = Σ_j a_j Δy(k-n_d-j) + Σ_j b_j Δv(k-1-j)``, ``Δu(k) = u_scale Δv(k)``

with ``(a, b)`` from the network's Jacobian at ``x = 0`` (:func:`frozen_neural`).
Closed with the plant discretised by a zero-order hold at ``Ts`` (one
``expm`` of the stacked augmented matrices ``[[A, b], [0, 0]] Ts``), the
loop is a discrete state space on the plant's state and a minimal realisation
of that filter (:func:`discrete_loop`; the delay's ``n_d`` samples are
``n_d`` of its states); its
eigenvalues ``z`` map to ``s = ln(z) / Ts`` (principal branch, so
``|Im s| <= π / Ts``). The sampled loop is exact at the sample instants,
including the hold's delay, which the continuous lead-lag maps do not model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..controllers.sampled_loop import s_plane, zoh
from .loop import LoopModes, loop_modes

__all__ = ["FrozenNeural", "discrete_loop", "frozen_loop_modes", "frozen_neural"]



@dataclass(frozen=True)
class FrozenNeural:
    """A pre-trained neural controller, weights frozen, linearised at rest (``x = 0``).

    Attributes
    ----------
    Ts : float
        Sample period, s.
    u_scale, u_min, u_max : float
        Output scale and limits, input unit.
    a : ndarray, shape (n_y,)
        ``∂v(k)/∂y(k-j)``, j = 0..n_y-1, per unit of the measured output
        (rad for δ); ``Δu = u_scale Δv``.
    b : ndarray, shape (n_u,)
        ``∂v(k)/∂v(k-1-j)``, j = 0..n_u-1.
    g_rest : float
        The network's own output at zero input, ``g(0)`` (normalised), which the
        controller subtracts; its output at rest is 0.
    n_delay : int
        Measurement delay ``Td / Ts`` of the controller, samples.
    state : dict
        The controller's state dict (config, options, weights), to rebuild it.
    """

    Ts: float
    u_scale: float
    u_min: float
    u_max: float
    a: np.ndarray
    b: np.ndarray
    g_rest: float
    n_delay: int = 0
    state: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def controller(self):
        """A fresh :class:`~owpp_model.controllers.neural.NeuralDampingController` with these
        weights and learning off (``adapt_identifier = adapt_controller = False``)."""
        from ..controllers.pretrain.weights import controller_from_state

        return controller_from_state(self.state, adapt_identifier=False, adapt_controller=False)

    def online(self):
        """A fresh controller with these weights learning online (the paper's adaptive
        controller: the atlas' ``neural``)."""
        from ..controllers.pretrain.weights import controller_from_state

        return controller_from_state(self.state)


def _weights(net) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(W1 (h, n_in), b1 (h,), w2 (h,), b2) of a controller network, as float64 copies."""
    W1 = net.W1.detach().numpy().copy()
    return W1, net.b1.detach().numpy().copy(), net.W2.detach().numpy()[0].copy(), \
        float(net.b2.detach().numpy()[0])


def frozen_neural(ctrl) -> FrozenNeural:
    """Linearise a neural damping controller (weights frozen) at rest, ``x = 0``.

    Parameters
    ----------
    ctrl : NeuralDampingController
        E.g. :func:`owpp_model.controllers.pretrain.pretrained_controller` at the design point;
        its present (reset) weights are used.

    Returns
    -------
    FrozenNeural
    """
    from ..controllers.neural.features import difference_basis  # torch: only when asked for

    net = ctrl.controller
    W1, b1, w2, b2 = _weights(net)
    h = np.tanh(b1)                                     # the hidden layer at x = 0
    g = math.tanh(float(w2 @ h) + b2)                   # g(0), subtracted by the controller
    grad = (1 - g * g) * ((w2 * (1 - h * h)) @ W1)      # ∂v/∂x at x = 0, shape (n_in,)
    Ty = difference_basis(net.n_y, ctrl.Ts, ctrl.f_mode, ctrl.y_features)
    a = grad[:net.n_y] @ Ty / ctrl.y_scale
    return FrozenNeural(float(ctrl.Ts), float(ctrl.u_scale), float(ctrl.u_min), float(ctrl.u_max),
                        a, grad[net.n_y:].copy(), float(g), int(ctrl.n_delay), ctrl.state_dict())


def discrete_loop(Phi: np.ndarray, Gamma: np.ndarray, c: np.ndarray, d: np.ndarray,
                  fz: FrozenNeural) -> np.ndarray:
    """Discrete closed-loop matrices of ``N`` sampled plants with the frozen controller.

    The controller is the filter

    ``V(z) / Y(z) = z^-n_d (a_0 + a_1 z^-1 + ...) / (1 - b_0 z^-1 - b_1 z^-2 - ...)``

    (``n_d = fz.n_delay``), realised minimally in transposed direct form II with
    ``N_f = max(n_d + n_y - 1, n_u)`` states ``s_1 .. s_N_f``: ``v(k) = β_0 y(k) + s_1(k)``,
    ``s_i(k+1) = β_i y(k) + α_i v(k) + s_{i+1}(k)`` (``β_i = a_{i-n_d}``, ``α_i = b_{i-1}``,
    zero outside their ranges). A realisation on the raw sample histories would carry
    ``n_y - 1 + n_u - N_f`` more states, whose eigenvalues sit at exactly 0 in a Jordan
    block (numerically defective, so no participation factors, no EM mode). The signal is
    sampled as ``y(k) = c x(k) + d u(k-1)`` (the simulators measure before the new command
    is applied), so where any ``d != 0`` the held ``v(k-1)`` is a state too.

    Returns
    -------
    ndarray, shape (N, n + N_f [+ 1], n + N_f [+ 1])
        On ``[x(k), s_1(k), ..., s_N_f(k)(, v(k-1))]``.
    """
    N, n = Phi.shape[0], Phi.shape[1]
    ny, nu, nd = fz.a.size, fz.b.size, int(fz.n_delay)
    nf = max(nd + ny - 1, nu)
    beta, alpha = np.zeros(nf + 1), np.zeros(nf + 1)
    beta[nd:nd + ny] = fz.a
    alpha[1:nu + 1] = fz.b
    held = bool(np.any(np.asarray(d) != 0.0))
    size = n + nf + int(held)
    ps, pv = n, n + nf                     # first filter state, the held v(k-1)
    ry = np.zeros((N, size))              # y(k) as a row over the state
    ry[:, :n] = c[:, 0, :]
    if held:
        ry[:, pv] = d * fz.u_scale
    rv = beta[0] * ry                     # v(k)
    if nf:
        rv[:, ps] += 1.0
    M = np.zeros((N, size, size))
    M[:, :n, :n] = Phi
    M[:, :n, :] += fz.u_scale * Gamma * rv[:, None, :]
    for i in range(1, nf + 1):
        M[:, ps + i - 1, :] = beta[i] * ry + alpha[i] * rv
        if i < nf:
            M[:, ps + i - 1, ps + i] += 1.0
    if held:
        M[:, pv, :] = rv
    return M


def frozen_loop_modes(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray,
                      fz: FrozenNeural) -> LoopModes:
    """ζ_min and the EM eigenvalue of ``N`` plants under the frozen neural controller.

    Parameters
    ----------
    A, b, c, d
        Plant and pair as :class:`~owpp_model.atlas.loop.PlantPairs` (plant states first,
        δ and ω in rows 0 and 1).
    fz : FrozenNeural

    Returns
    -------
    LoopModes
        Eigenvalues in 1/s (``ln z / Ts``); eigenvectors those of the discrete loop.
    """
    Phi, Gamma = zoh(A, b, fz.Ts)
    M = discrete_loop(Phi, Gamma, c, d, fz)
    return loop_modes(M, to_s=lambda z: s_plane(z, fz.Ts))
