"""Ctrl-C and SIGTERM inside a CasADi solve are not lost (ffspace._interrupt, ocp.solvers.solver_outcome)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import casadi as ca
import pytest

from ffspace._interrupt import Terminated, exit_status, handling_signals
from ffspace.ocp.solvers import solver_outcome


class _SignalAtIteration(ca.Callback):
    """An IPOPT iteration callback that sends ``signum`` to this process at iteration ``at``."""

    def __init__(self, signum: int, at: int):
        ca.Callback.__init__(self)
        self.signum, self.at, self.calls = signum, at, 0
        self.construct("signal_at_iteration", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        return ca.Sparsity.dense(2, 1) if n in ("x", "lam_x") else \
            ca.Sparsity.dense(0, 1) if n in ("g", "lam_g", "p", "lam_p") else ca.Sparsity.scalar()

    def eval(self, args):
        self.calls += 1
        if self.calls == self.at:
            os.kill(os.getpid(), self.signum)  # the handler runs here, inside IPOPT
        return [0]


def _solve_with_signal(signum):
    x = ca.MX.sym("x", 2)
    f = (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2
    hook = _SignalAtIteration(signum, at=3)
    solver = ca.nlpsol("s", "ipopt", {"x": x, "f": f},
                       {"print_time": False, "ipopt.print_level": 0, "iteration_callback": hook})
    solver(x0=[-1.2, 1.0])
    return solver


@pytest.mark.parametrize("signum, exc, status", [(signal.SIGINT, KeyboardInterrupt, 130),
                                                 (signal.SIGTERM, Terminated, 143)])
def test_signal_swallowed_by_casadi_is_raised_again(signum, exc, status):
    with handling_signals():
        with pytest.raises(exc) as info:
            solver = _solve_with_signal(signum)
            # CasADi took the exception raised in the callback for a failed solve
            assert solver.stats()["return_status"] != "Solve_Succeeded"
            solver_outcome(solver)
    assert exit_status(info.value) == status


def test_no_signal_no_interrupt():
    with handling_signals():
        x = ca.MX.sym("x")
        solver = ca.nlpsol("s", "ipopt", {"x": x, "f": (x - 1) ** 2},
                           {"print_time": False, "ipopt.print_level": 0})
        solver(x0=0)
        success, status, iterations = solver_outcome(solver)
    assert success and status == "Solve_Succeeded" and iterations >= 1


def test_a_swallowed_interrupt_is_delivered_again():
    import time

    swallowed = []
    start = time.monotonic()
    with handling_signals():
        with pytest.raises(KeyboardInterrupt):
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(5)
            except BaseException as exc:  # what some libraries do around optional imports
                swallowed.append(exc)
            while time.monotonic() - start < 10:  # pure Python work that never checks
                sum(range(1000))
    assert len(swallowed) == 1 and isinstance(swallowed[0], KeyboardInterrupt)
    assert time.monotonic() - start < 3.0


def test_settled_interrupt_is_not_delivered_again():
    import time

    from ffspace._interrupt import settle

    with handling_signals():
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except KeyboardInterrupt:
            settle()
            time.sleep(1.5)  # clean-up after Ctrl-C is not interrupted again


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_after_the_run_does_not_turn_it_into_a_killed_one(signum):
    # A finished run (main returned 0) that gets a signal while the interpreter shuts down
    # must exit 0, not -15 / -2: its results are complete.
    code = ("import atexit, os, signal, ffspace.cli as cli\n"
            "cli.main = lambda argv=None: 0\n"
            f"atexit.register(lambda: (os.kill(os.getpid(), {int(signum)}), __import__('time').sleep(1)))\n"
            "cli.console_main()\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    # and before main has started its work, the same signal is an interrupt: 128 + signum, said so
    code = ("import os, signal, ffspace.cli as cli\n"
            f"cli.main = lambda argv=None: (os.kill(os.getpid(), {int(signum)}), __import__('time').sleep(1), 0)[2]\n"
            "cli.console_main()\n")
    early = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert early.returncode == 128 + int(signum)
    assert early.stderr.strip().endswith("ffspace: interrupted")


@pytest.mark.parametrize("given", [None, "3"])
def test_the_program_runs_one_blas_thread_unless_told(given):
    # An idle OpenBLAS worker spins on the second core; the program caps the pools before numpy
    # loads, and a value the user set is kept.
    code = ("import os, ffspace.cli as cli\n"
            "cli.main = lambda argv=None: (print(os.environ.get('OPENBLAS_NUM_THREADS'), "
            "os.environ.get('OMP_NUM_THREADS'), flush=True), 0)[1]\n"
            "cli.console_main()\n")
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [given or "1", "1"]


def test_a_child_forked_under_the_handlers_is_stopped_without_a_traceback():
    # A background helper forked while the handlers are in place and stopped before it sets its
    # own (a URDF error found at once): it leaves quietly, so the parent's one-line error is all
    # the user sees.
    code = ("import os, signal, sys, time\n"
            "from ffspace._interrupt import handling_signals\n"
            "with handling_signals():\n"
            "    r, w = os.pipe()\n"
            "    pid = os.fork()\n"
            "    if pid == 0:\n"
            "        os.write(w, b'x')\n"
            "        time.sleep(10)\n"
            "        os._exit(0)\n"
            "    os.read(r, 1)\n"
            "    os.kill(pid, signal.SIGTERM)\n"
            "    _, status = os.waitpid(pid, 0)\n"
            "print(os.waitstatus_to_exitcode(status))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [str(128 + signal.SIGTERM)]
    assert "Traceback" not in done.stderr and done.stderr == ""
