"""Benchmark: the cost of collision constraints (issue 23, item 5).

Three problems, each solved with and without its collision constraints (``[[obstacles]]`` and
``[collision]`` dropped), in this process with one shared model context per servicer, medians
over ``--repeat`` runs:

* ``ur5_panel``: ``examples/ur5_panel.toml``, a UR5 on a 100 kg servicer with a solar panel on
  the bus (mounted here, as ``examples/ur5_panel.py`` mounts it; needs example-robot-data);
* ``planar``: ``examples/planar_obstacle.toml``, the paper's robot past debris, 6 s;
* ``panda_self``: ``examples/panda_self_collision.toml``, a Panda on a 300 kg servicer with
  self-collision kept (90 shape pairs in 21 rows; mounted as ``examples/panda_servicer.py`` does).

Each row: status, the exact (coal) least clearance of the motion against the problem's scene
(m; also for the solve without constraints), the smooth rows per collocation point, the
meshes, total s (build + solve + verify, the exact check included) and the ratio to the
solve without collision constraints.

Run from the repository root::

    python benchmarks/bench_collision.py [--repeat 3] [--cases ur5_panel,planar,panda_self] [--json rows.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples"))


def _ur5_problem(folder: Path) -> Any:
    from _spatial_example import robots_dir
    from ur5_panel import MOUNT

    from ffspace.cli import main as ffspace_main
    from ffspace.space import load_problem

    urdf = folder / "servicer.urdf"
    if ffspace_main(["mount", str(robots_dir() / "ur_description/urdf/ur5_robot.urdf"), *MOUNT, "-o", str(urdf)]):
        raise SystemExit("mount failed")
    return load_problem(ROOT / "examples" / "ur5_panel.toml", urdf=urdf)


def _panda_problem(folder: Path) -> Any:
    from _spatial_example import robots_dir
    from panda_servicer import MOUNT

    from ffspace.cli import main as ffspace_main
    from ffspace.space import load_problem

    urdf = folder / "servicer.urdf"
    if ffspace_main(["mount", str(robots_dir() / "panda_description/urdf/panda.urdf"), *MOUNT, "--spatial",
                     "-o", str(urdf)]):
        raise SystemExit("mount failed")
    return load_problem(ROOT / "examples" / "panda_self_collision.toml", urdf=urdf)


def _planar_problem(folder: Path) -> Any:
    from ffspace.space import load_problem

    return load_problem(ROOT / "examples" / "planar_obstacle.toml")


CASES = {"ur5_panel": _ur5_problem, "planar": _planar_problem, "panda_self": _panda_problem}


def run_case(name: str, repeat: int) -> list[dict[str, Any]]:
    """Solve one problem with and without collisions, ``repeat`` times each; one row per variant."""
    from ffspace.space import load_context, solve
    from ffspace.space.collision import check_solution, scene_for

    with tempfile.TemporaryDirectory() as tmp:
        problem = CASES[name](Path(tmp))
        context = load_context(replace(problem, collision=None))
        scene = scene_for(context.servicer, problem.collision)
        rows = []
        for variant, asked in (("without", replace(problem, collision=None)), ("with", problem)):
            runs = []
            for _ in range(repeat):
                result = solve(asked, context)
                clearance = check_solution(scene, result.space_ocp, context.formulation, result.solution)
                runs.append({"status": result.status, "clearance_m": clearance.min_clearance_m,
                             "meshes": len(result.solution.mesh_history), "total_s": result.timing["total_s"],
                             "rows": result.space_ocp.ocp.nc})
            rows.append({"case": name, "collision": variant, "status": runs[0]["status"],
                         "clearance_m": runs[0]["clearance_m"], "rows": runs[0]["rows"], "meshes": runs[0]["meshes"],
                         "total_s": statistics.median(r["total_s"] for r in runs), "repeat": repeat})
        rows[1]["ratio"] = rows[1]["total_s"] / rows[0]["total_s"]
        return rows


def main(argv: list[str] | None = None) -> int:
    """Run the cases and print the table."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    rows = [row for name in args.cases.split(",") for row in run_case(name, args.repeat)]
    print(f"{'case':10s} {'collision':9s} {'status':10s} {'clearance m':>11s} {'path rows':>9s} {'meshes':>6s} "
          f"{'total s (median)':>16s} {'ratio':>6s}")
    for r in rows:
        ratio = f"{r['ratio']:.2f}" if "ratio" in r else ""
        print(f"{r['case']:10s} {r['collision']:9s} {r['status']:10s} {r['clearance_m']:11.4f} {r['rows']:9d} "
              f"{r['meshes']:6d} {r['total_s']:16.2f} {ratio:>6s}")
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
