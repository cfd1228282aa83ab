"""Run an atlas study: plan the chunks, compute the missing ones somewhere, assemble the file.

:func:`run_study` is the library call behind ``owpp-study``. It designs the
fixed controllers once (in this process), cuts the grid into chunks of
``spec.chunk_cells`` cells, skips the chunks the parts directory already
holds for the same spec and code version, sends the rest to a backend
(:mod:`owpp_model.study.backends`: local processes by default, a Dask
cluster when ``scheduler`` is given), stores each result as it arrives, and
writes the result file when all are there.
"""

from __future__ import annotations

import importlib.metadata
import logging
import os
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from ..atlas.grid import AtlasGrid, atlas_grid
from ..atlas.small_signal import NEURAL_CONTROLLERS, AtlasDesign, design_controllers
from .backends import dask_chunks, local_chunks
from .chunk import ChunkTask
from .dataset import assemble, load_study, study_attrs, write_dataset
from .progress import TextProgress
from .spec import CONTROLLER_TS, StudyArgumentError, StudySpec
from .store import ChunkStore, parts_dir

__all__ = ["StudyRun", "code_version", "plan_study", "run_study"]

log = logging.getLogger(__name__)

ChunkCallback = Callable[[int, int, int], None]
"""``on_chunk(index, n_done, n_total)`` after each chunk is stored."""


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` did.

    Attributes
    ----------
    path : Path
        The result file.
    computed, skipped : int
        Chunks computed now, and taken from an earlier (interrupted) run.
    n_chunks : int
    dataset : xarray.Dataset
        The result, in memory.
    """

    path: Path
    computed: int
    skipped: int
    n_chunks: int
    dataset: object


def code_version() -> str:
    """``git describe --always --dirty`` of the source tree when it is a clone, else the package version."""
    root = Path(__file__).resolve().parents[2]
    if (root / ".git").exists():
        try:
            r = subprocess.run(["git", "describe", "--always", "--dirty", "--tags"], cwd=root,
                               capture_output=True, text=True, timeout=10, check=False)
            if r.returncode == 0 and r.stdout.strip():
                return "git " + r.stdout.strip()
        except (OSError, subprocess.SubprocessError):
            pass
    try:
        return "owpp-dash " + importlib.metadata.version("owpp-dash")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def plan_study(spec: StudySpec) -> tuple[AtlasGrid, AtlasDesign, list[np.ndarray]]:
    """The grid, the controllers designed at the design point, and the cells of each chunk."""
    spec.check()
    grid = atlas_grid(spec.params, spec.base, spec.options, x=spec.x, y=spec.y, n_x=spec.n_x,
                      n_y=spec.n_y, x_range=spec.x_range, y_range=spec.y_range)
    design = design_controllers(spec.params, spec.design_point, spec.options, input=spec.input,
                                output=spec.output, zeta=spec.zeta, pss_signal=spec.pss_signal,
                                Ts=CONTROLLER_TS,
                                neural=bool(NEURAL_CONTROLLERS.intersection(spec.controllers)))
    cells = np.arange(grid.size)
    chunks = [cells[i:i + spec.chunk_cells] for i in range(0, grid.size, spec.chunk_cells)]
    return grid, design, chunks


def run_study(spec: StudySpec, output: Path | str, *, scheduler: str | None = None,
              workers: int | None = None, fresh: bool = False, keep_parts: bool = False,
              progress: TextIO | bool = False, on_chunk: ChunkCallback | None = None) -> StudyRun:
    """Run (or resume) an atlas study and write its result file.

    Parameters
    ----------
    spec : StudySpec
    output : path
        The netCDF file to write; chunks go to ``<output>.parts/`` meanwhile.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:8786``); default: local processes.
    workers : int, optional
        Local processes (default: this machine's cores); 1 runs in this process.
    fresh : bool
        Discard chunks of an earlier run instead of resuming.
    keep_parts : bool
        Keep the parts directory after writing the file.
    progress : bool or text stream
        Draw a progress bar (True: on stderr).
    on_chunk : callable, optional
        ``on_chunk(index, n_done, n_total)`` after each chunk is stored (an
        exception it raises stops the study, leaving the stored chunks to resume).

    Returns
    -------
    StudyRun

    Notes
    -----
    Local worker processes start from a fresh interpreter (``forkserver``) that
    imports the calling script's main module again, as with any
    ``multiprocessing`` pool: a script that calls this with ``workers > 1`` needs
    the ``if __name__ == "__main__":`` guard around the call.

    Raises
    ------
    StudyArgumentError
        A spec value, ``workers`` or ``scheduler`` out of range.
    StudyResumeError
        The parts directory holds another study's chunks (use ``fresh``).
    """
    if workers is not None and not (isinstance(workers, int) and 1 <= workers <= 1024):
        raise StudyArgumentError("--workers", f"must be an integer in [1, 1024], got {workers!r}")
    if scheduler is not None and not (isinstance(scheduler, str) and "://" in scheduler):
        raise StudyArgumentError("--scheduler", f"must be an address like tcp://host:8786, got "
                                 f"{scheduler!r}")
    output = Path(output)
    grid, design, chunks = plan_study(spec)
    version = code_version()
    store = ChunkStore(parts_dir(output), spec.digest(), version, len(chunks))
    done = store.open(fresh=fresh)
    todo = [ChunkTask(spec, grid, design, i, c) for i, c in enumerate(chunks) if i not in done]
    log.info("atlas study %s: %d chunks, %d done before, %d to compute on %s", spec.digest(),
             len(chunks), len(done), len(todo), scheduler or f"{workers or os.cpu_count()} local processes")
    bar = None
    if progress:
        bar = TextProgress(len(chunks), len(done), None if progress is True else progress)
    results = (dask_chunks(todo, scheduler) if scheduler else
               local_chunks(todo, workers or os.cpu_count() or 1))
    try:
        for index, arrays in results:
            store.write(index, arrays)
            if bar is not None:
                bar.update()
            if on_chunk is not None:
                on_chunk(index, len(store.done), len(chunks))
    finally:
        results.close()
        if bar is not None:
            bar.close()
    ds = assemble(spec, grid, ((c, store.read(i)) for i, c in enumerate(chunks)),
                  study_attrs(spec, grid, design, version))
    write_dataset(ds, output)
    if not keep_parts:
        store.remove()
    return StudyRun(output, len(todo), len(done), len(chunks), load_study(output))
