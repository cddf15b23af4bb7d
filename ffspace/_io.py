"""Atomic writes of files and whole directories: a reader sees the old or the complete new one.

:func:`atomic_write_text` for one file, :func:`atomic_output_dir` for a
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
import re
import secrets
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TextIO

from .errors import FFSpaceError

__all__ = ["atomic_output_dir", "atomic_write_text", "clean_stale_temporaries", "json_safe", "pid_alive",
           "temporary_sibling_dir", "write_json"]


def _process_start_time() -> float:
    """When this process started (seconds since the epoch)."""
    try:
        # field 22 of /proc/self/stat: start time in clock ticks after boot
        stat = Path("/proc/self/stat").read_text()
        ticks = int(stat.rsplit(")", 1)[1].split()[19])
        boot = next(float(line.split()[1]) for line in Path("/proc/stat").read_text().splitlines()
                    if line.startswith("btime "))
        return boot + ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, StopIteration):
        return time.time() - time.process_time()  # no /proc: an estimate, earlier than now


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
    """Remove what killed runs left next to ``target``: ``.NAME.XXXX.tmp`` (and ``.old``) entries.

    :func:`atomic_write_text` and the results directories write through a
    temporary sibling named ``.<name>.<random>.tmp`` (``.tmp.urdf`` and the
    like for files, ``.old`` for a directory being replaced); a SIGKILL
    between its creation and the rename leaves it behind for ever.  An entry
    is stale when it is owned by this user and, if its name carries the PID of
    its writer (``.<name>.p<PID>-<random>``), that process is gone (not this
    one); a name without a PID must also be older than this process.  Entries
    of runs still going are left alone.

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
    pattern = re.compile(
        r"^\." + re.escape(target.name) + r"\.(p(?P<pid>\d+)-)?[A-Za-z0-9_]+\.(tmp|old)(\.[A-Za-z0-9]+)?$"
    )
    try:
        entries = list(parent.iterdir())
    except OSError:
        return []
    started = _process_start_time()
    removed = []
    for entry in entries:
        match = pattern.match(entry.name)
        if match is None:
            continue
        try:
            info = entry.lstat()
        except OSError:
            continue
        if info.st_uid != os.getuid():
            continue
        pid = match.group("pid")
        if pid is not None:
            # the writer's PID decides: its own temporaries are this run's, a live writer's are in use.
            # (No age test here: /proc's boot time has whole seconds, so an entry a killed run wrote
            # in the second before this process started could look younger than it.)
            if int(pid) == os.getpid() or pid_alive(int(pid)):
                continue
        elif info.st_mtime >= started:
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
    """A fresh directory ``.<name>.p<PID>-<random><suffix>`` next to ``target``, stale ones cleaned first.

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
    return Path(tempfile.mkdtemp(prefix=f".{target.name}.p{os.getpid()}-", suffix=suffix, dir=target.parent))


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
    path = Path(path)
    clean_stale_temporaries(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.p{os.getpid()}-", suffix=suffix, dir=path.parent)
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
    gone = tmp.with_name(f".{out_dir.name}.p{os.getpid()}-{secrets.token_hex(4)}.old")
    try:
        os.rename(tmp, gone)
    except OSError:
        gone = tmp
    shutil.rmtree(gone, ignore_errors=True)


@contextlib.contextmanager
def atomic_output_dir(out_dir: str | os.PathLike[str]) -> Iterator[Path]:
    """Write a results directory atomically.

    Parameters
    ----------
    out_dir
        The directory the results should end up in; it may exist (it is
        then replaced as a whole) and its parent is created if needed.

    Yields
    ------
    pathlib.Path
        A fresh temporary directory next to ``out_dir`` to write into.

    Raises
    ------
    FFSpaceError
        If ``out_dir`` exists and is not a directory, or cannot be created.
    """
    out_dir = Path(out_dir).absolute()
    if out_dir.exists() and not out_dir.is_dir():
        raise FFSpaceError(f"{out_dir}: exists and is not a directory")
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        tmp = temporary_sibling_dir(out_dir)  # also removes what killed runs left
    except OSError as exc:
        raise FFSpaceError(f"{out_dir}: cannot create the results directory: {exc.strerror}") from None
    try:
        yield tmp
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
    old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".old", dir=out_dir.parent))
    os.rmdir(old)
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
