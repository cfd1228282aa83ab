"""The paper's Fig. 3 algorithm: measures of the EM mode along an operating-point sweep.

At every point of a sweep of the wind farm's power (Pw, optionally with Qw) or
of the SG loading P, the operating point is solved (warm-started from the
previous feasible point), the model is linearised, the electromechanical (EM)
mode is found, and every measure of :func:`owpp_model.pbh_measures` is
computed. Points without a valid steady state are kept, marked infeasible,
with NaN measures and the solver's message; nothing is dropped silently.

The operating points are solved one by one (closed form, about 20 µs each);
everything after that is batched over the points: one complex-step
evaluation of the model equations for all Jacobians, then the eigen kernel
(:mod:`owpp_model.analysis.eigen`, the same functions the one-point pipeline calls) on
the stack: one eigen-decomposition, one SVD per measure family. The results
equal the point-by-point computation (``tests/test_selection.py`` checks it).
The range rules live in :mod:`owpp_model.analysis.sweep_ranges`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..jsonsafe import json_safe
from ..model.equilibrium import InfeasibleOperatingPointError, OperatingPoint, solve_operating_point
from ..model.linear import UnknownSignalError, batched_jacobians
from ..model.options import ModelOptions
from ..model.params import OperatingConditions, SystemParams
from ..model.variables import CANDIDATE_INPUTS, I_DELTA2, I_M1, I_M2
from .eigen import DEFECTIVE_MESSAGE, damping_ratio, eigen, em_index, frequency_hz, mode_measures
from .selection import PBHMeasures
from .sweep_ranges import sweep_conditions, wind_ramp

__all__ = [
    "fig3_sweep",
    "sweep",
    "SweepResult",
]


@dataclass(frozen=True)
class SweepResult:
    """Measures of the EM mode along a sweep of operating conditions.

    ``N`` is the number of sweep points, ``n`` the number of states, ``m`` of
    inputs and ``p`` of outputs evaluated. Rows of infeasible points hold NaN.

    Attributes
    ----------
    axis : {"Pw", "Qw", "P"}
        The swept quantity (the x axis of the plots).
    x : ndarray, shape (N,)
        Its values, pu.
    Pw, Qw, P : ndarray, shape (N,)
        The conditions actually solved at each point, pu.
    feasible : ndarray of bool, shape (N,)
    errors : tuple of str, length N
        Why a point is infeasible (the solver's or the modal analysis' message);
        ``""`` where feasible.
    states, inputs, outputs : tuple of str
    x0 : ndarray, shape (N, 5)
        Steady-state values of all :data:`STATES`.
    u0 : ndarray, shape (N, 9)
        Steady-state values of all :data:`INPUTS` (M1, M2, δ2 in rad, ...).
    eigenvalues : ndarray, complex, shape (N, n)
        All eigenvalues of A, 1/s, sorted as in :func:`owpp_model.modal_analysis`.
    em : ndarray, complex, shape (N,)
        The EM eigenvalue, 1/s (the root locus over the operating point).
    em_damping : ndarray, shape (N,)
        Its damping ratio ζ = -Re λ / |λ|.
    em_freq_hz : ndarray, shape (N,)
        Its damped frequency, Hz.
    controllability : ndarray, shape (N, m)
        σ_min([λI - A, b_i]) (the paper's measure, units of b_i).
    observability : ndarray, shape (N, p)
        σ_min([λI - A; c_j]) (units of c_j).
    ctrl_geom : ndarray, shape (N, m)
        |w b_i| / (||w|| ||b_i||).
    obs_geom : ndarray, shape (N, p)
        |c_j v| / (||c_j|| ||v||).
    residues : ndarray, complex, shape (N, p, m)
        R[k, j, i] = (c_j v)(w b_i) / (w v).
    """

    axis: str
    x: np.ndarray
    Pw: np.ndarray
    Qw: np.ndarray
    P: np.ndarray
    feasible: np.ndarray
    errors: tuple[str, ...]
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    x0: np.ndarray
    u0: np.ndarray
    eigenvalues: np.ndarray
    em: np.ndarray
    em_damping: np.ndarray
    em_freq_hz: np.ndarray
    controllability: np.ndarray
    observability: np.ndarray
    ctrl_geom: np.ndarray
    obs_geom: np.ndarray
    residues: np.ndarray

    def __len__(self) -> int:
        return int(self.x.size)

    def point(self, k: int) -> PBHMeasures:
        """The measures at sweep point ``k`` as a :class:`PBHMeasures`.

        Raises
        ------
        ValueError
            If point ``k`` is infeasible (the message says why).
        """
        if not self.feasible[k]:
            raise InfeasibleOperatingPointError(
                f"sweep point {k} ({self.axis} = {self.x[k]:.4g}) is infeasible: {self.errors[k]}")
        return PBHMeasures(complex(self.em[k]), self.inputs, self.outputs,
                           self.controllability[k].copy(), self.observability[k].copy(),
                           self.ctrl_geom[k].copy(), self.obs_geom[k].copy(),
                           self.residues[k].copy())

    def as_dict(self) -> dict:
        """JSON-friendly copy: NaN becomes ``None``, complex values (re, im) or (abs, deg)."""
        clean = json_safe
        u0 = self.u0
        return {
            "axis": self.axis, "x": clean(self.x), "Pw": clean(self.Pw), "Qw": clean(self.Qw),
            "P": clean(self.P), "feasible": self.feasible.tolist(), "errors": list(self.errors),
            "inputs": list(self.inputs), "outputs": list(self.outputs),
            "em_re": clean(self.em.real), "em_im": clean(self.em.imag),
            "em_damping": clean(self.em_damping), "em_freq_hz": clean(self.em_freq_hz),
            "M1": clean(u0[:, I_M1]), "M2": clean(u0[:, I_M2]), "delta2": clean(u0[:, I_DELTA2]),
            "controllability": clean(self.controllability),
            "observability": clean(self.observability),
            "ctrl_geom": clean(self.ctrl_geom), "obs_geom": clean(self.obs_geom),
            "residue_abs": clean(np.abs(self.residues)),
            "residue_deg": clean(np.degrees(np.angle(self.residues))),
        }


def _evaluated_names(o: ModelOptions, inputs: Sequence[str] | None,
                     outputs: Sequence[str] | None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The inputs and outputs to evaluate (default: control inputs, all outputs), checked."""
    in_names, out_names = o.inputs(), o.outputs()
    inputs = tuple(inputs) if inputs else tuple(i for i in in_names if i in CANDIDATE_INPUTS)
    outputs = tuple(outputs) if outputs else out_names
    for name in inputs:
        if name not in in_names:
            raise UnknownSignalError(f"unknown input {name!r}; this model has inputs {in_names}")
    for name in outputs:
        if name not in out_names:
            raise UnknownSignalError(f"unknown output {name!r}; this model has outputs {out_names}")
    return inputs, outputs


def _solve_points(params: SystemParams, conds: list[OperatingConditions], o: ModelOptions
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Operating points one by one, each warm-started from the last feasible one.

    Returns
    -------
    x0 : ndarray, shape (N, nx)
        ``nx = len(o.state_vector())`` (5; 11 under vector control).
    u0 : ndarray, shape (N, nu)
        ``nu = len(o.input_vector())`` (10; 12 under vector control).
        NaN rows where infeasible.
    ok : ndarray of bool, shape (N,)
    errors : list of str, length N
        The solver's message where infeasible, ``""`` elsewhere.
    """
    N = len(conds)
    errors = [""] * N
    x0 = np.full((N, len(o.state_vector())), np.nan)
    u0 = np.full((N, len(o.input_vector())), np.nan)
    ok = np.zeros(N, dtype=bool)
    warm: OperatingPoint | None = None
    for k, c in enumerate(conds):
        try:
            op = solve_operating_point(params, c, o, warm_start=warm)
        except InfeasibleOperatingPointError as e:
            errors[k] = str(e)
            continue
        warm = op
        x0[k], u0[k], ok[k] = op.x0, op.u0, True
    return x0, u0, ok, errors


def _state_space(params: SystemParams, o: ModelOptions, x0: np.ndarray, u0: np.ndarray,
                 inputs: tuple[str, ...], outputs: tuple[str, ...]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (K, n, n), B (K, n, m), C (K, p, n) at K points in one complex-step evaluation."""
    J, Y = batched_jacobians(params, o, np.concatenate([x0, u0], axis=1))
    sv, iv, yv = o.state_vector(), o.input_vector(), o.output_vector()
    si = [sv.index(s) for s in o.states()]
    bi = [len(sv) + iv.index(i) for i in inputs]
    yi = [yv.index(j) for j in outputs]
    return J[:, si][:, :, si], J[:, si][:, :, bi], Y[:, yi][:, :, si]


def _nan_measures(N: int, n: int, m: int, p: int) -> dict[str, np.ndarray]:
    """Result arrays of a sweep, all NaN (filled in at the feasible points)."""
    cnan = complex(np.nan, np.nan)
    return {"eigenvalues": np.full((N, n), cnan), "em": np.full(N, cnan),
            "controllability": np.full((N, m), np.nan), "observability": np.full((N, p), np.nan),
            "ctrl_geom": np.full((N, m), np.nan), "obs_geom": np.full((N, p), np.nan),
            "residues": np.full((N, p, m), cnan)}


def _em_measures(params: SystemParams, o: ModelOptions, x0: np.ndarray, u0: np.ndarray,
                 ok: np.ndarray, errors: list[str], inputs: tuple[str, ...],
                 outputs: tuple[str, ...]) -> tuple[dict[str, np.ndarray], np.ndarray, list[str]]:
    """Eigenvalues, EM mode and its measures at the feasible points (batched).

    Returns
    -------
    measures : dict of ndarray
        The :class:`SweepResult` fields from ``eigenvalues`` to ``residues``
        (NaN rows where infeasible).
    ok, errors
        Copies of the inputs in which points whose A is defective are marked
        infeasible, with :data:`~owpp_model.analysis.eigen.DEFECTIVE_MESSAGE`.
    """
    ok, errors = ok.copy(), list(errors)
    states = o.states()
    out = _nan_measures(len(ok), len(states), len(inputs), len(outputs))
    idx = np.flatnonzero(ok)
    if not idx.size:
        return out, ok, errors
    A, B, C = _state_space(params, o, x0[idx], u0[idx], inputs, outputs)
    modes = eigen(A)
    for k in idx[modes.defective]:
        errors[k] = DEFECTIVE_MESSAGE
    ok[idx[modes.defective]] = False
    good = ~modes.defective
    idx, A, B, C = idx[good], A[good], B[good], C[good]
    if not idx.size:
        return out, ok, errors
    lam, V, W = modes.eigenvalues[good], modes.right[good], modes.left[good]
    e = em_index(lam, modes.participation[good], states.index("delta"), states.index("omega"))
    ar = np.arange(idx.size)
    lam_em = lam[ar, e]
    meas = mode_measures(lam_em, V[ar, :, e], W[ar, e, :], A, B, C)
    out["eigenvalues"][idx] = lam
    out["em"][idx] = lam_em
    for name, value in meas._asdict().items():
        out[name][idx] = value
    return out, ok, errors


def sweep(params: SystemParams, base_conditions: OperatingConditions,
          options: ModelOptions | None = None, *, Pw: object = None, Qw: object = None,
          P: object = None, inputs: Sequence[str] | None = None,
          outputs: Sequence[str] | None = None) -> SweepResult:
    """Run the paper's Fig. 3 algorithm over a range of operating conditions.

    Parameters
    ----------
    params : SystemParams
    base_conditions : OperatingConditions
        The conditions held fixed (e.g. :data:`owpp_model.LIGHT`).
    options : ModelOptions, optional
        Defaults to ``ModelOptions()``.
    Pw, Qw, P : array_like, shape (N,), optional
        What to sweep, pu; see :func:`sweep_conditions` for the rules
        (Pw with optional Qw stepped together, Qw alone, or P alone).
    inputs, outputs : sequence of str, optional
        Subsets to evaluate; default: the model's control inputs and all its outputs.

    Returns
    -------
    SweepResult
        One row per point, infeasible points marked (NaN + message).

    Raises
    ------
    ValueError
        For a bad range (empty, non-finite, reversed, non-monotone, unequal
        lengths) or an unknown input/output name. Infeasible operating points
        do *not* raise; they are recorded in ``SweepResult.errors``.
    """
    o = options or ModelOptions()
    axis, conds = sweep_conditions(base_conditions, Pw=Pw, Qw=Qw, P=P)
    inputs, outputs = _evaluated_names(o, inputs, outputs)
    x0, u0, ok, errors = _solve_points(params, conds, o)
    meas, ok, errors = _em_measures(params, o, x0, u0, ok, errors, inputs, outputs)
    em = meas["em"]                     # NaN at infeasible points, so are ζ and f
    return SweepResult(
        axis=axis, x=np.array([getattr(c, axis) for c in conds]),
        Pw=np.array([c.Pw for c in conds]), Qw=np.array([c.Qw for c in conds]),
        P=np.array([c.P for c in conds]), feasible=ok, errors=tuple(errors),
        states=o.states(), inputs=inputs, outputs=outputs, x0=x0, u0=u0,
        em_damping=damping_ratio(em), em_freq_hz=frequency_hz(em), **meas,
    )


def fig3_sweep(params: SystemParams, conditions: OperatingConditions,
               options: ModelOptions | None = None, n: int = 101, Pw0: float = 0.0,
               Qw0: float = 0.0) -> SweepResult:
    """The Fig. 3 algorithm as the paper states it: step Pw (and Qw) from P0 up to P_total.

    Parameters
    ----------
    params : SystemParams
    conditions : OperatingConditions
        End point of the ramp and the SG loading (e.g. :data:`owpp_model.LIGHT`).
    options : ModelOptions, optional
    n : int
        Number of points.
    Pw0, Qw0 : float
        Start of the ramp, pu.

    Returns
    -------
    SweepResult
    """
    pw, qw = wind_ramp(conditions, n, Pw0, Qw0)
    return sweep(params, conditions, options, Pw=pw, Qw=qw)
