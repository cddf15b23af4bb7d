"""Reaction wheels and the actuation modes (ffspace.model.wheels, ffspace.space.actuation).

The known answer: a single wheel about the plane normal on the paper's planar servicer holds
the bus attitude exactly while the arm moves, its momentum at every instant equal and opposite
to the angular momentum of bus and arm (computed here body by body with numeric Pinocchio).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import PAPER_URDF, REPO_DIR

from ffspace.checks.invariants import check_invariants
from ffspace.cli import main
from ffspace.dynamics import SymbolicDynamics
from ffspace.dynamics.coordinates import PlanarCoordinates
from ffspace.errors import ChoiceError, FFSpaceError, ModelError, ProblemFileError
from ffspace.model import load_servicer
from ffspace.model.mount import mount_arm
from ffspace.model.wheels import WheelSpec, add_wheels
from ffspace.space import load_problem, parse_objective, solve
from ffspace.space.formulations.planar import _planar_base_reaction

WHEEL = WheelSpec(count=1, inertia_kgm2=2.0, torque_max_nm=20.0, speed_max_rad_s=100.0, mass_kg=1.0)

_INERTIAL = ('<inertial><origin xyz="0.2 0 0"/><mass value="2"/>'
             '<inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>')


def _arm(path: Path) -> Path:
    """A two-joint arm turning about z, its tool frame at the tip."""
    joint = ('<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/><origin xyz="{x} 0 0"/>'
             '<axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="5" velocity="1"/></joint>')
    path.write_text(
        '<?xml version="1.0"?>\n<robot name="flat">\n'
        f'<link name="arm_root">{_INERTIAL}</link><link name="upper">{_INERTIAL}</link>'
        f'<link name="fore">{_INERTIAL}</link><link name="tool0"/>'
        + joint.format(n="j1", p="arm_root", c="upper", x=0) + joint.format(n="j2", p="upper", c="fore", x=0.4)
        + '<joint name="tool" type="fixed"><parent link="fore"/><child link="tool0"/><origin xyz="0.4 0 0"/></joint>'
        + "\n</robot>\n")
    return path


@pytest.fixture(scope="module")
def wheeled_paper(tmp_path_factory) -> Path:
    """The paper's servicer with one reaction wheel about the plane normal (2 kg m^2, 20 N m, 100 rad/s)."""
    tree = ET.parse(PAPER_URDF)
    add_wheels(tree.getroot(), "base", WHEEL, "planar")
    path = tmp_path_factory.mktemp("wheeled") / "paper_wheel.urdf"
    tree.write(path)
    return path


def _paper_problem(folder: Path, urdf: Path, mode: str, objective: str, extra: str = "", **replace: str) -> Path:
    text = (REPO_DIR / "problems" / "crain_ulrich.toml").read_text(encoding="utf-8")
    text = text.replace('urdf = "../robots/crain_ulrich_2dof.urdf"', f'urdf = "{urdf}"')
    text = text.replace('name = "shoulder"', f'name = "{objective}"')
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    text += f'\n[actuation]\nmode = "{mode}"\n{extra}'
    path = folder / f"{mode}.toml"
    path.write_text(text, encoding="utf-8")
    return path


# -- the model ------------------------------------------------------------------------------------------------


def test_mount_puts_wheels_on_the_bus(tmp_path):
    arm = _arm(tmp_path / "arm.urdf")
    out = mount_arm(arm, 500.0, (50, 50, 50), (0.5, 0, 0), out_path=tmp_path / "s.urdf", base_kind="planar",
                    wheels=WheelSpec(2, 0.3, 1.5, 200.0))
    servicer = load_servicer(out)
    model = servicer.model
    assert servicer.wheel_joint_names == ("reaction_wheel_1", "reaction_wheel_2")
    assert servicer.ee_frame == "tool0"  # the rotors are leaves too: the end effector stays the arm's tip
    for name in servicer.wheel_joint_names:
        j = model.getJointId(name)
        assert model.parents[j] == 1 and model.joints[j].nq == 2 and model.joints[j].nv == 1  # continuous
        assert model.effortLimit[model.joints[j].idx_v] == 1.5
        assert model.velocityLimit[model.joints[j].idx_v] == 200.0
        assert model.inertias[j].inertia[2, 2] == pytest.approx(0.3)
    np.testing.assert_allclose(servicer.wheel_axes_base(), [[0, 0, 1], [0, 0, 1]])
    # the shoulder of the reaction is the arm's first joint, not a wheel
    assert [model.names[j] for j in servicer.shoulder_joint_ids] == ["j1"]
    spatial = load_servicer(mount_arm(arm, 500.0, (50, 50, 50), (0.5, 0, 0), out_path=tmp_path / "sp.urdf",
                                      base_kind="spatial", wheels=WheelSpec(3, 0.3, 1.5, 200.0)))
    np.testing.assert_allclose(spatial.wheel_axes_base(), np.eye(3), atol=1e-12)
    assert all(spatial.model.joints[spatial.model.getJointId(n)].nq == 1 for n in spatial.wheel_joint_names)


def test_mount_wheel_options_are_checked(tmp_path, capsys):
    arm = _arm(tmp_path / "arm.urdf")
    common = ["mount", str(arm), "--base-mass", "500", "--base-inertia", "50", "50", "50", "--mount-xyz", "0.5",
              "0", "0", "--planar", "-o", str(tmp_path / "s.urdf")]
    assert main([*common, "--wheels", "1", "--wheel-inertia", "0.3"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--wheel-torque-max" in err and "--wheel-speed-max" in err and "\n" not in err
    assert main([*common, "--wheels", "1", "--wheel-inertia", "-1", "--wheel-torque-max", "1",
                 "--wheel-speed-max", "1"]) == 2
    assert "--wheel-inertia" in capsys.readouterr().err
    assert main([*common, "--wheel-speed-max", "10"]) == 2
    assert "needs --wheels" in capsys.readouterr().err
    with pytest.raises(ModelError, match="spatial base takes 1"):
        mount_arm(arm, 500.0, (50, 50, 50), (0.5, 0, 0), out_path=tmp_path / "x.urdf", base_kind="spatial",
                  wheels=WheelSpec(4, 0.3, 1.5, 200.0))
    assert main([*common, "--wheels", "1", "--wheel-inertia", "0.3", "--wheel-torque-max", "1",
                 "--wheel-speed-max", "50"]) == 0
    assert "1 reaction wheel(s) (reaction_wheel_1)" in capsys.readouterr().out


def test_momentum_of_bus_arm_and_wheels_is_conserved(wheeled_paper):
    servicer = load_servicer(wheeled_paper)
    dynamics = SymbolicDynamics(servicer.model, wheels=servicer.wheel_joint_names)
    results = {r.name: r for r in check_invariants(servicer.model, dynamics, samples=5, seed=3)}
    assert all(r.passed for r in results.values()), [str(r) for r in results.values() if not r.passed]
    # random torques on every joint, the wheel's included: the momentum drifts by the RK4 error only
    assert results["momentum_conservation"].max_rel_err < 1e-10
    assert results["reaction_wrench_newton_euler"].max_abs_err < 1e-10


def test_reaction_on_the_bus_counts_the_wheel(wheeled_paper):
    servicer = load_servicer(wheeled_paper)
    dynamics = SymbolicDynamics(servicer.model, wheels=servicer.wheel_joint_names)
    coords = PlanarCoordinates(servicer, dynamics)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v = rng.standard_normal(coords.n), rng.standard_normal(coords.n)
        # a free-floating acceleration (base unactuated), the wheel's motor torque among the torques
        a = np.array(coords.forward_dynamics(q, v, rng.standard_normal(coords.n_arm))).ravel()
        w_shoulder, w_com = (np.array(w).ravel() for w in coords.reaction_wrench(q, v, a))
        fast_shoulder, fast_com = (float(x) for x in _planar_base_reaction(coords, q, v, a))
        # the Newton-Euler shortcut of the formulation (base momentum rate) against the RNEA sum over the
        # base's children, the wheel among them
        assert fast_com == pytest.approx(w_com[5], abs=1e-9)
        assert fast_shoulder == pytest.approx(w_shoulder[5], abs=1e-9)
    # the shoulder is the arm's: the moment about it differs from the one about the base CM by the lever of
    # the force from the CM to the arm's first joint, not to the wheel (which sits at the CM)
    model = servicer.model
    d = model.jointPlacements[model.getJointId("shoulder")].translation - model.inertias[1].lever
    assert np.linalg.norm(d[:2]) > 0.1
    force = w_com[:3]
    assert w_shoulder[5] == pytest.approx(w_com[5] - (d[0] * force[1] - d[1] * force[0]), abs=1e-9)


# -- the known answer: one wheel holds the paper's bus -------------------------------------------------------


def _momentum_of_bus_and_arm_z(model: pin.Model, q_pin: np.ndarray, v_pin: np.ndarray, wheel: int) -> float:
    """Angular momentum about the world z axis (through the origin) of every body but the wheel rotor."""
    data = model.createData()
    pin.forwardKinematics(model, data, q_pin, v_pin)
    total = 0.0
    for j in range(1, model.njoints):
        if j == wheel:
            continue
        h_world = data.oMi[j].act(model.inertias[j] * data.v[j])
        total += float(h_world.angular[2])
    return total


def test_one_wheel_holds_the_paper_bus_exactly(wheeled_paper, tmp_path):
    # the paper's |tau| <= 3 N m cannot move the arm in 4 s once the bus is held (IPOPT: infeasible; a held
    # bus makes the arm heavier), so the arm gets 6 N m here
    arm_6nm = {"torque = { shoulder = 3.0, elbow = 3.0 }": "torque = { shoulder = 6.0, elbow = 6.0 }",
               "regularisation = 0": ""}
    held = solve(load_problem(_paper_problem(tmp_path, wheeled_paper, "attitude_controlled", "effort", **arm_6nm)))
    assert held.status == "optimal"
    motion = held.motion
    assert np.max(np.abs(motion.attitude)) < 1e-9
    record = held.record()["actuation"]
    # everything at rest at tf, the bus held: the wheel ends at rest too (zero total momentum)
    assert abs(record["wheel_momentum_final_nms"][0]) < 1e-8
    assert record["wheel_momentum_peak_nms"][0] > 1.0  # it did work
    # at every sample the wheel's momentum is minus that of bus and arm (Pinocchio, body by body), to the
    # accuracy the collocated motion meets the dynamics (the mesh tolerance is 1e-6; measured 1e-6 relative)
    servicer = held.servicer
    coords = held.context.formulation.coords
    wheel = servicer.model.getJointId("reaction_wheel_1")
    h_wheel = held.context.bound.actuation.wheels.momentum(motion.v[:, 2], motion.v[:, 3:])[:, 0]
    peak = record["wheel_momentum_peak_nms"][0]
    for k in range(0, len(motion.t), 20):
        q_pin, v_pin = coords.to_pinocchio(motion.q[k], motion.v[k])
        h_rest = _momentum_of_bus_and_arm_z(servicer.model, q_pin, v_pin, wheel)
        assert h_wheel[k] == pytest.approx(-h_rest, abs=1e-5 * peak)
    # the same motion task free floating: the wheel's motor is off and the bus turns
    free = solve(load_problem(_paper_problem(tmp_path, wheeled_paper, "free_floating", "effort", **arm_6nm)))
    assert free.status == "optimal"
    assert abs(free.motion.attitude_final_rad) > 0.01
    assert np.max(np.abs(free.motion.tau[:, 0])) == 0.0


def test_coordinated_least_attitude_is_zero(wheeled_paper, tmp_path):
    # bus and wheel planned together, the bus at rest at tf (else the least attitude at tf is met by a bus
    # still turning, the wheel's momentum in it).  With the paper's 3 N m the arm cannot (0.034 rad is the
    # least found): 6 N m, as above
    path = _paper_problem(tmp_path, wheeled_paper, "coordinated", "attitude_final",
                          **{"# DEFAULT: the base pose and twist are free at tf":
                             "base_twist = { omega = 0.0 }\n# DEFAULT: the base pose and twist are free at tf",
                             "torque = { shoulder = 3.0, elbow = 3.0 }": "torque = { shoulder = 6.0, elbow = 6.0 }"})
    result = solve(load_problem(path))
    assert result.status == "optimal"
    assert abs(result.motion.attitude_final_rad) < 1e-7
    assert abs(result.record()["actuation"]["wheel_momentum_final_nms"][0]) < 1e-6


def test_wheel_terms_are_the_motions(wheeled_paper, tmp_path):
    # a wheel spinning at t0 in coordinated mode: the NLP's objective and the sampled motion's agree term by term
    path = _paper_problem(tmp_path, wheeled_paper, "coordinated", "effort + wheel_saturation + wheel_momentum_final",
                          **{"joint_rates = { shoulder = 0.0, elbow = 0.0 }   # rad/s\n# DEFAULT: the base CM":
                             "joint_rates = { shoulder = 0.0, elbow = 0.0, reaction_wheel_1 = 5.0 }\n"
                             "# DEFAULT: the base CM",
                             "regularisation = 0": ""})
    result = solve(load_problem(path))
    assert result.status == "optimal"
    motion = result.motion
    h_final = result.record()["actuation"]["wheel_momentum_final_nms"][0]
    saturation = np.trapezoid((motion.v[:, 3] / 100.0) ** 2, motion.t)
    assert motion.objective_value(parse_objective("wheel_momentum_final")) == pytest.approx(h_final**2, rel=1e-9)
    assert motion.objective_value(parse_objective("wheel_saturation")) == pytest.approx(saturation, rel=1e-6)
    # (the solved objective: the file's with the regularising terms ffspace adds, see ffspace.space.reference)
    spec = result.problem.objective
    assert result.solution.objective == pytest.approx(motion.objective_value(spec), rel=1e-3)


# -- bad input: one line each, naming the key ---------------------------------------------------------------


def _bind_error(path: Path) -> str:
    from ffspace.space import load_context

    with pytest.raises(FFSpaceError) as info:
        load_context(load_problem(path))
    message = str(info.value)
    assert "\n" not in message.strip() or isinstance(info.value, ProblemFileError)
    return message


def test_attitude_controlled_without_wheels(tmp_path):
    message = _bind_error(_paper_problem(tmp_path, PAPER_URDF, "attitude_controlled", "effort"))
    assert "actuation.mode" in message and "needs reaction wheels" in message and "ffspace mount --wheels" in message


def test_wheel_over_its_speed_limit_at_t0(wheeled_paper, tmp_path):
    path = _paper_problem(tmp_path, wheeled_paper, "coordinated", "effort",
                          **{"joint_rates = { shoulder = 0.0, elbow = 0.0 }   # rad/s\n# DEFAULT: the base CM":
                             "joint_rates = { shoulder = 0.0, elbow = 0.0, reaction_wheel_1 = 150.0 }\n"
                             "# DEFAULT: the base CM"})
    message = _bind_error(path)
    assert "initial.joint_rates.reaction_wheel_1" in message and "150" in message and "100" in message


def test_misspelt_joint_lists_arm_joints_and_wheels_apart(wheeled_paper, tmp_path):
    path = _paper_problem(tmp_path, wheeled_paper, "coordinated", "effort",
                          **{"joint_rates = { shoulder = 0.0, elbow = 0.0 }   # rad/s\n# DEFAULT: the base CM":
                             "joint_rates = { shoulder = 0.0, elbow = 0.0, elbo = 0.0 }\n"
                             "# DEFAULT: the base CM"})
    message = _bind_error(path)
    assert "initial.joint_rates.elbo" in message
    arm, _, wheels = message.partition("its wheels:")
    assert "its arm joints are: shoulder, elbow" in arm and "reaction_wheel_1" not in arm
    assert "reaction_wheel_1" in wheels


def test_other_bad_actuation(wheeled_paper, tmp_path):
    assert "objective.name" in _bind_error(_paper_problem(tmp_path, PAPER_URDF, "free_floating", "wheel_energy"))
    assert "actuation.thrust_max" in _bind_error(_paper_problem(tmp_path, wheeled_paper, "attitude_controlled",
                                                                "effort", "thrust_max = 10.0\n"))
    message = _bind_error(_paper_problem(tmp_path, wheeled_paper, "coordinated", "effort", 'wheels = ["nope"]\n'))
    assert "actuation.wheels" in message and "'nope'" in message
    message = _bind_error(_paper_problem(tmp_path, PAPER_URDF, "coordinated", "effort", 'wheels = ["elbow"]\n'))
    assert "actuation.wheels" in message and "not from the base body" in message
    with pytest.raises(ChoiceError, match="free_floating"):
        load_problem(_paper_problem(tmp_path, PAPER_URDF, "hovering", "effort"))


def test_cli_refuses_attitude_control_without_wheels(tmp_path, capsys):
    path = _paper_problem(tmp_path, PAPER_URDF, "attitude_controlled", "effort")
    assert main(["solve", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "actuation.mode" in err[0]
    assert not (tmp_path / "out").exists()


def test_named_wheel_in_the_problem_file(tmp_path):
    # a continuous joint of the file's own, named as the wheel ([actuation] wheels), not by mount's name
    text = ET.parse(PAPER_URDF)
    add_wheels(text.getroot(), "base", WHEEL, "planar")
    raw = ET.tostring(text.getroot(), encoding="unicode").replace("reaction_wheel_1", "momentum_wheel")
    urdf = tmp_path / "named.urdf"
    urdf.write_text(raw)
    assert load_servicer(urdf).wheel_joint_names == ()
    path = _paper_problem(tmp_path, urdf, "attitude_controlled", "effort", 'wheels = ["momentum_wheel"]\n',
                          **{"torque = { shoulder = 3.0, elbow = 3.0 }": "torque = { shoulder = 6.0, elbow = 6.0 }",
                             "regularisation = 0": ""})
    from ffspace.space import load_context

    context = load_context(load_problem(path))
    assert context.servicer.wheel_joint_names == ("momentum_wheel",)
    assert context.bound.actuation.hold_attitude
    assert math.isfinite(context.bound.torque_max[context.servicer.wheel_indices[0]])


# -- thrusters (free_flying): the body wrench in the dynamics --------------------------------------------------


def test_thruster_wrench_dynamics_match_numeric_pinocchio(tmp_path):
    # the planar formulation's accelerations under a body wrench on the bus, against Pinocchio's ABA with the
    # same wrench as an external force on the base body
    from ffspace.space import load_context

    path = _paper_problem(tmp_path, PAPER_URDF, "free_flying", "effort + propellant",
                          "thrust_max = 50.0\ntorque_max = 5.0\n")
    context = load_context(load_problem(path))
    space_ocp = context.formulation.transcribe(context.bound)
    ocp = space_ocp.ocp
    assert space_ocp.formulation == "full"  # thrusters break the momentum conservation the reduced one rests on
    assert list(ocp.control_names[2:]) == ["thrust+:fx", "thrust+:fy", "thrust+:mz", "thrust-:fx", "thrust-:fy",
                                           "thrust-:mz"]
    np.testing.assert_allclose(ocp.u_ub[2:], [50, 50, 5, 50, 50, 5])
    coords = context.formulation.coords
    model = context.servicer.model
    data = model.createData()
    lever = np.array(model.inertias[1].lever, dtype=float)
    rng = np.random.default_rng(4)
    for _ in range(4):
        q, v = rng.standard_normal(coords.n), rng.standard_normal(coords.n)
        tau = rng.uniform(-3, 3, 2)
        split = rng.uniform(0, 25, 6)
        wrench = split[:3] - split[3:]
        a_min = np.array(ocp.f_dynamics(np.concatenate([q, v]), np.concatenate([tau, split]), [], 0.0)).ravel()[
            coords.n:]
        q_pin, v_pin = coords.to_pinocchio(q, v)
        force = np.array([wrench[0], wrench[1], 0.0])
        moment = np.array([0.0, 0.0, wrench[2]]) + np.cross(lever, force)  # about the base frame origin
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[1] = pin.Force(force, moment)
        a_pin = pin.aba(model, data, q_pin, v_pin, np.concatenate([np.zeros(3), tau]), fext)
        # the same acceleration in Pinocchio's coordinates: v_pin = T(theta) v, so a_pin = T a + dT/dtheta v omega
        h = 1e-6
        q_plus, q_minus = q.copy(), q.copy()
        q_plus[2] += h
        q_minus[2] -= h
        t_dot_v = (coords.to_pinocchio(q_plus, v)[1] - coords.to_pinocchio(q_minus, v)[1]) / (2 * h) * v[2]
        predicted = coords.to_pinocchio(q, a_min)[1] + t_dot_v
        np.testing.assert_allclose(predicted, a_pin, atol=1e-6 * max(1.0, np.abs(a_pin).max()))


def test_propellant_needs_thrusters(wheeled_paper, tmp_path):
    message = _bind_error(_paper_problem(tmp_path, wheeled_paper, "coordinated", "effort + propellant"))
    assert "objective.name" in message and "propellant" in message
    message = _bind_error(_paper_problem(tmp_path, PAPER_URDF, "free_flying", "effort"))
    assert "actuation.mode" in message and "thrust_max" in message


# -- reaction-null-space motion ------------------------------------------------------------------------------


def _reaction_null_elbow(q_shoulder_final: float) -> float:
    """The elbow angle where the paper arm's reaction-null-space curve from (0.53, 0.778) reaches the shoulder angle.

    With the base at rest and its moment zero throughout, its angular rate stays zero, so the angular momentum
    row of the mass matrix (translation eliminated) annihilates the joint rates: one direction in the 2-joint
    space, integrated here with scipy, independently of the optimiser.
    """
    from scipy.integrate import solve_ivp

    servicer = load_servicer(PAPER_URDF)
    coords = PlanarCoordinates(servicer, SymbolicDynamics(servicer.model))

    def slope(q1: float, q2: np.ndarray) -> list[float]:
        m = np.array(coords.mass_matrix([0.0, 0.0, 0.0, q1, q2[0]]))
        reduced = m[2:, 2:] - m[2:, 0:2] @ m[0:2, 2:] / m[0, 0]
        return [-reduced[0, 1] / reduced[0, 2]]

    curve = solve_ivp(slope, (0.53, q_shoulder_final), [0.778], rtol=1e-12, atol=1e-12)
    return float(curve.y[0, -1])


def test_reaction_null_space_motion_of_the_paper_arm(tmp_path):
    elbow_f = _reaction_null_elbow(0.615)
    path = _paper_problem(tmp_path, PAPER_URDF, "free_floating", "effort",
                          **{"joints = { shoulder = 0.615, elbow = -0.326 }   # paper: q1(tf) = 0.615, q2(tf) = -0.326 rad":
                             f"joints = {{ shoulder = 0.615, elbow = {elbow_f!r} }}",
                             "[solver]": "[constraints]\nreaction_null = 'attitude'\n\n[solver]"})
    result = solve(load_problem(path))
    assert result.status == "optimal"
    assert np.max(np.abs(result.motion.tau_r_com)) < 1e-8  # no moment on the base, so no rotation
    assert np.max(np.abs(result.motion.attitude)) < 1e-9
    record = result.record()["reaction_null"]
    assert record["held"] == "attitude" and record["directions"] == 1 and record["components"] == 1


def test_reaction_null_space_needs_redundancy(tmp_path):
    # the whole planar wrench is 3 components and the paper arm has 2 joints: no direction is left
    path = _paper_problem(tmp_path, PAPER_URDF, "free_floating", "effort",
                          **{"[solver]": "[constraints]\nreaction_null = 'wrench'\n\n[solver]"})
    message = _bind_error(path)
    assert "constraints.reaction_null" in message and "2 - 3 = -1" in message
    with pytest.raises(ChoiceError, match="attitude"):
        load_problem(_paper_problem(tmp_path, PAPER_URDF, "free_floating", "effort",
                                    **{"[solver]": "[constraints]\nreaction_null = 'torque'\n\n[solver]"}))


@pytest.mark.slow  # about 5 s: the figures and the baseline too
def test_cli_solve_with_a_wheel_writes_its_results(wheeled_paper, tmp_path, capsys):
    # the whole command: solve, the paper's baseline (the wheel's motor off, its angle free), figures, record
    import json

    path = _paper_problem(tmp_path, wheeled_paper, "coordinated", "attitude_final")
    assert main(["solve", str(path), "--out", str(tmp_path / "out")]) == 0
    record = json.loads((tmp_path / "out" / "solution.json").read_text())
    assert record["status"] == "optimal"
    assert record["actuation"]["mode"] == "coordinated" and record["actuation"]["wheels"] == ["reaction_wheel_1"]
    assert abs(record["metrics"]["attitude_final_rad"]) < 1e-7
    header = (tmp_path / "out" / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert "tau:reaction_wheel_1" in header and "v:reaction_wheel_1" in header


def test_spatial_thruster_wrench_dynamics_match_numeric_pinocchio(tmp_path):
    # a spatial servicer: the body wrench at the bus CM in the formulation's accelerations, against Pinocchio's
    # ABA with the wrench as an external force on the base body (about the base frame origin)
    from ffspace.space import load_context

    urdf = mount_arm(_arm(tmp_path / "arm.urdf"), 500.0, (50, 60, 70), (0.5, 0.1, 0.2), out_path=tmp_path / "s.urdf",
                     base_kind="spatial", wheels=WheelSpec(3, 0.3, 1.5, 200.0))
    problem = tmp_path / "p.toml"
    problem.write_text(
        f'[model]\nurdf = "{urdf}"\nee_frame = "tool0"\n[time]\ntf = 2.0\n[objective]\nname = "effort + propellant"\n'
        '[initial]\njoints = { j1 = 0.1, j2 = 0.2 }\n[final]\njoints = { j1 = 0.5, j2 = -0.2 }\n'
        '[actuation]\nmode = "free_flying"\nthrust_max = 20.0\ntorque_max = 2.0\n')
    context = load_context(load_problem(problem))
    ocp = context.formulation.transcribe(context.bound).ocp
    assert list(ocp.control_names[5:11]) == [f"thrust+:{c}" for c in ("fx", "fy", "fz", "mx", "my", "mz")]
    np.testing.assert_allclose(ocp.u_ub[5:], [20, 20, 20, 2, 2, 2] * 2)
    model = context.servicer.model
    data = model.createData()
    lever = np.array(model.inertias[1].lever, dtype=float)
    rng = np.random.default_rng(5)
    for _ in range(4):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        q[:7] = [0, 0, 0, 0, 0, 0, 1]  # the formulation evaluates its dynamics at the identity base pose
        v = rng.standard_normal(model.nv)
        tau = rng.uniform(-1, 1, 5)
        split = rng.uniform(0, 10, 12) * np.r_[np.ones(3), 0.1 * np.ones(3), np.ones(3), 0.1 * np.ones(3)]
        wrench = split[:6] - split[6:]
        xdot = np.array(ocp.f_dynamics(np.concatenate([q, v]), np.concatenate([tau, split]), [], 0.0)).ravel()
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[1] = pin.Force(wrench[:3], wrench[3:] + np.cross(lever, wrench[:3]))
        a_pin = pin.aba(model, data, q, v, np.concatenate([np.zeros(6), tau]), fext)
        np.testing.assert_allclose(xdot[model.nq:], a_pin, atol=1e-9 * max(1.0, np.abs(a_pin).max()))
