"""The live viewer's meshcat server: loopback only, and never outliving ffspace."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from ffspace.viz.playback import _stop_visualizer, start_visualizer


def _listening_sockets(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every TCP socket in LISTEN state that process ``pid`` holds."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:["):-1])
    found = []
    for table, family in (("/proc/net/tcp", socket.AF_INET), ("/proc/net/tcp6", socket.AF_INET6)):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if state != "0A" or inode not in inodes:  # 0A = LISTEN
                continue
            hex_addr, hex_port = local.split(":")
            raw = bytes.fromhex(hex_addr)
            # /proc prints the address as 32-bit words in host (little-endian) order
            raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
            found.append((socket.inet_ntop(family, raw), int(hex_port, 16)))
    return found


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stream:
            return stream.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _wait_gone(pid: int, timeout_s: float = 10.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if not _alive(pid):
            return True
        time.sleep(0.05)
    return False


def test_viewer_listens_on_loopback_only():
    vis = start_visualizer()
    pid = vis.window.server_proc.pid
    try:
        sockets = _listening_sockets(pid)
        ports = {port for _, port in sockets}
        assert len(ports) >= 2, sockets  # the web server and ZMQ
        assert all(addr in ("127.0.0.1", "::1") for addr, _ in sockets), sockets
        assert vis.url().startswith("http://127.0.0.1:")
        web_port = int(vis.url().split(":")[2].split("/")[0])
        assert web_port in ports
    finally:
        os.kill(pid, signal.SIGTERM)  # stopped by its PID
        assert _wait_gone(pid)
        _stop_visualizer(vis)


def test_other_host_is_a_warned_opt_in():
    with pytest.warns(UserWarning, match="not only on loopback"):
        vis = start_visualizer(host="0.0.0.0")
    try:
        sockets = _listening_sockets(vis.window.server_proc.pid)
        assert ("0.0.0.0", int(vis.url().split(":")[2].split("/")[0])) in sockets
        # ZMQ, which drives the scene, stays on loopback
        assert sum(addr == "127.0.0.1" for addr, _ in sockets) >= 1
    finally:
        _stop_visualizer(vis)
    assert not _alive(vis.window.server_proc.pid)


def test_killed_viewer_does_not_orphan_its_server(tmp_path):
    script = textwrap.dedent("""
        import sys, time
        from ffspace.viz.playback import start_visualizer
        vis = start_visualizer()
        print(vis.window.server_proc.pid, flush=True)
        time.sleep(600)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        server_pid = int(proc.stdout.readline())
        assert _alive(server_pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        assert _wait_gone(server_pid), f"meshcat server {server_pid} outlived the viewer"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
