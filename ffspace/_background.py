"""Work off the critical path, in forked helper processes where the platform allows.

``ffspace solve`` spends about as long importing libraries that do not feed
the solve (yourdfpy for its check of the URDF, about a second with trimesh and
SciPy; matplotlib for the figures, half a second) and rendering figures as it
spends solving.  :class:`Background` runs that work in helper processes forked
at the start (they import what they will need while the parent solves) and
falls back to running it inline where ``fork`` is unavailable or unsafe
(Windows, macOS) or when asked to.  Results come back as futures; an
exception in a helper is re-raised by ``result()`` in the parent.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from concurrent.futures import ProcessPoolExecutor

__all__ = ["Background", "collect", "die_with_parent"]

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int, signum: int = signal.SIGKILL) -> None:
    """Have the kernel send ``signum`` to this process when its parent dies (Linux).

    Parameters
    ----------
    parent_pid
        The PID the parent had when it started this process: if the parent is
        already gone (the process was re-parented before the request took
        effect), exit at once.
    signum
        The signal to receive.

    Notes
    -----
    ``PR_SET_PDEATHSIG`` fires when the *thread* that forked the process
    ends; :class:`Background` and the viewer fork from the main thread.  A
    no-op where ``prctl`` is unavailable (not Linux); there the parent's own
    clean-up is all there is.
    """
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0)
        except (OSError, AttributeError):
            return
    if os.getppid() != parent_pid:
        os._exit(1)


def _helper_start(parent_pid: int, modules: Sequence[str]) -> None:
    # A helper dies with the parent (a SIGKILLed `ffspace solve` must not leave
    # 100 MB processes behind), and leaves Ctrl-C and SIGTERM to the parent,
    # which stops it (a terminal sends SIGINT to the whole process group).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent(parent_pid)
    for name in modules:
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - a task that needs it reports the failure itself
            pass


def _noop() -> None:
    return None


class Background:
    """A small pool of forked helpers with an inline fallback.

    Parameters
    ----------
    workers
        Helper processes (0, or the environment variable ``FFSPACE_HELPERS=0``:
        run everything inline, in the caller's process).
    preload
        Modules every helper imports as soon as it starts.

    Notes
    -----
    The helpers are forked when the pool is created, before any other thread
    exists (the executor's manager thread starts after them), so that no lock
    is held across the fork.
    """

    def __init__(self, workers: int = 2, preload: Sequence[str] = ()):
        self._pool: ProcessPoolExecutor | None = None
        if os.environ.get("FFSPACE_HELPERS", "").strip() == "0":
            workers = 0  # asked to stay in one process (e.g. inside a threaded host program)
        if workers > 0 and sys.platform.startswith("linux"):
            self._start(workers, preload)

    def _start(self, workers: int, preload: Sequence[str]) -> None:
        # (imported here: a run without helpers does not pay for multiprocessing)
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        if "fork" in multiprocessing.get_all_start_methods():
            before = {proc.pid for proc in multiprocessing.active_children()}
            try:
                self._pool = ProcessPoolExecutor(max_workers=workers,
                                                 mp_context=multiprocessing.get_context("fork"),
                                                 initializer=_helper_start,
                                                 initargs=(os.getpid(), tuple(preload)))
                # the first submit forks every helper (the 'fork' context launches them all up front)
                self._pool.submit(_noop)
            except BaseException as exc:
                # Ctrl-C while the helpers start: no `with` block will stop
                # them, and at exit Python would wait for their imports
                if isinstance(exc, KeyboardInterrupt):
                    from ._interrupt import settle

                    settle()  # no second delivery into the clean-up below
                self.terminate()
                # a helper forked but not yet registered with the pool (the signal landed between
                # the two) is stopped too: at exit multiprocessing joins it, and it waits for work
                # forever (an `ffspace solve` SIGTERMed at start-up hung that way in CI)
                _stop_processes([proc for proc in multiprocessing.active_children() if proc.pid not in before])
                raise

    @property
    def parallel(self) -> bool:
        """Whether tasks run in helper processes."""
        return self._pool is not None

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Future:
        """Run ``fn(*args, **kwargs)`` in a helper (or now, inline); its future.

        ``fn`` and its arguments must be picklable when the pool is parallel
        (module-level functions, plain data).
        """
        if self._pool is not None:
            return self._pool.submit(fn, *args, **kwargs)
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future, like the pool does
            future.set_exception(exc)
        return future

    def shutdown(self) -> None:
        """Stop the helpers (waiting for running tasks)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def terminate(self) -> None:
        """Stop the helpers now, abandoning their tasks (after an error or Ctrl-C)."""
        if self._pool is None:
            return
        # ProcessPoolExecutor has no public way to stop running tasks before
        # Python 3.14; its worker processes are terminated directly.
        _stop_processes(list((getattr(self._pool, "_processes", None) or {}).values()))
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = None

    def __enter__(self) -> "Background":
        return self

    def __exit__(self, exc_type: Any, *exc_info: Any) -> None:
        # On an exception (Ctrl-C above all) nothing waits for a figure that
        # will be discarded; otherwise every task finishes first.
        if exc_type is not None:
            if issubclass(exc_type, KeyboardInterrupt):
                from ._interrupt import settle

                settle()  # it did reach us: no need to deliver it again
            self.terminate()
        else:
            self.shutdown()


def _stop_processes(processes: Sequence[Any]) -> None:
    """Terminate multiprocessing processes, killing those still alive after 2 s."""
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=2.0)
        if proc.is_alive():
            proc.kill()
            proc.join()


def collect(futures: dict[str, Future]) -> dict[str, Any]:
    """Wait for every future; their results by key, or the first exception raised.

    Every task finishes before anything is raised, so none is left writing
    into a directory the caller is about to discard.
    """
    errors = [f.exception() for f in futures.values()]  # waits for every task
    for exc in errors:
        if exc is not None:
            raise exc
    return {key: f.result() for key, f in futures.items()}
