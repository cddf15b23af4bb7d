"""``ffspace solve PROBLEM.toml --out DIR``: solve a free-floating manipulation problem.

Reads the problem file (URDF, horizon, boundary conditions, bounds,
objective), solves it with the Gauss pseudospectral method (printing one line
per mesh iteration), verifies it by re-simulation and writes ``DIR``:
``solution.json``, ``trajectory.csv`` and the paper's Figures 2-7 (the
transpose-Jacobian baseline is simulated for Figures 6-7).  ``DIR`` is
replaced only once everything is written.  Exit status 0 when the solution is
optimal (converged and verified), 1 when it is not (the files are still
written, ``status`` says what happened), 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys
import time

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "solve",
        help="solve a problem file (objective, boundary conditions, bounds) and write DIR",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("problem", help="problem file (TOML), e.g. problems/crain_ulrich.toml")
    parser.add_argument("--out", required=True, metavar="DIR", help="results directory (replaced atomically)")
    parser.add_argument("--objective", default=None,
                        help="override the file's objective: shoulder, base_com, attitude, effort, "
                             "attitude_final, or a weighted sum such as 'attitude_final+0.001*effort'")
    parser.add_argument("--formulation", choices=("reduced", "full"), default=None,
                        help="override the file's formulation (reduced: base translation eliminated "
                             "by momentum conservation)")
    parser.add_argument("--solver", default=None, help="NLP solver: ipopt, sqp-proxqp or snopt")
    parser.add_argument("--no-plots", action="store_true",
                        help="skip the figures (and the baseline they need)")
    parser.add_argument("--quiet", action="store_true", help="print only the final summary")
    parser.set_defaults(func=run)


def _is_spatial(path: str) -> bool:
    """Whether a problem file is for a spatial (6-DoF) base (see ``is_spatial_problem_file``)."""
    from ..errors import FFSpaceError
    from ..space.problem_file import is_spatial_problem_file

    try:
        return is_spatial_problem_file(path)
    except FFSpaceError:
        return False  # the planar loader reports the file's problem


def _run_spatial(args: argparse.Namespace, start: float, say) -> int:
    from ..errors import ProblemFileError
    from ..space.spatial import solve_spatial_file, write_spatial_solution_dir

    if args.formulation:
        raise ProblemFileError(args.problem, "--formulation",
                               "applies to a planar base only (a spatial base has one formulation: "
                               "Pinocchio's configuration and velocity as states)")

    say(f"problem {args.problem} (spatial base)")
    result = solve_spatial_file(args.problem, objective=args.objective, nlp_solver=args.solver,
                                progress=say)
    write_spatial_solution_dir(args.out, result)
    rec = result.record()
    print(f"{result.status}: objective {rec['objective']:.8g} ({rec['objective_name']}), "
          f"base attitude final {rec['attitude']['final_rad']:.6f} rad; verified {rec['verified']}; "
          f"process {time.perf_counter() - start:.2f} s -> {args.out} (no figures for a spatial base)")
    return _exit_status(result)


def run(args: argparse.Namespace) -> int:
    from .._background import Background
    from ..errors import UrdfError
    from ..model.urdf import yourdfpy_problem
    from ..space.planner import run_baseline, solve_space_problem, write_solution_dir
    from ..space.problem_file import load_problem

    start = time.perf_counter()
    say = (lambda _line: None) if args.quiet else (lambda line: print(line, flush=True))
    if _is_spatial(args.problem):
        return _run_spatial(args, start, say)
    problem = load_problem(args.problem, objective=args.objective)
    changes = {}
    if args.formulation:
        changes["formulation"] = args.formulation
    if args.solver:
        changes["nlp_solver"] = args.solver
    if changes:
        problem = problem.with_solver(**changes)
    say(f"problem {args.problem}: objective {problem.objective.name}, tf = {problem.tf:g} s, "
        f"{problem.solver.formulation} formulation, {problem.solver.nlp_solver}")
    # Two helpers (a 2-core machine is the target): one loads the URDF with
    # yourdfpy, the last validation step, while this process solves; both
    # import matplotlib meanwhile and then draw the figures in parallel.
    # (FFSPACE_HELPERS=0 runs everything in this process, see Background)
    with Background(workers=2, preload=() if args.no_plots else ("matplotlib.pyplot",)) as helpers:
        yourdfpy_check = helpers.submit(yourdfpy_problem, problem.urdf)

        def require_yourdfpy(_tmp) -> None:
            message = yourdfpy_check.result()
            if message is not None:
                raise UrdfError(problem.urdf, None, f"yourdfpy cannot load the file: {message}")

        # Without a context the model build is timed as part of this solve's build.
        result = solve_space_problem(problem, progress=say, yourdfpy_check=False)
        baseline = None if args.no_plots else run_baseline(problem, result.context)
        write_solution_dir(args.out, result, baseline=baseline, plots=not args.no_plots,
                           extra_files=require_yourdfpy, submit=helpers.submit)
    rec = result.record()
    ver = rec["verification"]
    print(f"{result.status}: objective {rec['objective']:.8g} ({rec['objective_name']}), "
          f"base attitude final {rec['attitude']['final_rad']:.6f} rad, "
          f"peak {rec['attitude']['max_abs_rad']:.6f} rad; "
          f"verified {rec['verified']} (max state error {_fmt(ver['max_state_error'])}); "
          f"build {rec['timing']['build_s']:.2f} s, solve {rec['timing']['solve_s']:.2f} s, "
          f"process {time.perf_counter() - start:.2f} s -> {args.out}")
    return _exit_status(result)


def _exit_status(result) -> int:
    """0 for an optimal solution; else 1, saying so on stderr (the files are written either way)."""
    if result.optimal:
        return 0
    print(f"ffspace solve: the solution is not optimal (status {result.status!r}); "
          f"files written with that status", file=sys.stderr)
    return 1


def _fmt(value) -> str:
    return "n/a" if value is None else f"{value:.1e}"
