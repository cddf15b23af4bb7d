"""SymbolicDynamics: analytic cases, backends, errors and the function contract."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from ffspace.dynamics import SymbolicDynamics
from ffspace.errors import ChoiceError, FFSpaceError, ModelError

TWO_LINK_URDF = """<?xml version="1.0"?>
<robot name="two_link">
  <link name="l0"/>
  <joint name="j1" type="revolute">
    <parent link="l0"/><child link="l1"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="{a1} 0 0"/><mass value="{m1}"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="{I1}"/></inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/><origin xyz="{l1} 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <link name="l2">
    <inertial><origin xyz="{a2} 0 0"/><mass value="{m2}"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="{I2}"/></inertial>
  </link>
</robot>
"""
P = dict(m1=2.0, m2=1.5, l1=0.8, a1=0.35, a2=0.45, I1=0.3, I2=0.2)


@pytest.fixture(scope="module")
def two_link():
    model = pin.buildModelFromXML(TWO_LINK_URDF.format(**P))
    model.gravity.setZero()
    return model, SymbolicDynamics(model)


@pytest.fixture(scope="module")
def paper(paper_urdf):
    model = pin.buildModelFromUrdf(str(paper_urdf))
    model.gravity.setZero()
    return model, SymbolicDynamics(model)


def _two_link_textbook(q, v):
    """Textbook M and Christoffel C of a planar two-link arm (Spong, Hutchinson, Vidyasagar)."""
    m1, m2, l1, a1, a2, I1, I2 = (P[k] for k in ("m1", "m2", "l1", "a1", "a2", "I1", "I2"))
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M11 = I1 + I2 + m1 * a1**2 + m2 * (l1**2 + a2**2 + 2 * l1 * a2 * c2)
    M12 = I2 + m2 * (a2**2 + l1 * a2 * c2)
    M22 = I2 + m2 * a2**2
    h = -m2 * l1 * a2 * s2
    M = np.array([[M11, M12], [M12, M22]])
    C = np.array([[h * v[1], h * (v[0] + v[1])], [-h * v[0], 0.0]])
    return M, C


def test_two_link_matches_textbook_formulas(two_link):
    _, dyn = two_link
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v = rng.uniform(-3, 3, 2), rng.standard_normal(2)
        M_ref, C_ref = _two_link_textbook(q, v)
        np.testing.assert_allclose(np.asarray(dyn.mass_matrix(q)), M_ref, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(np.asarray(dyn.coriolis_matrix(q, v)), C_ref, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(
            np.asarray(dyn.nonlinear_effects(q, v)).ravel(), C_ref @ v, rtol=1e-12, atol=1e-14
        )


def test_single_free_body_has_euler_equations():
    """One rigid body on a free flyer, CoM at the origin: nle = [w x m v; w x I w]."""
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    inertia = np.array([[2.0, 0.1, 0.0], [0.1, 3.0, -0.2], [0.0, -0.2, 4.0]])
    model.appendBodyToJoint(jid, pin.Inertia(5.0, np.zeros(3), inertia), pin.SE3.Identity())
    model.gravity.setZero()
    dyn = SymbolicDynamics(model)
    rng = np.random.default_rng(1)
    pin.seed(1)
    q = pin.randomConfiguration(model, -np.ones(7), np.ones(7))
    v = rng.standard_normal(6)
    lin, w = v[:3], v[3:]
    nle_ref = np.concatenate([np.cross(w, 5.0 * lin), np.cross(w, inertia @ w)])
    np.testing.assert_allclose(np.asarray(dyn.nonlinear_effects(q, v)).ravel(), nle_ref, atol=1e-13)
    # the classical Christoffel symbols vanish (M is constant); C v = nle comes from the Lie bracket
    C = np.asarray(dyn.coriolis_matrix(q, v))
    np.testing.assert_allclose(C @ v, nle_ref, atol=1e-13)
    M = np.asarray(dyn.mass_matrix(q))
    np.testing.assert_allclose(M, np.block([[5.0 * np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), inertia]]))
    np.testing.assert_allclose(C + C.T, 0.0, atol=1e-13)  # dM/dt = 0, so C is skew
    with pytest.raises(ModelError, match="no joint has the base joint"):
        dyn.reaction_wrench


def test_paper_robot_reaction_moment_by_hand(paper):
    """Base at rest, arm straight along base x, shoulder accelerating: the arm pushes back.

    With v = 0, a = e_shoulder * alpha and the base held (a_base = 0), the arm's two
    links rotate about the shoulder at 0.5 m from the base CM.  The moment the arm
    exerts on the base about the shoulder is -(I_arm about shoulder) alpha, and the
    force is minus the rate of the arm's linear momentum.
    """
    model, dyn = paper
    q = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    alpha = 0.7
    a = np.array([0.0, 0.0, 0.0, alpha, 0.0])
    w_shoulder, w_com = (np.asarray(x).ravel() for x in dyn.reaction_wrench(q, np.zeros(5), a))
    # links: m = 25, I = 2.5 about own CM, CMs at 0.5 m and 1.5 m from the shoulder
    I_shoulder = 2 * 2.5 + 25 * 0.5**2 + 25 * 1.5**2
    np.testing.assert_allclose(w_shoulder[5], -I_shoulder * alpha, rtol=1e-12)
    # arm CM at 1.0 m from the shoulder moves along +y: d(p)/dt = 50 * 1.0 * alpha
    np.testing.assert_allclose(w_shoulder[:3], [0.0, -50 * alpha, 0.0], atol=1e-12)
    # about the base CM (0.5 m behind the shoulder) the force adds its own moment
    np.testing.assert_allclose(w_com[5], w_shoulder[5] + 0.5 * (-50 * alpha), rtol=1e-12)


def test_functions_follow_the_contract(paper):
    model, dyn = paper
    assert dyn.nq == model.nq == 6 and dyn.nv == model.nv == 5
    assert dyn.backend == "own"
    expected = {
        "mass_matrix": (["q"], ["M"]),
        "nonlinear_effects": (["q", "v"], ["nle"]),
        "coriolis_matrix": (["q", "v"], ["C"]),
        "inverse_dynamics": (["q", "v", "a"], ["tau"]),
        "forward_dynamics": (["q", "v", "tau"], ["a"]),
        "momentum": (["q", "v"], ["h"]),
        "com": (["q"], ["c"]),
        "reaction_wrench": (["q", "v", "a"], ["w_shoulder", "w_base_com"]),
        "integrate": (["q", "dv"], ["q_next"]),
        "difference": (["q0", "q1"], ["dv"]),
        "configuration_rate": (["q", "v"], ["qdot"]),
        "rnea_derivatives": (["q", "v", "a"], ["dtau_dq", "dtau_dv", "dtau_da"]),
        "aba_derivatives": (["q", "v", "tau"], ["da_dq", "da_dv", "da_dtau"]),
    }
    for name, (ins, outs) in expected.items():
        fn = getattr(dyn, name)
        assert isinstance(fn, ca.Function)
        assert fn.name_in() == ins and fn.name_out() == outs, name
        assert not fn.has_free()
    assert dyn.mass_matrix.size_out(0) == (5, 5)
    assert dyn.reaction_wrench.size_out(0) == (6, 1)
    assert dyn.frame_placement("end_effector").size_out(1) == (3, 3)
    assert dyn.frame_jacobian("end_effector").size_out(0) == (6, 5)
    assert dyn.frame_jacobian("end_effector") is dyn.frame_jacobian("end_effector")
    # SX inside: usable inside other symbolic expressions
    q = ca.SX.sym("q", 6)
    assert isinstance(dyn.mass_matrix(q), ca.SX)


def test_forward_and_inverse_dynamics_are_inverse(paper):
    model, dyn = paper
    rng = np.random.default_rng(3)
    pin.seed(3)
    for _ in range(3):
        q = pin.randomConfiguration(model, -np.ones(6), np.ones(6))
        v, tau = rng.standard_normal(5), rng.standard_normal(5)
        a = np.asarray(dyn.forward_dynamics(q, v, tau)).ravel()
        np.testing.assert_allclose(np.asarray(dyn.inverse_dynamics(q, v, a)).ravel(), tau, atol=1e-11)


def test_gravity_is_honoured_like_pinocchio(two_link):
    model, _ = two_link
    heavy = pin.Model(model)
    heavy.gravity = pin.Motion(np.array([0.0, -9.81, 0.0, 0.0, 0.0, 0.0]))
    dyn = SymbolicDynamics(heavy)
    data = heavy.createData()
    q, v = np.array([0.3, -0.4]), np.array([0.2, 0.1])
    np.testing.assert_allclose(
        np.asarray(dyn.nonlinear_effects(q, v)).ravel(), pin.nonLinearEffects(heavy, data, q, v), atol=1e-13
    )


def test_backend_errors(two_link):
    model, _ = two_link
    with pytest.raises(ChoiceError, match="'own', 'pinocchio'"):
        SymbolicDynamics(model, backend="numpy")
    assert SymbolicDynamics(model).backend == "own"


def test_unknown_frame_is_a_clear_error(paper):
    _, dyn = paper
    with pytest.raises(ModelError, match="unknown frame 'gripper'.*'end_effector'"):
        dyn.frame_placement("gripper")
    with pytest.raises(FFSpaceError):
        dyn.frame_jacobian("gripper")


def test_massless_model_is_rejected():
    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    with pytest.raises(ModelError, match="no mass"):
        SymbolicDynamics(model)


@pytest.mark.parametrize("at_rest", [False, True])
def test_forward_dynamics_derivatives_match_aba_derivatives(paper, at_rest):
    """CasADi's derivatives of the SX graph agree with computeABADerivatives (also at v = 0)."""
    model, dyn = paper
    data = model.createData()
    rng = np.random.default_rng(4)
    pin.seed(4)
    q = pin.randomConfiguration(model, -np.ones(6), np.ones(6))
    v = np.zeros(5) if at_rest else rng.standard_normal(5)
    tau = rng.standard_normal(5)
    qs, vs, taus = ca.SX.sym("q", 6), ca.SX.sym("v", 5), ca.SX.sym("tau", 5)
    a = dyn.forward_dynamics(qs, vs, taus)
    # derivative along the velocity directions: d/de a(integrate(q, e)) = da/dq T(q)
    T = ca.jacobian(dyn.configuration_rate(qs, vs), vs)
    jac = ca.Function(
        "fd_jacobians", [qs, vs, taus], [ca.mtimes(ca.jacobian(a, qs), T), ca.jacobian(a, vs), ca.jacobian(a, taus)]
    )
    da_dq, da_dv, da_dtau = (np.asarray(x) for x in jac(q, v, tau))
    pin.computeABADerivatives(model, data, q, v, tau)
    np.testing.assert_allclose(da_dq, data.ddq_dq, atol=1e-10)
    np.testing.assert_allclose(da_dv, data.ddq_dv, atol=1e-10)
    np.testing.assert_allclose(da_dtau, data.Minv, atol=1e-12)
