"""The optimiser's contract (issue 13, items 16, 17 and 19).

* a refinement that stops short of its tolerance is not optimal, and says so;
* a failed solve is not re-simulated, and re-simulating one stays quiet;
* a first mesh that runs off (a problem without bounds, from the default
  guess) is retried from a bounded restoration before giving up.

The test problem of items 17 and 19 is Garg et al. (2010, Automatica 46(11)):
``y' = 5/2 (-y + y u - u^2)``, ``y(0) = 1``, maximise ``y(2)``;
``J* = -4 / (1 + 3 e^5)``.
"""

import numpy as np
import pytest

from ffspace.errors import ProblemDefinitionError
from ffspace.ocp import Mesh, MeshRefinement, OptimalControlProblem, VerifyOptions, solve, verify_solution
from ffspace.space.record import contract_status

GARG_J = -4.0 / (1.0 + 3.0 * np.exp(5.0))


def garg(**bounds):
    return OptimalControlProblem(dynamics=lambda x, u, p, t: 2.5 * (-x + x * u - u**2), states=1, controls=1,
                                 mayer=lambda x0, t0, xf, tf, p: -xf, tf=2.0, x0=[1.0], **bounds)


def lq():
    """x' = u, min 1/2 int_0^1 (x^2 + u^2), x(0) = 1: smooth, J* = tanh(1) / 2."""
    return OptimalControlProblem(dynamics=lambda x, u, p, t: u, states=1, controls=1,
                                 lagrange=lambda x, u, p, t: 0.5 * (x**2 + u**2), tf=1.0, x0=[1.0])


# ---- item 16: tolerance not reached ---------------------------------------------------------

def test_refinement_stopped_at_its_cap_above_tol_is_not_optimal():
    # the re-simulation passes (loose state_tol), the solver converges, but the
    # estimate is far above tol when the mesh cap stops the refinement
    loose = VerifyOptions(state_tol=1e-2)
    sol = solve(garg(x_lb=-5, x_ub=5, u_lb=-5, u_ub=5), Mesh.uniform(1, 3),
                refine=MeshRefinement(tol=1e-13, max_iterations=1, min_degree=3), verify=loose)
    assert sol.success and len(sol.mesh_history) == 2
    assert sol.mesh_history[-1].error > 1e-13
    assert sol.tolerance_reached is False and sol.mesh_tol == 1e-13
    assert not sol.optimal
    assert sol.status.startswith("Solve_Succeeded; tolerance not reached: mesh error estimate")
    assert "after 2 meshes" in sol.status and "bound violation" not in sol.status
    ver = sol.verification
    assert ver is not None and not ver.verified and ver.tolerance_reached is False
    assert ver.mesh_error == sol.mesh_history[-1].error
    assert ver.notes == (f"tolerance not reached: mesh error estimate {ver.mesh_error:.2g} > tol 1e-13",)
    # the re-simulation itself passed: its numbers are below their tolerances
    assert ver.max_state_error <= loose.state_tol
    # solution.json's status word follows (space/record.py reads `verified`)
    assert contract_status(sol) == "unverified"
    assert "NOT verified" in repr(sol)


def test_refinement_that_reaches_tol_stays_optimal():
    sol = solve(lq(), refine=MeshRefinement(tol=1e-8))
    assert sol.optimal and sol.tolerance_reached is True
    assert "tolerance not reached" not in sol.status and sol.verification.notes == ()
    assert sol.objective == pytest.approx(np.tanh(1.0) / 2, abs=1e-9)
    assert contract_status(sol) == "optimal"


def test_a_single_mesh_has_no_tolerance_to_miss():
    sol = solve(lq(), Mesh.uniform(1, 12))
    assert sol.tolerance_reached is None and sol.optimal


# ---- item 17: a failed solve is not re-simulated -------------------------------------------

def test_failed_solve_is_not_resimulated_and_stays_quiet(capfd):
    # boxes of +-1e15 are no bounds in practice, but nothing is left to
    # restore: the 4 x 4 mesh runs off to y(2) = 1e15 and stops at max_iter
    pr = garg(x_lb=-1e15, x_ub=1e15, u_lb=-1e15, u_ub=1e15)
    sol = solve(pr, Mesh.uniform(4, 4))
    assert not sol.success and not sol.optimal
    assert sol.verification is None and sol.timing["verify_s"] == 0.0
    assert len(sol.mesh_history) == 1  # every variable has a box: no restoration
    err = capfd.readouterr().err
    assert err.count("\n") == 0, err[:500]
    # re-simulating it on request fails cleanly, without a warning per step
    ver = verify_solution(sol)
    assert not ver.verified and ver.max_state_error == np.inf
    assert any("re-simulation failed" in note for note in ver.notes)
    err = capfd.readouterr().err
    assert err.count("\n") == 0, err[:500]


# ---- item 19: a failed first mesh is retried -----------------------------------------------

@pytest.mark.parametrize("intervals, degree", [(4, 4), (2, 8), (8, 4)])
def test_unbounded_garg_recovers_from_a_diverging_first_mesh(intervals, degree):
    sol = solve(garg(), Mesh.uniform(intervals, degree), refine=MeshRefinement(tol=1e-8))
    first = sol.mesh_history[0]
    assert not first.success and first.objective < -1e3  # the first mesh ran off
    assert sol.success and sol.optimal
    assert sol.objective == pytest.approx(GARG_J, abs=1e-9)
    # the restoration's meshes are reported, numbered after the failed one
    assert [r.iteration for r in sol.mesh_history] == list(range(len(sol.mesh_history)))
    assert len(sol.mesh_history) >= 3
    # the answer is a solution of the original problem: the temporary boxes are gone
    assert np.all(np.isinf(sol.problem.x_lb)) and np.all(np.isinf(sol.problem.u_ub))


def test_restoration_also_without_refinement():
    sol = solve(garg(), Mesh.uniform(4, 4))
    assert sol.success and sol.objective == pytest.approx(GARG_J, abs=1e-8)
    assert not sol.mesh_history[0].success and len(sol.mesh_history) == 3


def test_an_infeasible_first_mesh_is_not_restored():
    # x' = u with u <= -1 cannot go from 0 to 1: boxes would not help
    pr = OptimalControlProblem(dynamics=lambda x, u, p, t: u, states=1, controls=1,
                               lagrange=lambda x, u, p, t: u**2, path=lambda x, u, p, t: u, path_ub=-1.0,
                               tf=1.0, x0=[0.0], xf=[1.0])
    sol = solve(pr, Mesh.uniform(2, 4), verify=False)
    assert not sol.success and "infeasib" in sol.status.lower()
    assert len(sol.mesh_history) == 1


def test_callback_sees_the_restoration_meshes_in_order():
    seen = []
    sol = solve(garg(), Mesh.uniform(4, 4), refine=MeshRefinement(tol=1e-8), callback=seen.append)
    assert [r.iteration for r in seen] == [r.iteration for r in sol.mesh_history]


def test_a_time_limit_ends_the_refinement_with_the_last_mesh_marked_not_optimal():
    # the first mesh is solved in milliseconds; the callback then outlasts the limit, so no mesh
    # may start after it: the coarse solution comes back, converged but not optimal, and says why
    import time as _time

    import casadi as _ca

    from ffspace.ocp import MeshRefinement

    problem = OptimalControlProblem(
        dynamics=lambda x, u, p, t: _ca.vertcat(x[1], u[0]), states=["x", "v"], controls=["u"],
        lagrange=lambda x, u, p, t: 0.5 * u[0] ** 2, t0=0.0, tf=1.0,
        x0=[0.0, 0.0], xf=[1.0, 0.0], u_lb=-5.0, u_ub=5.0)
    refine = MeshRefinement(tol=1e-10, max_iterations=8)
    sol = solve(problem, refine=refine, time_limit=0.5, callback=lambda record: _time.sleep(0.6))
    assert sol.success and not sol.optimal and len(sol.mesh_history) == 1
    assert "time limit reached" in sol.status and sol.tolerance_reached is False
    unlimited = solve(problem, refine=refine)
    assert len(unlimited.mesh_history) > 1  # without it, refinement goes on
    with pytest.raises(ProblemDefinitionError, match="time_limit must be a positive number"):
        solve(problem, refine=refine, time_limit=0.0)


def test_a_mesh_the_time_limit_stops_half_way_gives_back_the_last_converged_one(monkeypatch):
    # IPOPT stopped by max_wall_time leaves an iterate that solves nothing: the solve returns the
    # mesh before it (converged, not optimal) and says the time limit ended it
    import casadi as _ca

    import ffspace.ocp.solving as solving

    problem = OptimalControlProblem(
        dynamics=lambda x, u, p, t: _ca.vertcat(x[1], u[0]), states=["x", "v"], controls=["u"],
        lagrange=lambda x, u, p, t: 0.5 * u[0] ** 2, t0=0.0, tf=1.0,
        x0=[0.0, 0.0], xf=[1.0, 0.0], u_lb=-5.0, u_ub=5.0)
    calls = []
    until = solving._until

    def second_mesh_out_of_time(deadline, solver, options):
        calls.append(deadline)
        options = until(deadline, solver, options)
        return solving._merge(options or {}, {"ipopt": {"max_wall_time": 1e-9}}) if len(calls) > 1 else options

    monkeypatch.setattr(solving, "_until", second_mesh_out_of_time)
    sol = solve(problem, refine=MeshRefinement(tol=1e-10, max_iterations=8), time_limit=600.0)
    assert len(calls) == 2 and len(sol.mesh_history) == 2
    assert not sol.mesh_history[1].success and "WallTime" in sol.mesh_history[1].status
    assert sol.success and not sol.optimal and "time limit reached" in sol.status
    assert sol.mesh == Mesh.uniform(4, 4)  # the first mesh's solution, which verifies on its own terms
    assert sol.objective == pytest.approx(sol.mesh_history[0].objective)
