"""Damping controllers implementing the protocol in ``docs/architecture.md``.

The lead-lag needs only numpy; the neural controller needs torch and is
imported on first use so that ``import owpp_model`` stays fast.
"""

from owpp_model.controllers.lead_lag import LeadLagController, closed_loop_A, design_lead_lag

_NEURAL = ("NeuralController", "NeuralDampingController", "NeuralIdentifier")

__all__ = ["LeadLagController", "closed_loop_A", "design_lead_lag", *_NEURAL]


def __getattr__(name: str):
    if name in _NEURAL:
        from owpp_model.controllers import neural

        return getattr(neural, name)
    raise AttributeError(f"module 'owpp_model.controllers' has no attribute {name!r}")
