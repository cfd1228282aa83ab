"""The two networks of the neural damping controller: weights and ``forward`` only.

As in torch's ``nn/modules``, a module here holds its parameters and its
forward pass; learning lives elsewhere (:mod:`.fastpath` for the hand-written
gradients on the modules' storage, :mod:`.adaptive` for the online loop,
:mod:`owpp_model.controllers.pretrain` for the offline phase).

* :class:`NeuralIdentifier` -- a series-parallel NARMA multilayer perceptron
  that predicts the speed deviation one sample ahead, ``Δω(k+1)``, from the
  last ``n`` measured ``Δω`` and the last ``m`` applied inputs ``u``
  (``tanh`` hidden layer, linear output).
* :class:`NeuralController` -- a recurrent network fed the last ``n_y``
  samples of the measured signal ``y`` and its own last ``n_u`` outputs
  (``tanh`` hidden layer, ``tanh`` output), minus its output at rest, so that
  it is zero at the operating point (a deviation, like every signal it sees).

Both keep all their parameters in one flat float64 buffer (``W1``, ``b1``,
``W2``, ``b2`` are views of it) so that the fast path can update and check
them with one numpy operation.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

__all__ = ["DTYPE", "NeuralConfigError", "NeuralController", "NeuralIdentifier", "TinyMLP"]

#: Floating-point type of every parameter.
DTYPE = torch.float64
_DTYPE = DTYPE


class NeuralConfigError(ValueError):
    """A size, scale, limit or option of the neural controller is out of range."""


class TinyMLP(nn.Module):
    """One-hidden-layer perceptron whose parameters share one flat float64 storage.

    Parameters ``W1`` (hidden, n_in), ``b1`` (hidden,), ``W2`` (1, hidden),
    ``b2`` (1,) are views into a single contiguous buffer so that the fast
    path can update and check all of them with one numpy operation.
    """

    out_tanh: bool = False

    def __init__(self, n_in: int, hidden: int, *, seed: int, out_init: float) -> None:
        super().__init__()
        if n_in < 1 or hidden < 1:
            raise NeuralConfigError(f"n_in and hidden must be >= 1, got {n_in}, {hidden}")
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


class NeuralIdentifier(TinyMLP):
    """Series-parallel NARMA identifier of the speed deviation.

    Predicts the normalised ``Δω(k+1) / omega_scale`` from the regressor
    ``x = [features of Δω(k), ..., Δω(k-n+1) (n), u(k)/u_scale, ..., u(k-m+1)/u_scale (m)]``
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
            raise NeuralConfigError(f"n and m must be >= 1, got n={n}, m={m}")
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


class NeuralController(TinyMLP):
    """Recurrent neural damping controller, zero at rest.

    Input ``x = [features of y(k), ..., y(k-n_y+1) (n_y), v(k-1), ..., v(k-n_u) (n_u)]``
    where ``v = u / u_scale`` are its own past (normalised) outputs; ``tanh``
    hidden layer and ``tanh`` output ``g(x) = tanh(w2 · tanh(W1 x + b1) + b2)``.
    The output is the deviation from the output at rest,

    ``v(x) = g(x) - g(0)``,

    so that ``v(0) = 0`` exactly for any weights: every input is a deviation
    from the operating point (the features of ``y``, the past outputs), and so
    is the output; a controller that settles at rest commands no step of its
    input. ``g(0) = tanh(w2 · tanh(b1) + b2)`` is recomputed from the present
    weights at every call (it moves as they learn), and the gradient is that
    of the difference. ``v`` lies in ``(-1 - g(0), 1 - g(0))``; the physical
    control is ``u = u_scale v`` clipped to ``[u_min, u_max]``
    (``u_scale = max(u_max, -u_min)``, see
    :class:`~owpp_model.controllers.neural.adaptive.NeuralDampingController`).
    Why the rest output is subtracted and not washed out: ``docs/control.md``.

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
        small (0.1) so that an untrained controller has a small gain.
    """

    out_tanh = True

    def __init__(
        self, n_y: int = 3, n_u: int = 2, hidden: int = 4, *, seed: int = 1,
        out_init: float = 0.1,
    ) -> None:
        if n_y < 1 or n_u < 0:
            raise NeuralConfigError(f"need n_y >= 1 and n_u >= 0, got n_y={n_y}, n_u={n_u}")
        super().__init__(n_y + n_u, hidden, seed=seed, out_init=out_init)
        self.n_y = int(n_y)
        self.n_u = int(n_u)

    def rest_output(self) -> torch.Tensor:
        """``g(0) = tanh(w2 · tanh(b1) + b2)``, the uncorrected output at zero input, shape ().

        Computed by the same operations as ``g(x)``, so ``forward(0)`` is 0 to the last bit.
        """
        return super().forward(torch.zeros(self.n_in, dtype=_DTYPE))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The controller output ``v(x) = g(x) - g(0)``.

        Parameters
        ----------
        x : torch.Tensor, shape (..., n_y + n_u), float64

        Returns
        -------
        torch.Tensor, shape (...,)
            Normalised output, 0 at ``x = 0``.
        """
        return super().forward(x) - self.rest_output()
