"""check_invariants: physical invariants hold for correct dynamics and fail for wrong ones."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffspace.checks import check_invariants
from ffspace.dynamics import SymbolicDynamics
from ffspace.errors import ModelError

NAMES = {
    "mass_matrix_symmetric", "mass_matrix_positive_definite", "coriolis_skew",
    "momentum_conservation", "reaction_wrench_newton_euler", "reaction_wrench_momentum_rate",
}


def _on_heavy_free_flyer(urdf) -> pin.Model:
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    model.gravity.setZero()
    extra = pin.Inertia(400.0, np.array([0.05, -0.02, -0.3]), np.diag([80.0, 95.0, 110.0]))
    model.inertias[1] = model.inertias[1] + extra
    return model


def _failures(results):
    return "\n".join(str(r) for r in results if not r.passed)


@pytest.fixture(scope="module")
def paper_model(paper_urdf):
    model = pin.buildModelFromUrdf(str(paper_urdf))
    model.gravity.setZero()
    return model


def test_paper_robot(paper_model):
    results = check_invariants(paper_model, samples=5, duration=4.0)
    assert {r.name for r in results} == NAMES
    assert all(r.passed for r in results), _failures(results)


@pytest.mark.parametrize("arm", ["ur5", "panda", "kinova"])
def test_arm_on_free_flyer(arm, erd_arm_urdfs):
    model = _on_heavy_free_flyer(erd_arm_urdfs[arm])
    results = check_invariants(model, samples=3, seed=2, duration=1.0)
    assert all(r.passed for r in results), _failures(results)


def test_arm_on_bare_free_flyer(erd_arm_urdfs):
    """Without the heavy base the arm's root link is light and the coupling strong."""
    model = pin.buildModelFromUrdf(str(erd_arm_urdfs["xarm7"]), pin.JointModelFreeFlyer())
    model.gravity.setZero()
    results = check_invariants(model, samples=3, seed=4, duration=1.0)
    assert all(r.passed for r in results), _failures(results)


class _Tampered:
    """Wraps a SymbolicDynamics and replaces one of its functions."""

    def __init__(self, dynamics, **replace):
        self._dynamics = dynamics
        self._replace = replace

    def __getattr__(self, name):
        if name in self._replace:
            return self._replace[name]
        return getattr(self._dynamics, name)


def test_flipped_reaction_wrench_is_caught(paper_model):
    dyn = SymbolicDynamics(paper_model)

    def flipped(q, v, a):
        w_shoulder, w_com = dyn.reaction_wrench(q, v, a)
        return -w_shoulder, -w_com

    results = {r.name: r for r in check_invariants(paper_model, _Tampered(dyn, reaction_wrench=flipped), samples=3)}
    assert not results["reaction_wrench_newton_euler"].passed
    assert not results["reaction_wrench_momentum_rate"].passed
    assert results["momentum_conservation"].passed


def test_reaction_moment_about_the_wrong_point_is_caught(paper_model):
    """Swapping the shoulder and CM moments changes w_base_com: the check must notice."""
    dyn = SymbolicDynamics(paper_model)

    def swapped(q, v, a):
        w_shoulder, w_com = dyn.reaction_wrench(q, v, a)
        return w_com, w_shoulder

    results = {r.name: r for r in check_invariants(paper_model, _Tampered(dyn, reaction_wrench=swapped), samples=3)}
    assert not results["reaction_wrench_newton_euler"].passed


def test_non_christoffel_coriolis_is_caught(paper_model):
    """Adding a symmetric K to C breaks the skew-symmetry of dM/dt - 2C."""
    dyn = SymbolicDynamics(paper_model)

    def bent(q, v):
        M = dyn.mass_matrix(q)
        return dyn.coriolis_matrix(q, v) + 0.01 * M

    results = {r.name: r for r in check_invariants(paper_model, _Tampered(dyn, coriolis_matrix=bent), samples=3)}
    assert not results["coriolis_skew"].passed


def test_wrong_forward_dynamics_breaks_momentum(paper_model):
    dyn = SymbolicDynamics(paper_model)

    def sloppy(q, v, tau):
        return 1.05 * dyn.forward_dynamics(q, v, tau)

    results = {r.name: r for r in check_invariants(paper_model, _Tampered(dyn, forward_dynamics=sloppy), samples=2)}
    assert not results["momentum_conservation"].passed


def test_needs_floating_base_zero_gravity_and_an_arm(paper_model):
    fixed = pin.buildModelFromXML(
        """<robot name="r"><link name="a"/><link name="b"><inertial><mass value="1"/>
        <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
        <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    )
    fixed.gravity.setZero()
    with pytest.raises(ModelError, match="floating base"):
        check_invariants(fixed, samples=1)
    heavy = pin.Model(paper_model)
    heavy.gravity = pin.Motion(np.array([0, 0, -9.81, 0, 0, 0.0]))
    with pytest.raises(ModelError, match="zero gravity"):
        check_invariants(heavy, samples=1)
    lone = pin.Model()
    jid = lone.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    lone.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    lone.gravity.setZero()
    with pytest.raises(ModelError, match="needs an arm"):
        check_invariants(lone, samples=1)
