"""The dashboard's number fields: text boxes read as numbers on the server.

Each field is a viser text box, a message under it and the value in force
(:class:`NumberField`). What the person typed is parsed by
:func:`owpp_dash.controls.number_input.parse_number` against the field's range
(:data:`NUMBER_FIELDS`, each with the reason for it); a refused text stays in
the box, the sentence under the field names the field, the text, the range
and the value that stays in force, and nothing is recomputed with another
value. Code that sets a field writes its canonical text with
:func:`set_number`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import viser

import owpp_model as om
from owpp_dash.controls.number_input import NumberInputError, NumberSpec, format_number, parse_number, refusal
from owpp_dash.pipeline import runs as pr

__all__ = ["NUMBER_FIELDS", "NUMBER_LABELS", "T_END_MAX", "NumberField", "add_number_field",
           "set_number"]

T_END_MAX = 300.0
"""Longest simulated time a person can ask for, s: 15 times the paper's 20 s, long enough for
the slowest mode to settle, short enough that one run does not hold the shared server's worker
for minutes (a resource cap of its own may replace it)."""

_D0 = pr.DisturbanceSpec()
NUMBER_FIELDS: dict[str, tuple[NumberSpec, float, str]] = {
    # Controls field: (what it accepts, initial value, hint)
    "KA": (NumberSpec("KA exciter gain", "KA", "pu", 0.0, 1000.0,
                      reason="an exciter gain is not negative, and static exciters stay "
                             "well below 1000 pu"),
           om.SystemParams().KA, "Gain of the static exciter, pu/pu (paper: 140; 0 = manual "
                                  "excitation, the field voltage held constant)"),
    "D": (NumberSpec("D damping", "D", "pu", 0.0, 100.0,
                     reason="damping is not negative, and at D = 100 pu the EM mode is no "
                            "longer an oscillation at the Table 1 points"),
          om.SystemParams().D, "Mechanical damping coefficient of the generator, pu"),
    "X3": (NumberSpec("X3 line reactance", "X3", "pu", 0.0, 5.0, lo_open=True,
                      reason="a line has a positive reactance, and at X3 = 5 pu it carries "
                             "at most Vm·VB/X3 = 0.2 pu"),
           om.SystemParams().X3, "Reactance of the line from the PCC to the infinite bus, pu"),
    "zeta": (NumberSpec("Design target ζ", "ζ", "", 0.0, 1.0, lo_open=True, hi_open=True,
                        reason="ζ = 0 asks for no damping and ζ ≥ 1 is no longer an "
                               "oscillation"),
             pr.ControllerSpec().zeta, "Target damping ratio of the lead-lag and PSS designs"),
    "dPm": (NumberSpec("ΔPm at 0 s", "ΔPm", "pu", -1.0, 1.0,
                       reason="a step larger than the generator's 1 pu rating is not a "
                              "disturbance of this machine"),
            _D0.dPm, "Step of the mechanical power at t = 0, pu (0: none)"),
    "fault_t": (NumberSpec("Fault at", "t", "s", 0.0, T_END_MAX,
                           reason=f"the run starts at 0 s and lasts at most {T_END_MAX:g} s"),
                _D0.fault_t, "Time the three-phase fault starts, s"),
    "fault_cycles": (NumberSpec("Fault duration", "cycles", "", 0.0, 50.0, lo_open=True,
                                reason="protection clears a three-phase fault within 50 cycles "
                                       "(1 s at 50 Hz)"),
                     _D0.fault_cycles, "Duration of the fault in cycles of f0"),
    "t_end": (NumberSpec("Simulated time", "t", "s", 0.0, T_END_MAX, lo_open=True,
                         reason=f"{T_END_MAX:g} s is the cap that keeps one run from holding "
                                "the server for minutes"),
              _D0.t_end, "Length of the simulation, s"),
}
"""The number fields: what each accepts (range and why), its initial value and its hint."""
NUMBER_LABELS = {"KA": "KA exciter gain (pu)", "D": "D damping (pu)",
                  "X3": "X3 line reactance (pu)", "zeta": "Design target ζ",
                  "dPm": "ΔPm at 0 s (pu)", "fault_t": "Fault at (s)",
                  "fault_cycles": "Fault duration (cycles)", "t_end": "Simulated time (s)"}
"""The label of each number field on the page (what a browser test finds it by)."""


def set_number(handle: viser.GuiTextHandle, value: float) -> None:
    """Write a number into a number field as its canonical text (``repr``-exact).

    Reading the field back gives exactly ``value`` (when it is in the field's
    range; otherwise the field refuses it as it would a typed text).

    Raises
    ------
    ValueError
        For NaN or an infinity.
    """
    handle.value = format_number(value)


@dataclass
class NumberField:
    """A text box read as a number on the server, with its message and last valid value.

    The text the browser sent is parsed whenever it is read; a valid text
    becomes the value in force, a refused one leaves the last valid value in
    force and shows why under the field. Safe from viser's callback threads
    (one lock; every read parses the handle's current text).

    Attributes
    ----------
    handle : viser.GuiTextHandle
    spec : NumberSpec
    message : viser.GuiMarkdownHandle
        The refusal sentence under the field (hidden while the text is valid).
    value : float
        The value in force.
    """

    handle: viser.GuiTextHandle
    spec: NumberSpec
    message: viser.GuiMarkdownHandle
    value: float
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    _shown: bool = field(default=True, repr=False)

    def check(self) -> tuple[float, str]:
        """Parse the current text: ``(value in force, "")`` or ``(last valid value, sentence)``."""
        with self._lock:
            return self._check()

    def _check(self) -> tuple[float, str]:
        try:
            self.value = parse_number(self.handle.value, self.spec)
        except NumberInputError as exc:
            return self.value, refusal(str(exc), self.spec, self.value)
        return self.value, ""

    def current(self) -> float:
        """The value in force (the current text's, if it is valid)."""
        return self.check()[0]

    def refresh(self) -> str:
        """Parse the current text and show or hide the message; returns the message."""
        with self._lock:
            _value, msg = self._check()
            self.message.content = f"⚠ {msg}" if msg else ""
            self.message.visible = bool(msg) and self._shown
            return msg

    def on_update(self, fn: Callable[[Any], None]) -> None:
        """Call ``fn(event)`` when the text changes to a valid number (refusals call nothing)."""
        self.handle.on_update(lambda event: fn(event) if not self.check()[1] else None)

    @property
    def visible(self) -> bool:
        """Whether the field is shown."""
        return bool(self.handle.visible)

    @visible.setter
    def visible(self, shown: bool) -> None:
        with self._lock:
            self._shown = bool(shown)
            self.handle.visible = self._shown
            self.message.visible = self._shown and bool(self.message.content)


def add_number_field(gui: viser.GuiApi, name: str, *, visible: bool = True) -> NumberField:
    """One number field (text box + message under it), from :data:`NUMBER_FIELDS`."""
    spec, initial, hint = NUMBER_FIELDS[name]
    h = gui.add_text(NUMBER_LABELS[name], format_number(initial), visible=visible,
                     hint=f"{hint}. Allowed: {spec.range_text()}; type e.g. 0.5 or 1e-3.")
    md = gui.add_markdown("", visible=False)
    f = NumberField(h, spec, md, float(initial), _shown=visible)
    h.on_update(lambda _e: f.refresh())
    return f
