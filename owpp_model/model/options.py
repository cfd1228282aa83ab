"""The model's structural options (:class:`ModelOptions`) and the vector control's tuning.

Which network (with or without the HVDC link), which converter frame and
control, which wind-farm model, the exciter ceiling and the inverter's current
limit: the choices that change the equations, not their parameter values
(those are :class:`owpp_model.model.params.SystemParams`). Defaults and reasons:
``docs/model.md``. :mod:`owpp_model.model.params` re-exports every name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Literal

from .param_checks import KEY_OMIT_DEFAULT, ExciterSettingError, ParameterError, check_range
from .variables import (
    HVDC_ONLY_INPUTS,
    HVDC_ONLY_OUTPUTS,
    HVDC_ONLY_STATES,
    INPUTS,
    OUTPUTS,
    STATES,
    VECTOR_INPUTS,
    VECTOR_OUTPUTS,
    VECTOR_STATES,
)

__all__ = ["ConverterFrame", "ConverterControl", "InverterTarget", "WindModel",
           "CURRENT_LIMIT_RANGE", "CURRENT_LIMIT_EXAMPLE", "EFD_CEILING_RANGE",
           "EXCITER_CEILING_EXAMPLE", "VECTOR_RANGES", "VectorControl", "ModelOptions"]


ConverterFrame = Literal["machine", "network"]
ConverterControl = Literal["open_loop", "vector"]
InverterTarget = Literal["pcc_voltage", "unity_pf"]
WindModel = Literal["constant_power", "constant_impedance"]

CURRENT_LIMIT_RANGE: tuple[float, float] = (0.1, 10.0)
"""Range of the inverter current limit ``ModelOptions.I_max``, pu."""

CURRENT_LIMIT_EXAMPLE = 1.5
"""An inverter current limit, pu: the converter rated like the wind farm (|S| = 1.5 pu,
:data:`owpp_model.model.actuators.S_WIND`) at 1 pu voltage; the heavy point needs |I2| = 1.35 pu."""

EFD_CEILING_RANGE: tuple[float, float] = (-100.0, 100.0)
"""Range of an exciter ceiling value, pu (a real ceiling is a few times the rated field
voltage: Kundur's thyristor exciter, Example 13.2, has -6.4 and 7.0 pu)."""

EXCITER_CEILING_EXAMPLE: tuple[float, float] = (-6.4, 7.0)
"""(Efd_min, Efd_max) of the thyristor exciter in Kundur, *Power System Stability and
Control*, Example 13.2 (KA = 200), pu: the values the dashboard offers when the ceiling is
switched on."""

VECTOR_RANGES: dict[str, tuple[float, float]] = {
    "f_pll": (0.1, 1e3), "zeta_pll": (0.05, 5.0), "T_i": (1e-6, 1.0),
    "f_dc": (0.01, 1e3), "zeta_dc": (0.05, 5.0), "Kp_ac": (0.0, 1e3), "Ki_ac": (0.0, 1e5),
    "chopper_on": (1.0, 2.0), "chopper_full": (1.0, 2.0), "P_chopper": (0.0, 10.0),
    "frt_on": (1.0, 2.0), "frt_full": (1.0, 2.0),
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
    modulation_limit : bool
        The converter voltage limit ``M2 <= M_max`` on the current controller's output
        (nonlinear simulation only; docs/model.md, "Fault ride-through").
    chopper_on, chopper_full : float
        DC voltage, in units of ``Vdc_ref``, where the DC chopper starts conducting and where
        it conducts fully (1.1 and 1.2: its duty rises linearly in between).
    P_chopper : float
        Power the chopper's braking resistor absorbs at ``chopper_full``, pu (1.5 =
        :data:`owpp_model.model.actuators.S_WIND`, the farm's rating; 0: no chopper).
    frt_on, frt_full : float
        DC voltage, in units of ``Vdc_ref``, where the wind farm's fault ride-through starts
        reducing its active power and where the power reaches zero (1.15 and 1.3).
    frt : bool
        Whether the wind farm reduces its power at high DC voltage.
    """

    f_pll: float = 10.0
    zeta_pll: float = 0.7
    T_i: float = 0.005
    f_dc: float = 3.0
    zeta_dc: float = 0.7
    Kp_ac: float = 1.0
    Ki_ac: float = 30.0
    modulation_limit: bool = field(default=True, metadata={KEY_OMIT_DEFAULT: True})
    chopper_on: float = field(default=1.1, metadata={KEY_OMIT_DEFAULT: True})
    chopper_full: float = field(default=1.2, metadata={KEY_OMIT_DEFAULT: True})
    P_chopper: float = field(default=1.5, metadata={KEY_OMIT_DEFAULT: True})
    frt: bool = field(default=True, metadata={KEY_OMIT_DEFAULT: True})
    frt_on: float = field(default=1.15, metadata={KEY_OMIT_DEFAULT: True})
    frt_full: float = field(default=1.3, metadata={KEY_OMIT_DEFAULT: True})

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("modulation_limit", "frt"):
                if not isinstance(value, bool):
                    raise ParameterError(f"VectorControl.{f.name} must be True or False, got "
                                         f"{value!r}")
                continue
            check_range("VectorControl", f.name, value, *VECTOR_RANGES[f.name])
        for lo, hi in (("chopper_on", "chopper_full"), ("frt_on", "frt_full")):
            if getattr(self, lo) >= getattr(self, hi):
                raise ParameterError(f"VectorControl.{lo} = {getattr(self, lo)!r} must lie below "
                                     f"{hi} = {getattr(self, hi)!r} (units of Vdc_ref)")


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
        M2 and δ2, with ``id_sup, iq_sup, Vdc_sup``)."""
        if self.vector_control:
            return tuple(s for s in self.input_vector() if s not in ("M2", "delta2"))
        return INPUTS if self.hvdc else tuple(s for s in INPUTS if s not in HVDC_ONLY_INPUTS)

    def outputs(self) -> tuple[str, ...]:
        """Output names present with these options."""
        if self.vector_control:
            return self.output_vector()
        return OUTPUTS if self.hvdc else tuple(s for s in OUTPUTS if s not in HVDC_ONLY_OUTPUTS)
