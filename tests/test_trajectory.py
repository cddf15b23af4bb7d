"""Tests of the trajectory.csv contract (ffspace.trajectory)."""

from __future__ import annotations

import os
import stat

import numpy as np
import pinocchio as pin
import pytest

from ffspace.errors import TrajectoryError
from ffspace.model import load_servicer
from ffspace.trajectory import Trajectory, trajectory_columns


@pytest.fixture(scope="module")
def paper(paper_urdf):
    return load_servicer(paper_urdf)


@pytest.fixture(scope="module")
def ur5(erd_arm_urdfs):
    return load_servicer(erd_arm_urdfs["ur5"], base="spatial")


def _smooth(n=201, tf=4.0):
    t = np.linspace(0.0, tf, n)
    s = t / tf
    return t, 3 * s**2 - 2 * s**3


def _paper_trajectory(paper, n=201):
    t, s = _smooth(n)
    q = np.column_stack([0.01 * s, -0.02 * s, -0.05 * s, 1.2 * s - 0.6, 0.5 - 1.0 * s])
    v = np.gradient(q, t, axis=0)
    tau = np.column_stack([np.sin(t), np.cos(t)])
    return Trajectory.from_arrays(paper, t, q, v, tau, extra={"tau_r": 0.1 * t, "tau_r_com": -t})


def _write(tmp_path, text, name="trajectory.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_columns_planar_are_the_paper_minimal_coordinates(paper):
    cols = trajectory_columns(paper)
    assert cols.q == ("base_x", "base_y", "base_theta", "shoulder", "elbow")
    assert cols.v == cols.q
    assert cols.tau == ("shoulder", "elbow")
    assert cols.header()[:4] == ["t", "q:base_x", "q:base_y", "q:base_theta"]
    assert cols.header()[-2:] == ["tau:shoulder", "tau:elbow"]


def test_columns_spatial_are_pinocchio_coordinates(ur5):
    cols = trajectory_columns(ur5)
    assert cols.q == tuple(ur5.q_names) and len(cols.q) == ur5.model.nq
    assert cols.v == tuple(ur5.v_names) and len(cols.v) == ur5.model.nv
    assert cols.tau == tuple(ur5.arm_joint_names)


def test_write_read_round_trip_is_exact(tmp_path, paper):
    traj = _paper_trajectory(paper)
    path = traj.write_csv(tmp_path / "trajectory.csv")
    back = Trajectory.read_csv(path)
    assert back.column_names == traj.column_names
    assert back.column_names[-2:] == ["tau_r", "tau_r_com"]
    for name in traj.column_names:
        np.testing.assert_array_equal(back.column(name), traj.column(name))
    back.check_matches(paper)
    # Nothing but the target is left in the folder, readable like any file.
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.csv"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_write_replaces_an_existing_file(tmp_path, paper):
    path = tmp_path / "trajectory.csv"
    path.write_text("old contents\n")
    _paper_trajectory(paper, n=5).write_csv(path)
    assert Trajectory.read_csv(path).n_samples == 5


def test_write_into_missing_folder_is_a_trajectory_error(tmp_path, paper):
    with pytest.raises(TrajectoryError, match="cannot write"):
        _paper_trajectory(paper, n=3).write_csv(tmp_path / "nope" / "trajectory.csv")


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("", "empty file"),
        ("q:base_x,t\n1,0\n", "first column must be 't'"),
        ("time,q:a\n0,1\n", "no 't' column"),
        ("t,v:a\n0,1\n", "no 'q:<coordinate>' columns"),
        ("t,q:a\n", "no data rows"),
        ("t,q:a,q:a\n0,1,2\n", "'q:a' appears twice"),
        ("t,q:\n0,1\n", "has no coordinate name"),
        ("t,q:a,q:b\n0,1,2\n0.1,1\n", "line 3 has 2 fields, the header has 3"),
        ("t,q:a,q:b\n0,1,2\n0.1,1,abc\n", "line 3, column 'q:b': 'abc' is not a number"),
        ("t,q:a\n0,1\n0.1,nan\n", "line 3, column 'q:a': 'nan' is not a finite number"),
        ("t,q:a\n0,1\n0.2,1\n0.2,1\n", r"strictly increasing, but t\[2\] = 0.2 follows t\[1\] = 0.2"),
        ("t,q:a\n0,1\n-1,1\n", "strictly increasing"),
    ],
)
def test_read_errors_name_the_problem(tmp_path, text, pattern):
    path = _write(tmp_path, text)
    with pytest.raises(TrajectoryError, match=pattern) as info:
        Trajectory.read_csv(path)
    assert str(path) in str(info.value)


def test_read_missing_file(tmp_path):
    with pytest.raises(TrajectoryError, match="no such trajectory file"):
        Trajectory.read_csv(tmp_path / "absent.csv")


def test_read_tolerates_blank_lines_and_spaces_in_header(tmp_path):
    path = _write(tmp_path, "t, q:a ,tau_r\n0,1,2\n\n1,3,4\n\n")
    traj = Trajectory.read_csv(path)
    assert traj.q_names == ("a",) and list(traj.extra) == ["tau_r"]
    np.testing.assert_array_equal(traj.q[:, 0], [1.0, 3.0])


def test_check_matches_names_missing_and_unknown_columns(tmp_path, paper):
    header = "t,q:base_x,q:base_y,q:base_theta,q:shoulder,tau:shoulder,tau:wrist"
    path = _write(tmp_path, header + "\n0,0,0,0,0,0,0\n")
    traj = Trajectory.read_csv(path)
    with pytest.raises(TrajectoryError) as info:
        traj.check_matches(paper)
    message = str(info.value)
    assert "missing column(s) q:elbow" in message
    assert "tau:wrist name no coordinate of the model" in message
    assert "v:base_x" in message  # no v columns at all
    assert "crain_ulrich_2dof.urdf" in message
    with pytest.raises(TrajectoryError, match="q:elbow"):
        traj.check_matches(paper, parts=("q",))


def test_check_matches_wrong_order(tmp_path, paper):
    header = "t,q:base_x,q:base_y,q:base_theta,q:elbow,q:shoulder"
    traj = Trajectory.read_csv(_write(tmp_path, header + "\n0,0,0,0,0,0\n"))
    with pytest.raises(TrajectoryError, match="wrong order"):
        traj.check_matches(paper, parts=("q",))


def test_to_pinocchio_planar_places_base_cm_and_attitude(paper):
    traj = _paper_trajectory(paper, n=11)
    q_pin = traj.to_pinocchio(paper)
    assert q_pin.shape == (11, paper.model.nq)
    model, data = paper.model, paper.model.createData()
    for q_min, q in zip(traj.q, q_pin):
        pin.forwardKinematics(model, data, q)
        base = data.oMi[1]
        np.testing.assert_allclose(base.act(model.inertias[1].lever)[:2], q_min[:2], atol=1e-12)
        theta = np.arctan2(base.rotation[1, 0], base.rotation[0, 0])
        assert theta == pytest.approx(q_min[2], abs=1e-12)
        # Joint angles: the rotation of link 1 relative to the base.
        rel = data.oMi[1].inverse() * data.oMi[2]
        assert np.arctan2(rel.rotation[1, 0], rel.rotation[0, 0]) == pytest.approx(q_min[3], abs=1e-12)
        assert q[5] == q_min[4]


def test_to_pinocchio_planar_with_offset_base_cm(write_urdf, paper_urdf):
    # Move the base CM off the planar joint origin: the CSV's base_x, base_y
    # are the CM, so the joint origin must move the other way.
    text = paper_urdf.read_text()
    marker = '<mass value="1100.0"/>'
    head, tail = text.split(marker)
    head = head[: head.rindex('<origin xyz="0 0 0"')] + '<origin xyz="0.2 -0.1 0" rpy="0 0 0"/>\n      '
    servicer = load_servicer(write_urdf(head + marker + tail))
    t = np.array([0.0, 1.0])
    q = np.array([[1.0, 2.0, 0.0, 0.0, 0.0], [1.0, 2.0, np.pi / 2, 0.3, -0.2]])
    q_pin = Trajectory.from_arrays(servicer, t, q).to_pinocchio(servicer)
    np.testing.assert_allclose(q_pin[0, :4], [0.8, 2.1, 1.0, 0.0], atol=1e-12)
    # Rotated by 90 deg the offset (0.2, -0.1) becomes (0.1, 0.2).
    np.testing.assert_allclose(q_pin[1, :4], [0.9, 1.8, 0.0, 1.0], atol=1e-12)


def test_to_pinocchio_spatial_is_pinocchio_configuration(ur5):
    t, s = _smooth(7)
    q = np.tile(pin.neutral(ur5.model), (7, 1))
    q[:, 7] = 1.5 * s
    q[:, 3:7] = [0.0, 0.0, 0.0, 2.0]  # not normalised
    q_pin = Trajectory.from_arrays(ur5, t, q).to_pinocchio(ur5)
    np.testing.assert_array_equal(q_pin[:, 7:], q[:, 7:])
    np.testing.assert_allclose(q_pin[:, 3:7], [[0.0, 0.0, 0.0, 1.0]] * 7)


def test_to_pinocchio_rejects_mismatching_trajectory(paper, ur5):
    traj = _paper_trajectory(paper, n=3)
    with pytest.raises(TrajectoryError, match="another servicer .*the model's are shoulder_pan_joint"):
        traj.to_pinocchio(ur5)


def test_constructor_checks_shapes_and_times(paper):
    t = np.array([0.0, 1.0, 2.0])
    with pytest.raises(TrajectoryError, match="expected \\(3, 5\\)"):
        Trajectory.from_arrays(paper, t, np.zeros((3, 4)))
    with pytest.raises(TrajectoryError, match="strictly increasing"):
        Trajectory.from_arrays(paper, [0.0, 2.0, 1.0], np.zeros((3, 5)))
    with pytest.raises(TrajectoryError, match="non-finite"):
        Trajectory.from_arrays(paper, t, np.full((3, 5), np.inf))
    traj = Trajectory.from_arrays(paper, t, np.zeros((3, 5)))
    assert traj.duration == 2.0 and traj.v.shape == (3, 5) and traj.tau.shape == (3, 2)
    with pytest.raises(TrajectoryError, match="no column 'q:wrist'"):
        traj.column("q:wrist")


def test_a_trajectory_of_another_arm_is_named_as_such(tmp_path, paper):
    # --guess from another servicer's results: its joints against the model's, not every column
    header = "t,q:base_x,q:base_y,q:base_theta,q:j1,q:j2,q:j3,tau:j1,tau:j2,tau:j3"
    traj = Trajectory.read_csv(_write(tmp_path, header + "\n0" + ",0" * 9 + "\n"))
    with pytest.raises(TrajectoryError, match=r"does not match the model of .*crain_ulrich_2dof.urdf: it is from "
                                              r"another servicer \(its joints are j1, j2, j3; the model's are "
                                              r"shoulder, elbow\)$"):
        traj.check_matches(paper)
