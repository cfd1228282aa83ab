"""Identical pre-training requests share one computation (one run, many waiters).

A pre-training costs 10-30 s of CPU; when several callers (the dashboard's
sessions) ask for the same key at once -- the same parameters, operating
point, pair and pre-training settings -- :class:`SharedComputations` runs the
computation once, on a thread of its own, and every caller waits on it:

* the first request of a key starts the computation; later requests of the
  same key, while it runs, join it and hear its progress from the last report
  on;
* each waiter watches its own cancel event: a waiter whose event is set
  leaves at once (:class:`~.progress.PretrainCancelled`) and hears no more
  progress; the computation goes on while another waiter remains and is
  cancelled (its own cancel event set) when the last one leaves;
* every waiter gets the same result object (the dashboard's is a state dict,
  from which each session builds its own controller, which then learns on
  its own) or the same error.

The computation runs on its own thread so that a waiter which leaves (Stop,
a closed browser) returns to its caller at once even while others still
wait. Nothing here knows what is computed: it is keyed by any hashable value.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Hashable
from typing import Any, Generic, TypeVar

from owpp_model.controllers.pretrain.progress import PretrainCancelled, ProgressFn

__all__ = ["POLL_S", "SharedComputations"]

_log = logging.getLogger(__name__)

T = TypeVar("T")

POLL_S = 0.02
"""Seconds between two looks of a waiter at its own cancel event."""

Compute = Callable[[ProgressFn, threading.Event], T]
"""``compute(progress, cancel) -> result``: reports through ``progress(fraction, message)``
and stops (raising, e.g. :class:`PretrainCancelled`) once ``cancel`` is set."""


class _Flight:
    """One running computation and the progress callbacks of its waiters."""

    def __init__(self, key: Hashable) -> None:
        self.key = key
        self.cancel = threading.Event()
        self.done = threading.Event()
        self.waiters: list[object] = []
        self.listeners: dict[int, ProgressFn] = {}
        self.last: tuple[float, str] | None = None
        self.result: Any = None
        self.error: BaseException | None = None
        self.lock = threading.Lock()

    def report(self, fraction: float, message: str) -> None:
        """Hand a progress report to every waiter still waiting (a failing one is logged)."""
        with self.lock:
            self.last = (fraction, message)
            listeners = list(self.listeners.values())
        for fn in listeners:
            try:
                fn(fraction, message)
            except Exception:  # noqa: BLE001 - one waiter's display must not stop the others
                _log.exception("a progress callback of a shared computation failed")


class SharedComputations(Generic[T]):
    """At most one computation per key at a time; callers of a running key wait on it.

    Parameters
    ----------
    name : str
        Prefix of the computation threads' names (``<name>-<n>``).
    """

    def __init__(self, name: str = "shared") -> None:
        self._name = name
        self._lock = threading.Lock()
        self._flights: dict[Hashable, _Flight] = {}
        self._started = 0

    @property
    def started(self) -> int:
        """How many computations were started so far (joined requests do not count)."""
        with self._lock:
            return self._started

    def running(self) -> list[Hashable]:
        """The keys being computed now."""
        with self._lock:
            return list(self._flights)

    def run(self, key: Hashable, compute: Compute, *, progress: ProgressFn | None = None,
            cancel: Any = None) -> T:
        """The result of ``compute`` for ``key``: computed here, or the running one's.

        Parameters
        ----------
        key : hashable
            Equal keys mean equal results (the caller's promise).
        compute : callable
            ``compute(progress, cancel)``, run on a thread of its own when no
            computation of ``key`` is running.
        progress : callable, optional
            ``progress(fraction, message)``, called (on the computation's
            thread) with the last report at once and with every later one
            until this call returns.
        cancel : object with ``is_set()``, optional
            This caller's cancel event, checked every :data:`POLL_S` s.

        Returns
        -------
        object
            What ``compute`` returned (the same object for every waiter).

        Raises
        ------
        PretrainCancelled
            ``cancel`` was set before the result came (the computation is
            cancelled too if no other caller waits for it).
        Exception
            What ``compute`` raised, raised in every waiter.
        """
        token = object()
        fl, start = self._join(key, token, progress)
        if start:
            threading.Thread(target=self._compute, args=(fl, compute), daemon=True,
                             name=f"{self._name}-{self.started}").start()
        try:
            while not fl.done.wait(POLL_S):
                if cancel is not None and cancel.is_set():
                    raise PretrainCancelled("pre-training cancelled by its requester")
        finally:
            self._leave(fl, token)
        if fl.error is not None:
            raise fl.error
        return fl.result

    # ------------------------------------------------------------- internals
    def _join(self, key: Hashable, token: object,
              progress: ProgressFn | None) -> tuple[_Flight, bool]:
        """The flight of ``key`` (a new one when none runs) with this waiter added."""
        with self._lock:
            fl = self._flights.get(key)
            start = fl is None
            if fl is None:
                fl = self._flights[key] = _Flight(key)
                self._started += 1
            fl.waiters.append(token)
        if progress is not None:
            with fl.lock:
                fl.listeners[id(token)] = progress
                last = fl.last
            if last is not None:
                progress(*last)
        return fl, start

    def _leave(self, fl: _Flight, token: object) -> None:
        """Remove a waiter; the last one to leave a running flight cancels it."""
        with fl.lock:
            fl.listeners.pop(id(token), None)
        with self._lock:
            fl.waiters.remove(token)
            if not fl.waiters and not fl.done.is_set():
                fl.cancel.set()
                if self._flights.get(fl.key) is fl:    # a new request starts afresh
                    del self._flights[fl.key]

    def _compute(self, fl: _Flight, compute: Compute) -> None:
        """Run ``compute`` for ``fl`` and wake its waiters."""
        try:
            fl.result = compute(fl.report, fl.cancel)
        except BaseException as exc:  # noqa: BLE001 - handed to every waiter
            fl.error = exc
        finally:
            with self._lock:
                if self._flights.get(fl.key) is fl:
                    del self._flights[fl.key]
                fl.done.set()
