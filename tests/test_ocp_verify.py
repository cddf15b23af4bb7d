"""Verification by re-simulation catches wrong solutions (issue 3, item 7)."""

import copy

import casadi as ca
import pytest

from ffspace.ocp import Mesh, OptimalControlProblem, VerifyOptions, solve, verify_solution


def _pendulum():
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], -ca.sin(x[0]) + u[0]), states=["th", "om"],
        controls=["tau"], lagrange=lambda x, u, p, t: 0.5 * u[0] ** 2, tf=3.0, x0=[0, 0], xf=[1.0, 0],
        path=lambda x, u, p, t: x[1], path_ub=1.0, path_lb=-1.0)


def test_a_good_solution_verifies():
    sol = solve(_pendulum(), Mesh.uniform(2, 12))
    v = sol.verification
    assert sol.optimal and v.verified
    assert v.max_state_error < 1e-6 and v.final_state_error <= v.max_state_error
    assert v.tolerances["state"] == VerifyOptions().state_tol
    assert v.n_samples > 0


def test_tampered_controls_fail_the_state_check():
    sol = solve(_pendulum(), Mesh.uniform(2, 12))
    bad = copy.copy(sol)
    bad.nodes = copy.deepcopy(sol.nodes)
    bad.nodes.U = bad.nodes.U + 0.05
    v = verify_solution(bad)
    assert not v.verified
    assert v.max_state_error > 1e-3


def test_a_coarse_mesh_is_flagged_not_verified():
    sol = solve(_pendulum(), Mesh.uniform(1, 4))
    assert sol.success  # the NLP converged ...
    assert not sol.verified and not sol.optimal  # ... but the trajectory is not accurate
    assert sol.verification.max_state_error > sol.verification.tolerances["state"]


def test_boundary_and_path_violations_are_measured():
    sol = solve(_pendulum(), Mesh.uniform(2, 12))
    bad = copy.copy(sol)
    bad.nodes = copy.deepcopy(sol.nodes)
    bad.nodes.X[1, 3] = 5.0  # far outside the path bound |om| <= 1
    bad.nodes.X[0, -1] = 1.1  # final angle off by 0.1
    v = verify_solution(bad)
    assert v.max_path_violation > 1.0
    assert v.max_boundary_violation == pytest.approx(0.1 / 1.0, rel=1e-6)
    assert not v.verified


def test_looser_tolerances_are_reported():
    opts = VerifyOptions(state_tol=1.0, path_tol=1.0, boundary_tol=1.0)
    sol = solve(_pendulum(), Mesh.uniform(1, 4), verify=opts)
    assert sol.verified and sol.verification.tolerances["state"] == 1.0


def test_cvodes_and_dop853_agree_and_bad_integrator_is_refused():
    from ffspace.errors import ChoiceError

    sol = solve(_pendulum(), Mesh.uniform(2, 6), verify=False)
    a = verify_solution(sol, VerifyOptions(integrator="cvodes"))
    b = verify_solution(sol, VerifyOptions(integrator="dop853"))
    assert a.integrator.startswith("CVODES") and b.integrator == "scipy DOP853"
    # two independent error-controlled integrators measure the same mismatch
    assert a.max_state_error == pytest.approx(b.max_state_error, rel=1e-3, abs=1e-9)
    assert a.max_state_error > 1e-6  # a coarse mesh: something to measure
    with pytest.raises(ChoiceError, match="'cvodes'"):
        VerifyOptions(integrator="rk4")


def _unstable():
    # x'' = 4 x + u: open-loop unstable (e^{2t}), so a re-simulation amplifies each interval's defect
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], 4 * x[0] + u[0]), states=["x", "v"],
        controls=["u"], lagrange=lambda x, u, p, t: 0.5 * u[0] ** 2, tf=3.0, x0=[0, 0], xf=[1.0, 0])


def test_a_mesh_that_meets_its_tolerance_but_misses_the_resimulation_is_refined_further():
    from ffspace.ocp import MeshRefinement

    settings = MeshRefinement(tol=1e-3, max_iterations=10, min_degree=4)
    sol = solve(_unstable(), Mesh.uniform(2, 4), refine=settings, verify=VerifyOptions(state_tol=1e-6))
    history = sol.mesh_history
    first_met = next(i for i, h in enumerate(history) if h.error <= settings.tol)
    # that mesh alone, re-simulated, misses the state tolerance ...
    assert history[first_met].intervals == 2  # p-refinement only: the same two halves
    alone = solve(_unstable(), Mesh((0.5, 0.5), history[first_met].degrees), verify=VerifyOptions(state_tol=1e-6))
    assert not alone.verified and alone.verification.max_state_error > 1e-6
    # ... so refinement went on past it, and the result verifies against the caller's tolerance
    assert len(history) > first_met + 1
    assert sol.optimal and sol.verified and sol.verification.max_state_error <= 1e-6
    assert sol.mesh_tol == settings.tol


def test_the_largest_state_error_is_located():
    sol = solve(_pendulum(), Mesh.uniform(2, 12))
    bad = copy.copy(sol)
    bad.nodes = copy.deepcopy(sol.nodes)
    bad.nodes.U[:, 12:] += 0.05  # the second interval's torques only: nothing is off before t = 1.5 s
    v = verify_solution(bad)
    assert not v.verified
    assert v.worst_state in ("th", "om") and 1.5 < v.worst_time <= sol.tf


def test_a_cvodes_miss_is_confirmed_by_dop853_whose_verdict_stands(monkeypatch):
    import numpy as np

    from ffspace.ocp import verify as verify_module

    sol = solve(_pendulum(), Mesh.uniform(2, 12))
    real = verify_module._simulate

    def cvodes_off_by_1e3(sol_, opt, integrator, x0=None):
        ok, t, x_sim = real(sol_, opt, integrator, x0)
        # an integrator that misses its tolerance (TIAGo's arm: CVODES 2.3e-4 against 1.1e-6)
        return (ok, t, x_sim + 1e-3 * np.linspace(0.0, 1.0, t.size)[:, None]) if integrator == "cvodes" \
            else (ok, t, x_sim)

    monkeypatch.setattr(verify_module, "_simulate", cvodes_off_by_1e3)
    v = verify_solution(sol)
    assert v.verified and v.max_state_error < 1e-6
    assert "not confirmed" in v.integrator and "CVODES's re-simulation missed by 0.001" in v.notes[0]
    # a real miss (tampered torques) is confirmed, and reported as DOP853 measured it
    monkeypatch.setattr(verify_module, "_simulate", real)
    bad = copy.copy(sol)
    bad.nodes = copy.deepcopy(sol.nodes)
    bad.nodes.U = bad.nodes.U + 0.05
    v = verify_solution(bad)
    assert not v.verified and v.max_state_error > 1e-3 and "confirming CVODES" in v.integrator


def _damped_or_unstable(rate_per_s: float) -> OptimalControlProblem:
    # v' = a v + u: a < 0 damps, a > 0 amplifies any defect like e^(a t)
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], rate_per_s * x[1] + u[0]), states=["x", "v"],
        controls=["u"], lagrange=lambda x, u, p, t: u[0] ** 2, t0=0.0, tf=3.0, x0=[0.0, 1.0], xf=[1.0, 0.0])


def test_an_open_loop_unstable_motion_is_told_apart_from_a_defective_plan():
    from ffspace.ocp import MeshRefinement

    stable = solve(_damped_or_unstable(-1.0), refine=MeshRefinement(tol=1e-7))
    assert stable.optimal and stable.verification.interval_state_error is None
    # e^(12 * 3) amplifies the collocation's 1e-10 defects beyond any tolerance over the horizon
    unstable = solve(_damped_or_unstable(12.0), refine=MeshRefinement(tol=1e-7))
    ver = unstable.verification
    assert unstable.success and not unstable.optimal
    assert ver.max_state_error > 1e-2
    # re-simulated interval by interval from its own states, the plan holds to its own precision
    assert ver.interval_state_error is not None and ver.interval_state_error < 1e-7
    assert any("open-loop unstable" in note for note in ver.notes)
