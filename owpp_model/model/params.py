"""System parameters and operating conditions.

:class:`SystemParams` (machine, network and converter values, their ranges
and units), :class:`OperatingConditions` and the named conditions ``HEAVY``/``LIGHT``
are defined here. Nothing else is re-exported (issue 22): the model options are in
:mod:`owpp_model.model.options`, the range check and its errors in
:mod:`owpp_model.model.param_checks`, the variable names and the named positions
(``I_DELTA ... I_VDC`` index the state vector in ``STATES`` order, ``I_M1 ... I_VREF``
the input vector in ``INPUTS`` order) in :mod:`owpp_model.model.variables`.

Everything is per unit on the system base, angles in radians and time in
seconds. The defaults are the paper's Appendix B; where the paper is silent the
choice is documented in ``docs/model.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .param_checks import ParameterError, check_range

__all__ = [
    "DC_LINK_PRESETS",
    "HEAVY",
    "LIGHT",
    "OperatingConditions",
    "PARAM_INFO",
    "PARAM_RANGES",
    "SystemParams",
]


PARAM_RANGES: dict[str, tuple[float, float]] = {
    **{x: (1e-4, 10.0) for x in ("Xd", "Xq", "Xd_prime", "Xt", "X1", "X2", "X3")},
    "Td0_prime": (1e-3, 1e12),   # a huge T'do freezes E'q: the classical model
    "TA": (1e-4, 10.0), "M": (0.1, 1e3), "D": (0.0, 1e3),
    "KA": (0.0, 1e4), "Cdc": (1e-6, 1e3), "Vdc_ref": (0.5, 5.0), "VB": (0.5, 1.5),
    "f0": (1.0, 1e3), "M_max": (0.5, 2.0),
}
"""Closed range [lo, hi] of each :class:`SystemParams` field, in its unit.

Wide enough for every machine and network a textbook or this project's studies
use (reactances 0.1 mpu–10 pu, inertia 0.1–1000 s, T'do up to 1e12 s for the
constant-flux limit, ...), narrow enough that
the network and the derivatives stay far from overflow and underflow (an
X3 of 5e-324 pu or a D of 1e200 pu gave NaN results, not an error).
"""

@dataclass(frozen=True)
class SystemParams:
    """Machine, network and converter parameters (paper Appendix B).

    Attributes
    ----------
    Xd, Xq, Xd_prime : float
        Synchronous d- and q-axis reactances and d-axis transient reactance, pu.
    Td0_prime : float
        d-axis open-circuit transient time constant T'do, s.
    M : float
        Inertia coefficient M = 2H, s.
    D : float
        Damping coefficient, pu power per pu speed deviation.
    KA, TA : float
        Static exciter gain (pu/pu) and time constant (s). ``KA = 0`` is
        manual excitation: the field voltage stays at its setpoint
        ``Efd_ref`` (docs/model.md, "Exciter").
    Xt : float
        Generator transformer reactance, pu.
    X1, X2 : float
        Coupling reactances of the rectifier (offshore) and inverter (onshore), pu.
    X3 : float
        Line reactance from the PCC to the infinite bus, pu.
    Cdc : float
        DC-link capacitance in the paper's convention
        ``Cdc Vdc dVdc/dt = 1.5 (P_in - P_out)`` (time in s), pu.
    Vdc_ref : float
        DC voltage held at the operating point, pu.
    VB : float
        Infinite-bus voltage magnitude, pu.
    f0 : float
        System frequency, Hz (the paper does not state it; 50 Hz assumed).
    M_max : float
        Largest admissible modulation index of either converter: 2/sqrt(3),
        the end of the linear PWM range with third-harmonic injection. An
        operating point needing more is infeasible.

    Raises
    ------
    ParameterError
        A field that is not a finite number in :data:`PARAM_RANGES`, or
        ``Xd_prime > Xd``.
    """

    Xd: float = 1.0
    Xq: float = 0.6
    Xd_prime: float = 0.3
    Td0_prime: float = 5.0
    M: float = 12.0
    D: float = 0.0
    KA: float = 140.0
    TA: float = 0.015
    Xt: float = 0.18
    X1: float = 0.18
    X2: float = 0.18
    X3: float = 0.6
    Cdc: float = 1.0
    Vdc_ref: float = 2.0
    VB: float = 1.0
    f0: float = 50.0
    M_max: float = 2.0 / math.sqrt(3.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            check_range("SystemParams", f.name, getattr(self, f.name), *PARAM_RANGES[f.name])
        if self.Xd_prime > self.Xd:
            raise ParameterError(
                f"SystemParams.Xd_prime ({self.Xd_prime}) must not exceed Xd ({self.Xd})")

    @property
    def omega0(self) -> float:
        """Synchronous speed ω0 = 2π f0, rad/s."""
        return 2.0 * math.pi * self.f0


PARAM_INFO: dict[str, tuple[str, str]] = {
    "Xd": ("pu", "synchronous d-axis reactance"),
    "Xq": ("pu", "synchronous q-axis reactance"),
    "Xd_prime": ("pu", "d-axis transient reactance X'd"),
    "Td0_prime": ("s", "d-axis open-circuit transient time constant T'd0"),
    "M": ("s", "inertia coefficient M = 2H"),
    "D": ("pu/pu", "mechanical damping: pu power per pu speed deviation"),
    "KA": ("pu/pu", "static exciter gain (0 = manual excitation: Efd held constant)"),
    "TA": ("s", "exciter time constant"),
    "Xt": ("pu", "generator transformer reactance"),
    "X1": ("pu", "rectifier (offshore) coupling reactance"),
    "X2": ("pu", "inverter (onshore) coupling reactance"),
    "X3": ("pu", "line reactance from the PCC to the infinite bus"),
    "Cdc": ("s", "DC-link capacitance, Cdc Vdc dVdc/dt = 1.5 (P_in − P_out) in pu, time in s"),
    "Vdc_ref": ("pu", "DC voltage held at the operating point"),
    "VB": ("pu", "infinite-bus voltage magnitude"),
    "f0": ("Hz", "system frequency (the paper does not state it; 50 Hz assumed)"),
    "M_max": ("–", "largest modulation index of either converter, 2/√3 (linear PWM with third "
                   "harmonic)"),
}
"""Unit and meaning of every :class:`SystemParams` field (the class docstring's, in one table
for views and reports); ``"–"`` marks a dimensionless ratio."""


@dataclass(frozen=True)
class OperatingConditions:
    """What the user sets: the operating conditions to solve for.

    Attributes
    ----------
    P : float
        SG active power delivered at its terminal, pu.
    Vt : float
        SG terminal voltage magnitude, pu.
    Pw, Qw : float
        Wind-farm active and reactive power injected at its terminal, pu
        (Table 1: light 0.9 + j0.1, heavy 1.2 + j0.4).
    """

    P: float = 0.4
    Vt: float = 1.0
    Pw: float = 0.9
    Qw: float = 0.1


LIGHT = OperatingConditions(P=0.4, Vt=1.0, Pw=0.9, Qw=0.1)
"""Table 1 light condition u1. The paper does not give the SG loading; P = 0.4 pu
is our choice (docs/model.md: with Vm held at 1 pu the inverter's modulation
index limits P + Pw to about 1.4 pu)."""
HEAVY = OperatingConditions(P=0.1, Vt=1.0, Pw=1.2, Qw=0.4)
"""Table 1 heavy condition u2 with SG loading P = 0.1 pu (our choice, see LIGHT)."""


DC_LINK_PRESETS: dict[str, float] = {
    "paper": 1.0,
    "base admittance": 1.0 / (2.0 * math.pi * 50.0),
}
"""Two readings of the paper's "Cdc = 1 pu" (docs/model.md, section 3), the value of
:attr:`SystemParams.Cdc` in s (the DC equation has time in seconds):

- ``"paper"``: 1 pu with time in seconds, the project's default (stored energy
  ½ (Cdc/1.5) Vdc² = 1.33 s of rated power: a very slow link);
- ``"base admittance"``: 1 pu of the base admittance at f0 = 50 Hz,
  Cdc = 1/ω0 = 3.18 ms (stored energy ½ Cdc Vdc² = 6.4 ms of rated power, the
  order of a real VSC-HVDC link). For another f0 use ``1 / params.omega0``.
"""
