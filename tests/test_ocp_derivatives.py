"""Structured NLP derivatives (ffspace.ocp._derivatives) against CasADi's AD of the whole NLP."""

import casadi as ca
import numpy as np
import pytest

from ffspace.errors import ChoiceError
from ffspace.ocp import Mesh, OptimalControlProblem, solve
from ffspace.ocp._derivatives import node_functions
from ffspace.ocp.guess import guess_nodes
from ffspace.ocp.transcription import Transcription


def _generic(sym_kind="callable"):
    """Free times, a parameter, path and boundary constraints, t-dependent costs: every term."""
    def dyn(x, u, p, t):
        return ca.vertcat(x[1], p[0] * u[0] * ca.sin(x[0]) + t * x[1] ** 2 - u[1] * x[0])

    if sym_kind == "mx":  # a non-SX user function takes the MX route
        x, u, p, t = ca.MX.sym("x", 2), ca.MX.sym("u", 2), ca.MX.sym("p", 1), ca.MX.sym("t")
        dynamics = ca.Function("dyn", [x, u, p, t], [dyn(x, u, p, t)])
    else:
        dynamics = dyn
    return OptimalControlProblem(
        dynamics=dynamics, states=2, controls=2, parameters=1,
        lagrange=lambda x, u, p, t: u[0] ** 2 * x[0] + ca.cos(t * x[1]) * p[0] + u[1] ** 4,
        mayer=lambda x0, t0, xf, tf, p: tf * xf[0] ** 2 + p[0] * x0[1] * t0,
        path=lambda x, u, p, t: ca.vertcat(x[0] * u[0], ca.exp(x[1] * p[0]) + t), path_ub=[10, 20],
        boundary=lambda x0, t0, xf, tf, p: ca.vertcat(xf[0] * xf[1] - p[0], x0[0] + tf ** 2),
        t0=(0, 1), tf=(1, 5), p_lb=0.5, p_ub=2, x0=[0.2, None])


def _mayer_only():
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: 2.5 * (-x + x * u - u ** 2), states=1, controls=1,
        mayer=lambda x0, t0, xf, tf, p: -xf, tf=2.0, x0=[1.0], x_lb=-5, x_ub=5, u_lb=-5, u_ub=5)


def _reference(tr):
    x = tr.nlp["x"]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", tr.n_constraints)
    lag = lam_f * tr.nlp["f"] + ca.dot(lam_g, tr.nlp["g"])
    return ca.Function("reference", [x, lam_f, lam_g],
                       [ca.gradient(tr.nlp["f"], x), ca.jacobian(tr.nlp["g"], x), ca.hessian(lag, x)[0]])


@pytest.mark.parametrize("make, mesh", [
    (_generic, Mesh([0.3, 0.7], [3, 5])),
    (lambda: _generic("mx"), Mesh.uniform(2, 4)),
    (_mayer_only, Mesh.uniform(3, 4)),
])
@pytest.mark.parametrize("mode_penalty", [0.0, 2.0])
def test_assembled_derivatives_equal_casadi_ad(make, mesh, mode_penalty):
    pr = make()
    nodes, _ = guess_nodes(pr, mesh, None)
    tr = Transcription(pr, mesh, nodes, mode_penalty=mode_penalty)
    assert (tr.penalty_Q is None) == (mode_penalty == 0.0)
    d = tr.derivatives
    rng = np.random.default_rng(1)
    z = tr.z0 + 0.3 * rng.standard_normal(tr.nz)
    lam_f, lam_g = 0.7, rng.standard_normal(tr.n_constraints)
    grad_ref, jac_ref, hess_ref = (np.array(ca.densify(a)) for a in _reference(tr)(z, lam_f, lam_g))
    f, grad = d.grad_f(z, [])
    g, jac = d.jac_g(z, [])
    hess_triu = np.array(ca.densify(d.hess_lag_triu(z, [], lam_f, lam_g)))
    hess_full = np.array(ca.densify(d.hess_lag_full(z, [], lam_f, lam_g)))
    nlp = ca.Function("nlp", [tr.nlp["x"]], [tr.nlp["f"], tr.nlp["g"]])(z)
    assert float(f) == pytest.approx(float(nlp[0]), rel=1e-14)
    np.testing.assert_allclose(np.array(g).ravel(), np.array(nlp[1]).ravel(), rtol=1e-14, atol=1e-14)
    scale = max(1.0, np.abs(hess_ref).max())
    assert np.abs(hess_ref).max() > 1e-3  # a non-trivial Hessian (the test can fail)
    np.testing.assert_allclose(np.array(grad).ravel(), grad_ref.ravel(), atol=1e-10 * max(1, np.abs(grad_ref).max()))
    np.testing.assert_allclose(np.array(ca.densify(jac)), jac_ref, atol=1e-10 * max(1, np.abs(jac_ref).max()))
    np.testing.assert_allclose(hess_triu, np.triu(hess_ref), atol=1e-10 * scale)
    np.testing.assert_allclose(hess_full, hess_ref, atol=1e-10 * scale)
    # the declared upper triangle is what IPOPT requires
    assert d.hess_lag_triu.sparsity_out(0).is_triu()
    assert d.hess_lag_full.sparsity_out(0).is_symmetric()


def _free_time_rocket():
    """Min tf + effort, x'' = p u with a free gain p, a speed limit and an end boundary."""
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], p[0] * u[0]), states=2, controls=1, parameters=1,
        lagrange=lambda x, u, p, t: 0.1 * u[0] ** 2, mayer=lambda x0, t0, xf, tf, p: tf + (p[0] - 0.7) ** 2,
        path=lambda x, u, p, t: x[1] ** 2, path_ub=[0.36],
        boundary=lambda x0, t0, xf, tf, p: ca.vertcat(xf[0] - 1.0, xf[1]),
        tf=(0.1, 10.0), x0=[0.0, 0.0], u_lb=-1, u_ub=1, p_lb=0.5, p_ub=1.0)


def test_structured_solve_matches_casadi_derivatives():
    pr = _free_time_rocket()
    mesh = Mesh.uniform(3, 5)
    a = solve(pr, mesh, verify=False, derivatives="structured")
    b = solve(pr, mesh, verify=False, derivatives="casadi")
    assert a.success and b.success
    assert a.objective == pytest.approx(b.objective, rel=1e-9)
    t = np.linspace(a.t0, a.tf, 17)
    np.testing.assert_allclose(a.x(t), b.x(t), atol=1e-7)


def test_sqp_exact_hessian_uses_full_matrix():
    pr = OptimalControlProblem(dynamics=lambda x, u, p, t: u, states=1, controls=1,
                               lagrange=lambda x, u, p, t: 0.5 * (x ** 2 + u ** 2), tf=1.0, x0=[1.0])
    sol = solve(pr, Mesh.uniform(1, 8), solver="sqpmethod-proxqp", verify=False,
                solver_options={"hessian_approximation": "exact"})
    assert sol.success
    assert sol.objective == pytest.approx(0.5 * np.tanh(1.0), rel=1e-8)


def test_node_functions_built_once_per_problem():
    pr = _mayer_only()
    trs = [Transcription(pr, m, guess_nodes(pr, m, None)[0]) for m in (Mesh.uniform(2, 3), Mesh.uniform(4, 6))]
    assert trs[0].derivatives.node is trs[1].derivatives.node is node_functions(pr)
    assert node_functions(_mayer_only()) is not node_functions(pr)


def test_unknown_derivatives_choice():
    pr = _mayer_only()
    with pytest.raises(ChoiceError, match="derivatives"):
        solve(pr, Mesh.uniform(1, 4), derivatives="finite-differences")


def test_mode_penalty_is_the_top_legendre_mode_of_each_state_and_is_left_out_of_the_objective():
    pr = _free_time_rocket()
    mesh = Mesh([0.4, 0.6], [4, 6])
    nodes, _ = guess_nodes(pr, mesh, None)
    rho = 3.0
    tr = Transcription(pr, mesh, nodes, mode_penalty=rho)
    plain = Transcription(pr, mesh, nodes)
    rng = np.random.default_rng(4)
    z = tr.z0 + 0.2 * rng.standard_normal(tr.nz)
    X = tr.unpack(z).X
    # independently: fit each interval's state polynomial in the Legendre basis, take the top coefficient
    j_guess = float(ca.Function("f", [plain.nlp["x"]], [plain.nlp["f"]])(plain.z0)) * plain.obj_scale
    expected = 0.0
    for k, g in enumerate(tr.layout.gm):
        values = X[:, tr.layout.start[k]:tr.layout.start[k] + g.n + 1]
        for i in range(pr.nx):
            coef = np.polynomial.legendre.legfit(g.support, values[i], g.n)
            expected += (coef[-1] / tr.x_scale[i]) ** 2
    expected *= rho * abs(j_guess)
    assert expected > 1e-3  # a perturbed guess has high modes: the check can fail
    assert tr.penalty_value(z) == pytest.approx(expected, rel=1e-9)
    f_pen = float(ca.Function("f", [tr.nlp["x"]], [tr.nlp["f"]])(z)) * tr.obj_scale
    f_plain = float(ca.Function("f", [plain.nlp["x"]], [plain.nlp["f"]])(z)) * plain.obj_scale
    assert f_pen - tr.penalty_value(z) == pytest.approx(f_plain, rel=1e-12)


def test_mode_penalty_vanishes_with_the_mesh():
    """On a resolved optimum the penalty moves the objective by far less than the tolerance."""
    from ffspace.ocp import MeshRefinement

    pr = _free_time_rocket()
    plain = solve(pr, Mesh.uniform(3, 5), refine=MeshRefinement())
    penalised = solve(pr, Mesh.uniform(3, 5), refine=MeshRefinement(mode_penalty=1.0))
    assert plain.verification.verified and penalised.verification.verified
    assert penalised.objective == pytest.approx(plain.objective, rel=1e-7)
    assert penalised.tf == pytest.approx(plain.tf, rel=1e-6)


def test_mode_penalty_must_be_nonnegative():
    from ffspace.errors import ProblemDefinitionError
    from ffspace.ocp import MeshRefinement

    with pytest.raises(ProblemDefinitionError, match="mode_penalty"):
        MeshRefinement(mode_penalty=-1.0)
