"""Benchmark: least effort under a tight attitude bound, on arms nobody tuned for (issue 10).

The recommended least-disturbance form (``[objective] name = "effort"`` with
``[constraints] attitude_final_max = 0.0087``, 0.5 deg, and for one case the path bound
``attitude_max = 0.02``) on the example-robot-data arms of the new user's trial
(docs/explanation/measured-limits.md, "Arms nobody here tuned for"), with default settings.  Each case is one
``ffspace solve FILE --out DIR --no-plots`` process, measured as in
``benchmarks/bench_own_arm.py`` (whose row reader and table this script shares):

* ``talos-joint`` / ``talos-ee``: TALOS's left arm (6 joints) on a 100 kg base, 5 s, a joint /
  an end-effector target;
* ``baxter-joint``: Baxter's left arm (7 joints) on a 500 kg base, 4.5 s;
* ``so100-joint`` / ``so100-joint-path``: the SO-ARM100 (5 joints) on a 12 kg base, 4.5 s,
  without / with the path bound;
* ``kinova-joint``: the Kinova Jaco2 (6 joints, three continuous, mounted as revolute) on a
  200 kg base, 5 s (least effort alone turns the base 2.4 deg);
* ``ur3-joint``: the UR3 on an 80 kg base, 4 s (least effort alone: 5.7 deg);
* ``g1-joint``: Unitree G1's left arm (7 joints, the rest of the humanoid held) on a 500 kg
  base, 5 s, under a 0.0005 rad (0.029 deg) bound (least effort alone: 0.079 deg).

The servicers are mounted first (``ffspace mount``, the trial's commands) into
``benchmarks/out/tight_bound/`` (ignored by git) when missing; the problem files are in
``benchmarks/problems/tight/``.  Prints one row per case, medians over ``--repeat`` runs:
status, verified, J, attitude at tf, meshes, IPOPT iterations (summed over meshes), build /
solve s, process wall s and CPU s (user + system of the child).

Run from the repository root::

    python benchmarks/bench_tight_bound.py [--repeat 1] [--cases 'talos-*'] [--timeout 300] [--json rows.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_own_arm  # noqa: E402  (the row reader and the table of the own-arm benchmark)
from own_arm_servicers import robots_dir  # noqa: E402

OUT = ROOT / "benchmarks" / "out" / "tight_bound"
PROBLEMS = ROOT / "benchmarks" / "problems" / "tight"

#: arm -> (URDF inside example-robot-data's robots/, ``ffspace mount`` arguments of the trial)
SERVICERS: dict[str, tuple[str, list[str]]] = {
    "talos": ("talos_data/robots/talos_left_arm.urdf",
              ["--base-mass", "100", "--base-inertia", "10", "10", "10", "--mount-xyz", "0", "0", "0.5",
               "--fixed-joint", "gripper_left_joint"]),
    "baxter": ("baxter_description/urdf/baxter.urdf",
               ["--base-mass", "500", "--base-inertia", "100", "100", "100", "--mount-xyz", "0", "0", "0.8",
                *[arg for j in ("head_pan", "right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1",
                                "right_w2", "l_gripper_l_finger_joint", "l_gripper_r_finger_joint",
                                "r_gripper_l_finger_joint", "r_gripper_r_finger_joint")
                  for arg in ("--fixed-joint", j)]]),
    "so100": ("so_arm_description/urdf/so100.urdf",
              ["--base-mass", "12", "--base-inertia", "0.15", "0.15", "0.12", "--mount-xyz", "0", "0", "0.15",
               "--fixed-joint", "gripper"]),
    "kinova": ("kinova_description/robots/kinova.urdf",
               ["--base-mass", "200", "--base-inertia", "30", "30", "30", "--mount-xyz", "0", "0", "0.5",
                "--continuous-as-revolute"]),
    "ur3": ("ur_description/urdf/ur3_robot.urdf",
            ["--base-mass", "80", "--base-inertia", "8", "8", "8", "--mount-xyz", "0", "0", "0.4"]),
    "g1": ("g1_description/urdf/g1_29dof_rev_1_0.urdf",
           ["--base-mass", "500", "--base-inertia", "80", "80", "80", "--mount-xyz", "0", "0", "0.5",
            *[arg for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch",
                            "wrist_yaw") for arg in ("--arm-joint", f"left_{j}_joint")]]),
}

#: case name -> problem file (its own objective and constraints)
CASES: dict[str, Path] = {
    "talos-joint": PROBLEMS / "talos_joint_dist.toml",
    "talos-ee": PROBLEMS / "talos_ee_dist.toml",
    "baxter-joint": PROBLEMS / "baxter_joint_dist.toml",
    "so100-joint": PROBLEMS / "so100_joint_dist.toml",
    "so100-joint-path": PROBLEMS / "so100_joint_dist_path.toml",
    "kinova-joint": PROBLEMS / "kinova_joint_dist.toml",
    "ur3-joint": PROBLEMS / "ur3_joint_dist.toml",
    "g1-joint": PROBLEMS / "g1_joint_dist.toml",
}


def write_servicers(arms: set[str]) -> None:
    """Mount each arm of ``arms`` unless its servicer URDF exists."""
    from ffspace.cli import main as ffspace_main

    OUT.mkdir(parents=True, exist_ok=True)
    for arm in sorted(arms):
        out = OUT / f"{arm}_servicer.urdf"
        if out.exists():
            continue
        relpath, args = SERVICERS[arm]
        rc = ffspace_main(["mount", str(robots_dir() / relpath), *args, "--spatial", "-o", str(out)])
        if rc:
            raise SystemExit(f"ffspace mount failed for {arm} (exit {rc})")


def main(argv: list[str] | None = None) -> int:
    """Run the selected cases and print the table of medians."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=1, help="runs per case (medians)")
    parser.add_argument("--cases", default=None, help="comma-separated glob patterns, e.g. 'talos-*'")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds before a run is killed")
    parser.add_argument("--json", type=Path, default=None, help="also write every run's row here")
    args = parser.parse_args(argv)
    # the own-arm benchmark's reader runs CASES[name] = (file, objective override)
    bench_own_arm.CASES.clear()
    bench_own_arm.CASES.update({name: (path, None) for name, path in CASES.items()})
    names = bench_own_arm.select(args.cases)
    write_servicers({name.split("-")[0] for name in names})
    print(bench_own_arm.HEADER, flush=True)
    all_rows = []
    for name in names:
        rows = [bench_own_arm.run_case(name, args.timeout, {}) for _ in range(args.repeat)]
        all_rows += rows
        print(bench_own_arm.format_row(bench_own_arm.summarise(name, rows)), flush=True)
        if args.json:
            args.json.write_text(json.dumps(all_rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
