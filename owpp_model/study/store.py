"""Chunk files, the manifest and the assembled result file.

While a study runs, every finished chunk is one ``chunk_NNNNN.npz`` in the
parts directory (``<output>.parts/``), written to a temporary name and moved
into place (``os.replace`` is atomic on one file system), and then listed in
``manifest.json`` (rewritten the same way). A study killed at any instant
leaves either a chunk that is complete and listed, complete and not yet
listed (it is recomputed), or a temporary file (ignored and overwritten):
never a half-written chunk that is taken as done. The manifest carries the
spec's digest and the code version; a resume into parts of another study or
another code version is refused. At the end the chunks are assembled into
one xarray Dataset, written as netCDF-4 (HDF5, engine h5netcdf) to a
temporary name and moved onto the output path, and the parts are removed.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

__all__ = ["ChunkStore", "StudyResumeError", "atomic_write_bytes", "parts_dir"]


class StudyResumeError(ValueError):
    """Parts on disk belong to another study or code version (the message says how to start afresh)."""


def parts_dir(output: Path) -> Path:
    """The directory of chunk files beside ``output``."""
    return output.with_name(output.name + ".parts")


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class ChunkStore:
    """The parts directory of one study.

    Parameters
    ----------
    directory : Path
    digest : str
        :meth:`StudySpec.digest`.
    code_version : str
    n_chunks : int
    """

    def __init__(self, directory: Path, digest: str, code_version: str, n_chunks: int) -> None:
        self.dir = Path(directory)
        self.digest, self.code_version, self.n_chunks = digest, code_version, int(n_chunks)
        self.done: set[int] = set()

    @property
    def manifest_path(self) -> Path:
        return self.dir / "manifest.json"

    def chunk_path(self, index: int) -> Path:
        return self.dir / f"chunk_{index:05d}.npz"

    def open(self, fresh: bool = False) -> set[int]:
        """Create the directory or take up the chunks already done; returns their indices.

        Raises
        ------
        StudyResumeError
            If the manifest is of another study (digest, chunk count) or code version.
        """
        if fresh and self.dir.exists():
            shutil.rmtree(self.dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        if self.manifest_path.exists():
            m = json.loads(self.manifest_path.read_text(encoding="utf-8"))
            theirs = (m.get("digest"), m.get("code_version"), m.get("n_chunks"))
            if theirs != (self.digest, self.code_version, self.n_chunks):
                raise StudyResumeError(
                    f"{self.dir} holds chunks of another study or code version (digest {theirs[0]}, "
                    f"code {theirs[1]}); this one is {self.digest}, code {self.code_version}. "
                    "Start afresh with --fresh (fresh=True) or choose another output")
            self.done = {i for i in m.get("done", []) if self.chunk_path(i).exists()}
        self._write_manifest()
        return set(self.done)

    def _write_manifest(self) -> None:
        m = {"digest": self.digest, "code_version": self.code_version, "n_chunks": self.n_chunks,
             "done": sorted(self.done)}
        atomic_write_bytes(self.manifest_path, json.dumps(m, indent=1).encode())

    def write(self, index: int, arrays: dict[str, np.ndarray]) -> None:
        """Store one chunk atomically, then list it in the manifest."""
        import io

        buf = io.BytesIO()
        np.savez(buf, **arrays)
        atomic_write_bytes(self.chunk_path(index), buf.getvalue())
        self.done.add(index)
        self._write_manifest()

    def read(self, index: int) -> dict[str, np.ndarray]:
        """One stored chunk."""
        with np.load(self.chunk_path(index), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}

    def remove(self) -> None:
        """Delete the parts directory (after the result file is written)."""
        shutil.rmtree(self.dir, ignore_errors=True)
