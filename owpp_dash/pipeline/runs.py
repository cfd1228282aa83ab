"""From the dashboard's disturbance and controller controls to simulation runs.

Nothing here knows about viser or threads: specs of the disturbance and the
controller, the record of a run, and the calls into ``owpp_model`` that build
scenarios and controllers and simulate them, plus the conversion of a run to
what the 3D diagram plays back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

import owpp_model as om
from owpp_dash.content import names
from owpp_dash.pipeline.analysis import Analysis
from owpp_dash.pipeline.neural_weights import neural_controller
from owpp_model.simulation import scenarios as oms
from owpp_model.simulation.linear import simulate_linear
from owpp_model.simulation.nonlinear import simulate
from owpp_model.simulation.result import SimResult

__all__ = [
    "actuator_limits",
    "CONTROLLER_KINDS",
    "ControllerSpec",
    "DISTURBANCES",
    "DisturbanceSpec",
    "LEAD_LAG_DESIGNS",
    "limit_series",
    "LIMIT_STATION",
    "make_controller",
    "make_scenario",
    "PSS_SIGNALS",
    "run_simulation",
    "RunRecord",
    "scene_run_arrays",
    "scene_state_kwargs",
]

DISTURBANCES: dict[str, str] = {
    "paper_nonlinear_heavy": "Paper nonlinear: ΔPm 0.05 @ 0 s + 7-cycle fault @ 10 s",
    "paper_linear": "Paper linear: ΔM2 0.01 @ 0 s, ΔPw 0.1 @ 5 s",
    "fault": "Fault at the infinite bus, 7 cycles @ 1 s",
    "step_Pm": "ΔPm = 0.05 pu step @ 0 s",
    "custom": "Custom (set in the Disturbance tab)",
}
"""Disturbance presets offered by the dashboard (key -> label)."""

CONTROLLER_KINDS: tuple[str, ...] = ("none", "PSS", "lead-lag", "neural")
"""Controllers offered wherever one is chosen, and run in this order by *Compare all*."""
LEAD_LAG_DESIGNS: dict[str, str] = {
    "residue": "residue compensation (optimiser if it misses)",
    "optimised": "optimised (largest ζ_min in the gain bound)",
}
"""Lead-lag design methods (key -> label): :func:`owpp_model.design_lead_lag` or
:func:`owpp_model.tune_lead_lag`."""
PSS_SIGNALS: dict[str, str] = {"omega": "speed Δω", "Pe": "electrical power Pe"}
"""Input signals of the conventional PSS on Upss (key -> label)."""
U_MAX = 0.1
"""Own output limit of the HVDC-side controllers (lead-lag, neural), input units."""


@dataclass(frozen=True)
class DisturbanceSpec:
    """The disturbance controls of the dashboard.

    Attributes
    ----------
    preset : str
        A key of :data:`DISTURBANCES`.
    dPm : float
        Custom: step of the mechanical power at t = 0, pu (0 for none).
    fault_location : {"none", "infinite_bus", "pcc"}
        Custom: where the three-phase fault is.
    fault_t : float
        Custom: fault inception, s.
    fault_cycles : float
        Custom: fault duration in cycles of f0.
    t_end : float
        Simulated time, s (custom; the presets have their own).
    model : {"nonlinear", "linear"}
        Simulate the full model or its linearisation.
    """

    preset: str = "paper_nonlinear_heavy"
    dPm: float = 0.05
    fault_location: str = "infinite_bus"
    fault_t: float = 1.0
    fault_cycles: float = 7.0
    t_end: float = 20.0
    model: str = "nonlinear"


def make_scenario(spec: DisturbanceSpec) -> oms.Scenario:
    """Build the ``owpp_model`` scenario of a disturbance spec.

    Raises
    ------
    ValueError
        For an unknown preset or an invalid custom disturbance (the scenario's
        own message, e.g. a fault that does not clear before the end).
    """
    sc = oms
    if spec.preset == "custom":
        events: list[Any] = []
        if spec.dPm != 0.0:
            events.append(sc.Step(0.0, "Pm", float(spec.dPm)))
        if spec.fault_location != "none":
            events.append(sc.Fault(float(spec.fault_t), spec.fault_location,
                                   float(spec.fault_cycles)))
        if not events:
            raise ValueError("the custom disturbance is empty: set ΔPm ≠ 0 or choose a fault "
                             "location")
        return sc.Scenario(tuple(events), t_end=float(spec.t_end), name="custom")
    if spec.preset not in sc.PRESETS or spec.preset not in DISTURBANCES:
        raise ValueError(f"unknown disturbance preset {spec.preset!r}; choose one of "
                         f"{tuple(DISTURBANCES)}")
    return sc.PRESETS[spec.preset]()


@dataclass(frozen=True)
class ControllerSpec:
    """The damping-controller controls.

    Attributes
    ----------
    kind : {"none", "PSS", "lead-lag", "neural"}
    input : str
        Actuator, one of ``owpp_model.CONTROL_INPUTS`` present in the model
        (``"Upss"`` for a PSS).
    output : str
        Measured signal, one of the model's outputs (``"omega"`` or ``"Pe"``
        for a PSS).
    zeta : float
        Design target damping ratio (lead-lag and PSS).
    seed : int
        Neural controller seed.
    design : {"residue", "optimised"}
        Lead-lag design method (:data:`LEAD_LAG_DESIGNS`).
    """

    kind: str = "none"
    input: str = "M2"
    output: str = "delta"
    zeta: float = 0.15
    seed: int = 0
    design: str = "residue"

    def label(self) -> str:
        """``"none"``, e.g. ``"lead-lag M2 → δ"``, ``"lead-lag opt. M2 → δ"``, ``"PSS Upss → Δω"``.

        The pair in :func:`owpp_dash.content.names.pair`'s notation (input → output).
        """
        if self.kind == "none":
            return "none"
        opt = " opt." if self.kind == "lead-lag" and self.design == "optimised" else ""
        return f"{self.kind}{opt} {names.pair(self.input, self.output)}"


def actuator_limits(spec: ControllerSpec) -> tuple[float, float]:
    """The controller's own output limits ``(u_min, u_max)``, input units.

    The PSS has the exciter-side limits of :mod:`owpp_model.model.actuators`; the
    HVDC-side controllers ±:data:`U_MAX`.
    """
    if spec.kind == "PSS" or spec.input == "Upss":
        return om.actuators.UPSS_MIN, om.actuators.UPSS_MAX
    return -U_MAX, U_MAX


@dataclass(frozen=True)
class RunRecord:
    """One simulation run as the dashboard keeps it.

    Attributes
    ----------
    spec : ControllerSpec
    t : ndarray
        Time, s.
    y : dict of ndarray
        Outputs and the control signal ``u`` (owpp_model's ``SimResult.y``).
    status, message : str
        ``"running"`` while streaming, then the simulator's status.
    metrics : dict of float
    history : dict of ndarray
        The neural controller's learning traces (empty for the others).
    controller : dict
        The controller's parameters as designed or pre-trained, before the run
        (:func:`owpp_dash.pipeline.run_info.controller_parameters`; empty if not recorded).
    """

    spec: ControllerSpec
    t: np.ndarray
    y: dict[str, np.ndarray]
    status: str
    message: str
    metrics: dict[str, float]
    history: dict[str, np.ndarray]
    controller: dict[str, Any] = field(default_factory=dict)


def make_controller(spec: ControllerSpec, a: Analysis, *, progress: Any = None,
                    cancel: Any = None) -> Any:
    """Build the controller of a spec for the analysed operating point.

    Parameters
    ----------
    spec : ControllerSpec
    a : Analysis
        The lead-lag is designed on ``a.lin``.
    progress, cancel : optional
        For the neural controller's pre-training (:func:`neural_controller`).

    Returns
    -------
    object or None
        ``None`` for ``"none"``, otherwise an object implementing the
        damping-controller protocol.

    Raises
    ------
    ValueError
        For a pair the model does not have or that cannot act on the mode.
    """
    if spec.kind == "none":
        return None
    actuators = tuple(i for i in a.lin.inputs if i in om.CANDIDATE_INPUTS)
    if spec.input not in actuators:
        raise ValueError(f"the control input {names.display(spec.input)} does not exist in this "
                         f"model (its control inputs: {', '.join(map(names.display, actuators))})")
    if spec.output not in a.lin.outputs:
        raise ValueError(f"the output {names.display(spec.output)} does not exist in this model "
                         f"(its outputs: {', '.join(map(names.display, a.lin.outputs))})")
    return _design(spec, a, progress, cancel)


def _design(spec: ControllerSpec, a: Analysis, progress: Any = None, cancel: Any = None) -> Any:
    """The controller of ``spec`` (its pair already checked) on ``a.lin``."""
    lo, hi = actuator_limits(spec)
    zeta = float(spec.zeta)
    if spec.kind == "PSS":
        if spec.input != "Upss" or spec.output not in PSS_SIGNALS:
            raise ValueError(f"a PSS acts on Upss from one of {tuple(PSS_SIGNALS)}, not "
                             f"{names.pair(spec.input, spec.output)}")
        return om.design_pss(a.lin, spec.output, zeta)
    if spec.kind == "lead-lag":
        if spec.design == "optimised":
            return om.tune_lead_lag([a.lin], spec.input, spec.output, zeta=zeta, u_min=lo,
                                    u_max=hi)
        if spec.design != "residue":
            raise ValueError(f"unknown lead-lag design {spec.design!r}; choose one of "
                             f"{tuple(LEAD_LAG_DESIGNS)}")
        return om.design_lead_lag(a.lin, input=spec.input, output=spec.output, zeta=zeta,
                                  u_min=lo, u_max=hi)
    if spec.kind == "neural":
        return neural_controller(a, spec.input, spec.output, seed=int(spec.seed),
                                 progress=progress, cancel=cancel)
    raise ValueError(f"unknown controller kind {spec.kind!r}; choose one of {CONTROLLER_KINDS}")


def run_simulation(
    a: Analysis,
    dist: DisturbanceSpec,
    controller: Any,
    *,
    progress: Any = None,
    cancel: Any = None,
) -> SimResult:
    """Simulate a disturbance from the analysed operating point.

    Parameters
    ----------
    a : Analysis
        Operating point, parameters and linear model.
    dist : DisturbanceSpec
    controller : object or None
        From :func:`make_controller`.
    progress : callable, optional
        ``progress(fraction, t, y)`` while the nonlinear model runs.
    cancel : threading.Event, optional
        Set it to stop the run (status ``"cancelled"``), linear or nonlinear.

    Returns
    -------
    owpp_model.simulate.SimResult

    Raises
    ------
    ValueError
        For an invalid scenario (e.g. a fault on the linear model).
    """
    sc = make_scenario(dist)
    if dist.model == "linear":
        res = simulate_linear(a.lin, sc, controller=controller, cancel=cancel)
        if progress is not None:
            progress(1.0, res.t, res.y)
        return res
    if dist.model != "nonlinear":
        raise ValueError(f"unknown model {dist.model!r}; use 'nonlinear' or 'linear'")
    return simulate(a.op, sc, controller, progress=progress, cancel=cancel)


def scene_state_kwargs(a: Analysis) -> dict[str, Any]:
    """The operating point as the fields of ``owpp_dash.scene.SceneState``.

    Parameters
    ----------
    a : Analysis

    Returns
    -------
    dict
        ``delta, Pe, Qe, Vt, Vm, VB, Pw, Qw, V1, Vdc, Phvdc, Qhvdc, Pline, fault,
        hvdc``; quantities the model does not have without the HVDC link are
        omitted (the scene uses its defaults).
    """
    op = a.op
    d: dict[str, Any] = {
        "delta": op.x["delta"], "Pe": op.y["Pe"], "Qe": op.extra["Qe"], "Vt": op.y["Vt"],
        "Vm": op.y["Vm"], "VB": a.params.VB, "Pline": op.extra["Pline"], "fault": None,
        "hvdc": a.options.hvdc,
    }
    if a.options.hvdc:
        d.update(Pw=op.u["Pw"], Qw=op.u["Qw"], V1=op.y["V1"], Vdc=op.y["Vdc"],
                 Phvdc=op.y["Phvdc"], Qhvdc=op.y["Qhvdc"])
    else:
        d.update(Pw=0.0, Qw=0.0, V1=1.0, Vdc=a.params.Vdc_ref, Phvdc=0.0, Qhvdc=0.0)
    return d


def scene_run_arrays(a: Analysis, dist: DisturbanceSpec, rec: RunRecord) -> dict[str, Any]:
    """A run's traces keyed as the scene's ``Run`` expects.

    The simulator records ``fault`` as 1 while a fault is on; the scene needs
    the faulted bus, which the disturbance names. The infinite-bus voltage
    ``VB`` and the line power ``Pline`` come recorded by the simulator.

    Parameters
    ----------
    a : Analysis
    dist : DisturbanceSpec
    rec : RunRecord

    Returns
    -------
    dict
        The run's traces (``VB`` and ``Pline`` included) with ``fault`` as the
        bus name or None per sample.
    """
    location = None
    sc = make_scenario(dist)
    faults = [e for e in sc.events if isinstance(e, oms.Fault)]
    if faults:
        location = faults[0].location
    on = np.asarray(rec.y.get("fault", np.zeros_like(rec.t)), dtype=float) > 0.5
    out: dict[str, Any] = {k: v for k, v in rec.y.items() if k != "fault"}
    out["fault"] = [location if f else None for f in on]
    if a.options.hvdc:
        out.setdefault("Pw", np.full(rec.t.shape, a.op.u["Pw"]))
    out.update(limit_series(rec))
    return out


LIMIT_STATION = {"Upss": "limit_generator", "M1": "limit_rectifier", "delta1": "limit_rectifier",
                 "M2": "limit_inverter", "delta2": "limit_inverter", "Pw": "limit_wind",
                 "Qw": "limit_wind"}
"""The diagram's equipment (a ``SceneState`` limit field) each actuator belongs to."""


def limit_series(rec: RunRecord) -> dict[str, np.ndarray]:
    """Per sample, 1.0 where a limit acts on a piece of equipment, keyed by ``SceneState`` field.

    The controller's command clipped (``u`` differs from ``u_cmd``) lights its
    actuator's equipment (:data:`LIMIT_STATION`); the exciter at its ceiling
    (``Efd_limit`` ≠ 0) lights the generator, the vector-controlled inverter at its
    current limit (``I2_limit`` ≠ 0) the inverter. Equipment without a limit acting is
    not in the result (the scene draws it unlit).
    """
    out: dict[str, np.ndarray] = {}
    u, u_cmd = rec.y.get("u"), rec.y.get("u_cmd")
    station = LIMIT_STATION.get(rec.spec.input) if rec.spec.kind != "none" else None
    if station is not None and u is not None and u_cmd is not None:
        u, u_cmd = np.asarray(u, dtype=float), np.asarray(u_cmd, dtype=float)
        out[station] = (np.abs(u - u_cmd) > 1e-9 * np.maximum(1.0, np.abs(u_cmd))).astype(float)
    for signal, station in (("Efd_limit", "limit_generator"), ("I2_limit", "limit_inverter")):
        flag = rec.y.get(signal)
        if flag is not None:
            on = (np.asarray(flag, dtype=float) != 0).astype(float)
            out[station] = np.maximum(out.get(station, 0.0), on)
    return out
