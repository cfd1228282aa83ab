"""Time-domain simulation: nonlinear (RK4) and linear (exact ZOH), one result shape.

``batched`` advances many nonlinear runs in one integrator call
(:func:`simulate_batch`, run ``k`` as ``result.run(k)``, a :class:`SimResult`).

``result`` holds the controller protocol, the result object and the actuation
step shared by ``nonlinear`` and ``linear``.
"""

from ..model.equilibrium import OperatingPointMismatchError
from .batched import simulate_batch
from .batched_result import BatchInputError, BatchResult
from .linear import simulate_linear
from .nonlinear import simulate
from .result import Cancelled, DampingController, SimResult, drive

__all__ = ["BatchInputError", "BatchResult", "Cancelled", "DampingController",
           "OperatingPointMismatchError", "SimResult", "drive", "simulate", "simulate_batch",
           "simulate_linear"]
