"""Benchmark: the paper's problem from URDF to a verified optimum (issue 10, item 2).

Prints a table of medians over ``--repeat`` runs, CPU time next to wall time
(the machine is shared: CPU time and counts are what compare between runs):

* :func:`ffspace.space.solve` from the URDF (model, dynamics, every mesh's NLP,
  error estimates, verification and the 2001 output samples) for
  ``problems/crain_ulrich.toml`` under its own settings; the first call in
  the process (first imports, plugin loading) on its own row, then the
  median of the further calls; meshes, IPOPT iterations, the objective and
  its relative distance to J* = 19.492072070414487 (the converged optimum of
  the paper file's settings); four ways: node functions interpreted
  (``FFSPACE_COMPILE=0``), compiled from a cold cache (an empty
  ``FFSPACE_CACHE_DIR`` of this run: the first solve starts the compilers,
  then their wall time until the libraries are in place), from the warm
  cache (the ``-O0`` libraries, ``FFSPACE_COMPILE=O0``), and from the
  optimised (``-O1``) libraries that a process solving the problem again
  builds (their compile waited for here); the IPOPT function-evaluation CPU time (``t_proc_nlp_*``) of each;
* optionally (``--configs``) with switch times off and on one coarse mesh;
* the whole ``ffspace solve ... --no-plots`` process: CPU time (user + sys) of
  the main process and of the process tree (the forked helper that checks the
  URDF with yourdfpy, and the compilers, included), and wall time; with warm
  caches (compiled node functions and yourdfpy's verdict on the URDF), with
  an empty cache folder for every run (first run on a machine: the yourdfpy
  helper, the compilers waited for at exit), and interpreted.

The cold rows point ``FFSPACE_CACHE_DIR`` at a temporary folder; the paper
problem needs nothing else from the cache (no Pinocchio exporter).

Run from the repository root::

    python benchmarks/bench_paper.py [--repeat 5] [--objective shoulder] [--configs] [--skip-process]
"""

from __future__ import annotations

import argparse
import os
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
    """One solve from the URDF: (cpu_s, wall_s, fun_eval_cpu_s, J, status, meshes, iterations)."""
    import ffspace.ocp.solving as solving
    from ffspace.space import load_problem, solve

    problem = load_problem(PAPER, objective=objective)
    if solver:
        problem = problem.with_solver(**solver)
    evals = [0.0]
    inner = solving._solve_mesh

    def counted(*args, **kwargs):  # the IPOPT function-evaluation CPU of every mesh
        run = inner(*args, **kwargs)
        evals[0] += sum(v for k, v in run.solver.stats().items() if k.startswith("t_proc_nlp"))
        return run

    solving._solve_mesh = counted
    try:
        cpu, wall = time.process_time(), time.perf_counter()
        result = solve(problem)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    finally:
        solving._solve_mesh = inner
    sol = result.solution
    return cpu, wall, evals[0], float(sol.objective), result.status, len(sol.mesh_history), int(sol.iterations)


def _median(rows):
    return [statistics.median(c) if isinstance(c[0], float) else c[0] for c in zip(*rows)]


def _process(extra: list[str], env: dict[str, str] | None = None,
             fresh_cache: bool = False) -> tuple[float, float, float, int]:
    """One ``ffspace solve`` process: (main CPU s, tree CPU s, wall s, exit status)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, **(env or {}))
        if fresh_cache:
            env["FFSPACE_CACHE_DIR"] = str(Path(tmp) / "cache")
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", _CHILD, "solve", str(PAPER), "--out", str(Path(tmp) / "out"),
                               "--quiet", *extra], capture_output=True, text=True, cwd=ROOT, env=env)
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
    header = (f"{'configuration':46s} {'CPU s':>7s} {'wall s':>7s} {'eval s':>7s} {'meshes':>6s} {'iters':>5s} "
              f"{'J':>18s} {'rel to J*':>9s} {'status':>9s}")
    print(header)

    def row(name, values):
        cpu, wall, evals, j, status, meshes, iters = values
        print(f"{name:46s} {cpu:7.3f} {wall:7.3f} {evals:7.3f} {meshes:6d} {iters:5d} {j:18.12f} "
              f"{abs(j - J_STAR) / J_STAR:9.1e} {status:>9s}")

    from ffspace.ocp import _compiled

    saved = {k: os.environ.get(k) for k in ("FFSPACE_COMPILE", "FFSPACE_CACHE_DIR")}
    with tempfile.TemporaryDirectory() as cold:
        try:
            os.environ["FFSPACE_COMPILE"] = "0"
            row("interpreted, first call in the process", _solve(obj))
            row("interpreted", _median([_solve(obj) for _ in range(args.repeat)]))
            os.environ["FFSPACE_COMPILE"] = "1"
            os.environ["FFSPACE_CACHE_DIR"] = cold
            # (yourdfpy's verdict, untimed: this row is about the compilers)
            from ffspace.model.urdf import yourdfpy_problem
            from ffspace.space import load_problem

            yourdfpy_problem(load_problem(PAPER).urdf)
            row("compiled, cold cache (compilers start)", _solve(obj))
            start = time.perf_counter()
            written = _compiled.finish()
            print(f"  (then {time.perf_counter() - start:.2f} s wall until {written} libraries were compiled)")
            # (the -O0 libraries alone: a process that solves a problem again builds the optimised
            # ones in the background, which would share the machine with these runs)
            os.environ["FFSPACE_COMPILE"] = "O0"
            row("compiled, warm cache", _median([_solve(obj) for _ in range(args.repeat)]))
            os.environ["FFSPACE_COMPILE"] = "1"
            for _ in range(2):
                _solve(obj)  # solved again: the optimised libraries start
            start = time.perf_counter()
            written = _compiled.finish(optimised=True)
            print(f"  (then {time.perf_counter() - start:.2f} s wall until {written} optimised libraries "
                  "were compiled)")
            row("compiled, optimised library (solved again)", _median([_solve(obj) for _ in range(args.repeat)]))
        finally:
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value
    if args.configs:
        os.environ["FFSPACE_COMPILE"] = "O0"  # (as the warm row: no optimised build under the timed runs)
        row("warm cache, switch times off (hp only)",
            _median([_solve(obj, switch_times=False) for _ in range(args.repeat)]))
        row("warm cache, 4x10, no refinement",
            _median([_solve(obj, max_mesh_iterations=0) for _ in range(args.repeat)]))
        _compiled.finish()
        if saved["FFSPACE_COMPILE"] is None:
            os.environ.pop("FFSPACE_COMPILE", None)
        else:
            os.environ["FFSPACE_COMPILE"] = saved["FFSPACE_COMPILE"]
    print("  (CPU/wall: all of ffspace.space.solve from the URDF: model, dynamics, every mesh's NLP build and")
    print("   solve, error estimates, verification and the 2001 output samples; eval: IPOPT's function")
    print("   evaluations, CPU s; warm cache: ~/.cache/ffspace or $FFSPACE_CACHE_DIR)")
    if not args.skip_process:
        print()
        print("whole `ffspace solve` process, imports included")
        print(f"  {'command':52s} {'main CPU s':>10s} {'tree CPU s':>10s} {'wall s':>7s} {'exit':>4s}")
        cases = ((f"{obj}, --no-plots, warm caches", ["--objective", obj, "--no-plots"], {}, False),
                 (f"{obj}, --no-plots, empty cache (first run)", ["--objective", obj, "--no-plots"], {}, True),
                 (f"{obj}, --no-plots, interpreted", ["--objective", obj, "--no-plots"],
                  {"FFSPACE_COMPILE": "0"}, False),
                 (f"{obj}, with figures, warm caches", ["--objective", obj], {}, False))
        _process(cases[0][1])  # fills the warm caches if this machine has none yet
        for label, extra, env, fresh in cases:
            runs = [_process(extra, env, fresh) for _ in range(args.repeat)]
            m, t, w, _ = (statistics.median(c) for c in zip(*runs))
            print(f"  {label:52s} {m:10.3f} {t:10.3f} {w:7.3f} {runs[-1][3]:4d}")
        print("  (main: the solving process alone; tree: with its helpers and compilers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
