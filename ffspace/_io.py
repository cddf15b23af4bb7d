"""Atomic writes of files and whole directories: a reader sees the old or the complete new one.

:func:`atomic_write_text` (and :func:`atomic_write_bytes`) for one file, :func:`atomic_output_dir` for a
results directory (written into a temporary sibling that takes the
directory's place only once everything is in it), :func:`write_json` for the
JSON files inside; :func:`clean_stale_temporaries` removes what killed runs
left behind.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import json
import math
import os
import shutil
import sys
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, BinaryIO, TextIO

from ._ownership import check_replaceable_dir, is_own_temporary, temporary_name, write_manifest
from .errors import FFSpaceError

__all__ = ["atomic_output_dir", "atomic_write_bytes", "atomic_write_text", "clean_stale_temporaries", "json_safe",
           "pid_alive", "temporary_sibling_dir", "write_json"]


def pid_alive(pid: int) -> bool:
    """Whether a process with this PID exists (one of another user's counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale_temporaries(target: str | os.PathLike[str], quiet: bool = False) -> list[Path]:
    """Remove what killed runs left next to ``target``: ffspace's own ``.tmp`` and ``.old`` entries.

    :func:`atomic_write_text` and the results directories write through a
    temporary sibling named by :func:`ffspace._ownership.temporary_name`
    (``.<name>.ffspace-p<PID>-<token>.tmp``, ``.old`` for a directory being
    replaced); a SIGKILL between its creation and the rename leaves it behind.
    An entry is removed only when it is provably ffspace's
    (:func:`ffspace._ownership.is_own_temporary`: that exact name, and a
    folder's manifest), owned by this user, and its writer's process is gone.
    A user's ``.res.backup.old`` is never touched.

    Parameters
    ----------
    target
        The file or directory that is about to be written.
    quiet
        Do not print the one line per removed entry on stderr.

    Returns
    -------
    list of pathlib.Path
        The entries removed.
    """
    target = Path(target).absolute()
    parent = target.parent
    try:
        entries = list(parent.iterdir())
    except OSError:
        return []
    removed = []
    for entry in entries:
        pid = is_own_temporary(entry, target.name)
        if pid is None:
            continue
        try:
            info = entry.lstat()
        except OSError:
            continue
        # the writer's PID decides: its own temporaries are this run's, a live writer's are in use
        if info.st_uid != os.getuid() or pid == os.getpid() or pid_alive(pid):
            continue
        try:
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
        except OSError:
            continue
        removed.append(entry)
        if not quiet:
            print(f"ffspace: removed {entry}, left by an interrupted earlier run", file=sys.stderr)
    return removed


def temporary_sibling_dir(target: str | os.PathLike[str], suffix: str = ".tmp") -> Path:
    """A fresh directory ``.<name>.ffspace-p<PID>-<token><suffix>`` next to ``target``, stale ones cleaned first.

    It holds a manifest from the start, which proves it ffspace's to a later cleanup.

    Parameters
    ----------
    target
        The directory that will be replaced by the new one.
    suffix
        Suffix of the new directory's name.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OSError
        If the directory cannot be created.
    """
    target = Path(target).absolute()
    clean_stale_temporaries(target)
    path = target.parent / temporary_name(target.name, suffix)
    os.mkdir(path, 0o700)
    write_manifest(path, "temporary", files=[])
    return path


def atomic_write_text(
    path: str | os.PathLike[str],
    write: Callable[[TextIO], object],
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

    Notes
    -----
    Temporaries of the same target left by killed runs are removed first
    (see :func:`clean_stale_temporaries`).
    """
    return _atomic_write(path, write, {"mode": "w", "newline": newline, "encoding": "utf-8"}, check, suffix)


def atomic_write_bytes(path: str | os.PathLike[str], write: Callable[[BinaryIO], object],
                       suffix: str = ".tmp") -> Path:
    """Write a binary file through a temporary file in its folder, then rename (as :func:`atomic_write_text`).

    Parameters
    ----------
    path
        The target file.
    write
        Called with the open temporary file (binary).
    suffix
        Suffix of the temporary file.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OSError
        If the folder cannot be written; whatever ``write`` raises.
    """
    return _atomic_write(path, write, {"mode": "wb"}, None, suffix)


def _atomic_write(path: str | os.PathLike[str], write: Callable[[Any], object], how: dict[str, Any],
                  check: Callable[[Path], None] | None, suffix: str) -> Path:
    path = Path(path)
    clean_stale_temporaries(path)
    tmp_path = path.parent / temporary_name(path.name, suffix)
    fd = os.open(tmp_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, **how) as stream:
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


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step with Linux ``renameat2``; False if unsupported."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    rc = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    return rc == 0


def _discard(tmp: Path, out_dir: Path) -> None:
    """Remove an abandoned temporary results directory, even while helpers still write into it.

    Figure helpers can still be writing when an interrupt unwinds the caller
    (they are stopped after it); a file one of them creates between
    ``rmtree``'s listing and its final ``rmdir`` would leave the directory
    behind.  Renamed first, the directory takes no new files (helpers open by
    path), and under a ``.old`` name the next run removes it if this one is
    killed half way.
    """
    gone = tmp.with_name(temporary_name(out_dir.name, ".old"))
    try:
        os.rename(tmp, gone)
    except OSError:
        gone = tmp
    shutil.rmtree(gone, ignore_errors=True)


@contextlib.contextmanager
def atomic_output_dir(out_dir: str | os.PathLike[str], inputs: Iterable[str | os.PathLike[str]] = (),
                      command: str = "", option: str = "--out") -> Iterator[Path]:
    """Write a results directory atomically, replacing only what ffspace may replace.

    Parameters
    ----------
    out_dir
        The directory the results should end up in.  It may be absent, empty,
        or a results folder ffspace wrote (then it is replaced as a whole);
        anything else is refused before anything is written (see
        :func:`ffspace._ownership.check_replaceable_dir`).  A symbolic link
        names the folder it points at, which is replaced; its parent is
        created if needed.
    inputs
        The run's input files: a folder holding one is refused.
    command
        The command writing it, recorded in the folder's manifest.
    option
        How the user named the folder, for messages.

    Yields
    ------
    pathlib.Path
        A fresh temporary directory next to ``out_dir`` to write into.

    Raises
    ------
    OutputRefused
        If ``out_dir`` may not be replaced.
    FFSpaceError
        If it cannot be created.
    """
    inputs = tuple(inputs)
    out_dir = check_replaceable_dir(out_dir, inputs, option)
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        tmp = temporary_sibling_dir(out_dir)  # also removes what killed runs left
    except OSError as exc:
        raise FFSpaceError(f"{out_dir}: cannot create the results directory: {exc.strerror}") from None
    try:
        yield tmp
        write_manifest(tmp, "results", command)
        # what was there may have changed while the run went on (a note saved into it meanwhile)
        check_replaceable_dir(out_dir, inputs, option)
    except BaseException:
        _discard(tmp, out_dir)
        raise
    os.chmod(tmp, 0o755)
    if not out_dir.exists():
        os.rename(tmp, out_dir)
        return
    if _exchange(tmp, out_dir):
        shutil.rmtree(tmp, ignore_errors=True)  # now holds the old results
        return
    old = out_dir.parent / temporary_name(out_dir.name, ".old")
    os.rename(out_dir, old)
    os.rename(tmp, out_dir)
    shutil.rmtree(old, ignore_errors=True)


def json_safe(value: Any) -> Any:
    """Turn numpy scalars/arrays, paths and non-finite floats into plain JSON values.

    Parameters
    ----------
    value
        Nested dicts, lists and tuples of numbers, strings, numpy values and paths.

    Returns
    -------
    object
        The same structure of JSON types; non-finite floats become ``None``
        (JSON has no NaN or infinity), paths their text.
    """
    import numpy as np

    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as indented JSON (see :func:`json_safe`).

    Parameters
    ----------
    path
        The output file; its folder must exist.
    data
        What to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    path.write_text(json.dumps(json_safe(data), indent=2) + "\n", encoding="utf-8")
    return path
