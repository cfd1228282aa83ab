"""The dashboard's pure pipeline: control values -> ``owpp_model`` results.

One import for the session and the tests: the small-signal side lives in
:mod:`owpp_dash.pipeline.analysis`, the time-domain side in :mod:`owpp_dash.pipeline.runs`;
both are re-exported here under their public names.
"""

from __future__ import annotations

from owpp_dash.pipeline.analysis import (
    PRESETS,
    Analysis,
    DashInputs,
    Infeasible,
    MeasureKind,
    WarmStart,
    analyse,
    bar_values,
    dominant_labels,
    operating_point_summary,
    sweep,
)
from owpp_dash.pipeline.neural_weights import neural_controller
from owpp_dash.pipeline.runs import (
    CONTROLLER_KINDS,
    DISTURBANCES,
    LEAD_LAG_DESIGNS,
    PSS_SIGNALS,
    ControllerSpec,
    DisturbanceSpec,
    RunRecord,
    actuator_limits,
    make_controller,
    make_scenario,
    run_simulation,
    scene_run_arrays,
    scene_state_kwargs,
)

__all__ = [
    "DashInputs", "Analysis", "Infeasible", "WarmStart", "analyse", "PRESETS",
    "MeasureKind", "bar_values", "dominant_labels", "operating_point_summary", "sweep",
    "RunRecord", "DisturbanceSpec", "ControllerSpec", "make_scenario", "make_controller",
    "run_simulation", "neural_controller", "scene_state_kwargs", "scene_run_arrays",
    "DISTURBANCES", "CONTROLLER_KINDS", "LEAD_LAG_DESIGNS", "PSS_SIGNALS", "actuator_limits",
]
