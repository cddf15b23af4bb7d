"""Atomic file writes: a reader sees the old file or the complete new one, never half of one."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

__all__ = ["atomic_write_text"]


def atomic_write_text(
    path: str | os.PathLike[str],
    write: Callable[[TextIO], None],
    newline: str | None = None,
    check: Callable[[Path], None] | None = None,
    suffix: str = ".tmp",
) -> Path:
    """Write a text file through a temporary file in its folder, then rename.

    Parameters
    ----------
    path
        The target file.
    write
        Called with the open temporary file.
    newline
        Passed to :func:`open` (``""`` for CSV).
    check
        Called with the finished temporary file before the rename; an
        exception leaves the target as it was.  The temporary file sits next to
        the target, so relative paths inside it resolve as they will for the
        real file.
    suffix
        Suffix of the temporary file (some loaders go by the extension).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OSError
        If the folder cannot be written; whatever ``write`` or ``check`` raise.
    """
    path = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    tmp_path = Path(tmp_name)
    try:
        with os.fdopen(fd, "w", newline=newline, encoding="utf-8") as stream:
            write(stream)
        # mkstemp creates the file 0600; give it the usual umask-derived mode.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        if check is not None:
            check(tmp_path)
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path
