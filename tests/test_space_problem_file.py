"""Tests of ffspace.space.problem_file: the TOML schema and its validation."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from ffspace.errors import ChoiceError, ProblemFileError
from ffspace.space.problem_file import load_problem, parse_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "problems" / "crain_ulrich.toml"
URDF = ROOT / "robots" / "crain_ulrich_2dof.urdf"
JOINTS = ("shoulder", "elbow")


def _raw(**changes):
    raw = {
        "model": {"urdf": str(URDF)},
        "time": {"tf": 4.0},
        "initial": {"joints": {"shoulder": 0.53, "elbow": 0.778}},
        "final": {"joints": {"shoulder": 0.615, "elbow": -0.326}},
        "bounds": {"torque": {"shoulder": 3.0, "elbow": 3.0}},
    }
    for key, value in changes.items():
        raw[key] = value
    return raw


def test_paper_file_has_the_paper_values():
    p = load_problem(PAPER)
    assert p.urdf == URDF.resolve()
    assert (p.t0, p.tf) == (0.0, 4.0)
    assert p.initial["joints"] == {"shoulder": 0.53, "elbow": 0.778}
    assert p.final["joints"] == {"shoulder": 0.615, "elbow": -0.326}
    assert p.torque_bounds == {"shoulder": 3.0, "elbow": 3.0}
    for lo, hi in p.position_bounds.values():
        assert lo == pytest.approx(-math.pi / 2) and hi == pytest.approx(math.pi / 2)
    assert p.objective.name == "shoulder"
    # the defaults the paper leaves open are explicit in the file
    assert p.initial["base_pose"] == {"x": 0.0, "y": 0.0, "theta": 0.0}
    assert p.initial["base_twist"] == {"vx": 0.0, "vy": 0.0, "omega": 0.0}
    assert p.final["joint_rates"] == {"shoulder": 0.0, "elbow": 0.0}
    assert "base_pose" not in p.final and "base_twist" not in p.final
    p.bind(JOINTS)


def test_objective_override_and_angles_in_pi():
    p = load_problem(PAPER, objective="attitude + 0.5*effort")
    assert p.objective.weights == {"attitude": 1.0, "effort": 0.5}
    raw = _raw(bounds={"torque": {"shoulder": 3, "elbow": 3},
                       "position": {"shoulder": ["-0.25*pi", "pi/4"], "elbow": [-1, "pi"]}})
    q = parse_problem(raw)
    assert q.position_bounds["shoulder"] == pytest.approx((-math.pi / 4, math.pi / 4))
    assert q.position_bounds["elbow"] == pytest.approx((-1.0, math.pi))


def test_unknown_objective_is_a_choice_error_listing_terms():
    with pytest.raises(ChoiceError, match="shoulder.*base_com.*attitude.*effort"):
        load_problem(PAPER, objective="torque")
    with pytest.raises(ChoiceError):
        parse_problem(_raw(objective={"name": "shoulder + 2*nope"}))


def test_unknown_joint_names_the_key_and_the_joints():
    raw = _raw(final={"joints": {"shoulder": 0.6, "wrist": 0.1}})
    p = parse_problem(raw, path=Path("x.toml"))
    with pytest.raises(ProblemFileError, match=r"x.toml: final.joints.wrist: .*shoulder, elbow"):
        p.bind(JOINTS)


def test_missing_final_joint():
    p = parse_problem(_raw(final={"joints": {"shoulder": 0.6}}))
    with pytest.raises(ProblemFileError, match="final.joints: no final position for joint.*elbow"):
        p.bind(JOINTS)


def test_boundary_outside_position_bounds():
    raw = _raw(initial={"joints": {"shoulder": 2.0, "elbow": 0.0}},
               bounds={"torque": {"shoulder": 3, "elbow": 3}, "position": {"shoulder": ["-pi/2", "pi/2"]}})
    p = parse_problem(raw)
    with pytest.raises(ProblemFileError, match=r"initial.joints.shoulder: 2 rad is outside"):
        p.bind(JOINTS)
    # without a bound in the file the URDF limit is used
    p2 = parse_problem(_raw(initial={"joints": {"shoulder": 0.0, "elbow": -1.7}}))
    with pytest.raises(ProblemFileError, match="initial.joints.elbow"):
        p2.bind(JOINTS, position_limits={"shoulder": (-1.57, 1.57), "elbow": (-1.57, 1.57)})


@pytest.mark.parametrize("changes, match", [
    ({"time": {"tf": 0.0}}, "time.tf: the final time"),
    ({"time": {}}, "time.tf: missing"),
    ({"model": {}}, "model.urdf: missing"),
    ({"model": {"urdf": "/nonexistent.urdf"}}, "model.urdf: no such file"),
    ({"bounds": {"torque": {"shoulder": -1}}}, "bounds.torque.shoulder"),
    ({"bounds": {"position": {"elbow": [1, 0]}}}, "bounds.position.elbow: lower bound"),
    ({"initial": {"joints": {"shoulder": "half"}}}, "initial.joints.shoulder: expected a number"),
    ({"initial": {"joints": {}, "base_pose": {"z": 1}}}, "initial.base_pose.z: unknown key"),
    ({"solverr": {}}, "solverr: unknown key"),
    ({"solver": {"switch_times": "yes"}}, "solver.switch_times: expected true or false"),
])
def test_malformed_files(changes, match):
    with pytest.raises(ProblemFileError, match=match):
        parse_problem(_raw(**changes))


def test_bad_formulation_and_not_toml(tmp_path):
    with pytest.raises(ChoiceError, match="reduced"):
        parse_problem(_raw(solver={"formulation": "tiny"}))
    bad = tmp_path / "bad.toml"
    bad.write_text("[model\nurdf=", encoding="utf-8")
    with pytest.raises(ProblemFileError, match="not valid TOML"):
        load_problem(bad)
    with pytest.raises(ProblemFileError, match="no such problem file"):
        load_problem(tmp_path / "missing.toml")


def test_torque_bound_falls_back_to_urdf_effort():
    p = parse_problem(_raw(bounds={}))
    assert p.effective_torque_bounds(JOINTS, {"shoulder": 3.0, "elbow": 2.0}) == {"shoulder": 3.0, "elbow": 2.0}
    with pytest.raises(ProblemFileError, match="bounds.torque.shoulder"):
        p.effective_torque_bounds(JOINTS, {"shoulder": 0.0, "elbow": 2.0})
