"""The neural rows of a batched simulation: :class:`NeuralRows`.

The batch's neural controllers are grouped by
:func:`~owpp_model.controllers.neural.batched.batch_key` (their sizes,
optimiser and ``Ts``; one :class:`~owpp_model.controllers.neural.batched.NeuralBatch`
per group, in order of first appearance), so controllers of different
structures share one simulation; every row of a group is due at the same
integration steps. The torch-backed neural package is imported only when the
batch holds a neural controller (a batch of lead-lags does not load torch).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from .result import Learning

__all__ = ["NeuralRows", "is_neural"]


def is_neural(controller: object) -> bool:
    """True for a :class:`~owpp_model.controllers.neural.adaptive.NeuralDampingController`.

    Without importing it: an object of that class exists only once its module is loaded.
    """
    mod = sys.modules.get("owpp_model.controllers.neural.adaptive")
    return mod is not None and isinstance(controller, mod.NeuralDampingController)


class NeuralRows:
    """The neural controllers among S batch rows, stepped group by group.

    Parameters
    ----------
    controllers : sequence, length S
        Each row's controller (any type; the neural ones are taken).
    n_per_sample : sequence of int, length S
        Integration steps per controller sample.
    capacity : int
        Expected number of controller samples (sizes the learning traces; 0 keeps none).

    Raises
    ------
    NeuralBatchError
        (a ValueError) for a neural controller the batch cannot step (the
        autograd backend).
    """

    def __init__(self, controllers: Sequence[Any], n_per_sample: Sequence[int],
                 capacity: int = 2048) -> None:
        S = len(controllers)
        self.S = S
        rows = [s for s, c in enumerate(controllers) if is_neural(c)]
        self.groups: list[Any] = []
        self.pos: list[np.ndarray] = []      # each group's live rows (batch-local indices)
        self.ids: list[np.ndarray] = []      # each group's rows in the original batch order (per slot)
        self.nps: list[int] = []
        if not rows:
            return
        from ..controllers.neural.batched import NeuralBatch, batch_key, check_batchable

        by_key: dict[tuple, list[int]] = {}
        for s in rows:
            check_batchable(controllers[s])
            by_key.setdefault(batch_key(controllers[s]), []).append(s)
        for idx in by_key.values():
            self.groups.append(NeuralBatch([controllers[s] for s in idx], capacity))
            self.pos.append(np.array(idx))
            self.ids.append(np.array(idx))
            self.nps.append(max(int(n_per_sample[idx[0]]), 1))

    def __bool__(self) -> bool:
        return bool(self.groups)

    def step(self, k: int, y: np.ndarray, omega: np.ndarray, cmd: np.ndarray) -> None:
        """Sample the groups due at integration step ``k``; write their commands into ``cmd`` (S,).

        ``y`` (S,): each row's output deviation (its unit); ``omega`` (S,): Δω, pu.
        """
        for g, pos, n in zip(self.groups, self.pos, self.nps, strict=True):
            if pos.size and k % n == 0:
                cmd[pos] = g.step(y[pos], omega[pos])

    def applied(self, k: int, u: np.ndarray) -> None:
        """Report the applied increments ``u`` (S,) to the groups sampled at step ``k``."""
        for g, pos, n in zip(self.groups, self.pos, self.nps, strict=True):
            if pos.size and k % n == 0:
                g.applied(u[pos])

    def keep(self, rows: np.ndarray) -> None:
        """Keep only the batch rows ``rows`` (batch-local integer indices), in that order."""
        if not self.groups:
            return
        new = np.full(max(int(p.max(initial=-1)) for p in self.pos) + 1, -1)
        new[rows[rows < new.size]] = np.nonzero(rows < new.size)[0]
        for j, (g, pos) in enumerate(zip(self.groups, self.pos, strict=True)):
            if not pos.size:
                continue
            moved = new[pos]
            stay = np.nonzero(moved >= 0)[0]
            if stay.size < pos.size:
                g.keep(stay)
            self.pos[j] = moved[stay]

    def learning(self) -> list[Learning | None]:
        """Per original row, what its controller learnt (None for a row without a neural controller)."""
        out: list[Learning | None] = [None] * self.S
        for g, ids in zip(self.groups, self.ids, strict=True):
            for slot, s in enumerate(ids):
                out[int(s)] = Learning(g.history(slot), g.status[slot], g.message[slot],
                                       g.fault_step[slot])
        return out
