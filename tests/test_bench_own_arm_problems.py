"""The own-arm benchmark's problem files (benchmarks/problems/) fit their robots.

Fast checks only (no solve): the planar three-link URDF has the issue's masses and torque
limits; each spatial file names the joints and end-effector frame of the servicer that
``benchmarks/own_arm_servicers.py`` mounts; the end-effector target of each ``*_ee.toml`` is
the tool pose of the final joints of its ``*_joint.toml`` on a base that would not move
(both files describe the same manoeuvre).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ffspace.model import load_servicer
from ffspace.space.problem_file import load_problem

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "benchmarks" / "problems"
ARMS = ("ur5", "ur10", "panda", "xarm7")


@pytest.fixture(scope="module")
def servicers(tmp_path_factory, erd_robots_dir):
    # the arms come from example-robot-data (erd_robots_dir: a test dependency)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from own_arm_servicers import write_servicers

        out = tmp_path_factory.mktemp("own_arm")
        return dict(zip(ARMS, write_servicers(force=True, arms=ARMS, out_dir=out)))
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))


def test_planar_three_link_has_the_issue_masses_and_bounds():
    problem = load_problem(PROBLEMS / "planar_3link.toml")
    servicer = load_servicer(problem.urdf, ee_frame=problem.ee_frame, yourdfpy_check=False)
    masses = {servicer.model.names[i]: servicer.model.inertias[i].mass for i in range(1, servicer.model.njoints)}
    assert masses["base_float"] == pytest.approx(500.0)
    assert [masses[j] for j in ("shoulder", "elbow", "wrist")] == pytest.approx([15.0, 10.0, 5.0])
    assert problem.tf - problem.t0 == pytest.approx(5.0)
    assert problem.torque_bounds == pytest.approx({"shoulder": 5.0, "elbow": 4.0, "wrist": 2.0})


@pytest.mark.parametrize("arm", ARMS)
def test_spatial_files_fit_the_servicer_and_describe_one_manoeuvre(arm, servicers):
    urdf = servicers[arm]
    joint_problem = load_problem(PROBLEMS / f"{arm}_joint.toml", urdf=urdf)
    ee_problem = load_problem(PROBLEMS / f"{arm}_ee.toml", urdf=urdf)
    no_target, target = joint_problem.ee_target, ee_problem.ee_target
    servicer = load_servicer(urdf, ee_frame=joint_problem.ee_frame, yourdfpy_check=False)
    joint_problem.bind(servicer)
    ee_problem.bind(servicer)
    joints = list(servicer.arm_joint_names)
    assert no_target is None and target is not None
    assert sorted(joint_problem.initial["joints"]) == sorted(joints)
    assert sorted(joint_problem.final["joints"]) == sorted(joints)
    assert ee_problem.ee_frame == joint_problem.ee_frame
    assert ee_problem.initial["joints"] == joint_problem.initial["joints"]
    # the target is the tool pose of the joint-target case's final joints, base at identity
    model = servicer.model
    data = model.createData()
    q = np.concatenate([[0, 0, 0, 0, 0, 0, 1], [joint_problem.final["joints"][j] for j in joints]])
    pin.framesForwardKinematics(model, data, q)
    placement = data.oMf[servicer.ee_frame_id]
    assert np.allclose(placement.translation, target.position, atol=1e-4)
    assert np.abs(pin.log3(placement.rotation.T @ target.rotation)).max() < 2e-4
