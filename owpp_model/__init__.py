"""owpp_model: SG + VSC-HVDC + offshore wind farm damping analysis (no GUI).

Per unit and radians everywhere; see ``docs/model.md`` for the derivation.
"""

from .dynamics import FAULTS, derivatives, network, outputs
from .equilibrium import InfeasibleOperatingPointError, OperatingPoint, solve_operating_point
from .linear import LinearModel, jacobians, linearize
from .modal import ModalAnalysis, modal_analysis
from .params import (
    CONTROL_INPUTS,
    HEAVY,
    INPUTS,
    LIGHT,
    OUTPUTS,
    STATES,
    ModelOptions,
    OperatingConditions,
    SystemParams,
)

__all__ = [
    "CONTROL_INPUTS", "FAULTS", "HEAVY", "INPUTS", "LIGHT", "OUTPUTS", "STATES",
    "InfeasibleOperatingPointError", "LinearModel", "ModalAnalysis", "ModelOptions",
    "OperatingConditions", "OperatingPoint", "SystemParams", "derivatives", "jacobians",
    "linearize", "modal_analysis", "network", "outputs", "solve_operating_point",
]
from .selection import PairRanking, PBHMeasures, pbh_measures, rank_pairs  # noqa: E402

__all__ += ["PBHMeasures", "PairRanking", "pbh_measures", "rank_pairs"]
from . import scenarios  # noqa: E402
from .controllers.lead_lag import LeadLagController, design_lead_lag  # noqa: E402
from .scenarios import Fault, Scenario, Step  # noqa: E402
from .simulate import SimResult, simulate, simulate_linear  # noqa: E402

__all__ += ["Fault", "LeadLagController", "Scenario", "SimResult", "Step", "design_lead_lag",
            "scenarios", "simulate", "simulate_linear", "NeuralDampingController"]


def __getattr__(name: str):
    """Import the torch-based neural controller only when it is asked for."""
    if name == "NeuralDampingController":
        from .controllers.neural import NeuralDampingController

        return NeuralDampingController
    raise AttributeError(f"module 'owpp_model' has no attribute {name!r}")
