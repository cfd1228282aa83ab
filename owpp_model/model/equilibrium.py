"""Operating point: solve the steady state from the operating conditions.

The solution is closed form in the network (infinite-bus) frame except for the
``unity_pf`` inverter target, which needs a scalar Newton iteration on |Vm|
(warm-startable). Every result is checked by evaluating the state equations:
all derivatives must vanish to 1e-10, otherwise an error is raised.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, field

import numpy as np

from .dynamics import derivatives, evaluate_model
from .options import ModelOptions
from .param_checks import ExciterSettingError
from .params import OperatingConditions, SystemParams
from .vector_control import steady_state

__all__ = ["RESIDUAL_TOL", "ExciterCeilingError", "InfeasibleOperatingPointError", "OperatingPoint",
           "check_ceiling", "solve_operating_point"]

RESIDUAL_TOL = 1e-10


class InfeasibleOperatingPointError(ValueError):
    """The operating conditions have no valid steady state; the message names
    the cause and the limit."""


class ExciterCeilingError(InfeasibleOperatingPointError, ExciterSettingError):
    """The steady field voltage lies outside the exciter ceiling ``[Efd_min, Efd_max]``."""


def check_ceiling(Efd: float, o: ModelOptions) -> None:
    """Raise :class:`ExciterCeilingError` when the steady field voltage ``Efd`` (pu) lies
    outside the ceiling of options ``o``."""
    if o.Efd_max is not None and Efd > o.Efd_max:
        raise ExciterCeilingError(
            f"this operating point needs a field voltage Efd = {Efd:.3g} pu, above the exciter "
            f"ceiling Efd_max = {o.Efd_max:g} pu: raise the ceiling or ask for less reactive power "
            "from the SG (a lower Vt or P)")
    if o.Efd_min is not None and Efd < o.Efd_min:
        raise ExciterCeilingError(
            f"this operating point needs a field voltage Efd = {Efd:.3g} pu, below the exciter's "
            f"lower limit Efd_min = {o.Efd_min:g} pu: lower the limit or change the operating "
            "conditions")


@dataclass(frozen=True)
class OperatingPoint:
    """A steady state of the model.

    Attributes
    ----------
    params, conditions, options
        What it was solved for.
    x : dict[str, float]
        Steady-state values of all five states (``Vdc`` = ``Vdc_ref``; eleven under vector
        control, :data:`~owpp_model.model.variables.VECTOR_STATES`).
    u : dict[str, float]
        Steady-state values of all ten inputs (converter settings, Pm, the exciter's
        setpoints ``Vref`` = the terminal voltage and ``Efd_ref`` = the field voltage);
        under vector control also ``id_sup = iq_sup = Vdc_sup = 0``, and M2, δ2 (inert) the
        modulation index and network-frame angle the converter voltage has.
    y : dict[str, float]
        Outputs at the operating point.
    extra : dict[str, float]
        Further network quantities (angles in rad in the network frame, Qe,
        Pline, ...) for display.
    """

    params: SystemParams
    conditions: OperatingConditions
    options: ModelOptions
    x: dict[str, float]
    u: dict[str, float]
    y: dict[str, float]
    extra: dict[str, float] = field(default_factory=dict)

    @property
    def x0(self) -> np.ndarray:
        """States as an array in ``options.state_vector()`` order: shape (5,) (:data:`STATES`),
        (11,) under vector control."""
        return np.array([self.x[s] for s in self.options.state_vector()])

    @property
    def u0(self) -> np.ndarray:
        """Inputs as an array in ``options.input_vector()`` order: shape (10,)
        (:data:`INPUTS`), (13,) under vector control."""
        return np.array([self.u[s] for s in self.options.input_vector()])

    def residual(self) -> float:
        """Largest |dx/dt| of the present states at this point."""
        f = derivatives(tuple(self.x0), tuple(self.u0), self.params, self.options)
        return _largest_rate(f, self.options)


def _largest_rate(f: tuple, o: ModelOptions) -> float:
    """max |dx/dt| over the states present with options ``o``."""
    present = o.states()
    return max(abs(v) for s, v in zip(o.state_vector(), f, strict=True) if s in present)


def _check_finite(cond: OperatingConditions) -> None:
    for name in ("P", "Vt", "Pw", "Qw"):
        value = getattr(cond, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InfeasibleOperatingPointError(f"{name} must be a finite number, got {value!r}")
    if not 0.5 <= cond.Vt <= 1.5:
        raise InfeasibleOperatingPointError(
            f"SG terminal voltage Vt = {cond.Vt:.3g} pu is outside the range [0.5, 1.5] pu")


def _asin_checked(s: float, what: str, limit: str) -> float:
    if not -1.0 < s < 1.0:
        raise InfeasibleOperatingPointError(f"{what}: {limit}")
    return math.asin(s)


def _generator_side(p: SystemParams, cond: OperatingConditions, Vm_c: complex) -> dict:
    """Terminal phasor, current and rotor angle for SG power P at |Vt| (network frame)."""
    Vm = abs(Vm_c)
    s = cond.P * p.Xt / (cond.Vt * Vm)
    th = _asin_checked(
        s, f"SG power P = {cond.P:.3g} pu cannot pass the transformer Xt",
        f"P must stay below Vt*Vm/Xt = {cond.Vt * Vm / p.Xt:.3g} pu")
    Vt_c = cmath.rect(cond.Vt, cmath.phase(Vm_c) + th)
    It = (Vt_c - Vm_c) / (1j * p.Xt)
    EQ = Vt_c + 1j * p.Xq * It
    delta = cmath.phase(EQ)
    rot = 1j * cmath.exp(-1j * delta)  # network frame -> rotor d-q frame
    It_dq, Vt_dq = It * rot, Vt_c * rot
    Id = It_dq.real
    Eq = Vt_dq.imag + p.Xd_prime * Id
    if Eq <= 0:
        raise InfeasibleOperatingPointError(
            f"the required transient EMF E'q = {Eq:.3g} pu is not positive (SG absorbs too much "
            "reactive power)")
    Efd = Eq + (p.Xd - p.Xd_prime) * Id
    return {"delta": delta, "Eq": Eq, "Efd": Efd, "It": It, "Vt_c": Vt_c, "rot": rot}


def _inverter_side(p: SystemParams, cond: OperatingConditions, Vm: float) -> dict:
    """PCC angle from the line flow, the SG side, and the inverter voltage V2."""
    Ptot = cond.P + cond.Pw
    s = Ptot * p.X3 / (Vm * p.VB)
    thm = _asin_checked(
        s, f"SG power P + wind power Pw = {Ptot:.3g} pu exceeds what the line X3 can carry",
        f"the static limit is Vm*VB/X3 = {Vm * p.VB / p.X3:.3g} pu")
    Vm_c = cmath.rect(Vm, thm)
    g = _generator_side(p, cond, Vm_c)
    I3 = (Vm_c - p.VB) / (1j * p.X3)
    I2 = I3 - g["It"]
    V2 = Vm_c + 1j * p.X2 * I2
    Q2 = (Vm_c * I2.conjugate()).imag
    g.update(Vm_c=Vm_c, I2=I2, V2=V2, Q2=Q2)
    return g


def _unity_pf_Vm(p: SystemParams, cond: OperatingConditions, Vm0: float) -> float:
    """Newton iteration on |Vm| for zero inverter reactive power at the PCC."""
    Vm = Vm0
    h = 1e-7
    for _ in range(40):
        q = _inverter_side(p, cond, Vm)["Q2"]
        dq = (_inverter_side(p, cond, Vm + h)["Q2"] - _inverter_side(p, cond, Vm - h)["Q2"]) / (2 * h)
        if dq == 0 or not math.isfinite(dq):
            break
        step = q / dq
        Vm = Vm - max(-0.1, min(0.1, step))
        if not 0.5 <= Vm <= 1.5:
            break
        if abs(step) < 1e-13:
            return Vm
    raise InfeasibleOperatingPointError(
        "no PCC voltage in [0.5, 1.5] pu lets the inverter run at unity power factor "
        f"(Newton on |Vm| did not converge from {Vm0:.3g} pu)")


def _hvdc_settings(p: SystemParams, c: OperatingConditions, o: ModelOptions,
                   warm_start: OperatingPoint | None) -> tuple[dict, dict, dict]:
    """Generator side, converter settings and display angles with the HVDC link.

    Returns
    -------
    g : dict
        From :func:`_generator_side` (δ, E'q, Efd, ...), extended by the PCC side.
    u : dict
        ``M1, delta1, M2, delta2, Pw, Qw``.
    extra : dict
        ``theta_m, theta_t``: PCC and SG terminal angles in the network frame, rad.
    """
    if c.Pw < 0:
        raise InfeasibleOperatingPointError(
            f"wind power Pw = {c.Pw:.3g} pu is negative; the wind farm only generates (Pw >= 0)")
    if o.inverter_target == "pcc_voltage":
        Vm = o.Vm_ref
    else:
        Vm0 = warm_start.y["Vm"] if warm_start is not None and "Vm" in warm_start.y else 1.0
        Vm = _unity_pf_Vm(p, c, Vm0)
    g = _inverter_side(p, c, Vm)
    M2 = 2.0 * abs(g["V2"]) / p.Vdc_ref
    # (under vector control M2, δ2 are inert: the converter voltage the current needs)
    machine = o.converter_frame == "machine" and not o.vector_control
    d2 = cmath.phase(g["V2"] * g["rot"]) if machine else cmath.phase(g["V2"])
    # Rectifier: hold |V1| = V1_ref with the offshore phase set by the rectifier (δ1 = 0).
    V1 = o.V1_ref
    Vr = V1 - 1j * p.X1 * complex(c.Pw, -c.Qw) / V1
    M1 = 2.0 * abs(Vr) / p.Vdc_ref
    for name, m, what in (("M2", M2, "inverter"), ("M1", M1, "rectifier")):
        if not 0.0 < m <= p.M_max:
            raise InfeasibleOperatingPointError(
                f"{what} modulation index {name} = {m:.3f} is outside (0, M_max = {p.M_max:g}] "
                f"(it needs an AC voltage of {0.5 * m * p.Vdc_ref:.3f} pu from "
                f"Vdc = {p.Vdc_ref:g} pu)")
    u = {"M1": M1, "delta1": 0.0, "M2": M2, "delta2": d2, "Pw": c.Pw, "Qw": c.Qw}
    extra = {"theta_m": cmath.phase(g["Vm_c"]), "theta_t": cmath.phase(g["Vt_c"])}
    return g, u, extra


def _smib_settings(p: SystemParams, c: OperatingConditions) -> tuple[dict, dict, dict]:
    """As :func:`_hvdc_settings` for the single-machine infinite-bus system (converters at 0)."""
    Xe = p.Xt + p.X3
    s = c.P * Xe / (c.Vt * p.VB)
    th = _asin_checked(
        s, f"SG power P = {c.P:.3g} pu exceeds what Xt + X3 can carry",
        f"the static limit is Vt*VB/(Xt+X3) = {c.Vt * p.VB / Xe:.3g} pu")
    # Find the midpoint (PCC) voltage on the line for the generator side.
    Vt_c = cmath.rect(c.Vt, th)
    It = (Vt_c - p.VB) / (1j * Xe)
    Vm_c = Vt_c - 1j * p.Xt * It
    g = _generator_side(p, c, Vm_c)
    u = {"M1": 0.0, "delta1": 0.0, "M2": 0.0, "delta2": 0.0, "Pw": 0.0, "Qw": 0.0}
    extra = {"theta_m": cmath.phase(Vm_c), "theta_t": cmath.phase(g["Vt_c"])}
    return g, u, extra


def solve_operating_point(
    params: SystemParams, conditions: OperatingConditions, options: ModelOptions | None = None,
    warm_start: OperatingPoint | None = None,
) -> OperatingPoint:
    """Solve the steady state for the given operating conditions.

    Parameters
    ----------
    params : SystemParams
    conditions : OperatingConditions
        SG power P and terminal voltage Vt; wind power Pw, Qw (pu).
    options : ModelOptions, optional
        Defaults to ``ModelOptions()``.
    warm_start : OperatingPoint, optional
        A previous solution; its |Vm| seeds the iteration of the ``unity_pf``
        target (the other targets are closed form and need no start).

    Returns
    -------
    OperatingPoint

    Raises
    ------
    InfeasibleOperatingPointError
        If the conditions have no valid steady state (line or transformer
        power limit, non-positive E'q, modulation index outside (0, M_max],
        no convergence). The message names the cause and the limit.
    ExciterCeilingError
        (an InfeasibleOperatingPointError) The steady field voltage lies outside the
        exciter ceiling of ``options``.
    """
    o = options or ModelOptions()
    p, c = params, conditions
    _check_finite(c)
    g, u, extra = _hvdc_settings(p, c, o, warm_start) if o.hvdc else _smib_settings(p, c)
    check_ceiling(g["Efd"], o)
    # The exciter's setpoints: Vt held at Vref with the field voltage Efd_ref (any KA, 0 too).
    u.update(Upss=0.0, Pm=c.P, Vref=c.Vt, Efd_ref=g["Efd"])
    x = {"delta": g["delta"], "omega": 0.0, "Eq_prime": g["Eq"], "Efd": g["Efd"],
         "Vdc": p.Vdc_ref}
    if o.vector_control:
        x.update(steady_state(g["Vm_c"], g["I2"]))
        if o.I_max is not None and abs(g["I2"]) > o.I_max:
            raise InfeasibleOperatingPointError(
                f"this operating point needs an inverter current |I2| = {abs(g['I2']):.3g} pu, "
                f"above the current limit I_max = {o.I_max:g} pu: raise the limit or lower "
                "Pw or the reactive power the PCC needs")
        u.update(id_sup=0.0, iq_sup=0.0, Vdc_sup=0.0)
    n, f, y = evaluate_model(tuple(x[s] for s in o.state_vector()),
                             tuple(u[s] for s in o.input_vector()), p, o)
    extra.update(Qe=n["Qe"], Pline=n["Pline"])
    res = _largest_rate(f, o)                   # = OperatingPoint.residual()
    if not res <= RESIDUAL_TOL:
        raise InfeasibleOperatingPointError(
            f"internal check failed: the solved point leaves |dx/dt| = {res:.3g} > {RESIDUAL_TOL:g}")
    return OperatingPoint(p, c, o, x, u, y, extra)
