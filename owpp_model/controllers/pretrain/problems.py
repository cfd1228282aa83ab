"""Plant problems for pre-training: what a plant episode is, on the model or any plant.

Pre-training is written against a *plant episode callable*:
``episode(controller, index)`` runs the plant for one episode with
``controller`` (anything implementing the damping-controller protocol of
``docs/architecture.md``) in the loop, for the ``index``-th disturbance.
:func:`plant_problem` builds it on the model (linearised at the operating
point, as the paper designs its controllers, or nonlinear);
``owpp_model.testing.toy_plant.toy_problem`` builds it on a reference plant
for tests and benchmarks.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from owpp_model.simulation.result import DampingController

__all__ = [
    "PLANT_EPISODE_STEPS",
    "Episode",
    "NoEMModeError",
    "PretrainProblem",
    "UnknownConditionError",
    "model_problem",
    "plant_problem",
]

_Controller = DampingController


#: ``episode(controller, index)``: run the plant for one episode (the
#: ``index``-th disturbance) with ``controller`` called once per sample.
Episode = Callable[[_Controller, int], object]


@dataclass(frozen=True)
class PretrainProblem:
    """What pre-training needs to know about a plant.

    Attributes
    ----------
    episode : Callable[[controller, int], object]
        Runs one episode with the controller in the loop (return value ignored).
        It must call ``controller.step`` once per sample ``Ts`` from t = 0 and,
        where the plant limits the input, ``controller.applied(u)`` right after
        with the increment that reached the actuator (protocol v2).
    input, output : str
        The control pair (e.g. ``"M2"``, ``"delta"``).
    Ts : float
        Sample period in s.
    u_max : float
        Upper output limit of the controller, input unit (its lower limit,
        if not ``-u_max``, is ``controller_defaults["u_min"]``).
    cache_params : Mapping
        Everything about the plant the weights depend on (parameters,
        operating conditions, model options, scenarios), hashed into the key.
    controller_defaults : Mapping
        Plant-specific :class:`NeuralDampingController` options (e.g.
        ``f_mode``, the EM mode's frequency, and ``Td``, the measurement
        delay); explicit keyword arguments to :func:`pretrain` override them.
    """

    episode: Episode
    input: str
    output: str
    Ts: float
    u_max: float
    cache_params: Mapping[str, Any] = field(default_factory=dict)
    controller_defaults: Mapping[str, Any] = field(default_factory=dict)


class NoEMModeError(ValueError):
    """The operating point has no electromechanical mode to damp."""


#: Disturbance kinds of :func:`plant_problem`'s episodes and their nominal sizes
#: (the paper's: ΔPm = 0.05 pu, ΔM2 = 0.01 pu, ΔPw = 0.1 pu).
PLANT_EPISODE_STEPS: tuple[tuple[str, float], ...] = (("Pm", 0.05), ("M2", 0.01), ("Pw", 0.1))


def plant_problem(params: Any, op: Any, *, output: str = "delta", input: str = "M2",
                  u_max: float = 0.1, Ts: float = 0.01, t_end: float = 10.0,
                  linear: bool = True, u_min: float | None = None,
                  Td: float | None = None) -> PretrainProblem:
    """A :class:`PretrainProblem` on the model of :mod:`owpp_model`.

    As in the paper, the networks are pre-trained on the model linearised at
    the operating point (``linear=True``; ``om.simulate_linear``) and then
    used on the nonlinear one. Episode ``i`` is a step of ``Pm``, ``M2`` or
    ``Pw`` (cycling; see :data:`PLANT_EPISODE_STEPS`) of 0.5-1.5 times the
    nominal size, random sign, at a random time in [0, 1) s, all drawn from a
    generator seeded by ``i``. The controller's ``f_mode`` defaults to the EM
    mode's frequency at ``op``, its measurement delay ``Td`` to the pair's
    :func:`~owpp_model.controllers.sampled_loop.default_delay` (20 ms for a
    signal measured away from the actuator, as δ or Vt for M2): the episodes
    run with the delay the controller will run with (the simulators delay the
    measurement of any controller with a ``Td``).

    Parameters
    ----------
    params : SystemParams
    op : OperatingPoint
        Operating point (carries its conditions and model options).
    output, input : str
        The control pair.
    u_max : float
        Controller's upper output limit, input unit.
    Ts : float
        Sample period, s (also the integration step of the episodes).
    t_end : float
        Episode length, s.
    linear : bool
        Linearised model (default) or the nonlinear simulator.
    u_min : float, optional
        Controller's lower output limit (default ``-u_max``).
    Td : float, optional
        Controller's measurement delay, s (default ``default_delay(input, output)``).

    Returns
    -------
    PretrainProblem
    """
    from owpp_model.analysis.modal import modal_analysis
    from owpp_model.controllers.sampled_loop import default_delay
    from owpp_model.model.linear import linearize
    from owpp_model.simulation.linear import simulate_linear
    from owpp_model.simulation.nonlinear import simulate
    from owpp_model.simulation.scenarios import Scenario, Step

    lin = linearize(op)
    modes = modal_analysis(lin)
    if modes.em_index is None:
        raise NoEMModeError("no electromechanical mode at this operating point: nothing to damp")
    f_mode = float(modes.freq_hz[modes.em_index])
    if not f_mode > 0.0:
        raise NoEMModeError(f"EM mode frequency {f_mode} Hz is not positive")

    def episode(controller: _Controller, index: int) -> object:
        rng = np.random.default_rng([index, 5])
        kind, size = PLANT_EPISODE_STEPS[index % len(PLANT_EPISODE_STEPS)]
        value = size * float(rng.uniform(0.5, 1.5)) * float(rng.choice([-1.0, 1.0]))
        t0 = round(float(rng.uniform(0.0, 1.0)) / Ts) * Ts
        sc = Scenario((Step(t0, kind, value),), t_end=t_end, dt=Ts, name=f"pretrain-{index}")
        if linear:
            return simulate_linear(lin, sc, controller)
        return simulate(op, sc, controller)

    cache = {"plant": "owpp_model", "params": params, "conditions": op.conditions,
             "options": op.options, "linear": linear, "t_end": t_end, "Ts": Ts,
             "episodes": ("plant_problem-v1", PLANT_EPISODE_STEPS)}
    defaults: dict[str, Any] = {"f_mode": f_mode,
                                "Td": default_delay(input, output) if Td is None else float(Td)}
    if u_min is not None:
        defaults["u_min"] = float(u_min)
    return PretrainProblem(episode, input, output, Ts, u_max, cache, defaults)



class UnknownConditionError(ValueError):
    """A Table 1 condition name other than ``"heavy"`` or ``"light"``."""


def model_problem(*, input: str = "M2", output: str = "delta", u_max: float = 0.1,
                  condition: str = "heavy", linear: bool = True,
                  u_min: float | None = None, Td: float | None = None) -> PretrainProblem:
    """:func:`plant_problem` at the paper's default parameters and a Table 1 condition."""
    from owpp_model.model.equilibrium import solve_operating_point
    from owpp_model.model.params import HEAVY, LIGHT, SystemParams

    conds = {"heavy": HEAVY, "light": LIGHT}
    if condition not in conds:
        raise UnknownConditionError(f"condition must be one of {sorted(conds)}, got {condition!r}")
    params = SystemParams()
    op = solve_operating_point(params, conds[condition])
    return plant_problem(params, op, output=output, input=input, u_max=u_max, linear=linear,
                         u_min=u_min, Td=Td)
