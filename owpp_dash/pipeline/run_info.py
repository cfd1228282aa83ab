"""What a run was: its controller's parameters and its disturbance, as plain JSON-able dicts.

The export writes these beside the traces so that a run can be read (and
repeated) without the dashboard: :func:`controller_parameters` records a
controller as designed or pre-trained (called before the run, while a neural
controller still holds its pre-trained weights); :func:`disturbance_dict`
spells out the scenario a disturbance spec stands for (every event, its time,
size and duration, the model and the simulated time). Units are in the key
names (``_s`` seconds) or in a ``unit`` entry beside the value.
"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import Any

from owpp_dash.content import names
from owpp_dash.pipeline.runs import DISTURBANCES, ControllerSpec, DisturbanceSpec, make_scenario
from owpp_model.jsonsafe import json_safe
from owpp_model.simulation import scenarios as oms

__all__ = ["controller_parameters", "disturbance_dict", "event_dict"]


def _spec_part(spec: ControllerSpec) -> dict[str, Any]:
    return {"kind": spec.kind, "label": spec.label(), "input": spec.input, "output": spec.output,
            "pair": names.pair(spec.input, spec.output)}


def _linear_parameters(spec: ControllerSpec, ctrl: Any) -> dict[str, Any]:
    """A lead-lag or PSS (``owpp_model.LeadLagController``): gain, stages, limits, design."""
    u_unit, y_unit = names.unit(ctrl.input), names.unit(ctrl.output)
    return {
        **_spec_part(spec),
        "design_method": spec.design if spec.kind == "lead-lag" else "pss",
        "target_zeta": float(spec.zeta),
        "gain_K": float(ctrl.K), "gain_unit": f"{u_unit}/{y_unit}",
        "washout_Tw_s": float(ctrl.Tw),
        "stages_T1_T2_s": [[float(a), float(b)] for a, b in ctrl.stage_list],
        "u_min": float(ctrl.u_min), "u_max": float(ctrl.u_max), "u_unit": u_unit,
        "sample_period_s": float(ctrl.Ts),
        "anti_windup": bool(ctrl.anti_windup), "tracking_Tt_s": float(ctrl.Tt),
        "design": json_safe(ctrl.design),
    }


def _weights_digest(ctrl: Any) -> str:
    """SHA-256 of both networks' weights (identifier, then controller; float64 bytes)."""
    h = hashlib.sha256()
    h.update(ctrl.identifier.flat_numpy().tobytes())
    h.update(ctrl.controller.flat_numpy().tobytes())
    return h.hexdigest()


def _neural_parameters(spec: ControllerSpec, ctrl: Any) -> dict[str, Any]:
    """The neural controller: structure, learning rates, limits, pre-training source."""
    cfg, opts = ctrl.config(), ctrl.options()
    u_unit = names.unit(ctrl.input)
    return {
        **_spec_part(spec),
        "seed": int(spec.seed),
        "structure": {
            "identifier": {"past_omega_n": cfg["n"], "past_u_m": cfg["m"],
                           "hidden_tanh": cfg["id_hidden"], "residual": cfg["residual"],
                           "features": cfg["features"]},
            "controller": {"past_y_n_y": cfg["n_y"], "past_u_n_u": cfg["n_u"],
                           "hidden_tanh": cfg["co_hidden"], "y_features": cfg["y_features"]},
            "omega_scale_pu": cfg["omega_scale"], "y_scale": cfg["y_scale"],
            "y_unit": names.unit(ctrl.output), "f_mode_hz": cfg["f_mode"],
        },
        "learning": {"eta_id": opts["eta_id"], "eta_co": opts["eta_co"],
                     "optimizer": opts["optimizer"], "effort": opts["effort"],
                     "learn_range": opts["learn_range"], "weight_bound": opts["weight_bound"],
                     "error_bound": opts["error_bound"], "warmup_samples": opts["warmup"]},
        "u_min": float(ctrl.u_min), "u_max": float(ctrl.u_max), "u_unit": u_unit,
        "sample_period_s": float(ctrl.Ts),
        "pretraining": dict(getattr(ctrl, "pretrain_info", None) or {"source": "unknown"}),
        "start_weights_sha256": _weights_digest(ctrl),
    }


def controller_parameters(spec: ControllerSpec, ctrl: Any) -> dict[str, Any]:
    """The parameters of the controller built for ``spec`` (call it before the run).

    Parameters
    ----------
    spec : ControllerSpec
    ctrl : object or None
        From :func:`owpp_dash.pipeline.runs.make_controller` (None for ``"none"``).

    Returns
    -------
    dict
        ``kind, label, input, output, pair`` and, for a lead-lag or PSS, the
        gain (with its unit), washout and stage time constants (s), limits,
        sample period, anti-windup and the design record; for the neural
        controller its structure, learning rates, limits, where the
        pre-trained weights came from (``pretraining``: source, file, cache
        key) and the SHA-256 of the weights it starts from.
    """
    if ctrl is None:
        return _spec_part(spec) | {"input": None, "output": None, "pair": None}
    if hasattr(ctrl, "identifier") and hasattr(ctrl, "config"):
        return _neural_parameters(spec, ctrl)
    if hasattr(ctrl, "stage_list"):
        return _linear_parameters(spec, ctrl)
    return {**_spec_part(spec), "object": type(ctrl).__name__}


def event_dict(event: Any, f0: float) -> dict[str, Any]:
    """One scenario event with its unit and, for a fault, its duration and clearing time (s)."""
    if isinstance(event, oms.Fault):
        d = event.duration(f0)
        return {"type": "fault", "t_s": float(event.t), "location": event.location,
                "cycles": float(event.cycles), "duration_s": float(d),
                "cleared_at_s": float(event.t + d)}
    if isinstance(event, oms.Step):
        return {"type": "step", "t_s": float(event.t), "input": event.input,
                "value": float(event.value), "unit": names.unit(event.input)}
    return {"type": type(event).__name__, **json_safe(dataclasses.asdict(event))}


def disturbance_dict(spec: DisturbanceSpec, f0: float) -> dict[str, Any]:
    """The disturbance as the dashboard's controls set it and the scenario it stands for.

    Parameters
    ----------
    spec : DisturbanceSpec
    f0 : float
        System frequency, Hz (a fault's duration in s is its cycles / f0).

    Returns
    -------
    dict
        ``preset`` and its ``description``, ``model`` ("nonlinear" or
        "linear"), ``t_end_s`` and ``dt_s`` of the scenario actually run (a
        preset has its own simulated time), ``events`` (each with its time and
        size or duration), and ``controls`` (the spec's fields as set).

    Raises
    ------
    ValueError
        For a disturbance that makes no scenario (as :func:`make_scenario`).
    """
    sc = make_scenario(spec)
    return {"preset": spec.preset, "description": DISTURBANCES.get(spec.preset, spec.preset),
            "model": spec.model, "scenario": sc.name, "t_end_s": float(sc.t_end),
            "dt_s": float(sc.dt), "events": [event_dict(e, f0) for e in sc.events],
            "controls": dataclasses.asdict(spec)}
