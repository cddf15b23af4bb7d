"""Tests of ffspace.space._reach: the free-floating reach bound refuses only unreachable targets."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from ffspace.errors import ProblemFileError
from ffspace.model import load_servicer
from ffspace.model.mount import mount_arm
from ffspace.space import EETarget, load_context, load_problem, solve
from ffspace.space._reach import reach_radius_m
from conftest import REPO_DIR

PAPER = REPO_DIR / "problems" / "crain_ulrich.toml"


@pytest.fixture(scope="module")
def servicers(erd_arm_urdfs, paper_urdf, tmp_path_factory):
    folder = tmp_path_factory.mktemp("reach")
    out = {"paper": load_servicer(paper_urdf)}
    for arm in ("ur5", "panda"):  # the Panda's fingers are prismatic: their travel counts
        path = mount_arm(erd_arm_urdfs[arm], 30.0, (2.0, 2.0, 2.0), (0.1, 0.0, 0.3), base_kind="spatial",
                         out_path=folder / f"{arm}.urdf")
        out[arm] = load_servicer(path)
    return out


@pytest.mark.parametrize("name", ["paper", "ur5", "panda"])
def test_the_bound_holds_at_every_sampled_configuration(servicers, name):
    # The bound must never refuse a reachable target: |p_ee - c| over many random
    # configurations (joints inside their limits, any base pose) stays below it.
    servicer = servicers[name]
    model = servicer.model
    data = model.createData()
    lo = np.array([model.lowerPositionLimit[model.joints[model.getJointId(j)].idx_q]
                   for j in servicer.arm_joint_names])
    hi = np.array([model.upperPositionLimit[model.joints[model.getJointId(j)].idx_q]
                   for j in servicer.arm_joint_names])
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    radius = reach_radius_m(servicer, lo, hi)
    fid = model.getFrameId(servicer.ee_frame)
    rng = np.random.default_rng(0)
    largest = 0.0
    for _ in range(2000):
        q = pin.neutral(model)
        for j, a, b in zip(servicer.arm_joint_names, lo, hi):
            q[model.joints[model.getJointId(j)].idx_q] = rng.uniform(a, b)
        pin.framesForwardKinematics(model, data, q)
        com = pin.centerOfMass(model, data, q)
        largest = max(largest, float(np.linalg.norm(data.oMf[fid].translation - com)))
    assert largest <= radius
    # and it is a bound, not a wild overestimate: within a factor of 2 of what is sampled
    assert radius < 2.0 * largest


def test_an_unreachable_spatial_target_is_refused_before_any_solve(servicers, tmp_path):
    servicer = servicers["ur5"]
    joints = servicer.arm_joint_names
    raw = {"model": {"urdf": str(servicer.urdf_path)}, "time": {"tf": 4.0}, "objective": {"name": "effort"},
           "initial": {"joints": {j: 0.1 for j in joints}},
           "target": {"ee_position": [3.0, 0.0, 0.5]}}
    from ffspace.space.problem_file import parse_problem

    problem = parse_problem(raw, path=tmp_path / "far.toml")
    with pytest.raises(ProblemFileError, match=r"far\.toml: target\.ee_position: .* out of reach.*farther than"):
        solve(problem, load_context(problem, servicer))


def test_an_unreachable_planar_target_is_refused_and_a_reachable_one_is_not(servicers):
    base = load_problem(PAPER, objective="effort")
    context = load_context(base, servicers["paper"])
    far = replace(base, final={"joint_rates": base.final["joint_rates"]}, ee_target=EETarget.from_rpy([5.0, 0.0]))
    with pytest.raises(ProblemFileError, match=r"target\.ee_position: .*out of reach"):
        solve(far, context)
    # the end-effector position of the least-effort motion is reachable by construction
    effort = solve(base.with_solver(max_mesh_iterations=1), context)
    near = replace(far, ee_target=EETarget.from_rpy(effort.motion.ee_xy[-1]))
    context.formulation.transcribe(near.bind(servicers["paper"]))  # no error
