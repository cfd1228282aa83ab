"""Display names and units of every state, input and output, and the one pair notation.

``owpp_model`` names its signals with ASCII keys (``delta2``, ``Phvdc``,
``Eq_prime``); the dashboard shows them as a person reads them (δ2, P HVDC,
E'q). Every place of the dashboard that shows a signal or an input-output
pair goes through this module, so that one signal has one name and one pair
one notation everywhere.

The pair notation is **input → output**: the actuator first, then the measured
signal it is judged by, e.g. ``"M2 → δ"`` (the paper's best pair: the inverter's
modulation index acting, the load angle measured). A controller reads the
output and drives the input; the arrow follows the plant, as in the transfer
function ``G(s) = y(s)/u(s)`` whose residue the ranking uses.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["SIGNALS", "ARROW", "display", "key", "unit", "describe", "label", "pair",
           "dominant_labels"]

SIGNALS: dict[str, tuple[str, str, str]] = {
    # states
    "delta": ("δ", "rad", "load angle"),
    "omega": ("Δω", "pu", "speed"),
    "Eq_prime": ("E'q", "pu", "transient EMF"),
    "Efd": ("Efd", "pu", "field voltage"),
    "Vdc": ("Vdc", "pu", "DC voltage"),
    "theta_pll": ("θ PLL", "rad", "PLL angle"),
    "x_pll": ("x PLL", "pu", "PLL integrator"),
    "i2d": ("i2d", "pu", "inverter active current"),
    "i2q": ("i2q", "pu", "inverter reactive current"),
    "x_dc": ("x dc", "pu", "DC-voltage PI integrator"),
    "x_ac": ("x ac", "pu", "AC-voltage PI integrator"),
    # inputs
    "M1": ("M1", "pu", "rectifier index"),
    "delta1": ("δ1", "rad", "rectifier angle"),
    "M2": ("M2", "pu", "inverter index"),
    "delta2": ("δ2", "rad", "inverter angle"),
    "Pw": ("Pw", "pu", "wind P"),
    "Qw": ("Qw", "pu", "wind Q"),
    "Upss": ("Upss", "pu", "PSS input"),
    "Pm": ("Pm", "pu", ""),
    "Vref": ("Vref", "pu", ""),
    "Efd_ref": ("Efd ref", "pu", "field setpoint"),
    "id_sup": ("id sup", "pu", "inverter active-current ref."),
    "iq_sup": ("iq sup", "pu", "inverter reactive-current ref."),
    "Vdc_sup": ("Vdc sup", "pu", "inverter DC-voltage ref."),
    # outputs
    "Pe": ("Pe", "pu", "SG power"),
    "Qe": ("Qe", "pu", "SG Q"),
    "Vt": ("Vt", "pu", "SG terminal"),
    "Vm": ("Vm", "pu", "PCC voltage"),
    "VB": ("VB", "pu", "infinite bus"),
    "V1": ("V1", "pu", "wind terminal"),
    "Phvdc": ("P HVDC", "pu", ""),
    "Qhvdc": ("Q HVDC", "pu", ""),
    "Pline": ("P line", "pu", "to the infinite bus"),
    "I2": ("|I2|", "pu", "inverter current"),
    "vq_pll": ("vq PLL", "pu", "PLL error"),
    "M2_limit": ("M2 limit", "0/1", "converter voltage limit acting"),
    "chopper": ("P chopper", "pu", "DC chopper power"),
    "P_frt": ("P wind (FRT)", "pu", "wind power after fault ride-through"),
    "u": ("u", "pu or rad", "damping signal applied"),
    "u_cmd": ("u commanded", "pu or rad", "damping signal commanded"),
}
"""Key -> (display name, unit in the model, what it is in a few words, ``""``: the name says it)."""

ATLAS_CONTROLLERS = {"none": "none", "pss": "PSS (fixed)", "lead_lag_fixed": "lead-lag (fixed)",
                     "lead_lag_redesigned": "lead-lag (re-designed per cell)",
                     "neural_frozen": "neural (pre-trained at ◆, frozen)",
                     "neural": "neural (pre-trained at ◆, learning online)"}
"""Display names of the atlas' controllers (``owpp_model.atlas.KNOWN_CONTROLLERS``)."""

ARROW = " → "
"""The one pair arrow: input → output."""


def display(name: str) -> str:
    """The display name of a signal (``"delta2"`` -> ``"δ2"``); unknown keys unchanged."""
    return SIGNALS[name][0] if name in SIGNALS else name


_KEYS = {v[0]: k for k, v in SIGNALS.items()}      # display names are unique (tests/test_names.py)


def key(shown: str) -> str:
    """The signal key of a display name (``"δ2"`` -> ``"delta2"``); a key is returned as is.

    Raises
    ------
    KeyError
        For a text that is neither a display name nor a key.
    """
    if shown in _KEYS:
        return _KEYS[shown]
    if shown in SIGNALS:
        return shown
    raise KeyError(f"{shown!r} is neither a signal's display name nor its key")


def unit(name: str) -> str:
    """The model's unit of a signal (``"rad"`` for the angles, ``"pu"`` else, ``""`` if unknown)."""
    return SIGNALS[name][1] if name in SIGNALS else ""


def describe(name: str) -> str:
    """Display name and meaning, e.g. ``"δ2 (inverter angle)"``, ``"P HVDC"``."""
    what = SIGNALS[name][2] if name in SIGNALS else ""
    return f"{display(name)} ({what})" if what else display(name)


def label(name: str, unit_text: str | None = None) -> str:
    """Display name with its unit, e.g. ``"δ2 (rad)"``; ``unit_text`` overrides the unit."""
    u = unit(name) if unit_text is None else unit_text
    return f"{display(name)} ({u})" if u else display(name)


def pair(input: str, output: str) -> str:  # noqa: A002 - the model's own word
    """The pair notation, input (actuator) first: ``pair("M2", "delta")`` -> ``"M2 → δ"``."""
    return f"{display(input)}{ARROW}{display(output)}"


def dominant_labels(states: Sequence[str], participation: np.ndarray, n: int = 2) -> list[str]:
    """The ``n`` most participating states of every mode, display names.

    Parameters
    ----------
    states : sequence of str
        State keys, length ``n_x``.
    participation : ndarray, shape (n_x, n_modes)
        Participation factors.
    n : int
        States listed per mode.

    Returns
    -------
    list of str
        E.g. ``"δ 0.48, Δω 0.48"`` for each mode.
    """
    P = np.asarray(participation, dtype=float)
    out = []
    for k in range(P.shape[1]):
        order = np.argsort(-P[:, k])[:n]
        out.append(", ".join(f"{display(states[i])} {P[i, k]:.2f}" for i in order))
    return out
