"""The map between Pinocchio's planar base and the paper's minimal coordinates."""

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from ffspace.dynamics import SymbolicDynamics
from ffspace.errors import ModelError
from ffspace.model import load_servicer
from ffspace.dynamics.coordinates import PlanarCoordinates, christoffel_coriolis

ROBOT = Path(__file__).resolve().parents[1] / "robots" / "crain_ulrich_2dof.urdf"


@pytest.fixture(scope="module")
def coords():
    servicer = load_servicer(ROBOT)
    return PlanarCoordinates(servicer, SymbolicDynamics(servicer.model))


def _offset_com_urdf(tmp_path):
    # The same robot with the base CM moved off the base frame origin, so the
    # map must carry the offset (r0 is the CM, not the frame origin).
    text = ROBOT.read_text()
    start = text.index('<link name="base">')
    end = text.index("</link>", start)
    block = text[start:end].replace('<origin xyz="0 0 0" rpy="0 0 0"/>\n      <mass',
                                    '<origin xyz="0.1 -0.05 0" rpy="0 0 0"/>\n      <mass', 1)
    path = tmp_path / "offset.urdf"
    path.write_text(text[:start] + block + text[end:])
    return path


def test_names_follow_the_paper(coords):
    assert coords.names == ("base_x", "base_y", "base_theta", "shoulder", "elbow")


def test_round_trip(coords):
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(-1.5, 1.5, 5)
        v = rng.normal(size=5)
        q_pin, v_pin = coords.to_pinocchio(q, v)
        q_back, v_back = coords.from_pinocchio(q_pin, v_pin)
        np.testing.assert_allclose(q_back, q, atol=1e-12)
        np.testing.assert_allclose(v_back, v, atol=1e-12)


@pytest.mark.parametrize("offset", [False, True])
def test_kinetic_energy_and_inertial_velocity_agree_with_pinocchio(tmp_path, offset):
    urdf = _offset_com_urdf(tmp_path) if offset else ROBOT
    servicer = load_servicer(urdf)
    coords = PlanarCoordinates(servicer, SymbolicDynamics(servicer.model))
    model = servicer.model
    data = model.createData()
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = rng.uniform(-1.5, 1.5, 5)
        v = rng.normal(size=5)
        q_pin, v_pin = coords.to_pinocchio(q, v)
        mass = np.array(coords.mass_matrix(q))
        energy_paper = 0.5 * v @ mass @ v
        energy_pin = 0.5 * v_pin @ pin.crba(model, data, q_pin) @ v_pin
        assert energy_paper == pytest.approx(energy_pin, rel=1e-12)
        # r0 is the base CM: its inertial velocity is v[0:2].
        pin.forwardKinematics(model, data, q_pin, v_pin)
        base_velocity = pin.getVelocity(model, data, 1, pin.LOCAL_WORLD_ALIGNED)
        com_world = data.oMi[1].rotation @ model.inertias[1].lever
        v_com = base_velocity.linear + np.cross(base_velocity.angular, com_world)
        np.testing.assert_allclose(v_com[:2], v[:2], atol=1e-12)
        np.testing.assert_allclose((data.oMi[1].translation + com_world)[:2], q[:2], atol=1e-12)


def test_forward_dynamics_matches_aba(coords):
    model = coords.servicer.model
    data = model.createData()
    rng = np.random.default_rng(2)
    eps = 1e-6
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, 5)
        v = rng.normal(size=5)
        tau_arm = rng.uniform(-3, 3, 2)
        a = np.array(coords.forward_dynamics(q, v, tau_arm)).reshape(-1)
        # Pinocchio's accelerations, mapped: differentiate the inertial
        # velocity along the motion by a tiny step of the exact flow.
        q_pin, v_pin = coords.to_pinocchio(q, v)
        a_pin = pin.aba(model, data, q_pin, v_pin, np.concatenate([[0, 0, 0], tau_arm]))
        q_next = pin.integrate(model, q_pin, v_pin * eps + 0.5 * a_pin * eps**2)
        v_next = v_pin + a_pin * eps
        _, v_min_next = coords.from_pinocchio(q_next, v_next)
        _, v_min = coords.from_pinocchio(q_pin, v_pin)
        np.testing.assert_allclose((v_min_next - v_min) / eps, a, rtol=1e-4, atol=1e-5)


def test_christoffel_coriolis_reproduces_nle_and_skew_symmetry(coords):
    rng = np.random.default_rng(3)
    q_sym = ca.SX.sym("q", 5)
    v_sym = ca.SX.sym("v", 5)
    m_dot = ca.Function("mdot", [q_sym, v_sym], [ca.jtimes(coords.mass_matrix(q_sym), q_sym, v_sym)])
    for _ in range(10):
        q = rng.uniform(-1.5, 1.5, 5)
        v = rng.normal(size=5)
        c = np.array(coords.coriolis_matrix(q, v))
        nle = np.array(coords.nonlinear_effects(q, v)).reshape(-1)
        np.testing.assert_allclose(c @ v, nle, atol=1e-9)
        n = np.array(m_dot(q, v)) - 2 * c
        np.testing.assert_allclose(n, -n.T, atol=1e-9)


def test_christoffel_on_a_known_matrix():
    # M = diag(1, q0^2): the polar-coordinate particle, C = [[0, -q0 v1], [q0 v1, q0 v0]].
    q = ca.SX.sym("q", 2)
    v = ca.SX.sym("v", 2)
    c = ca.Function("c", [q, v], [christoffel_coriolis(ca.diag(ca.vertcat(1, q[0] ** 2)), q, v)])
    value = np.array(c([2.0, 0.3], [0.5, -1.5]))
    np.testing.assert_allclose(value, [[0.0, 3.0], [-3.0, 1.0]], atol=1e-12)


def test_spatial_base_is_refused(tmp_path):
    urdf = Path(__file__).resolve().parents[1] / "robots" / "crain_ulrich_2dof.urdf"
    text = urdf.read_text().replace('type="planar"', 'type="floating"')
    path = tmp_path / "spatial.urdf"
    path.write_text(text)
    servicer = load_servicer(path)
    with pytest.raises(ModelError, match="planar base"):
        PlanarCoordinates(servicer, SymbolicDynamics(servicer.model))
