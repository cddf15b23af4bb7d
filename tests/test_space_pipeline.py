"""Tests of ffspace.space.pipeline, planar base (``ffspace solve`` itself: tests/test_commands_solve.py;
the spatial base: tests/test_space_formulations_spatial.py).

Quick settings throughout: the smooth ``effort`` objective on an 8 x 8 mesh.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ffspace.ocp import Mesh
from ffspace.results import write_results_dir
from ffspace.space import N_SAMPLES, load_context, run_baseline, solve
from ffspace.space.problem_file import load_problem
from ffspace.trajectory import Trajectory
from conftest import REPO_DIR

PAPER = REPO_DIR / "problems" / "crain_ulrich.toml"
QUICK = dict(intervals=8, degree=8, max_mesh_iterations=2, verify_tolerance=1e-4)


@pytest.fixture(scope="module")
def context():
    return load_context(load_problem(PAPER))


@pytest.fixture(scope="module")
def effort(context):
    p = load_problem(PAPER, objective="effort").with_solver(**QUICK)
    return solve(p, context=context)


def test_effort_solve_is_optimal_and_verified(effort):
    assert effort.status == "optimal" and effort.optimal
    rec = effort.record()
    assert rec["reason"] is None and rec["advice"] == []
    assert rec["verified"] is True
    assert rec["verification"]["max_state_error"] <= 1e-4
    assert rec["objective"] == pytest.approx(effort.motion.objective_value(effort.problem.objective), rel=1e-3)


def test_solution_json_and_trajectory_csv_follow_the_contract(tmp_path, context, effort):
    baseline = run_baseline(context, n_samples=501)
    out = write_results_dir(tmp_path / "out", effort, baseline=baseline, figures=True)
    rec = json.loads((out / "solution.json").read_text())
    for key, kind in [("status", str), ("objective_name", str), ("objective", float), ("tf", float),
                      ("verified", bool), ("verification", dict), ("timing", dict), ("mesh", dict),
                      ("attitude", dict), ("urdf", str)]:
        assert isinstance(rec[key], kind), key
    assert set(rec["verification"]) >= {"max_state_error", "final_state_error", "max_constraint_violation"}
    assert set(rec["timing"]) >= {"build_s", "solve_s", "total_s"}
    assert set(rec["attitude"]) == {"final_rad", "max_abs_rad"}
    assert rec["status"] == "optimal" and rec["tf"] == 4.0
    assert rec["mesh"]["iterations"] >= 1
    traj = Trajectory.read_csv(out / "trajectory.csv")
    # the uniform rows, the LG points and both sides of each mesh break
    sol = effort.solution
    np.testing.assert_array_equal(traj.t, sol.sample_times(N_SAMPLES))
    assert traj.n_samples > N_SAMPLES and np.all(np.isin(sol.t_collocation, traj.t))
    assert traj.t[0] == 0.0 and traj.t[-1] == 4.0
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header == ["t", "q:base_x", "q:base_y", "q:base_theta", "q:shoulder", "q:elbow",
                      "v:base_x", "v:base_y", "v:base_theta", "v:shoulder", "v:elbow",
                      "tau:shoulder", "tau:elbow", "tau_r", "tau_r_com"]
    traj.check_matches(context.servicer)
    assert rec["attitude"]["final_rad"] == pytest.approx(traj.column("q:base_theta")[-1], abs=1e-12)
    for name in ["fig2_joint_torques", "fig3_end_effector_path", "fig4_reaction_torque",
                 "fig5_base_attitude", "fig6_baseline_attitude", "fig7_baseline_reaction_torque"]:
        data = (out / f"{name}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert rec["baseline"]["kp_N_per_m"] == 200.0
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())  # no temporary left


def test_unverified_is_never_optimal(context):
    p = load_problem(PAPER, objective="effort").with_solver(max_mesh_iterations=0)
    r = solve(p, context=context, mesh=Mesh.uniform(1, 4))
    assert r.solution.success  # the NLP converged ...
    assert not r.record()["verified"]  # ... but a 4-point polynomial does not re-simulate
    assert r.status == "unverified" and not r.optimal
    rec = r.record()
    # the record says why, with the numbers and the keys to change
    assert "cap of 0 iterations" in rec["reason"] and "[solver] tolerance" in rec["reason"]
    assert "state error" in rec["reason"]
    assert any("max_mesh_iterations" in line for line in rec["advice"])


def test_infeasible_problem_is_reported(context):
    # 0.01 N m cannot move 2 x 25 kg links by a radian in 4 s
    p = load_problem(PAPER, objective="effort").with_solver(intervals=2, degree=6, max_mesh_iterations=0)
    from dataclasses import replace

    p = replace(p, torque_bounds={"shoulder": 0.01, "elbow": 0.01})
    r = solve(p, context=context)
    assert not r.optimal
    assert "infeasible" in r.status.lower()
    assert "Infeasible" in r.record()["reason"] and "tf" in r.record()["advice"][0]


def test_paper_objective_switch_times_land_on_the_elbow_switches(context):
    """The paper's own objective: switch times as unknowns, against hp refinement alone."""
    p = load_problem(PAPER)
    arcs = solve(p, context=context)
    hp = solve(p.with_solver(switch_times=False), context=context)
    assert arcs.optimal and hp.optimal
    # the same optimum (both within their 1e-6 refinement tolerance)
    assert arcs.solution.objective == pytest.approx(hp.solution.objective, rel=1e-7)
    assert len(arcs.solution.mesh_history) < len(hp.solution.mesh_history)
    sol = arcs.solution
    breaks = sol.t0 + (sol.tf - sol.t0) * sol.mesh.breaks
    # the elbow torque jumps between its bounds exactly at two mesh breaks
    tau_elbow = sol.nodes.U[1]
    # on a bound at every LG point: the switch times are those of the last
    # switch-time mesh, and the original problem's re-solve on the mesh with
    # its kink junctions split leaves the first point after a switch within
    # 1e-5 N m of the bound (J moves by 1e-11)
    assert np.all(np.abs(np.abs(tau_elbow) - 3.0) < 1e-5)
    t_lg = sol.t_collocation
    jumps = [(a, b) for a, b, ua, ub in zip(t_lg[:-1], t_lg[1:], tau_elbow[:-1], tau_elbow[1:]) if ua * ub < 0]
    assert len(jumps) == 2
    for a, b in jumps:  # a mesh break separates the LG points on either side of each jump
        assert np.any((breaks > a) & (breaks < b))
    assert sol.verification.max_state_error < 1e-5


@pytest.mark.parametrize("base_kind", ["planar", "spatial"])
def test_solver_options_of_the_file_reach_the_optimiser(base_kind, context, spatial_servicer, monkeypatch):
    """Every base reads [solver] switch_times and verify_tolerance (the 6-DoF path once ignored both)."""
    import ffspace.ocp
    from ffspace.space.problem_file import parse_problem

    seen = {}
    real_solve = ffspace.ocp.solve

    def spy(ocp, **kwargs):
        if kwargs.get("verify") is False:
            # the least-effort reference of a disturbance objective: unverified by design
            assert kwargs["refine"].switch_times is seen.get("expect_switch")
            return real_solve(ocp, **kwargs)
        seen.update(kwargs)
        raise RuntimeError("stop after the call")

    monkeypatch.setattr(ffspace.ocp, "solve", spy)
    if base_kind == "planar":
        problem, ctx = load_problem(PAPER), context
    else:
        servicer, joints = spatial_servicer
        problem = parse_problem({
            "model": {"urdf": str(servicer.urdf_path)}, "time": {"tf": 2.0},
            "initial": {"joints": {j: 0.0 for j in joints}}, "final": {"joints": {j: 0.1 for j in joints}},
            "bounds": {"torque": {j: 5.0 for j in joints}}})
        ctx = load_context(problem, servicer=servicer)
    for switch in (True, False):
        seen["expect_switch"] = switch
        problem = problem.with_solver(switch_times=switch, verify_tolerance=3e-4)
        with pytest.raises(RuntimeError, match="stop after the call"):
            solve(problem, context=ctx)
        assert seen["refine"].switch_times is switch
        assert seen["verify"].state_tol == 3e-4


@pytest.fixture(scope="module")
def spatial_servicer(tmp_path_factory, erd_arm_urdfs):
    from ffspace.model import load_servicer
    from ffspace.model.mount import mount_arm

    out = mount_arm(erd_arm_urdfs["ur5"], 200.0, (20.0, 20.0, 20.0), (0.0, 0.0, 0.5),
                    out_path=tmp_path_factory.mktemp("ur5") / "servicer.urdf", base_kind="spatial")
    servicer = load_servicer(out)
    return servicer, servicer.arm_joint_names


def test_an_unknown_ee_frame_names_the_problem_file_key():
    from dataclasses import replace

    from ffspace.errors import ProblemFileError

    problem = replace(load_problem(REPO_DIR / "problems" / "crain_ulrich.toml"), ee_frame="end_efector")
    with pytest.raises(ProblemFileError, match=r"crain_ulrich\.toml: model\.ee_frame: .*unknown end-effector "
                                               r"frame 'end_efector'; link frames: .*'end_effector'"):
        load_context(problem)


def test_the_progress_line_names_the_bound_violation_that_drives_a_refinement():
    from types import SimpleNamespace

    from ffspace.space.pipeline import _progress_line

    lines: list[str] = []
    record = SimpleNamespace(iteration=0, intervals=4, degrees=[10] * 4, n_variables=100, nlp_iterations=7,
                             status="Solve_Succeeded", objective=1.0, error=1e-7, violation=7.7e-4,
                             build_s=0.1, solve_s=0.2)
    _progress_line(lines.append)(record)
    _progress_line(lines.append)(SimpleNamespace(**{**record.__dict__, "violation": 0.0}))
    assert "max rel. error 1.00e-07, bound/path violation 7.7e-04" in lines[0]
    assert "violation" not in lines[1]


@pytest.mark.parametrize("objective", ["shoulder", "base_com"])
def test_trajectory_csv_replays_the_verified_motion_with_linear_torques(tmp_path, context, objective):
    # What is verified is what a user gets (issue 19, item 5): the paper's bang-bang optimum
    # ("shoulder": two elbow switches) and a singular one ("base_com"), re-simulated by numeric
    # Pinocchio from trajectory.csv alone with the torques interpolated linearly between rows,
    # end where the file says.  With the 2001 uniform rows only, the paper's missed by 1.4e-3.
    import pinocchio as pin

    from ffspace.space.resimulation import resimulate_pinocchio

    result = solve(load_problem(PAPER, objective=objective), context=context)
    assert result.optimal, result.record()["reason"]
    write_results_dir(tmp_path / "out", result, figures=False)
    traj = Trajectory.read_csv(tmp_path / "out" / "trajectory.csv")
    breaks = traj.t[0] + (traj.t[-1] - traj.t[0]) * result.solution.mesh.breaks[1:-1]
    assert np.all(np.isin(breaks, traj.t))  # a row at each break, and one just before it
    assert np.all(np.min(np.abs(traj.t[:, None] - (breaks - 1e-9 * 4.0)[None, :]), axis=0) < 1e-15)

    def tau_of_t(ts):
        return np.column_stack([np.interp(ts, traj.t, traj.tau[:, j]) for j in range(traj.tau.shape[1])])

    q_pin = traj.to_pinocchio(context.servicer)
    _, q, v = resimulate_pinocchio(context.servicer, q_pin[0], traj.v[0], tau_of_t, traj.t, steps_per_interval=4)
    miss_q = np.abs(pin.difference(context.servicer.model, q_pin[-1], q[-1])).max()
    miss_v = np.abs(v[-1] - traj.v[-1]).max()
    # as close as the optimiser's own re-simulation (exact per-interval controls) came to the file
    verification = result.solution.verification
    assert verification is not None
    assert max(miss_q, miss_v) <= verification.max_state_error + 1e-7, (miss_q, miss_v, verification)
