"""Torque-rate penalty (objective term ``torque_rate``) and limits (``[bounds] torque_rate``).

Checked against what the transcription does not know: closed-form optima of a rest-to-rest move
of one joint on a very heavy base (a double integrator), finite differences of the torques in
trajectory.csv, the optimiser's re-simulation and numeric Pinocchio's, and the total variation of
the torques of the chattering planar three-link case of issue 10.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ffspace.errors import ProblemFileError
from ffspace.model import load_servicer
from ffspace.results import write_results_dir
from ffspace.space import load_context, load_problem, solve
from ffspace.space.problem_file import parse_problem
from ffspace.trajectory import Trajectory
from conftest import REPO_DIR
from test_space_formulations_spatial import JOINTS, Q0, QF, mount_arm3
from test_space_problem_features import J_EFFECTIVE, ONE_JOINT_URDF

PLANAR_3LINK = REPO_DIR / "benchmarks" / "problems" / "planar_3link.toml"
DQ_RAD, TF_S = 1.0, 3.0


@pytest.fixture(scope="module")
def one_joint_urdf(tmp_path_factory):
    path = tmp_path_factory.mktemp("one_joint") / "one_joint.urdf"
    path.write_text(ONE_JOINT_URDF)
    return path


def _one_joint(urdf, objective: str, **bounds):
    return parse_problem({
        "model": {"urdf": str(urdf), "ee_frame": "tip"}, "time": {"tf": TF_S},
        "objective": {"name": objective},
        "initial": {"joints": {"hinge": 0.0}, "joint_rates": {"hinge": 0.0}},
        "final": {"joints": {"hinge": DQ_RAD}, "joint_rates": {"hinge": 0.0}},
        "bounds": {"torque": {"hinge": 2.0}, **bounds},
        "solver": {"intervals": 4, "degree": 8, "max_mesh_iterations": 6, "tolerance": 1e-7}})


def _sampled_rates(t, tau):
    return np.abs(np.diff(tau, axis=0)) / np.diff(t)[:, None]


def _total_variation(tau):
    return np.abs(np.diff(tau, axis=0)).sum(axis=0)


def test_torque_rate_alone_gives_the_minimum_jerk_motion(one_joint_urdf):
    # min int tau'^2 = J^2 int q'''^2 with q, q' fixed at both ends and tau (= J q'') free there:
    # q^(6) = 0 with the natural conditions q''' = 0 at both ends, so q(s) = dq (2.5 s^2 - 2.5 s^4 + s^5)
    # (s = t / T), tau = J dq / T^2 (5 - 30 s^2 + 20 s^3) and the optimum is 120 J^2 dq^2 / T^5.
    result = solve(_one_joint(one_joint_urdf, "torque_rate"))
    assert result.optimal, result.record()["reason"]
    expected = 120.0 * J_EFFECTIVE**2 * DQ_RAD**2 / TF_S**5
    assert result.solution.objective == pytest.approx(expected, rel=1e-3)
    m = result.motion
    s = m.t / TF_S
    tau_expected = J_EFFECTIVE * DQ_RAD / TF_S**2 * (5 - 30 * s**2 + 20 * s**3)
    assert np.abs(m.tau[:, 0] - tau_expected).max() < 2e-3 * np.abs(tau_expected).max()
    # the sampled objective (trapezoid of the rate controls) agrees with the optimiser's quadrature
    assert m.objective_value(result.problem.objective) == pytest.approx(expected, rel=1e-3)
    assert result.record()["metrics"]["peak_torque_rate"][0] == pytest.approx(
        15.0 * J_EFFECTIVE * DQ_RAD / TF_S**3, rel=1e-2)


def test_rate_limit_holds_in_trajectory_csv(one_joint_urdf, tmp_path):
    # the minimum-jerk torque peaks at a rate of 15 J dq / T^3 = 1.5 N m / s; any profile needs at least
    # the least-effort one's constant 12 J dq / T^3 = 1.2 N m / s, so a 1.3 N m / s limit bends it
    free = solve(_one_joint(one_joint_urdf, "torque_rate"))
    limit = 1.3
    assert free.record()["metrics"]["peak_torque_rate"][0] > 1.1 * limit
    limited = solve(_one_joint(one_joint_urdf, "torque_rate", torque_rate=limit))
    assert limited.optimal, limited.record()["reason"]
    assert limited.solution.verification is not None and limited.solution.verification.verified
    write_results_dir(tmp_path / "limited", limited, figures=False)
    trajectory = Trajectory.read_csv(tmp_path / "limited" / "trajectory.csv")
    assert trajectory.n_samples == limited.solution.sample_times(2001).size
    rates = _sampled_rates(trajectory.t, trajectory.tau)
    assert rates.max() <= limit * (1 + 1e-2)
    assert rates.max() >= 0.99 * limit  # the limit is active, not merely respected
    assert limited.solution.objective > 1.001 * free.solution.objective  # a constraint that bites costs
    # the joint still ends at rest at its target
    assert trajectory.q[-1, -1] == pytest.approx(DQ_RAD, abs=1e-6)
    # a start faster than the limit (the unlimited motion, or its trajectory.csv) is put inside it
    write_results_dir(tmp_path / "free", free, figures=False)
    for guess in (free, Trajectory.read_csv(tmp_path / "free" / "trajectory.csv")):
        again = solve(_one_joint(one_joint_urdf, "torque_rate", torque_rate=limit), guess=guess)
        assert again.optimal, again.record()["reason"]
        assert again.solution.objective == pytest.approx(limited.solution.objective, rel=1e-6)


def test_effort_needs_at_least_its_own_constant_torque_rate(one_joint_urdf):
    # least effort's torque is linear in time, rate 12 J dq / T^3 = 1.2 N m / s; since
    # int (T - t) tau dt = J dq and int tau dt = 0 (rest to rest), no profile with a smaller rate
    # reaches the target: a 1.0 N m / s limit is reported infeasible, not "solved"
    free = solve(_one_joint(one_joint_urdf, "effort"))
    assert free.record()["metrics"]["peak_torque_rate"][0] == pytest.approx(
        12.0 * J_EFFECTIVE * DQ_RAD / TF_S**3, rel=1e-2)
    limited = solve(replace(_one_joint(one_joint_urdf, "effort"), torque_rate_bounds=(1.0,)), refine=False)
    assert not limited.optimal
    assert "nfeasible" in limited.record()["reason"]


def test_normalised_torque_rate_divides_by_the_least_effort_value(one_joint_urdf):
    # the reference (least effort) has the constant rate 12 J dq / T^3: int tau'^2 = 144 J^2 dq^2 / T^5
    problem = replace(_one_joint(one_joint_urdf, "effort + torque_rate"), normalise=True)
    result = solve(problem)
    assert result.optimal, result.record()["reason"]
    terms = result.record()["objective_terms"]
    reference_rate = 144.0 * J_EFFECTIVE**2 * DQ_RAD**2 / TF_S**5
    # (the reference carries the automatic rate term of 1e-4 of its effort, see space.reference,
    # which rounds the torque off at the free ends: its rate integral is 1 % lower)
    assert terms["reference_values"]["torque_rate"] == pytest.approx(reference_rate, rel=2e-2)
    assert terms["reference_values"]["effort"] == pytest.approx(
        12.0 * J_EFFECTIVE**2 * DQ_RAD**2 / TF_S**3, rel=1e-3)  # int tau^2 of the linear torque
    minimised = dict(part.split("*")[::-1] for part in terms["minimised"].split("+") if "*" in part)
    assert float(minimised["torque_rate"]) == pytest.approx(1.0 / terms["reference_values"]["torque_rate"], rel=1e-5)


def test_a_solution_with_torque_controls_warm_starts_a_torque_rate_problem(one_joint_urdf, tmp_path):
    effort = solve(_one_joint(one_joint_urdf, "effort"))
    cold = solve(_one_joint(one_joint_urdf, "effort + 0.1*torque_rate"))
    warm = solve(_one_joint(one_joint_urdf, "effort + 0.1*torque_rate"), guess=effort)
    write_results_dir(tmp_path / "effort", effort, figures=False)
    from_dir = solve(_one_joint(one_joint_urdf, "effort + 0.1*torque_rate"),
                     guess=Trajectory.read_csv(tmp_path / "effort" / "trajectory.csv"))
    for result in (cold, warm, from_dir):
        assert result.optimal, result.record()["reason"]
        assert result.solution.objective == pytest.approx(cold.solution.objective, rel=1e-6)


@pytest.mark.slow
def test_torque_rate_penalty_and_limit_end_the_chattering_of_the_planar_3link_arm():
    # issue 10: base_com alone (no regularisation) leaves the torques chattering between their bounds
    # (already on the first mesh; refined, 12 meshes and still unverified, see docs/how-to/smooth-torques.md); the
    # rate-penalised and rate-limited torques move far less, and verify
    chatter_problem = replace(load_problem(PLANAR_3LINK, objective="base_com"), regularisation=0.0)
    context = load_context(chatter_problem)
    chattering = solve(chatter_problem, context, refine=False)
    limit = 2.0  # N m / s; the penalty alone peaks at 2.7 / 3.6 / 2.9
    smooth_problem = replace(load_problem(PLANAR_3LINK, objective="base_com + 1e-2*torque_rate"),
                             regularisation=0.0, torque_rate_bounds=(limit,))
    smooth = solve(smooth_problem, context)
    # on one grid: the rows of each motion also hold its own mesh's LG points and breaks
    grid = np.linspace(0.0, float(chattering.motion.t[-1]), 2001)

    def on_grid(motion):
        return np.column_stack([np.interp(grid, motion.t, motion.tau[:, j]) for j in range(motion.tau.shape[1])])

    tv_chatter = _total_variation(on_grid(chattering.motion))
    assert np.all(_total_variation(on_grid(smooth.motion)) < 0.5 * tv_chatter)
    assert smooth.optimal, smooth.record()["reason"]  # verified by re-simulation
    verification = smooth.solution.verification
    assert verification is not None and verification.max_state_error <= 1e-4
    assert _sampled_rates(smooth.motion.t, smooth.motion.tau).max() <= limit * (1 + 1e-2)
    assert np.all(np.abs(smooth.motion.tau) <= np.array([5.0, 4.0, 2.0]) * (1 + 1e-6))


def test_spatial_base_rate_limit_with_numeric_pinocchio(tmp_path):
    servicer = load_servicer(mount_arm3(tmp_path))
    limit = [3.0, 1.5, 1.0]
    problem = parse_problem({
        "model": {"urdf": str(servicer.urdf_path)}, "time": {"tf": 3.0},
        "objective": {"name": "effort + 1e-3*torque_rate"},
        "initial": {"joints": dict(Q0), "joint_rates": {j: 0.0 for j in JOINTS}},
        "final": {"joints": dict(QF), "joint_rates": {j: 0.0 for j in JOINTS}},
        "bounds": {"torque": {j: 4.0 for j in JOINTS}, "torque_rate": limit},
        "solver": {"intervals": 4, "degree": 6, "tolerance": 1e-6, "max_mesh_iterations": 6}})
    result = solve(problem, load_context(problem, servicer))
    assert result.optimal, result.record()["reason"]
    assert result.checks["pinocchio_ok"]  # numeric Pinocchio under the torque states' polynomial
    rates = _sampled_rates(result.motion.t, result.motion.tau)
    assert np.all(rates.max(axis=0) <= np.array(limit) * (1 + 1e-2))
    assert result.motion.tau_rate is not None


@pytest.mark.parametrize("value, key, words", [
    (-1.0, "bounds.torque_rate", "positive"),
    (0.0, "bounds.torque_rate", "positive"),
    (math.nan, "bounds.torque_rate", "positive"),
    (True, "bounds.torque_rate", "positive"),
    ("fast", "bounds.torque_rate", "positive"),
    ([], "bounds.torque_rate", "empty"),
    ([1.0, -2.0], "bounds.torque_rate[1]", "positive"),
    ([1.0, math.nan], "bounds.torque_rate[1]", "positive"),
    ({"hinge": -1.0}, "bounds.torque_rate.hinge", "positive"),
])
def test_bad_torque_rate_values_name_file_and_key(one_joint_urdf, tmp_path, value, key, words):
    path = tmp_path / "bad.toml"
    with pytest.raises(ProblemFileError) as info:
        parse_problem({**_raw(one_joint_urdf), "bounds": {"torque": {"hinge": 2.0}, "torque_rate": value}},
                      path=path)
    assert str(path) in str(info.value) and key in str(info.value) and words in str(info.value)


def _raw(urdf):
    return {"model": {"urdf": str(urdf), "ee_frame": "tip"}, "time": {"tf": TF_S},
            "initial": {"joints": {"hinge": 0.0}}, "final": {"joints": {"hinge": DQ_RAD}}}


def test_torque_rate_list_of_the_wrong_length_or_unknown_joint_is_refused_at_binding(one_joint_urdf, tmp_path):
    servicer = load_servicer(one_joint_urdf, ee_frame="tip")
    path = tmp_path / "bad.toml"
    for value, words in (([1.0, 2.0], "one per arm joint (1: hinge), got 2"), ({"elbow": 1.0}, "no arm joint")):
        problem = parse_problem({**_raw(one_joint_urdf), "bounds": {"torque": {"hinge": 2.0}, "torque_rate": value}},
                                path=path)
        with pytest.raises(ProblemFileError) as info:
            problem.bind(servicer)
        assert str(path) in str(info.value) and "bounds.torque_rate" in str(info.value)
        assert words in str(info.value)


def test_problem_file_reads_the_three_forms(one_joint_urdf, tmp_path):
    servicer = load_servicer(one_joint_urdf, ee_frame="tip")
    for value in (1.5, [1.5], {"hinge": 1.5}):
        problem = parse_problem({**_raw(one_joint_urdf), "bounds": {"torque": {"hinge": 2.0}, "torque_rate": value}})
        bound = problem.bind(servicer)
        assert bound.torque_rate_max is not None and bound.torque_rate_max.tolist() == [1.5]
    # without a limit or a torque_rate term the torques stay the controls
    plain = parse_problem({**_raw(one_joint_urdf), "bounds": {"torque": {"hinge": 2.0}}}).bind(servicer)
    assert plain.torque_rate_max is None


def test_problem_file_errors_name_the_file(one_joint_urdf, tmp_path):
    for text, key in (("torque_rate = nan", "bounds.torque_rate"),
                      ("torque_rate = [1.0, -inf]", "bounds.torque_rate[1]"),
                      ("torque_rate = [1.0, 2.0]", "bounds.torque_rate")):
        path = tmp_path / "problem.toml"
        path.write_text(f'[model]\nurdf = "{one_joint_urdf}"\nee_frame = "tip"\n[time]\ntf = 3.0\n'
                        '[initial]\njoints = { hinge = 0.0 }\n[final]\njoints = { hinge = 1.0 }\n'
                        f'[bounds]\ntorque = {{ hinge = 2.0 }}\n{text}\n')
        with pytest.raises(ProblemFileError) as info:
            load_context(load_problem(path))
        assert str(path) in str(info.value) and key in str(info.value)


def test_full_and_reduced_planar_formulations_agree_with_torque_states(one_joint_urdf):
    problem = _one_joint(one_joint_urdf, "effort + 0.1*torque_rate", torque_rate=5.0)  # limit not active
    reduced = solve(problem)
    full = solve(problem.with_solver(formulation="full"))
    assert reduced.optimal and full.optimal
    assert full.solution.objective == pytest.approx(reduced.solution.objective, rel=1e-6)
    assert full.record()["torque_rate_max"] == reduced.record()["torque_rate_max"] == [5.0]
    assert np.abs(full.motion.tau - reduced.motion.tau).max() < 1e-5
