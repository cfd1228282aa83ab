"""Input-output selection at a mode: PBH measures, geometric measures, residues.

The paper's measure is the minimum singular value of the PBH matrices
``[λI - A, b_i]`` (controllability of input i) and ``[λI - A; c_j]``
(observability of output j). It is zero exactly when the mode is uncontrollable
(unobservable), but its size depends on how b_i and c_j are scaled (radians vs
per unit, a gain on the actuator) and saturates at the other singular values of
``λI - A``. The scale-aware measures beside it do not:

- ``ctrl_geom[i] = |w b_i| / (||w|| ||b_i||)``, the cosine of the angle between
  the left eigenvector w and b_i;
- ``obs_geom[j] = |c_j v| / (||c_j|| ||v||)``, the same for c_j and the right
  eigenvector v;
- residues ``R[j, i] = (c_j v)(w b_i)`` with ``w v = 1``: the gain from input i
  to output j through the mode, whose angle a lead-lag must compensate.

See ``docs/selection.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linear import LinearModel
from .modal import ModalAnalysis, modal_analysis
from .params import CONTROL_INPUTS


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
        R[j, i] = (c_j v)(w b_i), ``w v = 1`` (output unit per input unit per s).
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
        Subsets to evaluate; default: the model's control inputs (the paper's
        seven that are present) and all its outputs.

    Returns
    -------
    PBHMeasures
    """
    if not np.isfinite(mode):
        raise ValueError(f"mode must be a finite complex number, got {mode!r}")
    inputs = inputs or tuple(i for i in lin.inputs if i in CONTROL_INPUTS)
    outputs = outputs or lin.outputs
    ii = [lin.input_index(i) for i in inputs]
    jj = [lin.output_index(j) for j in outputs]
    n = lin.A.shape[0]
    L = mode * np.eye(n) - lin.A
    B = lin.B[:, ii]
    C = lin.C[jj, :]
    mi, mo = len(ii), len(jj)
    Mc = np.empty((mi, n, n + 1), complex)
    Mc[:, :, :n] = L
    Mc[:, :, n] = B.T
    Mo = np.empty((mo, n + 1, n), complex)
    Mo[:, :n, :] = L
    Mo[:, n, :] = C
    ctrl = np.linalg.svd(Mc, compute_uv=False)[:, -1]
    obs = np.linalg.svd(Mo, compute_uv=False)[:, -1]
    v, w = _mode_vectors(lin, mode, modes)
    wb = w @ B                      # (m,)
    cv = C @ v                      # (p,)
    nb = np.linalg.norm(B, axis=0)
    nc = np.linalg.norm(C, axis=1)
    nw, nv = np.linalg.norm(w), np.linalg.norm(v)
    with np.errstate(invalid="ignore", divide="ignore"):
        cg = np.where(nb > 0, np.abs(wb) / (nw * np.where(nb > 0, nb, 1.0)), 0.0)
        og = np.where(nc > 0, np.abs(cv) / (nv * np.where(nc > 0, nc, 1.0)), 0.0)
    R = np.outer(cv, wb)
    return PBHMeasures(complex(mode), tuple(inputs), tuple(outputs), ctrl, obs, cg, og, R)


@dataclass(frozen=True)
class PairRanking:
    """All input-output pairs ranked by the joint scale-free measure.

    Attributes
    ----------
    pairs : list of (input, output)
        Best first.
    joint : ndarray, shape (k,)
        ctrl_geom[i] * obs_geom[j] = |R_ij| / (||c_j|| ||v|| ||w|| ||b_i||).
    paper : ndarray, shape (k,)
        Product of the paper's σ_min measures for the same pairs.
    residue_abs, residue_deg : ndarray, shape (k,)
        |R_ij| and its angle in degrees.
    """

    pairs: list[tuple[str, str]]
    joint: np.ndarray
    paper: np.ndarray
    residue_abs: np.ndarray
    residue_deg: np.ndarray


def rank_pairs(meas: PBHMeasures) -> PairRanking:
    """Rank every (input, output) pair of ``meas`` by the joint geometric measure."""
    J = np.outer(meas.obs_geom, meas.ctrl_geom)           # (p, m)
    Ppap = np.outer(meas.observability, meas.controllability)
    jj, ii = np.unravel_index(np.argsort(-J, axis=None, kind="stable"), J.shape)
    return PairRanking(
        pairs=[(meas.inputs[i], meas.outputs[j]) for j, i in zip(jj, ii, strict=True)],
        joint=J[jj, ii], paper=Ppap[jj, ii],
        residue_abs=np.abs(meas.residues[jj, ii]),
        residue_deg=np.degrees(np.angle(meas.residues[jj, ii])),
    )
