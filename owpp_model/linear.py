"""Linearisation: A, B, C, D of the model at an operating point.

The Jacobians are computed by complex-step differentiation: each state and
input is perturbed by ``i h`` with ``h = 1e-100`` in one batched evaluation of
the model equations, and ``Im f / h`` is the exact derivative up to round-off
(the truncation error is O(h^2), there is no subtractive cancellation). This
is forward-mode automatic differentiation with complex numbers as the dual
numbers; the model code is written without ``abs``/``conj`` to allow it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dynamics import derivatives, outputs
from .equilibrium import OperatingPoint
from .params import INPUTS, OUTPUTS, STATES, ModelOptions, SystemParams

H_CS = 1e-100


@dataclass(frozen=True)
class LinearModel:
    """Linearised model ``dx' = A dx + B du``, ``dy = C dx + D du``.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
    D : ndarray, shape (p, m)
    states, inputs, outputs : tuple of str
        Names of the rows/columns (units: rad, pu, s as in ``owpp_model.params``).
    op : OperatingPoint
        The point linearised about.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    op: OperatingPoint

    def b(self, name: str) -> np.ndarray:
        """Column of B for input ``name``, shape (n,)."""
        return self.B[:, self.input_index(name)]

    def c(self, name: str) -> np.ndarray:
        """Row of C for output ``name``, shape (n,)."""
        return self.C[self.output_index(name), :]

    def input_index(self, name: str) -> int:
        """Column index of an input; ValueError naming the valid inputs."""
        if name not in self.inputs:
            raise ValueError(f"unknown input {name!r}; this model has inputs {self.inputs}")
        return self.inputs.index(name)

    def output_index(self, name: str) -> int:
        """Row index of an output; ValueError naming the valid outputs."""
        if name not in self.outputs:
            raise ValueError(f"unknown output {name!r}; this model has outputs {self.outputs}")
        return self.outputs.index(name)

    def to_statespace(self):
        """python-control ``StateSpace`` carrying the state/input/output names."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, states=list(self.states),
                          inputs=list(self.inputs), outputs=list(self.outputs))


def batched_jacobians(params: SystemParams, options: ModelOptions, z0: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Complex-step Jacobians at K points in one evaluation of the model equations.

    Parameters
    ----------
    z0 : ndarray, shape (K, 14)
        States (``STATES``) then inputs (``INPUTS``) at each point.

    Returns
    -------
    J : ndarray, shape (K, 5, 14)
        d(dx/dt)/d(x, u).
    Y : ndarray, shape (K, 9, 14)
        d(y)/d(x, u), rows in ``OUTPUTS`` order, zero for absent outputs.
    """
    K, nz = z0.shape
    Z = np.repeat(z0[:, :, None], nz, axis=2).astype(complex)     # (K, variable, perturbation)
    Z[:, np.arange(nz), np.arange(nz)] += 1j * H_CS
    nx = len(STATES)
    x = tuple(Z[:, i, :] for i in range(nx))
    u = tuple(Z[:, nx + i, :] for i in range(nz - nx))
    f = derivatives(x, u, params, options, None, xp=np)
    y = outputs(x, u, params, options, None, xp=np)
    J = np.stack([np.broadcast_to(fi, (K, nz)) for fi in f], axis=1).imag / H_CS
    Y = np.zeros((K, len(OUTPUTS), nz))
    for j, name in enumerate(OUTPUTS):
        if name in y:
            Y[:, j, :] = np.broadcast_to(y[name], (K, nz)).imag / H_CS
    return J, Y


def jacobians(params: SystemParams, op: OperatingPoint, options: ModelOptions | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Full Jacobians over all 5 states and 9 inputs at one point (complex step).

    Returns
    -------
    A : (5, 5), B : (5, 9), C : (9, 5), D : (9, 9) ndarrays
        Rows/columns in :data:`STATES`, :data:`INPUTS`, :data:`OUTPUTS` order;
        rows of absent outputs (no HVDC) are zero.
    """
    o = options or op.options
    nx = len(STATES)
    J, Y = batched_jacobians(params, o, np.concatenate([op.x0, op.u0])[None, :])
    return J[0, :, :nx], J[0, :, nx:], Y[0, :, :nx], Y[0, :, nx:]


def linearize(params: SystemParams, op: OperatingPoint,
              options: ModelOptions | None = None) -> LinearModel:
    """Linearise the model at an operating point.

    Parameters
    ----------
    params : SystemParams
    op : OperatingPoint
        From :func:`owpp_model.solve_operating_point`.
    options : ModelOptions, optional
        Defaults to the options the point was solved with.

    Returns
    -------
    LinearModel
        Only the states, inputs and outputs present with ``options`` (without
        HVDC: 4 states, inputs ``Upss, Pm, Vref``, outputs ``delta, omega, Pe,
        Vt, Vm``).
    """
    o = options or op.options
    A, B, C, D = jacobians(params, op, o)
    s, i, y = o.states(), o.inputs(), o.outputs()
    si = [STATES.index(k) for k in s]
    ii = [INPUTS.index(k) for k in i]
    yi = [OUTPUTS.index(k) for k in y]
    return LinearModel(A[np.ix_(si, si)], B[np.ix_(si, ii)], C[np.ix_(yi, si)],
                       D[np.ix_(yi, ii)], s, i, y, op)
