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
