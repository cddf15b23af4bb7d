"""Throughput of ffspace sweeps: solves per second on Dask against one process, per-task overhead.

Run:  python benchmarks/bench_sweep.py [--tasks 16] [--workers 2] [--noop 200]

The paper problem (``problems/crain_ulrich.toml``, the paper's objective,
tf = 4 s, straight-line start) is solved ``--tasks`` times, with the torque
bound varied slightly (3.0, 3.01, ...) so that no two tasks are the same:

1. sequentially in this process (``solve_point``, no fork, no Dask);
2. sequentially in this process through ``run_task`` (each solve in a forked child);
3. on an embedded ``LocalCluster`` of ``--workers`` single-threaded processes, through
   ``run_sweep`` (the real path: forked children, rows appended and fsync-ed, tables written).

Then the overheads: the fork + pipe + pickle cost per task (median of
``fork_overhead_s``), and Dask's own round trip per task from ``--noop`` empty tasks
submitted to the same cluster.  Printed: wall times and CPU seconds (this process, the
workers and every forked child), medians and counts (IPOPT iterations, meshes).  On a
shared machine (Linux autogroup: all processes of one session share one session's CPU
share) the wall-clock speed-up of the workers does not show while other sessions keep
the cores busy; the CPU seconds per solve, and so the overhead, are measured either way.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "problems" / "crain_ulrich.toml"


def _noop(i: int) -> int:
    return i


def _cpu_here() -> float:
    """CPU seconds of this process and of its waited-for children (the forked solves)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--noop", type=int, default=200)
    args = ap.parse_args()

    from ffspace.sweep import open_client, parse_sweep, run_sweep, sweep_tasks
    from ffspace.sweep._solve import solve_point
    from ffspace.sweep.tasks import bundle_files, point_problem_text, run_task, single_thread_env

    single_thread_env()
    values = [round(3.0 + 0.01 * i, 4) for i in range(args.tasks)]
    spec = parse_sweep({"sweep": {"problem": str(PAPER), "timeout_s": 600},
                        "axes": {"bounds.torque.*": {"values": values}}})
    files = bundle_files(spec)
    tasks = sweep_tasks(spec)
    texts = [point_problem_text(spec, t.point.values) for t in tasks]
    solve_point(texts[0], files)  # warm the imports, as a worker is after its first task

    table = []

    t0, c0 = time.perf_counter(), _cpu_here()
    seq = [solve_point(tx, files) for tx in texts]
    table.append(("sequential, one process", len(seq), time.perf_counter() - t0, _cpu_here() - c0, seq))

    t0, c0 = time.perf_counter(), _cpu_here()
    forked = [run_task({"problem": tx, "files": files, "start": 0, "seed": 0}, timeout_s=600) for tx in texts]
    table.append(("sequential, forked child each", len(forked), time.perf_counter() - t0, _cpu_here() - c0,
                  forked))

    with open_client(None, n_workers=args.workers) as client:
        # warm every worker's imports outside the timed run
        client.run(lambda: __import__("ffspace.sweep.tasks", fromlist=["_warm_imports"])._warm_imports())
        w0, c0 = sum(client.run(_cpu_here).values()), _cpu_here()
        with tempfile.TemporaryDirectory() as out:
            summary = run_sweep(spec, out, client=client, progress=False, plots=False, say=lambda _s: None)
        # driver + embedded scheduler (this process) and the workers with their forked children
        cpu = sum(client.run(_cpu_here).values()) - w0 + _cpu_here() - c0
        rows = [r for r in summary.rows if r["outcome"] == "solved"]
        table.append((f"Dask LocalCluster, {args.workers} workers", len(rows), summary.wall_s, cpu, rows))
        t0 = time.perf_counter()
        futs = client.map(_noop, range(args.noop), pure=False)
        client.gather(futs)
        noop_wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        for i in range(20):
            client.submit(_noop, i, pure=False).result()
        noop_latency = (time.perf_counter() - t0) / 20

    print(f"paper problem, objective shoulder, tf = 4 s; {args.tasks} tasks per row; "
          f"load average before: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{'mode':32} {'tasks':>5} {'wall s':>7} {'solves/s':>8} {'x seq':>6} {'CPU s':>7} "
          f"{'CPU s/solve':>11} {'solve CPU s (median)':>20} {'IPOPT it.':>9} {'meshes':>6} {'optimal':>7}")
    base = None
    for name, n, wall, cpu, rs in table:
        rate = n / wall
        base = base or rate
        print(f"{name:32} {n:5d} {wall:7.2f} {rate:8.3f} {rate / base:6.2f} {cpu:7.2f} {cpu / n:11.3f} "
              f"{statistics.median(r['cpu_s'] for r in rs):20.3f} "
              f"{statistics.median(r['nlp_iterations'] for r in rs):9.0f} "
              f"{statistics.median(r['mesh_iterations'] for r in rs):6.0f} "
              f"{sum(r['status'] == 'optimal' for r in rs):7d}")
    seq_cpu = table[0][3] / table[0][1]
    dask_cpu = table[2][3] / table[2][1]
    print(f"CPU overhead per task on Dask (fork, pickling, scheduler, rows, tables): "
          f"{1e3 * (dask_cpu - seq_cpu):.0f} ms against {1e3 * seq_cpu:.0f} ms of solve in one process; "
          f"on {args.workers} free cores that bounds the speed-up at "
          f"{args.workers * seq_cpu / dask_cpu:.2f}x")
    fork_over = [r["fork_overhead_s"] for r in forked if "fork_overhead_s" in r]
    print(f"fork + pipe + pickle per task: median {1e3 * statistics.median(fork_over):.1f} ms")
    print(f"Dask, {args.noop} empty tasks: {args.noop / noop_wall:.0f} tasks/s "
          f"({1e3 * noop_wall / args.noop:.2f} ms each when pipelined); "
          f"one submit->result round trip {1e3 * noop_latency:.1f} ms")
    dask_rows = table[2][4]
    busy = sum(r["task_s"] for r in dask_rows)
    print(f"Dask sweep: workers busy {busy:.1f} s of {table[2][2] * args.workers:.1f} worker-s (wall)")


if __name__ == "__main__":
    main()
