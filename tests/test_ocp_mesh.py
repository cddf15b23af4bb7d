"""Meshes and hp-adaptive refinement (issue 3, items 4 and 8).

* Minimum-time double integrator with |u| <= 1 (bang-bang; Bryson & Ho 1975, §7.3):
  from (x0, v0) with x0 + v0|v0|/2 > 0, u = -1 until t1 = v0 + sqrt(v0^2/2 + x0), then +1;
  tf* = v0 + 2 sqrt(v0^2/2 + x0); costates lambda_x = 1/(t1 - v0), lambda_v = (t1 - t)/(t1 - v0).
* Double integrator with the state constraint x <= l (Bryson & Ho 1975, §3.11), l = 1/9 <= 1/6:
  J* = 4/(9 l).
"""

import casadi as ca
import numpy as np
import pytest

from ffspace.errors import ProblemDefinitionError
from ffspace.ocp import Mesh, MeshRefinement, OptimalControlProblem, VerifyOptions, solve
from ffspace.ocp.mesh import IntervalError, refine_mesh

X0, V0 = 1.0, 0.5
T1 = V0 + np.sqrt(V0**2 / 2 + X0)
TF = V0 + 2 * np.sqrt(V0**2 / 2 + X0)


def bang_bang():
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], u[0]), states=["x", "v"], controls=["u"],
        mayer=lambda x0, t0, xf, tf, p: tf, t0=0.0, tf=(0.1, 10.0),
        x0=[X0, V0], xf=[0.0, 0.0], u_lb=-1.0, u_ub=1.0)


def bryson_ho(x_max=1 / 9):
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], u[0]), states=["x", "v"], controls=["u"],
        lagrange=lambda x, u, p, t: 0.5 * u[0] ** 2, t0=0.0, tf=1.0,
        x0=[0.0, 1.0], xf=[0.0, -1.0], x_ub=[x_max, np.inf])


def test_mesh_validation_and_breaks():
    m = Mesh((1, 1, 2), (3, 4, 5))
    assert m.fractions == (0.25, 0.25, 0.5)
    assert m.breaks.tolist() == [0.0, 0.25, 0.5, 1.0]
    assert m.n_collocation == 12
    with pytest.raises(ProblemDefinitionError, match="3 interval fractions but 2 degrees"):
        Mesh((1, 1, 1), (3, 3))
    with pytest.raises(ProblemDefinitionError, match="positive"):
        Mesh((1, -1), (3, 3))
    with pytest.raises(ProblemDefinitionError, match=">= 1 LG point"):
        Mesh.uniform(2, 0)


def test_refine_mesh_raises_degree_when_smooth_and_splits_otherwise():
    s = MeshRefinement(tol=1e-6, min_degree=4, max_degree=12)
    m = Mesh.uniform(3, 5)
    new = refine_mesh(m, [IntervalError(1e-8), IntervalError(1e-4), IntervalError(1e-3, False, 0.3, None)], s)
    assert new.degrees[0] == 5  # converged interval unchanged
    assert new.degrees[1] > 5 and new.intervals == 4  # smooth: p-refinement
    assert new.degrees[2:] == (5, 5)  # not smooth: split at the switch, both sides keep the degree
    assert new.fractions[2] == pytest.approx(0.3 / 3) and new.fractions[3] == pytest.approx(0.7 / 3)
    # a degree beyond the maximum splits instead
    big = refine_mesh(Mesh.uniform(1, 12), [IntervalError(1e-2)], s)
    assert big.intervals >= 2 and max(big.degrees) <= 12


def test_bang_bang_single_polynomial_converges_slowly():
    sol = solve(bang_bang(), Mesh.uniform(1, 20), verify=False)
    assert sol.success
    assert abs(sol.tf - TF) > 1e-5  # Gibbs-type error at the switch


def test_hp_refinement_reaches_tolerance_on_bang_bang_with_fewer_variables():
    sol = solve(bang_bang(), refine=MeshRefinement(tol=1e-5, max_iterations=10))
    assert sol.optimal, (sol.status, sol.verification)
    assert sol.tf == pytest.approx(TF, abs=1e-6)
    last = sol.mesh_history[-1]
    assert last.error <= 1e-5
    # a single global polynomial with more variables is still far worse
    glob = solve(bang_bang(), Mesh.uniform(1, 90), verify=False)
    assert glob.mesh_history[-1].n_variables > last.n_variables
    assert abs(glob.tf - TF) > 100 * abs(sol.tf - TF)
    # the refinement put a mesh point at the switching time
    t_breaks = sol.t0 + (sol.tf - sol.t0) * sol.mesh.breaks
    assert np.min(np.abs(t_breaks - T1)) < 1e-3
    # costates (constant / linear on this problem) converge too
    t = np.linspace(0, TF, 31)
    lam = sol.costate(t)
    assert np.allclose(lam[:, 0], 1 / (T1 - V0), atol=1e-4)
    assert np.allclose(lam[:, 1], (T1 - t) / (T1 - V0), atol=1e-4)
    # the history records each mesh
    assert [r.iteration for r in sol.mesh_history] == list(range(len(sol.mesh_history)))
    assert all(r.n_variables > 0 and r.n_constraints > 0 for r in sol.mesh_history)


def test_good_enough_stops_at_the_first_mesh_within_it_on_the_full_refinements_meshes():
    full = solve(bang_bang(), refine=MeshRefinement(tol=1e-5, max_iterations=10), verify=False)
    errors = [r.error for r in full.mesh_history]
    assert full.success and errors[-1] <= 1e-5
    # a threshold that the full refinement passes on an intermediate mesh
    k = next(i for i, e in enumerate(errors) if e <= 1e-3)
    assert 0 < k < len(errors) - 1, errors
    early = solve(bang_bang(), refine=MeshRefinement(tol=1e-5, max_iterations=10, good_enough=1e-3), verify=False)
    assert early.success and len(early.mesh_history) == k + 1
    # the same meshes as the full refinement's up to there: the tolerance still sizes each step
    for a, b in zip(early.mesh_history, full.mesh_history[:k + 1]):
        assert (a.intervals, a.degrees) == (b.intervals, b.degrees)
    assert early.mesh_history[-1].error == pytest.approx(errors[k], rel=1e-6)
    # and it says the tolerance was not reached: not optimal
    assert early.tolerance_reached is False and not early.optimal
    with pytest.raises(ProblemDefinitionError, match="good_enough must be None or a finite error >= tol"):
        MeshRefinement(tol=1e-5, good_enough=1e-6)


def test_give_up_above_stops_after_an_unresolved_first_mesh_and_otherwise_refines_on():
    full = solve(bang_bang(), refine=MeshRefinement(tol=1e-5, max_iterations=10))
    first_error = full.mesh_history[0].error
    assert 1e-3 < first_error < 0.1
    stopped = solve(bang_bang(), refine=MeshRefinement(tol=1e-5, max_iterations=10, give_up_above=1e-3))
    assert stopped.success and len(stopped.mesh_history) == 1
    assert stopped.verification is None and not stopped.optimal and stopped.tolerance_reached is False
    # above the first mesh's estimate: the refinement is the full one, first mesh solved once
    on = solve(bang_bang(), refine=MeshRefinement(tol=1e-5, max_iterations=10, give_up_above=0.1))
    assert on.optimal and [r.error for r in on.mesh_history] == pytest.approx([r.error for r in full.mesh_history])


def test_hp_refinement_on_state_constrained_problem():
    x_max = 1 / 9
    exact = 4 / (9 * x_max)
    ref = solve(bryson_ho(x_max), refine=MeshRefinement(tol=1e-7, max_iterations=8))
    assert ref.optimal, ref.verification
    assert abs(ref.objective - exact) / exact < 5e-5
    assert ref.mesh_history[-1].error <= 1e-7
    # Note: on this problem (a kink in u only) one global polynomial of the
    # same size is about as accurate; the clear gain of hp refinement is on the
    # bang-bang problem above (see also benchmarks/bench_ocp.py).
    assert ref.mesh.intervals > 4  # it did refine (split) the initial 4-interval mesh


def test_refine_mesh_splits_an_interval_that_violates_a_bound_at_its_bracket():
    s = MeshRefinement(tol=1e-6, min_degree=4, max_degree=12)
    m = Mesh.uniform(2, 6)
    # dynamics error under tolerance on both intervals, a bound overshoot on the second
    errors = [IntervalError(1e-9, violation=1e-9), IntervalError(1e-9, True, 0.5, (0.4, 0.6), 3e-5)]
    assert refine_mesh(m, errors, s) == m  # violations ignored unless a bound tolerance is given
    assert refine_mesh(m, errors, s, bound_tol=1e-4) == m  # under that tolerance
    new = refine_mesh(m, errors, s, bound_tol=1e-5)
    assert new.degrees[0] == 6 and new.intervals == 4  # first unchanged, second cut at both bracket points
    assert new.fractions[1:] == pytest.approx((0.2, 0.1, 0.2))
    assert new.degrees[2] == 6  # the bracket interval keeps its degree


def test_refinement_removes_a_bound_overshoot_between_collocation_points():
    # x <= x_max with 1/6 > x_max: the bound is active on [3 x_max, 1 - 3 x_max]; on the first
    # 4 x 4 mesh the dynamics error is already under 1e-5 but the state
    # polynomial overshoots x_max between the LG points by more than the
    # verification tolerance, which used to end the refinement unverified
    x_max = 1 / 7
    exact = 4 / (9 * x_max)
    bound_tol = VerifyOptions().path_tol
    sol = solve(bryson_ho(x_max), refine=MeshRefinement(tol=1e-5, max_iterations=6))
    first, last = sol.mesh_history[0], sol.mesh_history[-1]
    assert first.error <= 1e-5 < first.violation  # the overshoot alone asks for refinement
    assert len(sol.mesh_history) > 1
    assert last.violation <= bound_tol and last.error <= 1e-5
    assert sol.optimal, sol.verification
    assert sol.verification.max_path_violation <= bound_tol
    # an independent look at the bound on a dense grid, and the cost
    t = np.linspace(0.0, 1.0, 2001)
    assert np.max(sol.x(t)[:, 0]) - x_max <= bound_tol
    assert abs(sol.objective - exact) / exact < 1e-4
    # the split went where the constraint becomes active (t = 3 x_max) or inactive (t = 1 - 3 x_max)
    t_breaks = sol.mesh.breaks
    assert min(np.min(np.abs(t_breaks - 3 * x_max)), np.min(np.abs(t_breaks - (1 - 3 * x_max)))) < 0.03


def test_refinement_stops_when_its_estimate_stops_falling():
    # the hypersensitive problem's estimates (a new best every second mesh) go on; a plateau
    # of four meshes that do not halve the best before them stops, and says why
    from types import SimpleNamespace

    from ffspace.ocp.solving import STALL_MESHES, _stalled

    def records(errors):
        return [SimpleNamespace(success=True, error=e) for e in errors]

    alternating = [12.7, 3.5, 0.82, 0.083, 0.41, 0.016, 0.13, 0.0021, 0.019, 6.3e-5, 1.7e-5, 1.1e-3]
    assert all(_stalled(records(alternating[:k])) == "" for k in range(1, len(alternating) + 1))
    plateau = [1e-1, 1e-2, 1e-3, 6e-4, 8e-4, 7e-4, 5.5e-4]
    assert STALL_MESHES == 4 and _stalled(records(plateau[:-1])) == ""
    reason = _stalled(records(plateau))
    assert "did not halve over the last 4 meshes" in reason and "best 0.001" in reason
    # a failed mesh is no evidence either way
    assert _stalled([*records(plateau[:3]), SimpleNamespace(success=False, error=1.0), *records(plateau[3:6])]) == ""
    # nor is the first mesh's estimate, which can be lower than those of meshes still converging
    assert _stalled(records([2.3e-2, 0.38, 0.91, 0.39, 0.05])) == ""
    # near the tolerance a plateau is slow convergence, not a chase: within 10x it goes on
    # (a 7-joint arm's least effort: 3.1e-5 against 1e-5, its optimum found)
    near = [0.3, 1e-3, 2.0e-5, 3.3e-5, 3.1e-5, 3.2e-5, 3.1e-5]
    assert _stalled(records(near), tol=1e-5) == ""
    assert "did not halve" in _stalled(records(near), tol=1e-6)
    assert "did not halve" in _stalled(records(plateau), tol=1e-5)
