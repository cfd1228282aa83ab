"""Time-domain simulation (the public import path; the code lives in ``owpp_model.simulation``).

Nonlinear: fixed-step classical Runge-Kutta (RK4) on the state equations, the
network re-solved at every stage, steps split exactly at event times, and the
damping controller sampled every ``Ts`` with a zero-order hold through its
actuator's range (:mod:`owpp_model.model.actuators`). Linear: the linearised plant
discretised exactly (ZOH) at the integration step, with the same controller loop.
"""

from .model.equilibrium import OperatingPointMismatchError
from .model.params import STATES
from .simulation.linear import simulate_linear
from .simulation.nonlinear import simulate
from .simulation.result import (
    BLOWUP,
    POLE_SLIP_RAD,
    Cancelled,
    DampingController,
    SimResult,
    drive,
)

__all__ = ["BLOWUP", "POLE_SLIP_RAD", "Cancelled", "DampingController",
           "OperatingPointMismatchError", "STATES", "SimResult", "drive", "simulate",
           "simulate_linear"]
