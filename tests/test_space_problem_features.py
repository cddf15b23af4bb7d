"""Problem features across formulations: free final time, constraints, targets, keep-out, warm start.

Each is checked against something independent of the transcription: a known analytic answer
(minimum time of a rest-to-rest single-joint move), the re-simulated motion (attitude
constraints, end-effector targets, keep-out distances), or the unconstrained optimum.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from ffspace.errors import ProblemFileError
from ffspace.model import load_servicer
from ffspace.ocp import Mesh
from ffspace.space import load_context, load_problem, solve
from ffspace.space.problem import ConstraintOptions, EETarget, KeepOutSphere
from ffspace.space.problem_file import parse_problem
from ffspace.trajectory import Trajectory
from conftest import REPO_DIR

PAPER = REPO_DIR / "problems" / "crain_ulrich.toml"
QUICK = dict(intervals=6, degree=8, max_mesh_iterations=6, tolerance=1e-5, verify_tolerance=1e-4)

# A single revolute joint on a base a million times heavier: the base barely moves, so the joint is a
# double integrator with inertia J = I_c + m a^2 about its axis.
LINK_MASS_KG, LINK_CM_M, LINK_IZZ = 10.0, 0.5, 0.2
J_EFFECTIVE = LINK_IZZ + LINK_MASS_KG * LINK_CM_M**2
ONE_JOINT_URDF = f"""<?xml version="1.0"?>
<robot name="one_joint">
  <link name="world"/>
  <link name="base"><inertial><mass value="1e6"/><inertia ixx="1e6" ixy="0" ixz="0" iyy="1e6" iyz="0" izz="1e6"/>
  </inertial></link>
  <joint name="base_planar" type="planar"><parent link="world"/><child link="base"/><axis xyz="0 0 1"/></joint>
  <link name="arm"><inertial><origin xyz="{LINK_CM_M} 0 0"/><mass value="{LINK_MASS_KG}"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="{LINK_IZZ}" iyz="0" izz="{LINK_IZZ}"/></inertial></link>
  <joint name="hinge" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="2" velocity="10"/></joint>
  <link name="tip"/>
  <joint name="tip_fixed" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="1 0 0"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def paper_context():
    return load_context(load_problem(PAPER))


def test_minimum_time_matches_the_bang_bang_answer(tmp_path):
    urdf = tmp_path / "one_joint.urdf"
    urdf.write_text(ONE_JOINT_URDF)
    dq_rad, tau_max = 1.0, 2.0
    problem = parse_problem({
        "model": {"urdf": str(urdf), "ee_frame": "tip"}, "time": {"tf": [0.5, 5.0]},
        "objective": {"name": "time"},
        "initial": {"joints": {"hinge": 0.0}, "joint_rates": {"hinge": 0.0}},
        "final": {"joints": {"hinge": dq_rad}, "joint_rates": {"hinge": 0.0}},
        "bounds": {"torque": {"hinge": tau_max}},
        "solver": {"intervals": 4, "degree": 8, "max_mesh_iterations": 6, "tolerance": 1e-7}})
    result = solve(problem)
    expected_s = 2.0 * math.sqrt(J_EFFECTIVE * dq_rad / tau_max)  # accelerate half way, brake half way
    assert result.optimal, result.record()["reason"]
    assert result.solution.tf == pytest.approx(expected_s, rel=1e-4)
    assert result.record()["tf"] == pytest.approx(result.solution.tf)
    assert result.record()["tf_bounds"] == [0.5, 5.0]
    # the samples span the optimal horizon, and the motion ends at rest at the target
    assert result.motion.t[-1] == pytest.approx(result.solution.tf)
    assert result.motion.q[-1, 3] == pytest.approx(dq_rad, abs=1e-6)


def test_attitude_final_bound_holds_in_the_resimulated_motion(paper_context):
    free = solve(load_problem(PAPER, objective="effort").with_solver(**QUICK), context=paper_context)
    limit_rad = 0.97 * abs(free.motion.attitude_final_rad)  # the least reachable in 4 s is 0.93x (README)
    problem = replace(load_problem(PAPER, objective="effort").with_solver(**QUICK),
                      constraints=ConstraintOptions(attitude_final_max=limit_rad))
    bounded = solve(problem, context=paper_context)
    assert bounded.optimal, bounded.record()["reason"]
    assert abs(bounded.motion.attitude_final_rad) <= limit_rad * (1 + 1e-4)
    assert abs(bounded.motion.attitude_final_rad) == pytest.approx(limit_rad, rel=1e-3)  # active
    assert bounded.motion.metrics()["integral_effort"] > free.motion.metrics()["integral_effort"]


def test_attitude_path_bound_holds_along_the_motion(paper_context):
    free = solve(load_problem(PAPER, objective="effort").with_solver(**QUICK), context=paper_context)
    limit_rad = 0.97 * free.motion.attitude_max_abs_rad
    problem = replace(load_problem(PAPER, objective="effort").with_solver(**QUICK),
                      constraints=ConstraintOptions(attitude_max=limit_rad))
    bounded = solve(problem, context=paper_context)
    assert bounded.optimal, bounded.record()["reason"]
    # the 2001 samples of the interpolated motion, not only the collocation points
    assert bounded.motion.attitude_max_abs_rad <= limit_rad * (1 + 1e-3)


def test_planar_end_effector_target_is_reached(paper_context):
    effort = solve(load_problem(PAPER, objective="effort").with_solver(**QUICK), context=paper_context)
    target_xy = effort.motion.ee_xy[-1] + np.array([0.03, -0.02])
    base = load_problem(PAPER, objective="effort").with_solver(**QUICK)
    problem = replace(base, final={"joint_rates": base.final["joint_rates"]},
                      ee_target=EETarget.from_rpy(target_xy))
    for formulation in ("reduced", "full"):
        result = solve(problem.with_solver(formulation=formulation), context=paper_context)
        assert result.optimal, result.record()["reason"]
        np.testing.assert_allclose(result.motion.ee_xy[-1], target_xy, atol=1e-6)
        # solution.json says how far it ended from the target (trial 4: only spatial bases did)
        error = result.record()["checks"]["final_ee_error_m"]
        assert error == pytest.approx(np.linalg.norm(result.motion.ee_xy[-1] - target_xy)) and error < 1e-6


def test_keep_out_sphere_is_avoided(paper_context):
    # 3 N m leaves the paper's move no room to go round anything: give the arm 10 N m here
    roomy = replace(load_problem(PAPER, objective="effort").with_solver(**QUICK),
                    torque_bounds={"shoulder": 10.0, "elbow": 10.0})
    free = solve(roomy, context=paper_context)
    servicer = paper_context.servicer
    # a ball on the free motion's end-effector path, half way, in the base link frame
    coords = paper_context.formulation.coords
    k = len(free.motion.t) // 2
    q_mid = free.motion.q[k].copy()
    q_mid[:3] = 0.0  # base CM at the origin, zero attitude
    com = np.array(servicer.model.inertias[1].lever, dtype=float)
    center = np.array(coords.frame_position(servicer.ee_frame)(q_mid)).ravel() + np.array([com[0], com[1], 0.0])
    center = center + np.array([0.02, 0.02, 0.0])  # off the path: the guess passes on one side
    sphere = KeepOutSphere(center=tuple(center), radius=0.04)
    problem = replace(roomy, constraints=ConstraintOptions(keep_out=(sphere,)))
    avoided = solve(problem, context=paper_context)
    assert avoided.optimal, avoided.record()["reason"]
    q_rel = avoided.motion.q.copy()
    q_rel[:, :3] = 0.0
    ee_base = np.array(coords.frame_position(servicer.ee_frame).map(len(q_rel))(q_rel.T)).T + [com[0], com[1], 0.0]
    distance = np.linalg.norm(ee_base - center, axis=1)
    assert distance.min() >= 0.04 * (1 - 1e-2)
    assert np.linalg.norm(ee_base_free(free, coords, servicer, com) - center, axis=1).min() < 0.04  # it had to
    # solution.json says how close the hand came: the independent distance above, and the ball bit
    (reported,) = avoided.record()["keep_out"]
    assert reported["min_clearance_m"] == pytest.approx(distance.min() - 0.04, abs=1e-5)
    assert reported["active"] and reported["radius"] == 0.04


def ee_base_free(result, coords, servicer, com):
    q_rel = result.motion.q.copy()
    q_rel[:, :3] = 0.0
    return np.array(coords.frame_position(servicer.ee_frame).map(len(q_rel))(q_rel.T)).T + [com[0], com[1], 0.0]


def test_warm_start_from_a_results_directory(paper_context, tmp_path):
    from ffspace.results import write_results_dir

    first = solve(load_problem(PAPER, objective="effort").with_solver(**QUICK), context=paper_context)
    write_results_dir(tmp_path / "effort", first, figures=False)
    trajectory = Trajectory.read_csv(tmp_path / "effort" / "trajectory.csv")
    again = solve(load_problem(PAPER, objective="effort").with_solver(**QUICK), context=paper_context,
                  guess=trajectory)
    assert again.optimal
    assert again.solution.objective == pytest.approx(first.solution.objective, rel=1e-6)
    # started at the answer, IPOPT needs far fewer iterations on the first mesh
    assert again.solution.mesh_history[0].nlp_iterations < first.solution.mesh_history[0].nlp_iterations


def test_tight_rate_bound_guess_is_clipped_not_refused(paper_context):
    problem = replace(load_problem(PAPER, objective="effort").with_solver(**{**QUICK, "max_mesh_iterations": 1}),
                      rate_bounds={"shoulder": 1e-3, "elbow": 1e-3})
    result = solve(problem, context=paper_context)  # no ProblemDefinitionError about the guess
    assert not result.optimal  # 1e-3 rad/s cannot cover the move in 4 s
    assert result.record()["reason"]


def test_planar_target_needs_two_coordinates(paper_urdf):
    servicer = load_servicer(paper_urdf)
    problem = replace(load_problem(PAPER), ee_target=EETarget.from_rpy([1.0, 0.0, 0.0]))
    with pytest.raises(Exception, match=r"ee_position = \[x, y\]"):
        problem.bind(servicer)


def test_the_program_prints_a_free_final_time_and_warns_on_its_bound(tmp_path, capsys):
    # a minimum time that ends on the box's lower end is the user's own bound, not the motors'
    from ffspace.cli import main

    (tmp_path / "one_joint.urdf").write_text(ONE_JOINT_URDF)
    text = """[model]
urdf = "one_joint.urdf"
ee_frame = "tip"
[time]
tf = [%s, 5.0]
[objective]
name = "time"
[initial]
joints = { hinge = 0.0 }
joint_rates = { hinge = 0.0 }
[final]
joints = { hinge = 1.0 }
joint_rates = { hinge = 0.0 }
[bounds]
torque = { hinge = 2.0 }
"""
    expected_s = 2.0 * math.sqrt(J_EFFECTIVE * 1.0 / 2.0)
    for lower, on_bound in ((0.5, False), (1.2 * expected_s, True)):
        path = tmp_path / "min_time.toml"
        path.write_text(text % lower)
        assert main(["solve", str(path), "--out", str(tmp_path / "out"), "--no-plots"]) == 0
        out, err = capsys.readouterr()
        found = re.search(r"tf = ([0-9.]+) s \(free in \[([0-9.]+), 5\]\)", out)
        assert found and float(found.group(2)) == pytest.approx(lower, rel=1e-5)
        assert float(found.group(1)) == pytest.approx(lower if on_bound else expected_s, rel=1e-4)
        assert ("final time ended on its lower bound" in err) is on_bound


def test_the_time_term_with_a_fixed_final_time_is_refused(tmp_path):
    # a fixed horizon makes "time" a constant: the user meant tf = [lower, upper]
    from ffspace.errors import ProblemFileError

    urdf = tmp_path / "one_joint.urdf"
    urdf.write_text(ONE_JOINT_URDF)
    problem = parse_problem({
        "model": {"urdf": str(urdf), "ee_frame": "tip"}, "time": {"tf": 4.0},
        "objective": {"name": "time + 0.1*effort"},
        "initial": {"joints": {"hinge": 0.0}, "joint_rates": {"hinge": 0.0}},
        "final": {"joints": {"hinge": 1.0}, "joint_rates": {"hinge": 0.0}}}, path=tmp_path / "p.toml")
    with pytest.raises(ProblemFileError, match=r"objective.name: the term 'time' .* needs a free final time"):
        solve(problem)


def test_an_attitude_bound_row_has_a_slope_of_order_one_whatever_the_bound():
    # tolerances are absolute on the rows: a 0.0005 rad bound as a row in rad^2 (2.5e-7, slope
    # 1e-3) let IPOPT end 2 % above it; divided by the bound the slope at the bound is 2
    import casadi as ca

    from ffspace.space.formulations.base import constraint_rows

    theta = ca.SX.sym("theta")
    for limit_rad in (5e-4, 0.1):
        path, end = constraint_rows(ConstraintOptions(attitude_final_max=limit_rad, attitude_max=2 * limit_rad),
                                    lambda angle: angle**2, theta**2, theta**2, ca.SX.zeros(3))
        for rows, bound_rad in ((end, limit_rad), (path, 2 * limit_rad)):
            (expr, lower, upper), = rows
            row = ca.Function("row", [theta], [expr, ca.jacobian(expr, theta)])
            value, slope = (float(v) for v in row(bound_rad))
            assert lower == -np.inf and value == pytest.approx(upper, rel=1e-12)  # active at the bound
            assert float(slope) == pytest.approx(2.0, rel=1e-12)


@pytest.mark.parametrize("key", ["attitude_final_max", "attitude_max"])
@pytest.mark.parametrize("value", [0.0, -0.01, math.nan, math.inf])
def test_an_attitude_bound_that_is_not_a_positive_angle_is_refused(key, value):
    with pytest.raises(ProblemFileError, match=rf"constraints.{key}: expected a positive angle"):
        ConstraintOptions(**{key: value})
