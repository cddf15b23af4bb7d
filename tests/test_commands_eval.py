"""Tests of ``ffspace eval`` (ffspace.commands.eval_state) as a user runs it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ffspace.cli import main
from conftest import PAPER_URDF

ROBOT = str(PAPER_URDF)


def _json(capsys, argv):
    status = main(argv)
    return status, json.loads(capsys.readouterr().out)


def test_eval_matches_numeric_pinocchio(capsys):
    q = [0.3, -0.2, 0.4, 0.53, 0.778]
    v = [0.01, 0.02, -0.03, 0.1, -0.2]
    tau = [1.0, -0.5]
    status, data = _json(capsys, ["eval", ROBOT, "--q", *map(str, q), "--v", *map(str, v),
                                  "--tau", *map(str, tau), "--json"])
    assert status == 0
    assert data["coordinates"] == ["base_x", "base_y", "base_theta", "shoulder", "elbow"]
    mass = np.array(data["M"])
    assert mass.shape == (5, 5)
    np.testing.assert_allclose(mass, mass.T, atol=1e-12)
    ddq = np.array(data["ddq"])
    # Free floating: the base is pushed only by the arm, so total momentum
    # rate is zero: M ddq + C v = [0, 0, 0, tau].
    residual = mass @ ddq + np.array(data["C"]) @ np.array(v) - np.array([0, 0, 0, *tau])
    np.testing.assert_allclose(residual, 0.0, atol=1e-9)
    # Linear reaction force on the base = base mass x base CM acceleration.
    force = np.array(data["reaction"]["base_com"]["force"])
    theta = q[2]
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    np.testing.assert_allclose(rot @ force[:2], 1100.0 * ddq[:2], rtol=1e-9, atol=1e-9)
    # The moment about the base CM turns the base: I0 * theta_ddot.
    assert data["reaction"]["base_com"]["moment"][2] == pytest.approx(183.0 * ddq[2], rel=1e-9)


def test_eval_wrong_length_names_the_coordinates(capsys):
    assert main(["eval", ROBOT, "--q", "0", "0", "0"]) == 2
    err = capsys.readouterr().err
    assert "--q needs 5 values" in err and "base_theta" in err


def test_eval_spatial_base(capsys, tmp_path):
    text = Path(ROBOT).read_text().replace('type="planar"', 'type="floating"')
    path = tmp_path / "spatial.urdf"
    path.write_text(text)
    q = [0, 0, 0, 0, 0, 0, 1, 0.2, -0.4]
    status, data = _json(capsys, ["eval", str(path), "--q", *map(str, q), "--tau", "1", "0", "--json"])
    assert status == 0
    model = pin.buildModelFromUrdf(str(path))
    model.gravity.linear[:] = 0
    data_pin = model.createData()
    expected = pin.aba(model, data_pin, np.array(q, float), np.zeros(8), np.r_[np.zeros(6), 1, 0])
    np.testing.assert_allclose(data["ddq"], expected, atol=1e-9)


_CONTINUOUS_ARM = """<robot name="c">
<link name="root"><inertial><mass value="3"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
<link name="l1"><inertial><origin xyz="0.3 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
<joint name="wheel" type="continuous"><parent link="root"/><child link="l1"/><axis xyz="0 0 1"/></joint>
</robot>"""


def test_negative_numbers_in_exponent_form_are_values(capsys):
    status, data = _json(capsys, ["eval", ROBOT, "--q", "0", "0", "-1e-05", "-.5", "-2E+0",
                                  "--v", "0", "-1e-05", "0", "0", "0", "--json"])
    assert status == 0
    assert len(data["M"]) == 5


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "1e300", "-1e300"])
@pytest.mark.parametrize("option", ["--q", "--v", "--tau"])
def test_non_finite_values_refused(capsys, bad, option):
    values = {"--q": ["0"] * 5, "--v": ["0"] * 5, "--tau": ["0"] * 2}
    values[option][1] = bad
    argv = ["eval", ROBOT]
    for name, vals in values.items():
        argv += [name, *vals]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and option in captured.err and ROBOT in captured.err


def test_continuous_joint_pair_must_have_unit_norm(write_urdf, capsys):
    urdf = str(write_urdf(_CONTINUOUS_ARM))
    base = ["0", "0", "0", "0", "0", "0", "1"]
    assert main(["eval", urdf, "--base", "spatial", "--q", *base, "0.6", "0.8", "--json"]) == 0
    capsys.readouterr()
    assert main(["eval", urdf, "--base", "spatial", "--q", *base, "2", "0"]) == 2
    err = capsys.readouterr().err
    assert "continuous joint 'wheel' (cos, sin) has norm 2" in err


def test_reaction_names_the_shoulder_joint_and_the_base_body(capsys):
    status, data = _json(capsys, ["eval", ROBOT, "--q", "0", "0", "0", "0.1", "0.2", "--json"])
    assert status == 0
    reaction = data["reaction"]
    assert reaction["shoulder_joint"] == "shoulder" and reaction["joints_on_base"] == ["shoulder"]
    assert "whole rigid base body" in reaction["frame"] and "shoulder" in reaction["frame"]


def test_eval_prints_the_end_effector_pose_as_target_keys(capsys, tmp_path):
    from ffspace.dynamics.coordinates import minimal_to_pinocchio_configuration
    from ffspace.space import EETarget

    # spatial: against numeric Pinocchio's frame placement; the rpy gives back its rotation
    text = Path(ROBOT).read_text().replace('type="planar"', 'type="floating"')
    path = tmp_path / "spatial.urdf"
    path.write_text(text)
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    quat = np.r_[np.sin(0.2) * axis, np.cos(0.2)]
    q = [0.1, -0.3, 0.2, *quat, 0.7, -1.1]
    status, data = _json(capsys, ["eval", str(path), "--q", *map(str, q), "--json"])
    model = pin.buildModelFromUrdf(str(path))
    data_pin = model.createData()
    pin.framesForwardKinematics(model, data_pin, np.array(q))
    placement = data_pin.oMf[model.getFrameId(data["end_effector"]["frame"])]
    np.testing.assert_allclose(data["end_effector"]["ee_position"], placement.translation, atol=1e-12)
    target = EETarget.from_rpy(data["end_effector"]["ee_position"], data["end_effector"]["ee_rpy"])
    np.testing.assert_allclose(target.rotation, placement.rotation, atol=1e-12)
    # planar: minimal coordinates (base CM x, y, attitude, joints) through the coordinate map
    q_min = [0.3, -0.2, 0.4, 0.53, 0.778]
    status, data = _json(capsys, ["eval", ROBOT, "--q", *map(str, q_min), "--json"])
    model = pin.buildModelFromUrdf(ROBOT)
    data_pin = model.createData()
    pin.framesForwardKinematics(model, data_pin, minimal_to_pinocchio_configuration(model, np.array(q_min))[0])
    placement = data_pin.oMf[model.getFrameId(data["end_effector"]["frame"])]
    np.testing.assert_allclose(data["end_effector"]["ee_position"], placement.translation[:2], atol=1e-12)
    assert "ee_rpy" not in data["end_effector"]
    main(["eval", ROBOT, "--q", *map(str, q_min)])
    assert "[target]): ee_position = [" in capsys.readouterr().out


def test_eval_prints_the_pose_of_the_frame_asked_for(capsys):
    # the problem file's [model] ee_frame may not be the default one: eval reads the same frame
    q_min = [0.3, -0.2, 0.4, 0.53, 0.778]
    status, default = _json(capsys, ["eval", ROBOT, "--q", *map(str, q_min), "--json"])
    status, other = _json(capsys, ["eval", ROBOT, "--q", *map(str, q_min), "--ee-frame", "link1", "--json"])
    assert status == 0 and other["end_effector"]["frame"] == "link1" != default["end_effector"]["frame"]
    assert not np.allclose(other["end_effector"]["ee_position"], default["end_effector"]["ee_position"])
    assert main(["eval", ROBOT, "--q", *map(str, q_min), "--ee-frame", "no_such_link"]) == 2
    assert "no_such_link" in capsys.readouterr().err
