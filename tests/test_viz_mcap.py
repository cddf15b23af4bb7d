"""Tests of ffspace.viz.mcap: the motion written as MCAP, read back with the ``mcap`` reader."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffspace.model import load_servicer
from ffspace.trajectory import Trajectory
from ffspace.viz.mcap import ee_target_of, export_mcap
from ffspace.errors import TrajectoryError
from ffspace._ownership import OutputRefused
from conftest import mcap_matches_trajectory, mcap_matrix, paper_motion


def test_a_planar_motion_read_back(paper_urdf, tmp_path):
    servicer = load_servicer(paper_urdf)
    trajectory = paper_motion(servicer, n=41)
    written = export_mcap(servicer, trajectory, tmp_path / "paper.mcap")
    assert written.messages == {"/tf": 41, "/joint_states": 41, "/ee_pose": 41, "/ee_path": 1}
    assert written.links[0] == servicer.base_link
    mcap_matches_trajectory(written.path, servicer, trajectory)


def test_a_spatial_motion_with_a_target(erd_arm_urdfs, tmp_path):
    servicer = load_servicer(erd_arm_urdfs["ur5"], base="spatial")
    t = np.linspace(0.0, 2.0, 21)
    s = t / 2.0
    half = 0.5 * 0.4 * s  # a base turn of up to 0.4 rad about (1, 2, 2) / 3
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    q = np.column_stack([0.1 * s, -0.05 * s, 0.02 * s, *(np.sin(half)[None, :] * axis[:, None]), np.cos(half),
                         *[0.3 * (j + 1) * s - 0.2 for j in range(servicer.n_arm)]])
    trajectory = Trajectory.from_arrays(servicer, t, q, tau=np.outer(s, np.arange(1, servicer.n_arm + 1)))
    target = {"position": [0.4, 0.1, 0.3], "rpy": [0.1, -0.2, 0.3]}
    out = tmp_path / "ur5.mcap"
    export_mcap(servicer, trajectory, out, ee_target=ee_target_of({"ee_target": target}))
    by_topic = mcap_matches_trajectory(out, servicer, trajectory)
    (log_time, message), = by_topic["/target"]
    assert log_time == 0 and message["frame_id"] == "world"
    placement = mcap_matrix(message["pose"], "position", "orientation")
    assert np.abs(placement[:3, 3] - target["position"]).max() <= 1e-12
    assert np.abs(placement[:3, :3] - pin.rpy.rpyToMatrix(*target["rpy"])).max() <= 1e-12


def test_bad_targets_and_outputs(paper_urdf, tmp_path):
    assert ee_target_of({}) is None and ee_target_of({"ee_target": None}) is None
    position_only = ee_target_of({"ee_target": {"position": [1, 2, 3], "rpy": None}})
    assert np.array_equal(position_only[:3, :3], np.eye(3)) and position_only[:3, 3].tolist() == [1, 2, 3]
    for bad in ({"position": [1, 2]}, {"rpy": [0, 0, 0]}, {"position": [1, 2, float("nan")]}, [1, 2, 3]):
        with pytest.raises(TrajectoryError, match="res/solution.json: \"ee_target\""):
            ee_target_of({"ee_target": bad}, "res/solution.json")
    servicer = load_servicer(paper_urdf)
    trajectory = paper_motion(servicer, n=5)
    with pytest.raises(OutputRefused, match="is this run's input"):
        export_mcap(servicer, trajectory, paper_urdf)
    with pytest.raises(TrajectoryError, match="does not match the model"):
        export_mcap(servicer, Trajectory(t=trajectory.t, q=trajectory.q[:, :4], q_names=trajectory.q_names[:4]),
                    tmp_path / "x.mcap")
    assert not list(tmp_path.iterdir())
