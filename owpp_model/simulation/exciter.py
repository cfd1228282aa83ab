"""The exciter ceiling in the nonlinear simulators (single and batched alike).

The ceiling ``[Efd_min, Efd_max]`` of :class:`~owpp_model.model.options.ModelOptions`
is a non-windup limit on the exciter's lag (IEEE Std 421.5-2016, Annex E):
:func:`owpp_model.model.dynamics.exciter_limit` stops a rate that would push Efd
further out at a limit, and the state is clamped to the limit after every
integration step (an RK4 step can overshoot by a little). Without a ceiling
nothing here runs, so a run without one is the same, bit for bit, as before
the ceiling existed. The linear model is the unlimited one.

A run with a ceiling records one more signal, :data:`EXCITER_SIGNAL`: +1
while Efd sits at ``Efd_max``, -1 at ``Efd_min``, 0 inside.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np

from ..model.dynamics import exciter_limit
from ..model.options import ModelOptions
from ..model.variables import I_EFD

__all__ = ["EXCITER_SIGNAL", "at_limit", "ceiling", "clamp_state", "limited", "time_at_limit"]

EXCITER_SIGNAL = "Efd_limit"
"""Name of the recorded signal: +1 at the upper exciter limit, -1 at the lower, 0 inside."""


def ceiling(o: ModelOptions) -> tuple[float, float] | None:
    """``(lo, hi)`` of the exciter ceiling in pu (±inf on a side without a limit), or None
    when ``o`` sets no ceiling."""
    if not o.exciter_ceiling:
        return None
    lo = -math.inf if o.Efd_min is None else float(o.Efd_min)
    hi = math.inf if o.Efd_max is None else float(o.Efd_max)
    return lo, hi


def limited(f: Callable[..., tuple], lo: float, hi: float, xp: ModuleType = math
            ) -> Callable[..., tuple]:
    """The right-hand side ``f(x, u, p, o, fault)`` with the exciter's non-windup limit on dEfd/dt
    (``fault``: whatever ``f`` takes, e.g. the batched simulator's per-scenario faults)."""
    def rhs(x: tuple, u: tuple, p: Any, o: Any, fault: Any) -> tuple:
        return limit_rates(x, f(x, u, p, o, fault), lo, hi, xp)
    return rhs


def limit_rates(x: tuple, rates: tuple, lo: float, hi: float, xp: ModuleType = math) -> tuple:
    """``rates`` (dx/dt of the five states) with dEfd/dt limited at the ceiling ``[lo, hi]``."""
    r = list(rates)
    r[I_EFD] = exciter_limit(x[I_EFD], r[I_EFD], lo, hi, xp)
    return tuple(r)


def clamp_state(x: tuple, lo: float, hi: float, xp: ModuleType = math) -> tuple:
    """The state ``x`` with Efd clamped to ``[lo, hi]`` (after an integration step)."""
    v = list(x)
    v[I_EFD] = (min(max(v[I_EFD], lo), hi) if xp is math
                else np.minimum(np.maximum(v[I_EFD], lo), hi))
    return tuple(v)


def at_limit(Efd: Any, lo: float, hi: float) -> Any:
    """+1.0 where Efd is at (or beyond) ``hi``, -1.0 at ``lo``, 0.0 inside; float or ndarray."""
    if isinstance(Efd, np.ndarray):
        return np.where(Efd >= hi, 1.0, np.where(Efd <= lo, -1.0, 0.0))
    return 1.0 if Efd >= hi else (-1.0 if Efd <= lo else 0.0)


def time_at_limit(t: np.ndarray, flag: np.ndarray | None) -> float:
    """Time spent at either exciter limit, s: the samples' intervals where ``flag`` is not 0
    (the convention of the actuator's time at limit, :mod:`owpp_model.simulation.metrics`). 0 without a
    flag (no ceiling)."""
    if flag is None or not len(t):
        return 0.0
    dt = np.diff(t, append=t[-1])
    return float(np.sum(dt[flag != 0.0]))
