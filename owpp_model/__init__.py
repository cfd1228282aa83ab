"""owpp_model: SG + VSC-HVDC + offshore wind farm damping analysis (no GUI).

Per unit and radians everywhere; see ``docs/model.md`` for the derivation.

The public names are listed in ``__all__``. Building blocks that are not part
of it stay importable from their modules: the network solution
(``owpp_model.dynamics.network``), the raw Jacobians
(``owpp_model.linear.jacobians``), the eigen kernel (``owpp_model.eigen``),
the named state/input positions (``owpp_model.params.I_DELTA`` ...), and the
test oracles (``owpp_model.testing``).

``owpp_model.sweep``, ``owpp_model.simulate`` and ``owpp_model.best_pair`` are the functions (they
shadow their modules as attributes): import the modules' other names with
``from owpp_model.sweep import SweepResult, wind_ramp``.

The torch-based names (``NeuralDampingController``, ``pretrained_controller``)
are imported on first use, so ``import owpp_model`` does not load torch.
"""

from . import actuators, scenarios
from .actuators import actuator_range, headroom, headroom_warning
from .best_pair import BestPair, best_pair
from .controllers.design import design_lead_lag
from .controllers.lead_lag import LeadLagController, NonOscillatoryModeError, PairCannotActError
from .controllers.pss import PSSController, design_pss
from .controllers.tuning import tune_lead_lag
from .dynamics import FAULTS, derivatives, outputs
from .eigen import ModalAnalysisError, damping_ratio
from .equilibrium import (
    InfeasibleOperatingPointError,
    OperatingPoint,
    OperatingPointMismatchError,
    solve_operating_point,
)
from .feasibility import FeasibleSet, feasible_box, feasible_interval, feasible_set
from .linear import LinearModel, UnknownSignalError, linearize
from .modal import ModalAnalysis, modal_analysis
from .params import (
    CANDIDATE_INPUTS,
    CONTROL_INPUTS,
    DC_LINK_PRESETS,
    HEAVY,
    INPUTS,
    LIGHT,
    OUTPUTS,
    PARAM_RANGES,
    STATES,
    ModelOptions,
    OperatingConditions,
    ParameterError,
    SystemParams,
)
from .scenarios import Fault, Scenario, ScenarioError, Step
from .selection import PairRanking, PBHMeasures, SelectionError, pbh_measures, rank_pairs
from .simulate import SimResult, simulate, simulate_linear
from .simulation.batched import simulate_batch
from .simulation.batched_result import BatchInputError, BatchResult
from .sweep import SweepResult, fig3_sweep, sweep
from .sweep_ranges import SweepRangeError
from .vector_control import VectorControl

__all__ = [
    # names and parameters
    "CANDIDATE_INPUTS",
    "CONTROL_INPUTS", "DC_LINK_PRESETS", "FAULTS", "HEAVY", "INPUTS", "LIGHT", "OUTPUTS", "STATES",
    "ModelOptions", "OperatingConditions", "SystemParams", "ParameterError", "PARAM_RANGES",
    "VectorControl",
    # steady state, model equations, linearisation
    "InfeasibleOperatingPointError", "OperatingPoint", "OperatingPointMismatchError",
    "solve_operating_point", "derivatives", "outputs", "LinearModel", "linearize",
    # modes and input-output selection
    "ModalAnalysis", "ModalAnalysisError", "damping_ratio", "modal_analysis",
    "PBHMeasures", "PairRanking", "pbh_measures", "rank_pairs",
    "SweepResult", "fig3_sweep", "sweep",
    "FeasibleSet", "feasible_box", "feasible_interval", "feasible_set",
    # time domain and controllers
    "Fault", "Scenario", "SimResult", "Step", "scenarios", "simulate", "simulate_linear",
    "BatchInputError", "BatchResult", "simulate_batch",
    "LeadLagController", "design_lead_lag", "tune_lead_lag", "PSSController", "design_pss",
    "NonOscillatoryModeError", "PairCannotActError", "ScenarioError", "SelectionError",
    "SweepRangeError", "UnknownSignalError",
    "NeuralDampingController", "pretrained_controller",
    # actuators and the choice of a pair
    "actuators", "actuator_range", "headroom", "headroom_warning", "BestPair", "best_pair",
]

_LAZY = {
    "NeuralDampingController": "owpp_model.controllers.neural",
    "pretrained_controller": "owpp_model.controllers.pretrain",
}


def __getattr__(name: str):
    """Import the torch-based names only when they are asked for."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'owpp_model' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
