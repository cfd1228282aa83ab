"""owpp_model: SG + VSC-HVDC + offshore wind farm damping analysis (no GUI).

Per unit and radians everywhere; see ``docs/model.md`` for the derivation.

This package is the library's documented top-level surface (the README's
``import owpp_model as om; om.solve_operating_point(...)``) and the one intended
re-export: the names in ``__all__`` are defined in the subpackages and bound here.
Everywhere else, modules import a name from the module that defines it (no façade
modules, issue 22). Building blocks that are not part of ``__all__`` are imported
from their defining modules: the network solution (``owpp_model.model.dynamics.network``),
the raw Jacobians (``owpp_model.model.linear.jacobians``), the eigen kernel
(``owpp_model.analysis.eigen``), the named state/input positions
(``owpp_model.model.variables.I_DELTA`` ...), and the test oracles (``owpp_model.testing``).

No function shadows a module (issue 22). The rule: a package never binds a name over
one of its own submodules, so ``import owpp_model.<package>.<module>`` always gives the
module, whatever was imported before (``tests/test_module_names.py`` checks every
package). ``om.sweep``, ``om.simulate`` and ``om.best_pair`` are the functions the README
calls; they are defined in modules that live in subpackages, ``owpp_model.analysis.sweep``,
``owpp_model.simulation.nonlinear`` and ``owpp_model.controllers.best_pair``, so there is no
``owpp_model.sweep`` (or ``.simulate``, ``.best_pair``) module to shadow. Import those
modules' other names from them, e.g. ``from owpp_model.analysis.sweep import SweepResult``.

The torch-based names (``NeuralDampingController``, ``pretrained_controller``)
are imported on first use, so ``import owpp_model`` does not load torch.
"""

from .analysis.eigen import ModalAnalysisError, damping_ratio
from .analysis.feasibility import FeasibleSet, feasible_box, feasible_interval, feasible_set
from .analysis.modal import ModalAnalysis, modal_analysis
from .analysis.selection import PairRanking, PBHMeasures, SelectionError, pbh_measures, rank_pairs
from .analysis.sweep import SweepResult, fig3_sweep, sweep
from .analysis.sweep_ranges import SweepRangeError
from .controllers.best_pair import BestPair, best_pair
from .controllers.lead_lag.controller import LeadLagController, NonOscillatoryModeError, PairCannotActError
from .controllers.lead_lag.design import design_lead_lag
from .controllers.lead_lag.tuning import tune_lead_lag
from .controllers.pss import PSSController, design_pss
from .model import actuators
from .model.actuators import actuator_range, headroom, headroom_warning
from .model.call_forms import CallFormError
from .model.dynamics import FAULTS, derivatives, outputs
from .model.equilibrium import (
    InfeasibleOperatingPointError,
    OperatingPoint,
    solve_operating_point,
)
from .model.linear import LinearModel, UnknownSignalError, linearize
from .model.options import ModelOptions, VectorControl
from .model.param_checks import ParameterError
from .model.params import DC_LINK_PRESETS, HEAVY, LIGHT, PARAM_RANGES, OperatingConditions, SystemParams
from .model.variables import CANDIDATE_INPUTS, CONTROL_INPUTS, INPUTS, OUTPUTS, STATES
from .simulation import scenarios
from .simulation.batched import simulate_batch
from .simulation.batched_result import BatchInputError, BatchResult
from .simulation.linear import simulate_linear
from .simulation.nonlinear import simulate
from .simulation.result import SimResult
from .simulation.scenarios import Fault, Scenario, ScenarioError, Step

__all__ = [
    # names and parameters
    "CANDIDATE_INPUTS",
    "CONTROL_INPUTS", "DC_LINK_PRESETS", "FAULTS", "HEAVY", "INPUTS", "LIGHT", "OUTPUTS", "STATES",
    "ModelOptions", "OperatingConditions", "SystemParams", "ParameterError", "PARAM_RANGES",
    "VectorControl",
    # steady state, model equations, linearisation
    "InfeasibleOperatingPointError", "OperatingPoint", "CallFormError",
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
