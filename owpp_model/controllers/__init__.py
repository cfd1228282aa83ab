"""Damping controllers implementing the DampingController protocol (v2, docs/control.md).

The lead-lag, the PSS and the tuning need only numpy/scipy; the neural
controller needs torch and is imported on first use so that ``import
owpp_model`` stays fast.
"""

from owpp_model.controllers.lead_lag.controller import LeadLagController, closed_loop_A
from owpp_model.controllers.lead_lag.design import design_lead_lag
from owpp_model.controllers.lead_lag.tuning import tune_lead_lag
from owpp_model.controllers.pss import PSSController, design_pss

_NEURAL = ("NeuralController", "NeuralDampingController", "NeuralIdentifier")

__all__ = ["LeadLagController", "PSSController", "closed_loop_A", "design_lead_lag", "design_pss",
           "tune_lead_lag", *_NEURAL]


def __getattr__(name: str):
    if name in _NEURAL:
        from owpp_model.controllers import neural

        return getattr(neural, name)
    raise AttributeError(f"module 'owpp_model.controllers' has no attribute {name!r}")
