"""Least effort under a tight attitude bound: the refinement does not hand the optimiser a coarse part.

Issue 10: under a tight ``attitude_final_max`` the hp refinement used to give the outer parts
of a split interval ``min_degree`` points whatever their length; the optimiser then met the
bound through the discretisation error of those parts (a refined mesh whose objective fell
while its error estimate rose by orders of magnitude) and the next mesh undid it.  On the
hand-written planar three-link arm with a 2 deg bound the old refinement ended unverified
after such a mesh (J 64.52 on the second mesh against 66.26); now every refined mesh stays
near the optimum and the result is checked against a fine uniform mesh.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from ffspace.ocp import Mesh, MeshRefinement
from ffspace.ocp.mesh import IntervalError, refine_mesh
from ffspace.space import load_context, load_problem, solve
from ffspace.space.problem import ConstraintOptions, SolverOptions
from conftest import REPO_DIR

PLANAR_3LINK = REPO_DIR / "benchmarks" / "problems" / "planar_3link.toml"


def test_a_split_keeps_the_points_per_unit_time_of_its_parent():
    s = MeshRefinement(tol=1e-6, min_degree=4, max_degree=14, keep_density=True)
    # a bound becomes active near the end of a 10-point interval: cut at both bracket points
    near_end = [IntervalError(4e-4, False, 0.885, (0.84, 0.93), 1e-3)]
    new = refine_mesh(Mesh.uniform(1, 10), near_end, s, 1e-5)
    assert new.fractions == pytest.approx((0.84, 0.09, 0.07))
    # the long part keeps its share of the 10 points, the bracket keeps 10, the short one min_degree
    assert new.degrees == (9, 10, 4)
    # a split without a located switch: two halves of a non-smooth 10-point interval, 5 points each
    assert refine_mesh(Mesh.uniform(1, 10), [IntervalError(1e-3, False)], s).degrees == (5, 5)
    # a smooth interval past max_degree still splits into min_degree parts (their sum covers the need)
    assert refine_mesh(Mesh.uniform(1, 14), [IntervalError(1e-2)], s).degrees == (4, 4, 4, 4)
    # the default keeps min_degree for every part but the bracket (bang-bang and saturation arcs)
    assert refine_mesh(Mesh.uniform(1, 10), near_end, replace(s, keep_density=False), 1e-5).degrees == (4, 10, 4)


@pytest.fixture(scope="module")
def planar_context():
    return load_context(load_problem(PLANAR_3LINK))


def test_tight_attitude_bound_on_the_planar_3link_arm_has_no_spurious_mesh(planar_context):
    limit_rad = math.radians(2.0)  # least effort turns the base 3.7 deg
    problem = replace(load_problem(PLANAR_3LINK), constraints=ConstraintOptions(attitude_final_max=limit_rad))
    result = solve(problem, context=planar_context)  # an attitude bound: the pipeline keeps the density
    assert result.optimal, result.record()["reason"]
    # ... and starts from short low-degree intervals, the same 40 points as 4 x 10
    assert result.solution.mesh_history[0].degrees == (5,) * 8
    assert result.solution.verification.verified
    assert abs(result.motion.attitude_final_rad) <= limit_rad * (1 + 1e-4)
    final_j = result.solution.objective
    # no refined mesh meets the bound through its discretisation error (objective well below the optimum)
    assert min(m.objective for m in result.solution.mesh_history) > 0.995 * final_j
    # the same optimum on a fine uniform mesh (20 x 10 LG points, no refinement)
    fine = solve(problem, context=planar_context, mesh=Mesh.uniform(20, 10), refine=False)
    assert fine.solution.success
    assert final_j == pytest.approx(fine.solution.objective, rel=1e-5)


def test_the_first_mesh_is_8_intervals_of_5_points_with_or_without_an_attitude_bound():
    assert SolverOptions().first_mesh(attitude_bound=False) == (8, 5)
    assert SolverOptions().first_mesh(attitude_bound=True) == (8, 5)
    # what the problem file sets is kept, each value on its own
    assert SolverOptions(intervals=6).first_mesh(attitude_bound=True) == (6, 5)
    assert SolverOptions(degree=12).first_mesh(attitude_bound=False) == (8, 12)


def test_a_tighter_bound_verifies_after_the_tolerance_is_tightened(planar_context):
    # 1.5 deg: the mesh meets the 1e-5 estimate while the re-simulation drifts 1.3e-4 in the
    # wrist rate near tf (each interval's defect, integrated over 5 s); refinement goes on
    limit_rad = math.radians(1.5)
    problem = replace(load_problem(PLANAR_3LINK), constraints=ConstraintOptions(attitude_final_max=limit_rad))
    result = solve(problem, context=planar_context)
    assert result.optimal, result.record()["reason"]
    ver = result.solution.verification
    assert ver.max_state_error <= ver.tolerances["state"]
    assert abs(result.motion.attitude_final_rad) <= limit_rad * (1 + 1e-4)
    assert result.solution.mesh_tol == problem.solver.tolerance  # reported against the user's tolerance
    fine = solve(problem, context=planar_context, mesh=Mesh.uniform(30, 10), refine=False)
    assert fine.solution.success
    assert result.solution.objective == pytest.approx(fine.solution.objective, rel=1e-5)
