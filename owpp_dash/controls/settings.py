"""The dashboard's whole state as plain values, a link (URL query) and a small JSON file.

:class:`DashSettings` holds every control a person sets (operating point,
model options, advanced parameters, analysis display, damping controller,
disturbance) as plain model keys and numbers, with the controls' defaults.
:func:`to_query` / :func:`from_query` turn it into a short URL query (only the
values that differ from the defaults, short stable keys such as ``pw``,
``ctrl``, ``in``, ``dist``; floats written so that they read back exactly) and
back; :func:`to_json` / :func:`from_json` into a JSON document with
``"format": "owpp-dash-settings"`` and ``"version": 1`` (every value) and back.
:func:`settings_from_controls` reads a session's handles, :func:`apply_settings`
sets them (as a person would; the session then runs its analysis).

Validation collects every problem of a link or a file in one
:class:`SettingsError` (a ``ValueError``) whose message is sentences for a
person: each names the key, the value given and what is allowed (the slider's
range, the dropdown's options, the model's limit). Nothing is applied when
anything is wrong. Two rules beyond one value: the HVDC-only inputs and
outputs (M1, δ1, M2, δ2, Pw, Qw; V1, Vdc, P HVDC, Q HVDC) need ``hvdc=1``;
and, as the page does when the link is switched off, a link that switches
``hvdc`` off without naming the controller input gets the one input the
model then has (Upss).

The keys, labels, ranges and options are the table
:data:`owpp_dash.controls.settings_fields.FIELDS`. This module uses no viser: it reads
and writes the handles' ``.value`` only; the choice tables (labels -> keys)
come from :mod:`owpp_dash.controls.panel`.
"""

from __future__ import annotations

import functools
import json
import urllib.parse
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import owpp_model as om
from owpp_dash.content import names
from owpp_dash.controls import panel as ct
from owpp_dash.controls import settings_fields as sf
from owpp_dash.controls.number_field import set_number
from owpp_dash.controls.settings_fields import FIELDS, Field, SettingsError
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr

__all__ = ["DashSettings", "SettingsError", "Field", "FIELDS", "FORMAT", "VERSION",
           "settings_from_controls", "apply_settings", "apply_values", "control_values",
           "settings_handles", "to_query", "from_query", "to_json", "from_json", "from_mapping"]

FORMAT = "owpp-dash-settings"
"""The ``"format"`` of a settings file."""
VERSION = 1
"""The settings file version this dashboard writes and reads."""

_IN = pa.DashInputs()
_DIST = pr.DisturbanceSpec()
_CTRL = pr.ControllerSpec()


def _first(choices: Mapping[str, str]) -> str:
    return next(iter(choices.values()))


@dataclass(frozen=True)
class DashSettings:
    """Every value a person sets on the dashboard; the defaults are the page's.

    Attribute names are the :class:`owpp_dash.controls.panel.Controls` field names
    (the four sliders by their key); values are model keys, not labels.
    Construction checks every value (:class:`SettingsError`).

    Attributes
    ----------
    Pw, Qw, P, Vt : float
        Wind-farm P and Q, SG loading, SG terminal voltage, pu.
    hvdc : bool
    frame, target, wind : str
        Converter-angle frame, inverter target, wind-farm model (model keys).
    KA, D, X3 : float
        Exciter gain, SG damping, line reactance, pu.
    ceiling : bool
        The exciter ceiling on (nonlinear runs).
    current_limit : bool
        The vector-controlled inverter's current limit on (nonlinear runs).
    dc_link : str
        A key of ``owpp_model.DC_LINK_PRESETS``.
    measure, sweep_var : str
        Analysis display: measure kind, swept variable.
    ctrl_kind, pss_signal, ll_design, ctrl_input, ctrl_output : str
        Controller kind, PSS input signal, lead-lag design, pair (signal keys).
    zeta : float
        Design target damping ratio.
    dist, sim_model, fault_loc : str
        Disturbance preset, simulated model, custom fault location.
    dPm, fault_t, fault_cycles, t_end : float
        Custom ΔPm (pu), fault time (s), fault duration (cycles), simulated time (s).
    """

    Pw: float = _IN.Pw
    Qw: float = _IN.Qw
    P: float = _IN.P
    Vt: float = _IN.Vt
    hvdc: bool = _IN.hvdc
    frame: str = _IN.converter_frame
    target: str = _IN.inverter_target
    wind: str = _IN.wind_model
    KA: float = _IN.KA
    D: float = _IN.D
    X3: float = _IN.X3
    ceiling: bool = _IN.exciter_ceiling
    current_limit: bool = _IN.current_limit
    dc_link: str = _IN.dc_link
    measure: str = _first(ct.MEASURE_CHOICES)
    sweep_var: str = _first(ct.SWEEP_CHOICES)
    ctrl_kind: str = "lead-lag"           # the page opens with the lead-lag controller
    pss_signal: str = _first(ct.PSS_CHOICES)
    ll_design: str = _CTRL.design
    ctrl_input: str = _CTRL.input
    ctrl_output: str = _CTRL.output
    zeta: float = _CTRL.zeta
    dist: str = _DIST.preset
    sim_model: str = _DIST.model
    dPm: float = _DIST.dPm
    fault_loc: str = _DIST.fault_location
    fault_t: float = _DIST.fault_t
    fault_cycles: float = _DIST.fault_cycles
    t_end: float = _DIST.t_end

    def __post_init__(self) -> None:
        problems = [p for f in FIELDS if (p := f.problem(getattr(self, f.attr))) is not None]
        problems += _pair_problems(self)
        if problems:
            raise SettingsError(problems)


_NO_HVDC = om.ModelOptions(hvdc=False)


def _offered(attr: str, value: str) -> str:
    """The pair entry the page shows without HVDC: ``value`` if the model has it, else the first.

    This is what the page does when the link is switched off: it offers only
    the inputs and outputs the model then has and moves the dropdown to the
    first (Upss; δ).
    """
    have = _NO_HVDC.inputs() if attr == "ctrl_input" else _NO_HVDC.outputs()
    return value if value in have else next(v for v in sf.BY_ATTR[attr].choices if v in have)


def _pair_problems(s: DashSettings) -> list[str]:
    """The HVDC-only input or output named while ``hvdc`` is off."""
    if s.hvdc:
        return []
    out = []
    for key, value, have in (("in", s.ctrl_input, _NO_HVDC.inputs()),
                             ("out", s.ctrl_output, _NO_HVDC.outputs())):
        if value in sf.BY_KEY[key].choices and value not in have:
            ok = [v for v in sf.BY_KEY[key].choices if v in have]
            out.append(f"{key}={value}, {names.describe(value)}, needs the HVDC link, which "
                       f"hvdc=0 switches off; without it “{sf.BY_KEY[key].label}” takes "
                       + sf.options({v: sf.BY_KEY[key].choices[v] for v in ok}) + ".")
    return out


# ------------------------------------------------------------- codecs
@functools.cache
def _defaults() -> DashSettings:
    return DashSettings()


def to_query(s: DashSettings) -> str:
    """The URL query (no ``?``) of the values of ``s`` that differ from the defaults."""
    d = _defaults()
    parts = [f"{f.key}={urllib.parse.quote(f.fmt(getattr(s, f.attr)), safe='-._~')}"
             for f in FIELDS if getattr(s, f.attr) != getattr(d, f.attr)]
    return "&".join(parts)


def from_query(query: str) -> DashSettings:
    """The settings of a URL query (with or without the leading ``?``); missing keys default.

    Raises
    ------
    SettingsError
        Listing every unknown key, repeated key, malformed, non-finite or
        out-of-range number and unknown option (nothing is applied).
    """
    values: dict[str, Any] = {}
    problems: list[str] = []
    for part in query.lstrip("?").split("&"):
        if not part:
            continue
        key, eq, raw = part.partition("=")
        key, text = urllib.parse.unquote_plus(key), urllib.parse.unquote_plus(raw)
        f = sf.BY_KEY.get(key)
        if f is None:
            problems.append(f"“{key}” is not a setting; the settings are "
                            + ", ".join(sf.BY_KEY) + ".")
        elif not eq or not text:
            problems.append(f"{key} has no value; it takes {f.allowed()}.")
        elif f.attr in values:
            problems.append(f"{key} is given twice; give it once.")
        else:
            try:
                values[f.attr] = sf.parse_text(f, text)
            except ValueError as exc:
                problems.append(str(exc))
                values[f.attr] = None
                continue
            if (p := f.problem(values[f.attr], text)) is not None:
                problems.append(p)
    return _build(values, problems, "The link's settings were")


def _build(values: dict[str, Any], problems: list[str], what: str) -> DashSettings:
    """The settings of the checked ``values`` (or raise, listing every problem)."""
    if problems:
        raise SettingsError(problems, what)
    given = dict(values)
    if given.get("hvdc") is False and "ctrl_input" not in given:
        given["ctrl_input"] = _offered("ctrl_input", DashSettings.ctrl_input)
    try:
        return DashSettings(**given)
    except SettingsError as exc:          # the pair rule
        raise SettingsError(exc.problems, what) from None


def to_json(s: DashSettings) -> str:
    """A settings file: ``{"format", "version", "settings": {key: value}}`` with every value."""
    doc = {"format": FORMAT, "version": VERSION,
           "settings": {f.key: getattr(s, f.attr) for f in FIELDS}}
    return json.dumps(doc, indent=1, ensure_ascii=False) + "\n"


def from_json(text: str | bytes) -> DashSettings:
    """The settings of a file written by :func:`to_json` (keys left out default).

    Raises
    ------
    SettingsError
        For text that is not JSON, another format or version, or any
        problem :func:`from_query` would report (nothing is applied).
    """
    what = "The settings file was"
    try:
        doc = json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SettingsError([f"The file is not JSON ({exc})."], what) from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise SettingsError([f"The file is not an owpp-dash settings file: it needs "
                             f"\"format\": \"{FORMAT}\"."], what)
    if doc.get("version") != VERSION:
        raise SettingsError([f"version={doc.get('version')!r} is not a settings version this "
                             f"dashboard reads; it reads version {VERSION}."], what)
    if not isinstance(doc.get("settings"), dict):
        raise SettingsError(["The file has no \"settings\" object."], what)
    return from_mapping(doc["settings"], what)


def from_mapping(m: Mapping[str, Any], what: str = "These settings were") -> DashSettings:
    """The settings of ``{key: typed value}`` (the JSON file's ``"settings"``)."""
    problems = [f"“{k}” is not a setting; the settings are " + ", ".join(sf.BY_KEY) + "."
                for k in m if k not in sf.BY_KEY]
    values: dict[str, Any] = {}
    for k, v in m.items():
        if k in sf.BY_KEY:
            f = sf.BY_KEY[k]
            if type(v) is int:              # JSON 1 for on, 2 for 2.0
                v = (bool(v) if v in (0, 1) else v) if f.kind == "bool" else float(v)
            values[f.attr] = v
            if (p := f.problem(v, json.dumps(m[k], ensure_ascii=False))) is not None:
                problems.append(p)
    return _build(values, problems, what)


# ------------------------------------------------------------- handles
def control_values(s: DashSettings) -> dict[str, Any]:
    """The value (label, for a dropdown) each control takes for ``s``, by Controls field.

    Sliders appear as ``"slider:Pw"`` etc., as in
    :func:`owpp_dash.views.lesson_view.setup_values`.
    """
    out: dict[str, Any] = {}
    for f in FIELDS:
        v = getattr(s, f.attr)
        if f.kind == "choice":
            v = f.choices[v]                          # the dropdown shows the label
        out[f"slider:{f.attr}" if f.slider else f.attr] = v
    return out


def apply_values(c: ct.Controls, values: Mapping[str, Any]) -> None:
    """Set control handles from ``{field or "slider:Pw": value}`` (sliders clipped to range)."""
    numbers = getattr(c, "numbers", {})
    for name, value in values.items():
        if name.startswith("slider:"):
            sl = c.sliders[name.split(":", 1)[1]]
            sl.value = float(min(max(value, sl.min), sl.max))
        elif name in numbers:                 # a number box is a text box: canonical text
            set_number(numbers[name].handle, float(value))
        else:
            getattr(c, name).value = value


def apply_settings(c: ct.Controls, s: DashSettings) -> None:
    """Put ``s`` into the control handles, as a person would (no analysis is requested here)."""
    apply_values(c, control_values(s))
    for h in c.custom_disturbance:
        h.visible = s.dist == "custom"


_KEY_OF_LABEL = {f.attr: sf.inverse(f.choices) for f in FIELDS if f.kind == "choice"}


def settings_handles(c: ct.Controls) -> tuple[Any, ...]:
    """The handles :class:`DashSettings` reads (their change changes the settings)."""
    return tuple(c.sliders[f.attr] if f.slider else getattr(c, f.attr) for f in FIELDS)


def settings_from_controls(c: ct.Controls) -> DashSettings:
    """Read the settings from a session's controls.

    Just after HVDC is switched off, until the analysis has narrowed the
    pair dropdowns, an HVDC-only input or output is read as the entry the page
    is about to show (:func:`_offered`).

    Raises
    ------
    SettingsError
        If a control holds a value the settings do not allow (e.g. a number
        box typed out of range): the link then cannot reproduce the page.
    """
    values: dict[str, Any] = {}
    numbers = getattr(c, "numbers", {})
    for f, h in zip(FIELDS, settings_handles(c), strict=True):
        v = h.value
        if f.attr in numbers:                 # the box's last valid number, not its text
            v = numbers[f.attr].current()
        elif f.kind == "float":
            v = float(v)
        elif f.kind == "bool":
            v = bool(v)
        else:
            v = _KEY_OF_LABEL[f.attr][v]
        values[f.attr] = v
    if not values["hvdc"]:
        for attr in ("ctrl_input", "ctrl_output"):
            values[attr] = _offered(attr, values[attr])
    return DashSettings(**values)
