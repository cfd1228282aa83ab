"""The vector control's loops as the linearised model has them: each loop's eigenvalue.

A loop is tuned in isolation (:func:`owpp_model.model.vector_control.gains`: the PLL and the
DC-voltage loop by pole placement, the current loop as a lag ``T_i``, the AC-voltage PI by
its gains); inside the whole system the loops couple with each other, the network and the
generator's exciter. This module finds, for each loop, the eigenvalue of the linearised
model in whose right eigenvector the loop's own states participate most (participation
factors of :func:`owpp_model.analysis.eigen.eigen`, Pérez-Arriaga, Verghese & Schweppe 1982; Kundur
sec. 12.2.4), and its time
constant ``1 / |Re λ|``. docs/model.md ("Vector control", the loops' table) quotes them
(tests/test_vector_loops.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..model.equilibrium import solve_operating_point
from ..model.linear import LinearModel, linearize
from ..model.options import ModelOptions, VectorControl
from ..model.params import HEAVY, LIGHT, SystemParams
from .eigen import eigen

__all__ = ["LOOP_STATES", "LoopMode", "loop_modes", "loop_table"]

LOOP_STATES: dict[str, tuple[str, ...]] = {
    "active current": ("i2d",),
    "reactive current": ("i2q",),
    "PLL": ("theta_pll", "x_pll"),
    "DC voltage": ("Vdc", "x_dc"),
    "AC voltage": ("x_ac",),
}
"""Each loop of the vector control and the states that are its own."""


@dataclass(frozen=True)
class LoopMode:
    """One loop's eigenvalue in the whole linearised model.

    Attributes
    ----------
    loop : str
        A key of :data:`LOOP_STATES`.
    eigenvalue : complex
        The eigenvalue, 1/s (the one with positive imaginary part of a pair).
    participation : float
        The loop's states' share of that eigenvalue's participation (0–1).
    """

    loop: str
    eigenvalue: complex
    participation: float

    @property
    def time_constant(self) -> float:
        """``1 / |Re λ|``, s (the envelope's time constant)."""
        return 1.0 / abs(self.eigenvalue.real)

    @property
    def frequency_hz(self) -> float:
        """``|Im λ| / 2π``, Hz (0 for a real eigenvalue)."""
        return abs(self.eigenvalue.imag) / (2.0 * np.pi)

    @property
    def damping(self) -> float:
        """``−Re λ / |λ|`` (1 for a real, stable eigenvalue)."""
        return -self.eigenvalue.real / abs(self.eigenvalue)


def loop_modes(lin: LinearModel) -> dict[str, LoopMode]:
    """Each vector-control loop's eigenvalue in the linearised model ``lin``.

    Parameters
    ----------
    lin : LinearModel
        A linearisation under vector control (its states include :data:`LOOP_STATES`').

    Returns
    -------
    dict
        Loop name -> :class:`LoopMode`, in :data:`LOOP_STATES` order.

    Raises
    ------
    ValueError
        For a model without the vector control's states.
    """
    missing = {s for states in LOOP_STATES.values() for s in states} - set(lin.states)
    if missing:
        raise ValueError(f"loop_modes needs a model under vector control; {sorted(missing)} are "
                         f"not among its states {lin.states}")
    modes = eigen(np.asarray(lin.A), strict=True)
    lam, P = modes.eigenvalues, modes.participation
    out = {}
    for loop, states in LOOP_STATES.items():
        rows = [lin.states.index(s) for s in states]
        share = P[rows].sum(axis=0)
        k = int(np.argmax(np.where(lam.imag >= 0.0, share, -1.0)))
        out[loop] = LoopMode(loop, complex(lam[k]), float(share[k]))
    return out


def _designed(vc: VectorControl) -> dict[str, str]:
    """What each loop was tuned for, in words (from :class:`VectorControl`)."""
    def pair(f: float, z: float) -> str:
        wn = 2.0 * np.pi * f
        return f"{f:g} Hz, ζ = {z:g} (λ = {-z * wn:.1f} ± j{wn * np.sqrt(1.0 - z * z):.1f})"
    lag = f"lag T_i = {vc.T_i * 1e3:g} ms (λ = {-1.0 / vc.T_i:.0f})"
    return {"active current": lag, "reactive current": lag, "PLL": pair(vc.f_pll, vc.zeta_pll),
            "DC voltage": pair(vc.f_dc, vc.zeta_dc),
            "AC voltage": f"PI Kp_ac = {vc.Kp_ac:g}, Ki_ac = {vc.Ki_ac:g} 1/s"}


def _eig(m: LoopMode) -> str:
    lam = m.eigenvalue
    return f"{lam.real:.1f}" if lam.imag == 0.0 else f"{lam.real:.1f} ± j{lam.imag:.1f}"


def loop_table(params: SystemParams | None = None, vector: VectorControl | None = None
               ) -> tuple[tuple[str, ...], list[tuple[str, ...]]]:
    """(columns, rows) of strings: each loop's tuning and its eigenvalue and time constant in
    the linearised model at the Table 1 points (light and heavy) and at light without the
    generator's voltage regulator (KA = 0); the table of docs/model.md."""
    p = params or SystemParams()
    vc = vector or VectorControl()
    o = ModelOptions(converter_control="vector", vector=vc)
    runs = [(p, LIGHT), (p, HEAVY), (dataclasses.replace(p, KA=0.0), LIGHT)]
    modes = [loop_modes(linearize(solve_operating_point(pp, c, o))) for pp, c in runs]
    cols = ("loop", "tuned for", "λ light (1/s)", "τ light (s)", "ζ light", "λ heavy (1/s)",
            "τ heavy (s)", "λ light, KA = 0 (1/s)", "τ light, KA = 0 (s)")
    design = _designed(vc)
    rows = []
    for loop in LOOP_STATES:
        lt, hv, ka0 = (m[loop] for m in modes)
        rows.append((loop, design[loop], _eig(lt), f"{lt.time_constant:.4f}", f"{lt.damping:.2f}",
                     _eig(hv), f"{hv.time_constant:.4f}", _eig(ka0), f"{ka0.time_constant:.4f}"))
    return cols, rows
