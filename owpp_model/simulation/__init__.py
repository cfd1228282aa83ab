"""Time-domain simulation: nonlinear (RK4) and linear (exact ZOH), one result shape.

``result`` holds the controller protocol, the result object and the actuation
step shared by ``nonlinear`` and ``linear``.
"""

from ..equilibrium import OperatingPointMismatchError
from .linear import simulate_linear
from .nonlinear import simulate
from .result import Cancelled, DampingController, SimResult, drive

__all__ = ["Cancelled", "DampingController", "OperatingPointMismatchError", "SimResult",
           "drive", "simulate", "simulate_linear"]
