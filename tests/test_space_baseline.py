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
    xdot, _law = _closed_loop(ctx.formulation.coords, ctx.servicer.ee_frame, np.array([0.615, -0.326]), None, np.array([3.0, 3.0]),
                              200.0, 170.0)
    x0 = np.concatenate([m.q[0], m.v[0]])
    ref = solve_ivp(lambda _t, x: np.array(xdot(x)).ravel(), (m.t[0], m.t[-1]), x0, method="DOP853",
                    t_eval=m.t[::100], rtol=1e-11, atol=1e-12, max_step=0.005)
    np.testing.assert_allclose(np.hstack([m.q, m.v])[::100], ref.y.T, atol=2e-6)


def test_end_effector_target_drives_the_inertial_position_there(setup):
    """With free final joints and an inertial [target], the baseline aims at the target itself.

    Before, the NaN final joints made its target NaN: the error never exceeded the settle
    tolerance, so a base spinning by ~2000 rad was reported as settled at t = 0.
    """
    from dataclasses import replace

    from ffspace.space.problem import EETarget

    p, ctx = setup
    model = ctx.servicer.model
    data = model.createData()
    q_pin = pin.neutral(model)
    q_pin[4:] = [0.3, 0.2]  # an arm pose; its tool position from a base at rest at the origin
    fid = model.getFrameId("end_effector")
    pin.framesForwardKinematics(model, data, q_pin)
    target_xy = data.oMf[fid].translation[:2].copy()
    final = {"joint_rates": dict(p.final["joint_rates"])}
    problem = replace(p, final=final, ee_target=EETarget.from_rpy(target_xy))
    result = run_baseline(load_context(problem, ctx.servicer), n_samples=801, find_settle_time=True)
    m = result.motion
    assert np.all(np.isfinite(result.ee_error)) and np.all(np.isfinite(m.q))
    # the error is the inertial one, recomputed from the sampled motion independently
    for k in (0, 400, 800):
        q_k = pin.neutral(model)
        q_k[0:2] = m.q[k, 0:2]
        q_k[2:4] = [np.cos(m.q[k, 2]), np.sin(m.q[k, 2])]
        q_k[4:] = m.q[k, 3:]
        pin.framesForwardKinematics(model, data, q_k)
        base_com = data.oMi[1].act(model.inertias[1].lever)
        # minimal coordinates put the base CM at (x, y): shift the frame by it
        p_ee = data.oMf[fid].translation[:2] - base_com[:2] + m.q[k, 0:2]
        assert result.ee_error[k] == pytest.approx(np.linalg.norm(target_xy - p_ee), abs=1e-9)
    # 3 N m moves it there, only not within tf: it settles when run on
    assert result.ee_error[0] > 0.05 and result.ee_error[-1] < 0.5 * result.ee_error[0]
    assert result.settle_time is None and result.settle_time_extended is not None


def test_a_free_final_joint_without_a_target_is_refused(setup):
    p, ctx = setup
    with pytest.raises(ValueError, match="finite"):
        simulate_transpose_jacobian(ctx.formulation.coords, "end_effector", np.zeros(5), np.zeros(5),
                                    np.array([0.1, np.nan]), np.array([3.0, 3.0]), 0.0, 4.0)
