"""The table of settings: each one's key in links and files, its control, what it may hold.

:data:`FIELDS` lists every setting of :class:`owpp_dash.controls.settings.DashSettings`
in the order of the control panel: its short key (``pw``, ``ctrl``, ``in``),
the control's label, and what it takes: a slider's range, the model's limit of
a number box (KA >= 0, X3 > 0, ...), a dropdown's options (model keys, with
what the page shows for them). :meth:`Field.problem` words what is wrong with
a value as a sentence for a person; :class:`SettingsError` collects them.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import owpp_model as om
from owpp_dash.content import names
from owpp_dash.controls import panel as ct
from owpp_dash.pipeline import runs as pr

__all__ = ["SettingsError", "Field", "FIELDS", "BY_KEY", "BY_ATTR", "options", "num",
           "inverse", "parse_text"]


class SettingsError(ValueError):
    """Settings that cannot be used; the message lists every problem, one sentence each.

    Attributes
    ----------
    problems : list of str
        One sentence per problem.
    """

    def __init__(self, problems: list[str], what: str = "These settings were") -> None:
        self.problems = list(problems)
        n = len(self.problems)
        head = f"{what} not applied ({n} problem{'s' if n != 1 else ''}):"
        super().__init__(" ".join([head, *self.problems]))


@dataclass(frozen=True)
class Field:
    """One setting: its key in links and files, its control, and what it may hold.

    Attributes
    ----------
    key : str
        Short key in the query and the JSON file.
    attr : str
        :class:`~owpp_dash.controls.settings.DashSettings` attribute (the ``Controls`` field; a slider
        by name).
    label : str
        The control's label on the page.
    kind : {"float", "bool", "choice"}
    lo, hi : float
        Allowed closed range of a float (``lo_open``: ``lo`` itself excluded).
    choices : dict of str to str
        Allowed values of a choice -> what the page shows for them.
    """

    key: str
    attr: str
    label: str
    kind: Literal["float", "bool", "choice"]
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    choices: Mapping[str, str] = dataclasses.field(default_factory=dict)

    @property
    def slider(self) -> bool:
        """True for the four operating-point sliders."""
        return self.attr in ct.SLIDERS

    def allowed(self) -> str:
        """What the setting takes, for a person (e.g. ``"0 to 1.6"``)."""
        if self.kind == "bool":
            return "1 (on) or 0 (off)"
        if self.kind == "choice":
            return "one of " + options(self.choices)
        if math.isinf(self.hi):
            return f"a number {'greater than' if self.lo_open else 'at least'} {num(self.lo)}"
        if self.lo_open:
            return f"a number greater than {num(self.lo)} and at most {num(self.hi)}"
        return f"{num(self.lo)} to {num(self.hi)}"

    def fmt(self, value: Any) -> str:
        """``value`` as written in a query."""
        if self.kind == "bool":
            return "1" if value else "0"
        return num(value) if self.kind == "float" else str(value)

    def problem(self, value: Any, given: str | None = None) -> str | None:
        """The sentence saying why ``value`` (written ``given``) is not allowed, else None."""
        if given is None:
            try:
                given = self.fmt(value)
            except (TypeError, ValueError):
                given = repr(value)
        said = f"{self.key}={given} (“{self.label}”)"
        if self.kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f"{said} is not a number; it takes {self.allowed()}."
            if not math.isfinite(value):
                return f"{said} is not a finite number; it takes {self.allowed()}."
            low = value <= self.lo if self.lo_open else value < self.lo
            if low or value > self.hi:
                return f"{said} is out of range; it takes {self.allowed()}."
        elif self.kind == "bool" and not isinstance(value, bool):
            return f"{said} is neither on nor off; it takes {self.allowed()}."
        elif self.kind == "choice" and value not in self.choices:
            return f"{said} is not an option; it takes {self.allowed()}."
        return None


def options(choices: Mapping[str, str]) -> str:
    """``"machine (rotor d-q frame (paper)), network (…)"``; a value shown as itself once."""
    return ", ".join(v if s == v else f"{v} ({s})" for v, s in choices.items())


def num(x: float) -> str:
    """Shortest text that reads back as exactly ``x`` (``140.0`` -> ``"140"``, no ``+``)."""
    s = repr(float(x)).replace("e+", "e")
    return s[:-2] if s.endswith(".0") else s


def inverse(choices: Mapping[str, str]) -> dict[str, str]:
    """``{label: key}`` -> ``{key: label}``."""
    return {v: k for k, v in choices.items()}


def _signals(keys: tuple[str, ...]) -> dict[str, str]:
    return {k: names.display(k) for k in keys}       # what the pair dropdowns show


def _fields() -> tuple[Field, ...]:
    F, C = Field, "choice"
    sliders = tuple(F(k.lower(), k, label, "float", lo, hi)
                    for k, (label, lo, hi, _step, _hint) in ct.SLIDERS.items())
    return (*sliders,
            F("hvdc", "hvdc", "HVDC link + wind farm", "bool"),
            F("frame", "frame", "Converter model", C, choices=inverse(ct.FRAME_CHOICES)),
            F("target", "target", "Inverter target", C, choices=inverse(ct.TARGET_CHOICES)),
            F("wind", "wind", "Wind farm model", C, choices=inverse(ct.WIND_CHOICES)),
            F("ka", "KA", "KA exciter gain (pu)", "float", 0.0, 1000.0),  # the number box's range
            F("d", "D", "D damping (pu)", "float", 0.0, 100.0),           # the number box's range
            F("x3", "X3", "X3 line reactance (pu)", "float", 0.0, 5.0, lo_open=True),  # box range
            F("ceiling", "ceiling", "Exciter ceiling", "bool"),
            F("ilimit", "current_limit", "Converter current limit", "bool"),
            F("dc", "dc_link", "DC-link capacitance", C, choices=inverse(ct.DC_LINK_CHOICES)),
            F("measure", "measure", "Bar measure", C, choices=inverse(ct.MEASURE_CHOICES)),
            F("sweep", "sweep_var", "Sweep over", C, choices=inverse(ct.SWEEP_CHOICES)),
            F("ctrl", "ctrl_kind", "Controller", C, choices={k: k for k in pr.CONTROLLER_KINDS}),
            F("pss", "pss_signal", "PSS input", C, choices=inverse(ct.PSS_CHOICES)),
            F("design", "ll_design", "Lead-lag design", C, choices=inverse(ct.DESIGN_CHOICES)),
            F("in", "ctrl_input", "Input (actuator)", C, choices=_signals(om.CANDIDATE_INPUTS)),
            F("out", "ctrl_output", "Output (measured)", C, choices=_signals(om.OUTPUTS)),
            F("zeta", "zeta", "Design target ζ", "float", 0.01, 0.9),     # the number box's range
            F("dist", "dist", "Disturbance", C, choices=dict(pr.DISTURBANCES)),
            F("model", "sim_model", "Model", C, choices=inverse(ct.SIM_MODELS)),
            F("dpm", "dPm", "ΔPm at 0 s (pu)", "float", -1.0, 1.0),
            F("fault", "fault_loc", "Fault location", C, choices=inverse(ct.FAULT_CHOICES)),
            F("tf", "fault_t", "Fault at (s)", "float", 0.0, 300.0),      # the number box's range
            F("cycles", "fault_cycles", "Fault duration (cycles)", "float", 0.0, 50.0, lo_open=True),
            F("tend", "t_end", "Simulated time (s)", "float", 0.0, 300.0, lo_open=True))


FIELDS: tuple[Field, ...] = _fields()
"""Every setting, in the order of the control panel (and of a query)."""
BY_KEY = {f.key: f for f in FIELDS}
BY_ATTR = {f.attr: f for f in FIELDS}


_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def parse_text(f: Field, text: str) -> Any:
    """Parse one query value (raises ``ValueError`` with the problem sentence)."""
    if f.kind == "float":
        if text.strip().lower().lstrip("+-") in ("nan", "inf", "infinity"):
            return math.nan
        if not _NUMBER.fullmatch(text):
            raise ValueError(f"{f.key}={text} (“{f.label}”) is not a number; it takes "
                             f"{f.allowed()}.")
        return float(text)            # 1e999 -> inf: the range check says "not finite"
    if f.kind == "bool":
        return {"1": True, "0": False, "true": True, "false": False}.get(text.lower(), text)
    return text
