"""A single background thread with a latest-wins slot and cancellation.

The dashboard never computes in a viser callback: callbacks run on a thread
pool, may overlap and arrive out of order. Instead every callback hands a job
to a :class:`LatestWinsWorker`. The worker owns one thread and one pending
slot:

* ``submit(job)`` replaces whatever job is waiting (it is dropped, never run)
  and sets the cancel event of the job that is running, so the running job
  stops at its next check (``om.simulate(cancel=...)`` polls it).
* ``cancel()`` (the Stop button) does the same without queueing anything.
* A job that raises is reported through ``on_error`` and the thread keeps
  serving; nothing a job does can kill the worker or the server.

Jobs are plain callables ``job(cancel: threading.Event) -> None``.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from owpp_model.simulation.result import Cancelled

__all__ = ["Job", "LatestWinsWorker", "Cancelled"]

log = logging.getLogger(__name__)

Job = Callable[[threading.Event], None]


@dataclass
class _Slot:
    job: Job
    cancel: threading.Event = field(default_factory=threading.Event)
    seq: int = 0


class LatestWinsWorker:
    """One daemon thread running the most recently submitted job.

    Parameters
    ----------
    name : str
        Thread name (shows in stack dumps and logs).
    on_error : callable, optional
        ``on_error(exc)`` is called (on the worker thread) with any exception a
        job raises other than :class:`owpp_model.simulate.Cancelled` (which a
        job raises to unwind early once its cancel event is set). Exceptions
        raised by ``on_error`` itself are logged and swallowed so that the
        worker lives.

    Notes
    -----
    Ordering guarantee: after ``submit(a); submit(b)`` the job ``a`` is either
    not run at all or is cancelled while running, and ``b`` runs after ``a``
    has returned. Hence the last submitted job is always the last to finish,
    which is what makes "the page shows the final inputs" hold.
    """

    def __init__(
        self, name: str, *, on_error: Callable[[BaseException], None] | None = None
    ) -> None:
        self._name = name
        self._on_error = on_error
        self._cond = threading.Condition()
        self._pending: _Slot | None = None
        self._running: _Slot | None = None
        self._seq = 0
        self._done_seq = 0
        self._closed = False
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ API
    def submit(self, job: Job) -> int:
        """Queue ``job``, dropping any waiting job and cancelling the running one.

        Parameters
        ----------
        job : callable
            ``job(cancel)`` with ``cancel`` a :class:`threading.Event`.

        Returns
        -------
        int
            A sequence number; :meth:`wait_idle` can wait for it.
        """
        with self._cond:
            if self._closed:
                raise RuntimeError(f"worker {self._name!r} is closed")
            self._seq += 1
            if self._pending is not None:
                # Dropped without running; count it as done for wait_idle.
                self._pending.cancel.set()
            self._pending = _Slot(job=job, seq=self._seq)
            if self._running is not None:
                self._running.cancel.set()
            self._cond.notify_all()
            return self._seq

    def cancel(self) -> None:
        """Cancel the running job and drop the waiting one (the Stop button)."""
        with self._cond:
            if self._pending is not None:
                self._pending.cancel.set()
                self._done_seq = max(self._done_seq, self._pending.seq)
                self._pending = None
            if self._running is not None:
                self._running.cancel.set()
            self._cond.notify_all()

    @property
    def busy(self) -> bool:
        """True while a job is running or waiting."""
        with self._cond:
            return self._running is not None or self._pending is not None

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until every job submitted so far has finished or been dropped.

        Parameters
        ----------
        timeout : float, optional
            Seconds to wait at most.

        Returns
        -------
        bool
            False if the timeout expired first.
        """
        with self._cond:
            target = self._seq
            return self._cond.wait_for(
                lambda: self._done_seq >= target and self._running is None, timeout
            )

    def close(self, timeout: float = 2.0) -> None:
        """Cancel everything and stop the thread.

        Parameters
        ----------
        timeout : float
            Seconds to wait for the running job to notice its cancel event.
        """
        with self._cond:
            self._closed = True
            if self._pending is not None:
                self._pending.cancel.set()
                self._pending = None
            if self._running is not None:
                self._running.cancel.set()
            self._cond.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    # ------------------------------------------------------------- internals
    def _loop(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._pending is not None or self._closed)
                if self._closed:
                    self._running = None
                    self._cond.notify_all()
                    return
                slot = self._pending
                assert slot is not None
                self._pending = None
                self._running = slot
            try:
                slot.job(slot.cancel)
            except Cancelled:
                pass
            except BaseException as exc:  # noqa: BLE001 - the worker must survive
                log.exception("job on worker %s failed", self._name)
                if self._on_error is not None:
                    try:
                        self._on_error(exc)
                    except Exception:
                        log.exception("on_error handler of worker %s failed", self._name)
            finally:
                with self._cond:
                    self._running = None
                    self._done_seq = max(self._done_seq, slot.seq)
                    self._cond.notify_all()
