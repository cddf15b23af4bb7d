"""One task: the solver adapter (straight-line and random starts) and the forked, time-limited run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ffspace.sweep import parse_sweep, sweep_tasks
from ffspace.sweep._solve import solve_point
from ffspace.sweep.tasks import bundle_files, point_problem_text, run_task

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "problems" / "crain_ulrich.toml"
J_STAR = 19.4920721  # the paper problem's optimum (README)


@pytest.fixture(scope="module")
def paper_payloads():
    spec = parse_sweep({"sweep": {"problem": str(PAPER), "starts": 2, "seed": 5}})
    files = bundle_files(spec)
    return [{"problem": point_problem_text(spec, t.point.values), "files": files, "start": t.start, "seed": t.seed}
            for t in sweep_tasks(spec)]


def test_straight_and_random_starts_reach_the_paper_optimum(paper_payloads):
    p0, p1 = paper_payloads
    rows = [run_task(p0, timeout_s=300), solve_point(p1["problem"], p1["files"], p1["start"], p1["seed"])]
    assert rows[0]["outcome"] == "solved" and rows[0]["worker"].startswith("pid")  # forked, not on Dask
    for r in rows:
        assert r["status"] == "optimal" and r["verified"]
        assert abs(r["objective"] - J_STAR) < 1e-4
        assert 0.05 < r["attitude_final_rad"] < 0.07 and abs(r["reaction_peak_Nm"] - 3.0) < 1e-6
        assert r["mesh_iterations"] >= 1 and r["nlp_iterations"] > 0
    # the random start is another guess: IPOPT takes another path to the optimum
    assert rows[0]["nlp_iterations"] != rows[1]["nlp_iterations"]


def test_random_start_guess_differs_from_the_straight_line(paper_payloads, monkeypatch):
    import ffspace.ocp as ocp

    seen = []
    real = ocp.solve

    def spy(problem, **kw):
        seen.append(np.asarray(kw["guess"]["x"]))
        kw["refine"] = False
        return real(problem, **kw)

    monkeypatch.setattr(ocp, "solve", spy)
    p = paper_payloads[1]
    solve_point(p["problem"], p["files"], 1, p["seed"])
    solve_point(p["problem"], p["files"], 1, p["seed"] + 1)
    straight = np.linspace(0.53, 0.615, 41)
    assert np.abs(seen[0][:, 1] - straight).max() > 0.05  # q:shoulder leaves the straight line
    assert np.abs(seen[0] - seen[1]).max() > 0.05  # and another seed gives another path


def test_time_limit_kills_the_solve_and_says_so(paper_payloads):
    row = run_task(paper_payloads[0], timeout_s=0.05)
    assert row["outcome"] == "timeout" and "0.05 s" in row["reason"]
    assert row["task_s"] - row["warmup_s"] < 5.0  # killed, not waited for


def test_bad_override_is_a_row_with_the_reason(paper_payloads):
    spec = parse_sweep({"sweep": {"problem": str(PAPER)}, "set": {"bounds.torque.shoulder": "three"}})
    payload = {**paper_payloads[0], "problem": point_problem_text(spec, {})}
    row = run_task(payload, timeout_s=60)
    assert row["outcome"] == "error" and "ProblemFileError" in row["reason"] and "torque" in row["reason"]


def test_spatial_problem_through_the_same_adapter(tmp_path):
    """A 3-DoF arm on a 6-DoF base (the test servicer of test_space_formulations_spatial), one coarse mesh."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from test_space_formulations_spatial import arm3_problem_toml, mount_arm3

    mount_arm3(tmp_path)
    text = arm3_problem_toml("robot.urdf")
    files = {"robot.urdf": (tmp_path / "servicer.urdf").read_bytes()}
    line, rand = (solve_point(text, files, start, seed=3, solution_files=(start == 1)) for start in (0, 1))
    for r in (line, rand):
        assert r["status"] == "optimal" and r["verified"] and r["reaction_peak_Nm"] > 0
    assert abs(line["objective"] - rand["objective"]) < 1e-6 * line["objective"]
    assert line["nlp_iterations"] != rand["nlp_iterations"]
    assert {"solution.json", "trajectory.csv"} <= set(rand["files"])


def test_warm_up_problem_is_feasible_whatever_the_task(tmp_path):
    """The worker's warm-up (outside the time limit) holds still: an infeasible task cannot keep it busy."""
    import sys
    import tomllib

    sys.path.insert(0, str(Path(__file__).parent))
    from test_space_formulations_spatial import mount_arm3

    from ffspace.sweep.tasks import warm_up_problem_text

    mount_arm3(tmp_path)
    # a far move in 0.3 s on 0.01 N m with the base held to 1e-6 rad: no motion does it
    task = """
[model]
urdf = "robot.urdf"
[time]
tf = 0.3
[objective]
name = "attitude_final"
[initial]
joints = { j1 = 0.0, j2 = 0.3, j3 = -0.6 }
[final]
joints = { j1 = 2.5, j2 = -1.4, j3 = 1.5 }
joint_rates = { j1 = 0.0, j2 = 0.0, j3 = 0.0 }
[constraints]
attitude_final_max = 1e-6
[bounds]
torque = { j1 = 0.01, j2 = 0.01, j3 = 0.01 }
[solver]
intervals = 3
degree = 6
"""
    warm = tomllib.loads(warm_up_problem_text(task))
    assert warm["final"]["joints"] == warm["initial"]["joints"] == {"j1": 0.0, "j2": 0.3, "j3": -0.6}
    assert "constraints" not in warm and warm["objective"] == {"name": "effort", "regularisation": 0}
    assert warm["bounds"] == tomllib.loads(task)["bounds"] and warm["solver"]["max_mesh_iterations"] == 1
    files = {"robot.urdf": (tmp_path / "servicer.urdf").read_bytes()}
    row = solve_point(warm_up_problem_text(task), files)
    assert row["status"] == "optimal" and row["nlp_iterations"] < 20 and row["objective"] < 1e-8
    assert row["attitude_final_rad"] < 1e-8
