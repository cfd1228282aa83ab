"""The numpy fast path over a leading scenario axis: G small networks and their optimisers at once.

:class:`NetStack` is :class:`~.fastpath.FastNet` for G networks of one shape,
their flat weights stacked in one ``(G, n_weights)`` array (the same layout as
:meth:`TinyMLP.flat_numpy`: ``W1`` row-major, ``b1``, ``w2``, ``b2``), the
forward pass and the gradients as batched matrix products
(``np.matmul`` over the scenario axis). :class:`SGDStack` and
:class:`AdamStack` are :class:`~.fastpath.FastSGD` and
:class:`~.fastpath.FastAdam` per row, each with its own learning rate and (for
Adam) its own step count, updating only the rows in a mask. :func:`within_rows`
is :func:`~.guardrails.within` per row. The arithmetic is that of the single
network, operation by operation: a stacked ``np.matmul`` makes, per row, the
BLAS call (``gemv``, ``dot``) that the single network's ``@`` makes, and the
rest is element-wise, so each row's numbers are the single network's to the
last bit on this machine (``tests/test_batched_neural.py``). That matters: an
online Adam run can amplify a difference of one rounding by 1e12 within a few
seconds.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["AdamStack", "NetStack", "SGDStack", "maxabs_rows", "rowdot", "tanh_scalar", "within_rows"]


class NetStack:
    """G one-hidden-layer ``tanh`` perceptrons of one shape, weights stacked.

    Parameters
    ----------
    flat : numpy.ndarray, shape (G, n_weights)
        Each row a network's flat weights (copied).
    n_in, hidden : int
        Inputs and hidden units of every network.

    Attributes
    ----------
    flat, grad : numpy.ndarray, shape (G, n_weights)
        Weights and the last gradient; ``W1`` (G, hidden, n_in), ``b1``
        (G, hidden), ``w2`` (G, hidden), ``b2`` (G,) are views of ``flat``
        (``gW1`` ... of ``grad``).
    """

    def __init__(self, flat: np.ndarray, n_in: int, hidden: int) -> None:
        self.n_in, self.hidden = int(n_in), int(hidden)
        self._bind(np.array(flat, dtype=float, order="C"), None)

    def _bind(self, flat: np.ndarray, grad: np.ndarray | None) -> None:
        h, ni = self.hidden, self.n_in
        a, b, c = h * ni, h * ni + h, h * ni + 2 * h
        if flat.ndim != 2 or flat.shape[1] != c + 1:
            raise ValueError(f"flat weights must have shape (G, {c + 1}), got {flat.shape}")
        self.flat = flat
        self.grad = np.zeros_like(flat) if grad is None else grad
        G = flat.shape[0]
        self.W1, self.b1 = flat[:, :a].reshape(G, h, ni), flat[:, a:b]
        self.w2, self.b2 = flat[:, b:c], flat[:, c]
        g = self.grad
        self.gW1, self.gb1 = g[:, :a].reshape(G, h, ni), g[:, a:b]
        self.gw2, self.gb2 = g[:, b:c], g[:, c]

    def keep(self, rows: np.ndarray) -> None:
        """Keep only the networks ``rows`` (integer indices), in that order."""
        self._bind(self.flat[rows], self.grad[rows])

    def forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pre-activation outputs ``z`` (G,) and hidden activations ``h`` (G, hidden) at ``x`` (G, n_in)."""
        h = np.tanh(np.matmul(self.W1, x[:, :, None])[:, :, 0] + self.b1)
        return rowdot(self.w2, h) + self.b2, h

    def rest(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`forward` at zero input: ``z(0)`` (G,) and ``h(0) = tanh(b1)`` (G, hidden)."""
        h = np.tanh(self.b1)
        return rowdot(self.w2, h) + self.b2, h

    def backward(self, x: np.ndarray, h: np.ndarray, dz: np.ndarray) -> None:
        """Write dL/dθ into ``grad`` given dL/dz (G,) at the point (``x``, ``h``) of :meth:`forward`."""
        self.gb2[:] = dz
        np.multiply(h, dz[:, None], out=self.gw2)
        da = (dz[:, None] * self.w2) * (1.0 - h * h)
        np.multiply(da[:, :, None], x[:, None, :], out=self.gW1)
        self.gb1[:] = da

    def subtract_rest(self, h0: np.ndarray, dz0: np.ndarray) -> None:
        """:meth:`~.fastpath.FastNet.subtract_rest` per row: ``grad`` minus ``dz0`` (G,) times the
        gradient of ``z(0)`` (``h0`` (G, hidden) from :meth:`rest`)."""
        self.gb2 -= dz0
        self.gw2 -= h0 * dz0[:, None]
        self.gb1 -= (dz0[:, None] * self.w2) * (1.0 - h0 * h0)

    def dz_dx(self, h: np.ndarray, col: int) -> np.ndarray:
        """∂z/∂x[col] (G,) at the points whose hidden activations are ``h`` (G, hidden)."""
        return rowdot(self.w2, (1.0 - h * h) * self.W1[:, :, col])


class SGDStack:
    """``θ ← θ − η g`` on the rows in a mask, each row with its own ``η``.

    Parameters
    ----------
    net : NetStack
    lr : numpy.ndarray, shape (G,)
        Learning rates (per sample, on normalised signals).
    """

    def __init__(self, net: NetStack, lr: np.ndarray) -> None:
        self.net, self.lr = net, np.asarray(lr, dtype=float).copy()

    def keep(self, rows: np.ndarray) -> None:
        """Keep only the rows ``rows`` (after :meth:`NetStack.keep` of its net)."""
        self.lr = self.lr[rows]

    def step(self, mask: np.ndarray) -> None:
        """One step of the rows where ``mask`` (G,) is True."""
        net = self.net
        if mask.all():
            net.flat -= self.lr[:, None] * net.grad
        elif mask.any():
            r = np.nonzero(mask)[0]
            net.flat[r] -= self.lr[r, None] * net.grad[r]


class AdamStack:
    """Adam (``torch.optim.Adam``'s arithmetic, its defaults) per row, on the rows in a mask.

    Parameters
    ----------
    net : NetStack
    lr : numpy.ndarray, shape (G,)
    betas, eps : as :class:`~.fastpath.FastAdam`.
    """

    def __init__(self, net: NetStack, lr: np.ndarray, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8) -> None:
        self.net, self.lr, self.eps = net, np.asarray(lr, dtype=float).copy(), float(eps)
        self.b1, self.b2 = betas
        self.m = np.zeros_like(net.flat)
        self.v = np.zeros_like(net.flat)
        self.t = np.zeros(net.flat.shape[0], dtype=int)
        self._p1 = self._p2 = np.ones(0)

    def _powers(self, t_max: int) -> tuple[np.ndarray, np.ndarray]:
        """``beta1**t`` and ``beta2**t`` for t = 0..t_max, by Python's ``float ** int`` (as FastAdam)."""
        if self._p1.size <= t_max:
            n = max(2 * self._p1.size, t_max + 1)
            self._p1 = np.array([self.b1 ** t for t in range(n)])
            self._p2 = np.array([self.b2 ** t for t in range(n)])
        return self._p1, self._p2

    def keep(self, rows: np.ndarray) -> None:
        """Keep only the rows ``rows`` (after :meth:`NetStack.keep` of its net)."""
        self.lr, self.m, self.v, self.t = self.lr[rows], self.m[rows], self.v[rows], self.t[rows]

    def step(self, mask: np.ndarray) -> None:
        """One Adam step of the rows where ``mask`` (G,) is True (the others keep m, v and t)."""
        if not mask.any():
            return
        r = slice(None) if mask.all() else np.nonzero(mask)[0]
        g = self.net.grad[r]
        t = self.t[r] + 1
        self.t[r] = t
        m = self.m[r]
        m += (1.0 - self.b1) * (g - m)
        v = self.v[r] * self.b2
        v += (1.0 - self.b2) * (g * g)
        self.m[r], self.v[r] = m, v
        p1, p2 = self._powers(int(t.max()))
        step_size = self.lr[r] / (1.0 - p1[t])
        denom = np.sqrt(v) / np.sqrt(1.0 - p2[t])[:, None] + self.eps
        self.net.flat[r] -= step_size[:, None] * (m / denom)


def rowdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a[g] @ b[g]`` for every row g (G,), of (G, n) arrays.

    A stacked ``np.matmul`` makes the same BLAS ``dot`` call per row as the
    single network's ``a @ b`` (``np.einsum`` would sum in another order).
    """
    return np.matmul(a[:, None, :], b[:, :, None])[:, 0, 0]


def tanh_scalar(z: np.ndarray) -> np.ndarray:
    """``math.tanh`` of each element (the single controller's scalar ``tanh``; ``np.tanh``
    may differ from it in the last bit)."""
    return np.fromiter(map(math.tanh, z.tolist()), dtype=float, count=z.size)


def maxabs_rows(x: np.ndarray) -> np.ndarray:
    """``max|x|`` of each row of ``x`` (G, n); NaN where a row holds a NaN."""
    return np.maximum(x.max(axis=1), -x.min(axis=1))


def within_rows(x: np.ndarray, bound: np.ndarray | float) -> np.ndarray:
    """:func:`~.guardrails.within` per row: ``max|x| <= bound`` (G,) bool, False for NaN.

    ``within`` tests ``x @ x <= bound**2`` first only because that is cheap for
    one vector; its answer is ``max|x| <= bound`` (``max|x| <= ||x||``), which
    this computes exactly, except where ``max|x|`` lies within one rounding of
    the bound (the squared norm's rounding could decide otherwise there).
    """
    return maxabs_rows(x) <= bound
