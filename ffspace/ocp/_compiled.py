"""Per-node derivative functions compiled to C and cached on disk between processes.

IPOPT evaluates the node Hessian, Jacobian and gradient functions
(:mod:`ffspace.ocp._derivatives`) at every collocation point in every
iteration; in CasADi's SX virtual machine that is most of a small problem's
solve (the paper's node Hessian: 10 000 instructions, 7-10 ms for 80 points;
compiled, about 1 ms, bit-identical outputs).  Compiling takes one to a few
seconds, longer than the whole solve, so:

* the first solve of a problem generates the C source of its three node
  functions in-process (a few 10 ms) and starts one *supervised* compiler
  (``cc -O0``), then goes on with the virtual machine; a problem whose node
  functions are above :data:`EAGER_INSTRUCTIONS` (a 6- or 7-joint arm's) is
  compiled from its solve in a second process on, so that a one-off run never waits at
  exit for a compiler it does not use;
* the supervisor is a small Python process in its own process group that dies
  with its parent (``PR_SET_PDEATHSIG``) and takes ``cc`` and its
  sub-processes with it; the library is renamed into place only when whole;
* this process waits for its compilers when it exits (:func:`finish`, also
  run by ``atexit``) and stops them on Ctrl-C or SIGTERM: no compiler
  outlives the process that started it;
* later solves (in this process or any later one) load the library and the
  nonzero patterns stored beside it, and skip the symbolic differentiation.

The key hashes everything the library's content depends on: the CasADi
version, the compiler (resolved path, size, modification time) and its flags,
the source of this module and of ``_derivatives.py`` (the generator), and the
problem's serialised functions with its dimensions; a changed problem,
compiler or code never meets a stale library.  ``-O0`` compiles four times
faster than ``-O1`` (0.7 s against 3 s for the paper's Hessian) for a library
about as fast; no ``-march`` flag, so no fused multiply-adds: the outputs are
the virtual machine's bit for bit.

The folder is ``<cache>/gpm-node`` (:func:`ffspace._cache.cache_root`).
``FFSPACE_COMPILE=0``, not Linux, no C compiler, an MX problem, a function above
:data:`MAX_INSTRUCTIONS` or a folder that cannot be written: interpreted, as
before, with the same answers.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["COMPILE_ENV", "EAGER_INSTRUCTIONS", "MAX_CACHE_BYTES", "MAX_INSTRUCTIONS", "MAX_LIBRARIES",
           "CachedNodeFunctions", "cache_dir", "finish", "load", "pending", "problem_key", "prune", "start",
           "terminate"]

#: ``FFSPACE_COMPILE=0`` switches compiling and loading off.
COMPILE_ENV = "FFSPACE_COMPILE"

#: Largest SX function compiled at the first solve of a problem (instructions; the paper's node
#: Hessian has 10-12 000, compiled in about 1 s).
EAGER_INSTRUCTIONS = 50_000

#: Largest SX function compiled at all.  Between the two the compiler starts at the second solve
#: of the same problem (:func:`start` leaves a marker at the first): a 6- or 7-joint arm's node
#: Hessian (120 000-250 000 instructions) takes 6-15 s to compile, which a process that solved
#: once would wait for at exit, while a problem solved again (another target, a sweep, a
#: benchmark) then runs 2-3 times faster (UR5: 1.66 -> 0.62 CPU s; xArm7 3.5 -> 1.5).
MAX_INSTRUCTIONS = 400_000

#: Compiler flags (part of the key).
CFLAGS = ("-O0", "-fPIC", "-shared")

#: How long :func:`finish` waits for the compilers at exit before stopping them (s).
EXIT_WAIT_S = 120.0

#: Libraries kept in the folder: starting one more removes the least recently used beyond this
#: (a library is touched when loaded), so that problems solved once do not pile up (about
#: 0.2 MB each).
MAX_LIBRARIES = 200

#: ... and at most this many bytes of libraries (a 7-joint arm's is about 7 MB).
MAX_CACHE_BYTES = 500_000_000

#: (row, column) indices of the nonzeros of a node function's output.
Pattern = tuple[np.ndarray, np.ndarray]

#: The node functions, by their CasADi names (also their symbols in the library).
NODE_NAMES = ("gpm_node_hess", "gpm_node_jac", "gpm_node_grad")

#: Supervisors started by this process, and the libraries they build.
_STARTED: list[tuple[subprocess.Popen[bytes], Path]] = []
_ATEXIT = {"registered": False}


def cache_dir() -> Path | None:
    """Return the folder of the compiled node functions, or None when compiling is off.

    Returns
    -------
    pathlib.Path or None
        ``<cache>/gpm-node``; None with ``FFSPACE_COMPILE=0``.
    """
    if os.environ.get(COMPILE_ENV, "").strip() == "0":
        return None
    from .._cache import cache_root

    return cache_root() / "gpm-node"


def _compiler() -> tuple[str, str] | None:
    """The C compiler (``$CC``, else ``cc``, else ``gcc``) and its identity, or None."""
    path = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if path is None:
        return None
    real = os.path.realpath(path)
    try:
        info = os.stat(real)
    except OSError:
        return None
    return path, f"{real}:{info.st_size}:{info.st_mtime_ns}"


_SOURCE: dict[str, str] = {}


def _source_digest() -> str:
    """Digest of the modules whose code decides what the node functions and their C compute."""
    if "digest" not in _SOURCE:
        here = Path(__file__).resolve().parent
        h = hashlib.sha256()
        for name in ("_derivatives.py", "_compiled.py"):
            h.update((here / name).read_bytes())
        _SOURCE["digest"] = h.hexdigest()
    return _SOURCE["digest"]


def problem_key(functions: Sequence[ca.Function | None], *extra: object) -> str | None:
    """Return the key of a problem's compiled node functions, or None when they cannot be compiled.

    Parameters
    ----------
    functions
        The problem's own functions (dynamics, costs, constraints; None skipped).
    *extra
        Further values that shape the node functions (dimensions).

    Returns
    -------
    str or None
        32 hexadecimal digits; None with compiling off, without a compiler, off
        Linux, or when a function is not an SX function (an MX graph is not hashed).
    """
    present = [f for f in functions if f is not None]
    # Linux only: the supervisor's death signal (PR_SET_PDEATHSIG) is what guarantees that no
    # compiler outlives its parent; elsewhere the functions stay interpreted
    if not sys.platform.startswith("linux") or cache_dir() is None or \
            not all(f.is_a("SXFunction") for f in present):
        return None
    cc = _compiler()
    if cc is None:
        return None
    h = hashlib.sha256(_source_digest().encode())
    for part in (ca.__version__, cc[1], " ".join(CFLAGS), platform.machine(), sys.platform):
        h.update(b"\0" + part.encode())
    for f in functions:
        h.update(b"\0|" if f is None else b"\0" + f.serialize().encode())
    h.update(repr(extra).encode())
    return h.hexdigest()[:32]


def _paths(key: str) -> tuple[Path, Path]:
    directory = cache_dir()
    assert directory is not None
    return directory / f"gpm_node-{key}.so", directory / f"gpm_node-{key}.json"


@dataclass(frozen=True)
class CachedNodeFunctions:
    """Node functions of a problem loaded from the cache.

    Attributes
    ----------
    functions
        ``(hess, jac, grad)``, compiled (``grad`` None without a running cost).
    patterns
        Their (row, column) nonzero patterns, in the same order.
    curved_controls
        See :class:`~ffspace.ocp._derivatives.NodeFunctions`.
    """

    functions: tuple[ca.Function, ca.Function, ca.Function | None]
    patterns: tuple[Pattern, Pattern, Pattern | None]
    curved_controls: np.ndarray


def load(key: str | None, has_grad: bool) -> CachedNodeFunctions | None:
    """Return the compiled node functions of a problem, or None if the cache does not hold them.

    Parameters
    ----------
    key
        :func:`problem_key` of the problem (None: nothing to load).
    has_grad
        Whether the problem has a running cost (a gradient function).

    Returns
    -------
    CachedNodeFunctions or None
    """
    if key is None or cache_dir() is None:
        return None
    library, meta = _paths(key)
    if not library.is_file() or not meta.is_file():
        return None
    names = NODE_NAMES if has_grad else NODE_NAMES[:2]
    try:
        # (JSON, not .npz: np.load of an archive imports zipfile, 10 ms of every first solve)
        data = json.loads(meta.read_text(encoding="utf-8"))
        patterns: list[Pattern | None] = [
            (np.asarray(data[f"{n}_rows"], dtype=int), np.asarray(data[f"{n}_cols"], dtype=int)) for n in names]
        curved = np.asarray(data["curved_controls"], dtype=bool)
        functions: list[ca.Function | None] = [ca.external(name, str(library)) for name in names]
    except (OSError, RuntimeError, ValueError, KeyError, TypeError):  # a broken or foreign file: build anew
        return None
    with contextlib.suppress(OSError):  # used: the last to be pruned (see prune)
        os.utime(library)
    if not has_grad:
        functions.append(None)
        patterns.append(None)
    return CachedNodeFunctions(tuple(functions), tuple(patterns), curved)  # type: ignore[arg-type]


#: The supervisor: ``python -S -c _SUPERVISOR PARENT_PID WORKDIR LIBRARY META CC FLAG...``.  It
#: leads its own process group (so that one signal reaches cc and its cc1/as), dies with its
#: parent through PR_SET_PDEATHSIG = SIGTERM, and on SIGTERM stops the whole group, removes its
#: work folder and exits.  It renames the patterns, then the library into place: a library
#: present means both are whole.
_SUPERVISOR = r"""
import ctypes, os, shutil, signal, subprocess, sys
parent, (work, library, meta, cc), flags = int(sys.argv[1]), sys.argv[2:6], sys.argv[6:]
def stop(signum, frame):
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        os.killpg(0, signal.SIGTERM)
    finally:
        shutil.rmtree(work, ignore_errors=True)
        os._exit(1)
signal.signal(signal.SIGTERM, stop)
signal.signal(signal.SIGINT, signal.SIG_IGN)
if sys.platform.startswith("linux"):
    try:
        ctypes.CDLL(None).prctl(1, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        pass
if os.getppid() != parent:
    stop(signal.SIGTERM, None)
try:
    source, partial = os.path.join(work, "gpm_node.c"), os.path.join(work, "gpm_node.so")
    done = subprocess.call([cc, *flags, source, "-o", partial], stdin=subprocess.DEVNULL,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) == 0
    if done:
        os.replace(os.path.join(work, "gpm_node.json"), meta)
        os.replace(partial, library)
finally:
    shutil.rmtree(work, ignore_errors=True)
"""


def start(key: str | None, functions: Sequence[ca.Function | None], patterns: Sequence[Pattern | None],
          curved_controls: np.ndarray) -> bool:
    """Start compiling a problem's node functions into the cache; return whether a compiler started.

    Nothing happens when compiling is off, without a compiler, when a function
    is above :data:`MAX_INSTRUCTIONS` (or above :data:`EAGER_INSTRUCTIONS` at the first solve of
    the problem), when this process already started the
    same library, or when the folder cannot be written.

    Parameters
    ----------
    key
        :func:`problem_key` of the problem (None: nothing to do).
    functions, patterns
        ``(hess, jac, grad)`` and their nonzero patterns (``grad`` may be None).
    curved_controls
        See :class:`~ffspace.ocp._derivatives.NodeFunctions`.

    Returns
    -------
    bool
    """
    cc = _compiler()
    if key is None or cc is None or cache_dir() is None:
        return False
    present = [(f, rc) for f, rc in zip(functions, patterns) if f is not None and rc is not None]
    if any(not f.is_a("SXFunction") or f.n_instructions() > MAX_INSTRUCTIONS for f, _ in present):
        return False
    library, meta = _paths(key)
    if library.exists() or any(lib == library and proc.poll() is None for proc, lib in _STARTED):
        return False
    if any(f.n_instructions() > EAGER_INSTRUCTIONS for f, _ in present) and not _seen_before(library):
        return False
    try:
        library.parent.mkdir(parents=True, exist_ok=True)
        from .._io import clean_stale_temporaries

        clean_stale_temporaries(library, quiet=True)
        prune(MAX_LIBRARIES - 1)
        work = Path(tempfile.mkdtemp(prefix=f".{library.name}.p{os.getpid()}-", suffix=".tmp", dir=library.parent))
    except OSError:  # a read-only or full disk: stay interpreted
        return False
    try:
        meta_data: dict[str, list[bool] | list[int]] = {"curved_controls": [bool(c) for c in curved_controls]}
        for f, (rows, cols) in present:
            meta_data[f"{f.name()}_rows"] = [int(r) for r in rows]
            meta_data[f"{f.name()}_cols"] = [int(c) for c in cols]
        (work / "gpm_node.json").write_text(json.dumps(meta_data), encoding="utf-8")
        gen = ca.CodeGenerator("gpm_node.c", {"with_header": False})
        for f, _ in present:
            gen.add(f)
        gen.generate(str(work) + os.sep)
        proc = subprocess.Popen(
            [sys.executable, "-S", "-c", _SUPERVISOR, str(os.getpid()), str(work), str(library), str(meta), cc[0],
             *CFLAGS],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, process_group=0)
    except (OSError, RuntimeError):
        shutil.rmtree(work, ignore_errors=True)
        return False
    _STARTED.append((proc, library))
    if not _ATEXIT["registered"]:
        _ATEXIT["registered"] = True
        atexit.register(finish)
    return True


#: Markers this process left: a problem solved twice in one run (the least-effort reference,
#: then the constrained form) is still a first solve for the cache.
_MARKED: set[Path] = set()


def _seen_before(library: Path) -> bool:
    """Whether an earlier process solved this library's problem; leave the marker that says so if not."""
    marker = library.with_suffix(".seen")
    if marker in _MARKED:
        return False
    if marker.exists():
        return True
    with contextlib.suppress(OSError):
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.touch()
        _MARKED.add(marker)
    return False


def prune(keep: int = MAX_LIBRARIES) -> int:
    """Remove all but the ``keep`` most recently used libraries (and their patterns) from the cache.

    A library another process is loading at that moment fails to load there and is
    built anew; one already loaded stays usable (the open file outlives its name).

    Parameters
    ----------
    keep
        Libraries to keep.

    Returns
    -------
    int
        Libraries removed.
    """
    directory = cache_dir()
    if directory is None or not directory.is_dir():
        return 0
    found = []
    for library in directory.glob("gpm_node-*.so"):
        with contextlib.suppress(OSError):
            info = library.stat()
            found.append((info.st_mtime, info.st_size, library))
    found.sort(reverse=True)
    removed, total = 0, 0
    for rank, (_, size, library) in enumerate(found):
        total += size
        if rank < keep and total <= MAX_CACHE_BYTES:
            continue
        with contextlib.suppress(OSError):
            library.unlink()  # the library first: a library present means its patterns are too
            library.with_suffix(".json").unlink(missing_ok=True)
            library.with_suffix(".seen").unlink(missing_ok=True)
            removed += 1
    # markers of problems met once and never compiled: the most recent few thousand
    markers = []
    for marker in directory.glob("gpm_node-*.seen"):
        with contextlib.suppress(OSError):
            markers.append((marker.stat().st_mtime, marker))
    markers.sort(reverse=True)
    for _, marker in markers[10 * max(keep, 1):]:
        with contextlib.suppress(OSError):
            marker.unlink()
    return removed


def pending() -> int:
    """Return how many compilers started by this process are still running.

    Returns
    -------
    int
    """
    return sum(proc.poll() is None for proc, _ in _STARTED)


def finish(timeout_s: float = EXIT_WAIT_S) -> int:
    """Wait for the compilers started by this process; stop those still running after ``timeout_s``.

    Run at exit (``atexit``); benchmarks and tests call it to have the cache
    filled.  Ctrl-C while waiting stops them too.

    Parameters
    ----------
    timeout_s
        Longest wait for all of them together (s).

    Returns
    -------
    int
        How many libraries were written.
    """
    import time

    deadline = time.monotonic() + timeout_s
    try:
        for proc, _ in _STARTED:
            try:
                proc.wait(timeout=max(deadline - time.monotonic(), 0.0))
            except subprocess.TimeoutExpired:
                pass
    except BaseException:
        terminate()
        raise
    terminate()
    written = sum(lib.exists() for _, lib in _STARTED)
    _STARTED.clear()
    return written


def terminate() -> None:
    """Stop every compiler started by this process that is still running (their work is discarded)."""
    for proc, _ in _STARTED:
        if proc.poll() is None:
            try:
                proc.send_signal(signal.SIGTERM)  # the supervisor stops its process group
            except OSError:
                pass
    for proc, _ in _STARTED:
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except OSError:
                pass
            proc.wait()
