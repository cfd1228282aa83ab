"""Parameters, model options, operating conditions and the variable names.

Named positions: ``I_DELTA, I_OMEGA, I_EQ, I_EFD, I_VDC`` index the state
vector in :data:`STATES` order, ``I_M1, ..., I_VREF`` the input vector in
:data:`INPUTS` order (plain ints, so they cost nothing in the simulator's
inner loop); use them instead of bare numbers such as ``x[1]``.

Everything is per unit on the system base, angles in radians and time in
seconds. The defaults are the paper's Appendix B; where the paper is silent the
choice is documented in ``docs/model.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Literal

from .variables import (
    CANDIDATE_INPUTS,
    CONTROL_INPUTS,
    HVDC_ONLY_INPUTS,
    HVDC_ONLY_OUTPUTS,
    HVDC_ONLY_STATES,
    I_DELTA,
    I_DELTA1,
    I_DELTA2,
    I_EFD,
    I_EFD_REF,
    I_EQ,
    I_M1,
    I_M2,
    I_OMEGA,
    I_PM,
    I_PW,
    I_QW,
    I_UPSS,
    I_VDC,
    I_VREF,
    INPUTS,
    OUTPUTS,
    STATES,
    VECTOR_INPUTS,
    VECTOR_OUTPUTS,
    VECTOR_STATES,
)

__all__ = [
    "CONTROL_INPUTS", "DC_LINK_PRESETS", "EFD_CEILING_RANGE", "EXCITER_CEILING_EXAMPLE",
    "KEY_OMIT_DEFAULT", "HEAVY", "HVDC_ONLY_INPUTS", "HVDC_ONLY_OUTPUTS", "HVDC_ONLY_STATES",
    "I_DELTA", "I_DELTA1", "I_DELTA2", "I_EFD", "I_EFD_REF", "I_EQ", "I_M1", "I_M2", "I_OMEGA",
    "I_PM", "I_PW", "I_QW", "I_UPSS", "I_VDC", "I_VREF", "INPUTS", "LIGHT", "OUTPUTS", "STATES",
    "CANDIDATE_INPUTS", "CURRENT_LIMIT_EXAMPLE", "CURRENT_LIMIT_RANGE", "ConverterControl",
    "ConverterFrame", "ExciterSettingError",
    "VECTOR_INPUTS", "VECTOR_OUTPUTS", "VECTOR_RANGES", "VECTOR_STATES", "VectorControl",
    "InverterTarget", "ModelOptions",
    "OperatingConditions",
    "PARAM_INFO", "SystemParams",
    "WindModel", "ParameterError", "PARAM_RANGES", "check_range",
]


ConverterFrame = Literal["machine", "network"]
ConverterControl = Literal["open_loop", "vector"]
InverterTarget = Literal["pcc_voltage", "unity_pf"]
WindModel = Literal["constant_power", "constant_impedance"]


KEY_OMIT_DEFAULT = "owpp_key_omit_default"
"""Dataclass field metadata flag: the field was added after weights were shipped and, at its
default value, changes nothing the weights depend on, so cache keys leave it out
(:func:`owpp_model.controllers.pretrain.weights.canonical`)."""

CURRENT_LIMIT_RANGE: tuple[float, float] = (0.1, 10.0)
"""Range of the inverter current limit ``ModelOptions.I_max``, pu."""

CURRENT_LIMIT_EXAMPLE = 1.5
"""An inverter current limit, pu: the converter rated like the wind farm (|S| = 1.5 pu,
:data:`owpp_model.actuators.S_WIND`) at 1 pu voltage; the heavy point needs |I2| = 1.35 pu."""

EFD_CEILING_RANGE: tuple[float, float] = (-100.0, 100.0)
"""Range of an exciter ceiling value, pu (a real ceiling is a few times the rated field
voltage: Kundur's thyristor exciter, Example 13.2, has -6.4 and 7.0 pu)."""

EXCITER_CEILING_EXAMPLE: tuple[float, float] = (-6.4, 7.0)
"""(Efd_min, Efd_max) of the thyristor exciter in Kundur, *Power System Stability and
Control*, Example 13.2 (KA = 200), pu: the values the dashboard offers when the ceiling is
switched on."""


class ParameterError(ValueError):
    """A parameter or operating condition that is not a finite number in its physical range."""


class ExciterSettingError(ParameterError):
    """An exciter setting (gain KA, time constant TA, ceiling Efd_min/Efd_max) a static exciter
    cannot have; the message names the setting and its limit."""


EXCITER_MEANING: dict[str, str] = {
    "KA": "the exciter gain KA, pu/pu, 0 for manual excitation (the field voltage held at its "
          "operating value)",
    "TA": "the exciter time constant TA, s",
}
"""What the exciter fields are, for the sentence of an :class:`ExciterSettingError`."""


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

def check_range(owner: str, name: str, value: object, lo: float, hi: float) -> None:
    """Raise :class:`ParameterError` unless ``value`` is a finite real in [lo, hi]."""
    ok_type = isinstance(value, (int, float)) and not isinstance(value, bool)
    err = ExciterSettingError if name in EXCITER_MEANING else ParameterError
    if not ok_type or not math.isfinite(value):  # type: ignore[arg-type]
        raise err(f"{owner}.{name} must be a finite number, got {value!r}")
    if not lo <= value <= hi:  # type: ignore[operator]
        what = f": {EXCITER_MEANING[name]}" if name in EXCITER_MEANING else ""
        raise err(f"{owner}.{name} = {value!r} is outside its physical range "
                  f"[{lo:g}, {hi:g}]{what}")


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


VECTOR_RANGES: dict[str, tuple[float, float]] = {
    "f_pll": (0.1, 1e3), "zeta_pll": (0.05, 5.0), "T_i": (1e-6, 1.0),
    "f_dc": (0.01, 1e3), "zeta_dc": (0.05, 5.0), "Kp_ac": (0.0, 1e3), "Ki_ac": (0.0, 1e5),
}
"""Closed range of each :class:`VectorControl` field, in its unit."""


@dataclass(frozen=True)
class VectorControl:
    """Tuning of the vector-controlled inverter (defaults: docs/model.md, "Vector control").

    Attributes
    ----------
    f_pll, zeta_pll : float
        Natural frequency (Hz) and damping ratio of the linearised PLL,
        ``s^2 + 2 ζ ωn s + ωn^2`` with ``ωn = 2π f_pll`` (10 Hz, 0.7: a PLL
        well below the current loop, for a strong grid).
    T_i : float
        Time constant of the closed inner current loop, s (5 ms: Yazdani &
        Iravani tune the current PI for a first-order response of 0.5–5 ms).
    f_dc, zeta_dc : float
        Natural frequency (Hz) and damping ratio of the closed DC-voltage loop;
        its PI gains follow from ``Cdc`` (3 Hz, 0.7: a decade below the current loop).
    Kp_ac, Ki_ac : float
        Proportional (pu current / pu voltage) and integral (1/s) gains of the
        AC-voltage controller (of the reactive-power controller with the
        ``unity_pf`` target, pu current / pu power).
    """

    f_pll: float = 10.0
    zeta_pll: float = 0.7
    T_i: float = 0.005
    f_dc: float = 3.0
    zeta_dc: float = 0.7
    Kp_ac: float = 1.0
    Ki_ac: float = 30.0

    def __post_init__(self) -> None:
        for f in fields(self):
            check_range("VectorControl", f.name, getattr(self, f.name), *VECTOR_RANGES[f.name])


@dataclass(frozen=True)
class ModelOptions:
    """Structural choices of the model.

    Attributes
    ----------
    hvdc : bool
        ``True``: the VSC-HVDC link and the wind farm are connected at the PCC.
        ``False``: the classical single-machine infinite-bus system
        (Heffron-Phillips), states without ``Vdc`` and only ``Upss, Pm, Vref``.
    converter_frame : {"machine", "network"}
        Reference of the converter angles δ1, δ2: the rotor d-q frame (the
        paper) or the network (infinite-bus) frame, as a PLL would give.
    inverter_target : {"pcc_voltage", "unity_pf"}
        Steady-state target fixing M2 at the operating point: hold |Vm| at
        ``Vm_ref`` or deliver no reactive power to the PCC.
    wind_model : {"constant_power", "constant_impedance"}
        Wind farm as a constant power injection (the paper) or as a
        voltage-dependent injection ``S = (Pw + jQw) (|V1| / V1_ref)^2``.
    Vm_ref, V1_ref : float
        PCC and wind-farm terminal voltage targets at the operating point, pu.
    converter_control : {"open_loop", "vector"}
        ``"open_loop"`` (default): the paper's voltage-source inverter whose
        modulation index M2 and angle δ2 are inputs (in the frame
        ``converter_frame``). ``"vector"``: a PLL-synchronised, current-controlled
        inverter with DC-voltage and AC-voltage (or, with ``inverter_target =
        "unity_pf"``, reactive-power) control; it adds :data:`VECTOR_STATES`,
        :data:`VECTOR_INPUTS` and :data:`VECTOR_OUTPUTS`, M2 and δ2 are no
        longer inputs and ``converter_frame`` does not apply (docs/model.md,
        "Vector control").
    vector : VectorControl or None
        Tuning of the vector control (:class:`VectorControl`);
        ``None``: its defaults. Only used with ``converter_control="vector"``.
    I_max : float or None
        The inverter's current limit |I2| <= I_max, pu (vector control only; ``None``,
        default: no limit). Applied by the nonlinear simulation to the current references
        with reactive-current priority (docs/model.md, "Current limit"); the linear model
        is the unlimited one. :data:`CURRENT_LIMIT_EXAMPLE` is the dashboard's value.
    Efd_min, Efd_max : float or None
        Exciter ceiling: the field voltage's lower and upper limit, pu, a
        non-windup limit on the exciter's lag (IEEE Std 421.5-2016, Annex E),
        applied by the nonlinear simulation only (the linear model is the
        unlimited one). ``None`` (default): no limit on that side. Kundur's
        thyristor exciter (Example 13.2) has -6.4 and 7.0 pu
        (:data:`EXCITER_CEILING_EXAMPLE`).

    Raises
    ------
    ParameterError
        A choice that does not exist or a voltage target outside [0.5, 1.5] pu;
        :class:`ExciterSettingError` for a ceiling that is not finite, outside
        [-100, 100] pu, or with ``Efd_min >= Efd_max``.
    """

    hvdc: bool = True
    converter_frame: ConverterFrame = "machine"
    inverter_target: InverterTarget = "pcc_voltage"
    wind_model: WindModel = "constant_power"
    Vm_ref: float = 1.0
    V1_ref: float = 1.0
    Efd_min: float | None = field(default=None, metadata={KEY_OMIT_DEFAULT: True})
    Efd_max: float | None = field(default=None, metadata={KEY_OMIT_DEFAULT: True})
    converter_control: ConverterControl = field(default="open_loop",
                                                metadata={KEY_OMIT_DEFAULT: True})
    vector: VectorControl | None = field(default=None, metadata={KEY_OMIT_DEFAULT: True})
    I_max: float | None = field(default=None, metadata={KEY_OMIT_DEFAULT: True})

    def __post_init__(self) -> None:
        if self.converter_frame not in ("machine", "network"):
            raise ParameterError(
                f"converter_frame must be 'machine' or 'network', got {self.converter_frame!r}")
        if self.inverter_target not in ("pcc_voltage", "unity_pf"):
            raise ParameterError(
                f"inverter_target must be 'pcc_voltage' or 'unity_pf', got {self.inverter_target!r}")
        if self.wind_model not in ("constant_power", "constant_impedance"):
            raise ParameterError(
                f"wind_model must be 'constant_power' or 'constant_impedance', got {self.wind_model!r}")
        for name in ("Vm_ref", "V1_ref"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.5 <= value <= 1.5):
                raise ParameterError(f"ModelOptions.{name} must lie in [0.5, 1.5] pu, got {value}")
        self._check_ceiling()
        self._check_control()

    def _check_control(self) -> None:
        """Raise :class:`ParameterError` for a converter control that does not exist or cannot
        apply."""
        if self.converter_control not in ("open_loop", "vector"):
            raise ParameterError(f"converter_control must be 'open_loop' or 'vector', got "
                                 f"{self.converter_control!r}")
        if self.converter_control == "vector" and not self.hvdc:
            raise ParameterError("converter_control='vector' controls the HVDC link's inverter: "
                                 "it needs hvdc=True")
        if self.I_max is not None:
            ok = isinstance(self.I_max, (int, float)) and not isinstance(self.I_max, bool)
            lo, hi = CURRENT_LIMIT_RANGE
            if not ok or not math.isfinite(self.I_max) or not lo <= self.I_max <= hi:
                raise ParameterError(f"the inverter current limit I_max = {self.I_max!r} must be a "
                                     f"finite current in [{lo:g}, {hi:g}] pu (or none)")
            if self.converter_control != "vector":
                raise ParameterError("the inverter current limit I_max needs "
                                     "converter_control='vector': the paper's open-loop converter "
                                     "does not control its current")
        if self.vector is not None:
            if not isinstance(self.vector, VectorControl):
                raise ParameterError(f"ModelOptions.vector must be a VectorControl or None, got "
                                     f"{type(self.vector).__name__}")

    @property
    def current_limit(self) -> bool:
        """True when the inverter current is limited (``I_max`` set)."""
        return self.I_max is not None

    @property
    def vector_control(self) -> bool:
        """True for the vector-controlled inverter (``converter_control == "vector"``)."""
        return self.converter_control == "vector"

    def state_vector(self) -> tuple[str, ...]:
        """Names of the simulator's full state vector (``OperatingPoint.x0``): :data:`STATES`,
        then :data:`VECTOR_STATES` under vector control."""
        return STATES + VECTOR_STATES if self.vector_control else STATES

    def input_vector(self) -> tuple[str, ...]:
        """Names of the full input vector (``OperatingPoint.u0``): :data:`INPUTS`, then
        :data:`VECTOR_INPUTS` under vector control (M2 and δ2 stay in it, inert)."""
        return INPUTS + VECTOR_INPUTS if self.vector_control else INPUTS

    def output_vector(self) -> tuple[str, ...]:
        """Names of every output row of the full Jacobians: :data:`OUTPUTS`, then
        :data:`VECTOR_OUTPUTS` under vector control."""
        return OUTPUTS + VECTOR_OUTPUTS if self.vector_control else OUTPUTS

    def _check_ceiling(self) -> None:
        """Raise :class:`ExciterSettingError` for a ceiling an exciter cannot have."""
        lo, hi = EFD_CEILING_RANGE
        for name in ("Efd_min", "Efd_max"):
            value = getattr(self, name)
            if value is None:
                continue
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not ok or not math.isfinite(value) or not lo <= value <= hi:
                raise ExciterSettingError(
                    f"the exciter ceiling {name} = {value!r} must be a finite field voltage in "
                    f"[{lo:g}, {hi:g}] pu (or none, for no limit on that side)")
        if self.Efd_min is not None and self.Efd_max is not None and self.Efd_min >= self.Efd_max:
            raise ExciterSettingError(
                f"the exciter's lower field-voltage limit Efd_min = {self.Efd_min:g} pu must lie "
                f"below its upper limit Efd_max = {self.Efd_max:g} pu")

    @property
    def exciter_ceiling(self) -> bool:
        """True when the field voltage has a limit on either side."""
        return self.Efd_min is not None or self.Efd_max is not None

    def states(self) -> tuple[str, ...]:
        """State names present with these options."""
        if self.vector_control:
            return self.state_vector()
        return STATES if self.hvdc else tuple(s for s in STATES if s not in HVDC_ONLY_STATES)

    def inputs(self) -> tuple[str, ...]:
        """Input names present with these options (under vector control without the inert
        M2 and δ2, with ``id_sup, iq_sup``)."""
        if self.vector_control:
            return tuple(s for s in self.input_vector() if s not in ("M2", "delta2"))
        return INPUTS if self.hvdc else tuple(s for s in INPUTS if s not in HVDC_ONLY_INPUTS)

    def outputs(self) -> tuple[str, ...]:
        """Output names present with these options."""
        if self.vector_control:
            return self.output_vector()
        return OUTPUTS if self.hvdc else tuple(s for s in OUTPUTS if s not in HVDC_ONLY_OUTPUTS)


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
