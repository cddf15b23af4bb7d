"""Tests of ffspace.space.formulation: full vs reduced, checked against numeric Pinocchio.

The solved trajectory is re-simulated independently: Pinocchio's numeric ABA on
the planar model, under the solution's interpolated joint torques, integrated
with scipy in Pinocchio's own coordinates (planar joint: origin position,
attitude, local-frame velocity), then compared with the solution.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from ffspace.errors import ProblemFileError
from ffspace.space import load_context, solve
from ffspace.space.problem_file import load_problem, parse_problem
from conftest import REPO_DIR

PAPER = REPO_DIR / "problems" / "crain_ulrich.toml"
MESH = dict(intervals=8, degree=8, max_mesh_iterations=1)



def _transcribe(context, problem, formulation):
    return context.formulation.transcribe(problem.with_solver(formulation=formulation).bind(context.servicer))


@pytest.fixture(scope="module")
def context():
    return load_context(load_problem(PAPER))


@pytest.fixture(scope="module")
def solved(context):
    """The effort objective (smooth, quick) in both formulations on the same mesh."""
    base = load_problem(PAPER, objective="effort").with_solver(**MESH)
    out = {}
    for form in ("reduced", "full"):
        out[form] = solve(base.with_solver(formulation=form), context=context)
    return out


def test_reduced_has_four_fewer_states(context):
    p = load_problem(PAPER)
    full = _transcribe(context, p, "full")
    red = _transcribe(context, p, "reduced")
    assert full.ocp.nx == 10 and red.ocp.nx == 6
    assert red.ocp.state_names[0] == "q:base_theta"


def test_full_and_reduced_reach_the_same_optimum(solved):
    full, red = solved["full"], solved["reduced"]
    assert full.solution.success and red.solution.success
    assert red.solution.objective == pytest.approx(full.solution.objective, rel=1e-7)
    np.testing.assert_allclose(red.motion.q, full.motion.q, atol=1e-6)
    np.testing.assert_allclose(red.motion.v, full.motion.v, atol=1e-5)
    np.testing.assert_allclose(red.motion.tau, full.motion.tau, atol=1e-4)


def test_boundary_conditions_and_bounds_hold(solved):
    m = solved["reduced"].motion
    np.testing.assert_allclose(m.q[0], [0, 0, 0, 0.53, 0.778], atol=1e-9)
    np.testing.assert_allclose(m.q[-1, 3:], [0.615, -0.326], atol=1e-7)
    np.testing.assert_allclose(m.v[[0, -1]], 0.0, atol=1e-6)
    assert np.all(np.abs(m.tau) <= 3.0 + 1e-9)
    assert np.all(np.abs(m.q[:, 3:]) <= np.pi / 2)


def _pinocchio_resimulation(context, result):
    """Integrate numeric pin.aba under the solution's torques, in Pinocchio's coordinates."""
    model = context.servicer.model
    data = model.createData()
    coords = context.formulation.coords
    sol = result.solution
    m = result.motion
    q_pin0, v_pin0 = coords.to_pinocchio(m.q[0], m.v[0])
    theta0 = np.arctan2(q_pin0[3], q_pin0[2])
    y0 = np.concatenate([q_pin0[:2], [theta0], q_pin0[4:], v_pin0])

    def rhs(t, y):
        th = y[2]
        q_pin = np.concatenate([y[:2], [np.cos(th), np.sin(th)], y[3:5]])
        v_pin = y[5:]
        tau = np.concatenate([np.zeros(3), np.asarray(sol.u(t)).ravel()])
        a = pin.aba(model, data, q_pin, v_pin, tau)
        c, s = np.cos(th), np.sin(th)
        p_dot = np.array([c * v_pin[0] - s * v_pin[1], s * v_pin[0] + c * v_pin[1]])
        return np.concatenate([p_dot, [v_pin[2]], v_pin[3:], a])

    t_eval = m.t[::50]
    res = solve_ivp(rhs, (m.t[0], m.t[-1]), y0, method="DOP853", t_eval=t_eval, rtol=1e-10, atol=1e-12)
    assert res.success
    q_sim, v_sim = [], []
    for y in res.y.T:
        th = y[2]
        q_pin = np.concatenate([y[:2], [np.cos(th), np.sin(th)], y[3:5]])
        q, v = coords.from_pinocchio(q_pin, y[5:])
        q_sim.append(q)
        v_sim.append(v)
    return t_eval, np.array(q_sim), np.array(v_sim)


@pytest.mark.parametrize("form", ["reduced", "full"])
def test_solution_matches_an_independent_pinocchio_resimulation(context, solved, form):
    result = solved[form]
    t, q_sim, v_sim = _pinocchio_resimulation(context, result)
    m = result.motion
    q_sol = m.q[::50]
    v_sol = m.v[::50]
    # attitude and joints: a few 1e-5 rad at most, against a 0.06 rad attitude change
    np.testing.assert_allclose(q_sim[:, 2:], q_sol[:, 2:], atol=5e-5)
    np.testing.assert_allclose(q_sim[:, :2], q_sol[:, :2], atol=5e-5)
    np.testing.assert_allclose(v_sim, v_sol, atol=2e-4)
    assert abs(m.attitude[-1]) > 0.01  # the comparison is not of two zeros


def test_momentum_stays_zero_and_system_cm_stays_put(context, solved):
    model = context.servicer.model
    data = model.createData()
    m = solved["reduced"].motion
    coms = []
    for k in range(0, len(m.t), 100):
        q_pin, v_pin = context.formulation.coords.to_pinocchio(m.q[k], m.v[k])
        h = pin.computeCentroidalMomentum(model, data, q_pin, v_pin)
        assert np.abs(h.linear).max() < 1e-9  # exact in the reduced formulation
        assert abs(h.angular[2]) < 1e-3  # 1e-3 N m s against arm momenta of ~10 N m s
        coms.append(pin.centerOfMass(model, data, q_pin))
    coms = np.array(coms)
    np.testing.assert_allclose(coms, np.broadcast_to(coms[0], coms.shape), atol=1e-12)


def test_reduced_rejects_a_fixed_final_base_position(context):
    raw = {"model": {"urdf": str(REPO_DIR / "robots" / "crain_ulrich_2dof.urdf")}, "time": {"tf": 4.0},
           "initial": {"joints": {"shoulder": 0.5, "elbow": 0.7}},
           "final": {"joints": {"shoulder": 0.6, "elbow": -0.3}, "base_pose": {"x": 0.0}},
           "bounds": {"torque": {"shoulder": 3.0, "elbow": 3.0}}}
    p = parse_problem(raw)
    with pytest.raises(ProblemFileError, match="final.base_pose.*full"):
        _transcribe(context, p, "reduced")
    full = _transcribe(context, p, "full")
    assert full.ocp.xf_lb[0] == 0.0 and np.isinf(full.ocp.xf_lb[1])


def test_attitude_final_is_a_terminal_cost(context):
    p = load_problem(PAPER, objective="attitude_final+1e-05*effort")
    tr = _transcribe(context, p, "reduced")
    assert tr.ocp.f_mayer is not None and tr.ocp.f_lagrange is not None
    x0 = np.zeros(6)
    xf = np.zeros(6)
    xf[0] = 0.2
    assert float(tr.ocp.f_mayer(x0, 0.0, xf, 4.0, np.zeros(0))) == pytest.approx(0.04)


def test_closed_form_translation_elimination_matches_the_full_forward_dynamics(context):
    import casadi as ca

    from ffspace.space.formulations.planar import _forward_dynamics, _total_mass

    coords = context.formulation.coords
    q = ca.SX.sym("q", 5)
    v = ca.SX.sym("v", 5)
    tau = ca.SX.sym("tau", 2)
    m_total = _total_mass(coords, np.array(coords.mass_matrix(np.zeros(5))))
    assert m_total == pytest.approx(1150.0)
    f = ca.Function("fd", [q, v, tau], [_forward_dynamics(coords, q, v, tau, m_total)])
    rng = np.random.default_rng(3)
    for _ in range(5):
        qn, vn, tn = rng.uniform(-1, 1, 5), rng.uniform(-1, 1, 5), rng.uniform(-3, 3, 2)
        np.testing.assert_allclose(np.array(f(qn, vn, tn)).ravel(),
                                   np.array(coords.forward_dynamics(qn, vn, tn)).ravel(), atol=1e-11)


def test_newton_euler_reaction_matches_the_rnea_reaction_wrench(context):
    import casadi as ca

    from ffspace.space.formulations.planar import _planar_base_reaction

    coords = context.formulation.coords
    q, v, a = (ca.SX.sym(n, 5) for n in "qva")
    f = ca.Function("r", [q, v, a], list(_planar_base_reaction(coords, q, v, a)))
    rng = np.random.default_rng(5)
    for _ in range(5):
        qn, vn, tn = rng.uniform(-1, 1, 5), rng.uniform(-1, 1, 5), rng.uniform(-3, 3, 2)
        an = np.array(coords.forward_dynamics(qn, vn, tn)).ravel()
        w_s, w_c = coords.reaction_wrench(qn, vn, an)
        got_s, got_c = f(qn, vn, an)
        assert float(got_s) == pytest.approx(float(w_s[5]), abs=1e-9)
        assert float(got_c) == pytest.approx(float(w_c[5]), abs=1e-9)
        assert float(got_s) == pytest.approx(-tn[0], abs=1e-9)  # the shoulder torque, reversed
