"""Parts of the network shared by both converter models: the infinite bus under a fault,
the line flow, and the offshore side (rectifier and wind farm).

Written over a math namespace ``xp`` like :mod:`owpp_model.model.dynamics` (no ``abs``/``atan2``/
``conj``: complex step stays exact); :mod:`owpp_model.model.dynamics` re-exports them.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

from .options import ModelOptions
from .params import SystemParams

__all__ = ["OFFSHORE_COLLAPSE", "OffshoreVoltageCollapseError", "infinite_bus_voltage",
           "line_power", "offshore", "offshore_collapsed"]

OFFSHORE_COLLAPSE = "offshore_voltage_collapse"
"""Status of a nonlinear run whose offshore power flow lost its solution (see
:func:`offshore_collapsed`)."""


class OffshoreVoltageCollapseError(ValueError):
    """The offshore grid has no voltage: the rectifier's AC voltage ``0.5 M1 Vdc`` cannot carry
    the constant-power wind farm's ``Pw + jQw`` through ``X1`` (the point is past the nose of
    the offshore P-V curve). The simulators end the run with status :data:`OFFSHORE_COLLAPSE`."""


def infinite_bus_voltage(p: SystemParams, fault: str | None) -> float:
    """|VB| in pu: 0 while a three-phase fault is on the infinite bus, else ``p.VB``."""
    return 0.0 if fault == "infinite_bus" else p.VB


def line_power(Pe: Any, Phvdc: Any) -> Any:
    """Active power over X3 from the PCC into the infinite bus, pu.

    The network is lossless, so it is what the SG and the inverter deliver to
    the PCC: ``Pe + Phvdc`` (``Phvdc = 0`` without the HVDC link).
    """
    return Pe + Phvdc


def offshore(M1: Any, Vdc: Any, Pw: Any, Qw: Any, p: SystemParams, o: ModelOptions,
             xp: ModuleType = math) -> tuple[Any, Any]:
    """Wind-farm terminal voltage and the power entering the DC link.

    The rectifier voltage ``0.5 M1 Vdc`` feeds the wind-farm bus through
    ``jX1``; the farm injects ``Pw + jQw`` (constant power) or
    ``(Pw + jQw)(|V1|/V1_ref)^2`` (constant impedance).

    Returns
    -------
    V1 : float or ndarray
        |V1|, pu (the high-voltage power-flow solution for constant power).
    Pdc_in : float or ndarray
        Active power entering the rectifier = the farm's injection (lossless), pu.

    Raises
    ------
    OffshoreVoltageCollapseError
        (floats only) For a constant-power farm when the power flow has no solution,
        ``a1^2 < 2 X1 (|S| - Qw)`` (:func:`offshore_collapsed`); arrays give NaN there.
    """
    a1 = 0.5 * M1 * Vdc
    X1 = p.X1
    if o.wind_model == "constant_power":
        b, disc = _power_flow(a1, Pw, Qw, X1)
        if xp is math and (disc < 0.0 or b < 0.0):
            raise OffshoreVoltageCollapseError(
                f"the offshore grid has no voltage: the rectifier's AC voltage 0.5 M1 Vdc = "
                f"{a1:.4g} pu cannot carry the wind farm's {Pw:.4g} {Qw:+.4g}j pu through "
                f"X1 = {X1:g} pu (it needs at least "
                f"{math.sqrt(max(2.0 * X1 * (math.hypot(Pw, Qw) - Qw), 0.0)):.4g} pu)")
        u = 0.5 * (b + xp.sqrt(disc))
        return xp.sqrt(u), Pw + 0.0 * u
    # constant impedance: V1 = Vr / (1 - j X1 Y), Y = (Pw - jQw) / V1_ref^2
    r = 1.0 - X1 * Qw / o.V1_ref**2
    i = X1 * Pw / o.V1_ref**2
    V1sq = a1 * a1 / (r * r + i * i)
    return xp.sqrt(V1sq), Pw * V1sq / o.V1_ref**2


def _power_flow(a1: Any, Pw: Any, Qw: Any, X1: float) -> tuple[Any, Any]:
    """``b`` and the discriminant of ``u^2 - b u + X1^2 |S|^2 = 0`` (``u = |V1|^2``) of the
    constant-power farm; a real, positive root exists iff ``b >= 0`` and ``disc >= 0``."""
    b = 2.0 * Qw * X1 + a1 * a1
    return b, b * b - 4.0 * X1 * X1 * (Pw * Pw + Qw * Qw)


def offshore_collapsed(M1: Any, Vdc: Any, Pw: Any, Qw: Any, p: SystemParams, o: ModelOptions,
                       xp: ModuleType = math) -> Any:
    """True where :func:`offshore` has no solution (the condition it raises on for floats).

    A constant-power farm needs ``a1^2 >= 2 X1 (|S| - Qw)`` with ``a1 = 0.5 M1 Vdc`` (the
    offshore P-V curve's nose); a constant-impedance farm always has a solution. False for
    NaN (a state that is already not finite is "diverged", not collapsed).

    Returns
    -------
    bool or ndarray of bool
    """
    if o.wind_model != "constant_power":
        return False if xp is math else xp.zeros(xp.shape(Vdc), dtype=bool)
    a1 = 0.5 * M1 * Vdc
    b, disc = _power_flow(a1, Pw, Qw, p.X1)
    if xp is math:
        return disc < 0.0 or b < 0.0
    return (disc < 0.0) | (b < 0.0)
