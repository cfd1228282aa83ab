"""The result of a batched simulation: its container, its signals, its metrics; the input checks.

A :class:`BatchResult` holds S runs as arrays padded with NaN to a common
length (runs stop at different times, and a run records an extra sample at
each of its events that falls inside an integration step, so runs have
different lengths and different time grids); ``result.run(k)`` gives run
``k`` as the :class:`~owpp_model.simulation.result.SimResult` the single-run
simulator returns.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ..model.equilibrium import OperatingPoint
from ..model.linear import linearize
from ..model.options import ModelOptions
from .exciter import EXCITER_SIGNAL
from .result import (
    CHOPPER_SIGNAL,
    CURRENT_SIGNAL,
    MODULATION_SIGNAL,
    Learning,
    SimResult,
    eigen_damping_many,
    run_metrics,
    signal_names,
)
from .scenarios import Scenario


class BatchInputError(ValueError):
    """Inputs that cannot form one batch (lengths, models or time grids that differ)."""


@dataclass
class BatchResult:
    """S simulated trajectories.

    Attributes
    ----------
    t : ndarray, shape (S, n_max)
        Time of each run's samples, s; NaN beyond ``n_samples[k]``.
    y : dict[str, ndarray]
        The signals of :class:`SimResult.y` (outputs, ``Eq_prime, Efd, u,
        u_cmd, fault, VB, Pline``, with an exciter ceiling ``Efd_limit``), each shape
        (S, n_max), NaN-padded.
    n_samples : ndarray of int, shape (S,)
        Number of valid samples of each run.
    status, message : list of str, length S
        As :attr:`SimResult.status` / :attr:`SimResult.message` per run.
    scenario, controller : list of str, length S
        Scenario names and controller descriptions.
    metrics : list of dict, length S
        :attr:`SimResult.metrics` of each run (empty unless it finished ``"ok"``).
    learning : list of Learning or None, length S
        Each neural run's learning traces and controller status
        (:attr:`SimResult.learning`); None for the other runs.
    """

    t: np.ndarray
    y: dict[str, np.ndarray]
    n_samples: np.ndarray
    status: list[str]
    message: list[str]
    scenario: list[str]
    controller: list[str]
    metrics: list[dict[str, float]] = field(default_factory=list)
    learning: list[Learning | None] = field(default_factory=list)

    def __post_init__(self) -> None:
        for k, n in enumerate(self.n_samples):     # the tails only (a mask would touch everything)
            self.t[k, n:] = np.nan
            for v in self.y.values():
                v[k, n:] = np.nan
        if not self.metrics:
            self.metrics = [{} for _ in self.status]
        if not self.learning:
            self.learning = [None] * len(self.status)

    def __len__(self) -> int:
        return len(self.status)

    def run(self, k: int, copy: bool = True) -> SimResult:
        """Run ``k`` as a :class:`SimResult` (copies of its arrays unless ``copy=False``)."""
        n = int(self.n_samples[k])
        c = np.copy if copy else (lambda a: a)
        lr = self.learning[k]
        if lr is not None and copy:
            lr = Learning({name: v.copy() for name, v in lr.history.items()}, lr.status, lr.message,
                          lr.fault_step)
        return SimResult(c(self.t[k, :n]), {name: c(v[k, :n]) for name, v in self.y.items()},
                         self.status[k], self.message[k], self.metrics[k], scenario=self.scenario[k],
                         controller=self.controller[k], learning=lr)

    def runs(self) -> list[SimResult]:
        """Every run as a :class:`SimResult`, in batch order."""
        return [self.run(k) for k in range(len(self))]

    @property
    def stop_time(self) -> np.ndarray:
        """Time of each run's last sample, s, shape (S,): ``t_end`` if it finished, else when it
        stopped (a pole slip's detection time); NaN for a run with no sample."""
        n = self.n_samples
        out = np.full(len(n), np.nan)
        has = n > 0
        out[has] = self.t[np.nonzero(has)[0], n[has] - 1]
        return out


def _as_list(value: Any, kind: type | tuple[type, ...] | None, what: str) -> list | None:
    """A sequence as a list; None when ``value`` is a single item (to broadcast)."""
    if kind is not None and isinstance(value, kind):
        return None
    if kind is None and not isinstance(value, (list, tuple)):
        return None
    try:
        return list(value)
    except TypeError:
        raise BatchInputError(f"{what} must be one item or a sequence of them, got "
                              f"{type(value).__name__}") from None


def check_batch(ops: Any, scenarios: Any, controllers: Any
                ) -> tuple[list[OperatingPoint], list[Scenario], list]:
    """Lists of equal length S of operating points, scenarios and controllers (None for none).

    A single item is repeated S times. Raises :class:`BatchInputError` when the
    sequences' lengths differ, the batch is empty, the operating points belong
    to different models (params or options) or the scenarios to different time
    grids (``dt``, ``t_end``).
    """
    lists = {"ops": _as_list(ops, OperatingPoint, "ops"),
             "scenarios": _as_list(scenarios, Scenario, "scenarios"),
             "controllers": None if controllers is None else _as_list(controllers, None, "controllers")}
    lengths = {k: len(v) for k, v in lists.items() if v is not None}
    if len(set(lengths.values())) > 1:
        raise BatchInputError("one batch needs as many operating points, scenarios and controllers "
                              "(or one of each to repeat); got "
                              + ", ".join(f"{n} {k}" for k, n in lengths.items()))
    S = next(iter(lengths.values()), 1)
    if S == 0:
        raise BatchInputError("the batch is empty: give at least one operating point and scenario")
    ops_l = lists["ops"] or [ops] * S
    scs_l = lists["scenarios"] or [scenarios] * S
    ctrls_l = lists["controllers"] or [controllers] * S
    for k, (op, sc) in enumerate(zip(ops_l, scs_l, strict=True)):
        if not isinstance(op, OperatingPoint):
            raise BatchInputError(f"ops[{k}] must be an OperatingPoint, got {type(op).__name__}")
        if not isinstance(sc, Scenario):
            raise BatchInputError(f"scenarios[{k}] must be a Scenario, got {type(sc).__name__}")
    first, sc0 = ops_l[0], scs_l[0]
    for k, (op, sc) in enumerate(zip(ops_l, scs_l, strict=True)):
        for what in ("params", "options"):
            a, b = getattr(first, what), getattr(op, what)
            if a != b:
                diff = [f.name for f in fields(a) if getattr(a, f.name) != getattr(b, f.name)]
                raise BatchInputError(
                    f"one batch simulates one model: ops[{k}] was solved with other {what} than "
                    f"ops[0] (in {', '.join(diff)}); simulate it in a batch of its own")
        if (sc.dt, sc.t_end) != (sc0.dt, sc0.t_end):
            raise BatchInputError(
                f"one batch steps one time grid: scenarios[{k}] has dt = {sc.dt} s, t_end = "
                f"{sc.t_end} s, scenarios[0] dt = {sc0.dt} s, t_end = {sc0.t_end} s")
    return ops_l, scs_l, ctrls_l


def record_signals(o: ModelOptions, signals: Sequence[str] | None, metrics: bool) -> list[str]:
    """The signals to record: all, or those asked for plus what the metrics need, in order.

    Raises :class:`BatchInputError` for a name the model does not record.
    """
    every = signal_names(o)
    if signals is None:
        return every
    unknown = sorted(set(signals) - set(every))
    if unknown:
        raise BatchInputError(f"unknown signal(s) {unknown}: this model records {every}")
    need = {"delta", "omega", "u", "u_cmd", EXCITER_SIGNAL, CURRENT_SIGNAL, MODULATION_SIGNAL,
            CHOPPER_SIGNAL}                              # what run_metrics reads, if recorded
    want = set(signals) | (need if metrics else set())
    return [n for n in every if n in want]


def add_metrics(res: BatchResult, ops: list[OperatingPoint], scs: list[Scenario], ctrls: list) -> None:
    """Each finished run's metrics as ``simulate`` computes them (eigenvalue problems stacked)."""
    ok = [k for k, s in enumerate(res.status) if s == "ok"]
    lins: dict[int, Any] = {}
    for k in ok:                       # one linearisation per distinct operating point object
        if id(ops[k]) not in lins:
            lins[id(ops[k])] = linearize(ops[k])
    lin_k = [lins[id(ops[k])] for k in ok]
    damping = eigen_damping_many(lin_k, [ctrls[k] for k in ok])
    for k, lin, d in zip(ok, lin_k, damping, strict=True):
        res.metrics[k] = run_metrics(res.run(k, copy=False), scs[k], lin, ctrls[k], d)


__all__ = [
    "add_metrics",
    "BatchInputError",
    "BatchResult",
    "check_batch",
    "record_signals",
]
