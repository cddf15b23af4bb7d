"""Tests of ffspace.space.record: the status word of solution.json."""

from __future__ import annotations

def test_contract_status_words():
    from types import SimpleNamespace as NS

    from ffspace.space.record import contract_status

    assert contract_status(NS(success=True, verified=True, status="Solve_Succeeded")) == "optimal"
    assert contract_status(NS(success=True, verified=True, status="x"), checks_passed=False) == "unverified"
    assert contract_status(NS(success=True, verified=False, status="Solve_Succeeded")) == "unverified"
    assert contract_status(NS(success=False, verified=False, status="Infeasible_Problem_Detected")) == "infeasible"
    assert contract_status(NS(success=False, verified=False, status="Maximum_Iterations_Exceeded")) \
        == "Maximum_Iterations_Exceeded"
    assert contract_status(NS(success=False, verified=True, status="optimal")) == "failed"


def test_verified_means_every_re_simulation_and_the_frame_is_recorded():
    # a spatial base re-simulates twice (the optimiser's own, numeric Pinocchio): solution.json's
    # "verified" is true only when both are, so it never reads "unverified ... verified true"
    from types import SimpleNamespace as NS

    from ffspace.space.record import contract_record, contract_status

    sol = NS(success=True, verified=True, status="Solve_Succeeded", objective=1.0, t0=0.0, tf=1.0,
             verification=None)
    problem = NS(objective=NS(name="effort"), tf_bounds=None, solver=NS(nlp_solver="ipopt"), path=None)
    for checks_passed in (True, False):
        status = contract_status(sol, checks_passed=checks_passed)
        rec = contract_record(problem, sol, status, {}, 0.0, 0.0, "r.urdf", "tool0", checks_passed=checks_passed)
        assert rec["verified"] is checks_passed and (status == "optimal") is checks_passed
        assert rec["ee_frame"] == "tool0"


def test_a_pinocchio_miss_names_the_tolerances_to_change():
    from types import SimpleNamespace as NS

    from ffspace.space.record import diagnose

    sol = NS(success=True, status="Solve_Succeeded", mesh_history=[], verification=None)
    checks = {"ok": False, "pinocchio_max_q_error": 2e-5, "pinocchio_max_v_error": 1.1e-4, "pinocchio_tol": 1e-4}
    reason, advice = diagnose(sol, checks, tolerance=1e-5, max_mesh_iterations=12)
    assert "v error 0.00011 > 0.0001" in reason
    assert "now 1e-05" in advice[0] and "verify_tolerance = 0.0002" in advice[0]
