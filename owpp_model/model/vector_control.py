"""The vector-controlled (PLL-synchronised, current-controlled) inverter.

``ModelOptions(converter_control="vector")`` replaces the paper's open-loop
voltage-source inverter (M2, δ2 as inputs) by the converter control of
standard practice (Yazdani & Iravani, *Voltage-Sourced Converters in Power
Systems*, 2010, ch. 8; the WECC generic REGC_A/REEC models): a synchronous-
reference-frame PLL locked to the PCC voltage, an inner current loop (a
first-order lag of time constant ``T_i``: the inverter is a controlled current
source), an outer DC-voltage PI giving the active-current reference and an
AC-voltage (or Q) PI giving the reactive-current reference; a damping
controller adds ``id_sup``/``iq_sup`` to the current references or ``Vdc_sup`` to the DC-voltage
reference; the converter voltage limit, a DC chopper and the wind farm's fault ride-through
("Fault ride-through") act in faults. docs/model.md,
section "Vector control", derives the equations.

Like :mod:`owpp_model.model.dynamics`, everything is written once over a math
namespace ``xp`` without ``abs``/``atan2``/``conj`` (complex step stays exact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from types import ModuleType
from typing import Any

from .network_parts import infinite_bus_voltage, line_power, offshore, offshore_collapsed
from .options import ModelOptions, VectorControl
from .param_checks import ParameterError
from .params import SystemParams

__all__ = [
    "at_current_limit",
    "at_modulation_limit",
    "chopper_power",
    "clamp_current",
    "clamp_modulation",
    "collapsed",
    "derivatives",
    "evaluate_model",
    "frt_factor",
    "gains",
    "limit_modulation",
    "limit_references",
    "limited_derivatives",
    "network",
    "outputs",
    "outputs_and_signals",
    "protection",
    "steady_state",
    "vector_signals",
    "VECTOR_SIGNALS",
    "VectorGains",
]


@dataclass(frozen=True)
class VectorGains:
    """The controller gains in the form the equations use (see :func:`gains`)."""

    Kp_pll: float
    Ki_pll: float
    T_i: float
    Kp_dc: float
    Ki_dc: float
    Kp_ac: float
    Ki_ac: float
    modulation_limit: bool = True
    """The converter voltage limit on the current controller's output (nonlinear runs)."""
    V_ch_on: float = math.inf
    """DC voltage where the chopper starts conducting, pu (inf: no chopper)."""
    V_ch_full: float = math.inf
    """DC voltage where it conducts fully, pu."""
    G_ch: float = 0.0
    """Conductance of the braking resistor, 1 / R_ch, pu (``P_ch = d Vdc^2 G_ch``)."""
    V_frt_on: float = math.inf
    """DC voltage where the farm's fault ride-through starts reducing Pw, pu (inf: none)."""
    V_frt_full: float = math.inf
    """DC voltage where the farm's power reaches zero, pu."""


_LAST: tuple = (None, None, None)
"""The last (params, options, gains) of :func:`gains`, one tuple (threads read and replace it
whole): an identity check is cheaper than hashing two dataclasses in the inner loop."""


def gains(p: SystemParams, o: ModelOptions) -> VectorGains:
    """PI gains from the bandwidths of :class:`VectorControl` (see :func:`_solve_gains`),
    remembered for the last ``(p, o)`` seen."""
    global _LAST
    last = _LAST
    if last[0] is p and last[1] is o:
        return last[2]
    g = _solve_gains(p, o)
    _LAST = (p, o, g)
    return g


@lru_cache(maxsize=64)
def _solve_gains(p: SystemParams, o: ModelOptions) -> VectorGains:
    """PI gains from the bandwidths of :class:`VectorControl` (pole placement).

    PLL: ``vq ≈ Vm (θm − θ)``, so ``s^2 + ω0 Vm Kp s + ω0 Vm Ki`` has
    ``ωn^2 = ω0 Vm_ref Ki``, ``2 ζ ωn = ω0 Vm_ref Kp``. DC link: the DC equation
    linearised in i2d, ``dΔVdc/dt = −a Δi2d`` with ``a = 1.5 Vm_ref / (Cdc Vdc_ref)``,
    gives ``s^2 + a Kp s + a Ki``, so ``Kp = 2 ζ ω / a``, ``Ki = ω^2 / a``.
    """
    vc = o.vector if o.vector is not None else VectorControl()
    if not isinstance(vc, VectorControl):
        raise ParameterError("ModelOptions.vector must be a VectorControl")
    wn = 2.0 * math.pi * vc.f_pll
    k = 1.0 / (p.omega0 * o.Vm_ref)
    wd = 2.0 * math.pi * vc.f_dc
    a = 1.5 * o.Vm_ref / (p.Cdc * p.Vdc_ref)
    ch = vc.P_chopper > 0.0
    V_full = vc.chopper_full * p.Vdc_ref
    return VectorGains(Kp_pll=2.0 * vc.zeta_pll * wn * k, Ki_pll=wn * wn * k, T_i=vc.T_i,
                       Kp_dc=2.0 * vc.zeta_dc * wd / a, Ki_dc=wd * wd / a,
                       Kp_ac=vc.Kp_ac, Ki_ac=vc.Ki_ac, modulation_limit=vc.modulation_limit,
                       V_ch_on=vc.chopper_on * p.Vdc_ref if ch else math.inf,
                       V_ch_full=V_full if ch else math.inf,
                       G_ch=vc.P_chopper / (V_full * V_full) if ch else 0.0,
                       V_frt_on=vc.frt_on * p.Vdc_ref if vc.frt else math.inf,
                       V_frt_full=vc.frt_full * p.Vdc_ref if vc.frt else math.inf)


def _ramp(v: Any, lo: float, hi: float, xp: ModuleType) -> Any:
    """0 below ``lo``, 1 above ``hi``, linear in between (``lo = inf``: always 0)."""
    if lo == math.inf:
        return 0.0 * v
    return _clip((v - lo) / (hi - lo), 0.0, 1.0, xp)


def chopper_power(Vdc: Any, g: VectorGains, xp: ModuleType = math) -> Any:
    """Power the DC chopper's braking resistor absorbs, pu: ``d Vdc^2 / R_ch``.

    The duty ``d`` rises linearly from 0 at ``V_ch_on`` to 1 at ``V_ch_full`` (the average of
    a hysteresis-switched chopper over its switching period); ``R_ch`` is sized so that the
    chopper absorbs ``P_chopper`` at ``V_ch_full``.
    """
    return _ramp(Vdc, g.V_ch_on, g.V_ch_full, xp) * Vdc * Vdc * g.G_ch


def frt_factor(Vdc: Any, g: VectorGains, xp: ModuleType = math) -> Any:
    """Fraction of its power the wind farm delivers under its fault ride-through: 1 below
    ``V_frt_on``, falling linearly to 0 at ``V_frt_full`` (the farm told by the DC voltage to
    reduce its power)."""
    return 1.0 - _ramp(Vdc, g.V_frt_on, g.V_frt_full, xp)


def protection(x: tuple, u: tuple, p: SystemParams, o: ModelOptions, xp: ModuleType = math
               ) -> tuple[Any, Any]:
    """``(P_chopper, P_frt)`` at state ``x``: the chopper's power and the wind farm's power
    after its fault ride-through, pu (the recorded signals ``chopper`` and ``P_frt``)."""
    g = gains(p, o)
    return chopper_power(x[4], g, xp) + 0.0 * x[0], u[4] * frt_factor(x[4], g, xp) + 0.0 * x[0]


def collapsed(x: tuple, u: tuple, p: SystemParams, o: ModelOptions, xp: ModuleType = math) -> Any:
    """True where the offshore power flow has no solution at state ``x`` (the condition
    :func:`owpp_model.model.network_parts.offshore` raises on, with the farm's power after its fault
    ride-through)."""
    Pw = u[4] * frt_factor(x[4], gains(p, o), xp)
    return offshore_collapsed(u[0], x[4], Pw, u[5], p, o, xp)


def network(delta: Any, Eq: Any, Vdc: Any, theta: Any, i2d: Any, i2q: Any, M1: Any, Pw: Any,
            Qw: Any, p: SystemParams, o: ModelOptions, fault: str | None = None,
            xp: ModuleType = math) -> dict[str, Any]:
    """Network solution with the inverter as a current source at the PCC.

    The inverter injects ``I2 = (i2d − j i2q) e^{jθ}`` (network frame) into the
    PCC. Seen from the generator, the PCC is then the Thevenin source
    ``VB + j X3 I2`` behind ``X3`` (the current flows through X3 into the
    infinite bus); the generator side is the same as in
    :func:`owpp_model.model.dynamics.network`. The converter voltage behind X2,
    ``V2 = Vm + j X2 I2``, follows from the current.

    Parameters
    ----------
    delta, Eq, Vdc : float or ndarray
        Rotor angle (rad), E'q (pu), DC voltage (pu).
    theta, i2d, i2q : float or ndarray
        PLL angle (rad, network frame) and the inverter current in the PLL frame (pu).
    M1, Pw, Qw, p, o, fault, xp
        As in :func:`owpp_model.model.dynamics.network`.

    Returns
    -------
    dict
        The keys of :func:`owpp_model.model.dynamics.network` and ``vd, vq`` (PCC voltage in
        the PLL frame), ``I2`` (|I2|), ``M2`` (the modulation index the current needs),
        ``P_ch`` (the DC chopper's power) and ``P_frt`` (the farm's power after its fault
        ride-through), pu.
    """
    sin, cos, sqrt = xp.sin, xp.cos, xp.sqrt
    phi = delta - theta
    c, s = cos(phi), sin(phi)
    # I2 in the rotor d-q frame: (i2d - j i2q) j e^{-j phi}
    I2d = i2q * c + i2d * s
    I2q = i2d * c - i2q * s
    VB = infinite_bus_voltage(p, fault)
    if fault == "pcc":
        Xp = 0.0
        Vthd = Vthq = 0.0 * delta
    else:
        Xp = p.X3
        Vthd = VB * sin(delta) - p.X3 * I2q
        Vthq = VB * cos(delta) + p.X3 * I2d
    Xe = p.Xt + Xp
    Iq = Vthd / (p.Xq + Xe)
    Id = (Eq - Vthq) / (p.Xd_prime + Xe)
    Vtd = p.Xq * Iq
    Vtq = Eq - p.Xd_prime * Id
    Vmd = Vtd + p.Xt * Iq
    Vmq = Vtq - p.Xt * Id
    # PCC voltage in the PLL frame: Vm_dq (-j) e^{j phi}
    vd = Vmq * c + Vmd * s
    vq = Vmq * s - Vmd * c
    Phvdc = vd * i2d - vq * i2q
    Qhvdc = vd * i2q + vq * i2d
    # converter voltage in the PLL frame: v + j X2 (i2d - j i2q)
    v2d = vd + p.X2 * i2q
    v2q = vq + p.X2 * i2d
    g = gains(p, o)
    P_frt = Pw * frt_factor(Vdc, g, xp)
    V1, Pdc_in = offshore(M1, Vdc, P_frt, Qw, p, o, xp)
    Pe = Vtd * Id + Vtq * Iq
    return {
        "Id": Id, "Iq": Iq, "Vtd": Vtd, "Vtq": Vtq, "Vmd": Vmd, "Vmq": Vmq, "I2d": I2d, "I2q": I2q,
        "Pe": Pe, "Qe": Vtq * Id - Vtd * Iq,
        "Vt": sqrt(Vtd * Vtd + Vtq * Vtq), "Vm": sqrt(Vmd * Vmd + Vmq * Vmq),
        "vd": vd, "vq": vq, "Phvdc": Phvdc, "Qhvdc": Qhvdc, "V1": V1, "Pdc_in": Pdc_in,
        "I2": sqrt(i2d * i2d + i2q * i2q), "M2": 2.0 * sqrt(v2d * v2d + v2q * v2q) / Vdc,
        "Pline": line_power(Pe, Phvdc), "P_ch": chopper_power(Vdc, g, xp), "P_frt": P_frt,
    }


def _references(x: tuple, u: tuple, n: dict[str, Any], p: SystemParams, o: ModelOptions,
                g: VectorGains) -> tuple:
    """The unlimited current references ``(id_ref, iq_ref)`` and the outer loops' errors
    ``(e_dc, e_ac)``, pu."""
    e_dc = x[4] - (p.Vdc_ref + u[12])
    e_ac = (o.Vm_ref - n["Vm"]) if o.inverter_target == "pcc_voltage" else -n["Qhvdc"]
    return g.Kp_dc * e_dc + x[9] + u[10], g.Kp_ac * e_ac + x[10] + u[11], e_dc, e_ac


def _rates(x: tuple, u: tuple, n: dict[str, Any], p: SystemParams, o: ModelOptions,
           limit: float | None = None, xp: ModuleType = math, modulation: bool = False) -> tuple:
    """dx/dt of the eleven states given the network solution ``n``; ``limit``: the current
    limit I_max (pu) applied to the references (real values only, see
    :func:`limit_references`); ``modulation``: the converter voltage limit applied after it
    (:func:`limit_modulation`)."""
    delta, omega, Eq, Efd, Vdc, _th, x_pll, i2d, i2q, _x_dc, _x_ac = x
    Upss, Pm, Vref, Efd_ref = u[6], u[7], u[8], u[9]
    g = gains(p, o)
    ddelta = p.omega0 * omega
    domega = (Pm - n["Pe"] - p.D * omega) / p.M
    dEq = (Efd - Eq - (p.Xd - p.Xd_prime) * n["Id"]) / p.Td0_prime
    dEfd = (Efd_ref + p.KA * (Vref - n["Vt"] + Upss) - Efd) / p.TA
    dVdc = 1.5 * (n["Pdc_in"] - n["Phvdc"] - n["P_ch"]) / (p.Cdc * Vdc)
    vq = n["vq"]
    dth = p.omega0 * (g.Kp_pll * vq + x_pll)
    dx_pll = g.Ki_pll * vq
    id_ref, iq_ref, e_dc, e_ac = _references(x, u, n, p, o, g)
    dx_dc, dx_ac = g.Ki_dc * e_dc, g.Ki_ac * e_ac
    if limit is not None or modulation:
        id_lim, iq_lim = id_ref, iq_ref
        if limit is not None:
            id_lim, iq_lim, _ = limit_references(id_lim, iq_lim, limit, xp)
        if modulation:
            id_lim, iq_lim, _ = limit_modulation(id_lim, iq_lim, n["vd"], n["vq"], Vdc, p, xp)
        # non-windup: an integrator whose reference is clipped stops pushing it further out
        dx_dc = _unless_wound(dx_dc, id_ref, id_lim, e_dc, xp)
        dx_ac = _unless_wound(dx_ac, iq_ref, iq_lim, e_ac, xp)
        id_ref, iq_ref = id_lim, iq_lim
    di2d = (id_ref - i2d) / g.T_i
    di2q = (iq_ref - i2q) / g.T_i
    return ddelta, domega, dEq, dEfd, dVdc, dth, dx_pll, di2d, di2q, dx_dc, dx_ac


def _unless_wound(rate: Any, ref: Any, lim: Any, err: Any, xp: ModuleType) -> Any:
    """An integrator's ``rate``, zero where its reference ``ref`` was clipped to ``lim`` and its
    error ``err`` would push it further out (conditional integration)."""
    if xp is math:
        wound = (ref > lim and err > 0.0) or (ref < lim and err < 0.0)
        return 0.0 if wound else rate
    wound = ((ref > lim) & (err > 0.0)) | ((ref < lim) & (err < 0.0))
    return xp.where(wound, 0.0, rate)


def _clip(v: Any, lo: Any, hi: Any, xp: ModuleType) -> Any:
    """``v`` clipped to ``[lo, hi]`` (the same bits for floats and arrays)."""
    if xp is math:
        return min(max(v, lo), hi)
    return xp.minimum(xp.maximum(v, lo), hi)


def limit_references(id_ref: Any, iq_ref: Any, I_max: float, xp: ModuleType = math
                     ) -> tuple[Any, Any, Any]:
    """Current references inside the circle ``|i| <= I_max`` with reactive-current priority.

    The reactive reference is clipped to ``±I_max`` first, the active one to what is left,
    ``±sqrt(I_max^2 − iq^2)`` (the Q-priority mode of the WECC REEC_A model, as grid codes ask
    for reactive current during a fault).

    Parameters
    ----------
    id_ref, iq_ref : float or ndarray
        Unlimited references, pu (real).
    I_max : float
        The limit, pu.
    xp : module
        ``math`` for floats, ``numpy`` for arrays (the same bits).

    Returns
    -------
    (id, iq, clipped)
        The limited references (pu) and whether either was clipped (bool or bool array).
    """
    iq = _clip(iq_ref, -I_max, I_max, xp)
    room = xp.sqrt(_clip(I_max * I_max - iq * iq, 0.0, math.inf, xp))
    i_d = _clip(id_ref, -room, room, xp)
    if xp is math:
        return i_d, iq, (i_d != id_ref or iq != iq_ref)
    return i_d, iq, (i_d != id_ref) | (iq != iq_ref)


def limit_modulation(id_ref: Any, iq_ref: Any, vd: Any, vq: Any, Vdc: Any, p: SystemParams,
                     xp: ModuleType = math) -> tuple[Any, Any, Any]:
    """Current references the converter's voltage can drive: ``M2 <= M_max``.

    The converter voltage a current needs is ``v2 = v + j X2 (id − j iq)`` (PLL frame), so
    ``|v2| <= V2_max = 0.5 M_max Vdc`` is the disc of radius ``R = V2_max / X2`` centred on
    ``(id, iq) = (−vq / X2, −vd / X2)`` in the current plane. A reference outside it is moved
    radially onto its edge: the converter voltage it needs is scaled onto ``|v2| = V2_max``
    with its angle kept (the current controller's output saturating as a vector, the usual
    circular limiter).

    Parameters
    ----------
    id_ref, iq_ref : float or ndarray
        References, pu (after the current limit, if any).
    vd, vq : float or ndarray
        PCC voltage in the PLL frame, pu.
    Vdc : float or ndarray
        DC voltage, pu.
    p : SystemParams
        ``X2`` and ``M_max``.
    xp : module
        ``math`` or ``numpy`` (real values; the same bits).

    Returns
    -------
    (id, iq, clipped)
        The limited references (pu) and whether they were moved (bool or bool array).
    """
    R = 0.5 * p.M_max * Vdc / p.X2
    cd, cq = -vq / p.X2, -vd / p.X2
    dd, dq = id_ref - cd, iq_ref - cq
    r2 = dd * dd + dq * dq
    if xp is math:
        if not r2 > R * R:
            return id_ref, iq_ref, False
        s = R / math.sqrt(r2)
        return cd + dd * s, cq + dq * s, True
    over = r2 > R * R
    s = R / xp.sqrt(xp.where(over, r2, 1.0))
    return xp.where(over, cd + dd * s, id_ref), xp.where(over, cq + dq * s, iq_ref), over


def limited_derivatives(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
                        fault: str | None = None, xp: ModuleType = math) -> tuple:
    """:func:`derivatives` with the current limit ``o.I_max`` and the converter voltage limit
    (real values only: the nonlinear simulations' right-hand side under vector control)."""
    return _rates(x, u, _net(x, u, p, o, fault, xp), p, o, o.I_max, xp,
                  gains(p, o).modulation_limit)


def at_current_limit(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
                     fault: str | None = None, xp: ModuleType = math) -> Any:
    """1.0 while the current limit clips a reference at state ``x``, else 0.0 (float or array)."""
    n = _net(x, u, p, o, fault, xp)
    id_ref, iq_ref, _, _ = _references(x, u, n, p, o, gains(p, o))
    hit = limit_references(id_ref, iq_ref, o.I_max, xp)[2]
    return (1.0 if hit else 0.0) if xp is math else hit.astype(float)


def vector_signals(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
                   fault: str | None = None, xp: ModuleType = math) -> tuple:
    """The signals a nonlinear run records under vector control, in
    :data:`VECTOR_SIGNALS` order, from one network solve: ``M2`` (the modulation index the
    converter voltage has), ``M2_limit`` (1.0 while the voltage limit moves a current
    reference, see :func:`at_modulation_limit`), ``chopper`` (the chopper's power, pu) and
    ``P_frt`` (the wind farm's power after its fault ride-through, pu)."""
    return _signals(x, u, _net(x, u, p, o, fault, xp), p, o, xp)


def outputs_and_signals(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
                        fault: str | None = None, xp: ModuleType = math
                        ) -> tuple[dict[str, Any], tuple]:
    """:func:`outputs` and :func:`vector_signals` from one network solve (a sample's record)."""
    n = _net(x, u, p, o, fault, xp)
    return _outputs(x, n), _signals(x, u, n, p, o, xp)


def _signals(x: tuple, u: tuple, n: dict[str, Any], p: SystemParams, o: ModelOptions,
             xp: ModuleType) -> tuple:
    g = gains(p, o)
    z = 0.0 * x[0]
    hit = z
    if g.modulation_limit:
        id_ref, iq_ref, _, _ = _references(x, u, n, p, o, g)
        if o.I_max is not None:
            id_ref, iq_ref, _ = limit_references(id_ref, iq_ref, o.I_max, xp)
        clip = limit_modulation(id_ref, iq_ref, n["vd"], n["vq"], x[4], p, xp)[2]
        hit = (1.0 if clip else 0.0) if xp is math else clip.astype(float)
    return n["M2"] + z, hit, n["P_ch"] + z, n["P_frt"] + z


VECTOR_SIGNALS: tuple[str, ...] = ("M2", "M2_limit", "chopper", "P_frt")
"""Signals recorded under vector control after the others (:func:`vector_signals`)."""


def at_modulation_limit(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
                        fault: str | None = None, xp: ModuleType = math) -> Any:
    """1.0 while the converter voltage limit moves a current reference at state ``x`` (after
    the current limit, if any), else 0.0 (float or array; 0 with the limit switched off)."""
    g = gains(p, o)
    if not g.modulation_limit:
        return 0.0 if xp is math else xp.zeros(xp.shape(x[0]))
    n = _net(x, u, p, o, fault, xp)
    id_ref, iq_ref, _, _ = _references(x, u, n, p, o, g)
    if o.I_max is not None:
        id_ref, iq_ref, _ = limit_references(id_ref, iq_ref, o.I_max, xp)
    hit = limit_modulation(id_ref, iq_ref, n["vd"], n["vq"], x[4], p, xp)[2]
    return (1.0 if hit else 0.0) if xp is math else hit.astype(float)


def clamp_current(x: tuple, I_max: float, xp: ModuleType = math) -> tuple:
    """The state with the inverter current ``(i2d, i2q)`` scaled back onto ``|i| <= I_max``
    (after an integration step: the lag of a limited reference stays inside the circle
    exactly, an RK4 step to round-off)."""
    m = xp.sqrt(x[7] * x[7] + x[8] * x[8])
    v = list(x)
    if xp is math:
        if m <= I_max:
            return x
        v[7], v[8] = x[7] * I_max / m, x[8] * I_max / m
        return tuple(v)
    over = m > I_max
    v[7] = xp.where(over, x[7] * I_max / m, x[7])
    v[8] = xp.where(over, x[8] * I_max / m, x[8])
    return tuple(v)


def _converter_voltage(x: tuple, u: tuple, p: SystemParams, o: ModelOptions, fault: str | None,
                       xp: ModuleType) -> tuple[Any, Any]:
    """``(v2d, v2q)``, the converter voltage the current ``(x[7], x[8])`` needs (PLL frame)."""
    n = _net(x, u, p, o, fault, xp)
    return n["vd"] + p.X2 * x[8], n["vq"] + p.X2 * x[7]


def clamp_modulation(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
                     fault: str | None = None, xp: ModuleType = math) -> tuple:
    """The state with the inverter current moved onto ``M2 <= M_max`` (``|v2| <= 0.5 M_max
    Vdc``) where it needs more converter voltage (after an integration step or an event).

    With δ, E'q and θ held, the network is affine in the current: ``v2 = a + B i``
    (2 x 2 ``B``, found exactly from two unit perturbations of ``i``). The current is scaled
    towards ``i_c = −B⁻¹ a`` (where ``v2 = 0``) by ``s = V2_max / |v2|``, which scales ``v2``
    by ``s`` with its angle kept (as :func:`limit_modulation` does to the references): the
    current the saturated converter voltage drives, the inductor's own transient
    (``X2 / (ω0 (X2 + X_sc))`` ≈ 1 ms) taken as instantaneous. Real values only; ``x``
    itself where the limit does not bind.
    """
    V2 = 0.5 * p.M_max * x[4]
    v2d, v2q = _converter_voltage(x, u, p, o, fault, xp)
    m2 = v2d * v2d + v2q * v2q
    over = m2 > V2 * V2
    if xp is math and not over:
        return x
    xd, xq = list(x), list(x)
    xd[7] = x[7] + 1.0
    xq[8] = x[8] + 1.0
    ad, aq = _converter_voltage(tuple(xd), u, p, o, fault, xp)
    bd, bq = _converter_voltage(tuple(xq), u, p, o, fault, xp)
    Bdd, Bqd, Bdq, Bqq = ad - v2d, aq - v2q, bd - v2d, bq - v2q
    det = Bdd * Bqq - Bdq * Bqd
    di_d = (Bqq * v2d - Bdq * v2q) / det           # i - i_c = B^-1 v2
    di_q = (Bdd * v2q - Bqd * v2d) / det
    v = list(x)
    if xp is math:
        k = 1.0 - V2 / math.sqrt(m2)
        v[7], v[8] = x[7] - di_d * k, x[8] - di_q * k
        return tuple(v)
    k = 1.0 - V2 / xp.sqrt(xp.where(over, m2, 1.0))
    v[7] = xp.where(over, x[7] - di_d * k, x[7])
    v[8] = xp.where(over, x[8] - di_q * k, x[8])
    return tuple(v)


def _net(x: tuple, u: tuple, p: SystemParams, o: ModelOptions, fault: str | None,
         xp: ModuleType) -> dict[str, Any]:
    return network(x[0], x[2], x[4], x[5], x[7], x[8], u[0], u[4], u[5], p, o, fault, xp)


def _outputs(x: tuple, n: dict[str, Any]) -> dict[str, Any]:
    delta, omega, Vdc = x[0], x[1], x[4]
    return {"delta": delta + 0.0 * omega, "omega": omega + 0.0 * delta, "Pe": n["Pe"],
            "Vt": n["Vt"], "Vm": n["Vm"], "V1": n["V1"], "Vdc": Vdc + 0.0 * delta,
            "Phvdc": n["Phvdc"], "Qhvdc": n["Qhvdc"], "I2": n["I2"], "vq_pll": n["vq"]}


def derivatives(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
                fault: str | None = None, xp: ModuleType = math) -> tuple:
    """dx/dt of the states ``o.state_vector()`` for inputs ``o.input_vector()`` (as
    :func:`owpp_model.model.dynamics.derivatives`)."""
    return _rates(x, u, _net(x, u, p, o, fault, xp), p, o)


def outputs(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
            fault: str | None = None, xp: ModuleType = math) -> dict[str, Any]:
    """The outputs ``o.output_vector()`` (as :func:`owpp_model.model.dynamics.outputs`)."""
    return _outputs(x, _net(x, u, p, o, fault, xp))


def evaluate_model(x: tuple, u: tuple, p: SystemParams, o: ModelOptions,
                   fault: str | None = None, xp: ModuleType = math
                   ) -> tuple[dict[str, Any], tuple, dict[str, Any]]:
    """Network, rates and outputs from one network solve (as
    :func:`owpp_model.model.dynamics.evaluate_model`)."""
    n = _net(x, u, p, o, fault, xp)
    return n, _rates(x, u, n, p, o), _outputs(x, n)


def steady_state(Vm_c: complex, I2: complex) -> dict[str, float]:
    """The vector-control states at an operating point.

    Parameters
    ----------
    Vm_c, I2 : complex
        PCC voltage and inverter current in the network frame, pu.

    Returns
    -------
    dict
        ``theta_pll`` = the PCC angle (PLL locked, ``vq = 0``), ``x_pll = 0`` (no
        frequency deviation), ``i2d, i2q`` the current in that frame and the outer
        integrators at the references' values (``x_dc = i2d``, ``x_ac = i2q``: the
        errors are zero at steady state).
    """
    th = math.atan2(Vm_c.imag, Vm_c.real)
    i = I2 * complex(math.cos(th), -math.sin(th))
    return {"theta_pll": th, "x_pll": 0.0, "i2d": i.real, "i2q": -i.imag,
            "x_dc": i.real, "x_ac": -i.imag}
