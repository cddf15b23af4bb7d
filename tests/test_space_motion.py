"""Tests of ffspace.space.motion: metrics and the dynamics' quantities of a sampled motion."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffspace.space.motion import PlanarMotion, evaluate_motion, trapezoid
from ffspace.space.objectives import parse_objective
from ffspace.space import load_context
from ffspace.space.problem_file import load_problem
from conftest import REPO_DIR


def test_trapezoid_and_metrics_on_an_analytic_motion():
    t = np.linspace(0.0, 2.0, 2001)
    n = t.size
    q = np.zeros((n, 5))
    q[:, 2] = 0.1 * np.sin(np.pi * t)  # attitude: peak 0.1 at t = 0.5, back to 0 at t = 2
    v = np.zeros((n, 5))
    v[:, 2] = 0.1 * np.pi * np.cos(np.pi * t)
    tau = np.column_stack([np.ones(n), 2 * np.ones(n)])
    m = PlanarMotion(t=t, q=q, v=v, tau=tau, a=np.zeros((n, 5)), tau_r=-tau[:, 0], tau_r_com=t,
                      ee_xy=np.zeros((n, 2)), label="x")
    met = m.metrics()
    assert met["integral_tau_r_sq"] == pytest.approx(2.0)
    assert met["integral_tau_r_com_sq"] == pytest.approx(8.0 / 3.0, rel=1e-6)
    assert met["integral_effort"] == pytest.approx(10.0)
    assert met["integral_omega_sq"] == pytest.approx(0.01 * np.pi**2, rel=1e-6)
    assert met["attitude_max_abs_rad"] == pytest.approx(0.1, rel=1e-6)
    assert met["attitude_final_rad"] == pytest.approx(0.0, abs=1e-12)
    spec = parse_objective("shoulder + 0.5*effort + 3*attitude_final")
    assert m.objective_value(spec) == pytest.approx(2.0 + 5.0)
    assert trapezoid(np.ones(3), np.array([0.0, 1.0, 3.0])) == 3.0


def test_reaction_moments_against_numeric_pinocchio_rnea():
    p = load_problem(REPO_DIR / "problems" / "crain_ulrich.toml")
    ctx = load_context(p)
    model = ctx.servicer.model
    data = model.createData()
    rng = np.random.default_rng(1)
    n = 7
    q = rng.uniform(-1, 1, (n, 5))
    v = rng.uniform(-0.5, 0.5, (n, 5))
    tau = rng.uniform(-3, 3, (n, 2))
    m = evaluate_motion(ctx.formulation.coords, "end_effector", np.arange(n, dtype=float), q, v, tau)
    shoulder = model.getJointId("shoulder")
    for k in range(n):
        q_pin, v_pin = ctx.formulation.coords.to_pinocchio(q[k], m.v[k])
        tau_full = np.concatenate([np.zeros(3), tau[k]])
        a_pin = pin.aba(model, data, q_pin, v_pin, tau_full)
        pin.rnea(model, data, q_pin, v_pin, a_pin)
        # force transmitted from the base into link 1, in the shoulder frame; the arm
        # pushes back on the base with the opposite wrench
        f_shoulder = data.f[shoulder]
        assert m.tau_r[k] == pytest.approx(-f_shoulder.angular[2], abs=1e-9)
        # same wrench moved to the base CM (base frame axes; the shoulder is at b_0 = 0.5 m on x)
        f_base = data.liMi[shoulder].act(f_shoulder)  # frame of joint 1 -> base frame
        assert m.tau_r_com[k] == pytest.approx(-f_base.angular[2], abs=1e-9)
        pin.framesForwardKinematics(model, data, q_pin)
        np.testing.assert_allclose(m.ee_xy[k], data.oMf[model.getFrameId("end_effector")].translation[:2],
                                   atol=1e-12)

