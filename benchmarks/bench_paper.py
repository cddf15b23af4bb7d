"""Benchmark: the paper's problem from URDF to a verified solution.

Prints a table of medians over ``--repeat`` runs:

* build (servicer, dynamics, OCP) and solve time of the paper's problem
  (``problems/crain_ulrich.toml``) under its own settings and under quicker
  meshes, with the cost error against the converged optimum;
* reduced vs full formulation on the same mesh (same optimum, time);
* the whole ``ffspace solve`` process (imports included), with and without figures.

The converged optimum is established as the limit under mesh refinement: the
paper's file refines (hp, tolerance 1e-6) until the collocation defect is
below 1e-6 and the re-simulation verifies; the objective of its last meshes
agrees to better than 1e-7 relative, and a refinement to 1e-7 (``--reference``
reruns it) moves it by less than that.  Run from the repository root::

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
    """One solve from the URDF: returns (build_s, solve_s, objective, status, n_meshes)."""
    from ffspace.space.planner import solve_space_problem
    from ffspace.space.problem_file import load_problem

    problem = load_problem(PAPER, objective=objective).with_solver(formulation=formulation, **solver)
    result = solve_space_problem(problem, mesh=mesh)
    t = result.timing
    return t["build_s"], t["solve_s"], float(result.solution.objective), result.status, \
        len(result.solution.mesh_history)


def _formulations(repeat: int) -> None:
    """Reduced vs full on the same fixed mesh (no refinement, so both solve the same NLP size)."""
    from ffspace.ocp import Mesh

    print("reduced vs full formulation, same fixed mesh (16 x 6 LG points), no refinement")
    print(f"  {'objective':10s} {'form':8s} {'build s':>8s} {'solve s':>8s} {'J':>16s}")
    for objective in ("shoulder", "attitude", "effort"):
        for form in ("reduced", "full"):
            rows = [_solve(objective, formulation=form, mesh=Mesh.uniform(16, 6), max_mesh_iterations=0)
                    for _ in range(repeat)]
            b, s, j, status, _m = _median(rows)
            print(f"  {objective:10s} {form:8s} {b:8.2f} {s:8.2f} {j:16.10f}")


def _median(rows):
    return [statistics.median(c) if isinstance(c[0], float) else c[0] for c in zip(*rows)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--objective", default="shoulder")
    parser.add_argument("--reference", action="store_true", help="recompute the converged optimum (slow)")
    parser.add_argument("--skip-process", action="store_true")
    parser.add_argument("--only-formulations", action="store_true", help="only the reduced-vs-full table")
    args = parser.parse_args(argv)
    from ffspace.ocp import Mesh

    # (model build is timed inside each solve; the first import of yourdfpy is not)
    import ffspace.model.urdf  # noqa: F401
    import yourdfpy  # noqa: F401

    obj = args.objective
    if args.only_formulations:
        _formulations(args.repeat)
        return 0
    if args.reference:
        ref = _solve(obj, tolerance=1e-7, max_mesh_iterations=25)[2]
    else:
        ref = _solve(obj)[2]
    configs = [
        ("paper file (4x10, hp to 1e-6, verify 1e-4)", dict()),
        ("4x10, 2 refinements", dict(max_mesh_iterations=2)),
        ("4x10, no refinement", dict(max_mesh_iterations=0)),
        ("8x8, no refinement", dict(max_mesh_iterations=0, intervals=8, degree=8)),
        ("1x20, no refinement", dict(max_mesh_iterations=0, _mesh=Mesh.uniform(1, 20))),
        ("1x12, no refinement", dict(max_mesh_iterations=0, _mesh=Mesh.uniform(1, 12))),
    ]
    print(f"objective {obj}; converged optimum J* = {ref:.10g}")
    print(f"{'configuration':46s} {'build s':>8s} {'solve s':>8s} {'b+s s':>7s} {'J':>14s} {'rel err':>9s} "
          f"{'status':>12s} {'meshes':>6s}")
    for name, cfg in configs:
        cfg = dict(cfg)
        mesh = cfg.pop("_mesh", None)
        rows = [_solve(obj, mesh=mesh, **cfg) for _ in range(args.repeat)]
        b, s, j, status, meshes = _median(rows)
        print(f"{name:46s} {b:8.2f} {s:8.2f} {b + s:7.2f} {j:14.8f} {abs(j - ref) / abs(ref):9.1e} "
              f"{status:>12s} {meshes:6d}")
    print()
    _formulations(args.repeat)
    if not args.skip_process:
        print()
        print("whole `ffspace solve` process (imports included), wall time")
        for label, extra in (("effort, --no-plots", ["--objective", "effort", "--no-plots"]),
                             ("effort, with figures", ["--objective", "effort"]),
                             (f"{obj} (paper file), --no-plots", ["--objective", obj, "--no-plots"])):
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
