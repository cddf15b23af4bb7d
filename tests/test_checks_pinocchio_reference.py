"""compare_with_pinocchio: every symbolic function agrees with numeric Pinocchio, and the
check notices when it does not."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffspace.checks import CheckResult, compare_with_pinocchio
from ffspace.checks._result import compare
from ffspace.dynamics import SymbolicDynamics
from ffspace.errors import ModelError

ARMS = ["ur5", "panda", "kinova", "xarm7", "z1"]


def _on_heavy_free_flyer(urdf) -> pin.Model:
    """An arm on a free flyer whose base body (the arm's root link) weighs like a spacecraft."""
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    model.gravity.setZero()
    base_inertia = np.diag([80.0, 95.0, 110.0])
    model.inertias[1] = model.inertias[1] + pin.Inertia(400.0, np.array([0.05, -0.02, -0.3]), base_inertia)
    return model


def _failures(results):
    return "\n".join(str(r) for r in results if not r.passed)


def test_paper_robot(paper_urdf):
    model = pin.buildModelFromUrdf(str(paper_urdf))
    model.gravity.setZero()
    results = compare_with_pinocchio(model, samples=10)
    assert all(r.passed for r in results), _failures(results)
    names = {r.name for r in results}
    expected = {
        "crba", "rnea", "nonLinearEffects", "aba", "coriolis_times_v", "coriolis_skew",
        "coriolis_rnea_derivatives", "momentum", "com", "integrate", "difference",
        "reaction_wrench_shoulder", "reaction_wrench_base_com",
        "frame_placement[end_effector]", "frame_velocity[end_effector]", "frame_jacobian[end_effector]",
    }
    assert expected <= names
    assert all(r.tolerance == 1e-10 for r in results)


@pytest.mark.parametrize("arm", ARMS)
def test_arm_on_free_flyer(arm, erd_arm_urdfs):
    model = _on_heavy_free_flyer(erd_arm_urdfs[arm])
    results = compare_with_pinocchio(model, samples=4, seed=3)
    assert all(r.passed for r in results), _failures(results)
    assert any(r.name.startswith("frame_jacobian[") for r in results)


def test_arm_on_planar_base(erd_arm_urdfs):
    """A 3-D arm on a planar base: the base's Lie bracket is SE(2), the arm leaves the plane."""
    model = pin.buildModelFromUrdf(str(erd_arm_urdfs["ur5"]), pin.JointModelPlanar())
    model.gravity.setZero()
    results = compare_with_pinocchio(model, samples=4, seed=5)
    assert all(r.passed for r in results), _failures(results)


def test_a_wrong_model_is_caught(paper_urdf):
    """Dynamics of a model with a heavier second link must fail the comparison."""
    model = pin.buildModelFromUrdf(str(paper_urdf))
    model.gravity.setZero()
    wrong = pin.Model(model)
    wrong.inertias[3] = pin.Inertia(26.0, wrong.inertias[3].lever, wrong.inertias[3].inertia)
    results = {r.name: r for r in compare_with_pinocchio(model, SymbolicDynamics(wrong), samples=3)}
    for name in ("crba", "rnea", "aba", "momentum", "com", "reaction_wrench_shoulder"):
        assert not results[name].passed, name
    # kinematics does not depend on masses
    assert results["frame_placement[end_effector]"].passed
    assert results["integrate"].passed


def test_unknown_frame(paper_urdf):
    model = pin.buildModelFromUrdf(str(paper_urdf))
    with pytest.raises(ModelError, match="unknown frame 'tool0'"):
        compare_with_pinocchio(model, samples=1, frames=["tool0"])


def test_relative_error_is_against_max_one_and_reference():
    small = compare("x", [(np.array([1e-3 + 1e-11]), np.array([1e-3]))], 1e-10)
    assert small.passed and small.max_rel_err == pytest.approx(1e-11, rel=1e-3)
    big = compare("y", [(np.array([1e6 + 1.0]), np.array([1e6]))], 1e-10)
    assert not big.passed and big.max_rel_err == pytest.approx(1e-6)
    assert big.max_abs_err == pytest.approx(1.0)
    nan = compare("z", [(np.array([np.nan]), np.array([0.0]))], 1.0)
    assert not nan.passed
    assert isinstance(nan, CheckResult)
    assert "FAIL" in str(nan) and "ok" in str(small)


def test_forward_dynamics_is_held_to_the_round_off_of_solving_with_the_mass_matrix(erd_arm_urdfs):
    # a wrist a million times lighter: cond(M) ~ 1e10, and two correct implementations of ABA
    # agree only to about cond(M) eps; every other quantity keeps the plain bound
    model = _on_heavy_free_flyer(erd_arm_urdfs["ur5"])
    last = model.njoints - 1
    model.inertias[last] = pin.Inertia(model.inertias[last].mass * 1e-6, model.inertias[last].lever,
                                       model.inertias[last].inertia * 1e-6)
    results = {r.name: r for r in compare_with_pinocchio(model, samples=4, seed=3)}
    data = model.createData()
    upper = np.triu(pin.crba(model, data, pin.neutral(model)))
    assert np.linalg.cond(upper + np.triu(upper, 1).T) > 1e8
    for name in ("aba", "aba_derivatives"):
        assert results[name].tolerance > 1e-10 and results[name].passed, results[name]
    assert results["crba"].tolerance == results["rnea"].tolerance == 1e-10
