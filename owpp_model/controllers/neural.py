"""Adaptive neural damping controller (the paper's Section 4).

Two tiny networks, both ``torch.nn.Module`` objects that own the weights:

* :class:`NeuralIdentifier` -- a series-parallel NARMA multilayer perceptron
  that predicts the speed deviation one sample ahead, ``Δω(k+1)``, from the
  last ``n`` measured ``Δω`` and the last ``m`` applied inputs ``u``
  (``tanh`` hidden layer, linear output).
* :class:`NeuralController` -- a recurrent network fed the last ``n_y``
  samples of the measured signal ``y`` and its own last ``n_u`` outputs
  (``tanh`` hidden layer, ``tanh`` output, scaled by ``u_max``).

:class:`NeuralDampingController` implements the damping-controller protocol of
``docs/architecture.md`` (``reset()``, ``step(y, omega) -> u``). Every sample
(the post-control phase of the paper) it

1. updates the identifier from ``e_id = ½ (Δω(k) − Δω̂(k))²``, where ``Δω̂(k)``
   is the prediction the identifier made at the previous sample;
2. updates the controller by back-propagating
   ``e_co = ½ (ω_ref − Δω̂(k+1))²``, ``ω_ref = 0``, through the identifier
   (whose weights are frozen in that backward pass) into the controller;
3. recomputes the controller output with the new weights and returns it,
   limited to ``|u| <= u_max``.

Learning is plain gradient descent (the paper's delta rule) or, optionally,
Adam. The gradient is truncated at the recurrent inputs: the controller's past
outputs are treated as given inputs, as in the paper's delta rule (no
back-propagation through time).

Normalisation (all learning happens on numbers of order one)
-------------------------------------------------------------
* speed deviation: ``Δω / omega_scale`` (default ``1e-3`` pu);
* measured signal: ``y / y_scale`` (default from :data:`OUTPUT_SCALES`, e.g.
  0.1 rad for ``delta``, 0.01 pu for voltages);
* control: ``u / u_max`` so that the network output lies in ``(-1, 1)``.

Sample histories are fed to the networks in a *difference basis* by default:
the samples ``s(k), s(k-1), ..., s(k-n+1)`` become ``s(k)`` and the first
differences ``g (s(k-j+1) - s(k-j))``, with ``g = 1 / (2π f_mode Ts)``, so
that each feature is of order one for an oscillation at ``f_mode`` (set it to
the EM mode's frequency). This is an invertible linear map of the same samples
(the networks see exactly the information the paper gives them); it only
conditions the problem so that plain gradient descent with a single learning
rate works. The identifier's Δω history uses it (``features``);
the controller's ``y`` history uses it by default only for the states
``delta`` and ``omega`` (``y_features``): an algebraic output such as ``Vt``
jumps with the controller's own output through the network, and amplified
differences of those jumps make the loop chatter, so it is fed raw.

Speed
-----
The networks have a few dozen weights, so torch's per-call overhead would
dominate (see ``benchmarks/bench_neural_step.py``). The default
``backend="numpy"`` runs a hand-written forward/backward pass on float64
numpy arrays that are *views of the nn.Modules' parameter storage*: the
modules stay the single source of the weights (``state_dict()`` always reflects
the latest update) and nothing is copied per step. ``backend="autograd"`` runs
the same algorithm with torch autograd and ``torch.optim``; the tests check
that the gradients agree with autograd's to 1e-10 and that whole runs of the
two backends agree to round-off.

Guardrails
----------
A non-finite input, prediction, cost or weight, a normalised identifier error
above ``error_bound`` or a weight above ``weight_bound`` in magnitude stops
adaptation for the rest of the run: the output falls back to 0 (the safe
output, i.e. no damping increment), and :attr:`NeuralDampingController.status`
(``"nan"`` or ``"diverged"``), ``fault_message``, ``fault_step`` and
``fault_time`` say what happened and when. :meth:`~NeuralDampingController.reset`
clears the fault.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from torch import nn

__all__ = [
    "OUTPUT_SCALES",
    "STATE_OUTPUTS",
    "NeuralController",
    "NeuralDampingController",
    "NeuralIdentifier",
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

_DTYPE = torch.float64
_STATUSES = ("ok", "nan", "diverged")


# --------------------------------------------------------------------------
# networks (the weights live here)
# --------------------------------------------------------------------------
class _TinyMLP(nn.Module):
    """One-hidden-layer perceptron whose parameters share one flat float64 storage.

    Parameters ``W1`` (hidden, n_in), ``b1`` (hidden,), ``W2`` (1, hidden),
    ``b2`` (1,) are views into a single contiguous buffer so that the fast
    path can update and check all of them with one numpy operation.
    """

    out_tanh: bool = False

    def __init__(self, n_in: int, hidden: int, *, seed: int, out_init: float) -> None:
        super().__init__()
        if n_in < 1 or hidden < 1:
            raise ValueError(f"n_in and hidden must be >= 1, got {n_in}, {hidden}")
        self.n_in = int(n_in)
        self.hidden = int(hidden)
        gen = torch.Generator().manual_seed(int(seed))
        bound1 = 1.0 / math.sqrt(n_in)
        bound2 = out_init / math.sqrt(hidden)
        W1 = (torch.rand(hidden, n_in, generator=gen, dtype=_DTYPE) * 2 - 1) * bound1
        b1 = (torch.rand(hidden, generator=gen, dtype=_DTYPE) * 2 - 1) * bound1
        W2 = (torch.rand(1, hidden, generator=gen, dtype=_DTYPE) * 2 - 1) * bound2
        b2 = torch.zeros(1, dtype=_DTYPE)
        self._flat = torch.zeros(W1.numel() + b1.numel() + W2.numel() + 1, dtype=_DTYPE)
        off = 0
        for name, val in (("W1", W1), ("b1", b1), ("W2", W2), ("b2", b2)):
            view = self._flat[off : off + val.numel()].view(val.shape)
            view.copy_(val)
            setattr(self, name, nn.Parameter(view))
            off += val.numel()

    @property
    def n_weights(self) -> int:
        """Number of trainable scalars."""
        return self._flat.numel()

    def shares_storage(self) -> bool:
        """True while every parameter is still a view of the flat buffer."""
        base = self._flat.data_ptr()
        size = self._flat.element_size()
        off = 0
        for p in (self.W1, self.b1, self.W2, self.b2):
            if p.dtype != _DTYPE or p.data_ptr() != base + off * size or not p.is_contiguous():
                return False
            off += p.numel()
        return True

    def flat_numpy(self) -> np.ndarray:
        """The flat parameter buffer as a float64 numpy view, shape (n_weights,).

        Writing into it changes the module's parameters in place.
        """
        if not self.shares_storage():
            raise RuntimeError(
                "the module's parameters no longer share the flat buffer (were they "
                "replaced or cast?); rebuild the module instead"
            )
        return self._flat.detach().numpy()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Evaluate the network.

        Parameters
        ----------
        x : torch.Tensor, shape (..., n_in), float64
            Normalised regressor.

        Returns
        -------
        torch.Tensor, shape (...,)
            Normalised output (``tanh``-limited for the controller).
        """
        h = torch.tanh(x @ self.W1.T + self.b1)
        z = (h @ self.W2.T).squeeze(-1) + self.b2[0]
        return torch.tanh(z) if self.out_tanh else z


class NeuralIdentifier(_TinyMLP):
    """Series-parallel NARMA identifier of the speed deviation.

    Predicts the normalised ``Δω(k+1) / omega_scale`` from the regressor
    ``x = [features of Δω(k), ..., Δω(k-n+1) (n), u(k)/u_max, ..., u(k-m+1)/u_max (m)]``
    built by :func:`identifier_regressors` (series-parallel: the *measured*
    past speeds, not the identifier's own predictions). ``tanh`` hidden layer,
    linear output (the paper's 4 hidden neurons and 1 output by default).

    With ``residual=True`` (default) the prediction is
    ``x[0] + N(x) = Δω(k)/omega_scale + N(x)``: the perceptron ``N`` models the
    change over one sample. Same inputs, same output, same gradient with
    respect to ``u``; but the perceptron only has to represent a quantity
    about ``2π f Ts`` (≈ 0.1) times smaller than Δω, so its ``tanh`` units stay
    in their linear range for oscillations ten times larger. Without it a
    4-neuron tanh network cannot follow a growing oscillation past a few
    ``omega_scale`` (its output is bounded by the sum of its output weights).

    Parameters
    ----------
    n : int
        Number of past plant outputs Δω (default 3: enough for a second-order
        oscillation plus one sample of slack).
    m : int
        Number of past inputs u (default 3).
    hidden : int
        Hidden ``tanh`` neurons (paper: 4).
    seed : int
        Seed of the weight initialisation (uniform ±1/sqrt(fan-in)).
    residual : bool
        Add ``x[0]`` (the latest normalised Δω) to the output.
    """

    out_tanh = False

    def __init__(self, n: int = 3, m: int = 3, hidden: int = 4, *, seed: int = 0,
                 residual: bool = True) -> None:
        if n < 1 or m < 1:
            raise ValueError(f"n and m must be >= 1, got n={n}, m={m}")
        super().__init__(n + m, hidden, seed=seed, out_init=1.0)
        self.n = int(n)
        self.m = int(m)
        self.residual = bool(residual)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Predict the normalised Δω(k+1).

        Parameters
        ----------
        x : torch.Tensor, shape (..., n + m), float64

        Returns
        -------
        torch.Tensor, shape (...,)
        """
        z = super().forward(x)
        return x[..., 0] + z if self.residual else z


class NeuralController(_TinyMLP):
    """Recurrent neural damping controller.

    Input ``[features of y(k), ..., y(k-n_y+1) (n_y), v(k-1), ..., v(k-n_u) (n_u)]``
    where ``v = u / u_max`` are its own past (normalised) outputs; ``tanh``
    hidden layer and ``tanh`` output, so the output ``v`` lies in (-1, 1) and
    the physical control is ``u = u_max v``.

    Parameters
    ----------
    n_y : int
        Number of samples of the measured signal (default 3).
    n_u : int
        Number of its own past outputs fed back (default 2; 0 makes it
        feed-forward).
    hidden : int
        Hidden ``tanh`` neurons (paper: 4).
    seed : int
        Seed of the weight initialisation.
    out_init : float
        Scale of the output-layer initialisation relative to ±1/sqrt(hidden);
        small (0.1) so that an untrained controller starts near zero output.
    """

    out_tanh = True

    def __init__(
        self, n_y: int = 3, n_u: int = 2, hidden: int = 4, *, seed: int = 1,
        out_init: float = 0.1,
    ) -> None:
        if n_y < 1 or n_u < 0:
            raise ValueError(f"need n_y >= 1 and n_u >= 0, got n_y={n_y}, n_u={n_u}")
        super().__init__(n_y + n_u, hidden, seed=seed, out_init=out_init)
        self.n_y = int(n_y)
        self.n_u = int(n_u)


# --------------------------------------------------------------------------
# feature construction shared by the online and the offline paths
# --------------------------------------------------------------------------
def _maxabs(x: np.ndarray) -> float:
    return max(float(x.max()), -float(x.min()))


def _within(x: np.ndarray, bound: float) -> bool:
    """``max|x| <= bound`` (False for NaN), cheaply: max|x| <= ||x||_2."""
    sq = float(x @ x)
    if sq <= bound * bound:
        return True
    return math.isfinite(sq) and _maxabs(x) <= bound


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
        raise ValueError(f"features must be 'diff' or 'raw', got {features!r}")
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
    start), the same convention :meth:`NeuralDampingController.step` uses.

    Parameters
    ----------
    omega : numpy.ndarray, shape (N,)
        Speed deviation Δω(k) in pu, one value per control sample.
    u : numpy.ndarray, shape (N,)
        Input increment applied over sample ``k`` (the controller's output at
        ``k``), in the input's unit.
    n, m : int
        Number of past outputs and inputs.
    omega_scale, u_max : float
        Normalisation scales (pu, input unit).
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
        raise ValueError(f"omega and u differ in length: {omega.shape} vs {u.shape}")
    N = omega.size
    if N < 2:
        raise ValueError("need at least two samples")
    w = np.concatenate([np.full(n - 1, omega[0]), omega]) / omega_scale
    uu = np.concatenate([np.zeros(m - 1), u]) / u_max
    # lagged[k, j] = w(k - j)
    W = np.stack([w[n - 1 - j : n - 1 - j + N] for j in range(n)], axis=1)
    U = np.stack([uu[m - 1 - j : m - 1 - j + N] for j in range(m)], axis=1)
    X = np.concatenate([W @ basis.T, U], axis=1)
    return X[:-1], omega[1:] / omega_scale


# --------------------------------------------------------------------------
# fast path: numpy views of the module storage
# --------------------------------------------------------------------------
class _FastNet:
    """Hand-written forward/backward on numpy views of a :class:`_TinyMLP`."""

    __slots__ = ("flat", "grad", "W1", "b1", "w2", "b2", "gW1", "gb1", "gw2", "gb2")

    def __init__(self, module: _TinyMLP) -> None:
        h, ni = module.hidden, module.n_in
        self.flat = module.flat_numpy()
        self.grad = np.zeros_like(self.flat)
        a, b, c = h * ni, h * ni + h, h * ni + 2 * h
        self.W1, self.b1 = self.flat[:a].reshape(h, ni), self.flat[a:b]
        self.w2, self.b2 = self.flat[b:c], self.flat[c:]
        self.gW1, self.gb1 = self.grad[:a].reshape(h, ni), self.grad[a:b]
        self.gw2, self.gb2 = self.grad[b:c], self.grad[c:]

    def forward(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Pre-activation output ``z`` (float) and hidden activations ``h`` (hidden,)."""
        h = np.tanh(self.W1 @ x + self.b1)
        return float(self.w2 @ h) + float(self.b2[0]), h

    def backward(self, x: np.ndarray, h: np.ndarray, dz: float) -> None:
        """Write dL/dθ into ``grad`` given dL/dz."""
        self.gb2[0] = dz
        np.multiply(h, dz, out=self.gw2)
        da = (dz * self.w2) * (1.0 - h * h)
        np.multiply(da[:, None], x, out=self.gW1)
        self.gb1[:] = da

    def dz_dx(self, h: np.ndarray, col: int) -> float:
        """∂z/∂x[col] at the point whose hidden activations are ``h``."""
        return float(self.w2 @ ((1.0 - h * h) * self.W1[:, col]))


class _FastSGD:
    """``θ ← θ − η g`` on the flat buffer (same as ``torch.optim.SGD``)."""

    def __init__(self, net: _FastNet, lr: float) -> None:
        self.net, self.lr = net, float(lr)

    def step(self) -> None:
        self.net.flat -= self.lr * self.net.grad


class _FastAdam:
    """Adam on the flat buffer, the arithmetic of ``torch.optim.Adam`` (defaults)."""

    def __init__(self, net: _FastNet, lr: float, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8) -> None:
        self.net, self.lr, self.eps = net, float(lr), float(eps)
        self.b1, self.b2 = betas
        self.m = np.zeros_like(net.flat)
        self.v = np.zeros_like(net.flat)
        self.t = 0

    def step(self) -> None:
        g = self.net.grad
        self.t += 1
        self.m += (1.0 - self.b1) * (g - self.m)
        self.v *= self.b2
        self.v += (1.0 - self.b2) * (g * g)
        step_size = self.lr / (1.0 - self.b1**self.t)
        denom = np.sqrt(self.v) / math.sqrt(1.0 - self.b2**self.t) + self.eps
        self.net.flat -= step_size * (self.m / denom)


# --------------------------------------------------------------------------
# the damping controller
# --------------------------------------------------------------------------
_HISTORY_SCALARS = ("t", "y", "omega", "u", "omega_hat", "e_id", "e_co", "id_gain", "in_range")


class NeuralDampingController:
    """Adaptive neural damping controller (identifier + recurrent controller).

    Implements the damping-controller protocol: ``reset()`` and
    ``step(y, omega) -> u``, called once per sample ``Ts``.

    Parameters
    ----------
    input : str
        Actuator the increment is added to (e.g. ``"M2"``).
    output : str
        Measured signal ``y`` fed to the controller (e.g. ``"delta"``).
    Ts : float
        Sample period in s.
    u_max : float
        Output limit in the input's unit; ``|u| <= u_max`` always. Also the
        normalisation of ``u``.
    eta_id, eta_co : float
        Learning rates of the identifier and controller (on normalised
        signals, per sample). The defaults suit *pre-trained* networks
        (:mod:`owpp_model.controllers.pretrain`): the identifier only tracks
        slow changes (a larger ``eta_id`` lets closed-loop data, in which ``u``
        is a function of the state, corrupt its sensitivity to ``u``). Learning
        from scratch online needs ``eta_id`` ≈ 0.05 and is unreliable.
    seed : int
        Seeds the initial weights (identifier ``seed``, controller ``seed + 1``)
        and the exploration signal. Same seed, same traces.
    optimizer : {"sgd", "adam"}
        Plain gradient descent (the paper) or Adam.
    n, m : int
        Identifier regressor: past Δω samples and past inputs (3 and 3).
    n_y, n_u : int
        Controller input: samples of ``y`` and own past outputs (3 and 2).
    hidden : int
        Hidden ``tanh`` neurons of both networks (paper: 4).
    residual : bool
        Identifier predicts Δω(k) plus a learned change (see
        :class:`NeuralIdentifier`).
    omega_scale : float
        Normalisation of Δω in pu (default 1e-3).
    y_scale : float, optional
        Normalisation of ``y`` in its unit; default ``OUTPUT_SCALES[output]``.
    features : {"diff", "raw"}
        Basis of the identifier's Δω history (see the module docstring).
    y_features : {"diff", "raw"}, optional
        Basis of the controller's ``y`` history; default ``"diff"`` for the
        states ``delta`` and ``omega``, ``"raw"`` for algebraic outputs.
    f_mode : float
        Frequency in Hz that scales the difference features (default 1.5;
        use the EM mode's frequency).
    weight_bound : float
        A weight with ``|w| > weight_bound`` counts as divergence.
    error_bound : float
        A normalised identifier error ``|Δω − Δω̂| / omega_scale`` above this
        counts as divergence.
    backend : {"numpy", "autograd"}
        Fast hand-written gradients (default) or the torch-autograd reference.
    identifier, controller : nn.Module, optional
        Pre-trained networks to start from (they are used, not copied);
        their sizes override ``n, m, n_y, n_u, hidden``.
    weights : Mapping, optional
        A state dict from :meth:`state_dict` or ``pretrain.load_weights`` to
        start from; its configuration must match.
    adapt_identifier, adapt_controller : bool
        Whether each network learns online.
    act : bool
        Whether the controller's output is applied (``False`` with
        ``excitation > 0`` is the paper's Fig. 7 phase: the plant and the
        identifier are driven by a random input only).
    excitation : float
        Amplitude (input unit) of a seeded random signal, piecewise constant
        over ``excitation_hold`` samples, added to the output (before the
        limit). 0 in normal operation.
    excitation_hold : int
        Samples each random excitation level is held.
    effort : float
        Weight ρ of a control-effort term: the controller minimises
        ``½ (Δω̂(k+1)/omega_scale)² + ½ ρ (u/u_max)²``. 0 (default) is the
        paper's cost.
    learn_range : float
        Learning is suspended (the controller still acts) at samples where a
        normalised network input or Δω exceeds this: there the ``tanh`` units
        saturate, their gradients carry no information about the plant, and
        the large errors of a growing oscillation would wreck a good model.
    warmup : int
        The controller neither acts nor learns for the first ``warmup``
        samples (its output is 0), letting an untrained identifier settle.

    Attributes
    ----------
    identifier : NeuralIdentifier
    controller : NeuralController
    status : str
        ``"ok"``, ``"nan"`` or ``"diverged"``.
    fault_message : str
        Empty while ``status == "ok"``.
    fault_step : int or None
        Sample index of the fault; ``fault_time = fault_step * Ts`` in s.
    """

    def __init__(
        self,
        input: str = "M2",
        output: str = "delta",
        Ts: float = 0.01,
        u_max: float = 0.1,
        *,
        eta_id: float = 0.005,
        eta_co: float = 0.05,
        seed: int = 0,
        optimizer: str = "sgd",
        n: int = 3,
        m: int = 3,
        n_y: int = 3,
        n_u: int = 2,
        hidden: int = 4,
        residual: bool = True,
        omega_scale: float = 1e-3,
        y_scale: float | None = None,
        features: str = "diff",
        y_features: str | None = None,
        f_mode: float = 1.5,
        weight_bound: float = 100.0,
        error_bound: float = 1000.0,
        backend: str = "numpy",
        identifier: NeuralIdentifier | None = None,
        controller: NeuralController | None = None,
        weights: Mapping[str, Any] | None = None,
        adapt_identifier: bool = True,
        adapt_controller: bool = True,
        act: bool = True,
        excitation: float = 0.0,
        excitation_hold: int = 5,
        warmup: int = 0,
        effort: float = 0.0,
        learn_range: float = 20.0,
    ) -> None:
        if not (Ts > 0 and u_max > 0 and omega_scale > 0):
            raise ValueError("Ts, u_max and omega_scale must be positive")
        if optimizer not in ("sgd", "adam"):
            raise ValueError(f"optimizer must be 'sgd' or 'adam', got {optimizer!r}")
        if backend not in ("numpy", "autograd"):
            raise ValueError(f"backend must be 'numpy' or 'autograd', got {backend!r}")
        if y_scale is None:
            if output not in OUTPUT_SCALES:
                raise ValueError(f"no default y_scale for output {output!r}; pass y_scale")
            y_scale = OUTPUT_SCALES[output]
        self.input = input
        self.output = output
        self.Ts = float(Ts)
        self.u_max = float(u_max)
        self.eta_id = float(eta_id)
        self.eta_co = float(eta_co)
        self.seed = int(seed)
        self.optimizer = optimizer
        self.omega_scale = float(omega_scale)
        self.y_scale = float(y_scale)
        if y_features is None:
            y_features = "diff" if output in STATE_OUTPUTS else "raw"
        for f in (features, y_features):
            if f not in ("diff", "raw"):
                raise ValueError(f"features must be 'diff' or 'raw', got {f!r}")
        self.features = features
        self.y_features = y_features
        self.f_mode = float(f_mode)
        self.weight_bound = float(weight_bound)
        self.error_bound = float(error_bound)
        self.backend = backend
        self.adapt_identifier = bool(adapt_identifier)
        self.adapt_controller = bool(adapt_controller)
        self.act = bool(act)
        self.excitation = float(excitation)
        self.excitation_hold = int(excitation_hold)
        self.warmup = int(warmup)
        self.effort = float(effort)
        self.learn_range = float(learn_range)

        self.identifier = identifier if identifier is not None else NeuralIdentifier(
            n, m, hidden, seed=seed, residual=residual)
        self.controller = controller if controller is not None else NeuralController(
            n_y, n_u, hidden, seed=seed + 1)
        for net in (self.identifier, self.controller):
            if not net.shares_storage():
                raise ValueError("identifier/controller must be this module's network classes")
        if weights is not None:
            self.load_state_dict(weights)
        self._baseline = self._snapshot()
        self.reset()

    # ---------------------------------------------------------------- config
    @property
    def n(self) -> int:
        """Past Δω samples in the identifier regressor."""
        return self.identifier.n

    @property
    def m(self) -> int:
        """Past inputs in the identifier regressor."""
        return self.identifier.m

    def config(self) -> dict[str, Any]:
        """Everything the trained weights depend on, as plain JSON-able values."""
        return {
            "input": self.input, "output": self.output, "Ts": self.Ts, "u_max": self.u_max,
            "n": self.identifier.n, "m": self.identifier.m, "id_hidden": self.identifier.hidden,
            "residual": self.identifier.residual,
            "n_y": self.controller.n_y, "n_u": self.controller.n_u,
            "co_hidden": self.controller.hidden, "omega_scale": self.omega_scale,
            "y_scale": self.y_scale, "features": self.features,
            "y_features": self.y_features, "f_mode": self.f_mode,
            "seed": self.seed,
        }

    def options(self) -> dict[str, Any]:
        """Run-time options (learning rates, optimiser, guardrail bounds).

        Stored with the weights as defaults for :func:`pretrain.load_controller`;
        unlike :meth:`config` they may differ between the weights and their use.
        """
        return {
            "eta_id": self.eta_id, "eta_co": self.eta_co, "optimizer": self.optimizer,
            "effort": self.effort, "learn_range": self.learn_range,
            "weight_bound": self.weight_bound, "error_bound": self.error_bound,
            "warmup": self.warmup,
        }

    def state_dict(self) -> dict[str, Any]:
        """Configuration, options and copies of both networks' weights."""
        return {
            "config": self.config(),
            "options": self.options(),
            "identifier": {k: v.detach().clone() for k, v in self.identifier.state_dict().items()},
            "controller": {k: v.detach().clone() for k, v in self.controller.state_dict().items()},
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Load weights from :meth:`state_dict`; they also become the reset baseline.

        Raises
        ------
        ValueError
            If the stored configuration (sizes, scales, basis, Ts, pair)
            differs from this controller's.
        """
        mine = self.config()
        theirs = dict(state["config"])
        keys = [k for k in mine if k != "seed"]
        diff = {k: (theirs.get(k), mine[k]) for k in keys if theirs.get(k) != mine[k]}
        if diff:
            txt = ", ".join(f"{k}: stored {a!r} vs {b!r}" for k, (a, b) in diff.items())
            raise ValueError(f"weights do not fit this controller ({txt})")
        with torch.no_grad():
            self.identifier.load_state_dict(state["identifier"])
            self.controller.load_state_dict(state["controller"])
        self._baseline = self._snapshot()
        self.reset()

    def _snapshot(self) -> tuple[np.ndarray, np.ndarray]:
        return (self.identifier.flat_numpy().copy(), self.controller.flat_numpy().copy())

    def adopt_weights(self) -> None:
        """Make the current weights the ones :meth:`reset` returns to."""
        self._baseline = self._snapshot()

    # ---------------------------------------------------------------- protocol
    def reset(self) -> None:
        """Return to the t = 0 state: baseline weights, empty histories, no fault."""
        self.identifier.flat_numpy()[:] = self._baseline[0]
        self.controller.flat_numpy()[:] = self._baseline[1]
        n, m = self.identifier.n, self.identifier.m
        n_y, n_u = self.controller.n_y, self.controller.n_u
        self._Tw = difference_basis(n, self.Ts, self.f_mode, self.features)
        self._Ty = difference_basis(n_y, self.Ts, self.f_mode, self.y_features)
        self._wh = np.zeros(n)          # normalised Δω(k), Δω(k-1), ...
        self._yh = np.zeros(n_y)        # normalised y(k), y(k-1), ...
        self._xid = np.zeros(n + m)     # identifier regressor
        self._xco = np.zeros(n_y + n_u)  # controller input
        self._hid = np.zeros(self.identifier.hidden)
        self._yhat = 0.0                # normalised prediction of Δω(k+1)
        self._prev_yhat = 0.0           # the prediction of Δω(k), for the history
        self._xi = 0.0                  # current normalised excitation level
        self._rng = np.random.default_rng([self.seed, 7])
        self._k = 0
        self._inrange = False
        self.status = "ok"
        self.fault_message = ""
        self.fault_step: int | None = None
        self.fault_time: float | None = None
        self._fid = _FastNet(self.identifier)
        self._fco = _FastNet(self.controller)
        if self.backend == "numpy":
            make = _FastSGD if self.optimizer == "sgd" else _FastAdam
            self._opt_id = make(self._fid, self.eta_id)
            self._opt_co = make(self._fco, self.eta_co)
        else:
            make_t = torch.optim.SGD if self.optimizer == "sgd" else torch.optim.Adam
            self._opt_id = make_t(self.identifier.parameters(), lr=self.eta_id)
            self._opt_co = make_t(self.controller.parameters(), lr=self.eta_co)
        self._cap = 0
        self._grow(2048)

    def step(self, y: float, omega: float) -> float:
        """One control sample: learn, then return the limited increment.

        Parameters
        ----------
        y : float
            Deviation of the measured output from its operating value (its unit).
        omega : float
            Speed deviation Δω in pu.

        Returns
        -------
        float
            Increment added to the input, ``|u| <= u_max``; 0 after a fault.
        """
        k = self._k
        if k >= self._cap:
            self._grow(2 * self._cap)
        self._k = k + 1
        if self.status != "ok":
            self._record(k, y, omega, 0.0, math.nan, math.nan, math.nan, math.nan)
            return 0.0
        y = float(y)
        omega = float(omega)
        if not (math.isfinite(y) and math.isfinite(omega)):
            return self._fault(k, y, omega, "nan", f"non-finite input y={y}, omega={omega}")
        w = omega / self.omega_scale
        yn = y / self.y_scale
        try:
            if self.backend == "numpy":
                res = self._learn_numpy(k, w, yn)
            else:
                res = self._learn_autograd(k, w, yn)
        except FloatingPointError as exc:  # only if the caller enabled np.seterr(raise)
            return self._fault(k, y, omega, "nan", f"floating-point error: {exc}")
        a, err, e_co_n, gain = res
        # guardrails
        if not (math.isfinite(a) and math.isfinite(self._yhat) and math.isfinite(err)):
            return self._fault(k, y, omega, "nan",
                               f"non-finite prediction/output (u/u_max={a}, err={err})")
        if abs(err) > self.error_bound:
            return self._fault(k, y, omega, "diverged",
                               f"identifier error |Δω-Δω̂|/omega_scale = {abs(err):.3g} "
                               f"> error_bound {self.error_bound:g}")
        B = self.weight_bound
        if not (_within(self._fid.flat, B) and _within(self._fco.flat, B)):
            wmax = max(_maxabs(self._fid.flat), _maxabs(self._fco.flat))
            if not math.isfinite(wmax):
                return self._fault(k, y, omega, "nan", "non-finite weight")
            return self._fault(k, y, omega, "diverged",
                               f"weight |w| = {wmax:.3g} > weight_bound {B:g}")
        s = self.omega_scale
        e_id = 0.5 * (s * err) ** 2 if k >= 1 else math.nan
        u = self.u_max * a
        omega_hat = s * self._prev_yhat if k >= 1 else math.nan
        self._record(k, y, omega, u, omega_hat, e_id, 0.5 * (s * s) * e_co_n,
                     s * gain / self.u_max)
        return u

    # ---------------------------------------------------------------- internals
    def _excite(self, k: int) -> float:
        if self.excitation > 0.0 and k % self.excitation_hold == 0:
            self._xi = float(self._rng.uniform(-1.0, 1.0)) * self.excitation / self.u_max
        return self._xi if self.excitation > 0.0 else 0.0

    def _shift_in(self, k: int, w: float, yn: float) -> None:
        """Advance the sample histories to sample k and build the ω/y features."""
        n = self.identifier.n
        wh, yh, xid = self._wh, self._yh, self._xid
        if k == 0:
            wh[:] = w
            yh[:] = yn
        else:
            wh[1:] = wh[:-1]
            wh[0] = w
            yh[1:] = yh[:-1]
            yh[0] = yn
            xid[n + 1:] = xid[n:-1]  # applied inputs: slot n is refilled with u(k)
        np.dot(self._Tw, wh, out=xid[:n])
        np.dot(self._Ty, yh, out=self._xco[: self.controller.n_y])

    def _finish(self, v: float, xi: float, acting: bool) -> float:
        """Apply, predict Δω(k+1) for the next identifier update, push v."""
        a = min(1.0, max(-1.0, (v if acting else 0.0) + xi))
        n, n_y = self.identifier.n, self.controller.n_y
        self._xid[n] = a
        self._prev_yhat = self._yhat
        z, h = self._fid.forward(self._xid)
        self._yhat = z + self._xid[0] if self.identifier.residual else z
        self._hid = h
        xco = self._xco
        if self.controller.n_u:
            xco[n_y + 1:] = xco[n_y:-1]
            xco[n_y] = v
        return a

    def _learn_numpy(self, k: int, w: float, yn: float) -> tuple[float, float, float, float]:
        fid, fco = self._fid, self._fco
        # 1. identifier, from the prediction made at k-1 (weights unchanged since)
        err = self._yhat - w if k >= 1 else 0.0
        R = self.learn_range
        if k >= 1 and self.adapt_identifier and abs(w) <= R and _within(self._xid, R):
            fid.backward(self._xid, self._hid, err)
            self._opt_id.step()
        self._shift_in(k, w, yn)
        self._inrange = _within(self._xid, R) and _within(self._xco, R)
        xi = self._excite(k)
        n = self.identifier.n
        on = k >= self.warmup
        acting = self.act and on
        v = 0.0
        gain = math.nan
        if on and (self.act or self.adapt_controller):
            zc, hc = fco.forward(self._xco)
            v = math.tanh(zc)
            if self.adapt_controller and self._inrange:
                # 2. controller through the frozen identifier; straight-through
                # gradient at the output limit
                slot = min(1.0, max(-1.0, v + xi)) if acting else v
                self._xid[n] = slot
                z, h = fid.forward(self._xid)
                if self.identifier.residual:
                    z += self._xid[0]
                gain = fid.dz_dx(h, n)
                fco.backward(self._xco, hc, (z * gain + self.effort * v) * (1.0 - v * v))
                self._opt_co.step()
                zc, _ = fco.forward(self._xco)
                v = math.tanh(zc)
        a = self._finish(v, xi, acting)
        if not math.isfinite(gain):
            gain = fid.dz_dx(self._hid, n)
        return a, err, self._yhat * self._yhat, gain

    def _learn_autograd(self, k: int, w: float, yn: float) -> tuple[float, float, float, float]:
        ident, ctrl = self.identifier, self.controller
        n = ident.n
        err = 0.0
        if k >= 1:
            xprev = torch.from_numpy(self._xid.copy())
            R = self.learn_range
            if self.adapt_identifier and abs(w) <= R and _within(self._xid, R):
                yhat = ident(xprev)
                err = yhat.item() - w
                loss = 0.5 * (yhat - w) ** 2
                self._opt_id.zero_grad()
                loss.backward(inputs=list(ident.parameters()))
                self._opt_id.step()
            else:
                err = self._yhat - w
        self._shift_in(k, w, yn)
        R = self.learn_range
        self._inrange = _within(self._xid, R) and _within(self._xco, R)
        xi = self._excite(k)
        on = k >= self.warmup
        acting = self.act and on
        v = 0.0
        gain = math.nan
        if on and (self.act or self.adapt_controller):
            xco = torch.from_numpy(self._xco.copy())
            if self.adapt_controller and self._inrange:
                vt = ctrl(xco)
                if acting:
                    slot = vt + (torch.clamp(vt + xi, -1.0, 1.0) - vt).detach()
                else:
                    slot = vt
                xid = torch.from_numpy(self._xid.copy())
                x = torch.cat([xid[:n], slot.reshape(1), xid[n + 1:]])
                x.retain_grad()
                z = ident(x)
                loss = 0.5 * z**2 + 0.5 * self.effort * vt**2
                self._opt_co.zero_grad()
                loss.backward(inputs=[*ctrl.parameters(), x])
                self._opt_co.step()
                zf = z.item()
                gain = x.grad[n].item() / zf if zf != 0.0 else math.nan
            with torch.no_grad():
                v = float(ctrl(xco))
        a = self._finish(v, xi, acting)
        if not math.isfinite(gain):
            gain = self._fid.dz_dx(self._hid, n)
        return a, err, self._yhat * self._yhat, gain

    def _fault(self, k: int, y: float, omega: float, status: str, msg: str) -> float:
        self.status = status
        self.fault_step = k
        self.fault_time = k * self.Ts
        self.fault_message = f"step {k} (t = {k * self.Ts:.3f} s): {msg}; adaptation stopped, output 0"
        self._record(k, y, omega, 0.0, math.nan, math.nan, math.nan, math.nan)
        return 0.0

    # ---------------------------------------------------------------- history
    def _grow(self, cap: int) -> None:
        """(Re)allocate the trace buffer: one row per sample, scalars then weights."""
        old = self._cap
        width = len(_HISTORY_SCALARS) + self.identifier.hidden + self.controller.hidden
        buf = np.full((cap, width), math.nan)
        if old:
            buf[:old] = self._hbuf[:old]
        self._hbuf = buf
        self._cap = cap

    def _record(self, k: int, y: float, omega: float, u: float, omega_hat: float,
                e_id: float, e_co: float, gain: float) -> None:
        row = self._hbuf[k]
        ns = len(_HISTORY_SCALARS)
        row[:ns] = (k * self.Ts, y, omega, u, omega_hat, e_id, e_co, gain,
                    1.0 if self._inrange and self.status == "ok" else 0.0)
        hi = self.identifier.hidden
        row[ns:ns + hi] = self._fid.w2
        row[ns + hi:] = self._fco.w2

    @property
    def history(self) -> dict[str, np.ndarray]:
        """Learning traces since the last reset, one row per sample (copies).

        Keys (all shape (K,) unless noted, K = samples so far):

        - ``t`` -- sample time k·Ts in s;
        - ``y``, ``omega`` -- the inputs received (output unit, pu);
        - ``u`` -- the returned increment (input unit);
        - ``omega_hat`` -- the identifier's prediction of ``omega`` made one
          sample earlier (pu; NaN at k = 0);
        - ``e_id`` -- ``½ (Δω − Δω̂)²`` in pu² (NaN at k = 0 and after a fault);
        - ``e_co`` -- ``½ Δω̂(k+1)²`` in pu², the controller cost after its update;
        - ``id_gain`` -- the identifier's one-step sensitivity ∂Δω̂(k+1)/∂u(k)
          in pu per input unit (what the controller's gradient relies on);
        - ``in_range`` -- 1 where the inputs were within ``learn_range`` (the
          networks could learn), 0 where learning was suspended or faulted;
        - ``id_w_out`` (K, hidden) -- identifier output-layer weights;
        - ``co_w_out`` (K, hidden) -- controller output-layer weights.
        """
        K = self._k
        buf = self._hbuf[:K]
        out = {name: buf[:, i].copy() for i, name in enumerate(_HISTORY_SCALARS)}
        ns, hi = len(_HISTORY_SCALARS), self.identifier.hidden
        out["id_w_out"] = buf[:, ns:ns + hi].copy()
        out["co_w_out"] = buf[:, ns + hi:].copy()
        return out

    def __repr__(self) -> str:
        return (f"NeuralDampingController({self.output}->{self.input}, Ts={self.Ts}, "
                f"u_max={self.u_max}, optimizer={self.optimizer!r}, status={self.status!r})")
