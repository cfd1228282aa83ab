"""Progress reports and cancellation of the pre-control phase.

:func:`~.phase.pretrain` does three kinds of work: it records plant
episodes, trains the identifier for a number of full-batch epochs and runs
learning episodes (the identifier and the controller online). A
:class:`Tracker` turns "episode 2 of 3 recorded" or "epoch 600 of 1500" into
the fraction of the *whole* pre-training done, weighting each unit of work by
its typical wall time (:data:`UNIT_COST`), and hands it to a callback
``progress(fraction, message)``. The same tracker checks a cancel event at
every report and raises :class:`PretrainCancelled` when it is set.

Nothing here measures time: the caller knows its clock and can turn the
fraction into elapsed and remaining time (the dashboard does).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["ProgressFn", "PretrainCancelled", "Tracker", "UNIT_COST"]

ProgressFn = Callable[[float, str], None]
"""``progress(fraction, message)``: fraction in [0, 1] of the work done, what is being done."""

UNIT_COST: dict[str, float] = {"record": 25.0, "epoch": 1.0, "episode": 120.0}
"""Typical wall time of one unit of each kind of work, in identifier epochs.

Measured on the model's linearised plant (10 s episodes at Ts = 0.01 s, the
default sizes, two pre-trainings on a loaded 2-core machine): a recorded
episode (no learning) costs about 24 identifier epochs, a learning episode
(both networks updated every sample) 106-131. Only the ratios matter: with
them half the reported fraction came at 47-55 % of the wall time."""


class PretrainCancelled(Exception):
    """Pre-training stopped because its cancel event was set (nothing was stored)."""


class Tracker:
    """The fraction of a pre-training done, from the stages' own counts.

    Parameters
    ----------
    plan : sequence of (kind, count)
        The stages in order: ``kind`` a key of :data:`UNIT_COST`, ``count``
        the units of work in it (episodes or epochs).
    progress : callable, optional
        ``progress(fraction, message)``, called at every report.
    cancel : object with ``is_set()``, optional
        E.g. a :class:`threading.Event`; checked at every report.

    Raises
    ------
    ValueError
        For an unknown kind or a negative count.
    """

    def __init__(self, plan: Sequence[tuple[str, int]], progress: ProgressFn | None = None,
                 cancel: Any = None) -> None:
        for kind, count in plan:
            if kind not in UNIT_COST:
                raise ValueError(f"unknown kind of pre-training work {kind!r}; one of "
                                 f"{tuple(UNIT_COST)}")
            if count < 0:
                raise ValueError(f"a stage cannot have {count} units of work")
        self._weights = [UNIT_COST[kind] * count for kind, count in plan]
        self._total = sum(self._weights) or 1.0
        self._progress = progress
        self._cancel = cancel

    def check(self) -> None:
        """Raise :class:`PretrainCancelled` if the cancel event is set."""
        if self._cancel is not None and self._cancel.is_set():
            raise PretrainCancelled("pre-training cancelled")

    def fraction(self, stage: int, done: float) -> float:
        """Fraction of the whole work done when ``stage`` is ``done`` (0-1) through."""
        before = sum(self._weights[:stage])
        return min(1.0, max(0.0, (before + self._weights[stage] * done) / self._total))

    def report(self, stage: int, done: float, message: str) -> None:
        """Check for cancellation, then report the overall fraction and ``message``."""
        self.check()
        if self._progress is not None:
            self._progress(self.fraction(stage, done), message)

    def stage(self, stage: int) -> ProgressFn:
        """A ``progress(fraction, message)`` for one stage, mapped onto the whole."""
        return lambda done, message: self.report(stage, done, message)
