"""The first-guess inverse kinematics (ffspace.space._ik)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffspace.model import load_servicer
from ffspace.space._ik import _damped_newton, ik_joint_guess


@pytest.fixture(scope="module")
def paper(paper_urdf):
    return load_servicer(paper_urdf)


def _ee_xy(servicer, q):
    data = servicer.model.createData()
    pin.framesForwardKinematics(servicer.model, data, q)
    return data.oMf[servicer.ee_frame_id].translation[:2].copy()


def test_a_target_the_initial_joints_do_not_lead_to_is_reached_from_other_starts(paper):
    # (trial 4: TIAGo Pro's pose target, 5 cm and 3 deg off from its start, reachable to 1e-12;
    # here the paper's arm, |q_i| <= pi/2, the target on the elbow's other side)
    lo, hi = np.full(2, -np.pi / 2), np.full(2, np.pi / 2)
    idx = np.array([paper.model.joints[j].idx_q for j in paper.arm_joint_ids])
    q_target, q_start = paper.q_neutral().copy(), paper.q_neutral().copy()
    q_target[idx], q_start[idx] = [0.95819494, 0.96742452], [0.04814667, -0.67292481]
    target = _ee_xy(paper, q_target)
    _, err = _damped_newton(paper, paper.model.createData(), q_start.copy(), target, idx, lo, hi, None, 300)
    assert err > 0.5  # the Newton steps from the start stall at the elbow's limit
    q = q_start.copy()
    q[idx] = ik_joint_guess(paper, q_start, target, lo, hi)
    assert np.linalg.norm(_ee_xy(paper, q) - target) < 1e-9
    assert np.all(q[idx] >= lo) and np.all(q[idx] <= hi)


def test_a_reachable_target_from_the_start_keeps_the_nearest_solution(paper):
    lo, hi = np.full(2, -np.pi / 2), np.full(2, np.pi / 2)
    idx = np.array([paper.model.joints[j].idx_q for j in paper.arm_joint_ids])
    q_start = paper.q_neutral().copy()
    q_start[idx] = [0.5, 0.7]
    q_target = q_start.copy()
    q_target[idx] = [0.55, 0.6]
    target = _ee_xy(paper, q_target)
    joints = ik_joint_guess(paper, q_start, target, lo, hi)
    assert joints == pytest.approx([0.55, 0.6], abs=1e-6)  # the same branch, not the mirror one


def test_an_unreachable_target_gives_the_closest_configuration(paper):
    lo, hi = np.full(2, -np.pi / 2), np.full(2, np.pi / 2)
    idx = np.array([paper.model.joints[j].idx_q for j in paper.arm_joint_ids])
    q_start = paper.q_neutral().copy()
    far = _ee_xy(paper, q_start) * 0 + np.array([50.0, 0.0])
    q = q_start.copy()
    q[idx] = ik_joint_guess(paper, q_start, far, lo, hi)
    reach = np.linalg.norm(_ee_xy(paper, q) - far)
    for _ in range(20):  # no joint configuration inside the limits comes closer
        q_try = q_start.copy()
        q_try[idx] = np.random.default_rng(_).uniform(lo, hi)
        assert np.linalg.norm(_ee_xy(paper, q_try) - far) >= reach - 1e-6


def test_an_arm_of_continuous_joints_only_keeps_its_start(write_urdf, paper_urdf):
    # review: no joint the steps could move raised "zero-size array" (a planar arm of continuous joints)
    text = paper_urdf.read_text().replace('type="revolute"', 'type="continuous"')
    servicer = load_servicer(write_urdf(text))
    assert all(servicer.model.joints[j].nq == 2 for j in servicer.arm_joint_ids)
    q_start = servicer.q_neutral()
    joints = ik_joint_guess(servicer, q_start, np.array([1.0, 0.5]), np.full(2, -np.inf), np.full(2, np.inf))
    assert joints == pytest.approx([0.0, 0.0])
