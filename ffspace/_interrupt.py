"""Ctrl-C and SIGTERM that stop a run, even from inside a solver that swallows exceptions.

CasADi checks for signals while IPOPT iterates; the ``KeyboardInterrupt``
that Python's handler raises there is turned into IPOPT's
``NonIpopt_Exception_Thrown`` status and lost, so the caller would take it
for a failed mesh and go on.  :func:`handling_signals` installs handlers that
also *remember* the signal, and :func:`raise_if_interrupted`, called after
each solver call, raises it again where Python can see it; a signal that
still has not ended the run after 0.4 s is delivered again (a few times),
until the code that handles it calls :func:`settle`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

__all__ = ["Terminated", "handling_signals", "raise_if_interrupted", "received_signal", "settle",
           "exit_status"]

_received: list[int] = []
_state = {"active": False, "pid": os.getpid()}

# How often, and how many times, a signal that has not ended the run is
# delivered again (see handling_signals).
_REDELIVER_S = 0.4
_REDELIVER_MAX = 5


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that the same clean-up runs."""


def _exception(signum: int) -> KeyboardInterrupt:
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _handler(signum: int, frame) -> None:
    if os.getpid() != _state["pid"]:
        # a child forked while the handlers were in place (a background helper that has not
        # yet set its own): it is being stopped, and a traceback of its start-up would land
        # on the user's terminal before the parent's one-line error
        os._exit(128 + signum)
    _received.append(signum)
    if _state["active"]:
        raise _exception(signum)


def settle() -> None:
    """The interrupt has reached code that handles it: stop delivering it again."""
    _state["active"] = False


def _redeliver(stop: threading.Event) -> None:
    # The first KeyboardInterrupt can be swallowed where Python code runs
    # inside a C library (SWIG's overload dispatch in CasADi clears errors,
    # some packages catch BaseException around optional imports).  Until the
    # run settles, the signal is sent to the main thread again.
    main = threading.main_thread().ident
    if main is None:  # pragma: no cover - the main thread has always started
        return
    sent = 0
    while not stop.wait(_REDELIVER_S):
        if _received and _state["active"] and sent < _REDELIVER_MAX:
            signal.pthread_kill(main, _received[-1])
            sent += 1


@contextlib.contextmanager
def handling_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise (and are remembered) while the block runs.

    Outside the main thread (where handlers cannot be set) this does nothing.
    A SIGINT that the process inherited as ignored (a background job of a
    non-interactive shell) stays ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    _state["pid"] = os.getpid()
    for signum in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(signum) is signal.SIG_IGN and signum == signal.SIGINT:
            continue
        previous[signum] = signal.signal(signum, _handler)
    _received.clear()
    _state["active"] = True
    stop = threading.Event()
    watchdog = threading.Thread(target=_redeliver, args=(stop,), name="ffspace-interrupt", daemon=True)
    watchdog.start()
    # A signal that lands in a weakref or __del__ callback cannot propagate;
    # Python would print "Exception ignored ... KeyboardInterrupt" with a
    # traceback.  It is remembered and raised again, so that print is noise.
    previous_hook = sys.unraisablehook

    def hook(unraisable) -> None:
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):
            previous_hook(unraisable)

    sys.unraisablehook = hook
    try:
        yield
    finally:
        # not raising any more before the watchdog stops and the handlers go
        _state["active"] = False
        stop.set()
        watchdog.join()
        sys.unraisablehook = previous_hook
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _received.clear()


def raise_if_interrupted() -> None:
    """Raise ``KeyboardInterrupt`` (or :class:`Terminated`) if a signal arrived and was swallowed.

    Raises
    ------
    KeyboardInterrupt
        After SIGINT.
    Terminated
        After SIGTERM.
    """
    if _received:
        raise _exception(_received[-1])


def received_signal() -> int | None:
    """The last SIGINT/SIGTERM received inside :func:`handling_signals`, or None."""
    return _received[-1] if _received else None


def exit_status(exc: KeyboardInterrupt) -> int:
    """The shell's exit status for a run stopped by ``exc``: 130 (SIGINT) or 143 (SIGTERM)."""
    return 128 + int(signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT)
