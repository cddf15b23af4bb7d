"""Build and run ffspace's exporter of Pinocchio's C++ algorithms on ``casadi::SX``.

The PyPI ``pin`` wheel has no ``pinocchio.casadi`` module, but it ships Pinocchio's
headers and libraries (under ``cmeel.prefix``), and the ``casadi`` wheel ships CasADi's
headers, its bundled Eigen and ``libcasadi.so``.  That is all a C++ compiler needs to
instantiate Pinocchio's templates on ``casadi::SX``.  The exporter
(``_pinocchio_sx/*.cpp``, shipped as package data) is generic: it reads any model saved
with ``pin.Model.saveToText`` and writes each algorithm as a serialised
``casadi.Function``.  So it is compiled once per (exporter source, pin, casadi) and
serves every robot; the functions of one model are cached by the model's text.

Cache layout, under :func:`cache_dir` (``$FFSPACE_CACHE_DIR``, else
``$XDG_CACHE_HOME/ffspace``, else ``~/.cache/ffspace``)::

    pinocchio-sx/<build key>/ffspace-pinocchio-sx        the compiled exporter
    pinocchio-sx/<build key>/build.json                  compiler, flags, compile time
    pinocchio-sx/<build key>/models/<model key>/*.casadi one model's functions
"""

from __future__ import annotations

import atexit
import fcntl
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import casadi as ca
import pinocchio as pin

from ..errors import ModelError

__all__ = [
    "CACHE_ENV",
    "CXX_ENV",
    "ExporterBuildError",
    "build_exporter",
    "build_key",
    "cache_dir",
    "compiler",
    "export_model",
    "exporter_path",
    "start_build",
]

CACHE_ENV = "FFSPACE_CACHE_DIR"
CXX_ENV = "CXX"

SOURCE_DIR = Path(__file__).resolve().parent / "_pinocchio_sx"
# main.cpp holds the model's deserialisation, the other two the algorithms: three
# translation units of similar weight, compiled in parallel.
TRANSLATION_UNITS = ("main.cpp", "dynamics.cpp", "derivatives.cpp")
EXECUTABLE = "ffspace-pinocchio-sx"

# The compile definitions Pinocchio's CMake package exports with its targets (the joint
# variant exceeds Boost.MPL's and Boost.Fusion's default sizes); PINOCCHIO_ENABLE_TEMPLATE_
# INSTANTIATION takes the double-precision instantiations from libpinocchio_default.
DEFINES = (
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
    "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
)
# -O1: the exporter only builds expression graphs once per model, so optimisation buys
# little at run time, and -O2 costs minutes more to compile.
OPT_FLAGS = ("-std=c++17", "-O1", "-w")

_COMPILER_HELP = (
    "the Pinocchio backend compiles a small C++ program against the installed pin and "
    "casadi wheels and needs a C++17 compiler: install one (Debian/Ubuntu: "
    "'sudo apt-get install g++'; Fedora: 'sudo dnf install gcc-c++'; macOS: "
    "'xcode-select --install'), or name it in $CXX; or use backend='own'"
)


class ExporterBuildError(ModelError):
    """The C++ exporter of the Pinocchio backend could not be built or run."""


def cache_dir() -> Path:
    """The cache folder of ffspace: ``$FFSPACE_CACHE_DIR``, ``$XDG_CACHE_HOME/ffspace`` or ``~/.cache/ffspace``.

    Returns
    -------
    pathlib.Path
        The folder (not created here).
    """
    from .._cache import cache_root

    return cache_root()


def compiler() -> str:
    """The C++ compiler: ``$CXX``, else the first of ``c++``, ``g++``, ``clang++`` on PATH.

    Returns
    -------
    str
        Path of the compiler.

    Raises
    ------
    ExporterBuildError
        If none is found, with how to get one.
    """
    named = os.environ.get(CXX_ENV)
    if named:
        found = shutil.which(named)
        if found is None:
            raise ExporterBuildError(f"${CXX_ENV} = {named!r} is not an executable; {_COMPILER_HELP}")
        return found
    for name in ("c++", "g++", "clang++"):
        found = shutil.which(name)
        if found is not None:
            return found
    raise ExporterBuildError(f"no C++ compiler found (tried $CXX, c++, g++, clang++); {_COMPILER_HELP}")


def _site_paths() -> tuple[Path, Path]:
    """The installed wheels' prefixes: ``cmeel.prefix`` (pin and Boost) and the casadi package."""
    import importlib.metadata  # (here: 35 ms to import, and only a build needs it)

    casadi_dir = Path(ca.__file__).resolve().parent
    candidates = []
    try:
        dist = importlib.metadata.distribution("pin")
        candidates.append(Path(str(dist.locate_file("cmeel.prefix"))))
    except importlib.metadata.PackageNotFoundError:
        pass
    # pinocchio/__init__.py lives in cmeel.prefix/lib/pythonX.Y/site-packages/pinocchio
    candidates.append(Path(pin.__file__).resolve().parents[4])
    for prefix in candidates:
        if (prefix / "include" / "pinocchio" / "autodiff" / "casadi.hpp").is_file():
            return prefix.resolve(), casadi_dir
    raise ExporterBuildError(
        "the Pinocchio backend needs Pinocchio's C++ headers, which the PyPI 'pin' wheel "
        f"installs under cmeel.prefix/include; not found (looked in "
        f"{', '.join(str(c) for c in candidates)})"
    )


def _flags() -> tuple[list[str], list[str]]:
    """Compile and link flags for the installed wheels.

    No rpath: the executable finds the libraries through ``LD_LIBRARY_PATH`` set by
    :func:`_run_env`, so one build serves every environment with the same pin and
    casadi versions, wherever they are installed.
    """
    prefix, casadi_dir = _site_paths()
    if not (casadi_dir / "include" / "casadi" / "casadi.hpp").is_file():
        raise ExporterBuildError(
            f"the casadi wheel's C++ headers are missing: {casadi_dir / 'include'} has no "
            "casadi/casadi.hpp (a casadi build without headers cannot be used)"
        )
    includes = [prefix / "include", casadi_dir / "include", casadi_dir / "include" / "eigen3"]
    compile_flags = [*OPT_FLAGS, "-fPIC", *(f"-D{d}" for d in DEFINES), *(f"-I{p}" for p in includes)]
    lib = prefix / "lib"
    link_flags = [
        f"-L{lib}", f"-L{casadi_dir}", "-lpinocchio_default", "-lboost_serialization", "-lcasadi",
    ]
    return compile_flags, link_flags


def _run_env() -> dict[str, str]:
    """The environment the exporter runs in: the wheels' library folders first."""
    prefix, casadi_dir = _site_paths()
    env = dict(os.environ)
    folders = [str(prefix / "lib"), str(casadi_dir)]
    if env.get("LD_LIBRARY_PATH"):
        folders.append(env["LD_LIBRARY_PATH"])
    env["LD_LIBRARY_PATH"] = os.pathsep.join(folders)
    return env


def build_key() -> str:
    """Key of one exporter build: hash of its sources, the pin and casadi versions, the flags.

    Paths are left out (see :func:`_flags`), so environments with the same versions share it.

    Returns
    -------
    str
        16 hexadecimal digits.
    """
    h = hashlib.sha256()
    for path in sorted(SOURCE_DIR.glob("*.[ch]pp")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    for part in (pin.__version__, ca.__version__, *OPT_FLAGS, *DEFINES):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:16]


def _build_dir() -> Path:
    return cache_dir() / "pinocchio-sx" / build_key()


def exporter_path() -> Path:
    """Where the compiled exporter of the installed wheels lives (built or not).

    Returns
    -------
    pathlib.Path
    """
    return _build_dir() / EXECUTABLE


@contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive lock file, so that concurrent processes build and export once."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _progress(message: str) -> None:
    print(f"ffspace: {message}", file=sys.stderr, flush=True)


# compilers running now: a build in a daemon thread dies with the interpreter, its
# compilers (in their own sessions) would not
_live: set[subprocess.Popen[bytes]] = set()


@atexit.register
def _stop_live_compilers() -> None:
    for proc in list(_live):
        _kill_group(proc)


def _kill_group(proc: subprocess.Popen[bytes]) -> None:
    """Stop a compiler driver started in its own session, with the compiler proper it runs."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def _compile(cxx: str, workdir: Path, jobs: int) -> dict[str, float]:
    """Compile the translation units, ``jobs`` at a time, and link; seconds per step."""
    compile_flags, link_flags = _flags()
    pending = list(TRANSLATION_UNITS)
    running: dict[str, tuple[subprocess.Popen[bytes], float, Path]] = {}
    seconds: dict[str, float] = {}
    objects = []
    failure = None
    try:
        while (pending or running) and failure is None:
            while pending and len(running) < jobs:
                unit = pending.pop(0)
                obj = workdir / (Path(unit).stem + ".o")
                log = workdir / (Path(unit).stem + ".log")
                with open(log, "w") as log_handle:
                    # own session, so that stopping a unit stops its cc1plus too
                    proc = subprocess.Popen(
                        [cxx, *compile_flags, "-c", str(SOURCE_DIR / unit), "-o", str(obj)],
                        stdout=log_handle, stderr=subprocess.STDOUT, start_new_session=True,
                    )
                running[unit] = (proc, time.perf_counter(), log)
                _live.add(proc)
                objects.append(obj)
            time.sleep(0.2)
            for unit, (proc, start, log) in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[unit]
                _live.discard(proc)
                seconds[unit] = time.perf_counter() - start
                if proc.returncode != 0:
                    failure = (unit, log)
    finally:
        # a failed unit, an interrupt (Ctrl-C does not reach the compilers' own sessions)
        for proc, _, _ in running.values():
            _kill_group(proc)
            _live.discard(proc)
    if failure is not None:
        unit, log = failure
        tail = log.read_text(errors="replace")[-3000:]
        raise ExporterBuildError(
            f"compiling the Pinocchio exporter failed in {unit} ({cxx}); last output:\n{tail}"
        )
    start = time.perf_counter()
    link = subprocess.run(
        [cxx, *map(str, objects), "-o", str(workdir / EXECUTABLE), *link_flags],
        capture_output=True, text=True,
    )
    seconds["link"] = time.perf_counter() - start
    if link.returncode != 0:
        raise ExporterBuildError(
            f"linking the Pinocchio exporter failed ({cxx}):\n{(link.stdout + link.stderr)[-3000:]}"
        )
    return seconds


def build_exporter(jobs: int | None = None, quiet: bool = False) -> Path:
    """The compiled exporter, compiling it first if the cache has none for these wheels.

    Waits for a build started by :func:`start_build` (and raises its error, if any).

    Parameters
    ----------
    jobs
        Translation units compiled at once; default ``min(3, os.cpu_count())``.
    quiet
        Do not print the progress message.

    Returns
    -------
    pathlib.Path
        The executable.

    Raises
    ------
    ExporterBuildError
        If no compiler is found, the headers are missing, or compiling or linking fails.
    """
    _wait_for_background()
    return _build(jobs, quiet)


def _build(jobs: int | None, quiet: bool) -> Path:
    target = exporter_path()
    if target.is_file():
        return target
    cxx = compiler()
    build_dir = target.parent
    with _locked(build_dir.parent / f"{build_dir.name}.lock"):
        if target.is_file():  # another process built it while we waited
            return target
        jobs = jobs or min(len(TRANSLATION_UNITS), os.cpu_count() or 1)
        if not quiet:
            _progress(
                f"compiling Pinocchio {pin.__version__}'s algorithms on casadi::SX "
                f"(CasADi {ca.__version__}) with {cxx}, {jobs} job(s); this happens once per "
                f"pin/casadi version and takes a few minutes; cache: {build_dir}"
            )
        start = time.perf_counter()
        with tempfile.TemporaryDirectory(dir=build_dir.parent, prefix=".build-") as tmp:
            workdir = Path(tmp)
            seconds = _compile(cxx, workdir, jobs)
            total = time.perf_counter() - start
            build_dir.mkdir(parents=True, exist_ok=True)
            record = {
                "compiler": cxx,
                "jobs": jobs,
                "pin": pin.__version__,
                "casadi": ca.__version__,
                "flags": _flags()[0],
                "seconds": seconds,
                "wall_seconds": total,
            }
            (build_dir / "build.json").write_text(json.dumps(record, indent=2))
            os.replace(workdir / EXECUTABLE, target)
        if not quiet:
            _progress(f"Pinocchio exporter built in {total:.0f} s: {target}")
    return target


_background: dict[str, threading.Thread] = {}
_background_errors: dict[str, BaseException] = {}


def start_build() -> None:
    """Start :func:`build_exporter` in a background thread, if not built and not started.

    The compile runs in child processes, so Python keeps working meanwhile; the next
    :func:`build_exporter` or :func:`export_model` (so the first
    ``SymbolicDynamics(model, backend="pinocchio")``) waits for it.  Errors surface
    there, not here.
    """
    if exporter_path().is_file() or "build" in _background:
        return

    def run() -> None:
        try:
            _build(None, False)
        except BaseException as error:  # reported by wait_for_build
            _background_errors["build"] = error

    thread = threading.Thread(target=run, name="ffspace-pinocchio-build", daemon=True)
    _background["build"] = thread
    thread.start()


def _wait_for_background() -> None:
    thread = _background.get("build")
    if thread is not None and thread is not threading.current_thread():
        thread.join()
        error = _background_errors.pop("build", None)
        del _background["build"]
        if error is not None:
            raise error


def model_key(model_text: str) -> str:
    """Key of one model's exported functions: hash of its ``saveToText`` text.

    Parameters
    ----------
    model_text
        What ``pin.Model.saveToText`` wrote.

    Returns
    -------
    str
        16 hexadecimal digits.
    """
    return hashlib.sha256(model_text.encode()).hexdigest()[:16]


def _model_text(model: pin.Model, folder: Path) -> str:
    path = folder / "model.txt"
    model.saveToText(str(path))
    return path.read_text()


def export_model(model: pin.Model) -> dict[str, ca.Function]:
    """Pinocchio's algorithms on ``casadi::SX`` for one model, from the cache or the exporter.

    Parameters
    ----------
    model
        The Pinocchio model (any joints Pinocchio supports; its gravity is honoured).

    Returns
    -------
    dict of str to casadi.Function
        ``crba``, ``rnea``, ``nle``, ``aba``, ``coriolis``, ``com``,
        ``centroidal_momentum``, ``integrate``, ``difference``, ``rnea_derivatives``,
        ``aba_derivatives``, ``frame_placements``, ``frame_velocities``,
        ``frame_jacobians`` (see ``_pinocchio_sx/*.cpp`` for their inputs and outputs).

    Raises
    ------
    ExporterBuildError
        If the exporter cannot be built, or fails on this model.
    """
    exe = build_exporter()
    models_dir = exe.parent / "models"
    models_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=models_dir, prefix=".model-") as tmp:
        text = _model_text(model, Path(tmp))
        key = model_key(text)
        final = models_dir / key
        with _locked(models_dir / f"{key}.lock"):
            if not (final / "manifest.txt").is_file():
                out = Path(tmp) / "functions"
                out.mkdir()
                run = subprocess.run(
                    [str(exe), str(Path(tmp) / "model.txt"), str(out)],
                    capture_output=True, text=True, env=_run_env(),
                )
                if run.returncode != 0:
                    raise ExporterBuildError(
                        f"the Pinocchio exporter failed on model {model.name!r} "
                        f"(exit {run.returncode}): {(run.stdout + run.stderr).strip()[-2000:]}"
                    )
                if final.exists():
                    shutil.rmtree(final)
                os.replace(out, final)
    return _load(final, model)


def _load(folder: Path, model: pin.Model) -> dict[str, ca.Function]:
    lines = (folder / "manifest.txt").read_text().split("\n")
    sizes = [int(x) for x in lines[0].split()]
    if sizes != [model.nq, model.nv, model.njoints, model.nframes]:
        raise ExporterBuildError(
            f"{folder / 'manifest.txt'}: sizes {sizes} do not match the model "
            f"(nq, nv, njoints, nframes) = {(model.nq, model.nv, model.njoints, model.nframes)}"
        )
    return {name: ca.Function.load(str(folder / f"{name}.casadi")) for name in lines[1:] if name}
