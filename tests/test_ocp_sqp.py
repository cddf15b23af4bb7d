"""ffspace's own SQP on ProxQP (issue 14): same optima and costates as IPOPT, honest failures.

Problems with known solutions:

* LQ: x' = u, J = 1/2 int (x^2 + u^2), x(0) = 1, tf = 1: J* = tanh(1)/2.
* Garg et al. 2010 (Automatica 46(11)): y(2) = 4 / (1 + 3 e^5).
* Bryson & Ho (1975, §3.11) state-constrained double integrator, x <= l = 1/9: J* = 4 / (9 l).
* Minimum-time double integrator, |u| <= 1, free tf (Bryson & Ho 1975, §7.3).
"""

import casadi as ca
import numpy as np
import pytest

from ffspace.errors import SolverError
from ffspace.ocp import Mesh, OptimalControlProblem, solve
from ffspace.ocp.solvers import available_solvers, make_solver, solver_outcome, _snopt_loads
from ffspace.ocp.sqp import SQP_DEFAULTS, ProxqpSQP
from ffspace.ocp.guess import guess_nodes
from ffspace.ocp.transcription import Transcription

X0, V0 = 1.0, 0.5
TF_MIN = V0 + 2 * np.sqrt(V0**2 / 2 + X0)
L_BH = 1 / 9


def _lq():
    return OptimalControlProblem(dynamics=lambda x, u, p, t: u, states=1, controls=1,
                                 lagrange=lambda x, u, p, t: 0.5 * (x**2 + u**2), x0=[1.0])


def _garg():
    return OptimalControlProblem(dynamics=lambda x, u, p, t: 2.5 * (-x + x * u - u**2), states=1,
                                 controls=1, mayer=lambda x0, t0, xf, tf, p: -xf, tf=2.0, x0=[1.0],
                                 x_lb=-5, x_ub=5, u_lb=-5, u_ub=5)


def _bryson_ho():
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], u[0]), states=["x", "v"], controls=["u"],
        lagrange=lambda x, u, p, t: 0.5 * u[0] ** 2, t0=0.0, tf=1.0,
        x0=[0.0, 1.0], xf=[0.0, -1.0], x_ub=[L_BH, np.inf])


def _min_time():
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], u[0]), states=["x", "v"], controls=["u"],
        mayer=lambda x0, t0, xf, tf, p: tf, t0=0.0, tf=(0.1, 10.0),
        x0=[X0, V0], xf=[0.0, 0.0], u_lb=-1.0, u_ub=1.0)


def _pendulum():
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], -ca.sin(x[0]) + u[0]), states=["th", "om"],
        controls=["tau"], lagrange=lambda x, u, p, t: 0.5 * u[0] ** 2, tf=3.0, x0=[0, 0], xf=[1.0, 0],
        path=lambda x, u, p, t: x[1], path_ub=1.0, path_lb=-1.0)


def _agree(a, b, x_tol, lam_tol):
    t = np.linspace(a.t0, a.tf, 21)
    assert np.allclose(a.x(t), b.x(t), atol=x_tol)
    # the SQP's multipliers follow IPOPT's sign convention: the costates agree
    assert np.allclose(a.costate(t), b.costate(t), atol=lam_tol)


def test_sqp_proxqp_is_the_own_sqp_and_the_casadi_one_is_kept():
    assert {"sqp-proxqp", "sqpmethod-proxqp"} <= set(available_solvers())
    sol = solve(_lq(), Mesh.uniform(1, 8), solver="sqp-proxqp", verify=False)
    assert sol.stats["n_qp"] >= sol.iterations >= 1
    assert "t_qp" in sol.stats and sol.stats["qp_size"]["n"] == sol.mesh_history[-1].n_variables


@pytest.mark.parametrize("make, exact", [(_lq, np.tanh(1) / 2), (_garg, -4 / (1 + 3 * np.exp(5)))])
def test_analytic_optimum_and_costates_as_ipopt(make, exact):
    a = solve(make(), Mesh.uniform(1, 12), solver="ipopt")
    b = solve(make(), Mesh.uniform(1, 12), solver="sqp-proxqp")
    assert a.optimal and b.optimal, (a.status, b.status)
    assert b.objective == pytest.approx(exact, abs=1e-8)
    assert b.objective == pytest.approx(a.objective, abs=1e-9)
    _agree(a, b, 1e-7, 1e-6)


def test_lq_is_one_newton_step():
    # a linear-quadratic NLP: the exact-Hessian QP is the problem itself
    sol = solve(_lq(), Mesh.uniform(1, 10), solver="sqp-proxqp", verify=False)
    assert sol.success and sol.iterations <= 2
    assert sol.objective == pytest.approx(np.tanh(1) / 2, abs=1e-10)


def test_state_constrained_bryson_ho_with_refinement():
    from ffspace.ocp import MeshRefinement

    a = solve(_bryson_ho(), refine=MeshRefinement(tol=1e-6, max_iterations=6), solver="ipopt")
    b = solve(_bryson_ho(), refine=MeshRefinement(tol=1e-6, max_iterations=6), solver="sqp-proxqp")
    assert b.success, b.status
    assert b.objective == pytest.approx(4 / (9 * L_BH), rel=1e-4)
    assert b.objective == pytest.approx(a.objective, rel=1e-7)
    assert len(b.mesh_history) == len(a.mesh_history)


def test_free_final_time_bang_bang():
    # from the default guess (tf mid-box) the first SQP step runs to tf = 0.1,
    # where the linearised boundary conditions cannot be met; a guess of the
    # right order is needed (docs/explanation/gpm.md, SQP limitations)
    mesh = Mesh.uniform(4, 8)
    a = solve(_min_time(), mesh, solver="ipopt", verify=False)
    b = solve(_min_time(), mesh, solver="sqp-proxqp", verify=False, guess={"tf": 3.0})
    assert a.success and b.success, (a.status, b.status)
    assert b.tf == pytest.approx(a.tf, abs=1e-7)  # IPOPT stops at tol 1e-10, relative
    assert b.tf == pytest.approx(TF_MIN, abs=1e-2)  # a coarse mesh over a switch


def test_path_constrained_pendulum_multipliers():
    mesh = Mesh.uniform(2, 12)
    a = solve(_pendulum(), mesh, solver="ipopt")
    b = solve(_pendulum(), mesh, solver="sqp-proxqp")
    assert a.optimal and b.optimal, (a.status, b.status)
    assert b.objective == pytest.approx(a.objective, rel=1e-8)
    _agree(a, b, 1e-7, 1e-5)
    t = np.linspace(a.t0, a.tf, 21)
    assert np.allclose(a.path_multipliers(t), b.path_multipliers(t), atol=1e-5)


def test_casadi_derivatives_give_the_same_answer():
    mesh = Mesh.uniform(2, 8)
    a = solve(_garg(), mesh, solver="sqp-proxqp", verify=False, derivatives="structured")
    b = solve(_garg(), mesh, solver="sqp-proxqp", verify=False, derivatives="casadi")
    assert a.success and b.success
    assert a.objective == pytest.approx(b.objective, abs=1e-10)


def test_iteration_limit_is_reported_with_violations_never_optimal():
    sol = solve(_pendulum(), Mesh.uniform(2, 12), solver="sqp-proxqp", solver_options={"max_iter": 1})
    assert not sol.success and not sol.optimal
    assert sol.status == "Maximum_Iterations_Exceeded"
    assert sol.iterations == 1
    assert sol.violations, "the last iterate's violated constraints are named"
    assert {"constraint", "violation"} <= set(sol.violations[0])


def test_stall_is_reported_not_success():
    # a line search that may not shorten the step at all: the first step that
    # the merit function rejects ends the solve as a stall
    sol = solve(_garg(), Mesh.uniform(1, 12), solver="sqp-proxqp", verify=False,
                solver_options={"min_step": 0.9, "soc": False, "short_step_retries": 0,
                                "acceptable_tol_pr": 0.0})
    assert not sol.success
    assert sol.status.startswith("Stalled")


def test_unknown_option_is_named():
    with pytest.raises(SolverError, match="unknown option.*'hessian_approximation'"):
        solve(_lq(), Mesh.uniform(1, 6), solver="sqp-proxqp", solver_options={"hessian_approximation": "exact"})


def test_bad_objective_scale_is_named():
    with pytest.raises(SolverError, match="objective_scale.*'big'"):
        solve(_lq(), Mesh.uniform(1, 6), solver="sqp-proxqp", solver_options={"objective_scale": "big"})
    with pytest.raises(SolverError, match="objective_scale"):
        solve(_lq(), Mesh.uniform(1, 6), solver="sqp-proxqp", solver_options={"objective_scale": -1.0})


def _transcription(problem, mesh):
    tr = Transcription(problem, mesh, guess_nodes(problem, mesh, None)[0])
    nlp = dict(tr.nlp, expand=tr.expand, derivatives=tr.derivatives)
    return tr, nlp


def test_warm_start_from_own_solution_and_structure_reuse():
    tr, nlp = _transcription(_pendulum(), Mesh.uniform(2, 10))
    fn = make_solver("sqp-proxqp", nlp)
    assert isinstance(fn, ProxqpSQP)
    lbz, ubz = tr.bounds_scaled()
    args = dict(lbx=lbz, ubx=ubz, lbg=tr.lbg, ubg=tr.ubg)
    res = fn(x0=tr.z0, lam_g0=np.zeros(tr.n_constraints), **args)
    first = fn.stats()
    structure = fn._structure
    assert solver_outcome(fn) == (True, "Solve_Succeeded", first["iter_count"])
    again = fn(x0=res["x"], lam_g0=res["lam_g"], lam_x0=res["lam_x"], **args)
    # the QP pattern is set once per NLP: a second call reuses it
    assert fn._structure is structure
    assert fn.stats()["success"] and fn.stats()["iter_count"] <= 1 < first["iter_count"]
    assert float(again["f"]) == pytest.approx(float(res["f"]), abs=1e-12)


def test_resolve_with_a_moved_target_keeps_the_qp_and_matches_a_fresh_solve():
    # a sweep: only the value of a fixed variable changes, the QP's pattern
    # (and ProxQP's instance) stays; the answer is the fresh solve's
    problem = _pendulum()
    tr, nlp = _transcription(problem, Mesh.uniform(2, 10))
    fn = make_solver("sqp-proxqp", nlp)
    lbz, ubz = tr.bounds_scaled()
    res = fn(x0=tr.z0, lbx=lbz, ubx=ubz, lbg=tr.lbg, ubg=tr.ubg)
    structure = fn._structure
    i_end = (tr.layout.n_points - 1) * problem.nx  # th(tf) in z
    lbz, ubz = lbz.copy(), ubz.copy()
    lbz[i_end] = ubz[i_end] = (1.05 - tr.z_shift[i_end]) / tr.z_scale[i_end]
    args = dict(lbx=lbz, ubx=ubz, lbg=tr.lbg, ubg=tr.ubg)
    warm = fn(x0=res["x"], lam_g0=res["lam_g"], lam_x0=res["lam_x"], **args)
    assert fn._structure is structure
    assert fn.stats()["success"]
    fresh_fn = make_solver("sqp-proxqp", nlp)
    fresh = fresh_fn(x0=tr.z0, **args)
    assert fresh_fn.stats()["success"]
    assert float(warm["f"]) == pytest.approx(float(fresh["f"]), rel=1e-9)
    assert float(warm["f"]) != pytest.approx(float(res["f"]), rel=1e-3)  # the target did move
    # the fixed variables' multipliers (from stationarity) are the fresh solve's too
    assert np.allclose(np.array(warm["lam_x"]), np.array(fresh["lam_x"]), atol=1e-6)


def test_inertia_test_tells_convex_on_the_null_space_from_indefinite():
    import scipy.sparse

    from ffspace.ocp.sqp import _inertia_ok

    H = scipy.sparse.csc_matrix(np.diag([1.0, -1.0]))
    # curvature -1 along x2: convex once x2 is held by a constraint row, not when x1 is
    assert _inertia_ok(H, scipy.sparse.csr_matrix([[0.0, 1.0]]), 1e-7)
    assert not _inertia_ok(H, scipy.sparse.csr_matrix([[1.0, 0.0]]), 1e-7)
    assert not _inertia_ok(H, None, 1e-7)
    # a singular Hessian (zero curvature along an unconstrained variable) is not definite
    assert not _inertia_ok(scipy.sparse.csc_matrix(np.diag([1.0, 0.0])), None, 1e-7)
    assert _inertia_ok(scipy.sparse.csc_matrix(np.diag([1.0, 0.0])), scipy.sparse.csr_matrix([[1.0, 1.0]]), 1e-7)


def test_result_signature_matches_a_casadi_solver():
    tr, nlp = _transcription(_lq(), Mesh.uniform(1, 6))
    fn = make_solver("sqp-proxqp", dict(nlp))
    ref = make_solver("ipopt", dict(nlp))
    lbz, ubz = tr.bounds_scaled()
    args = dict(x0=tr.z0, lbx=lbz, ubx=ubz, lbg=tr.lbg, ubg=tr.ubg)
    a, b = ref(**args), fn(**args)
    for key in ("x", "f", "g", "lam_x", "lam_g"):
        assert isinstance(b[key], ca.DM) and b[key].shape == a[key].shape
        assert np.allclose(np.array(b[key]), np.array(a[key]), atol=1e-7), key


def test_defaults_are_documented_options():
    # every default is an option the user may set, and nothing else is accepted
    assert set(SQP_DEFAULTS) >= {"max_iter", "tol_pr", "tol_du", "qp_eps_abs", "soc"}


@pytest.mark.skipif(not _snopt_loads(), reason="SNOPT not installed: CasADi's plugin libcasadi_nlpsol_snopt.so "
                    "needs the user's libsnopt7.so (SNOPT 7 C interface) on the dynamic linker's path")
def test_snopt_when_the_library_is_present():
    sol = solve(_lq(), Mesh.uniform(1, 12), solver="snopt")
    assert sol.optimal
    assert sol.objective == pytest.approx(np.tanh(1) / 2, abs=1e-8)


def test_paper_attitude_objective_reaches_ipopts_optimum_on_the_first_mesh():
    # J ~ 1e-3 against absolute tolerances and regularisation: without the
    # objective scaling the SQP crawled 149 iterations and stopped at an
    # "acceptable" point 4e-4 (relative) above IPOPT's optimum
    from pathlib import Path

    from ffspace.space import load_problem
    from ffspace.space import solve as solve_space

    paper = Path(__file__).resolve().parents[1] / "problems" / "crain_ulrich.toml"
    problem = load_problem(paper, objective="attitude").with_solver(max_mesh_iterations=0)
    a = solve_space(problem.with_solver(nlp_solver="ipopt")).solution
    b = solve_space(problem.with_solver(nlp_solver="sqp-proxqp")).solution
    assert a.success and b.success, (a.status, b.status)
    assert b.stats["objective_scale"] > 100.0  # scaled up from J ~ 1e-3
    assert b.iterations <= 30
    assert b.objective == pytest.approx(a.objective, rel=2e-6)
