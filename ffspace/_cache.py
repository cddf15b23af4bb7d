"""Where ffspace keeps what it computes once per machine (compiled functions, verdicts).

One home for the folder's name, read by the Pinocchio exporter's build
(:mod:`ffspace.dynamics._pinocchio_build`), the compiled node functions of the
GPM (:mod:`ffspace.ocp._compiled`) and the cached yourdfpy verdicts
(:mod:`ffspace.model.urdf`).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["CACHE_ENV", "cache_root"]

#: Environment variable that moves the cache folder (CI points it at an empty one).
CACHE_ENV = "FFSPACE_CACHE_DIR"


def cache_root() -> Path:
    """The cache folder of ffspace: ``$FFSPACE_CACHE_DIR``, ``$XDG_CACHE_HOME/ffspace`` or ``~/.cache/ffspace``.

    Returns
    -------
    pathlib.Path
        The folder (not created here).
    """
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "ffspace"
