"""The dashboard's control panel: a dataclass of handles, one builder, plain reads.

:func:`build_controls` makes every input element of one browser's side panel
and returns them as :class:`Controls`. The ``read_*`` functions turn the
handles into plain, immutable values (:class:`~owpp_dash.pipeline.analysis.DashInputs`,
:class:`Display`, :class:`~owpp_dash.pipeline.runs.DisturbanceSpec`,
:class:`~owpp_dash.pipeline.runs.ControllerSpec`); nothing outside the session's
callbacks reads a handle, and the workers only ever see these values.

Number fields are text boxes read on the server (:class:`NumberField`,
:mod:`owpp_dash.controls.number_input`): a text is the number it spells or it is
refused, with a sentence under the field, and the last valid value stays in
force. Write a number into one with :func:`set_number`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import viser

import owpp_model as om
from owpp_dash.content import names, texts
from owpp_dash.controls.number_field import NUMBER_FIELDS, T_END_MAX, NumberField, set_number
from owpp_dash.controls.number_field import add_number_field as _number
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr

__all__ = [
    "Controls", "Display", "build_controls", "build_header", "read_inputs", "read_display",
    "read_disturbance", "read_controller", "analysis_handles",
    "SLIDERS", "MEASURE_CHOICES", "FRAME_CHOICES", "TARGET_CHOICES", "WIND_CHOICES",
    "SWEEP_CHOICES", "SWEEP_TITLES", "SIM_MODELS", "FAULT_CHOICES", "DIST_KEYS", "PSS_CHOICES",
    "DESIGN_CHOICES", "RUN_BUTTONS", "DETAIL_TABS", "NUMBER_FIELDS", "NumberField", "set_number",
    "T_END_MAX",
]

MEASURE_CHOICES: dict[str, pa.MeasureKind] = {
    "PBH σ_min (paper)": "paper",
    "Scale-aware (eigenvector angle)": "geometric",
    "Residue |R| with the chosen pair": "residue",
}
FRAME_CHOICES = {"rotor d-q frame (paper)": "machine", "infinite-bus frame": "network",
                 "vector control (PLL, current loop)": "vector"}
"""The converter models: the paper's two open-loop angle references and the vector-controlled
inverter (``DashInputs.converter_frame``; docs/model.md)."""
TARGET_CHOICES = {"hold PCC voltage |Vm| = 1": "pcc_voltage", "unity power factor": "unity_pf"}
WIND_CHOICES = {"constant power (paper)": "constant_power",
                "voltage-dependent (const. impedance)": "constant_impedance"}
DC_LINK_CHOICES = {"Cdc = 1 s (paper, slow)": "paper",
                   "Cdc = 1/ω0 = 3.2 ms (base admittance)": "base admittance"}
"""The two readings of the paper's Cdc = 1 pu (owpp_model.DC_LINK_PRESETS, docs/model.md)."""
SWEEP_CHOICES = {"wind power Pw": "Pw", "wind reactive power Qw": "Qw", "SG loading P": "P"}
SWEEP_TITLES = {v: k + " (pu)" for k, v in SWEEP_CHOICES.items()}
"""Axis title of each swept variable."""
SIM_MODELS = {"nonlinear (full model)": "nonlinear", "linear (small-signal)": "linear"}
FAULT_CHOICES = {"infinite bus end of the line": "infinite_bus", "PCC": "pcc", "no fault": "none"}
DIST_KEYS = {label: key for key, label in pr.DISTURBANCES.items()}
PSS_CHOICES = {label: key for key, label in pr.PSS_SIGNALS.items()}
DESIGN_CHOICES = {label: key for key, label in pr.LEAD_LAG_DESIGNS.items()}
DETAIL_TABS = ("Controller", "Disturbance", "Model", "Diagram", "Export")
"""The tabs below the main controls, in order (no icons: the five fit one row)."""
RUN_BUTTONS = ("Run", "Compare all", "Stop")
"""Run the chosen controller; run none / PSS / lead-lag / neural; stop."""

SLIDERS = {
    # name: (label, min, max, step, hint)
    "Pw": ("Pw wind P (pu)", 0.0, 1.6, 0.01, "Active power of the offshore wind farm"),
    "Qw": ("Qw wind Q (pu)", -0.6, 0.8, 0.01, "Reactive power of the offshore wind farm"),
    "P": ("P SG loading (pu)", 0.0, 1.5, 0.01, "Active power of the synchronous generator"),
    "Vt": ("Vt SG voltage (pu)", 0.9, 1.1, 0.005, "Terminal voltage of the generator"),
}


@dataclass
class Controls:
    """Every input element of one browser's control panel (viser handles)."""

    status: viser.GuiMarkdownHandle
    preset: viser.GuiButtonGroupHandle
    sliders: dict[str, viser.GuiSliderHandle[float]]
    hvdc: viser.GuiCheckboxHandle
    frame: viser.GuiDropdownHandle[str]
    target: viser.GuiDropdownHandle[str]
    wind: viser.GuiDropdownHandle[str]
    ceiling: viser.GuiCheckboxHandle
    current_limit: viser.GuiCheckboxHandle
    KA: viser.GuiTextHandle
    D: viser.GuiTextHandle
    X3: viser.GuiTextHandle
    dc_link: viser.GuiDropdownHandle[str]
    measure: viser.GuiDropdownHandle[str]
    sweep_var: viser.GuiDropdownHandle[str]
    ctrl_kind: viser.GuiDropdownHandle[str]
    ctrl_input: viser.GuiDropdownHandle[str]
    ctrl_output: viser.GuiDropdownHandle[str]
    pss_signal: viser.GuiDropdownHandle[str]
    ll_design: viser.GuiDropdownHandle[str]
    best_pair: viser.GuiButtonHandle
    pair_md: viser.GuiMarkdownHandle
    zeta: viser.GuiTextHandle
    ctrl_md: viser.GuiMarkdownHandle
    dist: viser.GuiDropdownHandle[str]
    sim_model: viser.GuiDropdownHandle[str]
    dPm: viser.GuiTextHandle
    fault_loc: viser.GuiDropdownHandle[str]
    fault_t: viser.GuiTextHandle
    fault_cycles: viser.GuiTextHandle
    t_end: viser.GuiTextHandle
    run_group: viser.GuiButtonGroupHandle
    progress: viser.GuiProgressBarHandle
    run_status: viser.GuiMarkdownHandle
    playback: Any
    export_button: viser.GuiButtonHandle
    diagram_large: viser.GuiCheckboxHandle
    dist_md: viser.GuiMarkdownHandle
    tabs: dict[str, Any]
    """The detail tabs by name (:data:`DETAIL_TABS`), for content placed by others."""
    numbers: dict[str, NumberField]
    """The number fields by Controls field name (:data:`NUMBER_FIELDS`); their text handles
    are also the attributes of the same name."""
    feasible_md: viser.GuiMarkdownHandle
    """The line under the operating-point sliders: where each is feasible here."""

    @property
    def custom_disturbance(self) -> tuple[Any, ...]:
        """What is shown only for the custom disturbance (``.visible`` of each is set)."""
        n = self.numbers
        return (n["dPm"], self.fault_loc, n["fault_t"], n["fault_cycles"], n["t_end"])


@dataclass(frozen=True)
class Display:
    """How the analysis is shown (plain values read from the controls).

    Attributes
    ----------
    measure_label : str
        The chosen entry of :data:`MEASURE_CHOICES`.
    kind : {"paper", "geometric", "residue"}
    sweep_var : {"Pw", "Qw", "P"}
    pair_input, pair_output : str
        The controller's pair (used by the residue measure).
    controller : ControllerSpec
        The chosen controller (its design and the actuator's headroom are shown).
    """

    measure_label: str = next(iter(MEASURE_CHOICES))
    kind: pa.MeasureKind = "paper"
    sweep_var: str = "Pw"
    pair_input: str = "M2"
    pair_output: str = "delta"
    controller: pr.ControllerSpec = pr.ControllerSpec()

    def sweep_key(self) -> tuple[str, str, str, str]:
        """What the sweep depends on besides the inputs."""
        return (self.sweep_var, self.kind, self.pair_input, self.pair_output)


def _theme(gui: viser.GuiApi) -> None:
    gui.configure_theme(show_share_button=False, show_logo=False, control_width="large",
                        brand_color=(43, 108, 176))
    gui.set_panel_label("OWPP damping lab")
    gui.main_panel.dock_left()
    gui.main_panel.set_width(360)


def _operating_point(gui: viser.GuiApi) -> dict[str, Any]:
    h: dict[str, Any] = {}
    with gui.add_folder("Operating point"):
        h["preset"] = gui.add_button_group("Table 1 preset", ("light", "heavy"),
                                           hint="Paper Table 1: light Pw=0.9, Qw=0.1; "
                                                "heavy Pw=1.2, Qw=0.4")
        d = pa.DashInputs()
        h["sliders"] = {name: gui.add_slider(label, lo, hi, step, float(getattr(d, name)),
                                             hint=hint)
                        for name, (label, lo, hi, step, hint) in SLIDERS.items()}
        h["feasible_md"] = gui.add_markdown("")
    return h


def _run(gui: viser.GuiApi) -> dict[str, Any]:
    """The controller choice, the disturbance and Run / Compare, always in view."""
    h: dict[str, Any] = {}
    with gui.add_folder("Simulation"):
        h["ctrl_kind"] = gui.add_dropdown("Controller", pr.CONTROLLER_KINDS,
                                          initial_value="lead-lag",
                                          hint="none, a conventional PSS on Upss, a lead-lag or "
                                               "the neural controller on the pair chosen under "
                                               "the Controller tab below")
        h["dist"] = gui.add_dropdown("Disturbance", tuple(pr.DISTURBANCES.values()))
        h["run_group"] = gui.add_button_group("Run", RUN_BUTTONS)
        h["diagram_large"] = gui.add_checkbox(
            "Large 3D diagram", False,
            hint="Fold the results panel away so the 3D diagram takes the centre of the "
                 "screen (for a projector); untick to bring the results back")
        h["progress"] = gui.add_progress_bar(0.0, animated=False)
        h["run_status"] = gui.add_markdown("_No simulation yet: choose a controller and a "
                                           "disturbance, then Run._")
    return h


def _controller_tab(gui: viser.GuiApi) -> dict[str, Any]:
    h: dict[str, Any] = {}
    h["pss_signal"] = gui.add_dropdown("PSS input", tuple(PSS_CHOICES),
                                       hint="The PSS acts on Upss from speed or power")
    h["ll_design"] = gui.add_dropdown("Lead-lag design", tuple(DESIGN_CHOICES))
    # display names (δ2, P HVDC); read_controller maps them back to the keys
    h["ctrl_input"] = gui.add_dropdown("Input (actuator)",
                                       tuple(names.display(n) for n in om.CANDIDATE_INPUTS),
                                       initial_value=names.display("M2"))
    h["ctrl_output"] = gui.add_dropdown("Output (measured)",
                                        tuple(names.display(n) for n in om.OUTPUTS),
                                        initial_value=names.display("delta"))
    h["best_pair"] = gui.add_button("Best pair (design, simulate, rank)",
                                    icon=viser.Icon.TROPHY,
                                    hint="Designs a controller for each pair that can act, "
                                         "runs it on the chosen disturbance and picks the "
                                         "one that does best (1-2 s)")
    h["pair_md"] = gui.add_markdown("")
    h["numbers"] = {"zeta": _number(gui, "zeta")}
    h["ctrl_md"] = gui.add_markdown("")
    return h


def _disturbance_tab(gui: viser.GuiApi) -> dict[str, Any]:
    h: dict[str, Any] = {}
    h["sim_model"] = gui.add_dropdown("Model", tuple(SIM_MODELS))
    gui.add_markdown(texts.TEACH_SIM_MODEL)       # linear vs nonlinear, beside the choice
    n = {"dPm": _number(gui, "dPm", visible=False)}
    h["fault_loc"] = gui.add_dropdown("Fault location", tuple(FAULT_CHOICES), visible=False)
    n.update({k: _number(gui, k, visible=False) for k in ("fault_t", "fault_cycles", "t_end")})
    h["numbers"] = n
    h["dist_md"] = gui.add_markdown(texts.TEACH_DISTURBANCE_TAB)
    gui.add_markdown(texts.RESOURCE_LIMITS)       # the per-browser caps (docs/architecture.md)
    return h


def _model_tab(gui: viser.GuiApi) -> dict[str, Any]:
    h: dict[str, Any] = {}
    h["hvdc"] = gui.add_checkbox("HVDC link + wind farm", True,
                                 hint="Off: the classical single machine on an infinite bus")
    h["frame"] = gui.add_dropdown("Converter model", tuple(FRAME_CHOICES),
                                  hint="How the inverter is controlled (see the text below)")
    gui.add_markdown(texts.TEACH_CONVERTER_MODEL)
    h["target"] = gui.add_dropdown("Inverter target", tuple(TARGET_CHOICES))
    h["wind"] = gui.add_dropdown("Wind farm model", tuple(WIND_CHOICES))
    h["numbers"] = {k: _number(gui, k) for k in ("KA", "D", "X3")}
    h["ceiling"] = gui.add_checkbox("Exciter ceiling", False, hint=texts.EXCITER_CEILING_HINT)
    h["current_limit"] = gui.add_checkbox("Converter current limit", False,
                                          hint=texts.CURRENT_LIMIT_HINT)
    h["dc_link"] = gui.add_dropdown("DC-link capacitance", tuple(DC_LINK_CHOICES),
                                    hint="Two readings of the paper's Cdc = 1 pu (docs/model.md)")
    h["measure"] = gui.add_dropdown("Bar measure", tuple(MEASURE_CHOICES))
    h["sweep_var"] = gui.add_dropdown("Sweep over", tuple(SWEEP_CHOICES))
    return h


def _detail_tabs(gui: viser.GuiApi, add_playback: Any) -> dict[str, Any]:
    """The settings a class changes less often, in tabs (keyboard-reachable, unlike folds)."""
    group = gui.add_tab_group()
    tabs = {name: group.add_tab(name) for name in DETAIL_TABS}
    h: dict[str, Any] = {"tabs": tabs}
    numbers: dict[str, NumberField] = {}
    for tab, build in (("Controller", _controller_tab), ("Disturbance", _disturbance_tab),
                       ("Model", _model_tab)):
        with tabs[tab]:
            part = build(gui)
        numbers.update(part.pop("numbers"))
        h.update(part)
    h["numbers"] = numbers
    h.update({k: f.handle for k, f in numbers.items()})
    h["playback"] = add_playback(gui, tabs["Diagram"])
    with tabs["Export"]:
        h["export_button"] = gui.add_button("Download results (zip)", icon=viser.Icon.DOWNLOAD,
                                            hint="CSV/JSON of the analysis and runs, plus the "
                                                 "figures as HTML")
    return h


def build_header(gui: viser.GuiApi) -> viser.GuiMarkdownHandle:
    """The control panel's theme, place and first line: the status of the analysis.

    Sent with the first picture of a page (:mod:`owpp_dash.page.first_paint`),
    before :func:`build_controls` adds the controls below it.

    Returns
    -------
    viser.GuiMarkdownHandle
        The status line (``Controls.status``).
    """
    _theme(gui)
    return gui.add_markdown("_Computing…_")


def build_controls(gui: viser.GuiApi, add_playback: Any,
                   status: viser.GuiMarkdownHandle) -> Controls:
    """Build one browser's control panel (left dock) below its status line.

    The operating point, the controller choice, the disturbance and Run /
    Compare come first and fit above the fold of a 1280×720 projector; the
    rest sits in tabs below them (:data:`DETAIL_TABS`).

    Parameters
    ----------
    gui : viser.GuiApi
        ``client.gui`` of the connection.
    add_playback : callable
        ``add_playback(gui, container)`` adds the 3D diagram's playback
        controls into a container and returns their handle(s).
    status : viser.GuiMarkdownHandle
        The status line made by :func:`build_header`.

    Returns
    -------
    Controls
    """
    h = {**_operating_point(gui), **_run(gui), **_detail_tabs(gui, add_playback)}
    return Controls(status=status, **h)


def analysis_handles(c: Controls) -> tuple[Any, ...]:
    """The inputs whose change means a new analysis (each has ``on_update``).

    The number fields are :class:`NumberField` objects: their ``on_update``
    fires only for a valid text, so a refused text recomputes nothing.
    """
    n = c.numbers
    return (*c.sliders.values(), c.hvdc, c.frame, c.target, c.wind, n["KA"], n["D"], n["X3"],
            c.ceiling, c.current_limit, c.dc_link, c.measure, c.sweep_var, c.ctrl_input,
            c.ctrl_output, c.ctrl_kind, c.pss_signal, c.ll_design, n["zeta"])


def read_inputs(c: Controls) -> pa.DashInputs:
    """Snapshot of the controls that affect the analysis (the number fields' values in force)."""
    s = c.sliders
    return pa.DashInputs(
        Pw=float(s["Pw"].value), Qw=float(s["Qw"].value), P=float(s["P"].value),
        Vt=float(s["Vt"].value), hvdc=bool(c.hvdc.value),
        converter_frame=FRAME_CHOICES[c.frame.value],
        inverter_target=TARGET_CHOICES[c.target.value],
        wind_model=WIND_CHOICES[c.wind.value],
        KA=c.numbers["KA"].current(), D=c.numbers["D"].current(),
        X3=c.numbers["X3"].current(),
        dc_link=DC_LINK_CHOICES[c.dc_link.value], exciter_ceiling=bool(c.ceiling.value),
        current_limit=bool(c.current_limit.value))


def read_display(c: Controls) -> Display:
    """Snapshot of how the analysis is shown."""
    return Display(measure_label=c.measure.value, kind=MEASURE_CHOICES[c.measure.value],
                   sweep_var=SWEEP_CHOICES[c.sweep_var.value],
                   pair_input=names.key(c.ctrl_input.value),
                   pair_output=names.key(c.ctrl_output.value),
                   controller=read_controller(c))


def read_disturbance(c: Controls) -> pr.DisturbanceSpec:
    """Snapshot of the disturbance controls (the number fields' values in force)."""
    n = c.numbers
    return pr.DisturbanceSpec(
        preset=DIST_KEYS[c.dist.value], dPm=n["dPm"].current(),
        fault_location=FAULT_CHOICES[c.fault_loc.value],
        fault_t=n["fault_t"].current(), fault_cycles=n["fault_cycles"].current(),
        t_end=n["t_end"].current(), model=SIM_MODELS[c.sim_model.value])


def read_controller(c: Controls, kind: str | None = None) -> pr.ControllerSpec:
    """Snapshot of the controller controls (``kind`` overrides the dropdown).

    A PSS acts on Upss from the chosen PSS input; the lead-lag and the neural
    controller on the chosen pair.
    """
    kind = kind or c.ctrl_kind.value
    inp, out = names.key(c.ctrl_input.value), names.key(c.ctrl_output.value)
    if kind == "PSS":
        inp, out = "Upss", PSS_CHOICES[c.pss_signal.value]
    return pr.ControllerSpec(kind=kind, input=inp, output=out, zeta=c.numbers["zeta"].current(),
                             design=DESIGN_CHOICES[c.ll_design.value])
