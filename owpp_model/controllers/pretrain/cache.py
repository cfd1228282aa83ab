"""Where pre-trained weights live: shipped (read-only) and the per-user cache.

* **Shipped** weights, ``owpp_model/data/neural_<key16>.pt``, come with the
  package for the paper's Table 1 points. They are only ever read.
* **New** weights go to the per-user cache directory :func:`user_cache_dir`:
  ``$OWPP_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/owpp-dash`` (if
  ``XDG_CACHE_HOME`` is set to an absolute path, as the XDG base-directory
  specification asks), else ``~/.cache/owpp-dash``; weights go to its
  ``weights/`` subdirectory. Nothing is written into the installed package.

A file is named by the first 16 hex digits of its :func:`~.weights.cache_key`
and carries the whole key, so a name collision is detected on load.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from owpp_model.cache_dir import user_cache_dir

__all__ = [
    "candidate_paths",
    "default_weights_path",
    "SHIPPED_DIR",
    "weights_file_name",
]

#: The package's own, read-only weights.
SHIPPED_DIR = Path(__file__).resolve().parents[2] / "data"


def weights_file_name(key: str) -> str:
    """``neural_<key[:16]>.pt``."""
    return f"neural_{key[:16]}.pt"


def default_weights_path(key: str, directory: str | Path | None = None) -> Path:
    """Where new weights for ``key`` are written.

    Parameters
    ----------
    key : str
        :func:`~.weights.cache_key`.
    directory : str or Path, optional
        Default ``user_cache_dir() / "weights"``.
    """
    base = Path(directory) if directory is not None else user_cache_dir() / "weights"
    return base / weights_file_name(key)


def candidate_paths(key: str, cache_dir: str | Path | None = None, *,
                    shipped: bool = True) -> Iterator[tuple[Path, bool]]:
    """Existing files that may hold the weights for ``key``, best first.

    Yields
    ------
    (path, writable) : (Path, bool)
        The shipped file first (``writable`` False), then the one in the
        cache directory (``writable`` True: it may be replaced).
    """
    if shipped:
        p = SHIPPED_DIR / weights_file_name(key)
        if p.is_file():
            yield p, False
    p = default_weights_path(key, cache_dir)
    if p.is_file():
        yield p, True
