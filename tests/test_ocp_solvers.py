"""Solver back ends: registry, IPOPT and sqpmethod + ProxQP agreement (issue 3, item 5)."""

import numpy as np
import pytest

from ffspace.errors import ChoiceError
from ffspace.ocp import Mesh, OptimalControlProblem, available_solvers, solve
from ffspace.ocp.solvers import SOLVERS, _snopt_loads


def _lq():
    return OptimalControlProblem(dynamics=lambda x, u, p, t: u, states=1, controls=1,
                                 lagrange=lambda x, u, p, t: 0.5 * (x**2 + u**2), x0=[1.0])


def _garg():
    # Garg et al. 2010 (Automatica 46(11)) example; analytic y(2) = 4 / (1 + 3 e^5)
    return OptimalControlProblem(dynamics=lambda x, u, p, t: 2.5 * (-x + x * u - u**2), states=1,
                                 controls=1, mayer=lambda x0, t0, xf, tf, p: -xf, tf=2.0, x0=[1.0],
                                 x_lb=-5, x_ub=5, u_lb=-5, u_ub=5)


def test_registry_and_unknown_solver_lists_choices():
    assert {"ipopt", "sqp-proxqp", "snopt"} <= set(SOLVERS)
    names = available_solvers()
    assert names[:2] == ["ipopt", "sqp-proxqp"]
    assert ("snopt" in names) == _snopt_loads()
    with pytest.raises(ChoiceError, match="unknown solver 'knitro'; valid choices: 'ipopt', 'sqp-proxqp'"):
        solve(_lq(), solver="knitro")


@pytest.mark.skipif(_snopt_loads(), reason="SNOPT's library is present here: the missing-library message cannot show")
def test_snopt_without_its_library_says_what_is_missing():
    from ffspace.errors import SolverError

    with pytest.raises(SolverError, match=r"'snopt' needs SNOPT 7 as a shared library, libsnopt7\.so.*LD_LIBRARY_PATH"):
        solve(_lq(), solver="snopt")


@pytest.mark.parametrize("make, exact", [(_lq, np.tanh(1) / 2), (_garg, -4 / (1 + 3 * np.exp(5)))])
def test_sqp_proxqp_converges_and_agrees_with_ipopt(make, exact):
    a = solve(make(), Mesh.uniform(1, 12), solver="ipopt")
    b = solve(make(), Mesh.uniform(1, 12), solver="sqp-proxqp")
    assert a.optimal and b.optimal, (a.status, b.status)
    assert b.objective == pytest.approx(a.objective, abs=1e-9)
    assert b.objective == pytest.approx(exact, abs=1e-8)
    t = np.linspace(a.t0, a.tf, 15)
    assert np.allclose(a.x(t), b.x(t), atol=1e-7)
    # multipliers follow one convention (CasADi's), so costates agree as well
    assert np.allclose(a.costate(t), b.costate(t), atol=1e-6)


def test_sqp_exact_hessian_option():
    sol = solve(_lq(), Mesh.uniform(1, 10), solver="sqpmethod-proxqp",
                solver_options={"hessian_approximation": "exact"})
    assert sol.optimal
    assert sol.iterations <= 5  # Newton on a QP
    assert sol.objective == pytest.approx(np.tanh(1) / 2, abs=1e-10)


def test_ipopt_options_are_passed_through():
    sol = solve(_garg(), Mesh.uniform(1, 10), solver_options={"ipopt": {"max_iter": 1}}, verify=False)
    assert not sol.success
    assert sol.iterations == 1
