"""Shared steps of the bring-your-own-arm examples (not an example itself).

1. ``ffspace mount`` the arm on a spatial servicer base (into the output folder);
2. read the problem file (``[target]``: the end-effector pose at tf);
3. solve it twice: ``effort``, then the file's objective (least base disturbance) from it;
4. write ``solution.json``, ``trajectory.csv`` and ``playback.html`` for each;
5. print the comparison.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import math
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

HERE = Path(__file__).resolve().parent


def robots_dir() -> Path:
    """example-robot-data's robots/ folder."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))


def run(name: str, arm_relpath: str, mount_args: list[str], argv: list[str] | None = None,
        prepare_arm: Callable[[Path, Path], Path] | None = None) -> int:
    """Mount, solve (least disturbance and least effort), write and summarise one example.

    ``prepare_arm(arm_urdf, out_dir)``, if given, returns the URDF to mount instead of the
    example-robot-data file (e.g. a copy with the gripper held closed), written into ``out_dir``.
    """
    from ffspace.cli import main as ffspace_main
    from ffspace.model import load_servicer
    from ffspace.results import write_results_dir
    from ffspace.space import load_context, load_problem, solve
    from ffspace.space.problem import ConstraintOptions

    parser = argparse.ArgumentParser(description=f"{name} on a free-flying servicer")
    parser.add_argument("--out", type=Path, default=HERE / "out" / name, help="output folder")
    parser.add_argument("--no-html", action="store_true", help="skip the meshcat HTML export")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    servicer_urdf = args.out / "servicer.urdf"
    arm = robots_dir() / arm_relpath
    if prepare_arm is not None:
        arm = prepare_arm(arm, args.out)
    # the same as the command line `ffspace mount ARM.urdf ... --spatial -o SERVICER.urdf`
    rc = ffspace_main(["mount", str(arm), *mount_args, "--spatial", "-o", str(servicer_urdf)])
    if rc:
        return rc
    problem_file = HERE / f"{name}_servicer.toml"
    problem = load_problem(problem_file, urdf=servicer_urdf)
    servicer = load_servicer(problem.urdf, ee_frame=problem.ee_frame)
    # the arm's meshes are package://example-robot-data/... URIs: let the viewer find that package
    servicer = replace(servicer, package_dirs=(str(robots_dir().parents[1]),) + tuple(servicer.package_dirs))
    context = load_context(problem, servicer=servicer)
    results = {}
    # least effort first: its motion is the starting point of the least-disturbance solve
    for label, objective in (("min_effort", "effort"), ("min_disturbance", problem.objective.name)):
        t0 = time.perf_counter()
        # the least-effort motion is the unconstrained one: the comparison, and the first guess
        asked = problem.with_objective(objective) if label == "min_disturbance" else \
            replace(problem.with_objective(objective), constraints=ConstraintOptions())
        res = solve(asked, context, progress=None, guess=results.get("min_effort"))
        write_results_dir(args.out / label, res, html=not args.no_html)
        results[label] = res
        m = res.motion.metrics()
        print(f"{label:16s} objective {objective!r}: {res.status}, base attitude angle final "
              f"{math.degrees(m['attitude_final_rad']):.3f} deg, max {math.degrees(m['attitude_max_abs_rad']):.3f} deg, "
              f"effort {m['integral_effort']:.4g} N^2 m^2 s, peak |m_com| {m['peak_m_com']:.3g} N m, "
              f"{time.perf_counter() - t0:.1f} s", flush=True)
    dist = results["min_disturbance"].motion.metrics()
    eff = results["min_effort"].motion.metrics()
    chk = results["min_disturbance"].checks
    print(f"{name}: least-disturbance motion turns the base by {math.degrees(dist['attitude_final_rad']):.3f} deg "
          f"at tf against {math.degrees(eff['attitude_final_rad']):.3f} deg for least effort "
          f"({dist['attitude_final_rad'] / eff['attitude_final_rad']:.2f}x), at "
          f"{dist['integral_effort'] / eff['integral_effort']:.2f}x the effort; quaternion norm error "
          f"{chk['quat_norm_error_mesh']:.1e} (mesh points), numeric-Pinocchio re-simulation error "
          f"{chk['pinocchio_max_q_error']:.1e} (q) / {chk['pinocchio_max_v_error']:.1e} (v), "
          f"|momentum| <= {chk['max_abs_momentum']:.1e}; total {time.perf_counter() - start:.1f} s -> {args.out}")
    return 0 if all(r.optimal for r in results.values()) else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit("run ur5_servicer.py, z1_servicer.py or xarm7_servicer.py")
