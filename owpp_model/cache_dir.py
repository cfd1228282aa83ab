"""The per-user cache directory: where new weights and the dashboard's served client go.

Its own module, free of torch, so that a caller that needs only the directory
(the dashboard's server at start-up, :mod:`owpp_dash.server.served_client`) does not
import the pre-training package (whose import loads torch, 1.7 s here).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["CACHE_ENV", "user_cache_dir"]

#: Environment variable that overrides the cache directory.
CACHE_ENV = "OWPP_CACHE_DIR"


def user_cache_dir() -> Path:
    """The per-user cache directory (not created here).

    ``$OWPP_CACHE_DIR``, else ``$XDG_CACHE_HOME/owpp-dash``, else
    ``~/.cache/owpp-dash``.
    """
    env = os.environ.get(CACHE_ENV, "")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / "owpp-dash"
    return Path.home() / ".cache" / "owpp-dash"
