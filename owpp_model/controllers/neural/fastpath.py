"""The numpy fast path: forward, backward and optimiser steps on the modules' storage.

The networks have a few dozen weights, so torch's per-call overhead would
dominate one online step (see ``benchmarks/bench_neural_step.py``). These
classes run a hand-written forward/backward pass on float64 numpy arrays that
are *views of the nn.Modules' parameter storage* (:meth:`TinyMLP.flat_numpy`):
the modules stay the single source of the weights (``state_dict()`` always
reflects the latest update) and nothing is copied per step. The tests check
the gradients against torch autograd to 1e-10 and :class:`FastAdam` against
``torch.optim.Adam``.
"""

from __future__ import annotations

import math

import numpy as np

from owpp_model.controllers.neural.networks import TinyMLP

__all__ = ["FastAdam", "FastNet", "FastSGD"]


class FastNet:
    """Hand-written forward/backward on numpy views of a :class:`TinyMLP`."""

    __slots__ = ("flat", "grad", "W1", "b1", "w2", "b2", "gW1", "gb1", "gw2", "gb2")

    def __init__(self, module: TinyMLP) -> None:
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

    def rest(self) -> tuple[float, np.ndarray]:
        """``forward`` at zero input: ``z(0)`` (float) and ``h(0) = tanh(b1)`` (hidden,).

        The same numbers as ``forward(np.zeros(n_in))`` to the last bit
        (``W1 @ 0 + b1`` is ``b1``).
        """
        h = np.tanh(self.b1)
        return float(self.w2 @ h) + float(self.b2[0]), h

    def backward(self, x: np.ndarray, h: np.ndarray, dz: float) -> None:
        """Write dL/dθ into ``grad`` given dL/dz."""
        self.gb2[0] = dz
        np.multiply(h, dz, out=self.gw2)
        da = (dz * self.w2) * (1.0 - h * h)
        np.multiply(da[:, None], x, out=self.gW1)
        self.gb1[:] = da

    def subtract_rest(self, h0: np.ndarray, dz0: float) -> None:
        """Subtract from ``grad`` the gradient of ``z(0)`` times ``dz0`` (``h0`` from :meth:`rest`).

        After :meth:`backward` at ``x`` with ``dz``, ``grad`` is then the gradient of
        ``dz z(x) - dz0 z(0)`` (``W1`` gets nothing from the zero input): the
        controller's output is ``tanh z(x) - tanh z(0)``.
        """
        self.gb2[0] -= dz0
        self.gw2 -= h0 * dz0
        self.gb1 -= (dz0 * self.w2) * (1.0 - h0 * h0)

    def dz_dx(self, h: np.ndarray, col: int) -> float:
        """∂z/∂x[col] at the point whose hidden activations are ``h``."""
        return float(self.w2 @ ((1.0 - h * h) * self.W1[:, col]))


class FastSGD:
    """``θ ← θ − η g`` on the flat buffer (same as ``torch.optim.SGD``)."""

    def __init__(self, net: FastNet, lr: float) -> None:
        self.net, self.lr = net, float(lr)

    def step(self) -> None:
        self.net.flat -= self.lr * self.net.grad


class FastAdam:
    """Adam on the flat buffer, the arithmetic of ``torch.optim.Adam`` (defaults)."""

    def __init__(self, net: FastNet, lr: float, betas: tuple[float, float] = (0.9, 0.999),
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

