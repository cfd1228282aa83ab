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

from .call_forms import require_operating_point, takes_only
from .dynamics import evaluate_model
from .equilibrium import OperatingPoint
from .options import ModelOptions
from .params import SystemParams

__all__ = ["H_CS", "LinearModel", "UnknownSignalError", "batched_jacobians", "jacobians",
           "linearize"]


class UnknownSignalError(ValueError):
    """A state, input or output name the model does not have."""

H_CS = 1e-100
"""Complex-step size."""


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
        Names of the rows/columns (units: rad, pu, s as in ``owpp_model.model.params``).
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
            raise UnknownSignalError(f"unknown input {name!r}; this model has inputs {self.inputs}")
        return self.inputs.index(name)

    def output_index(self, name: str) -> int:
        """Row index of an output; ValueError naming the valid outputs."""
        if name not in self.outputs:
            raise UnknownSignalError(f"unknown output {name!r}; this model has outputs {self.outputs}")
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
    params : SystemParams
    options : ModelOptions
    z0 : ndarray, shape (K, nx + nu)
        States (``options.state_vector()``: 5, 11 under vector control) then inputs
        (``options.input_vector()``: 10 or 13) at each point.

    Returns
    -------
    J : ndarray, shape (K, nx, nx + nu)
        d(dx/dt)/d(x, u).
    Y : ndarray, shape (K, ny, nx + nu)
        d(y)/d(x, u), rows in ``options.output_vector()`` order, zero for absent outputs.
    """
    K, nz = z0.shape
    nx = len(options.state_vector())
    out_names = options.output_vector()
    Z = z0[:, :, None] + (1j * H_CS) * np.eye(nz)                  # (K, variable, perturbation)
    _, f, y = evaluate_model(tuple(Z[:, :nx].transpose(1, 0, 2)),
                             tuple(Z[:, nx:].transpose(1, 0, 2)), params, options, None, xp=np)
    J = np.array(f).imag                                             # (5, K, nz)
    present = [j for j, name in enumerate(out_names) if name in y]
    Y = np.zeros((len(out_names), K, nz))
    Y[present] = np.array([y[out_names[j]] for j in present]).imag
    return J.transpose(1, 0, 2) / H_CS, Y.transpose(1, 0, 2) / H_CS


@takes_only("jacobians(op)")
def jacobians(op: OperatingPoint) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Full Jacobians over all 5 states and 10 inputs (11 and 13 under vector control) at
    one point (complex step).

    Parameters
    ----------
    op : OperatingPoint
        It carries the parameters and options used.

    Returns
    -------
    A : (5, 5), B : (5, 10), C : (9, 5), D : (9, 10) ndarrays
        Rows/columns in :data:`STATES`, :data:`INPUTS`, :data:`OUTPUTS` order
        (``options.state_vector()``, ``.input_vector()``, ``.output_vector()``);
        rows of absent outputs (no HVDC) are zero.
    """
    op = require_operating_point(op, "jacobians(op)")
    nx = len(op.options.state_vector())
    J, Y = batched_jacobians(op.params, op.options, np.concatenate([op.x0, op.u0])[None, :])
    return tuple(np.ascontiguousarray(M) for M in (J[0, :, :nx], J[0, :, nx:], Y[0, :, :nx], Y[0, :, nx:]))


@takes_only("linearize(op)")
def linearize(op: OperatingPoint) -> LinearModel:
    """Linearise the model at an operating point.

    Parameters
    ----------
    op : OperatingPoint
        From :func:`owpp_model.solve_operating_point`; it carries the
        parameters and options used.

    Returns
    -------
    LinearModel
        Only the states, inputs and outputs present with the point's options
        (without HVDC: 4 states, inputs ``Upss, Pm, Vref``, outputs ``delta,
        omega, Pe, Vt, Vm``).

    Raises
    ------
    CallFormError
        (a TypeError) ``linearize(x)`` with something that is not an OperatingPoint, or
        the removed form ``linearize(params, op, options)``.
    """
    op = require_operating_point(op, "linearize(op)")
    A, B, C, D = jacobians(op)
    o = op.options
    s, i, y = o.states(), o.inputs(), o.outputs()
    sv, iv, yv = o.state_vector(), o.input_vector(), o.output_vector()
    if (s, i, y) != (sv, iv, yv):
        si = [sv.index(k) for k in s]
        ii = [iv.index(k) for k in i]
        yi = [yv.index(k) for k in y]
        A, B, C, D = A[np.ix_(si, si)], B[np.ix_(si, ii)], C[np.ix_(yi, si)], D[np.ix_(yi, ii)]
    return LinearModel(A, B, C, D, s, i, y, op)
