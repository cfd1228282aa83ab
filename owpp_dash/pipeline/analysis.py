"""From the dashboard's control values to the small-signal analysis (pure functions).

Nothing here knows about viser or threads. :class:`DashInputs` is an immutable
snapshot of every control that affects the small-signal analysis;
:func:`analyse` turns it into an :class:`Analysis` (operating point, linear
model, modes, measures, ranking) or an :class:`Infeasible` that names the
limit, by calling ``owpp_model`` only. :class:`WarmStart` remembers the last
valid operating point of one session so that the next solve can start from it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

import owpp_model as om
from owpp_dash.content.messages import user_message
from owpp_model.analysis.selection import PairRanking, PBHMeasures, pbh_measures, rank_pairs
from owpp_model.analysis.sweep import sweep as om_sweep

CURRENT_LIMIT_PU = om.model.options.CURRENT_LIMIT_EXAMPLE
"""The inverter current limit the page offers, pu (the converter rated like the wind farm,
``owpp_model.model.options.CURRENT_LIMIT_EXAMPLE``; docs/model.md, "Current limit")."""

__all__ = [
    "DashInputs", "Analysis", "Infeasible", "WarmStart", "analyse", "PRESETS",
    "MeasureKind", "bar_values", "dominant_labels", "operating_point_summary", "sweep",
]

MeasureKind = Literal["paper", "geometric", "residue"]

PRESETS: dict[str, om.OperatingConditions] = {
    "light": om.LIGHT,
    "heavy": om.HEAVY,
}
"""Table 1 of the paper: light (Pw = 0.9, Qw = 0.1) and heavy (Pw = 1.2,
Qw = 0.4); the SG loading and Vt are ``owpp_model``'s choices."""


@dataclass(frozen=True)
class DashInputs:
    """Every control of the dashboard that changes the small-signal analysis.

    Attributes
    ----------
    Pw, Qw : float
        Wind-farm active and reactive power, pu.
    P : float
        SG active power, pu.
    Vt : float
        SG terminal voltage, pu.
    hvdc : bool
        VSC-HVDC link and wind farm connected.
    converter_frame : {"machine", "network", "vector"}
        The converter model: the paper's open-loop inverter with its angle held in the
        rotor frame (``machine``) or from the infinite bus (``network``), or the
        vector-controlled inverter (``vector``: PLL, current loop, DC- and AC-voltage PI;
        ``ModelOptions.converter_control``). Without the HVDC link there is no converter.
    current_limit : bool
        The vector-controlled inverter's current limited to :data:`CURRENT_LIMIT_PU`
        (reactive current first) in the nonlinear simulations; ignored otherwise.
    inverter_target : {"pcc_voltage", "unity_pf"}
        What fixes the inverter's modulation at the operating point.
    wind_model : {"constant_power", "constant_impedance"}
        Wind-farm injection model.
    KA : float
        Exciter gain, pu/pu (0: manual excitation, the field voltage held constant).
    exciter_ceiling : bool
        The exciter's field voltage limited to
        :data:`owpp_model.model.options.EXCITER_CEILING_EXAMPLE` in the nonlinear
        simulations (the small-signal analysis is the unlimited one).
    D : float
        SG damping coefficient, pu.
    X3 : float
        Line reactance PCC -> infinite bus, pu.
    dc_link : str
        A key of ``owpp_model.DC_LINK_PRESETS`` (the DC-link capacitance Cdc).
    """

    Pw: float = om.LIGHT.Pw
    Qw: float = om.LIGHT.Qw
    P: float = om.LIGHT.P
    Vt: float = om.LIGHT.Vt
    hvdc: bool = True
    converter_frame: str = "machine"
    inverter_target: str = "pcc_voltage"
    wind_model: str = "constant_power"
    KA: float = om.SystemParams().KA
    D: float = om.SystemParams().D
    X3: float = om.SystemParams().X3
    dc_link: str = "paper"
    exciter_ceiling: bool = False
    current_limit: bool = False

    def params(self) -> om.SystemParams:
        """The system parameters (paper defaults with KA, D, X3 and Cdc replaced).

        Raises
        ------
        ValueError
            If a parameter is out of its range (message names it).
        """
        if self.dc_link not in om.DC_LINK_PRESETS:
            raise ValueError(f"unknown DC-link preset {self.dc_link!r}; choose one of "
                             f"{tuple(om.DC_LINK_PRESETS)}")
        return dataclasses.replace(om.SystemParams(), KA=float(self.KA), D=float(self.D),
                                   X3=float(self.X3), Cdc=om.DC_LINK_PRESETS[self.dc_link])

    def options(self) -> om.ModelOptions:
        """The model options (raises ``ValueError`` for an unknown choice)."""
        lo, hi = om.model.options.EXCITER_CEILING_EXAMPLE if self.exciter_ceiling else (None, None)
        vector = self.converter_frame == "vector" and bool(self.hvdc)   # no HVDC: no converter
        frame = "machine" if self.converter_frame == "vector" else self.converter_frame
        return om.ModelOptions(hvdc=bool(self.hvdc), converter_frame=frame,
                               converter_control="vector" if vector else "open_loop",
                               I_max=CURRENT_LIMIT_PU if vector and self.current_limit else None,
                               inverter_target=self.inverter_target,
                               wind_model=self.wind_model, Efd_min=lo, Efd_max=hi)

    def conditions(self) -> om.OperatingConditions:
        """The operating conditions to solve for."""
        return om.OperatingConditions(P=float(self.P), Vt=float(self.Vt), Pw=float(self.Pw),
                                      Qw=float(self.Qw))

    def describe(self) -> str:
        """One line naming the setting, e.g. for a stale marker or an export."""
        s = f"Pw={self.Pw:.3f}, Qw={self.Qw:.3f}, P={self.P:.3f}, Vt={self.Vt:.3f} pu"
        if not self.hvdc:
            s += ", no HVDC"
        if self.KA == 0:
            s += ", manual excitation"
        if self.exciter_ceiling:
            s += ", exciter ceiling"
        if self.converter_frame == "vector" and self.hvdc:
            s += ", vector control" + (f", |I2| ≤ {CURRENT_LIMIT_PU:g}" if self.current_limit else "")
        return s


@dataclass(frozen=True)
class Analysis:
    """A valid small-signal analysis of one setting.

    Attributes
    ----------
    inputs : DashInputs
    params : owpp_model.SystemParams
    options : owpp_model.ModelOptions
    op : owpp_model.OperatingPoint
    lin : owpp_model.LinearModel
    modes : owpp_model.ModalAnalysis
    measures : owpp_model.analysis.selection.PBHMeasures
        At the EM mode.
    ranking : owpp_model.analysis.selection.PairRanking
    seconds : float
        Wall time of the computation, s.
    """

    inputs: DashInputs
    params: om.SystemParams
    options: om.ModelOptions
    op: om.OperatingPoint
    lin: om.LinearModel
    modes: om.ModalAnalysis
    measures: PBHMeasures
    ranking: PairRanking
    seconds: float = 0.0

    @property
    def em(self) -> complex:
        """The EM eigenvalue, 1/s."""
        return self.modes.em


@dataclass(frozen=True)
class Infeasible:
    """A setting for which no analysis exists.

    Attributes
    ----------
    inputs : DashInputs
    stage : str
        Where it failed: "parameters", "operating point" or "modal analysis".
    message : str
        The explanation for a person (:func:`owpp_dash.content.messages.user_message`
        of the model's exception: names the violated limit).
    """

    inputs: DashInputs
    stage: str
    message: str

    def text(self) -> str:
        """Human-readable one-line explanation."""
        return f"Infeasible setting ({self.stage}): {self.message}"


@dataclass
class WarmStart:
    """The last valid operating point of one session (mutable, per session).

    Attributes
    ----------
    op : owpp_model.OperatingPoint or None
    """

    op: om.OperatingPoint | None = field(default=None)


def analyse(inputs: DashInputs, warm: WarmStart | None = None) -> Analysis | Infeasible:
    """Operating point, linear model, modes, measures and ranking of a setting.

    Parameters
    ----------
    inputs : DashInputs
        The controls.
    warm : WarmStart, optional
        Holds the previous operating point; used as the solver's start and
        updated with the new point when the setting is feasible.

    Returns
    -------
    Analysis or Infeasible
        ``Infeasible`` for invalid parameters, an infeasible operating point
        (the model's message names the limit) or a defective linear model.
        Any other exception is a bug and propagates.
    """
    t0 = time.perf_counter()
    try:
        params = inputs.params()
        options = inputs.options()
        cond = inputs.conditions()
    except ValueError as exc:
        return Infeasible(inputs, "parameters", user_message(exc, action="The analysis"))
    start = warm.op if warm is not None else None
    if start is not None and (start.options != options or start.params != params):
        start = None
    try:
        op = om.solve_operating_point(params, cond, options, warm_start=start)
    except om.InfeasibleOperatingPointError as exc:
        return Infeasible(inputs, "operating point", user_message(exc, action="The analysis"))
    lin = om.linearize(op)
    try:
        modes = om.modal_analysis(lin)
    except ValueError as exc:
        return Infeasible(inputs, "modal analysis", user_message(exc, action="The analysis"))
    meas = pbh_measures(lin, modes.em, modes)
    ranking = rank_pairs(meas)
    if warm is not None:
        warm.op = op
    return Analysis(inputs, params, options, op, lin, modes, meas, ranking,
                    seconds=time.perf_counter() - t0)


def bar_values(
    a: Analysis, kind: MeasureKind, *, pair_input: str, pair_output: str
) -> tuple[tuple[str, ...], np.ndarray, tuple[str, ...], np.ndarray, str, str]:
    """The numbers behind the controllability and observability bars.

    Parameters
    ----------
    a : Analysis
    kind : {"paper", "geometric", "residue"}
        ``"paper"``: σ_min of the PBH matrices (the paper's measure, in the
        units of b_i and c_j). ``"geometric"``: cosine of the angle between the
        left eigenvector and b_i (c_j and the right eigenvector), in [0, 1],
        independent of scaling. ``"residue"``: |R_ij| for every input with the
        chosen output (bars per input), and for every output with the chosen
        input (bars per output).
    pair_input, pair_output : str
        The controller's pair (used by ``"residue"``).

    Returns
    -------
    inputs : tuple of str
    ctrl : ndarray
    outputs : tuple of str
    obs : ndarray
    ctrl_title, obs_title : str
        Axis titles with units.
    """
    m = a.measures
    if kind == "paper":
        return (m.inputs, m.controllability, m.outputs, m.observability,
                "σ_min[λI−A, b_i]", "σ_min[λI−A; c_j]")
    if kind == "geometric":
        return (m.inputs, m.ctrl_geom, m.outputs, m.obs_geom,
                "|w b_i| / (‖w‖‖b_i‖)", "|c_j v| / (‖c_j‖‖v‖)")
    if kind == "residue":
        out = pair_output if pair_output in m.outputs else m.outputs[0]
        inp = pair_input if pair_input in m.inputs else m.inputs[0]
        j = m.outputs.index(out)
        i = m.inputs.index(inp)
        return (m.inputs, np.abs(m.residues[j, :]), m.outputs, np.abs(m.residues[:, i]),
                f"|R| with output {out}", f"|R| with input {inp}")
    raise ValueError(f"unknown measure kind {kind!r}; use 'paper', 'geometric' or 'residue'")


def dominant_labels(modes: om.ModalAnalysis, n: int = 2) -> list[str]:
    """The ``n`` most participating states of every mode, as text.

    Parameters
    ----------
    modes : owpp_model.ModalAnalysis
    n : int
        States listed per mode.

    Returns
    -------
    list of str
        E.g. ``"delta 0.48, omega 0.48"`` for each eigenvalue.
    """
    out = []
    P = modes.participation
    for k in range(P.shape[1]):
        order = np.argsort(-P[:, k])[:n]
        out.append(", ".join(f"{modes.states[i]} {P[i, k]:.2f}" for i in order))
    return out


def operating_point_summary(a: Analysis) -> tuple[dict[str, float], dict[str, str]]:
    """Quantities of the operating point worth showing, and their units.

    Parameters
    ----------
    a : Analysis

    Returns
    -------
    values : dict of str to float
        Angles converted to degrees for display.
    units : dict of str to str
    """
    op = a.op
    vals: dict[str, float] = {}
    units: dict[str, str] = {}
    vals["δ (load angle)"] = math.degrees(op.x["delta"])
    units["δ (load angle)"] = "°"
    for k, u in (("Eq_prime", "pu"), ("Efd", "pu")):
        vals[k] = op.x[k]
        units[k] = u
    for k in ("Pe", "Vt", "Vm", "V1", "Phvdc", "Qhvdc"):
        if k in op.y:
            vals[k] = op.y[k]
            units[k] = "pu"
    if a.options.hvdc:
        for k in ("M1", "M2"):
            vals[k] = op.u[k]
            units[k] = ""
        vals["δ2"] = math.degrees(op.u["delta2"])
        units["δ2"] = "°"
    vals["Vref"] = op.u["Vref"]
    units["Vref"] = "pu"
    return vals, units


def sweep(inputs: DashInputs, var: str, values: np.ndarray, kind: MeasureKind = "paper", *,
          pair_input: str = "M2", pair_output: str = "delta") -> dict[str, Any]:
    """The Fig. 3 sweep: the EM mode and every measure along one control.

    Calls ``owpp_model``'s batched sweep (warm-started, vectorised).

    Parameters
    ----------
    inputs : DashInputs
        The current setting; ``var`` is replaced by each of ``values``.
    var : {"Pw", "Qw", "P"}
        The swept quantity.
    values : ndarray, shape (n,)
        Swept values, pu, increasing.
    kind : {"paper", "geometric", "residue"}
        Which measure the per-input and per-output curves show (as in
        :func:`bar_values`).
    pair_input, pair_output : str
        The pair used by ``"residue"``.

    Returns
    -------
    dict
        ``x`` (n,), ``feasible`` (n,) bool, ``em`` (n,) complex (NaN where
        infeasible), ``damping`` (n,), ``controllability`` and
        ``observability``: name -> (n,) arrays of the chosen measure,
        ``reasons``: the infeasibility message per point ("" where feasible),
        ``kind`` and ``result`` (the ``owpp_model`` sweep result).

    Raises
    ------
    ValueError
        For a bad range or invalid parameters.
    """
    if var not in ("Pw", "Qw", "P"):
        raise ValueError(f"cannot sweep {var!r}; use 'Pw', 'Qw' or 'P'")
    x = np.asarray(values, dtype=float).ravel()
    r = om_sweep(inputs.params(), inputs.conditions(), inputs.options(), **{var: x})
    if kind == "paper":
        cm, omx = r.controllability, r.observability
    elif kind == "geometric":
        cm, omx = r.ctrl_geom, r.obs_geom
    elif kind == "residue":
        j = r.outputs.index(pair_output) if pair_output in r.outputs else 0
        i = r.inputs.index(pair_input) if pair_input in r.inputs else 0
        cm, omx = np.abs(r.residues[:, j, :]), np.abs(r.residues[:, :, i])
    else:
        raise ValueError(f"unknown measure kind {kind!r}")
    return {"x": r.x, "feasible": r.feasible, "em": r.em, "damping": r.em_damping,
            "controllability": {n: cm[:, k] for k, n in enumerate(r.inputs)},
            "observability": {n: omx[:, k] for k, n in enumerate(r.outputs)},
            "reasons": list(r.errors), "kind": kind, "result": r}
