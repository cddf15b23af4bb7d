"""Switch times as NLP unknowns and kink junctions (ffspace.ocp.switching, issue 4 item 7).

* Minimum-time double integrator, |u| <= 1 (Bryson & Ho 1975, §7.3): one jump
  from -1 to +1 at t1 = v0 + sqrt(v0^2/2 + x0), tf* = v0 + 2 sqrt(v0^2/2 + x0).
* Rest-to-rest double integrator, min ∫ u²/2, x: 0 -> 1 in 1 s, |u| <= 5: the
  unconstrained optimum 6 - 12 t saturates; by symmetry u = 5 on [0, a],
  u = k (1/2 - t) on [a, 1 - a], -5 after, with k (1/2 - a) = 5 and x(1) = 1,
  which give b = 1/2 - a = sqrt(3/20) and J* = 25 a + 25 b / 3.  The control is
  continuous with kinks at a and 1 - a.
"""

import casadi as ca
import numpy as np
import pytest

from ffspace.errors import ProblemDefinitionError
from ffspace.ocp import Mesh, MeshRefinement, OptimalControlProblem, solve, verify_solution
from ffspace.ocp.switching import SwitchStructure, SwitchTimeProblem, detect_switches

X0, V0 = 1.0, 0.5
T1 = V0 + np.sqrt(V0**2 / 2 + X0)
TF = V0 + 2 * np.sqrt(V0**2 / 2 + X0)
B = np.sqrt(3 / 20)
A = 0.5 - B
J_KINK = 25 * A + 25 * B / 3


def min_time(t0=0.0):
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], u[0]), states=["x", "v"], controls=["u"],
        mayer=lambda x0, t0, xf, tf, p: tf, t0=t0, tf=(0.1, 10.0),
        x0=[X0, V0], xf=[0.0, 0.0], u_lb=-1.0, u_ub=1.0)


def saturated_lq():
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], u[0]), states=["x", "v"], controls=["u"],
        lagrange=lambda x, u, p, t: 0.5 * u[0] ** 2, t0=0.0, tf=1.0,
        x0=[0.0, 0.0], xf=[1.0, 0.0], u_lb=-5.0, u_ub=5.0)


def test_detect_switches_reads_the_jump_and_the_arcs():
    first = solve(min_time(), Mesh.uniform(4, 8), verify=False)
    structure = detect_switches(first)
    assert structure.times.size == 1
    assert abs(structure.times[0] - T1) < 0.05  # a first estimate, from a coarse mesh
    assert structure.activity.tolist() == [[-1], [1]]


def test_detect_switches_ignores_kinks_of_a_continuous_control():
    first = solve(saturated_lq(), Mesh.uniform(4, 8), verify=False)
    assert detect_switches(first).times.size == 0


def test_switch_times_make_the_bang_bang_solution_exact_in_few_meshes():
    hp = solve(min_time(), refine=MeshRefinement(tol=1e-8, max_iterations=12))
    sol = solve(min_time(), refine=MeshRefinement(tol=1e-8, max_iterations=12, switch_times=True))
    assert sol.optimal, (sol.status, sol.verification)
    assert sol.tf == pytest.approx(TF, abs=1e-7)
    t_breaks = sol.t0 + (sol.tf - sol.t0) * sol.mesh.breaks
    assert np.min(np.abs(t_breaks - T1)) < 1e-7  # a mesh break on the switch itself
    # the arcs' solve, then one re-solve of the original problem; hp needs many more
    assert len(sol.mesh_history) <= 4 < len(hp.mesh_history)
    assert sol.mesh_history[-1].n_variables < hp.mesh_history[-1].n_variables
    assert sol.verification.max_state_error < 1e-7
    # (costates are not checked: with a break exactly at the switch and the
    # control on a bound at every LG point, no equation of the NLP pins the
    # switching function to zero at t1, and lambda_x is not unique -- 1.4 % off
    # here; hp refinement, which brackets the switch with LG points, gets 1e-4)
    assert [r.iteration for r in sol.mesh_history] == list(range(len(sol.mesh_history)))


def test_kink_junctions_are_split_where_the_control_reaches_its_bound():
    sol = solve(saturated_lq(), refine=MeshRefinement(tol=1e-8, max_iterations=8, kinks=True))
    assert sol.optimal, sol.verification
    assert sol.objective == pytest.approx(J_KINK, rel=1e-8)
    # first split at the extrapolated junction (2e-3 off on the 4 x 4 mesh), then
    # moved by the continuity check across the break (1.6e-5 off)
    breaks = sol.mesh.breaks
    for junction in (A, 1 - A):
        assert np.min(np.abs(breaks - junction)) < 1e-4
    assert len(sol.mesh_history) <= 4


def test_switch_time_problem_maps_back_to_a_solution_of_the_original():
    first = solve(min_time(), Mesh.uniform(4, 8), verify=False)
    rewritten = SwitchTimeProblem(first.problem, detect_switches(first), first.tf)
    assert rewritten.problem.parameter_names == ("duration[0]", "duration[1]")
    arcs = solve(rewritten.problem, rewritten.mesh(4), guess=rewritten.guess(first), verify=False)
    assert arcs.success
    assert arcs.p == pytest.approx([T1, TF - T1], abs=1e-9)
    physical = rewritten.physical_solution(arcs)
    assert physical.problem is first.problem and physical.tf == pytest.approx(TF, abs=1e-9)
    assert np.all(np.abs(physical.nodes.U) == 1.0)  # held at the bounds on both arcs
    assert verify_solution(physical).verified  # checked against the original dynamics


def test_switch_time_problem_rejects_bad_input():
    first = solve(min_time(), Mesh.uniform(4, 8), verify=False)
    with pytest.raises(ProblemDefinitionError, match="fixed initial time"):
        SwitchTimeProblem(min_time(t0=(0.0, 1.0)), detect_switches(first), first.tf)
    with pytest.raises(ProblemDefinitionError, match="increase strictly"):
        SwitchTimeProblem(first.problem, SwitchStructure(np.array([5.0]), np.zeros((2, 1), int)), first.tf)
    with pytest.raises(ProblemDefinitionError, match="activity has shape"):
        SwitchTimeProblem(first.problem, SwitchStructure(np.array([1.0]), np.zeros((3, 1), int)), first.tf)
