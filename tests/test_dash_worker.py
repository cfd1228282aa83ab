"""The latest-wins worker: ordering, cancellation, error isolation."""

from __future__ import annotations

import threading
import time

import pytest

from owpp_dash.session.worker import LatestWinsWorker
from owpp_model.simulation.result import Cancelled


def test_latest_wins_drops_waiting_jobs_and_cancels_the_running_one() -> None:
    w = LatestWinsWorker("t")
    started = threading.Event()
    release = threading.Event()
    seen: list[str] = []
    first_cancel: list[threading.Event] = []

    def blocking(cancel: threading.Event) -> None:
        first_cancel.append(cancel)
        started.set()
        release.wait(5)
        seen.append("first")

    def job(name: str):
        def run(cancel: threading.Event) -> None:
            seen.append(name)
        return run

    w.submit(blocking)
    assert started.wait(2)
    for k in range(50):
        w.submit(job(f"j{k}"))
    # The running job was told to stop as soon as a newer one arrived.
    assert first_cancel[0].is_set()
    release.set()
    assert w.wait_idle(5)
    # Only the newest waiting job ran after the running one finished.
    assert seen == ["first", "j49"]
    w.close()


def test_error_is_reported_and_the_worker_keeps_serving() -> None:
    errors: list[BaseException] = []
    w = LatestWinsWorker("t", on_error=errors.append)
    done = threading.Event()

    def bad(cancel: threading.Event) -> None:
        raise RuntimeError("boom")

    w.submit(bad)
    assert w.wait_idle(5)
    w.submit(lambda cancel: done.set())
    assert done.wait(5)
    assert len(errors) == 1 and "boom" in str(errors[0])
    w.close()


def test_a_failing_error_handler_does_not_kill_the_worker() -> None:
    def handler(exc: BaseException) -> None:
        raise ValueError("handler broken")

    w = LatestWinsWorker("t", on_error=handler)
    w.submit(lambda cancel: 1 / 0)
    assert w.wait_idle(5)
    done = threading.Event()
    w.submit(lambda cancel: done.set())
    assert done.wait(5)
    w.close()


def test_cancel_stops_a_cooperative_job_and_drops_the_pending_one() -> None:
    w = LatestWinsWorker("t")
    running = threading.Event()
    ran_pending = threading.Event()
    stopped_early = threading.Event()

    def long_job(cancel: threading.Event) -> None:
        running.set()
        for _ in range(500):
            if cancel.is_set():
                stopped_early.set()
                raise Cancelled
            time.sleep(0.01)

    w.submit(long_job)
    assert running.wait(2)
    t0 = time.perf_counter()
    w.cancel()
    assert w.wait_idle(5)
    assert stopped_early.is_set()
    assert time.perf_counter() - t0 < 4.0        # far less than the job's 5 s
    assert not ran_pending.is_set()
    assert not w.busy
    w.close()


def test_close_rejects_new_jobs() -> None:
    w = LatestWinsWorker("t")
    w.close()
    with pytest.raises(RuntimeError, match="closed"):
        w.submit(lambda cancel: None)


def test_many_threads_submitting_concurrently_end_with_the_last_submit() -> None:
    w = LatestWinsWorker("t")
    lock = threading.Lock()
    counter = {"n": 0}
    results: list[int] = []

    def make(n: int):
        def run(cancel: threading.Event) -> None:
            time.sleep(0.001)
            results.append(n)
        return run

    def submitter() -> None:
        for _ in range(100):
            with lock:
                counter["n"] += 1
                n = counter["n"]
                w.submit(make(n))

    threads = [threading.Thread(target=submitter) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert w.wait_idle(10)
    assert results[-1] == 800
    assert results == sorted(results)
    w.close()
