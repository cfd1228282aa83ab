"""Parts of the network shared by both converter models: the infinite bus under a fault,
the line flow, and the offshore side (rectifier and wind farm).

Written over a math namespace ``xp`` like :mod:`owpp_model.dynamics` (no ``abs``/``atan2``/
``conj``: complex step stays exact); :mod:`owpp_model.dynamics` re-exports them.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

from .params import ModelOptions, SystemParams

__all__ = ["infinite_bus_voltage", "line_power", "offshore"]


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
    """
    a1 = 0.5 * M1 * Vdc
    X1 = p.X1
    if o.wind_model == "constant_power":
        # u = |V1|^2 solves u^2 - (2 Qw X1 + a1^2) u + X1^2 (Pw^2 + Qw^2) = 0.
        b = 2.0 * Qw * X1 + a1 * a1
        disc = b * b - 4.0 * X1 * X1 * (Pw * Pw + Qw * Qw)
        u = 0.5 * (b + xp.sqrt(disc))
        return xp.sqrt(u), Pw + 0.0 * u
    # constant impedance: V1 = Vr / (1 - j X1 Y), Y = (Pw - jQw) / V1_ref^2
    r = 1.0 - X1 * Qw / o.V1_ref**2
    i = X1 * Pw / o.V1_ref**2
    V1sq = a1 * a1 / (r * r + i * i)
    return xp.sqrt(V1sq), Pw * V1sq / o.V1_ref**2
