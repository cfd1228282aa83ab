"""Input-output selection at a mode: PBH measures, geometric measures, residues.

The paper's measure is the minimum singular value of the PBH matrices
``[λI - A, b_i]`` (controllability of input i) and ``[λI - A; c_j]``
(observability of output j). It is zero exactly when the mode is uncontrollable
(unobservable), but its size depends on how b_i and c_j are scaled (radians vs
per unit, a gain on the actuator), on the state coordinates, and it saturates:
however large b_i, it never exceeds :func:`sigma_min_limit`. Beside it:

- ``ctrl_geom[i] = |w b_i| / (||w|| ||b_i||)``, the cosine of the angle between
  the left eigenvector w and b_i, and ``obs_geom[j] = |c_j v| / (||c_j|| ||v||)``:
  independent of the units of u_i and y_j, *not* of the state coordinates;
- residues ``R[j, i] = (c_j v)(w b_i) / (w v)``: the sensitivity dλ/dK of the
  mode to a feedback ``u_i = K y_j``, independent of the state coordinates and
  of the eigenvector scaling, proportional to the units of u_i and y_j; its
  angle is what a lead-lag must compensate.

:func:`rescale` re-expresses a linear model in other units or state
coordinates, :func:`scaling_demo` shows what each change does to each measure.
See ``docs/selection.md``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..model.linear import LinearModel, UnknownSignalError
from ..model.variables import CANDIDATE_INPUTS
from .eigen import mode_measures
from .modal import ModalAnalysis, modal_analysis

__all__ = ["RANK_BY", "SelectionError", "PBHMeasures", "PairRanking", "ScalingRow", "pbh_measures",
           "rank_pairs",
           "rescale", "scaling_demo", "sigma_min_limit"]


class SelectionError(ValueError):
    """A bad argument to the input-output selection (mode, criterion, scale, side)."""


@dataclass(frozen=True)
class PBHMeasures:
    """Controllability/observability of one mode by every input and output.

    Attributes
    ----------
    mode : complex
        The eigenvalue λ, 1/s.
    inputs, outputs : tuple of str
    controllability : ndarray, shape (m,)
        σ_min([λI - A, b_i]) per input (the paper's measure; units of b_i).
    observability : ndarray, shape (p,)
        σ_min([λI - A; c_j]) per output (units of c_j).
    ctrl_geom : ndarray, shape (m,)
        |w b_i| / (||w|| ||b_i||) in [0, 1]; 0 where b_i = 0.
    obs_geom : ndarray, shape (p,)
        |c_j v| / (||c_j|| ||v||) in [0, 1]; 0 where c_j = 0.
    residues : ndarray, shape (p, m), complex
        R[j, i] = (c_j v)(w b_i) / (w v) (output unit per input unit per s);
        independent of how v and w are scaled.
    """

    mode: complex
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    controllability: np.ndarray
    observability: np.ndarray
    ctrl_geom: np.ndarray
    obs_geom: np.ndarray
    residues: np.ndarray

    def as_dict(self) -> dict:
        """JSON-friendly copy (complex residues as magnitude and angle in degrees)."""
        return {
            "mode": [self.mode.real, self.mode.imag],
            "inputs": list(self.inputs), "outputs": list(self.outputs),
            "controllability": self.controllability.tolist(),
            "observability": self.observability.tolist(),
            "ctrl_geom": self.ctrl_geom.tolist(), "obs_geom": self.obs_geom.tolist(),
            "residue_abs": np.abs(self.residues).tolist(),
            "residue_deg": np.degrees(np.angle(self.residues)).tolist(),
        }


def _mode_vectors(lin: LinearModel, lam: complex,
                  modes: ModalAnalysis | None) -> tuple[np.ndarray, np.ndarray]:
    """Right eigenvector v and left eigenvector w (w v = 1) of the eigenvalue nearest lam."""
    if modes is None:
        modes = modal_analysis(lin)
    k = int(np.argmin(np.abs(modes.eigenvalues - lam)))
    return modes.right[:, k], modes.left[k, :]


def pbh_measures(lin: LinearModel, mode: complex, modes: ModalAnalysis | None = None,
                 inputs: tuple[str, ...] | None = None,
                 outputs: tuple[str, ...] | None = None) -> PBHMeasures:
    """PBH, geometric and residue measures of one mode for all inputs and outputs.

    Parameters
    ----------
    lin : LinearModel
    mode : complex
        An eigenvalue of ``lin.A`` (usually ``modes.em``), 1/s.
    modes : ModalAnalysis, optional
        Reused for the eigenvectors when given (saves an eigen-decomposition).
    inputs, outputs : tuple of str, optional
        Subsets to evaluate; default: the model's control inputs (those of
        :data:`~owpp_model.model.variables.CANDIDATE_INPUTS` present: the paper's seven, under vector
        control without M2, δ2 and with id_sup, iq_sup, Vdc_sup) and all its outputs.

    Returns
    -------
    PBHMeasures
    """
    if not np.isfinite(mode):
        raise SelectionError(f"mode must be a finite complex number, got {mode!r}")
    inputs = inputs or tuple(i for i in lin.inputs if i in CANDIDATE_INPUTS)
    outputs = outputs or lin.outputs
    ii = [lin.input_index(i) for i in inputs]
    jj = [lin.output_index(j) for j in outputs]
    v, w = _mode_vectors(lin, mode, modes)
    m = mode_measures(complex(mode), v, w, lin.A, lin.B[:, ii], lin.C[jj, :])
    return PBHMeasures(complex(mode), tuple(inputs), tuple(outputs), *m)


RANK_BY: tuple[str, ...] = ("geometric", "paper", "residue")
"""Criteria :func:`rank_pairs` can sort by."""


@dataclass(frozen=True)
class PairRanking:
    """All input-output pairs ranked by one joint measure.

    Attributes
    ----------
    pairs : list of (input, output)
        Best first.
    joint : ndarray, shape (k,)
        ctrl_geom[i] * obs_geom[j] = |R_ij| / (||c_j|| ||v|| ||w|| ||b_i||)
        (independent of the units of u_i and y_j, not of the state coordinates).
    paper : ndarray, shape (k,)
        Product of the paper's σ_min measures for the same pairs (depends on both).
    residue_abs, residue_deg : ndarray, shape (k,)
        |R_ij| and its angle in degrees (independent of the state coordinates,
        proportional to the units of u_i and y_j).
    by : str
        The criterion the pairs are sorted by, one of :data:`RANK_BY`.
    """

    pairs: list[tuple[str, str]]
    joint: np.ndarray
    paper: np.ndarray
    residue_abs: np.ndarray
    residue_deg: np.ndarray
    by: str = "geometric"


def rank_pairs(meas: PBHMeasures, by: str = "geometric") -> PairRanking:
    """Rank every (input, output) pair of ``meas``, best first.

    Parameters
    ----------
    meas : PBHMeasures
    by : {"geometric", "paper", "residue"}
        ``"geometric"``: ctrl_geom[i] * obs_geom[j] (default);
        ``"paper"``: controllability[i] * observability[j] (σ_min products);
        ``"residue"``: |R_ij| in the model's units (pu, rad).
        Ties keep the order outputs-major, inputs-minor of ``meas``.

    Returns
    -------
    PairRanking
    """
    if by not in RANK_BY:
        raise SelectionError(f"unknown ranking criterion by={by!r}; use one of {RANK_BY}")
    J = np.outer(meas.obs_geom, meas.ctrl_geom).ravel()   # (p, m) flattened, outputs-major
    Ppap = np.outer(meas.observability, meas.controllability).ravel()
    R = meas.residues.ravel()
    Rabs = np.abs(R)
    order = np.argsort(-{"geometric": J, "paper": Ppap, "residue": Rabs}[by], kind="stable")
    m = len(meas.inputs)
    return PairRanking(
        pairs=[(meas.inputs[k % m], meas.outputs[k // m]) for k in order.tolist()],
        joint=J[order], paper=Ppap[order], residue_abs=Rabs[order],
        residue_deg=np.degrees(np.angle(R[order])), by=by,
    )


def rescale(lin: LinearModel, *, inputs: dict[str, float] | None = None,
            outputs: dict[str, float] | None = None,
            states: dict[str, float] | None = None) -> LinearModel:
    """The same linear model expressed in other units or state coordinates.

    Parameters
    ----------
    lin : LinearModel
    inputs : dict, optional
        ``{name: k}``: the new input u' with ``u = k u'`` (one new unit is k old
        units; degrees instead of radians: ``k = pi/180``; an actuator gain k).
        Column i of B and D is multiplied by k.
    outputs : dict, optional
        ``{name: g}``: the new output ``y' = g y`` (degrees instead of radians:
        ``g = 180/pi``; rad/s instead of pu speed: ``g = omega0``). Row j of C
        and D is multiplied by g.
    states : dict, optional
        ``{name: t}``: the new state ``x' = t x``; with ``T = diag(t)``:
        ``A' = T A T^-1``, ``B' = T B``, ``C' = C T^-1`` (the eigenvalues do
        not change).

    Returns
    -------
    LinearModel
        The transformed copy (names and operating point unchanged).
    """
    for name, value in [*(inputs or {}).items(), *(outputs or {}).items(), *(states or {}).items()]:
        if not (np.isfinite(value) and value != 0):
            raise SelectionError(f"scale factor for {name!r} must be finite and non-zero, got {value}")
    A, B, C, D = lin.A.copy(), lin.B.copy(), lin.C.copy(), lin.D.copy()
    for name, k in (inputs or {}).items():
        i = lin.input_index(name)
        B[:, i] *= k
        D[:, i] *= k
    for name, g in (outputs or {}).items():
        j = lin.output_index(name)
        C[j, :] *= g
        D[j, :] *= g
    t = np.ones(len(lin.states))
    for name, value in (states or {}).items():
        if name not in lin.states:
            raise UnknownSignalError(f"unknown state {name!r}; this model has states {lin.states}")
        t[lin.states.index(name)] = value
    A = (t[:, None] * A) / t[None, :]
    B = t[:, None] * B
    C = C / t[None, :]
    return dataclasses.replace(lin, A=A, B=B, C=C, D=D)


@dataclass(frozen=True)
class ScalingRow:
    """One line of :func:`scaling_demo`: one measure of one signal in one unit choice.

    Attributes
    ----------
    case : str
        What was changed (e.g. ``"delta2 in degrees"``).
    signal : str
        The input or output whose measures are shown.
    sigma_min : float
        The paper's σ_min measure.
    geometric : float
        ctrl_geom (input) or obs_geom (output).
    residue : float
        |R| of the pair (signal, partner) of the case.
    bound : float
        |w b| / ||w|| (input) or |c v| / ||v|| (output): the upper bound of
        σ_min, which it approaches when b (c) is small.
    limit : float
        The value σ_min tends to when b (c) is scaled up without bound
        (:func:`sigma_min_limit`); σ_min never exceeds it.
    """

    case: str
    signal: str
    sigma_min: float
    geometric: float
    residue: float
    bound: float
    limit: float


def sigma_min_limit(L: np.ndarray, b: np.ndarray, side: str = "input") -> float:
    """Supremum over gains k of the paper's measure: lim σ_min([L, k b]) as k -> ∞.

    σ_min([L, k b])^2 is the smallest eigenvalue of ``L L^H + k^2 b b^H``, which
    grows with k towards the smallest non-zero singular value of ``Π L``, with
    Π the projector onto the complement of b. However large an actuator's gain,
    the paper's measure cannot exceed this number, which depends on A only
    through the directions orthogonal to b.

    Parameters
    ----------
    L : ndarray, shape (n, n)
        ``λI - A``.
    b : ndarray, shape (n,)
        Column of B (``side="input"``) or row of C (``side="output"``).
    side : {"input", "output"}
        ``"output"`` evaluates lim σ_min([L; k c]) (the projector acts on the right).

    Returns
    -------
    float
        The limit; ``inf`` would need n = 1 and is not handled (n >= 2).
    """
    n = L.shape[0]
    nb = np.linalg.norm(b)
    if nb == 0:
        return float(np.linalg.svd(L, compute_uv=False)[-1])
    u = b / nb
    if side == "input":
        Pi = np.eye(n) - np.outer(u, u.conj())
        return float(np.linalg.svd(Pi @ L, compute_uv=False)[-2])
    if side == "output":
        Pi = np.eye(n) - np.outer(u.conj(), u)
        return float(np.linalg.svd(L @ Pi, compute_uv=False)[-2])
    raise SelectionError(f"side must be 'input' or 'output', got {side!r}")


def scaling_demo(lin: LinearModel, mode: complex, modes: ModalAnalysis | None = None
                 ) -> list[ScalingRow]:
    """How unit and coordinate choices change each measure, at one mode.

    The cases: the model as built (pu, rad); δ2 in degrees; an actuator gain
    of 0.1, 10 and 1000 on M2; the δ output in degrees; the ω output in rad/s (× ω0); the
    state Efd divided by KA (an equally valid state coordinate); the state δ
    in degrees. Inputs are shown with the output ``omega`` as residue
    partner, outputs with the input ``M2``.

    Parameters
    ----------
    lin : LinearModel
        With the HVDC inputs (``M2``, ``delta2``) and outputs ``delta``, ``omega``.
    mode : complex
        The mode analysed (usually the EM mode), 1/s.
    modes : ModalAnalysis, optional

    Returns
    -------
    list of ScalingRow
    """
    deg = float(np.pi / 180.0)
    KA = lin.op.params.KA
    cases: list[tuple[str, LinearModel]] = [
        ("as built (pu, rad)", lin),
        ("delta2 in degrees", rescale(lin, inputs={"delta2": deg})),
        ("actuator gain 0.1 on M2", rescale(lin, inputs={"M2": 0.1})),
        ("actuator gain 10 on M2", rescale(lin, inputs={"M2": 10.0})),
        ("actuator gain 1000 on M2", rescale(lin, inputs={"M2": 1000.0})),
        ("delta output in degrees", rescale(lin, outputs={"delta": 1.0 / deg})),
        ("omega output in rad/s", rescale(lin, outputs={"omega": lin.op.params.omega0})),
        ("state Efd / KA", rescale(lin, states={"Efd": 1.0 / KA})),
        ("state delta in degrees", rescale(lin, states={"delta": 1.0 / deg})),
    ]
    rows: list[ScalingRow] = []
    for case, m in cases:
        mm = modal_analysis(m) if modes is None or m is not lin else modes
        k = int(np.argmin(np.abs(mm.eigenvalues - mode)))
        lam = complex(mm.eigenvalues[k])
        meas = pbh_measures(m, lam, mm)
        v, w = mm.right[:, k], mm.left[k, :]
        L = lam * np.eye(m.A.shape[0]) - m.A
        jw = meas.outputs.index("omega")
        iM = meas.inputs.index("M2")
        for name in ("M2", "delta2", "Upss", "Pw"):
            i = meas.inputs.index(name)
            rows.append(ScalingRow(case, name, float(meas.controllability[i]),
                                   float(meas.ctrl_geom[i]), float(abs(meas.residues[jw, i])),
                                   float(abs(w @ m.B[:, m.input_index(name)]) / np.linalg.norm(w)),
                                   sigma_min_limit(L, m.B[:, m.input_index(name)], "input")))
        for name in ("delta", "omega", "Pe", "Vt"):
            j = meas.outputs.index(name)
            rows.append(ScalingRow(case, name, float(meas.observability[j]),
                                   float(meas.obs_geom[j]), float(abs(meas.residues[j, iM])),
                                   float(abs(m.C[m.output_index(name)] @ v) / np.linalg.norm(v)),
                                   sigma_min_limit(L, m.C[m.output_index(name)], "output")))
    return rows
