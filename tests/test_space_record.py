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


def _history(errors, objectives):
    from types import SimpleNamespace as NS

    return [NS(iteration=i, error=e, objective=j) for i, (e, j) in enumerate(zip(errors, objectives))]


def test_a_stalled_refinement_says_so_instead_of_asking_for_more_meshes():
    from types import SimpleNamespace as NS

    from ffspace.space.record import diagnose

    # the TALOS end-effector run: the estimate never falls, the objective rises on every mesh
    history = _history([7.35e-2, 5.47e-2, 6.37e-2, 6.52e-2, 7.11e-2, 7.11e-2, 7.09e-2, 7.05e-2, 5.41e-2],
                       [0.299, 0.606, 1.618, 0.543, 1.099, 1.200, 1.312, 1.436, 1.777])
    sol = NS(success=True, status="Solve_Succeeded; tolerance not reached", mesh_history=history, verification=None)
    reason, advice = diagnose(sol, {}, tolerance=1e-5, max_mesh_iterations=8)
    assert "stalled at 0.054-0.071 over the last 3 meshes (best before them 0.055)" in reason
    assert "rose on each refined mesh (1.2 -> 1.777)" in reason
    assert "more meshes are unlikely to help" in advice[0] and "max_mesh_iterations" not in advice[0]


def test_a_slow_but_converging_refinement_is_not_called_stalled():
    from ffspace.space.record import _stalled

    # the planar 3-link arm under 1.5 deg: slow, but each few meshes halve the estimate
    assert _stalled(_history([6.4e-2, 1.8e-2, 4.3e-3, 4.0e-4, 3.6e-4, 2.9e-4, 1.8e-4], [99.3] * 7), 1e-5) is None
    # a jump up and then a collapse (the Kinova run on 4 x 10): fewer than three stalled meshes
    assert _stalled(_history([0.98, 0.47, 14.7, 20.0, 2e-4], [0.2] * 5), 1e-5) is None
    # stalled, but close to the tolerance: the cap, not the problem
    assert _stalled(_history([1e-3, 5e-4, 4e-4, 4e-4, 4e-4], [1.0] * 5), 1e-5) is None


def test_an_end_effector_far_from_its_target_is_reported_and_no_tolerance_is_offered():
    from types import SimpleNamespace as NS

    from ffspace.space.record import diagnose

    # the Z1 with a target 0.27 m beyond its reach (inside the reach radius): errors of 8 and 42
    sol = NS(success=True, status="Solve_Succeeded", mesh_history=[], verification=None)
    checks = {"ok": False, "pinocchio_max_q_error": 8.1, "pinocchio_max_v_error": 42.0, "pinocchio_tol": 1e-4,
              "pinocchio_final_ee_error_m": 1.2}
    reason, advice = diagnose(sol, checks, tolerance=1e-5, max_mesh_iterations=12)
    assert "the end effector ends 1.2 m from the [target]" in reason
    assert not any("verify_tolerance" in line for line in advice)
    assert any("out of the arm's reach" in line for line in advice)
    # a near miss keeps its tolerance advice, and a target met is not mentioned
    checks.update(pinocchio_max_q_error=2e-5, pinocchio_max_v_error=1.1e-4, pinocchio_final_ee_error_m=1e-6)
    reason, advice = diagnose(sol, checks, tolerance=1e-5, max_mesh_iterations=12)
    assert "target" not in reason and "verify_tolerance = 0.0002" in advice[0]


def test_stall_advice_names_only_what_the_problem_asks_and_no_finer_mesh():
    from types import SimpleNamespace as NS

    from ffspace.space.record import diagnose

    # trial 4: a pose target (no attitude bound) that stalled; the re-simulation missed by 20.
    # The advice named an attitude bound that was not there, then asked for a finer mesh
    history = _history([2.3, 1.2, 7.5, 3.1, 1.2], [0.04, 0.5, 0.9, 1.3, 1.6])
    ver = NS(verified=False, tolerances={"state": 1e-4, "path": 1e-5, "boundary": 1e-6}, max_state_error=20.0,
             max_path_violation=0.0, max_boundary_violation=0.0, worst_time=2.65, worst_state="v:j7")
    sol = NS(success=True, status="Solve_Succeeded; time limit reached", mesh_history=history, verification=ver)
    reason, advice = diagnose(sol, {}, tolerance=1e-5, max_mesh_iterations=8,
                              demands=["the end-effector target ([target])"])
    assert "state error 20 > verify tolerance 0.0001 at t = 2.65 s in v:j7" in reason
    assert "loosen the end-effector target ([target]), lengthen [time] tf" in advice[0]
    assert not any("attitude bound" in line or "finer mesh" in line for line in advice)
    _, advice = diagnose(sol, {}, tolerance=1e-5, max_mesh_iterations=8)
    assert "more meshes are unlikely to help: lengthen [time] tf, start from a related solution" in advice[0]
    # the end effector's miss after a stall is named, but the reach is not blamed
    reason, advice = diagnose(sol, {"pinocchio_final_ee_error_m": 0.377}, tolerance=1e-5, max_mesh_iterations=8,
                              demands=["the end-effector target ([target])"])
    assert "the end effector ends 0.377 m from the [target]" in reason
    assert not any("reach" in line for line in advice)


def test_a_far_re_simulation_miss_without_a_stall_still_gets_advice():
    from types import SimpleNamespace as NS

    from ffspace.space.record import diagnose

    # review: a converged mesh whose re-simulation missed by 0.05 got a reason and no advice
    ver = NS(verified=False, tolerances={"state": 1e-4, "path": 1e-5, "boundary": 1e-6}, max_state_error=0.05,
             max_path_violation=0.0, max_boundary_violation=0.0, worst_time=1.0, worst_state="v:j2")
    sol = NS(success=True, status="Solve_Succeeded", mesh_history=_history([1e-6], [1.0]), verification=ver)
    reason, advice = diagnose(sol, {}, tolerance=1e-5, max_mesh_iterations=8)
    assert "state error 0.05 > verify tolerance 0.0001" in reason
    assert len(advice) == 1 and "no tolerance question" in advice[0] and "torque_rate" in advice[0]


def test_a_stalled_disturbance_objective_is_told_to_weigh_effort_more_or_bound_the_rotation():
    from types import SimpleNamespace as NS

    from ffspace.space.objectives import parse_objective
    from ffspace.space.record import diagnose

    # p4-s2 under attitude_final + 0.05*effort (normalised): 7 meshes, estimate 0.33 .. 0.77
    history = _history([0.50, 0.43, 0.33, 0.85, 0.36, 0.49, 0.77], [1.17, 0.90, 0.55, 0.61, 1.11, 0.71, 0.71])
    sol = NS(success=True, status="Solve_Succeeded; tolerance not reached (refinement stalled)",
             mesh_history=history, verification=None)
    _, advice = diagnose(sol, {}, tolerance=1e-5, max_mesh_iterations=20,
                         objective=parse_objective("attitude_final + 0.05*effort"))
    assert 'weigh effort more (name = "attitude_final + 0.5*effort")' in advice[0]
    assert 'name = "effort" with [constraints] attitude_final_max' in advice[0]
    # no effort term written: the default regularisation's tenfold, normalised
    _, advice = diagnose(sol, {}, tolerance=1e-5, max_mesh_iterations=20, objective=parse_objective("base_com"))
    assert '(name = "base_com + 0.5*effort", normalise = true)' in advice[0]
    assert "attitude_final_max" not in advice[0]
    # least effort that stalls (an uneven arm) gets no such advice
    _, advice = diagnose(sol, {}, tolerance=1e-5, max_mesh_iterations=20, objective=parse_objective("effort"))
    assert "weigh effort" not in advice[0] and "more meshes are unlikely to help" in advice[0]


def test_an_open_loop_unstable_motion_gets_no_finer_mesh_advice():
    from types import SimpleNamespace as NS

    from ffspace.space.record import diagnose

    # the 7-joint generated s7-s8 under base_com: estimate 1.6e-9, the re-simulation 1.7e-3 off at tf
    tolerances = {"state": 1e-4, "path": 1e-5, "boundary": 1e-6}
    ver = NS(verified=False, tolerances=tolerances, max_state_error=1.7e-3, worst_time=3.5, worst_state="v:joint7",
             max_path_violation=0.0, max_boundary_violation=0.0, interval_state_error=3e-8)
    sol = NS(success=True, status="Solve_Succeeded", mesh_history=[], verification=ver)
    checks = {"ok": False, "pinocchio_max_q_error": 6e-4, "pinocchio_max_v_error": 2e-3, "pinocchio_tol": 1e-4}
    reason, advice = diagnose(sol, checks, tolerance=1e-5, max_mesh_iterations=20)
    assert "open-loop unstable" in reason and "at most 3e-08" in reason and "0.0017 over the horizon" in reason
    assert len(advice) == 1 and "a finer mesh will not close it" in advice[0]
    assert "verify_tolerance = 0.002" in advice[0]
    # the same miss with a defective plan (its intervals miss too) keeps the finer-mesh advice
    sol.verification = NS(**{**vars(ver), "interval_state_error": 1.2e-3})
    reason, advice = diagnose(sol, checks, tolerance=1e-5, max_mesh_iterations=20)
    assert "open-loop unstable" not in reason and any("a finer mesh" in line for line in advice)
