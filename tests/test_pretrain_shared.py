"""Identical pre-training requests share one computation (issue 13, resource bounds).

The mechanism (:class:`owpp_model.controllers.pretrain.shared.SharedComputations`)
is tested with a computation that waits on events the test sets, so nothing
depends on how fast the machine is: every wait is for a condition.
"""

from __future__ import annotations

import threading
from typing import Any

import pytest

from owpp_model.controllers.pretrain import PretrainCancelled
from owpp_model.controllers.pretrain.shared import SharedComputations

N = 6


class Gate:
    """A computation that reports once, then waits until released or cancelled."""

    def __init__(self) -> None:
        self.calls = 0
        self.release = threading.Event()
        self.started = threading.Event()
        self.ended: list[str] = []
        self.saw_cancel = threading.Event()
        self._lock = threading.Lock()

    def __call__(self, progress: Any, cancel: threading.Event) -> dict[str, list[float]]:
        with self._lock:
            self.calls += 1
        progress(0.5, "half way")
        self.started.set()
        while not self.release.wait(0.005):
            if cancel.is_set():
                self.saw_cancel.set()
                self.ended.append("cancelled")
                raise PretrainCancelled("cancelled")
        self.ended.append("finished")
        return {"w": [1.0, 2.0, 3.0]}


def _requesters(shared: SharedComputations, gate: Gate, n: int,
                cancels: list[threading.Event]) -> tuple[list[threading.Thread], list[Any],
                                                        list[list[tuple[float, str]]]]:
    out: list[Any] = [None] * n
    heard: list[list[tuple[float, str]]] = [[] for _ in range(n)]
    barrier = threading.Barrier(n)

    def ask(i: int) -> None:
        barrier.wait()                  # all at once
        try:
            out[i] = shared.run("key", gate, progress=lambda f, m: heard[i].append((f, m)),
                                cancel=cancels[i])
        except PretrainCancelled as exc:
            out[i] = exc

    threads = [threading.Thread(target=ask, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    return threads, out, heard


def _wait_joined(shared: SharedComputations, key: str, n: int) -> None:
    """Until ``n`` requesters wait on the computation of ``key``."""
    for _ in range(6000):
        flight = shared._flights.get(key)
        if flight is not None and len(flight.waiters) == n:
            return
        threading.Event().wait(0.005)
    pytest.fail(f"{n} waiters never joined")


def _wait_waiting(shared: SharedComputations, gate: Gate, n: int) -> None:
    """Until the computation runs and ``n`` requesters wait on it."""
    assert gate.started.wait(30)
    _wait_joined(shared, "key", n)


def test_n_identical_requests_run_one_computation_and_all_get_its_result() -> None:
    shared: SharedComputations = SharedComputations("test")
    gate = Gate()
    cancels = [threading.Event() for _ in range(N)]
    threads, out, heard = _requesters(shared, gate, N, cancels)
    _wait_waiting(shared, gate, N)
    gate.release.set()
    for t in threads:
        t.join(30)
    assert gate.calls == 1 and shared.started == 1
    assert all(o is out[0] for o in out) and out[0] == {"w": [1.0, 2.0, 3.0]}
    assert all(h == [(0.5, "half way")] for h in heard)    # late joiners hear the last report
    assert shared.running() == []
    # a request after the first finished computes again (the caller keeps results)
    assert shared.run("key", gate) == {"w": [1.0, 2.0, 3.0]} and gate.calls == 2


def test_cancelling_every_waiter_cancels_the_computation() -> None:
    shared: SharedComputations = SharedComputations("test")
    gate = Gate()
    cancels = [threading.Event() for _ in range(N)]
    threads, out, heard = _requesters(shared, gate, N, cancels)
    _wait_waiting(shared, gate, N)
    for c in cancels[:-1]:
        c.set()
    for t in threads[:-1]:
        t.join(30)
    assert not gate.saw_cancel.is_set()      # one waiter remains: the computation goes on
    assert shared.running() == ["key"]
    cancels[-1].set()
    threads[-1].join(30)
    assert gate.saw_cancel.wait(30) and gate.ended == ["cancelled"]
    assert all(isinstance(o, PretrainCancelled) for o in out)
    assert shared.running() == [] and gate.calls == 1


def test_the_first_requester_leaving_keeps_the_computation_for_the_others() -> None:
    shared: SharedComputations = SharedComputations("test")
    gate = Gate()
    cancels = [threading.Event() for _ in range(3)]
    threads, out, heard = _requesters(shared, gate, 3, cancels)
    _wait_waiting(shared, gate, 3)
    cancels[0].set()
    threads[0].join(30)
    n_heard = len(heard[0])
    gate.release.set()
    for t in threads[1:]:
        t.join(30)
    assert isinstance(out[0], PretrainCancelled)
    assert out[1] is out[2] == {"w": [1.0, 2.0, 3.0]}
    assert gate.ended == ["finished"] and gate.calls == 1
    assert len(heard[0]) == n_heard           # the one who left hears nothing more


def test_an_error_of_the_computation_reaches_every_waiter() -> None:
    shared: SharedComputations = SharedComputations("test")
    started = threading.Event()
    release = threading.Event()

    def fail(_progress: Any, _cancel: threading.Event) -> None:
        started.set()
        release.wait(30)
        raise ValueError("no EM mode here")

    errors: list[BaseException] = []

    def ask() -> None:
        try:
            shared.run("k", fail)
        except ValueError as exc:
            errors.append(exc)

    threads = [threading.Thread(target=ask) for _ in range(3)]
    for t in threads:
        t.start()
    assert started.wait(30)
    _wait_joined(shared, "k", 3)
    release.set()
    for t in threads:
        t.join(30)
    assert [str(e) for e in errors] == ["no EM mode here"] * 3 and shared.started == 1
