"""Tests of ffspace.space.reference: normalised weights and the regularisation of singular objectives."""

from __future__ import annotations

import pytest

from ffspace.space import load_context, load_problem, solve
from ffspace.space.objectives import parse_objective
from ffspace.space.reference import (AUTO_REGULARISATION, effective_objective, needs_reference,
                                     regularisation_weight, term_values)
from conftest import REPO_DIR

PAPER = REPO_DIR / "problems" / "crain_ulrich.toml"
REFERENCE = {"base_com": 2.0, "attitude_final": 0.004, "effort": 40.0, "attitude": 0.5}


def test_singular_objectives_get_the_automatic_regularisation_and_others_do_not():
    assert regularisation_weight(parse_objective("base_com"), None) == AUTO_REGULARISATION
    assert regularisation_weight(parse_objective("attitude"), None) == AUTO_REGULARISATION
    assert regularisation_weight(parse_objective("attitude_final"), None) == AUTO_REGULARISATION
    assert regularisation_weight(parse_objective("base_com + effort"), None) == 0.0  # already convex
    # the paper's objective is singular in the other joints' torques too (its file sets regularisation = 0)
    assert regularisation_weight(parse_objective("shoulder"), None) == AUTO_REGULARISATION
    assert regularisation_weight(parse_objective("time"), None) == 0.0  # bang-bang, not singular
    assert regularisation_weight(parse_objective("base_com"), 0.0) == 0.0
    assert regularisation_weight(parse_objective("base_com"), 0.05) == 0.05
    assert not needs_reference(parse_objective("effort"), True, None)
    assert not needs_reference(parse_objective("shoulder"), False, 0.0)
    assert needs_reference(parse_objective("shoulder + effort"), True, None)
    assert not needs_reference(parse_objective("effort + accel"), True, None)


def test_effective_objective_normalises_and_regularises():
    spec = parse_objective("attitude_final + 0.05*effort")
    normalised = effective_objective(spec, REFERENCE, normalise=True, regularisation=None)
    # every term contributes its weight at the reference
    assert normalised.weights["attitude_final"] * REFERENCE["attitude_final"] == pytest.approx(1.0)
    assert normalised.weights["effort"] * REFERENCE["effort"] == pytest.approx(0.05)
    regularised = effective_objective(parse_objective("base_com"), REFERENCE, normalise=False, regularisation=None)
    # the effort term is 1 % of the objective at the reference
    assert regularised.weights["effort"] * REFERENCE["effort"] == pytest.approx(
        AUTO_REGULARISATION * REFERENCE["base_com"])
    assert regularised.weights["base_com"] == 1.0


@pytest.fixture(scope="module")
def paper_context():
    return load_context(load_problem(PAPER))


def test_regularised_solve_reports_what_it_minimised(paper_context):
    from dataclasses import replace

    quick = dict(intervals=6, degree=8, max_mesh_iterations=6)
    problem = replace(load_problem(PAPER, objective="base_com").with_solver(**quick, tolerance=1e-5), regularisation=None)
    result = solve(problem, context=paper_context)
    assert result.optimal, result.record()["reason"]
    terms = result.record()["objective_terms"]
    assert terms["as_written"] == "base_com"
    assert terms["minimised"].startswith("base_com+") and "effort" in terms["minimised"]
    # the reference is refined until resolved (estimate <= 1e-3), not to the tolerance, nor verified
    assert terms["reference_status"] == "resolved" and terms["reference_error_estimate"] <= 1e-3
    # the added term is 1 % of the objective at the reference (the least-effort motion)
    ref = terms["reference_values"]
    weight = result.problem.objective.weights["effort"]
    assert weight * ref["effort"] == pytest.approx(AUTO_REGULARISATION * ref["base_com"], rel=1e-9)
    # the reference values are the least-effort motion's own, to the accuracy it was resolved to
    effort = solve(load_problem(PAPER, objective="effort").with_solver(**quick), context=paper_context)
    assert ref["effort"] == pytest.approx(term_values(effort.motion, ["effort"])["effort"], rel=1e-3)
    # and the term it was asked to reduce is below its least-effort value
    assert term_values(result.motion, ["base_com"])["base_com"] < ref["base_com"]


def test_paper_file_keeps_its_objectives_unregularised():
    assert load_problem(PAPER).regularisation == 0.0


def test_light_joint_term_follows_the_effort_weight():
    from ffspace.space.reference import ACCEL_INERTIA_REF, regularised_without_reference

    spec = regularised_without_reference(parse_objective("attitude_final + 0.05*effort"), None)
    assert spec.weights["accel"] == pytest.approx(0.05 * ACCEL_INERTIA_REF**2)
    assert "accel" not in regularised_without_reference(parse_objective("effort"), 0.0).weights
    assert regularised_without_reference(parse_objective("effort + 0.1*accel"), None).weights["accel"] == 0.1


def test_the_light_joint_scale_follows_the_arm():
    from ffspace.space.reference import ACCEL_INERTIA_FRACTION, ACCEL_INERTIA_REF, accel_inertia_ref

    # a UR10-sized arm keeps the absolute scale; an SO-ARM100-sized one (8e-3 kg m^2) gets 5 % of its own
    assert accel_inertia_ref(10.0) == ACCEL_INERTIA_REF
    assert accel_inertia_ref(8e-3) == pytest.approx(ACCEL_INERTIA_FRACTION * 8e-3)
    assert accel_inertia_ref(None) == ACCEL_INERTIA_REF


def test_a_small_arm_gets_a_small_accel_term(erd_robots_dir, tmp_path):
    # SO-ARM100 on a 12 kg base: the accel term must stay a small part of "least effort"
    from ffspace.model.mount import mount_arm
    from ffspace.space import load_context, solve
    from ffspace.space.problem_file import parse_problem

    urdf = mount_arm(erd_robots_dir / "so_arm_description/urdf/so100.urdf", 12.0, (0.15, 0.15, 0.12),
                     (0, 0, 0.15), base_kind="spatial", fixed_joints=["gripper"], out_path=tmp_path / "s.urdf")
    joints = ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll")
    raw = {"model": {"urdf": str(urdf)}, "time": {"tf": 4.5}, "objective": {"name": "effort"},
           "initial": {"joints": dict(zip(joints, (0.0, 1.0, -1.5, 0.0, 0.0)))},
           "final": {"joints": dict(zip(joints, (0.8, 0.4, -0.6, 0.5, 0.3))),
                     "joint_rates": {j: 0.0 for j in joints}},
           "solver": {"max_mesh_iterations": 1}}
    problem = parse_problem(raw)
    result = solve(problem, load_context(problem))
    info = result.info["objective"]
    w_accel = info["added_terms"]["accel"]
    assert info["accel_inertia_ref_kg_m2"] < 1e-3
    accel = result.motion.objective_value(parse_objective("accel"))
    effort = result.motion.objective_value(parse_objective("effort"))
    assert w_accel * accel < 0.5 * effort
