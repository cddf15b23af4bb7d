"""What ffspace may write over: its own output folders and files, and its own temporaries, nothing else.

One rule for every command that writes (``solve``, ``reproduce``, ``sweep``,
``map``, ``mount -o``, ``play --html``, ``export --mcap``, and the Python functions behind them):

* A **results folder** is replaced only when it does not exist, is empty, or
  is one ffspace wrote: it holds the manifest :data:`MANIFEST` and nothing
  that the manifest does not list (a note the user added, a problem file
  moved in, is a reason to refuse).  The working folder, a folder that holds
  it, and a folder that holds one of the run's inputs are refused whatever
  they contain.
* A **growing folder** (a sweep's) is written into, never replaced; it must be
  empty, new, or carry a manifest of that kind.
* A **single file** (a servicer URDF, a playback page) is overwritten only when
  it is absent or carries ffspace's mark in its first bytes, and never when it
  is one of the run's inputs.
* A **temporary** is named ``.<target>.ffspace-p<PID>-<token>.<tmp|old>`` (a
  name no user would choose); a temporary folder also holds a manifest from
  the moment it exists.  Cleanup removes only entries with such a name whose
  process is gone, and only folders whose manifest proves them ffspace's.

A refusal is an :class:`OutputRefused` naming the path and the reason; it is
raised before anything is written.
"""

from __future__ import annotations

import json
import os
import re
import secrets
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .errors import FFSpaceError

__all__ = ["MANIFEST", "OutputRefused", "check_replaceable_dir", "check_replaceable_file", "claim_growing_dir",
           "is_own_temporary", "read_manifest", "temporary_name", "write_manifest"]

#: The manifest file ffspace writes into every folder it owns.
MANIFEST = ".ffspace-output.json"

# Manifest kinds of results folders that another results run may replace.
_REPLACEABLE_KINDS = ("results", "temporary")

_TEMP_TAG = "ffspace-p"


class OutputRefused(FFSpaceError):
    """An output path that ffspace will not write over (it would lose or mix up a user's files)."""


def _real(path: str | os.PathLike[str]) -> Path:
    # symbolic links resolved (a --out that is a link names the folder it points at), a missing
    # tail kept as written
    return Path(os.path.realpath(os.path.abspath(path)))


def _inside(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


def temporary_name(target_name: str, suffix: str = ".tmp") -> str:
    """A fresh temporary's name for ``target_name``: ``.<target>.ffspace-p<PID>-<token><suffix>``.

    Parameters
    ----------
    target_name
        The final file or folder's name.
    suffix
        ``.tmp`` (being written) or ``.old`` (being removed), optionally followed
        by an extension some loader needs (``.tmp.urdf``).

    Returns
    -------
    str
    """
    return f".{target_name}.{_TEMP_TAG}{os.getpid()}-{secrets.token_hex(6)}{suffix}"


def _temporary_pattern(target_name: str) -> re.Pattern[str]:
    return re.compile(r"^\." + re.escape(target_name) + r"\." + _TEMP_TAG
                      + r"(?P<pid>\d+)-(?P<token>[0-9a-f]{12})\.(tmp|old)(\.[A-Za-z0-9]+)?$")


def is_own_temporary(entry: Path, target_name: str) -> int | None:
    """The writer's PID if ``entry`` is provably one of ffspace's temporaries for ``target_name``.

    Its name must be exactly what :func:`temporary_name` makes, and a folder
    must hold a manifest (:data:`MANIFEST`) that ffspace wrote.

    Parameters
    ----------
    entry
        A folder entry next to the target.
    target_name
        The target's name.

    Returns
    -------
    int or None
        The PID in the name, or None when the entry is not provably ffspace's.
    """
    match = _temporary_pattern(target_name).match(entry.name)
    if match is None:
        return None
    if entry.is_dir() and not entry.is_symlink() and read_manifest(entry) is None:
        return None
    return int(match.group("pid"))


def write_manifest(folder: Path, kind: str, command: str = "", files: Iterable[str] | None = None) -> None:
    """Write (or rewrite) the manifest of a folder ffspace owns.

    Parameters
    ----------
    folder
        The folder.
    kind
        ``"results"`` (replaced as a whole by the next run), ``"sweep"`` (grows),
        ``"temporary"`` (being written).
    command
        The command that wrote it, for a reader.
    files
        Every entry ffspace put there, relative to the folder (``/``-separated);
        None to list what the folder holds now.
    """
    from . import __version__

    if files is None:
        files = _entries(folder)
    record = {"written_by": f"ffspace {__version__}", "kind": kind, "command": command,
              "files": sorted(set(files) - {MANIFEST})}
    (folder / MANIFEST).write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The manifest of a folder, or None when it has none ffspace could have written.

    Parameters
    ----------
    folder
        The folder.

    Returns
    -------
    dict or None
    """
    path = folder / MANIFEST
    try:
        if path.is_symlink() or not path.is_file() or path.stat().st_size > 4_000_000:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):  # unreadable, not UTF-8 or JSON, nested too deeply
        return None
    if (not isinstance(data, dict) or not str(data.get("written_by", "")).startswith("ffspace")
            or not isinstance(data.get("kind"), str) or not isinstance(data.get("files"), list)
            or not all(isinstance(f, str) for f in data["files"])):
        return None
    return data


def _entries(folder: Path) -> list[str]:
    # every file, folder and link below ``folder`` (links not followed), relative, /-separated
    out = []
    for root, dirs, files in os.walk(folder, followlinks=False):
        rel = Path(root).relative_to(folder)
        for name in dirs + files:
            out.append((rel / name).as_posix())
    return out


def _common_refusals(real: Path, given: str | os.PathLike[str], inputs: Iterable[str | os.PathLike[str]],
                     option: str, what: str) -> None:
    cwd = _real(Path.cwd())
    if _inside(cwd, real):
        which = "is the working folder" if real == cwd else f"holds the working folder {cwd}"
        raise OutputRefused(f"{given}: {option} {which}; ffspace writes its {what} into a folder of its own, "
                            f"replaced as a whole: choose a new folder (e.g. {option} results)")
    for item in inputs:
        item_real = _real(item)
        if _inside(item_real, real):
            raise OutputRefused(f"{given}: {option} holds this run's input {item}; ffspace replaces its {what} "
                                f"as a whole and would delete it: choose a new folder (e.g. {option} results)")


def check_replaceable_dir(out_dir: str | os.PathLike[str], inputs: Iterable[str | os.PathLike[str]] = (),
                          option: str = "--out", what: str = "results folder") -> Path:
    """Refuse a results folder that ffspace may not replace; return its real path.

    Parameters
    ----------
    out_dir
        The folder asked for (a symbolic link names the folder it points at).
    inputs
        The run's input files (problem, URDF, guess): a folder holding one is refused.
    option
        How the user named the folder, for the message.
    what
        What ffspace writes there, for the message.

    Returns
    -------
    pathlib.Path
        The folder with every symbolic link resolved (where the results go).

    Raises
    ------
    OutputRefused
        If the folder is the working folder or holds it, holds an input, is
        not a folder, or is a non-empty folder that is not a results folder
        ffspace wrote (no manifest, another kind, or entries the manifest does
        not list).
    """
    real = _real(out_dir)
    _common_refusals(real, out_dir, inputs, option, what)
    if not os.path.lexists(real):
        return real
    if not real.is_dir():
        raise OutputRefused(f"{out_dir}: {option} exists and is not a folder; choose a new folder")
    try:
        present = _entries(real)
    except OSError as exc:
        raise OutputRefused(f"{out_dir}: {option} cannot be read ({exc.strerror}); choose a new folder") from None
    if not present:
        return real
    manifest = read_manifest(real)
    if manifest is None:
        shown = ", ".join(sorted(present)[:3]) + (f" and {len(present) - 3} more" if len(present) > 3 else "")
        raise OutputRefused(
            f"{out_dir}: {option} is not empty ({shown}) and is not a {what} ffspace wrote (it has no "
            f"{MANIFEST}); ffspace replaces only an empty folder or one of its own: choose a new folder")
    if manifest["kind"] not in _REPLACEABLE_KINDS:
        raise OutputRefused(
            f"{out_dir}: {option} holds a {manifest['kind']} ffspace wrote ({manifest.get('command') or 'unknown'}"
            f" command), not a {what}; it is not replaced: choose a new folder")
    foreign = sorted(set(present) - set(manifest["files"]) - {MANIFEST})
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
        raise OutputRefused(
            f"{out_dir}: {option} holds {len(foreign)} entr{'y' if len(foreign) == 1 else 'ies'} ffspace did not "
            f"write there ({shown}); replacing the folder would delete {'it' if len(foreign) == 1 else 'them'}: "
            "move them out or choose a new folder")
    return real


def claim_growing_dir(out_dir: str | os.PathLike[str], kind: str, command: str,
                      inputs: Iterable[str | os.PathLike[str]] = (), legacy_marker: str | None = None,
                      option: str = "--out") -> Path:
    """Create or take back a folder that a run writes into without replacing it (a sweep's).

    Parameters
    ----------
    out_dir
        The folder asked for.
    kind
        The manifest kind (``"sweep"``).
    command
        The command, recorded in the manifest.
    inputs
        The run's input files: a folder holding one is refused.
    legacy_marker
        A file that marks such a folder written before manifests existed
        (``sweep.fingerprint``): the folder is taken and given a manifest.
    option
        How the user named the folder.

    Returns
    -------
    pathlib.Path
        The folder's real path (created, with its manifest).

    Raises
    ------
    OutputRefused
        As :func:`check_replaceable_dir`, and for a non-empty folder of another kind.
    """
    real = _real(out_dir)
    _common_refusals(real, out_dir, inputs, option, f"{kind} folder")
    if os.path.lexists(real) and not real.is_dir():
        raise OutputRefused(f"{out_dir}: {option} exists and is not a folder; choose a new folder")
    try:
        real.mkdir(parents=True, exist_ok=True)
        present = _entries(real)
    except OSError as exc:
        raise OutputRefused(f"{out_dir}: cannot create the {kind} folder: {exc.strerror}") from None
    manifest = read_manifest(real)
    if manifest is not None and manifest["kind"] == kind:
        return real
    if present and manifest is not None:
        raise OutputRefused(f"{out_dir}: {option} holds a {manifest['kind']} ffspace wrote, not a {kind}: "
                            "choose a new folder")
    if present and not (legacy_marker and (real / legacy_marker).is_file()):
        shown = ", ".join(sorted(present)[:3]) + (f" and {len(present) - 3} more" if len(present) > 3 else "")
        raise OutputRefused(
            f"{out_dir}: {option} is not empty ({shown}) and is not a {kind} folder ffspace wrote (it has no "
            f"{MANIFEST}): choose a new folder")
    try:
        write_manifest(real, kind, command, files=[])
    except OSError as exc:
        raise OutputRefused(f"{out_dir}: cannot write into the {kind} folder: {exc.strerror}") from None
    return real


def check_replaceable_file(path: str | os.PathLike[str], mark: bytes,
                           inputs: Iterable[str | os.PathLike[str]] = (), option: str = "--output") -> Path:
    """Refuse to overwrite a file ffspace did not write, or one of the run's inputs.

    Parameters
    ----------
    path
        The file asked for.
    mark
        What every file of this kind that ffspace writes holds in its first 4 KiB.
    inputs
        The run's input files.
    option
        How the user named the file.

    Returns
    -------
    pathlib.Path
        The file's real path.

    Raises
    ------
    OutputRefused
        If the file is an input, is not a regular file, or exists without the mark.
    """
    real = _real(path)
    for item in inputs:
        if _real(item) == real:
            raise OutputRefused(f"{path}: {option} is this run's input {item}; it would be overwritten: "
                                "choose another file name")
    if not os.path.lexists(real):
        return real
    if real.is_dir():
        raise OutputRefused(f"{path}: {option} is a folder; name a file in it")
    if not real.is_file():
        raise OutputRefused(f"{path}: {option} exists and is not a regular file; choose another file name")
    try:
        with open(real, "rb") as stream:
            head = stream.read(4096)
    except OSError as exc:
        raise OutputRefused(f"{path}: {option} exists and cannot be read ({exc.strerror}); "
                            "choose another file name") from None
    if mark not in head:
        raise OutputRefused(f"{path}: {option} exists and was not written by ffspace; it is not overwritten: "
                            "remove it or choose another file name")
    return real
