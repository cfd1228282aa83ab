"""State and output equations of the SG + VSC-HVDC + OWPP system.

The equations are derived from the circuit in ``docs/model.md``. They are
written once, over a math namespace ``xp`` (``math`` for the fast scalar
simulator, ``numpy`` for batched and complex-step evaluation), with no
``abs``/``atan2``/``conj`` so that complex-step differentiation is exact.

Phasors are in the rotor d-q frame as ``d + j q``; the infinite bus is
``VB (sin δ + j cos δ)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import ModuleType
from typing import Any

from . import vector_control as _vc
from .network_parts import infinite_bus_voltage, line_power, offshore, offshore_collapsed
from .options import ModelOptions
from .params import SystemParams
from .variables import I_M1, I_M2

__all__ = [
    "collapsed",
    "derivatives",
    "evaluate_model",
    "exciter_limit",
    "FAULTS",
    "network",
    "outputs",
    "saturate_modulation",
]

FAULTS: tuple[str, ...] = ("pcc", "infinite_bus")
"""Fault locations: a bolted three-phase fault at the PCC (``Vm = 0``) or at the
infinite-bus end of the line (the line's far end at zero voltage)."""


def network(
    delta: Any, Eq: Any, Vdc: Any, M1: Any, M2: Any, d2: Any, Pw: Any, Qw: Any,
    p: SystemParams, o: ModelOptions, fault: str | None = None, xp: ModuleType = math,
) -> dict[str, Any]:
    """Solve the algebraic network for given states and inputs.

    One function on purpose, though longer than the rest: it is the
    simulator's inner loop (four calls per RK4 step), where every extra call
    level costs; the steps inside are commented.

    Parameters
    ----------
    delta, Eq, Vdc : float or ndarray
        Rotor angle δ (rad), transient EMF E'q (pu), DC voltage (pu).
    M1, M2, d2 : float or ndarray
        Rectifier and inverter modulation indices and the inverter angle (rad).
        (The rectifier angle δ1 does not enter: the offshore grid is an
        asynchronous island whose phase is set by the rectifier itself.)
    Pw, Qw : float or ndarray
        Wind-farm power at ``V1_ref`` (constant-impedance) or always
        (constant power), pu.
    p, o : SystemParams, ModelOptions
    fault : {None, "pcc", "infinite_bus"}
        Bolted three-phase fault present during this evaluation.
    xp : module
        ``math`` for Python floats, ``numpy`` for arrays (real or complex).

    Returns
    -------
    dict
        Currents and voltages in d-q components (``Id, Iq, Vtd, Vtq, Vmd, Vmq,
        I2d, I2q``), magnitudes ``Vt, Vm, V1``, powers ``Pe, Qe, Phvdc, Qhvdc,
        Pline, Pdc_in`` (pu). Shapes follow the broadcast of the inputs.
    """
    sin, cos, sqrt = xp.sin, xp.cos, xp.sqrt
    VB = infinite_bus_voltage(p, fault)
    VBd = VB * sin(delta)
    VBq = VB * cos(delta)
    if o.hvdc:
        a2 = 0.5 * M2 * Vdc
        if o.converter_frame == "machine":
            V2d = a2 * cos(d2)
            V2q = a2 * sin(d2)
        else:  # network frame: V2_dq = j e^{-jδ} a2 e^{j d2}
            V2d = -a2 * sin(d2 - delta)
            V2q = a2 * cos(d2 - delta)
        Xp = p.X2 * p.X3 / (p.X2 + p.X3)
        Vthd = Xp * (V2d / p.X2 + VBd / p.X3)
        Vthq = Xp * (V2q / p.X2 + VBq / p.X3)
    else:
        V2d = V2q = 0.0
        Xp = p.X3
        Vthd, Vthq = VBd, VBq
    if fault == "pcc":
        Xp = 0.0
        Vthd = Vthq = 0.0 * delta
    Xe = p.Xt + Xp
    # Generator: Vtd = Xq Iq, Vtq = E'q - X'd Id; network: Vt = Vth + j Xe It.
    Iq = Vthd / (p.Xq + Xe)
    Id = (Eq - Vthq) / (p.Xd_prime + Xe)
    Vtd = p.Xq * Iq
    Vtq = Eq - p.Xd_prime * Id
    Pe = Vtd * Id + Vtq * Iq
    Qe = Vtq * Id - Vtd * Iq
    # PCC: Vm = Vt - j Xt It
    Vmd = Vtd + p.Xt * Iq
    Vmq = Vtq - p.Xt * Id
    out = {
        "Id": Id, "Iq": Iq, "Vtd": Vtd, "Vtq": Vtq, "Vmd": Vmd, "Vmq": Vmq,
        "Pe": Pe, "Qe": Qe,
        "Vt": sqrt(Vtd * Vtd + Vtq * Vtq),
        "Vm": sqrt(Vmd * Vmd + Vmq * Vmq),
    }
    if o.hvdc:
        # Inverter branch: I2 = (V2 - Vm) / (j X2), flowing into the PCC.
        I2d = (V2q - Vmq) / p.X2
        I2q = -(V2d - Vmd) / p.X2
        Phvdc = V2d * I2d + V2q * I2q
        Qhvdc = Vmq * I2d - Vmd * I2q
        V1, Pdc_in = offshore(M1, Vdc, Pw, Qw, p, o, xp)
        out.update(I2d=I2d, I2q=I2q, Phvdc=Phvdc, Qhvdc=Qhvdc, V1=V1, Pdc_in=Pdc_in,
                   Pline=line_power(Pe, Phvdc))
    else:
        out["Pline"] = line_power(Pe, 0.0)
    return out


def _rates(omega: Any, Eq: Any, Efd: Any, Vdc: Any, Upss: Any, Pm: Any, Vref: Any, Efd_ref: Any,
           n: dict[str, Any], p: SystemParams, o: ModelOptions) -> tuple:
    """dx/dt of the five states given the network solution ``n`` (see :func:`derivatives`).

    The exciter is a static exciter with a field-voltage setpoint,
    ``TA dEfd/dt = Efd_ref + KA (Vref - Vt + Upss) - Efd``: with ``KA = 0``
    (manual excitation) Efd stays at ``Efd_ref``. Its ceiling, when
    ``o.Efd_min``/``o.Efd_max`` are set, is applied by the simulators
    (:func:`exciter_limit`), not here: the linear model is the unlimited one.
    """
    ddelta = p.omega0 * omega
    domega = (Pm - n["Pe"] - p.D * omega) / p.M
    dEq = (Efd - Eq - (p.Xd - p.Xd_prime) * n["Id"]) / p.Td0_prime
    dEfd = (Efd_ref + p.KA * (Vref - n["Vt"] + Upss) - Efd) / p.TA
    if o.hvdc:
        dVdc = 1.5 * (n["Pdc_in"] - n["Phvdc"]) / (p.Cdc * Vdc)
    else:
        dVdc = 0.0 * omega
    return ddelta, domega, dEq, dEfd, dVdc


def _outputs(delta: Any, omega: Any, Vdc: Any, n: dict[str, Any], o: ModelOptions) -> dict[str, Any]:
    """The outputs given the network solution ``n`` (see :func:`outputs`)."""
    y = {"delta": delta + 0.0 * omega, "omega": omega + 0.0 * delta, "Pe": n["Pe"],
         "Vt": n["Vt"], "Vm": n["Vm"]}
    if o.hvdc:
        y.update(V1=n["V1"], Vdc=Vdc + 0.0 * delta, Phvdc=n["Phvdc"], Qhvdc=n["Qhvdc"])
    return y


def derivatives(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
                fault: str | None = None, xp: ModuleType = math) -> tuple:
    """Right-hand side dx/dt of the five state equations (eleven under vector control,
    :mod:`owpp_model.model.vector_control`, which this dispatches to).

    Parameters
    ----------
    x : tuple
        ``(delta, omega, Eq_prime, Efd, Vdc)``, each a float or an ndarray.
    u : tuple
        ``(M1, delta1, M2, delta2, Pw, Qw, Upss, Pm, Vref, Efd_ref)``.
    p, o, fault, xp
        As in :func:`network`.

    Returns
    -------
    tuple
        ``(ddelta, domega, dEq_prime, dEfd, dVdc)`` in units of state per second.
        Without the HVDC link ``dVdc`` is zero.
    """
    if o.converter_control == "vector":
        return _vc.derivatives(x, u, p, o, fault, xp)
    delta, omega, Eq, Efd, Vdc = x
    M1, _d1, M2, d2, Pw, Qw, Upss, Pm, Vref, Efd_ref = u
    n = network(delta, Eq, Vdc, M1, M2, d2, Pw, Qw, p, o, fault, xp)
    return _rates(omega, Eq, Efd, Vdc, Upss, Pm, Vref, Efd_ref, n, p, o)


def outputs(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
            fault: str | None = None, xp: ModuleType = math) -> dict[str, Any]:
    """All outputs named in :data:`owpp_model.model.variables.OUTPUTS` (those present).

    Returns
    -------
    dict
        Output name -> value (float or ndarray), in the order of ``o.outputs()``.
    """
    if o.converter_control == "vector":
        return _vc.outputs(x, u, p, o, fault, xp)
    delta, omega, Eq, _Efd, Vdc = x
    M1, _d1, M2, d2, Pw, Qw, _Upss, _Pm, _Vref, _Efd_ref = u
    n = network(delta, Eq, Vdc, M1, M2, d2, Pw, Qw, p, o, fault, xp)
    return _outputs(delta, omega, Vdc, n, o)


def evaluate_model(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
                   fault: str | None = None, xp: ModuleType = math
                   ) -> tuple[dict[str, Any], tuple, dict[str, Any]]:
    """The network solution, :func:`derivatives` and :func:`outputs` from one network solve.

    Returns
    -------
    network : dict
        As :func:`network`.
    rates : tuple
        As :func:`derivatives`.
    outputs : dict
        As :func:`outputs`.
    """
    if o.converter_control == "vector":
        return _vc.evaluate_model(x, u, p, o, fault, xp)
    delta, omega, Eq, Efd, Vdc = x
    M1, _d1, M2, d2, Pw, Qw, Upss, Pm, Vref, Efd_ref = u
    n = network(delta, Eq, Vdc, M1, M2, d2, Pw, Qw, p, o, fault, xp)
    return (n, _rates(omega, Eq, Efd, Vdc, Upss, Pm, Vref, Efd_ref, n, p, o),
            _outputs(delta, omega, Vdc, n, o))


def collapsed(x: tuple, u: tuple, p: SystemParams, o: ModelOptions, xp: ModuleType = math) -> Any:
    """True where the offshore power flow has no solution at state ``x`` and inputs ``u``
    (where :func:`owpp_model.model.network_parts.offshore` raises
    :class:`~owpp_model.model.network_parts.OffshoreVoltageCollapseError` on floats); False without the
    HVDC link. The batched simulator's test for the status the single run gets from the
    exception, the same condition on the same numbers."""
    if not o.hvdc:
        return False if xp is math else xp.zeros(xp.shape(x[0]), dtype=bool)
    if o.converter_control == "vector":
        return _vc.collapsed(x, u, p, o, xp)
    return offshore_collapsed(u[0], x[4], u[4], u[5], p, o, xp)


def exciter_limit(Efd: Any, dEfd: Any, lo: float, hi: float, xp: ModuleType = math) -> Any:
    """dEfd/dt with the exciter's non-windup ceiling ``[lo, hi]`` (pu) applied.

    The IEEE Std 421.5-2016 (Annex E) non-windup limit on a lag block: at the
    upper limit a rate that would raise Efd further is zero, at the lower
    limit one that would lower it; inside, the rate is unchanged. Leaving a
    limit needs no unwinding: the rate turns as soon as the lag's input does.
    The simulators also clamp the state to ``[lo, hi]`` after every step
    (an RK4 step can overshoot by a little). ``lo = -inf`` / ``hi = inf``:
    no limit on that side.

    Parameters
    ----------
    Efd, dEfd : float or ndarray
        Field voltage (pu) and its unlimited rate (pu/s).
    lo, hi : float
        The limits, pu.
    xp : module
        ``math`` for floats, ``numpy`` for arrays (the same result bit for bit).
    """
    if xp is math:
        if (Efd >= hi and dEfd > 0.0) or (Efd <= lo and dEfd < 0.0):
            return 0.0
        return dEfd
    stop = ((Efd >= hi) & (dEfd > 0.0)) | ((Efd <= lo) & (dEfd < 0.0))
    return xp.where(stop, 0.0, dEfd)


def saturate_modulation(u: Sequence[float], M_max: float) -> list[float]:
    """Inputs (in :data:`~owpp_model.model.variables.INPUTS` order) with the modulation indices
    M1 and M2 saturated to [0, M_max], as the converters do."""
    u = list(u)
    u[I_M1] = min(max(u[I_M1], 0.0), M_max)
    u[I_M2] = min(max(u[I_M2], 0.0), M_max)
    return u

