"""A meshcat server whose web server listens on one chosen address (loopback by default).

meshcat 0.3.2's own ``meshcat-server`` (started by ``meshcat.Visualizer()``)
binds its ZMQ socket to 127.0.0.1 but its web server to every interface
(``0.0.0.0`` and ``[::]``), so anyone on the network could watch, or drive,
the viewer.  This module runs the same bridge with the web server bound to
one address, and :func:`start_server` starts it as a child process that dies
with its parent (``PR_SET_PDEATHSIG`` on Linux, checked again after it is
set), so a killed ``ffspace play`` does not leave a server behind.

Run as ``python -m ffspace.viz._meshcat_server --host ADDR --parent-pid PID``;
it prints ``zmq_url=...`` and ``web_url=...`` like meshcat's server.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
from collections.abc import Sequence

__all__ = ["LOOPBACK_HOST", "is_loopback", "start_server"]

#: Address the web server binds to unless told otherwise.
LOOPBACK_HOST = "127.0.0.1"


def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback address or ``localhost``.

    Parameters
    ----------
    host
        An IP address or host name.

    Returns
    -------
    bool
    """
    import ipaddress

    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def start_server(host: str = LOOPBACK_HOST) -> tuple[subprocess.Popen, str, str]:
    """Start the bridge as a child process; its process, ZMQ URL and web URL.

    Parameters
    ----------
    host
        The address the web server binds to (ZMQ stays on 127.0.0.1).

    Returns
    -------
    tuple
        ``(process, zmq_url, web_url)``.

    Raises
    ------
    RuntimeError
        If the process exits before printing its URLs (its stderr is in the message).
    """
    args = [sys.executable, "-u", "-m", "ffspace.viz._meshcat_server",
            "--host", host, "--parent-pid", str(os.getpid())]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL)
    # both pipes exist: Popen was asked for them
    stdout, stderr = proc.stdout, proc.stderr
    assert stdout is not None and stderr is not None
    urls: dict[str, str] = {}
    while len(urls) < 2:
        line = stdout.readline().decode("utf-8", "replace").strip()
        if not line and proc.poll() is not None:
            err = stderr.read().decode("utf-8", "replace").strip()
            last = err.splitlines()[-1] if err else "no message"
            raise RuntimeError(f"the meshcat server exited with status {proc.returncode}: {last}")
        key, sep, value = line.partition("=")
        if sep and key in ("zmq_url", "web_url"):
            urls[key] = value
    # stderr is not read from here on: the server points its own at
    # /dev/null once the URLs are out, so a full pipe can never block it
    return proc, urls["zmq_url"], urls["web_url"]


def _serve(host: str) -> None:
    import functools

    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class _Bridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            # meshcat calls app.listen(port) with no address (= every interface)
            app.listen = functools.partial(app.listen, address=host)
            return app

    bridge = _Bridge(host=LOOPBACK_HOST)  # ZMQ on loopback
    shown = f"[{host}]" if ":" in host else host
    bridge.web_url = f"http://{shown}:{bridge.fileserver_port}/static/"
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}", flush=True)
    # Up to here stderr tells the parent why a start failed; from now on
    # nobody reads it (tornado logs each bad request there).
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    sys.stderr = open(os.devnull, "w")  # noqa: SIM115 - lives as long as the process
    bridge.run()


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of the server process (see the module notes)."""
    parser = argparse.ArgumentParser(prog="ffspace.viz._meshcat_server")
    parser.add_argument("--host", default=LOOPBACK_HOST)
    parser.add_argument("--parent-pid", type=int, required=True)
    args = parser.parse_args(argv)
    from .._background import die_with_parent

    die_with_parent(args.parent_pid, signal.SIGTERM)
    # SIGTERM (from the parent's clean-up or PR_SET_PDEATHSIG) ends the
    # process at once (the default action: nothing to save, and tornado's loop
    # would not see a Python handler for seconds); a terminal's Ctrl-C reaches
    # the parent, which stops us.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _serve(args.host)


if __name__ == "__main__":  # pragma: no cover
    main()
