"""Tests of ffspace._background: helper processes with an inline fallback."""

from __future__ import annotations

import os
import sys

import pytest

from ffspace._background import Background


def _pid_and_square(x):
    return os.getpid(), x * x


def _fail(message):
    raise ValueError(message)


def _imported(name):
    return name in sys.modules


@pytest.mark.parametrize("workers", [0, 2])
def test_results_and_errors_come_back_through_futures(workers):
    with Background(workers=workers) as bg:
        pid, value = bg.submit(_pid_and_square, 7).result()
        assert value == 49
        assert (pid != os.getpid()) == bg.parallel
        with pytest.raises(ValueError, match="broken figure"):
            bg.submit(_fail, "broken figure").result()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="helpers are forked on Linux only")
def test_helpers_run_in_parallel_and_preload_modules():
    with Background(workers=2, preload=("xml.dom.minidom",)) as bg:
        assert bg.parallel
        pids = {bg.submit(_pid_and_square, k).result()[0] for k in range(6)}
        assert os.getpid() not in pids
        assert bg.submit(_imported, "xml.dom.minidom").result()


def _helper_pids(bg, n=8):
    return {bg.submit(_pid_and_square, k).result()[0] for k in range(n)}


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stream:
            return stream.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _gone_within(pids, seconds):
    import time

    end = time.monotonic() + seconds
    while time.monotonic() < end and any(_alive(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if _alive(p)]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux only")
def test_helpers_die_with_a_killed_parent():
    import signal
    import subprocess
    import textwrap

    script = textwrap.dedent("""
        import os, time
        from ffspace._background import Background
        bg = Background(workers=2)
        pids = {bg.submit(os.getpid).result() for _ in range(8)}
        procs = list(bg._pool._processes)
        print(" ".join(map(str, procs)), flush=True)
        time.sleep(600)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in proc.stdout.readline().split()]
        assert len(pids) == 2 and all(_alive(p) for p in pids)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        assert _gone_within(pids, 10.0) == []
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="helpers are forked on Linux only")
def test_an_exception_stops_busy_helpers_at_once():
    import time

    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        with Background(workers=2) as bg:
            pids = list(bg._pool._processes)
            bg.submit(time.sleep, 60)
            bg.submit(time.sleep, 60)
            time.sleep(0.2)
            raise KeyboardInterrupt
    assert time.monotonic() - start < 5.0  # not the 60 s the tasks would take
    assert _gone_within(pids, 5.0) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the helpers are forked on Linux only")
def test_an_interrupt_between_a_helpers_fork_and_its_registration_leaves_no_helper(monkeypatch):
    # the window in which a SIGTERMed `ffspace solve` hung at exit: multiprocessing joined a
    # helper that the pool did not know yet, and the helper waited for work forever
    import multiprocessing
    import time
    from concurrent.futures import process

    real_spawn = process.ProcessPoolExecutor._spawn_process
    spawned = []

    def interrupted_spawn(self):
        real_spawn(self)
        pid = max(self._processes)
        spawned.append(self._processes.pop(pid))  # forked, not yet registered
        raise KeyboardInterrupt

    monkeypatch.setattr(process.ProcessPoolExecutor, "_spawn_process", interrupted_spawn)
    before = {p.pid for p in multiprocessing.active_children()}
    with pytest.raises(KeyboardInterrupt):
        Background(workers=2)
    assert spawned
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and any(p.is_alive() for p in spawned):
        time.sleep(0.05)
    assert not [p for p in spawned if p.is_alive()]
    assert not [p for p in multiprocessing.active_children() if p.pid not in before]
