"""Tests of ffspace.space.formulations.spatial: the 6-DoF floating base in the one pipeline."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from ffspace.dynamics import SymbolicDynamics
from ffspace.errors import ProblemFileError
from ffspace.model import load_servicer
from ffspace.model.mount import mount_arm
from ffspace.ocp import Mesh
from ffspace.results import write_results_dir
from ffspace.space import EETarget, load_context, load_problem, solve
from ffspace.space._quaternion import attitude_angle
from ffspace.space.formulations import PlanarFormulation, SpatialFormulation
from ffspace.space.motion import evaluate_motion
from ffspace.space.problem_file import parse_problem
from ffspace.space.resimulation import resimulate_pinocchio
from ffspace.trajectory import Trajectory
from conftest import REPO_DIR

JOINTS = ("j1", "j2", "j3")
Q0 = {"j1": 0.0, "j2": 0.3, "j3": -0.6}
QF = {"j1": 1.0, "j2": -0.4, "j3": 0.5}


def _link(name, mass, com, moment):
    return (f'<link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/>'
            f'<inertia ixx="{moment}" ixy="0" ixz="0" iyy="{moment}" iyz="0" izz="{moment}"/>'
            "</inertial></link>")


def _joint(name, parent, child, axis, xyz):
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>'
            '<limit lower="-2.5" upper="2.5" effort="5" velocity="2"/></joint>')


# A 3-DoF spatial arm: a yaw joint, then two pitch joints (not planar: it leaves any plane).
ARM_URDF = (
    '<?xml version="1.0"?>\n<robot name="arm3">\n'
    + _link("arm_root", 1.0, "0 0 0.05", 0.01)
    + _link("l1", 2.0, "0 0 0.15", 0.2)
    + _link("l2", 2.0, "0.3 0 0", 0.3)
    + _link("l3", 1.5, "0.25 0 0", 0.3)
    + '<link name="tool0"/>'
    + _joint("j1", "arm_root", "l1", "0 0 1", "0 0 0.1")
    + _joint("j2", "l1", "l2", "0 1 0", "0 0 0.3")
    + _joint("j3", "l2", "l3", "0 1 0", "0.6 0 0")
    + '<joint name="tool_fixed" type="fixed"><parent link="l3"/><child link="tool0"/>'
      '<origin xyz="0.5 0 0"/></joint>'
    + "\n</robot>\n"
)


def mount_arm3(folder: Path) -> Path:
    """``folder/servicer.urdf``: ARM_URDF on a 40 kg free-flying base, the servicer these tests and others use."""
    arm = folder / "arm3.urdf"
    arm.write_text(ARM_URDF)
    return mount_arm(arm, 40.0, (1.5, 2.0, 2.5), (0.1, 0.0, 0.3), out_path=folder / "servicer.urdf",
                     base_kind="spatial")


def arm3_problem_toml(urdf: str) -> str:
    """A least-effort move of the arm3 servicer in 3 s on one coarse mesh, as a problem file's text."""
    return f"""
[model]
urdf = "{urdf}"
[time]
tf = 3.0
[objective]
name = "effort"
[initial]
joints = {{ j1 = 0.0, j2 = 0.3, j3 = -0.6 }}
[final]
joints = {{ j1 = 1.0, j2 = -0.4, j3 = 0.5 }}
joint_rates = {{ j1 = 0.0, j2 = 0.0, j3 = 0.0 }}
[bounds]
torque = {{ j1 = 4.0, j2 = 4.0, j3 = 4.0 }}
[solver]
intervals = 3
degree = 6
max_mesh_iterations = 1
"""


@pytest.fixture(scope="module")
def model_side(tmp_path_factory):
    servicer = load_servicer(mount_arm3(tmp_path_factory.mktemp("spatial")))
    return servicer, SymbolicDynamics(servicer.model)


def _problem(servicer, objective="effort", final=True, tf=3.0, intervals=3, degree=6, **extra):
    raw = {"model": {"urdf": str(servicer.urdf_path)}, "time": {"tf": tf}, "objective": {"name": objective},
           "initial": {"joints": dict(Q0), "joint_rates": {j: 0.0 for j in JOINTS}},
           "final": {"joint_rates": {j: 0.0 for j in JOINTS}},
           "bounds": {"torque": {j: 4.0 for j in JOINTS}},
           "solver": {"intervals": intervals, "degree": degree, "tolerance": 1e-6, "max_mesh_iterations": 2}}
    if final:
        raw["final"]["joints"] = dict(QF)
    for key, value in extra.items():
        raw[key] = value
    return parse_problem(raw)


def _solve(problem, servicer, **options):
    return solve(problem, load_context(problem, servicer=servicer), **options)


@pytest.fixture(scope="module")
def effort_result(model_side):
    servicer, _ = model_side
    return _solve(_problem(servicer, "effort"), servicer, n_samples=301, mesh=Mesh.uniform(3, 8), refine=False)


@pytest.fixture(scope="module")
def attitude_result(model_side, effort_result):
    servicer, _ = model_side
    # warm-started from the least-effort motion, as the examples do
    return _solve(_problem(servicer, "attitude+0.01*effort"), servicer, n_samples=301,
                  mesh=Mesh.uniform(3, 8), refine=False, guess=effort_result)


def test_dynamics_do_not_depend_on_base_pose(model_side):
    # the transcription evaluates the dynamics at base pose identity: check that this is exact
    servicer, _ = model_side
    model = servicer.model
    data = model.createData()
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v = rng.normal(size=model.nv)
        tau = np.r_[np.zeros(6), rng.normal(size=3)]
        q_id = q.copy()
        q_id[:7] = [0, 0, 0, 0, 0, 0, 1]
        np.testing.assert_allclose(pin.aba(model, data, q, v, tau), pin.aba(model, data, q_id, v, tau),
                                   atol=1e-12)


def test_attitude_angle_known_rotations():
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    quat0 = pin.Quaternion(pin.exp3(0.2 * axis)).coeffs()
    quat = pin.Quaternion(pin.exp3(0.2 * axis) @ pin.exp3(0.7 * np.array([0.0, 0.0, 1.0]))).coeffs()
    assert attitude_angle(quat0, quat) == pytest.approx(0.7, abs=1e-12)
    # q and -q are the same attitude
    assert attitude_angle(quat0, -quat) == pytest.approx(0.7, abs=1e-12)
    assert attitude_angle(quat0, np.vstack([quat0, 3.0 * quat])) == pytest.approx([0.0, 0.7], abs=1e-7)


def test_rkmk_integrator_converges_at_fourth_order(model_side):
    # against an ambient-coordinate integration (quaternion ODE, scipy DOP853) of the same torques
    servicer, _ = model_side
    model = servicer.model
    data = model.createData()
    q0 = pin.neutral(model)
    q0[7:] = [0.2, 0.4, -0.3]
    v0 = np.r_[0.1, -0.2, 0.05, 0.3, -0.4, 0.5, 0.6, -0.5, 0.4]

    def tau_of_t(t):
        t = np.atleast_1d(t)
        return np.column_stack([np.sin(2 * t), np.cos(3 * t), 0.5 * t])

    def rhs(t, y):
        q, v = y[:model.nq], y[model.nq:]
        quat = q[3:7] / np.linalg.norm(q[3:7])
        R = pin.Quaternion(quat).matrix()
        e, w, om = quat[:3], quat[3], v[3:6]
        qdot = np.r_[R @ v[:3], 0.5 * (w * om + np.cross(e, om)), -0.5 * e @ om, v[6:]]
        a = pin.aba(model, data, np.r_[q[:3], quat, q[7:]], v, np.r_[np.zeros(6), tau_of_t(t)[0]])
        return np.r_[qdot, a]

    ref = solve_ivp(rhs, (0.0, 2.0), np.r_[q0, v0], method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
    errors = []
    for steps in (100, 200):
        _, qs, vs = resimulate_pinocchio(servicer, q0, v0, tau_of_t, [0.0, 2.0], steps)
        dq = pin.difference(model, qs[-1], ref[:model.nq])
        errors.append(np.linalg.norm(np.r_[dq, vs[-1] - ref[model.nq:]]))
    assert errors[1] < 1e-5
    assert errors[0] / errors[1] > 12.0  # 16 for order 4


def test_solution_is_optimal_and_quaternion_stays_unit(effort_result):
    res = effort_result
    assert res.optimal, res.status
    # Gauss collocation conserves |quat| at the mesh points to the NLP tolerance...
    assert res.checks["quat_norm_error_mesh"] < 1e-8
    # ... and the state polynomial stays close in between
    assert res.checks["quat_norm_error_samples"] < 1e-6
    assert res.checks["quat_norm_error_pinocchio"] < 1e-12
    # the base really turns, so the check above is not vacuous
    metrics = res.motion.metrics()
    assert metrics["attitude_max_abs_rad"] > 1e-3
    assert metrics["attitude_max_abs_rad"] == pytest.approx(res.motion.attitude_max_abs_rad)
    # a sweep or a study reads the same attitude keys from either base
    planar = load_context(load_problem(REPO_DIR / "problems" / "crain_ulrich.toml")).formulation.coords
    t = np.linspace(0.0, 1.0, 5)
    planar_metrics = evaluate_motion(planar, "end_effector", t, np.zeros((5, 5)), np.zeros((5, 5)),
                                     np.zeros((5, 2))).metrics()
    assert {k for k in metrics if k.startswith("attitude")} == {k for k in planar_metrics if k.startswith("attitude")}
    np.testing.assert_allclose(np.linalg.norm(res.motion.q[:, 3:7], axis=1), 1.0, atol=1e-12)
    # final joints reached at rest
    np.testing.assert_allclose(res.motion.q[-1, 7:], [QF[j] for j in JOINTS], atol=1e-7)
    np.testing.assert_allclose(res.motion.v[-1, 6:], 0.0, atol=1e-7)


def test_resimulation_with_numeric_pinocchio_matches(effort_result, model_side):
    servicer, _ = model_side
    model = servicer.model
    sol = effort_result.solution
    breaks = sol.t0 + (sol.tf - sol.t0) * sol.mesh.breaks
    q0, v0 = effort_result.space_ocp.data["q0"], effort_result.space_ocp.data["v0"]
    ts, q_sim, v_sim = resimulate_pinocchio(servicer, q0, v0, sol.u, breaks, 150)
    x = sol.x(ts)
    q_pol = x[:, :model.nq].copy()
    q_pol[:, 3:7] /= np.linalg.norm(q_pol[:, 3:7], axis=1, keepdims=True)
    dq = np.array([pin.difference(model, a, b) for a, b in zip(q_sim, q_pol)])
    assert np.abs(dq).max() < 1e-5
    assert np.abs(v_sim - x[:, model.nq:]).max() < 1e-5
    # and at tf the simulated servicer is where the solution says
    assert np.abs(dq[-1]).max() < 1e-6
    assert effort_result.checks["pinocchio_ok"]


def test_momentum_stays_zero(effort_result, model_side):
    servicer, _ = model_side
    model = servicer.model
    data = model.createData()
    assert effort_result.checks["max_abs_momentum"] < 1e-5
    sol = effort_result.solution
    q0, v0 = effort_result.space_ocp.data["q0"], effort_result.space_ocp.data["v0"]
    _, q_sim, v_sim = resimulate_pinocchio(servicer, q0, v0, sol.u,
                                           sol.t0 + (sol.tf - sol.t0) * sol.mesh.breaks, 50)
    h = np.array([np.asarray(pin.computeCentroidalMomentum(model, data, q, v).vector)
                  for q, v in zip(q_sim, v_sim)])
    assert np.abs(h).max() < 1e-7  # RK4 truncation; the momentum of the arm alone is O(1)
    # and the arm does exert a wrench on the base (the zero momentum is not a base at rest)
    assert np.abs(effort_result.motion.w_com[:, 3:]).max() > 1e-2


def test_minimising_attitude_disturbance_beats_effort(effort_result, attitude_result):
    assert attitude_result.optimal, attitude_result.status
    att = attitude_result.motion.metrics()
    eff = effort_result.motion.metrics()
    assert att["integral_omega_sq"] < eff["integral_omega_sq"]
    assert att["attitude_max_abs_rad"] < eff["attitude_max_abs_rad"]
    assert att["integral_effort"] > eff["integral_effort"]  # it costs effort


def test_trajectory_csv_has_pinocchio_columns(effort_result, model_side, tmp_path):
    servicer, _ = model_side
    out = write_results_dir(tmp_path / "run", effort_result, figures=False)
    traj = Trajectory.read_csv(out / "trajectory.csv")
    assert traj.q_names == servicer.q_names
    assert traj.v_names == servicer.v_names
    assert traj.tau_names == JOINTS
    for axis in ("fx", "fy", "fz", "mx", "my", "mz"):
        assert f"w_com:{axis}" in traj.extra and f"w_shoulder:{axis}" in traj.extra
    np.testing.assert_allclose(traj.extra["w_com:mz"], effort_result.motion.w_com[:, 5])
    traj.check_matches(servicer)
    import json

    record = json.loads((out / "solution.json").read_text())
    assert record["status"] == "optimal"
    assert record["attitude"]["final_rad"] == pytest.approx(effort_result.motion.attitude[-1])
    assert not list(tmp_path.glob(".run.*"))  # no temporary directory left behind


def test_ee_target_reached(model_side, effort_result):
    servicer, dynamics = model_side
    # a target the arm can reach: the end pose of the effort solution, joints free at tf
    p_target = effort_result.motion.ee_position[-1] + np.array([0.0, 0.05, -0.05])
    target = EETarget.from_rpy(p_target)
    res = _solve(replace(_problem(servicer, "effort", final=False), ee_target=target), servicer,
                 n_samples=101, mesh=Mesh.uniform(3, 8), refine=False)
    assert res.optimal, res.status
    np.testing.assert_allclose(res.motion.ee_position[-1], p_target, atol=1e-6)
    assert res.checks["pinocchio_final_ee_error_m"] < 1e-5


def test_unreachable_target_is_reported_not_optimal(model_side):
    servicer, dynamics = model_side
    # Far beyond the reach radius (1.76 m from the centre of mass): refused before solving.
    far = replace(_problem(servicer, "effort", final=False), ee_target=EETarget.from_rpy([5.0, 0.0, 0.0]))
    with pytest.raises(ProblemFileError, match="out of reach"):
        _solve(far, servicer)
    # Inside the radius but beyond what any configuration gives (sampled: 1.68 m from the
    # centre of mass): the optimiser must say it failed.
    com0 = pin.centerOfMass(servicer.model, servicer.model.createData(),
                            np.concatenate([[0, 0, 0, 0, 0, 0, 1], list(Q0.values())]))
    target = EETarget.from_rpy(com0 + np.array([1.72, 0.0, 0.0]))
    res = _solve(replace(_problem(servicer, "effort", final=False, intervals=2, degree=4), ee_target=target),
                 servicer, n_samples=51, refine=False, solver_options={"ipopt": {"max_iter": 60}})
    assert not res.optimal
    assert res.status != "optimal"
    assert res.record()["status"] == res.status


def test_bad_input_is_reported(model_side, tmp_path):
    servicer, dynamics = model_side
    bad = _problem(servicer)
    bad = type(bad)(**{**bad.__dict__, "torque_bounds": {"wrist": 1.0}})
    with pytest.raises(ProblemFileError, match="no arm joint 'wrist'"):
        bad.bind(servicer)
    with pytest.raises(ProblemFileError, match="final.joints"):
        _problem(servicer, final=False).bind(servicer)
    not_unit = _problem(servicer, initial={"joints": dict(Q0), "base_pose": {"qw": 2.0}})
    with pytest.raises(ProblemFileError, match="initial.base_pose.*must be unit"):
        not_unit.bind(servicer)
    planar_base = _problem(servicer, initial={"joints": dict(Q0), "base_twist": {"omega": 0.1}})
    with pytest.raises(ProblemFileError, match="initial.base_twist"):
        planar_base.bind(servicer)
    planar_pose = _problem(servicer, initial={"joints": dict(Q0), "base_pose": {"theta": 0.1}})
    with pytest.raises(ProblemFileError, match="initial.base_pose.theta.*x, y, z, qx, qy, qz, qw"):
        planar_pose.bind(servicer)
    with pytest.raises(ProblemFileError, match="solver.formulation"):
        _problem(servicer, solver={"formulation": "full"}).bind(servicer)


def test_problem_file_spatial_keys(model_side, tmp_path):
    servicer, _ = model_side
    text = f"""
[model]
urdf = "{servicer.urdf_path}"
[time]
tf = 2.0
[objective]
name = "base_com + 0.01*effort"
[initial]
joints = {{ j1 = 0.0, j2 = 0.3, j3 = -0.6 }}
base_pose = {{ x = 1.0, qz = 0.6, qw = 0.8 }}
[target]
ee_position = [0.5, 0.2, 0.8]
ee_rpy = [0.0, "pi/2", 0.0]
[bounds]
torque = {{ j1 = 4.0, j2 = 4.0, j3 = 4.0 }}
"""
    path = tmp_path / "p.toml"
    path.write_text(text.replace('"pi/2"', "1.5707963267948966"))
    problem = load_problem(path)
    target = problem.ee_target
    assert problem.objective.weights == {"base_com": 1.0, "effort": 0.01}
    np.testing.assert_allclose(target.position, [0.5, 0.2, 0.8])
    np.testing.assert_allclose(target.rpy(), [0.0, np.pi / 2, 0.0], atol=1e-9)
    np.testing.assert_allclose(problem.bind(servicer).base_pose0, [1.0, 0, 0, 0, 0, 0.6, 0.8])
    path.write_text(text.replace('"pi/2"', "1.0").replace("qz = 0.6", "qz = 0.7"))
    with pytest.raises(ProblemFileError, match="initial.base_pose"):
        load_problem(path).bind(servicer)
    path.write_text(text.replace('"pi/2"', "1.0").replace("ee_position", "ee_place"))
    with pytest.raises(ProblemFileError, match="target.ee_place"):
        load_problem(path)


def test_ur5_smoke(erd_arm_urdfs, tmp_path):
    out = mount_arm(erd_arm_urdfs["ur5"], 200.0, (20.0, 20.0, 20.0), (0.0, 0.0, 0.5),
                    out_path=tmp_path / "ur5_servicer.urdf", base_kind="spatial")
    servicer = load_servicer(out)
    joints = servicer.arm_joint_names
    q0 = dict(zip(joints, [0.0, -1.2, 1.5, -1.8, -1.57, 0.0]))
    qf = dict(zip(joints, [0.8, -1.0, 1.2, -1.6, -1.57, 0.3]))
    problem = parse_problem({
        "model": {"urdf": str(out)}, "time": {"tf": 3.0}, "objective": {"name": "effort"},
        "initial": {"joints": q0}, "final": {"joints": qf, "joint_rates": {j: 0.0 for j in joints}},
        "bounds": {"torque": {j: 30.0 for j in joints}},
        "solver": {"intervals": 2, "degree": 6}})
    res = _solve(problem, servicer, n_samples=101, refine=False)
    assert res.solution.success
    assert res.checks["quat_norm_error_mesh"] < 1e-8
    assert res.checks["pinocchio_max_q_error"] < 1e-4
    assert res.motion.metrics()["attitude_final_rad"] > 1e-4


def test_problem_file_dispatch_and_solve_file(model_side, tmp_path, paper_urdf):
    servicer, _ = model_side
    # the same move on a finer mesh, refined as the defaults say
    text = arm3_problem_toml(str(servicer.urdf_path)).replace("degree = 6\nmax_mesh_iterations = 1\n", "degree = 8\n")
    assert "degree = 8\n" in text and "max_mesh_iterations" not in text
    path = tmp_path / "spatial.toml"
    path.write_text(text)
    # the URDF's floating root joint makes it spatial (the model decides, not the file's keys);
    # the paper's problem is planar
    assert isinstance(load_context(load_problem(path)).formulation, SpatialFormulation)
    paper = Path(__file__).resolve().parents[1] / "problems" / "crain_ulrich.toml"
    assert isinstance(load_context(load_problem(paper)).formulation, PlanarFormulation)
    result = solve(load_problem(path), refine=False, n_samples=51)
    assert result.optimal, result.status
    np.testing.assert_allclose(result.motion.q[-1, 7:], [QF[j] for j in JOINTS], atol=1e-7)


def test_spatial_solve_writes_its_figures(effort_result, tmp_path):
    out = write_results_dir(tmp_path / "run", effort_result)
    for name in ("joint_torques.png", "end_effector_path.png", "base_attitude_angle.png",
                 "reaction_wrench_base_com.png"):
        assert (out / name).stat().st_size > 1000, name


def test_lie_bracket_against_cross_products():
    from ffspace.space.resimulation import _bracket

    rng = np.random.default_rng(0)
    for _ in range(5):
        x, y = rng.normal(size=9), rng.normal(size=9)
        expected = np.zeros(9)
        expected[0:3] = np.cross(x[3:6], y[0:3]) - np.cross(y[3:6], x[0:3])
        expected[3:6] = np.cross(x[3:6], y[3:6])
        np.testing.assert_allclose(_bracket(x, y), expected, atol=1e-14)


def test_keep_out_clearance_is_reported_in_the_base_frame(tmp_path):
    # the clearance in solution.json against numeric Pinocchio: the end effector of the sampled
    # motion, seen from the base link
    urdf = mount_arm3(tmp_path)
    text = arm3_problem_toml(str(urdf)) + """
[constraints]
keep_out = [{ center = [0.3, 0.2, 0.6], radius = 0.05 }]
"""
    (tmp_path / "p.toml").write_text(text)
    result = solve(load_problem(tmp_path / "p.toml"))
    (reported,) = result.record()["keep_out"]
    model = result.context.servicer.model
    data = model.createData()
    frame = result.context.servicer.ee_frame_id
    distances = []
    for q in result.motion.q:
        pin.framesForwardKinematics(model, data, q)
        base_M_ee = data.oMi[1].actInv(data.oMf[frame])
        distances.append(np.linalg.norm(base_M_ee.translation - [0.3, 0.2, 0.6]) - 0.05)
    assert reported["min_clearance_m"] == pytest.approx(min(distances), abs=1e-6)
    assert reported["min_clearance_m"] >= -1e-5


def test_the_pinocchio_re_simulation_takes_steps_enough_for_its_tolerance(effort_result):
    # a fixed step count verified the integrator, not the solution (a Kinova wrist: 1.2e-4 at 100
    # steps per interval, 2.4e-5 at 400): the steps double until two runs agree
    from ffspace.space.formulations.spatial import _resimulate_to
    from ffspace.space.formulations.spatial import torque_function
    from ffspace.space.resimulation import resimulate_pinocchio

    res = effort_result
    sol, servicer = res.solution, res.context.servicer
    nq, nv = servicer.model.nq, servicer.model.nv
    x0 = sol.x(sol.t0)
    q0 = x0[:nq].copy()
    q0[3:7] /= np.linalg.norm(q0[3:7])
    breaks = sol.t0 + (sol.tf - sol.t0) * sol.mesh.breaks
    tau = torque_function(res.space_ocp, sol)
    loose = _resimulate_to(servicer, q0, x0[nq:], tau, breaks, 10, 1e-3)
    tight = _resimulate_to(servicer, q0, x0[nq:], tau, breaks, 10, 1e-9)
    assert loose[3] < tight[3] <= 1600
    _, _, v_ref = resimulate_pinocchio(servicer, q0, x0[nq:], tau, breaks, 1600)
    # the tight run's own error is what it promised, against a run with the most steps
    stride = 1600 // tight[3]
    assert np.abs(tight[2] - v_ref[::stride]).max() < 1e-8
    assert res.checks["pinocchio_steps_per_interval"] >= 200
