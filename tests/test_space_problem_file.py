"""Tests of ffspace.space.problem_file: the TOML schema and its validation."""

from __future__ import annotations

import math
from pathlib import Path

import types

import numpy as np
import pytest

from ffspace.errors import ChoiceError, ProblemFileError
from ffspace.model import load_servicer
from ffspace.space.problem_file import load_problem, parse_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "problems" / "crain_ulrich.toml"
URDF = ROOT / "robots" / "crain_ulrich_2dof.urdf"
JOINTS = ("shoulder", "elbow")


@pytest.fixture(scope="module")
def servicer():
    return load_servicer(URDF)


def _stub_servicer(lower, upper, effort):
    """What bind reads of a servicer, with chosen URDF limits."""
    return types.SimpleNamespace(arm_joint_names=JOINTS, base_kind="planar",
                                 position_limits_arm=(np.array(lower), np.array(upper)),
                                 effort_limits_arm=np.array(effort))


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


def test_paper_file_has_the_paper_values(servicer):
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
    bound = p.bind(servicer)
    assert bound.joint_names == JOINTS
    np.testing.assert_allclose(bound.torque_max, [3.0, 3.0])
    np.testing.assert_allclose(bound.q_arm0, [0.53, 0.778])
    np.testing.assert_allclose(bound.base_twist0, 0.0)
    assert np.isnan(bound.base_posef).all()
    with pytest.raises(ValueError):  # frozen: later steps read the bounds, never edit them
        bound.torque_max[0] = 1.0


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


def test_unknown_joint_names_the_key_and_the_joints(servicer):
    raw = _raw(final={"joints": {"shoulder": 0.6, "wrist": 0.1}})
    p = parse_problem(raw, path=Path("x.toml"))
    with pytest.raises(ProblemFileError, match=r"x.toml: final.joints.wrist: .*shoulder, elbow"):
        p.bind(servicer)


def test_missing_final_joint(servicer):
    p = parse_problem(_raw(final={"joints": {"shoulder": 0.6}}))
    with pytest.raises(ProblemFileError, match="final.joints: no final position for joint.*elbow"):
        p.bind(servicer)


def test_spatial_base_keys_are_refused_for_a_planar_base_with_the_planar_keys(servicer):
    p = parse_problem(_raw(initial={"joints": {"shoulder": 0.5, "elbow": 0.7}, "base_pose": {"z": 1}}))
    with pytest.raises(ProblemFileError, match="initial.base_pose.z: unknown key; a planar base's base_pose has x, y, theta"):
        p.bind(servicer)
    target = parse_problem(_raw(target={"ee_position": [1.0, 0.0, 0.0]}))
    with pytest.raises(ProblemFileError, match="target: .*spatial base only"):
        target.bind(servicer)


def test_boundary_outside_position_bounds(servicer):
    raw = _raw(initial={"joints": {"shoulder": 2.0, "elbow": 0.0}},
               bounds={"torque": {"shoulder": 3, "elbow": 3}, "position": {"shoulder": ["-pi/2", "pi/2"]}})
    p = parse_problem(raw)
    with pytest.raises(ProblemFileError, match=r"initial.joints.shoulder: 2 rad is outside"):
        p.bind(servicer)
    # without a bound in the file the URDF limit is used (the paper's URDF: +-pi/2)
    p2 = parse_problem(_raw(initial={"joints": {"shoulder": 0.0, "elbow": -1.7}}))
    with pytest.raises(ProblemFileError, match="initial.joints.elbow"):
        p2.bind(servicer)


@pytest.mark.parametrize("changes, match", [
    ({"time": {"tf": 0.0}}, "time.tf: the final time"),
    ({"time": {}}, "time.tf: missing"),
    ({"model": {}}, "model.urdf: missing"),
    ({"model": {"urdf": "/nonexistent.urdf"}}, "model.urdf: no such file"),
    ({"bounds": {"torque": {"shoulder": -1}}}, "bounds.torque.shoulder"),
    ({"bounds": {"position": {"elbow": [1, 0]}}}, "bounds.position.elbow: lower bound"),
    ({"initial": {"joints": {"shoulder": "half"}}}, "initial.joints.shoulder: expected a number"),
    ({"initial": {"joints": {}, "base_pose": {"w": 1}}}, "initial.base_pose.w: unknown key"),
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
    bound = p.bind(_stub_servicer([-2, -2], [2, 2], [3.0, 2.0]))
    assert bound.torque_bounds() == {"shoulder": 3.0, "elbow": 2.0}
    with pytest.raises(ProblemFileError, match="bounds.torque.shoulder"):
        p.bind(_stub_servicer([-2, -2], [2, 2], [0.0, 2.0]))
