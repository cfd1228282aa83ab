"""Per-scenario faults over a batch: each scenario's right-hand side with its own fault.

The batched simulator (:mod:`owpp_model.simulation.batched`) evaluates every
RK4 stage once per fault state present in the batch (no fault, a PCC fault,
an infinite-bus fault) over the whole batch, and each scenario takes the
result of its own state (``np.where`` through the nested tuples and dicts).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..model.dynamics import FAULTS, derivatives
from ..model.vector_control import limited_derivatives

__all__ = ["FAULT_OF", "Faults", "rhs", "rhs_current_limited"]

FAULT_OF = (None, *FAULTS)
"""Fault code -> location as :func:`owpp_model.model.dynamics.network` takes it (0: none)."""


class Faults:
    """Per-scenario fault state: codes (S,) and, per code present, its mask."""

    def __init__(self, codes: np.ndarray) -> None:
        self.codes = codes
        present = np.unique(codes) if codes.size else np.zeros(1, dtype=int)
        self.groups = [(FAULT_OF[c], codes == c) for c in present]

    def over(self, fn: Callable[[str | None], Any]) -> Any:
        """``fn(fault)`` over the whole batch for each fault present, each scenario taking its own."""
        out = fn(self.groups[0][0])
        for f, m in self.groups[1:]:
            out = _select(m, fn(f), out)
        return out


def _select(m: np.ndarray, a: Any, b: Any) -> Any:
    """``np.where(m, a, b)`` through nested tuples and dicts of arrays."""
    if isinstance(b, dict):
        return {k: _select(m, a[k], v) for k, v in b.items()}
    if isinstance(b, tuple):
        return tuple(_select(m, ai, bi) for ai, bi in zip(a, b, strict=True))
    return np.where(m, a, b)


def rhs(x: tuple, u: tuple, p: Any, o: Any, faults: Faults) -> tuple:
    """:func:`derivatives` over arrays with a fault per scenario (the RK4 stages' right-hand side)."""
    return faults.over(lambda f: derivatives(x, u, p, o, f, np))


def rhs_current_limited(x: tuple, u: tuple, p: Any, o: Any, faults: Faults) -> tuple:
    """:func:`rhs` with the inverter current limit (vector control with ``I_max``)."""
    return faults.over(lambda f: limited_derivatives(x, u, p, o, f, np))
