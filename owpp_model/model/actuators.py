"""Actuators as they are: each control input's physical range and its headroom.

A damping controller adds an increment ``u`` to one input's operating value.
What reaches the plant is limited twice: by the controller's own output limits
``[u_min, u_max]`` and by the actuator's *headroom* at the current operating
value (how far the input can still move down and up inside its physical
range). This module is the one place that knows those ranges; the simulators
clip with :func:`increment_range` / :func:`clip_total` and nothing else.

Ranges (absolute values of the input; docs/control.md gives the reasoning):

==========  ==========================================================  ==========================
input       range                                                       source
==========  ==========================================================  ==========================
M1, M2      [M_MIN, params.M_max], M_max = 2/sqrt(3)                    linear PWM with third-
                                                                        harmonic injection; floor
                                                                        M_MIN = 0.5 (our choice)
delta1/2    op value +/- I_MARGIN X / (0.5 M Vdc) rad                   converter current margin
                                                                        I_MARGIN = 0.3 pu (choice)
Pw          [0, available]; available = the current wind power          curtailment only (MPPT)
Qw          +/- sqrt(S_WIND^2 - Pw^2), S_WIND = 1.5 pu                  PQ circle of the farm
Upss        [UPSS_MIN, UPSS_MAX] = [-0.05, +0.1] pu                     Kundur (1994) sec. 12.5
id_sup,     +/- I_MARGIN = 0.3 pu (vector control only)                 converter current margin
iq_sup                                                                  (choice, as for delta1/2)
Vdc_sup     +/- VDC_MARGIN Vdc_ref = +/- 0.1 pu (vector control only)   half the way to the DC
                                                                        chopper (choice)
Pm, Vref,   unlimited (setpoints, stepped as disturbances)              --
Efd_ref
==========  ==========================================================  ==========================
"""

from __future__ import annotations

import math

from .equilibrium import OperatingPoint
from .variables import HVDC_ONLY_INPUTS, VECTOR_INPUTS

M_MIN = 0.5
"""Floor of a modulation index (pu). Below it the converter's AC voltage is
under half of its rated value: no longer an operating state but a fault ride
through. It never binds for damping at the Table 1 points (down-headroom > 0.45)."""
I_MARGIN = 0.3
"""Current margin of a converter above its operating current, pu on the system
base, used to bound its angle: Δδ ≈ ΔI X / |V_conv|."""
VDC_MARGIN = 0.05
"""Range of the supplementary DC-voltage reference ``Vdc_sup``, a fraction of ``Vdc_ref``:
half the way to the DC chopper's threshold (1.1 Vdc_ref), so that a damping controller at its
limit does not switch the chopper on."""
S_WIND = 1.5
"""Apparent-power rating of the wind farm, pu (the heavy point 1.2 + j0.4 has |S| = 1.26)."""
UPSS_MIN = -0.05
"""Negative PSS output limit, pu of exciter reference (Kundur 1994, sec. 12.5:
-0.05 ... -0.1 pu, small so that the stabiliser cannot pull the terminal voltage
down during a back-swing)."""
UPSS_MAX = 0.1
"""Positive PSS output limit, pu (Kundur 1994, sec. 12.5: +0.1 ... +0.2 pu)."""
UNLIMITED = ("Pm", "Vref", "Efd_ref")
NEAR_ZERO = 0.5
"""Fraction of a controller's own limit below which the headroom counts as "almost none"
(the actuator, not the controller, then decides what reaches the plant)."""


class UnknownActuatorError(ValueError):
    """An input name that is not an actuator of the model."""


def _check(op: OperatingPoint, name: str) -> None:
    if name not in op.u:
        raise UnknownActuatorError(f"unknown input {name!r}; the model's inputs are {tuple(op.u)}")
    if not op.options.hvdc and name in HVDC_ONLY_INPUTS:
        raise UnknownActuatorError(f"{name} is a converter input and the HVDC link is off in this "
                                   "model: it is not an actuator here")
    if op.options.vector_control and name in ("M2", "delta2"):
        raise UnknownActuatorError(f"{name} is not an actuator under vector control: the inverter's "
                                   "voltage follows from its current controller (use id_sup, "
                                   "iq_sup or Vdc_sup)")


def actuator_range(op: OperatingPoint, name: str, base: float | None = None) -> tuple[float, float]:
    """Absolute range ``(lo, hi)`` of input ``name`` at operating point ``op``.

    Parameters
    ----------
    op : OperatingPoint
    name : str
        One of :data:`owpp_model.model.variables.INPUTS`.
    base : float, optional
        The input's present value without the controller (the operating value
        plus scenario steps; default ``op.u[name]``). It matters for ``Pw``
        (the available wind power is the upper end) and ``Qw`` (PQ circle).

    Returns
    -------
    (float, float)
        Lower and upper end in the input's unit (pu or rad); ``(-inf, inf)``
        for ``Pm`` and ``Vref``.
    """
    _check(op, name)
    b = op.u[name] if base is None else float(base)
    p = op.params
    if name in ("M1", "M2"):
        return M_MIN, p.M_max
    if name in ("delta1", "delta2"):
        x, m = (p.X1, op.u["M1"]) if name == "delta1" else (p.X2, op.u["M2"])
        d = I_MARGIN * x / (0.5 * m * p.Vdc_ref)
        return op.u[name] - d, op.u[name] + d
    if name == "Pw":
        return 0.0, max(b, 0.0)
    if name == "Qw":
        pw = op.u["Pw"]
        q = math.sqrt(max(S_WIND**2 - pw**2, 0.0))
        return -q, q
    if name == "Upss":
        return UPSS_MIN, UPSS_MAX
    if name == "Vdc_sup":
        return -VDC_MARGIN * p.Vdc_ref, VDC_MARGIN * p.Vdc_ref
    if name in VECTOR_INPUTS:
        return -I_MARGIN, I_MARGIN
    return -math.inf, math.inf


def headroom(op: OperatingPoint, name: str, base: float | None = None) -> tuple[float, float]:
    """How far input ``name`` can move ``(down, up)`` from its present value, both >= 0.

    Parameters
    ----------
    op, name, base
        As in :func:`actuator_range`.

    Returns
    -------
    (float, float)
        Down- and up-headroom in the input's unit (0 when the value sits at or
        beyond that end of its range).
    """
    _check(op, name)
    b = op.u[name] if base is None else float(base)
    lo, hi = actuator_range(op, name, b)
    return max(b - lo, 0.0), max(hi - b, 0.0)


def increment_range(op: OperatingPoint, name: str, u_min: float, u_max: float,
                    base: float | None = None) -> tuple[float, float]:
    """Range of the increment a controller may apply: its limits intersected with the headroom.

    Returns
    -------
    (float, float)
        ``(max(u_min, -down), min(u_max, up))``; when the present value lies
        outside the range (a scenario step pushed it there) the range collapses
        to the single increment that brings it back to the nearest end.
    """
    _check(op, name)
    b = op.u[name] if base is None else float(base)
    lo, hi = actuator_range(op, name, b)
    a, c = max(u_min, lo - b), min(u_max, hi - b)
    if a > c:
        back = min(max(b, lo), hi) - b
        return back, back
    return a, c


def clip_total(op: OperatingPoint, name: str, value: float, base: float | None = None) -> float:
    """Clip an absolute input value into its physical range (used for M1/M2 even without a controller)."""
    lo, hi = actuator_range(op, name, value if base is None else base)
    return min(max(value, lo), hi)


def headroom_warning(op: OperatingPoint, name: str, u_min: float = -0.1, u_max: float = 0.1,
                     near: float = NEAR_ZERO) -> str | None:
    """A sentence for a person when ``name`` has (almost) no headroom at ``op``, else None.

    Parameters
    ----------
    op : OperatingPoint
    name : str
        The actuator.
    u_min, u_max : float
        The controller's own output limits (u_min < 0 < u_max), input units.
    near : float
        Headroom below ``near`` times the controller's limit in that direction
        counts as almost none.

    Returns
    -------
    str or None
    """
    down, up = headroom(op, name)
    lo, hi = actuator_range(op, name)
    v = op.u[name]
    parts = []
    if up < near * u_max:
        parts.append(f"up by only {up:.3g} (limit {hi:.4g}; the controller may ask for {u_max:.3g})")
    if down < near * -u_min:
        parts.append(f"down by only {down:.3g} (limit {lo:.4g}; the controller may ask for "
                     f"{-u_min:.3g})")
    if not parts:
        return None
    return (f"{name} = {v:.4g} at this operating point can move " + " and ".join(parts)
            + ": a controller on it will sit at that limit and damp only in the other direction.")


__all__ = ["I_MARGIN", "M_MIN", "S_WIND", "UPSS_MAX", "UPSS_MIN", "UnknownActuatorError",
           "actuator_range", "clip_total", "headroom", "headroom_warning", "increment_range"]
