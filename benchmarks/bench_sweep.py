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
submitted to the same cluster.  Printed: a table of medians and counts (IPOPT
iterations, meshes), since wall times on a shared 2-core machine are noisy.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "problems" / "crain_ulrich.toml"


def _noop(i: int) -> int:
    return i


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

    t0 = time.perf_counter()
    seq = [solve_point(tx, files) for tx in texts]
    wall = time.perf_counter() - t0
    table.append(("sequential, one process", len(seq), wall, [r["task_s"] for r in seq], seq))

    t0 = time.perf_counter()
    forked = [run_task({"problem": tx, "files": files, "start": 0, "seed": 0}, timeout_s=600) for tx in texts]
    wall = time.perf_counter() - t0
    table.append(("sequential, forked child each", len(forked), wall, [r["task_s"] for r in forked], forked))

    with open_client(None, n_workers=args.workers) as client:
        # warm every worker's imports outside the timed run
        client.run(lambda: __import__("ffspace.sweep.tasks", fromlist=["_warm_imports"])._warm_imports())
        with tempfile.TemporaryDirectory() as out:
            summary = run_sweep(spec, out, client=client, progress=False, plots=False, say=lambda _s: None)
        rows = [r for r in summary.rows if r["outcome"] == "solved"]
        table.append((f"Dask LocalCluster, {args.workers} workers", len(rows), summary.wall_s,
                      [r["task_s"] for r in rows], rows))
        t0 = time.perf_counter()
        futs = client.map(_noop, range(args.noop), pure=False)
        client.gather(futs)
        noop_wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        for i in range(20):
            client.submit(_noop, i, pure=False).result()
        noop_latency = (time.perf_counter() - t0) / 20

    print(f"paper problem, objective shoulder, tf = 4 s; {args.tasks} tasks per row")
    print(f"{'mode':34} {'tasks':>5} {'wall s':>8} {'solves/s':>9} {'median task s':>14} "
          f"{'IPOPT it. (median)':>19} {'meshes (median)':>16} {'optimal':>8}")
    base = None
    for name, n, wall, times, rs in table:
        rate = n / wall
        base = base or rate
        print(f"{name:34} {n:5d} {wall:8.2f} {rate:9.3f} {statistics.median(times):14.3f} "
              f"{statistics.median(r['nlp_iterations'] for r in rs):19.0f} "
              f"{statistics.median(r['mesh_iterations'] for r in rs):16.0f} "
              f"{sum(r['status'] == 'optimal' for r in rs):8d}   x{rate / base:.2f}")
    fork_over = [r["fork_overhead_s"] for r in forked if "fork_overhead_s" in r]
    print(f"fork + pipe + pickle per task: median {1e3 * statistics.median(fork_over):.1f} ms")
    print(f"Dask, {args.noop} empty tasks: {args.noop / noop_wall:.0f} tasks/s "
          f"({1e3 * noop_wall / args.noop:.2f} ms each when pipelined); "
          f"one submit->result round trip {1e3 * noop_latency:.1f} ms")
    dask_rows = table[2][4]
    busy = sum(r["task_s"] for r in dask_rows)
    per_task = (table[2][2] * args.workers - busy) / len(dask_rows)
    print(f"Dask sweep: worker busy {busy:.1f} s of {table[2][2] * args.workers:.1f} worker-s; "
          f"idle/overhead per task {1e3 * per_task:.0f} ms (scheduling, row append + fsync, tables, start-up)")


if __name__ == "__main__":
    main()
