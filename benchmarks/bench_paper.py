"""Benchmark: the paper's problem from URDF to a verified solution.

Prints a table of medians over ``--repeat`` runs:

* model build, NLP time, verification and the whole wall time of
  :func:`solve_space_problem` (URDF -> verified solution sampled at 2001
  times) for the paper's problem (``problems/crain_ulrich.toml``) under its own
  settings (switch times as unknowns after the first mesh, hp to 1e-6), with
  switch times off (hp only), and on a single coarse mesh; the first call in
  the process (plugin loading, first imports) is reported on its own;
* reduced vs full formulation on the same mesh (same optimum, time);
* the whole ``ffspace solve`` process (imports included), with figures (the
  default) and without.

The converged optimum J* is the limit under mesh refinement, recomputed here
with switch times and a 1e-8 refinement tolerance; the hp-only refinement to
1e-7 agrees with it to about 1e-9 relative (``--check-reference`` reruns that).
Run from the repository root::

    python benchmarks/bench_paper.py [--repeat 3] [--objective shoulder] [--skip-process]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "problems" / "crain_ulrich.toml"


def _solve(objective: str, formulation: str = "reduced", mesh=None, **solver):
    """One solve from the URDF: (build_s, nlp_s, verify_s, wall_s, objective, status, n_meshes)."""
    from ffspace.space.planner import solve_space_problem
    from ffspace.space.problem_file import load_problem

    problem = load_problem(PAPER, objective=objective).with_solver(formulation=formulation, **solver)
    start = time.perf_counter()
    result = solve_space_problem(problem, mesh=mesh)
    wall = time.perf_counter() - start
    t = result.timing
    verify_s = float(result.solution.timing.get("verify_s", 0.0))
    return (t["build_s"], t["solve_s"], verify_s, wall, float(result.solution.objective), result.status,
            len(result.solution.mesh_history))


def _formulations(repeat: int) -> None:
    """Reduced vs full on the same fixed mesh (no refinement, so both solve the same NLP size)."""
    from ffspace.ocp import Mesh

    print("reduced vs full formulation, same fixed mesh (16 x 6 LG points), no refinement")
    print(f"  {'objective':10s} {'form':8s} {'build s':>8s} {'solve s':>8s} {'J':>16s}")
    for objective in ("shoulder", "attitude", "effort"):
        for form in ("reduced", "full"):
            rows = [_solve(objective, formulation=form, mesh=Mesh.uniform(16, 6), max_mesh_iterations=0)
                    for _ in range(repeat)]
            b, s, _v, _w, j, status, _m = _median(rows)
            print(f"  {objective:10s} {form:8s} {b:8.2f} {s:8.2f} {j:16.10f}")


def _median(rows):
    return [statistics.median(c) if isinstance(c[0], float) else c[0] for c in zip(*rows)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--objective", default="shoulder")
    parser.add_argument("--check-reference", action="store_true",
                        help="also refine by hp alone to 1e-7 and compare with J* (slow)")
    parser.add_argument("--skip-process", action="store_true")
    parser.add_argument("--only-formulations", action="store_true", help="only the reduced-vs-full table")
    args = parser.parse_args(argv)
    from ffspace.ocp import Mesh

    # (the first import of yourdfpy is not timed; the first solve is reported apart)
    import ffspace.model.urdf  # noqa: F401
    import yourdfpy  # noqa: F401

    obj = args.objective
    if args.only_formulations:
        _formulations(args.repeat)
        return 0
    cold = _solve(obj)
    ref = _solve(obj, tolerance=1e-8, max_mesh_iterations=25)[4]
    print(f"objective {obj}; converged optimum J* = {ref:.10g} (switch times, refined to 1e-8)")
    if args.check_reference:
        hp = _solve(obj, tolerance=1e-7, max_mesh_iterations=25, switch_times=False)[4]
        print(f"  hp refinement alone to 1e-7: {hp:.10g} (rel. difference {abs(hp - ref) / abs(ref):.1e})")
    configs = [
        ("paper file (switch times, hp to 1e-6)", dict()),
        ("paper file, switch times off (hp only)", dict(switch_times=False)),
        ("4x10, no refinement", dict(max_mesh_iterations=0)),
        ("1x20, no refinement", dict(max_mesh_iterations=0, _mesh=Mesh.uniform(1, 20))),
    ]
    header = (f"{'configuration':40s} {'build s':>8s} {'NLP s':>7s} {'verify':>7s} {'b+N+v':>7s} {'wall s':>7s} "
              f"{'J':>14s} {'rel err':>9s} {'status':>11s} {'meshes':>6s}")
    print(header)

    def row(name, values):
        b, s, v, w, j, status, meshes = values
        print(f"{name:40s} {b:8.3f} {s:7.3f} {v:7.3f} {b + s + v:7.3f} {w:7.3f} {j:14.8f} "
              f"{abs(j - ref) / abs(ref):9.1e} {status:>11s} {meshes:6d}")

    row("paper file, first call in the process", cold)
    for name, cfg in configs:
        cfg = dict(cfg)
        mesh = cfg.pop("_mesh", None)
        row(name, _median([_solve(obj, mesh=mesh, **cfg) for _ in range(args.repeat)]))
    print("  (build: model + OCP + transcriptions; NLP: solver time summed over meshes; verify: the")
    print("   re-simulation; wall: all of solve_space_problem, incl. error estimates and 2001 output samples)")
    print()
    _formulations(args.repeat)
    if not args.skip_process:
        print()
        print("whole `ffspace solve` process (imports included), wall time")
        for label, extra in ((f"{obj} (paper file), with figures", ["--objective", obj]),
                             (f"{obj} (paper file), --no-plots", ["--objective", obj, "--no-plots"]),
                             ("effort, with figures", ["--objective", "effort"])):
            times = []
            for _ in range(args.repeat):
                with tempfile.TemporaryDirectory() as tmp:
                    start = time.perf_counter()
                    proc = subprocess.run([sys.executable, "-m", "ffspace.cli", "solve", str(PAPER), "--out",
                                           str(Path(tmp) / "out"), "--quiet", *extra],
                                          capture_output=True, text=True)
                    times.append(time.perf_counter() - start)
            print(f"  {label:36s} {statistics.median(times):6.2f} s  (exit {proc.returncode})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
