"""Tests of ffspace.space.baseline: the transpose-Jacobian PD on the free-floating dynamics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffspace.space.baseline import simulate_transpose_jacobian
from ffspace.space import load_context, run_baseline
from ffspace.space.problem_file import load_problem
from conftest import REPO_DIR

PAPER = REPO_DIR / "problems" / "crain_ulrich.toml"


@pytest.fixture(scope="module")
def setup():
    p = load_problem(PAPER)
    return p, load_context(p)


@pytest.fixture(scope="module")
def paper_baseline(setup):
    p, ctx = setup
    return run_baseline(ctx, n_samples=801)


def test_torques_are_the_saturated_transpose_jacobian_law(setup, paper_baseline):
    """Recompute the law independently from numeric Pinocchio frame Jacobians."""
    p, ctx = setup
    m = paper_baseline.motion
    model = ctx.servicer.model
    data = model.createData()
    fid = model.getFrameId("end_effector")

    def ee_base(q_arm):
        q_pin = pin.neutral(model)
        q_pin[4:] = q_arm  # base frame at the origin, zero attitude; base CM at its origin here
        pin.framesForwardKinematics(model, data, q_pin)
        return data.oMf[fid].translation[:2].copy(), q_pin

    target, _ = ee_base(np.array([0.615, -0.326]))
    for k in range(0, len(m.t), 97):
        q_arm, qd_arm = m.q[k, 3:], m.v[k, 3:]
        p_ee, q_pin = ee_base(q_arm)
        jac = pin.computeFrameJacobian(model, data, q_pin, fid, pin.LOCAL_WORLD_ALIGNED)[:2, 3:]
        tau = jac.T @ (200.0 * (target - p_ee) - 170.0 * jac @ qd_arm)
        np.testing.assert_allclose(m.tau[k], np.clip(tau, -3.0, 3.0), atol=1e-8)
        assert paper_baseline.ee_error[k] == pytest.approx(np.linalg.norm(target - p_ee), abs=1e-10)


def test_free_floating_physics(paper_baseline):
    m = paper_baseline.motion
    # the shoulder moment the arm puts on the base is the shoulder motor torque, reversed
    np.testing.assert_allclose(m.tau_r, -m.tau[:, 0], atol=1e-10)
    # the moment about the base CM is what spins the base: I_0 times its angular acceleration
    np.testing.assert_allclose(m.tau_r_com, 183.0 * m.a[:, 2], atol=1e-9)
    # the base turns (the attitude comparison is not trivial)
    assert m.metrics()["attitude_final_rad"] > 0.02


def test_the_paper_gains_do_not_settle_by_tf_but_soon_after(setup):
    """Documented in the problem file: 1 cm is not reached by 4 s with |tau| <= 3 N m."""
    p, ctx = setup
    b = run_baseline(ctx, n_samples=401, find_settle_time=True)
    assert not b.settled and b.settle_time is None
    assert 0.005 < b.ee_error[-1] < 0.05
    assert b.settle_time_extended is not None and 4.0 < b.settle_time_extended < 6.0


def test_a_reachable_short_move_settles(setup):
    p, ctx = setup
    q0 = np.array([0.0, 0.0, 0.0, 0.53, 0.778])
    b = simulate_transpose_jacobian(ctx.formulation.coords, "end_effector", q0, np.zeros(5), np.array([0.56, 0.75]),
                                    np.array([3.0, 3.0]), 0.0, 4.0, kp=200.0, kd=170.0, n_samples=401)
    assert b.settled and b.settle_time < 4.0
    assert b.ee_error[-1] < 0.01


def test_closed_loop_integration_against_an_independent_integrator(setup, paper_baseline):
    """CVODES (the baseline's integrator) against SciPy's DOP853 on the same closed loop."""
    from scipy.integrate import solve_ivp

    from ffspace.space.baseline import _closed_loop

    p, ctx = setup
    m = paper_baseline.motion
    xdot, _law = _closed_loop(ctx.formulation.coords, ctx.servicer.ee_frame, np.array([0.615, -0.326]), np.array([3.0, 3.0]),
                              200.0, 170.0)
    x0 = np.concatenate([m.q[0], m.v[0]])
    ref = solve_ivp(lambda _t, x: np.array(xdot(x)).ravel(), (m.t[0], m.t[-1]), x0, method="DOP853",
                    t_eval=m.t[::100], rtol=1e-11, atol=1e-12, max_step=0.005)
    np.testing.assert_allclose(np.hstack([m.q, m.v])[::100], ref.y.T, atol=2e-6)
