"""Gauss pseudospectral transcription: spectral accuracy and costates (issue 3, items 2, 3, 8).

Problems with analytic optimal solutions:

* Garg, Patterson, Hager, Rao, Benson, Huntington (2010), "A unified framework for the
  numerical solution of optimal control problems using pseudospectral methods",
  Automatica 46(11), example 1: y' = 5/2 (-y + y u - u^2), y(0) = 1, maximise y(2);
  y* = 4 / (1 + 3 exp(5t/2)), u* = y*/2,
  lambda*(t) = -exp(2 ln(1 + 3 exp(5t/2)) - 5t/2) / (exp(-5) + 6 + 9 exp(5)).
* Scalar linear-quadratic regulator (e.g. Bryson & Ho 1975, ch. 5): x' = u, x(0) = 1,
  min 1/2 int_0^1 (x^2 + u^2) dt; x* = cosh(1-t)/cosh 1, u* = -lambda*,
  lambda* = sinh(1-t)/cosh 1, J* = tanh(1)/2.
"""

import numpy as np
import pytest

from ffspace.ocp import Mesh, OptimalControlProblem, solve

T_GARG = np.linspace(0.0, 2.0, 81)
Y_GARG = 4.0 / (1.0 + 3.0 * np.exp(2.5 * T_GARG))
LAM_GARG = -np.exp(2 * np.log(1 + 3 * np.exp(2.5 * T_GARG)) - 2.5 * T_GARG) / (np.exp(-5) + 6 + 9 * np.exp(5))


def garg_problem():
    # the box bounds are inactive at the solution; they keep the NLP away from
    # the unbounded directions of this Mayer problem far from the optimum
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: 2.5 * (-x + x * u - u**2), states=["y"], controls=["u"],
        mayer=lambda x0, t0, xf, tf, p: -xf, t0=0.0, tf=2.0, x0=[1.0],
        x_lb=-5, x_ub=5, u_lb=-5, u_ub=5)


def lq_problem():
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: u, states=1, controls=1,
        lagrange=lambda x, u, p, t: 0.5 * (x**2 + u**2), t0=0.0, tf=1.0, x0=[1.0])


def _garg_errors(sol):
    return (abs(sol.objective + Y_GARG[-1]) / Y_GARG[-1],
            np.abs(sol.x(T_GARG)[:, 0] - Y_GARG).max(),
            np.abs(sol.u(T_GARG)[:, 0] - Y_GARG / 2).max(),
            np.abs(sol.costate(T_GARG)[:, 0] - LAM_GARG).max())


def test_spectral_convergence_of_cost_state_control_costate():
    errors = []
    for n in (5, 10, 15, 20):
        sol = solve(garg_problem(), Mesh.uniform(1, n), verify=False)
        assert sol.success, sol.status
        errors.append(_garg_errors(sol))
    errors = np.array(errors)  # rows: n, columns: cost, state, control, costate
    # exponential convergence: every 5 extra points gain orders of magnitude
    for col in range(4):
        e = np.maximum(errors[:, col], 1e-15)
        assert e[0] > 1e-6  # the coarse mesh is visibly inaccurate (test can fail)
        assert np.all(e[1:] < e[:-1] * 1e-1) or e[-1] < 1e-11
    assert errors[-1, 0] < 1e-12 and errors[-1, 1] < 1e-10
    assert errors[-1, 2] < 1e-8 and errors[-1, 3] < 1e-9
    # and log(error) falls roughly linearly in n (spectral), not like a power law
    slope = np.diff(np.log10(np.maximum(errors[:3, 1], 1e-16)))
    assert np.all(slope < -2.0)


def test_costate_end_values_and_sign_convention():
    sol = solve(garg_problem(), Mesh.uniform(1, 20), verify=False)
    # lambda(tf) = dPhi/dy(tf) = -1, lambda(t0) from the multiplier of the initial condition mapping
    assert sol.costate(2.0)[0] == pytest.approx(-1.0, abs=1e-9)
    assert sol.costate(0.0)[0] == pytest.approx(LAM_GARG[0], rel=1e-8)
    lq = solve(lq_problem(), Mesh.uniform(1, 12), verify=False)
    t = np.linspace(0, 1, 21)
    assert np.allclose(lq.costate(t)[:, 0], np.sinh(1 - t) / np.cosh(1), atol=1e-12)
    assert lq.objective == pytest.approx(np.tanh(1) / 2, abs=1e-14)


def test_multi_interval_agrees_and_costate_is_continuous_across_intervals():
    sol = solve(garg_problem(), Mesh((0.2, 0.3, 0.5), (8, 8, 8)), verify=False)
    cost_err, x_err, u_err, lam_err = _garg_errors(sol)
    assert cost_err < 1e-9 and x_err < 1e-7 and lam_err < 1e-7
    c = sol.costate_nodes
    # end of interval k and start of interval k+1 estimate the same costate
    assert np.allclose(c["lambda_end"][:, :-1], c["lambda_start"][:, 1:], atol=1e-6)
    # states are continuous by construction (one shared variable)
    tb = 2.0 * 0.2
    assert np.allclose(sol.x(tb - 1e-12), sol.x(tb + 1e-12), atol=1e-9)


def test_static_parameter():
    # x' = u + p, x(0) = 0, x(1) = 1, min 1/2 int u^2 + 1/2 p^2: u = p = 1/2, J = 1/4
    pr = OptimalControlProblem(dynamics=lambda x, u, p, t: u + p, states=1, controls=1, parameters=["p"],
                               lagrange=lambda x, u, p, t: 0.5 * u**2,
                               mayer=lambda x0, t0, xf, tf, p: 0.5 * p**2, x0=[0.0], xf=[1.0])
    sol = solve(pr, Mesh.uniform(1, 4))
    assert sol.optimal
    assert sol.p[0] == pytest.approx(0.5, abs=1e-10)
    assert sol.objective == pytest.approx(0.25, abs=1e-12)


def test_path_constraint_multiplier():
    # x' = u, min -x(1), path u <= 1: u = 1; dH/du = lambda + mu = 0 with lambda = -1, so mu = 1
    pr = OptimalControlProblem(dynamics=lambda x, u, p, t: u, states=1, controls=1,
                               mayer=lambda x0, t0, xf, tf, p: -xf, x0=[0.0],
                               path=lambda x, u, p, t: u, path_lb=-10.0, path_ub=1.0)
    sol = solve(pr, Mesh.uniform(2, 5))
    assert sol.optimal
    t = np.linspace(0, 1, 11)
    assert np.allclose(sol.u(t), 1.0, atol=1e-8)
    assert np.allclose(sol.path_multipliers(t), 1.0, atol=1e-6)
    assert np.allclose(sol.costate(t), -1.0, atol=1e-6)


def test_time_varying_dynamics_and_nonzero_t0():
    # x' = t u on [1, 2], x(1) = 0, x(2) = 1, min 1/2 int u^2: u = c t, c = 1 / int t^2 = 3/7,
    # J = c^2/2 int t^2 dt = 3/14
    pr = OptimalControlProblem(dynamics=lambda x, u, p, t: t * u, states=1, controls=1,
                               lagrange=lambda x, u, p, t: 0.5 * u**2, t0=1.0, tf=2.0,
                               x0=[0.0], xf=[1.0])
    sol = solve(pr, Mesh.uniform(1, 6))
    assert sol.optimal
    assert sol.objective == pytest.approx(3 / 14, abs=1e-12)
    assert sol.u(1.5)[0] == pytest.approx(1.5 * 3 / 7, abs=1e-10)


def test_boundary_inequality_and_mayer_on_initial_state():
    # free x(0) with b = x0 >= 0.5 and cost (x0)^2 + int u^2 / 2; x' = u, x(1) = 0
    # optimum: x0 = 0.5 (the inequality is active)
    pr = OptimalControlProblem(dynamics=lambda x, u, p, t: u, states=1, controls=1,
                               lagrange=lambda x, u, p, t: 0.5 * u**2,
                               mayer=lambda x0, t0, xf, tf, p: x0**2, xf=[0.0],
                               boundary=lambda x0, t0, xf, tf, p: x0, boundary_lb=0.5, boundary_ub=np.inf)
    sol = solve(pr, Mesh.uniform(1, 4))
    assert sol.optimal
    assert sol.x(0.0)[0] == pytest.approx(0.5, abs=1e-7)  # IPOPT relaxes bounds by ~1e-8
    assert sol.objective == pytest.approx(0.25 + 0.125, abs=1e-7)


def test_warm_multipliers_invert_the_costate_mapping():
    # multipliers rebuilt from a solution's costates on its own mesh are the solver's own

    from ffspace.ocp.solvers import make_solver
    from ffspace.ocp.transcription import Transcription

    pr = lq_problem()
    mesh = Mesh.uniform(3, 6)
    sol = solve(pr, mesh, verify=False)
    tr = Transcription(pr, mesh, sol.nodes)
    nlp = dict(tr.nlp)
    nlp["derivatives"] = tr.derivatives
    fn = make_solver("ipopt", nlp)
    lbz, ubz = tr.bounds_scaled()
    res = fn(x0=tr.z0, lbx=lbz, ubx=ubz, lbg=tr.lbg, ubg=tr.ubg)
    lam_solver = np.array(res["lam_g"]).ravel()
    lam_warm, lam_x = tr.warm_multipliers(sol)
    assert np.abs(lam_solver).max() > 1e-2
    # the costate is continuous at the breaks only up to the discretisation error
    np.testing.assert_allclose(lam_warm, lam_solver, atol=1e-6 * np.abs(lam_solver).max())
    # x(0) is fixed: its bound multiplier is what stationarity leaves there
    np.testing.assert_allclose(lam_x[0], float(res["lam_x"][0]), rtol=1e-6)
    assert np.all(lam_x[1:-2] == 0.0)  # no other variable is at a bound


def test_bound_end_controls_keeps_the_extrapolated_controls_at_t0_and_tf_in_their_box():
    import casadi as ca

    from ffspace.ocp import Mesh, OptimalControlProblem
    from ffspace.ocp.guess import guess_nodes
    from ffspace.ocp.solving import _solve_mesh
    from ffspace.ocp.transcription import Transcription, end_controls_outside

    # minimum time to rest with |u| <= 1: bang-bang, the control at its bound at both ends, where
    # a 6-point polynomial through a switch overshoots when extrapolated past the outermost LG points
    problem = OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], u[0]), states=["x", "v"], controls=["u"],
        mayer=lambda x0, t0, xf, tf, p: tf, t0=0.0, tf=(0.1, 10.0),
        x0=[1.0, 0.5], xf=[0.0, 0.0], u_lb=-1.0, u_ub=1.0)
    mesh = Mesh.uniform(1, 6)
    nodes0, _ = guess_nodes(problem, mesh, None)
    plain = _solve_mesh(problem, mesh, nodes0, "ipopt", "auto", None, "auto", "auto", False)
    assert plain.success and end_controls_outside(problem, mesh, plain.nodes.U)
    bounded = _solve_mesh(problem, mesh, nodes0, "ipopt", "auto", None, "auto", "auto", False,
                          bound_end_controls=True)
    assert bounded.success and not end_controls_outside(problem, mesh, bounded.nodes.U, tol=1e-7)
    # two linear rows (u at t0 and at tf), and the structured Jacobian is CasADi's
    tr = Transcription(problem, mesh, nodes0, bound_end_controls=True)
    assert tr.rows["control_ends"] == 2
    z = tr.z0 + 0.01 * np.random.default_rng(0).standard_normal(tr.nz)
    exact = np.array(ca.Function("j", [tr.nlp["x"]], [ca.jacobian(tr.nlp["g"], tr.nlp["x"])])(z))
    assert np.allclose(np.array(tr.derivatives.jac_g(z, [])[1]), exact, rtol=0, atol=1e-12)
    assert Transcription(problem, mesh, nodes0).rows["control_ends"] == 0
