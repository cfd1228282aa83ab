"""Where chunks run: in this process, in a local process pool, or on a Dask cluster.

Each backend maps :func:`~owpp_model.study.chunk.compute_chunk` over the
tasks and yields ``(index, arrays)`` in completion order; the runner stores
each result as it arrives. Closing the generator early (an exception in the
caller, Ctrl-C) cancels what has not started.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from .chunk import ChunkTask, compute_chunk

__all__ = ["dask_chunks", "local_chunks", "serial_chunks"]


def serial_chunks(tasks: list[ChunkTask]) -> Iterator[tuple[int, dict]]:
    """One chunk after the other in this process."""
    for task in tasks:
        yield compute_chunk(task)


def _context() -> multiprocessing.context.BaseContext:
    """Processes forked from a fresh single-threaded server that has imported the chunk code once
    (``forkserver``: safe with a parent that runs threads, and no per-worker import), else spawned."""
    try:
        ctx = multiprocessing.get_context("forkserver")
    except ValueError:                      # no forkserver on this platform
        return multiprocessing.get_context("spawn")
    ctx.set_forkserver_preload(["owpp_model.study.chunk"])
    return ctx


def local_chunks(tasks: list[ChunkTask], workers: int) -> Iterator[tuple[int, dict]]:
    """A pool of ``workers`` processes (see :func:`_context`); one worker runs in this process."""
    if workers <= 1 or len(tasks) <= 1:
        yield from serial_chunks(tasks)
        return
    ctx = _context()
    pool = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=ctx)
    try:
        pending = {pool.submit(compute_chunk, t) for t in tasks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def dask_chunks(tasks: list[ChunkTask], scheduler: str) -> Iterator[tuple[int, dict]]:
    """The chunks as tasks on the Dask cluster whose scheduler is at ``scheduler`` (``tcp://host:port``).

    The workers need ``owpp_model`` importable (the same code version: the
    chunks record none of their own, the manifest records the client's).
    """
    from distributed import Client, as_completed

    client = Client(scheduler, timeout="20s", set_as_default=False)
    futures = []
    try:
        futures = [client.submit(compute_chunk, t, key=f"owpp-atlas-{os.getpid()}-{t.index}", pure=False)
                   for t in tasks]
        for fut in as_completed(futures, loop=client.loop):
            yield fut.result()
    finally:
        client.cancel(futures)
        client.close()
