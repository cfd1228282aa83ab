"""What the inputs can do here: where each slider is feasible, which actuator cannot act.

Pure functions of an analysis (no viser, no threads):

* :func:`feasibility` asks ``owpp_model.feasible_box`` where each operating-point
  slider (Pw, Qw, P, Vt) has a steady state with the other three and the
  options held; :func:`feasibility_line` and :func:`slider_hints` put that into
  words for the line under the sliders and their hints.
* :func:`dead_inputs` finds the control inputs whose controllability of the EM
  mode is zero to round-off; :func:`no_effect_note` and :func:`input_hint` say
  so, with the reason the *Bars* tab's teaching text gives
  (:data:`owpp_dash.content.texts.TEACH_SELECTION`).
"""

from __future__ import annotations

import math

import numpy as np

import owpp_model as om
from owpp_dash.content import names
from owpp_dash.controls.panel import SLIDERS
from owpp_dash.pipeline import analysis as pa
from owpp_model.analysis.feasibility import FeasibleSet, Stop

__all__ = ["FEASIBILITY_REST", "FEASIBILITY_N", "FEASIBILITY_TOL", "ROUND_OFF", "feasibility",
           "feasibility_line", "slider_hints", "relative_controllability", "dead_inputs",
           "no_effect_note", "input_hint", "WIND_REASON", "ISLAND_REASON"]

FEASIBILITY_REST = 0.3
"""Seconds the inputs must rest before the feasible ranges are searched while they move."""
FEASIBILITY_N = 17
"""Grid points of each slider's search (its spacing is the resolution for separate pieces)."""
FEASIBILITY_TOL = 1e-3
"""Accuracy of the feasible edges, pu."""
ROUND_OFF = 1e-12
"""Relative controllability below which an input counts as having no effect (round-off)."""

WIND_REASON = ("with lossless converters and a constant-power wind farm, the power entering the "
               "DC link is exactly Pw whatever M1, δ1 or Qw do: the rectifier side cannot reach "
               "the generator")
"""Why M1, δ1 and Qw cannot act with the constant-power wind farm (TEACH_SELECTION's words)."""
ISLAND_REASON = ("it only turns the whole island's angle and the farm's power depends on |V1| "
                 "alone")
"""Why δ1 cannot act with the voltage-dependent wind farm (TEACH_SELECTION's words)."""


def feasibility(inputs: pa.DashInputs, stop: Stop = None) -> dict[str, FeasibleSet]:
    """Where each operating-point slider is feasible, the others held at ``inputs``.

    Parameters
    ----------
    inputs : DashInputs
        The setting (its parameters must be valid).
    stop : callable, optional
        Polled between solves; ``owpp_model.analysis.feasibility.SearchStopped`` when it returns True.

    Returns
    -------
    dict of str to owpp_model.analysis.feasibility.FeasibleSet
        By slider name, searched over the slider's range; without the HVDC
        link only P and Vt (the wind farm's sliders are not part of the model).
    """
    ranges = {k: (lo, hi) for k, (_label, lo, hi, _step, _hint) in SLIDERS.items()
              if inputs.hvdc or k not in ("Pw", "Qw")}
    return om.feasible_box(inputs.params(), inputs.conditions(), inputs.options(), ranges,
                           n=FEASIBILITY_N, tol=FEASIBILITY_TOL, stop=stop)


def _inward(a: float, b: float, step: float = 0.01) -> tuple[float, float]:
    """``[a, b]`` rounded inwards to ``step`` (a shown edge is always feasible)."""
    lo = math.ceil(a / step - 1e-9) * step
    hi = math.floor(b / step + 1e-9) * step
    return (lo, hi) if lo <= hi else (a, b)


def _num(x: float) -> str:
    return f"{x:.2f}".rstrip("0").rstrip(".").replace("-", "−") if x else "0"


def _span(s: FeasibleSet) -> str:
    """``"0–0.5"``, ``"0–0.5 (and 1 more piece)"`` or ``"none here"``."""
    if s.interval is None:
        if not s.pieces:
            return "none in the slider's range"
        spans = ", ".join("–".join(_num(x) for x in _inward(*p)) for p in s.pieces)
        return f"not here (feasible: {spans})"
    text = "–".join(_num(x) for x in _inward(*s.interval))
    more = len(s.pieces) - 1
    if more:
        text += f" (and {more} more piece{'s' if more > 1 else ''})"
    return text


def feasibility_line(sets: dict[str, FeasibleSet]) -> str:
    """The compact line under the sliders (markdown).

    E.g. ``"Feasible here: Pw 0–1 · Qw −0.6–0.8 · P 0–0.5 · Vt 0.98–1.1 pu"``:
    each slider's feasible interval holding its current value with the other
    three held, rounded inwards to 0.01 pu.
    """
    parts = " · ".join(f"{names.display(k)} {_span(s)}" for k, s in sets.items())
    return f"<small>**Feasible here** (each with the others held): {parts} pu</small>"


def slider_hints(sets: dict[str, FeasibleSet]) -> dict[str, str]:
    """Each slider's hint: what it is, where it is feasible here and why it ends there.

    A slider without a set (the wind farm's, without the HVDC link) is said to be unused.
    """
    out = {k: f"{SLIDERS[k][4]}. Not part of the model without the HVDC link."
           for k in SLIDERS if k not in sets}
    for k, s in sets.items():
        text = f"{SLIDERS[k][4]}. Feasible here: {_span(s)} pu"
        lo_why, hi_why = s.reasons
        if s.interval is not None:
            a, b = s.interval
            if hi_why:
                text += f"; above {_num(_inward(a, b)[1])}: {hi_why}"
            if lo_why:
                text += f"; below {_num(_inward(a, b)[0])}: {lo_why}"
        if s.several:
            text += f". The feasible set has {len(s.pieces)} separate pieces"
        out[k] = text + "."
    return out


def relative_controllability(a: pa.Analysis) -> dict[str, float]:
    """σ_min([λI − A, b_i]) / ‖[λI − A, b_i]‖_F of each control input at the EM mode λ.

    Dimensionless: 0 when ``b_i`` cannot move the mode, round-off (~1e-16)
    when that holds in exact arithmetic. (The Frobenius norm is within a
    factor √n of the 2-norm and costs no SVD.)
    """
    m = a.measures
    A = a.lin.A
    base = float(np.linalg.norm(a.modes.em * np.eye(A.shape[0]) - A)) ** 2
    out = {}
    for k, name in enumerate(m.inputs):
        b = a.lin.B[:, a.lin.input_index(name)]
        out[name] = float(m.controllability[k]) / math.sqrt(base + float(b @ b))
    return out


def dead_inputs(a: pa.Analysis) -> tuple[str, ...]:
    """The control inputs whose controllability of the EM mode is 0 to round-off."""
    rel = relative_controllability(a)
    return tuple(k for k, v in rel.items() if v < ROUND_OFF)


def _reason(a: pa.Analysis, inp: str) -> str:
    if a.options.wind_model == "constant_power" and inp in ("M1", "delta1", "Qw"):
        return WIND_REASON
    if inp == "delta1":
        return ISLAND_REASON
    return ""


def no_effect_note(a: pa.Analysis, inp: str) -> str:
    """The Controller tab's sentence when the chosen input cannot act, else ``""``."""
    if inp not in dead_inputs(a):
        return ""
    rel = relative_controllability(a)[inp]
    why = _reason(a, inp)
    return (f"**{names.display(inp)} has no effect on the EM mode here** (its controllability "
            f"is 0 to round-off, {rel:.0e} of the PBH matrix's size{': ' + why if why else ''}); "
            "choose another input.")


def input_hint(a: pa.Analysis) -> str:
    """The Input dropdown's hint, naming the inputs that have no effect here."""
    base = "The actuator the lead-lag or neural controller drives"
    dead = dead_inputs(a)
    if not dead:
        return base
    shown = ", ".join(names.display(k) for k in dead)
    return (f"{base}. No effect on the EM mode here: {shown} (controllability 0 to "
            "round-off; the Controller tab says why)")
