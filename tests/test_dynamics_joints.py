"""Every joint kind of ffspace's CasADi transcription, against numeric Pinocchio.

Synthetic chains with random placements and inertias: a free-flyer base, then two
joints of the kind under test around a revolute one, so that each kind is exercised
both next to the base and deeper in the tree.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from ffspace.checks import compare_with_pinocchio
from ffspace.dynamics import SUPPORTED_JOINTS, SymbolicDynamics
from ffspace.errors import ModelError

_UNALIGNED = np.array([0.3, -0.5, 0.81])
_UNALIGNED = _UNALIGNED / np.linalg.norm(_UNALIGNED)



def _continuous_unaligned():
    """A JointModelRevoluteUnboundedUnaligned about ``_UNALIGNED``.

    Its Python constructor takes no axis, so the joint comes from a URDF ``continuous``
    joint, which is how such joints arise in practice.
    """
    axis = " ".join(f"{x:.17g}" for x in _UNALIGNED)
    urdf = f"""<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j" type="continuous"><parent link="a"/><child link="b"/>
      <axis xyz="{axis}"/></joint></robot>"""
    joint = pin.buildModelFromXML(urdf).joints[1]
    assert joint.shortname() == "JointModelRevoluteUnboundedUnaligned"
    return joint


_KINDS = {
    "JointModelRX": pin.JointModelRX,
    "JointModelRY": pin.JointModelRY,
    "JointModelRZ": pin.JointModelRZ,
    "JointModelRevoluteUnaligned": lambda: pin.JointModelRevoluteUnaligned(*_UNALIGNED),
    "JointModelRUBX": pin.JointModelRUBX,
    "JointModelRUBY": pin.JointModelRUBY,
    "JointModelRUBZ": pin.JointModelRUBZ,
    "JointModelRevoluteUnboundedUnaligned": lambda: _continuous_unaligned(),
    "JointModelPX": pin.JointModelPX,
    "JointModelPY": pin.JointModelPY,
    "JointModelPZ": pin.JointModelPZ,
    "JointModelPrismaticUnaligned": lambda: pin.JointModelPrismaticUnaligned(*_UNALIGNED),
    "JointModelTranslation": pin.JointModelTranslation,
    "JointModelPlanar": pin.JointModelPlanar,
    "JointModelFreeFlyer": pin.JointModelFreeFlyer,
    "JointModelSpherical": pin.JointModelSpherical,
}


def _chain(kinds, seed=0) -> pin.Model:
    """A serial chain of the given joint factories with random placements and inertias."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    model.gravity.setZero()
    parent = 0
    for i, make in enumerate(kinds):
        rotation = pin.exp3(rng.uniform(-1, 1, 3))
        placement = pin.SE3(rotation, rng.uniform(-0.5, 0.5, 3)) if i else pin.SE3.Identity()
        parent = model.addJoint(parent, make(), placement, f"joint_{i}")
        mass = float(rng.uniform(0.5, 3.0))
        axes = pin.exp3(rng.uniform(-1, 1, 3))
        principal = np.diag(rng.uniform(0.05, 0.2, 3))
        inertia = pin.Inertia(mass, rng.uniform(-0.2, 0.2, 3), axes @ principal @ axes.T)
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
        model.addBodyFrame(f"body_{i}", parent, pin.SE3.Identity(), 0)
    tool = pin.SE3(np.eye(3), np.array([0.1, 0.2, -0.3]))
    model.addFrame(pin.Frame("tool", parent, tool, pin.FrameType.OP_FRAME))
    return model


def test_every_supported_kind_is_tested():
    assert set(_KINDS) == set(SUPPORTED_JOINTS)


@pytest.mark.parametrize("kind", sorted(_KINDS))
def test_kind_in_a_chain_matches_pinocchio(kind):
    make = _KINDS[kind]
    model = _chain([pin.JointModelFreeFlyer, make, pin.JointModelRY, make], seed=len(kind))
    assert model.joints[2].shortname() == kind
    results = compare_with_pinocchio(model, samples=3, seed=1)
    failed = [str(r) for r in results if not r.passed]
    assert not failed, "\n".join(failed)
    names = {r.name for r in results}
    assert {"crba", "coriolis_times_v", "coriolis_rnea_derivatives", "reaction_wrench_shoulder"} <= names


@pytest.mark.parametrize("kind", ["JointModelPlanar", "JointModelFreeFlyer", "JointModelSpherical"])
def test_kind_as_root_matches_pinocchio(kind):
    model = _chain([_KINDS[kind], pin.JointModelRZ, pin.JointModelRUBX], seed=3)
    results = compare_with_pinocchio(model, samples=3, seed=2)
    failed = [str(r) for r in results if not r.passed]
    assert not failed, "\n".join(failed)


@pytest.mark.parametrize("kind", ["JointModelPlanar", "JointModelFreeFlyer", "JointModelSpherical", "JointModelRUBZ"])
def test_lie_maps_are_smooth_at_zero(kind):
    """integrate(q, 0) = q with d/ddv = tangent map, difference(q, q) = 0, all finite."""
    model = _chain([_KINDS[kind], pin.JointModelRZ], seed=5)
    dyn = SymbolicDynamics(model)
    pin.seed(0)
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    dv = ca.SX.sym("dv", model.nv)
    J = ca.Function("J", [dv], [ca.jacobian(dyn.integrate(q, dv), dv)])(np.zeros(model.nv))
    J = np.asarray(J)
    assert np.all(np.isfinite(J))
    # the columns are the velocity directions: compare with central differences of pin.integrate
    h = 1e-6
    J_fd = np.column_stack(
        [(pin.integrate(model, q, h * e) - pin.integrate(model, q, -h * e)) / (2 * h) for e in np.eye(model.nv)]
    )
    np.testing.assert_allclose(J, J_fd, atol=1e-8)
    v = np.random.default_rng(2).standard_normal(model.nv)
    np.testing.assert_allclose(np.asarray(dyn.configuration_rate(q, v)).ravel(), J_fd @ v, atol=1e-8)
    q1 = ca.SX.sym("q1", model.nq)
    D = ca.Function("D", [q1], [dyn.difference(q, q1), ca.jacobian(dyn.difference(q, q1), q1)])
    diff, jac = (np.asarray(x) for x in D(q))
    np.testing.assert_allclose(diff.ravel(), 0.0, atol=1e-15)
    assert np.all(np.isfinite(jac))


def test_small_rotations_use_the_series_accurately():
    """Near zero rotation (series branch) integrate/difference still agree with Pinocchio."""
    model = _chain([pin.JointModelFreeFlyer, pin.JointModelPlanar, pin.JointModelSpherical], seed=9)
    dyn = SymbolicDynamics(model)
    pin.seed(1)
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    rng = np.random.default_rng(0)
    for scale in (1e-2, 1e-4, 1e-7, 0.0):
        dv = scale * rng.standard_normal(model.nv)
        q1 = pin.integrate(model, q, dv)
        np.testing.assert_allclose(np.asarray(dyn.integrate(q, dv)).ravel(), q1, atol=1e-15)
        np.testing.assert_allclose(
            np.asarray(dyn.difference(q, q1)).ravel(), pin.difference(model, q, q1), atol=1e-13
        )


@pytest.mark.parametrize("make", [pin.JointModelHX, pin.JointModelUniversal], ids=["helical", "universal"])
def test_unsupported_kind_is_a_clear_error(make):
    if make is pin.JointModelUniversal:
        joint = make(np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    else:
        joint = make(0.1)
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    jid = model.addJoint(jid, joint, pin.SE3.Identity(), "odd_joint")
    model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(ModelError) as info:
        SymbolicDynamics(model, backend="own")
    message = str(info.value)
    assert "odd_joint" in message and joint.shortname() in message
    assert "JointModelRevoluteUnaligned" in message  # the supported kinds are listed


@pytest.mark.parametrize("kind", ["JointModelFreeFlyer", "JointModelSpherical", "JointModelRUBY"])
def test_forward_dynamics_derivatives_along_the_group(kind):
    """d a / d q along integrate's directions equals computeABADerivatives' ddq_dq."""
    model = _chain([pin.JointModelFreeFlyer, _KINDS[kind], pin.JointModelRX], seed=11)
    dyn = SymbolicDynamics(model)
    data = model.createData()
    rng = np.random.default_rng(3)
    pin.seed(3)
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v, tau = rng.standard_normal(model.nv), rng.standard_normal(model.nv)
    qs, vs, taus = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nv), ca.SX.sym("tau", model.nv)
    a = dyn.forward_dynamics(qs, vs, taus)
    T = ca.jacobian(dyn.configuration_rate(qs, vs), vs)
    fn = ca.Function("fd_jacobians", [qs, vs, taus], [ca.mtimes(ca.jacobian(a, qs), T), ca.jacobian(a, vs)])
    da_dq, da_dv = (np.asarray(x) for x in fn(q, v, tau))
    pin.computeABADerivatives(model, data, q, v, tau)
    scale = max(1.0, np.max(np.abs(data.ddq_dq)))
    np.testing.assert_allclose(da_dq / scale, data.ddq_dq / scale, atol=1e-10)
    np.testing.assert_allclose(da_dv, data.ddq_dv, atol=1e-9 * max(1.0, np.max(np.abs(data.ddq_dv))))
