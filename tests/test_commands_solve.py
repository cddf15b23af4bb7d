"""Tests of ``ffspace solve`` (ffspace.commands.solve) as a user runs it.

Quick settings: the paper's problem file with the smooth ``effort`` objective on an 8 x 8 mesh.
"""

from __future__ import annotations

import json
import math
import re

import pytest

from ffspace.cli import main
from ffspace._ownership import MANIFEST
from conftest import previous_results, quick_paper_problem


def _quick_problem_file(tmp_path, **replace):
    """The paper's file with quick solver settings (and any line replaced)."""
    return quick_paper_problem(tmp_path, **replace)


def test_cli_solve_writes_dir_and_exits_zero(tmp_path, capsys):
    problem = _quick_problem_file(tmp_path)
    out = tmp_path / "res"
    rc = main(["solve", str(problem), "--out", str(out), "--no-plots"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "mesh 0:" in text and "solver iterations" in text and "optimal" in text
    rec = json.loads((out / "solution.json").read_text())
    assert rec["status"] == "optimal" and rec["objective_name"] == "effort"
    assert (out / "trajectory.csv").is_file() and not list(out.glob("*.png"))


@pytest.mark.parametrize("args, replace, match", [
    (["--objective", "torque"], {}, "unknown objective 'torque'; valid choices: 'shoulder'"),
    ([], {"joints = { shoulder = 0.615, elbow = -0.326 }": "joints = { shoulder = 0.615, wrist = -0.326 }"},
     "final.joints.wrist: the URDF has no arm joint 'wrist'"),
    ([], {"joints = { shoulder = 0.53, elbow = 0.778 }": "joints = { shoulder = 0.53, elbow = 1.778 }"},
     r"initial.joints.elbow: 1.778 rad is outside"),
    (["--formulation", "full", "--solver", "nope"], {}, "unknown solver 'nope'"),
])
def test_cli_bad_input_leaves_dir_untouched(tmp_path, capsys, args, replace, match):
    problem = _quick_problem_file(tmp_path, **replace)
    out = tmp_path / "res"
    previous_results(out)
    rc = main(["solve", str(problem), "--out", str(out), "--no-plots", *args])
    err = capsys.readouterr().err
    assert rc == 2
    # one line per problem of the file (a misspelt joint is also a missing one: two lines)
    assert all(line.startswith("ffspace solve: error: ") for line in err.strip().splitlines())
    assert re.search(match, err), err
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "old.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["problem.toml", "res"]


def test_cli_infeasible_writes_status_and_exits_one(tmp_path, capsys):
    problem = _quick_problem_file(tmp_path, **{
        "torque = { shoulder = 3.0, elbow = 3.0 }": "torque = { shoulder = 0.01, elbow = 0.01 }",
        "intervals = 8 ": "intervals = 2 ", "max_mesh_iterations = 2": "max_mesh_iterations = 1"})
    out = tmp_path / "res"
    rc = main(["solve", str(problem), "--out", str(out), "--no-plots", "--quiet"])
    captured = capsys.readouterr()
    assert rc == 1
    assert "not optimal" in captured.err
    rec = json.loads((out / "solution.json").read_text())
    assert rec["status"] != "optimal" and "infeasible" in rec["status"].lower()
    assert math.isfinite(rec["objective"])


def _yourdfpy_rejects(path):
    return "simulated yourdfpy failure"


def test_cli_solve_waits_for_the_yourdfpy_check_before_writing(tmp_path, capsys, monkeypatch):
    # the yourdfpy load runs in a helper process while the solve goes on; its
    # verdict still decides whether anything is written
    import ffspace.model.urdf

    monkeypatch.setattr(ffspace.model.urdf, "yourdfpy_problem", _yourdfpy_rejects)
    problem = _quick_problem_file(tmp_path)
    out = tmp_path / "res"
    previous_results(out)
    rc = main(["solve", str(problem), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "yourdfpy cannot load the file: simulated yourdfpy failure" in err
    assert "crain_ulrich_2dof.urdf" in err
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "old.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["problem.toml", "res"]


@pytest.mark.parametrize("helpers", ["2", "0"])
def test_cli_solve_writes_the_figures_from_helpers(tmp_path, capsys, monkeypatch, helpers):
    monkeypatch.setenv("FFSPACE_HELPERS", helpers)  # "0": all in this process
    problem = _quick_problem_file(tmp_path)
    out = tmp_path / "res"
    assert main(["solve", str(problem), "--out", str(out), "--quiet"]) == 0
    names = sorted(p.name for p in out.glob("*.png"))
    assert names == sorted(["fig2_joint_torques.png", "fig3_end_effector_path.png", "fig4_reaction_torque.png",
                            "fig5_base_attitude.png", "fig6_baseline_attitude.png",
                            "fig7_baseline_reaction_torque.png", "attitude_all_objectives.png"])
    assert all(p.stat().st_size > 10_000 for p in out.glob("*.png"))


def test_formulation_is_refused_for_a_spatial_problem(tmp_path, capsys, erd_arm_urdfs):
    from ffspace.model.mount import mount_arm

    urdf = mount_arm(erd_arm_urdfs["ur5"], 100.0, (16.0, 16.0, 16.0), (0.0, 0.0, 0.5),
                     out_path=tmp_path / "servicer.urdf", base_kind="spatial")
    spatial = tmp_path / "s.toml"
    spatial.write_text(f'[model]\nurdf = "{urdf}"\n[time]\ntf = 2.0\n[initial]\n'
                       'joints = { shoulder_pan_joint = 0.0, shoulder_lift_joint = -1.2, elbow_joint = 1.5, '
                       'wrist_1_joint = -1.8, wrist_2_joint = -1.57, wrist_3_joint = 0.0 }\n'
                       '[target]\nee_position = [0, 0, 1]\n', encoding="utf-8")
    out = tmp_path / "res"
    rc = main(["solve", str(spatial), "--out", str(out), "--formulation", "full"])
    err = capsys.readouterr().err
    assert rc == 2 and "solver.formulation: applies to a planar base only" in err
    assert not out.exists()


def test_cli_solve_starts_from_a_previous_results_directory(tmp_path, capsys):
    problem = _quick_problem_file(tmp_path)
    assert main(["solve", str(problem), "--out", str(tmp_path / "first"), "--no-plots", "--quiet"]) == 0
    assert main(["solve", str(problem), "--out", str(tmp_path / "again"), "--no-plots", "--quiet",
                 "--guess", str(tmp_path / "first")]) == 0
    first = json.loads((tmp_path / "first" / "solution.json").read_text())
    again = json.loads((tmp_path / "again" / "solution.json").read_text())
    assert again["objective"] == pytest.approx(first["objective"], rel=1e-6)
    assert again["mesh"]["history"][0]["nlp_iterations"] < first["mesh"]["history"][0]["nlp_iterations"]
    capsys.readouterr()
    assert main(["solve", str(problem), "--out", str(tmp_path / "x"), "--guess", str(tmp_path / "none")]) == 2
    assert "no such trajectory file" in capsys.readouterr().err


def test_cli_time_limit_writes_what_it_has_and_says_why(tmp_path, capsys):
    # a limit IPOPT cannot meet: it stops the first mesh; the files are written, exit 1, and the
    # reason names the key to change (the trial's killed runs left nothing behind)
    problem = _quick_problem_file(tmp_path)
    out = tmp_path / "res"
    rc = main(["solve", str(problem), "--out", str(out), "--no-plots", "--quiet", "--time-limit", "1e-6"])
    captured = capsys.readouterr()
    assert rc == 1
    rec = json.loads((out / "solution.json").read_text())
    assert rec["status"] != "optimal" and "time_limit" in rec["reason"]
    assert any("time_limit" in a for a in rec["advice"])
    assert (out / "trajectory.csv").is_file()
    with pytest.raises(SystemExit):
        main(["solve", str(problem), "--out", str(out), "--time-limit", "-3"])
    assert "positive number of seconds" in capsys.readouterr().err
