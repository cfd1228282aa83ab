"""Time-domain simulation: nonlinear (RK4) and linear (exact ZOH), one result shape.

Import from the defining modules (this package re-exports nothing, issue 22):

- :mod:`.nonlinear`: :func:`simulate`, fixed-step classical Runge-Kutta (RK4) on the state
  equations, the network re-solved at every stage, steps split exactly at event times;
- :mod:`.linear`: :func:`simulate_linear`, the linearised plant discretised exactly (ZOH) at
  the integration step, with the same controller loop;
- :mod:`.result`: the controller protocol (``DampingController``), :class:`SimResult`,
  ``Cancelled`` and the actuation step (``drive``) shared by both; the damping controller
  is sampled every ``Ts`` with a zero-order hold through its actuator's range
  (:mod:`owpp_model.model.actuators`);
- :mod:`.batched`: many nonlinear runs in one integrator call (:func:`simulate_batch`,
  run ``k`` as ``result.run(k)``, a :class:`SimResult`), its result in :mod:`.batched_result`;
- :mod:`.scenarios`: faults and steps.
"""
