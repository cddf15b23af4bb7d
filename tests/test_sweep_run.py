"""Sweeps on Dask: a worker killed mid-sweep, resumption, time limits, an external cluster, Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import pytest

from ffspace.sweep import load_sweep, open_client, parse_sweep, run_sweep, sweep_tasks

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "problems" / "crain_ulrich.toml"
DASK = Path(sys.executable).with_name("dask")


@pytest.fixture(scope="module")
def client():
    with open_client(None, n_workers=2) as c:
        yield c


def torque_spec(values, **sweep):
    return parse_sweep({"sweep": {"problem": str(PAPER), "retries": 2, **sweep},
                        "axes": {"bounds.torque.*": {"values": values}}})


def rows_of(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines() if line.strip()]


def test_killed_worker_loses_no_point_and_a_rerun_skips_done_rows(client, tmp_path):
    spec = torque_spec([3.0, 4.0, 5.0])
    killed = []

    def kill_a_busy_worker(_row):
        if killed:
            return
        pids = client.run(os.getpid)
        busy = [addr for addr, keys in client.processing().items() if keys]
        if busy:
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(pids[busy[0]])

    said = []
    summary = run_sweep(spec, tmp_path, client=client, progress=False, on_row=kill_a_busy_worker, plots=False,
                        say=said.append)
    assert killed, "no worker was busy after the first row"
    assert any(s.startswith("Dask dashboard: http://127.0.0.1:") for s in said), said  # bokeh: a test dependency
    rows = rows_of(tmp_path)
    by_task = defaultdict(list)
    for r in rows:
        by_task[r["task_id"]].append(r)
    assert set(by_task) == {t.task_id for t in sweep_tasks(spec)}
    assert all(group[-1]["outcome"] == "solved" for group in by_task.values()), \
        [(r["task_id"], r["attempt"], r["outcome"], r.get("reason")) for r in rows]
    lost = [r for r in rows if r["outcome"] == "worker_lost"]
    assert lost and all("died" in r["reason"] for r in lost)
    assert all(r["attempt"] >= 1 for g in by_task.values() for r in g if r is g[-1] and len(g) > 1)
    assert summary.failed == len(lost) and summary.solved == len(spec.axes[0].values)
    assert {r["status"] for r in rows if r["outcome"] == "solved"} == {"optimal"}
    # the least objective falls as the torque bound grows (more room to shape tau_r)
    best = sorted((r["bounds.torque.*"], r["objective"]) for r in summary.rows if r["best"])
    assert [b[0] for b in best] == [3.0, 4.0, 5.0] and all(a[1] > b[1] for a, b in zip(best, best[1:]))

    again = run_sweep(spec, tmp_path, client=client, progress=False, plots=False, say=lambda _s: None)
    assert again.skipped == 3 and again.solved == 0 and len(rows_of(tmp_path)) == len(rows)


def test_time_limit_and_retries_leave_one_row_per_attempt(client, tmp_path):
    spec = torque_spec([3.0, 4.0], timeout_s=0.02, retries=1)
    summary = run_sweep(spec, tmp_path, client=client, progress=False, plots=False, say=lambda _s: None)
    rows = rows_of(tmp_path)
    assert len(rows) == 4 and {r["outcome"] for r in rows} == {"timeout"}
    assert sorted((r["task_id"], r["attempt"]) for r in rows) == sorted(
        (t.task_id, a) for t in sweep_tasks(spec) for a in (0, 1))
    assert summary.failed == 4 and summary.solved == 0
    # nothing left to try: a rerun does not submit them again
    again = run_sweep(spec, tmp_path, client=client, progress=False, plots=False, say=lambda _s: None)
    assert again.skipped == 2 and len(rows_of(tmp_path)) == 4


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening_hosts(pids) -> set[str]:
    """The addresses on which these processes and their children listen for TCP connections."""
    import psutil

    hosts = set()
    for pid in pids:
        parent = psutil.Process(pid)
        for proc in [parent, *parent.children(recursive=True)]:
            hosts |= {c.laddr.ip for c in proc.net_connections(kind="tcp") if c.status == psutil.CONN_LISTEN}
    return hosts


def test_existing_cluster_on_loopback(tmp_path):
    port = _free_port()
    env = {**os.environ, "OMP_NUM_THREADS": "1", "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"}
    # --no-dashboard alone still serves HTTP (health, metrics) on 0.0.0.0: bind that to loopback too
    loopback_http = ["--no-dashboard", "--dashboard-address", "127.0.0.1:0"]
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               *loopback_http], env=env, start_new_session=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for name in ("ext0", "ext1"):
            procs.append(subprocess.Popen(
                [str(DASK), "worker", f"tcp://127.0.0.1:{port}", "--host", "127.0.0.1", "--nthreads", "1",
                 "--name", name, *loopback_http], env=env, start_new_session=True,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(f"tcp://127.0.0.1:{port}", timeout="2s") as c:
                    c.wait_for_workers(2, timeout=60)
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        assert _listening_hosts(p.pid for p in procs) == {"127.0.0.1"}  # the scheduler, nannies and workers
        spec = torque_spec([3.0, 4.0], keep_best=True)
        summary = run_sweep(spec, tmp_path, scheduler=f"tcp://127.0.0.1:{port}", progress=False, plots=False,
                            say=lambda _s: None)
        rows = rows_of(tmp_path)
        assert summary.solved == 2 and [r["outcome"] for r in rows] == ["solved", "solved"]
        assert {r["worker"] for r in rows} <= {"ext0", "ext1"}
        for r in rows:  # keep_best: each point's best solution directory came back from its worker
            kept = json.loads((tmp_path / "best" / r["point_id"] / "solution.json").read_text())
            assert kept["objective"] == pytest.approx(r["objective"], rel=1e-12)
            assert (tmp_path / "best" / r["point_id"] / "trajectory.csv").stat().st_size > 10000
    finally:
        for p in reversed(procs):
            with_group = True
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                with_group = False
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                if with_group:
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)


def test_ctrl_c_keeps_finished_rows_and_the_rerun_completes(client, tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'[sweep]\nproblem = "{PAPER}"\n[axes]\n"bounds.torque.*" = {{ values = [3.0, 4.0, 5.0] }}\n')
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "ffspace.cli", "sweep", str(sweep), "--out", str(out),
                             "--workers", "1", "--no-progress", "--no-plots"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300  # a cluster's start-up and a solve on a busy 2-core machine
        while not ((out / "rows.jsonl").exists() and rows_of(out)):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no row within 300 s"
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    kept = rows_of(out)
    assert 1 <= len(kept) < 3 and all(r["outcome"] == "solved" for r in kept)
    assert (out / "results.csv").read_text().count("\n") == len(kept) + 1
    summary = run_sweep(load_sweep(sweep), out, client=client, progress=False, plots=False, say=lambda _s: None)
    assert summary.skipped == len(kept) and summary.solved == 3 - len(kept)
    assert sorted(r["task_id"] for r in rows_of(out)) == sorted(t.task_id for t in sweep_tasks(load_sweep(sweep)))


def test_map_preset_on_a_6dof_base(client, tmp_path, capsys):
    """``ffspace map``'s sweep for a 3-DoF arm on a free-flying base: final joint pairs as axes, same path as planar."""
    sys.path.insert(0, str(Path(__file__).parent))
    from test_space_formulations_spatial import arm3_problem_toml, mount_arm3

    from ffspace.commands.map import PAPER_MESH, PAPER_OBJECTIVE, map_sweep_data, parse_grid
    from ffspace.sweep.plots import point_summary

    mount_arm3(tmp_path)
    problem = tmp_path / "problem.toml"
    problem.write_text(arm3_problem_toml("servicer.urdf"))
    axes = parse_grid("final.joints.j1=0.5:1.0:2", "--x"), parse_grid("final.joints.j3=-0.2:0.5:2", "--y")
    paper = map_sweep_data(problem, *axes)
    assert paper["set"] == {"objective.name": PAPER_OBJECTIVE, **PAPER_MESH}
    data = map_sweep_data(problem, *axes, objective="attitude_final + 0.01*effort")
    assert data["set"] == {"objective.name": "attitude_final + 0.01*effort"}  # the file's [solver] applies as is
    # least effort verifies on the file's one coarse mesh: the cheapest solve that draws a real map
    data = map_sweep_data(problem, *axes, objective="effort", settings=[("time.tf", 3.0)])
    assert data["set"] == {"objective.name": "effort", "time.tf": 3.0}
    spec = parse_sweep(data)
    summary = run_sweep(spec, tmp_path / "map", client=client, progress=False, say=lambda _s: None)
    assert summary.solved == 4 and (tmp_path / "map" / "map.png").stat().st_size > 5000
    points = point_summary(summary.rows, spec.axis_keys)
    assert sorted(p["values"] for p in points) == [(0.5, -0.2), (0.5, 0.5), (1.0, -0.2), (1.0, 0.5)]
    assert all(p["kind"] == "verified" for p in points), [(p["values"], p["best"]) for p in points]
    attitudes = [p["attitude_deg"] for p in points]
    # each target is its own problem: the base turns by different amounts, more for the longer j1 move
    assert len({round(a, 6) for a in attitudes}) == 4 and all(a > 0 for a in attitudes)
    by = {p["values"]: p["attitude_deg"] for p in points}
    assert by[(1.0, -0.2)] > by[(0.5, -0.2)]
    # the printed table lists the points in the order of the axes, whatever order they finished in
    from ffspace.commands.sweep import report

    summary.rows.reverse()
    report(summary, spec)
    printed = capsys.readouterr().out.splitlines()[1:5]
    assert [tuple(float(v) for v in line.split()[:2]) for line in printed] == \
        [(0.5, -0.2), (0.5, 0.5), (1.0, -0.2), (1.0, 0.5)]
