"""Benchmark: the paper's problem from URDF to a verified optimum (issue 10, item 2).

Prints a table of medians over ``--repeat`` runs, CPU time next to wall time
(the machine is shared: CPU time and counts are what compare between runs):

* :func:`ffspace.space.solve` from the URDF (model, dynamics, every mesh's NLP,
  error estimates, verification and the 2001 output samples) for
  ``problems/crain_ulrich.toml`` under its own settings; the first call in
  the process (first imports, plugin loading) on its own row, then the
  median of the further calls; meshes, IPOPT iterations, the objective and
  its relative distance to J* = 19.492072070414487 (the converged optimum of
  the paper file's settings);
* optionally (``--configs``) with switch times off and on one coarse mesh;
* the whole ``ffspace solve ... --no-plots`` process: CPU time (user + sys) of
  the main process and of the process tree (the forked helper that checks the
  URDF with yourdfpy included), and wall time.

Run from the repository root::

    python benchmarks/bench_paper.py [--repeat 5] [--objective shoulder] [--configs] [--skip-process]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "problems" / "crain_ulrich.toml"
#: The paper objective's converged optimum with the paper file's settings.
J_STAR = 19.492072070414487

#: Run inside the child: the CLI, then the child's own CPU time on stderr.
_CHILD = ("import resource, sys; from ffspace.cli import main; rc = main(sys.argv[1:]); "
          "ru = resource.getrusage(resource.RUSAGE_SELF); "
          "print(f'@cpu {ru.ru_utime + ru.ru_stime}', file=sys.stderr); sys.exit(rc)")


def _solve(objective: str, **solver):
    """One solve from the URDF: (cpu_s, wall_s, J, status, meshes, iterations)."""
    from ffspace.space import load_problem, solve

    problem = load_problem(PAPER, objective=objective)
    if solver:
        problem = problem.with_solver(**solver)
    cpu, wall = time.process_time(), time.perf_counter()
    result = solve(problem)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    sol = result.solution
    return cpu, wall, float(sol.objective), result.status, len(sol.mesh_history), int(sol.iterations)


def _median(rows):
    return [statistics.median(c) if isinstance(c[0], float) else c[0] for c in zip(*rows)]


def _process(extra: list[str]) -> tuple[float, float, float, int]:
    """One ``ffspace solve`` process: (main CPU s, tree CPU s, wall s, exit status)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", _CHILD, "solve", str(PAPER), "--out", str(Path(tmp) / "out"),
                               "--quiet", *extra], capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    tree = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    main_cpu = float("nan")
    for line in proc.stderr.splitlines():
        if line.startswith("@cpu "):
            main_cpu = float(line.split()[1])
    return main_cpu, tree, wall, proc.returncode


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--objective", default="shoulder")
    parser.add_argument("--configs", action="store_true", help="also switch times off, and one coarse mesh")
    parser.add_argument("--skip-process", action="store_true")
    args = parser.parse_args(argv)
    obj = args.objective

    print(f"objective {obj}; J* = {J_STAR!r} (paper objective, paper file's settings); "
          f"medians of {args.repeat} runs")
    header = (f"{'configuration':42s} {'CPU s':>7s} {'wall s':>7s} {'meshes':>6s} {'iters':>5s} "
              f"{'J':>18s} {'rel to J*':>9s} {'status':>9s}")
    print(header)

    def row(name, values):
        cpu, wall, j, status, meshes, iters = values
        print(f"{name:42s} {cpu:7.3f} {wall:7.3f} {meshes:6d} {iters:5d} {j:18.12f} "
              f"{abs(j - J_STAR) / J_STAR:9.1e} {status:>9s}")

    row("paper file, first call in the process", _solve(obj))
    row("paper file", _median([_solve(obj) for _ in range(args.repeat)]))
    if args.configs:
        row("paper file, switch times off (hp only)",
            _median([_solve(obj, switch_times=False) for _ in range(args.repeat)]))
        row("4x10, no refinement", _median([_solve(obj, max_mesh_iterations=0) for _ in range(args.repeat)]))
    print("  (CPU/wall: all of ffspace.space.solve from the URDF: model, dynamics, every mesh's NLP build and")
    print("   solve, error estimates, verification and the 2001 output samples)")
    if not args.skip_process:
        print()
        print("whole `ffspace solve` process, imports included")
        print(f"  {'command':44s} {'main CPU s':>10s} {'tree CPU s':>10s} {'wall s':>7s} {'exit':>4s}")
        for label, extra in ((f"{obj}, --no-plots", ["--objective", obj, "--no-plots"]),
                             (f"{obj}, with figures", ["--objective", obj])):
            runs = [_process(extra) for _ in range(args.repeat)]
            m, t, w, _ = (statistics.median(c) for c in zip(*runs))
            print(f"  {label:44s} {m:10.3f} {t:10.3f} {w:7.3f} {runs[-1][3]:4d}")
        print("  (main: the solving process alone; tree: with its helpers, e.g. the yourdfpy check of the URDF)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
