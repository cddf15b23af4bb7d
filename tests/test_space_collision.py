"""Collision geometry, smooth clearance rows, the exact coal check, and the problem-file keys.

The smooth rows are checked against coal's distances on the same shapes (they must never
promise more clearance than there is), the exact check against a plan that is clear at every
collocation node and collides between them, and the pipeline end to end on the paper's robot.
"""

from __future__ import annotations

import math
import sys
import warnings
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from conftest import REPO_DIR

from ffspace.errors import ChoiceError, ProblemFileError, ProblemFileErrors
from ffspace.model import load_servicer
from ffspace.ocp import Mesh
from ffspace.space import load_problem, solve
from ffspace.space.collision import (
    CollisionSpec,
    Obstacle,
    build_scene,
    check_configurations,
    configuration_distances,
    solution_configurations,
)
from ffspace.space.collision.geometry import bounding_capsule, capsule_spheres
from ffspace.space.problem_file import parse_problem

PAPER_URDF = REPO_DIR / "robots" / "crain_ulrich_2dof.urdf"
PAPER = REPO_DIR / "problems" / "crain_ulrich.toml"

# a spatial two-link arm with primitive collision shapes on a floating bus (and a panel fixed to it)
SPATIAL_URDF = """<?xml version="1.0"?>
<robot name="two_link_servicer">
  <link name="world"/>
  <joint name="float" type="floating"><parent link="world"/><child link="bus"/></joint>
  <link name="bus">
    <inertial><mass value="200"/><inertia ixx="20" ixy="0" ixz="0" iyy="20" iyz="0" izz="20"/></inertial>
    <collision><geometry><box size="0.8 0.8 0.8"/></geometry></collision>
    <collision><origin xyz="0 1.0 0"/><geometry><box size="0.4 1.2 0.02"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="bus"/><child link="l1"/><origin xyz="0 0 0.45"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="l1">
    <inertial><origin xyz="0 0 0.3"/><mass value="3"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.01"/>
    </inertial>
    <collision><origin xyz="0 0 0.3"/><geometry><cylinder radius="0.04" length="0.6"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.6"/>
    <axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="l2">
    <inertial><origin xyz="0 0 0.25"/><mass value="2"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.01"/>
    </inertial>
    <collision><origin xyz="0 0 0.25"/><geometry><box size="0.05 0.06 0.5"/></geometry></collision>
  </link>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0 0 0.5"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="l3">
    <inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <collision><origin xyz="0 0 0.1"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
</robot>
"""

ALL_SHAPES = (
    Obstacle("box", (0.1, 1.0, 0.6), (0.9, 0.0, 0.8), (0.0, 0.0, 0.3), "world", "wall"),
    Obstacle("sphere", (0.1,), (0.0, 0.6, 0.9), (0.0, 0.0, 0.0), "base", "ball"),
    Obstacle("cylinder", (0.1, 0.5), (0.0, -0.6, 0.7), (0.3, 0.0, 0.0), "world", "pipe"),
    Obstacle("capsule", (0.08, 0.4), (-0.6, -0.4, 0.7), (0.0, 0.5, 0.0), "base", "tank"),
)


def test_bounding_capsule_and_its_spheres_contain_every_point():
    rng = np.random.default_rng(1)
    points = rng.normal(size=(400, 3)) * np.array([0.4, 0.05, 0.03]) + np.array([0.2, -0.1, 0.3])
    a, b, r = bounding_capsule(points)
    seg = b - a
    s = np.clip((points - a) @ seg / (seg @ seg), 0.0, 1.0)
    assert np.all(np.linalg.norm(points - (a + np.outer(s, seg)), axis=1) <= r + 1e-12)
    # the capsule's axis is the cloud's long one, and shorter than the cloud (the caps cover the ends)
    assert abs(seg[0]) / np.linalg.norm(seg) > 0.99 and np.linalg.norm(seg) < np.ptp(points[:, 0])
    centers, radii = capsule_spheres(a, b, r)
    inside = np.min(np.linalg.norm(points[:, None, :] - centers[None], axis=2) - radii[None], axis=1)
    assert np.all(inside <= 1e-12)


def _spatial_rows(servicer, scene, margin=0.0):
    """The clearance rows of the spatial formulation's own helper, as a function of q."""
    from ffspace.dynamics import SymbolicDynamics
    from ffspace.space._quaternion import rotation_normalised
    from ffspace.space.collision import clearance_rows

    dyn = SymbolicDynamics(servicer.model)
    q = ca.SX.sym("q", servicer.model.nq)
    q_base = ca.vertcat(ca.DM([0, 0, 0, 0, 0, 0, 1]), q[7:])
    rows = clearance_rows(scene, lambda name: dyn.frame_placement(name)(q_base),
                          (q[0:3], rotation_normalised(q[3:7])), margin)
    return ca.Function("rows", [q], [ca.vertcat(*[r[0] for r in rows])])


def test_smooth_rows_never_promise_more_clearance_than_coal_measures(write_urdf):
    servicer = load_servicer(write_urdf(SPATIAL_URDF))
    scene = build_scene(servicer, CollisionSpec(obstacles=ALL_SHAPES))
    rows = _spatial_rows(servicer, scene)
    exact, smooth = [], []
    for _ in range(150):
        q = pin.randomConfiguration(servicer.model, -np.ones(servicer.nq), np.ones(servicer.nq))
        q[:3] *= 0.3  # the base moves: world obstacles are met in every base pose
        exact.append(configuration_distances(scene, q))
        smooth.append(np.array(rows(q)).ravel())
    # one row per pair of bodies: coal's least distance over the row's shape pairs is what it bounds
    exact = np.array([[e[list(group)].min() for group in scene.row_groups] for e in exact])
    smooth = np.array(smooth)
    assert smooth.shape == exact.shape and len(scene.row_groups) < len(scene.pairs)
    # conservative, every row: where the rows see clearance, coal finds at least as much...
    assert (exact - smooth)[smooth >= 0.0].min() >= -1e-9
    # ...and every overlap coal finds, the rows see (depths are measured differently inside)
    assert np.all(smooth[exact < 0.0] < 0.0) and np.sum(exact < 0.0) > 10
    # and not uselessly so: the spheres stay within a few centimetres of the shapes
    assert np.median((exact - smooth)[smooth >= 0.0]) < 0.05
    # the rows' derivatives are CasADi's exact ones: they match central differences
    q = pin.randomConfiguration(servicer.model, -np.ones(servicer.nq), np.ones(servicer.nq))
    q_sym = ca.MX.sym("q", servicer.nq)
    jac = ca.Function("J", [q_sym], [ca.jacobian(rows(q_sym), q_sym)])
    step = 1e-6
    for k in (0, 1, 7, 8, 9):
        dq = np.zeros(servicer.nq)
        dq[k] = step
        fd = (np.array(rows(q + dq)) - np.array(rows(q - dq))).ravel() / (2 * step)
        assert np.allclose(np.array(jac(q))[:, k], fd, atol=1e-5)


def test_pairs_exclude_adjacent_links_same_body_and_srdf(write_urdf, tmp_path):
    servicer = load_servicer(write_urdf(SPATIAL_URDF))
    scene = build_scene(servicer, CollisionSpec())
    named = {frozenset(scene.pair_name(k)) for k in range(len(scene.pairs))}
    # bus (two shapes: box and panel) - l2, bus - l3, l1 - l3: nothing adjacent, nothing on one body
    assert named == {frozenset(p) for p in [("bus_0", "l2_0"), ("bus_1", "l2_0"), ("bus_0", "l3_0"),
                                             ("bus_1", "l3_0"), ("l1_0", "l3_0")]}
    srdf = tmp_path / "arm.srdf"
    srdf.write_text('<robot name="x"><disable_collisions link1="l3" link2="l1" reason="Never"/></robot>')
    fewer = build_scene(servicer, CollisionSpec(srdf=srdf))
    assert len(fewer.pairs) == 4 and frozenset(("l1_0", "l3_0")) not in {
        frozenset(fewer.pair_name(k)) for k in range(len(fewer.pairs))}
    # without self-collision only the obstacles are checked; a base obstacle not against the bus
    only = build_scene(servicer, CollisionSpec(obstacles=ALL_SHAPES[1:2], self_collision=False))
    assert sorted(only.pair_name(k)[0] for k in range(len(only.pairs))) == ["l1_0", "l2_0", "l3_0"]


def test_a_urdf_without_collision_geometry_warns_or_uses_its_visuals():
    servicer = load_servicer(PAPER_URDF, ee_frame="end_effector")
    with pytest.warns(UserWarning, match=r"no <collision> geometry.*use_visuals = true"):
        stand_in = build_scene(servicer, CollisionSpec(obstacles=ALL_SHAPES[:1]))
    assert {o.name for o in stand_in.geometry.geometryObjects} >= {"stand_in:shoulder", "stand_in:end_effector"}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        visual = build_scene(servicer, CollisionSpec(obstacles=ALL_SHAPES[:1], use_visuals=True))
    assert [o.name for o in visual.geometry.geometryObjects][:3] == ["base_0", "link1_0", "link2_0"]
    assert "use_visuals" in visual.notes[0]


def _paper_problem(tmp_path, obstacles: str, tf: float = 4.0, extra: str = ""):
    text = PAPER.read_text().replace('"../robots/crain_ulrich_2dof.urdf"', f'"{PAPER_URDF}"')
    text = text.replace("tf = 4.0 ", f"tf = {tf} ")
    path = tmp_path / "problem.toml"
    path.write_text(text + obstacles + "\n[collision]\nuse_visuals = true\n" + extra)
    return load_problem(path)


def test_a_plan_clear_at_every_node_but_colliding_between_them_is_caught(tmp_path):
    # the paper's optimum on a coarse mesh, solved without any obstacle: the naive plan
    problem = load_problem(PAPER).with_solver(verify_tolerance=1e-2)
    naive = solve(problem, mesh=Mesh.uniform(2, 4), refine=False)
    assert naive.solution.success
    sol = naive.solution
    context = naive.context
    servicer = context.servicer
    # the end effector half-way between two collocation nodes (the LG points of the mesh)
    # its nodes: the LG points where path rows are imposed, and the mesh breaks (state points)
    breaks = sol.t0 + (sol.tf - sol.t0) * np.asarray(sol.mesh.breaks)
    lg = [a + (b - a) * (np.polynomial.legendre.leggauss(n)[0] + 1.0) / 2.0
          for a, b, n in zip(breaks[:-1], breaks[1:], sol.mesh.degrees)]
    t_nodes = np.sort(np.concatenate([breaks, *lg]))
    t_mid = 0.5 * (t_nodes[:-1] + t_nodes[1:])
    gaps = np.diff(t_nodes)
    t_star = float(t_mid[np.argmax(gaps)])
    q_star = solution_configurations(naive.space_ocp, context.formulation, sol, np.array([t_star]))[0]
    data = servicer.model.createData()
    pin.framesForwardKinematics(servicer.model, data, q_star)
    tip = np.array(data.oMf[servicer.ee_frame_id].translation)
    obstacle = f"\n[[obstacles]]\nshape = \"sphere\"\nsize = [0.03]\npose = {{ xyz = [{tip[0]}, {tip[1]}, 0.0] }}\n"
    spec = _paper_problem(tmp_path, obstacle).collision
    scene = build_scene(servicer, replace(spec, margin=0.0))
    nodes = solution_configurations(naive.space_ocp, context.formulation, sol, t_nodes)
    at_nodes = check_configurations(scene, t_nodes, nodes)
    assert at_nodes.ok and at_nodes.min_clearance_m > 0.0  # clear at every node...
    from ffspace.space.collision import check_solution

    report = check_solution(scene, naive.space_ocp, context.formulation, sol)
    assert not report.ok and report.min_clearance_m < -0.02  # ...and the dense check finds the overlap
    assert report.pair == ("link2_0", "obstacle:obstacle_0")
    assert t_nodes[0] < report.t_s < t_nodes[-1] and np.min(np.abs(t_nodes - report.t_s)) > 0.05
    assert report.n_samples >= 10 * sum(sol.mesh.degrees)


def test_collision_keys_bad_input_is_one_line_naming_the_key(tmp_path):
    base = {"model": {"urdf": str(PAPER_URDF)}, "time": {"tf": 4.0},
            "initial": {"joints": {"shoulder": 0.5, "elbow": 0.7}}, "final": {"joints": {"shoulder": 0.6}}}

    def parse(obstacles, collision=None):
        raw = {**base, "obstacles": obstacles}
        if collision is not None:
            raw["collision"] = collision
        return parse_problem(raw, path=tmp_path / "p.toml")

    with pytest.raises(ChoiceError, match=r"obstacles\[0\]\.shape 'cone'; valid choices: 'box', 'sphere'"):
        parse([{"shape": "cone", "size": [1.0]}])
    with pytest.raises(ProblemFileError, match=r"obstacles\[0\]\.size\[1\]: expected a positive"):
        parse([{"shape": "box", "size": [0.1, -2.0, 1.0]}])
    with pytest.raises(ChoiceError, match=r"obstacles\[0\]\.frame 'target'; valid choices: 'base', 'world'"):
        parse([{"shape": "sphere", "size": [0.1], "frame": "target"}])
    with pytest.raises(ProblemFileError, match=r"obstacles\[1\]\.size: a sphere takes \[radius\]"):
        parse([{"shape": "sphere", "size": [0.1]}, {"shape": "sphere", "size": [0.1, 0.2]}])
    with pytest.raises(ProblemFileError, match=r"collision\.margin: expected a number >= 0"):
        parse([], {"margin": -0.01})
    with pytest.raises(ProblemFileErrors) as several:
        parse([{"shape": "box", "size": [0.1, 0.1, 0.1], "pose": {"xyz": [0, 0]}},
               {"shape": "sphere", "size": [0.0]}])
    lines = str(several.value).splitlines()
    assert len(lines) == 2 and "obstacles[0].pose.xyz" in lines[0] and "obstacles[1].size[0]" in lines[1]
    with pytest.raises(ProblemFileError, match=r"obstacles\[0\]\.mesh: no such file"):
        parse([{"shape": "mesh", "mesh": "nowhere.stl"}])
    parsed = parse([{"shape": "capsule", "size": [0.1, 0.5], "frame": "base",
                     "pose": {"xyz": [1, 0, 0], "rpy": ["pi/2", 0, 0]}}], {"margin": 0.05, "self": False})
    spec = parsed.collision
    assert spec.margin == 0.05 and not spec.self_collision and spec.obstacles[0].rpy[0] == pytest.approx(math.pi / 2)


def test_an_obstacle_overlapping_the_robot_at_t0_is_refused_with_pair_and_depth(tmp_path):
    # the end effector starts at (1.6226, 1.4712): a 0.1 m ball 5 cm from it overlaps link 2
    problem = _paper_problem(tmp_path, '\n[[obstacles]]\nname = "debris"\nshape = "sphere"\nsize = [0.1]\n'
                                       'pose = { xyz = [1.60, 1.43, 0.0] }\n')
    with pytest.raises(ProblemFileError, match=r"obstacles\[0\]: link2_0 and obstacle:debris overlap at t0 by "
                                               r"0\.\d+ m \(depth\)"):
        solve(problem, refine=False)


def test_solution_json_records_the_least_clearance_pair_and_time(tmp_path):
    far = '\n[[obstacles]]\nname = "far"\nshape = "box"\nsize = [0.2, 0.2, 0.2]\npose = { xyz = [-3.0, 0.0, 0.0] }\n'
    problem = _paper_problem(tmp_path, far).with_solver(verify_tolerance=1e-2)
    result = solve(problem, mesh=Mesh.uniform(4, 6), refine=False)
    plain = solve(load_problem(PAPER).with_solver(verify_tolerance=1e-2), mesh=Mesh.uniform(4, 6), refine=False)
    record = result.record()["collision"]
    assert record["ok"] and record["margin_m"] == 0.02 and record["resolves"] == 0
    assert record["obstacles"] == [{"name": "far", "shape": "box", "size": [0.2, 0.2, 0.2], "xyz": [-3.0, 0.0, 0.0],
                                    "rpy": [0.0, 0.0, 0.0], "frame": "world"}]  # for ffspace play
    # self-collision of the paper's arm: link 2 against the bus is the only non-adjacent pair
    assert {tuple(p["pair"]) for p in record["closest_pairs"]} == {
        ("base_0", "link2_0"), ("base_0", "obstacle:far"), ("link1_0", "obstacle:far"), ("link2_0", "obstacle:far")}
    assert record["min_clearance_m"] == min(p["min_clearance_m"] for p in record["closest_pairs"])
    assert 0.0 <= record["t_s"] <= 4.0 and record["samples"] >= 10 * 24
    # the broad phase (coal only where the smooth rows come within 5 cm of the margin) finds what coal everywhere does
    from ffspace.space.collision import check_solution

    scene = build_scene(result.servicer, problem.collision)
    t_s = np.linspace(0.0, 4.0, record["samples"])
    full = check_configurations(scene, t_s, solution_configurations(result.space_ocp, result.context.formulation,
                                                                     result.solution, t_s))
    import ffspace.space.collision.motion_check as motion_check
    assert motion_check.scene_for(result.servicer, problem.collision) is not scene  # (a fresh scene: no rows)
    cached = motion_check.scene_for(result.servicer, problem.collision)
    broad = check_solution(cached, result.space_ocp, result.context.formulation, result.solution)
    assert broad.min_clearance_m == pytest.approx(full.min_clearance_m, abs=1e-12) and broad.pair == full.pair
    assert record["min_clearance_m"] == pytest.approx(full.min_clearance_m, abs=1e-12)
    # an inactive obstacle leaves the optimum as it was
    assert result.solution.objective == pytest.approx(plain.solution.objective, rel=1e-6)


@pytest.mark.slow
def test_the_paper_motion_in_4_s_is_infeasible_with_debris_in_the_way():
    problem = load_problem(REPO_DIR / "examples" / "planar_obstacle.toml")
    short = replace(problem, tf=4.0)
    result = solve(short, mesh=Mesh.uniform(4, 10), refine=False)
    assert result.status == "infeasible"
    reason, advice = result.diagnosis()
    assert any("[[obstacles]]" in line for line in [reason or "", *advice])


ARM_URDF = """<?xml version="1.0"?>
<robot name="stick">
  <link name="root"/>
  <joint name="j1" type="revolute"><parent link="root"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="l1">
    <inertial><origin xyz="0 0 0.3"/><mass value="3"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.01"/>
    </inertial>
    <collision><origin xyz="0 0 0.3"/><geometry><cylinder radius="0.04" length="0.6"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.6"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="l2">
    <inertial><origin xyz="0 0 0.3"/><mass value="2"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.01"/>
    </inertial>
    <collision><origin xyz="0 0 0.3"/><geometry><cylinder radius="0.03" length="0.6"/></geometry></collision>
  </link>
</robot>
"""


def test_mount_writes_the_bus_collision_box_and_a_solar_panel(write_urdf, tmp_path, capsys):
    from ffspace.cli import main

    arm = write_urdf(ARM_URDF, "stick.urdf")
    out = tmp_path / "servicer.urdf"
    rc = main(["mount", str(arm), "--base-mass", "100", "--base-inertia", "10", "10", "10", "--base-size",
               "0.6", "0.6", "0.6", "--mount-xyz", "0", "0", "0.3", "--spatial", "--panel", "0.02", "1.5", "0.5",
               "--panel-xyz", "0", "1.1", "0", "-o", str(out)])
    assert rc == 0
    servicer = load_servicer(out)
    scene = build_scene(servicer, CollisionSpec())
    objs = scene.geometry.geometryObjects
    bus, panel = objs[0], objs[1]
    assert (bus.name, panel.name) == ("servicer_base_0", "servicer_base_1")
    assert bus.parentJoint == panel.parentJoint == 1
    assert np.allclose(bus.geometry.halfSide, [0.3, 0.3, 0.3])
    assert np.allclose(panel.geometry.halfSide, [0.01, 0.75, 0.25])
    assert np.allclose(panel.placement.translation, [0.0, 1.1, 0.0])
    # the second link can fold back onto the panel and the bus: both pairs are checked, the first link's not
    named = {frozenset(scene.pair_name(k)) for k in range(len(scene.pairs))}
    assert named == {frozenset(("servicer_base_0", "l2_0")), frozenset(("servicer_base_1", "l2_0"))}
    # upright the arm is clear of both; folded back (j2 = pi) its second link goes through the bus
    q = pin.neutral(servicer.model)
    assert configuration_distances(scene, q).min() > 0.0
    q[8] = math.pi
    assert configuration_distances(scene, q)[0] < 0.0
    capsys.readouterr()
    common = ["mount", str(arm), "--base-mass", "100", "--base-inertia", "10", "10", "10", "--mount-xyz", "0", "0",
              "0.3", "--spatial", "-o", str(tmp_path / "bad.urdf")]
    for extra, words in ((["--panel", "0.02", "-1.5", "0.5", "--panel-xyz", "0", "1", "0"], "--panel 0.02 -1.5 0.5"),
                         (["--panel", "0.02", "1.5", "0.5"], "--panel needs --panel-xyz")):
        assert main(common + extra) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
        assert not (tmp_path / "bad.urdf").exists()


def _example_module(name: str):
    """An ``examples/`` script imported as a module (for its MOUNT arguments)."""
    import importlib

    sys.path.insert(0, str(REPO_DIR / "examples"))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(REPO_DIR / "examples"))


def _mounted(arm_urdf: Path, mount_args: list[str], folder: Path) -> Path:
    """``ffspace mount ARM *mount_args -o folder/servicer.urdf``, as a user runs it; the servicer URDF's path."""
    from ffspace.cli import main

    urdf = folder / "servicer.urdf"
    assert main(["mount", str(arm_urdf), *mount_args, "-o", str(urdf)]) == 0
    return urdf


@pytest.mark.slow
def test_the_ur5_straight_tool_line_clear_on_a_fixed_base_hits_the_panel_once_the_base_moves(erd_robots_dir,
                                                                                            tmp_path):
    # examples/ur5_panel.py's comparison, on the UR5 collision meshes (package:// resolved by the mesh policy)
    ur5_panel = _example_module("ur5_panel")
    urdf = _mounted(erd_robots_dir / "ur_description/urdf/ur5_robot.urdf", ur5_panel.MOUNT, tmp_path)
    problem = load_problem(REPO_DIR / "examples" / "ur5_panel.toml", urdf=urdf)
    servicer = load_servicer(problem.urdf, ee_frame=problem.ee_frame)
    scene = build_scene(servicer, replace(problem.collision, obstacles=()))
    assert scene.geometry.geometryObjects[1].name == "servicer_base_1"  # the panel, a shape of the bus
    q_arm0 = np.array([problem.initial["joints"][j] for j in servicer.arm_joint_names])
    t, q_fixed, q_free = ur5_panel.straight_line_plans(servicer, q_arm0, problem.tf, n=301)
    fixed, free = check_configurations(scene, t, q_fixed), check_configurations(scene, t, q_free)
    assert fixed.ok and fixed.min_clearance_m > problem.collision.margin
    assert not free.ok and free.min_clearance_m < -0.01 and free.pair[0] == "servicer_base_1"
    # both fly the same tool line in the world: the base's reaction is what differs
    data = servicer.model.createData()
    for q_a, q_b in ((q_fixed[-1], q_free[-1]),):
        pin.framesForwardKinematics(servicer.model, data, q_a)
        tool_a = data.oMf[servicer.ee_frame_id].translation.copy()
        pin.framesForwardKinematics(servicer.model, data, q_b)
        assert np.allclose(data.oMf[servicer.ee_frame_id].translation, tool_a, atol=1e-6)
    assert np.linalg.norm(q_free[-1, :3]) > 0.005 and abs(q_free[-1, 6]) < 0.999  # the base moved and turned


def _node_times(sol) -> np.ndarray:
    breaks = sol.t0 + (sol.tf - sol.t0) * np.asarray(sol.mesh.breaks)
    lg = [a + (b - a) * (np.polynomial.legendre.leggauss(n)[0] + 1.0) / 2.0
          for a, b, n in zip(breaks[:-1], breaks[1:], sol.mesh.degrees)]
    return np.sort(np.concatenate([breaks, *lg]))


@pytest.mark.slow
def test_a_constrained_plan_slipping_between_nodes_is_solved_again_on_a_mesh_split_there(tmp_path):
    # a 1 cm ball where the unconstrained 6 s plan's tip passes half-way between two nodes of a 3 x 4 mesh
    paper = replace(load_problem(PAPER), tf=6.0, regularisation=None).with_solver(verify_tolerance=1e-2)
    mesh = Mesh.uniform(3, 4)
    naive = solve(paper, mesh=mesh, refine=False)
    sol = naive.solution
    t_nodes = _node_times(sol)
    t_star = float((0.5 * (t_nodes[:-1] + t_nodes[1:]))[np.argmax(np.diff(t_nodes))])
    q = solution_configurations(naive.space_ocp, naive.context.formulation, sol, np.array([t_star]))[0]
    servicer = naive.context.servicer
    data = servicer.model.createData()
    pin.framesForwardKinematics(servicer.model, data, q)
    tip = data.oMf[servicer.ee_frame_id].translation
    problem = _paper_problem(tmp_path, f'\n[[obstacles]]\nshape = "sphere"\nsize = [0.01]\n'
                                       f'pose = {{ xyz = [{tip[0]}, {tip[1]}, 0.0] }}\n', extra="margin = 0.0\n")
    problem = replace(problem, tf=6.0, regularisation=None).with_solver(verify_tolerance=1e-2)
    result = solve(problem, mesh=mesh, refine=False)
    history = result.info["collision"]["history"]
    # the rows held at the nodes, the plan slipped between them; split there, it clears the ball
    assert history[0]["min_clearance_m"] < 0.0 and history[0]["pair"] == ["link2_0", "obstacle:obstacle_0"]
    assert len(history) >= 2 and history[-1]["min_clearance_m"] >= 0.0
    assert result.info["collision"]["ok"] and result.solution.mesh.intervals > mesh.intervals
    assert result.record()["collision"]["resolves"] == len(history) - 1


def test_self_collision_of_a_7_dof_arm_is_checked_on_its_meshes(erd_robots_dir, tmp_path):
    from ffspace.model.mount import mount_arm

    urdf = mount_arm(erd_robots_dir / "panda_description/urdf/panda.urdf", 200.0, (30.0, 30.0, 30.0), (0, 0, 0.6),
                     out_path=tmp_path / "panda.urdf", base_kind="spatial",
                     fixed_joints=["panda_finger_joint1", "panda_finger_joint2"])
    servicer = load_servicer(urdf)
    scene = build_scene(servicer, CollisionSpec())
    assert servicer.n_arm == 7 and len(scene.pairs) > 60
    rows = _spatial_rows(servicer, scene)
    q = pin.neutral(servicer.model)
    q[7:] = [0, -0.785, 0, -2.356, 0, 1.571, 0.785]  # the "ready" pose: clear, by 2 cm (link 5 - link 7)
    assert configuration_distances(scene, q).min() > 0.01
    q[7:] = [0, 0.3, 0, -3.0, 0, 0.3, 0.785]  # folded: the fingers in the second link
    exact = configuration_distances(scene, q)
    k = int(np.argmin(exact))
    assert exact[k] < -0.005 and set(scene.pair_name(k)) == {"panda_link2_0", "panda_rightfinger_2"}
    row = next(r for r, group in enumerate(scene.row_groups) if k in group)
    assert np.array(rows(q)).ravel()[row] < 0.0  # the optimiser's rows see it too
    assert set(scene.row_name(row)) == {"panda_link2", "panda_link7"}  # the fingers are fixed to the 7th joint


def test_shapes_that_move_as_one_share_one_clearance_row(erd_robots_dir, tmp_path):
    from ffspace.model.mount import mount_arm

    urdf = mount_arm(erd_robots_dir / "panda_description/urdf/panda.urdf", 200.0, (30.0, 30.0, 30.0), (0, 0, 0.6),
                     out_path=tmp_path / "panda.urdf", base_kind="spatial",
                     fixed_joints=["panda_finger_joint1", "panda_finger_joint2"])
    servicer = load_servicer(urdf)
    scene = build_scene(servicer, CollisionSpec(obstacles=(ALL_SHAPES[0], ALL_SHAPES[1])))
    objs = scene.geometry.geometryObjects
    groups = scene.row_groups
    # every pair in exactly one row ...
    assert sorted(k for group in groups for k in group) == list(range(len(scene.pairs)))

    def bodies(k: int) -> tuple:
        a, b = scene.pairs[k]
        return (objs[a].parentJoint, ("obstacle", b) if b in scene.obstacles else objs[b].parentJoint)

    # ... with the pairs of the same two bodies (joints, or a joint and one obstacle), and only those
    keys = [{frozenset(map(str, bodies(k))) for k in group} for group in groups]
    assert all(len(key) == 1 for key in keys) and len({next(iter(key)) for key in keys}) == len(groups)
    # the hand, its eight finger pieces and link 7 sit on the seventh joint: one row against the bus
    assert len(scene.pairs) > 100 and len(groups) < len(scene.pairs) / 3
    wall = [r for r in range(len(groups)) if scene.row_name(r)[1] == "obstacle:wall"]
    assert len(wall) == servicer.n_arm + 1  # the bus (with link 0) and each of the seven moving joints
    rows = _spatial_rows(servicer, scene)
    q = pin.neutral(servicer.model)
    q[7:] = [0, 0.3, 0, -3.0, 0, 0.3, 0.785]
    exact = configuration_distances(scene, q)
    smooth = np.array(rows(q)).ravel()
    assert smooth.size == len(groups)
    assert all(smooth[r] <= exact[list(group)].min() + 1e-9 for r, group in enumerate(groups))


@pytest.mark.slow
def test_self_collision_kept_on_the_panda_with_defaults(erd_robots_dir, tmp_path, capsys):
    # examples/panda_self_collision.toml as a user runs it: without [collision] the least-effort hand
    # motion folds the fingers into link 2; with self = true the plan keeps the margin everywhere
    from ffspace.space.collision import check_solution

    urdf = _mounted(erd_robots_dir / "panda_description/urdf/panda.urdf",
                    [*_example_module("panda_servicer").MOUNT, "--spatial"], tmp_path)
    problem = load_problem(REPO_DIR / "examples" / "panda_self_collision.toml", urdf=urdf)
    free = solve(replace(problem, collision=None))
    scene = build_scene(free.context.servicer, problem.collision)
    naive = check_solution(scene, free.space_ocp, free.context.formulation, free.solution)
    assert free.status == "optimal" and not naive.ok and naive.min_clearance_m < -0.005
    kept = solve(problem, free.context)
    record = kept.record()
    assert kept.status == "optimal" and record["verified"] is True
    assert record["collision"]["ok"] and record["collision"]["min_clearance_m"] >= problem.collision.margin
    assert record["collision"]["rows"] == len(scene.row_groups) < record["collision"]["pairs"] == len(scene.pairs)
    # an independent check at other samples than the pipeline's: coal on the meshes, 1777 samples
    t = np.linspace(kept.solution.t0, kept.solution.tf, 1777)
    again = check_configurations(scene, t, solution_configurations(kept.space_ocp, kept.context.formulation,
                                                                    kept.solution, t))
    assert again.ok and again.min_clearance_m >= problem.collision.margin - 1e-6
    assert kept.solution.objective > free.solution.objective  # keeping apart costs effort


def test_play_draws_the_closest_pair_of_the_check_in_red(tmp_path):
    import json

    from ffspace.commands.play import _closest_pair_links
    from ffspace.viz.scene import HIGHLIGHT_RGBA, build_robot_scene

    solution = tmp_path / "solution.json"
    solution.write_text(json.dumps({"collision": {"pair": ["link2_0", "obstacle:debris"]}}))
    assert _closest_pair_links(solution) == ["link2"]  # an obstacle is not a link of the servicer
    solution.write_text(json.dumps({"status": "optimal"}))
    assert _closest_pair_links(solution) == [] and _closest_pair_links(tmp_path / "none.json") == []
    scene = build_robot_scene(load_servicer(PAPER_URDF, ee_frame="end_effector"))
    before = {v.link: v.rgba for v in scene.visuals}
    assert scene.highlight(["link2", "no_such_link"]) == 1
    after = {v.link: v.rgba for v in scene.visuals}
    assert after["link2"] == HIGHLIGHT_RGBA and after["link1"] == before["link1"] != HIGHLIGHT_RGBA


def test_the_hull_broad_phase_finds_every_pairs_coal_minimum_on_the_meshes(erd_robots_dir, tmp_path):
    from ffspace.model.mount import mount_arm
    from ffspace.space.collision.exact import HULL_SLACK_M, hull_geometry

    urdf = mount_arm(erd_robots_dir / "panda_description/urdf/panda.urdf", 200.0, (30.0, 30.0, 30.0), (0, 0, 0.6),
                     out_path=tmp_path / "panda.urdf", base_kind="spatial",
                     fixed_joints=["panda_finger_joint1", "panda_finger_joint2"])
    scene = build_scene(load_servicer(urdf), CollisionSpec())
    # a sweep from the ready pose into a fold where the fingers hit the second link
    q = np.tile(pin.neutral(scene.model), (40, 1))
    ready, folded = np.array([0, -0.785, 0, -2.356, 0, 1.571, 0.785]), np.array([0, 0.3, 0, -3.0, 0, 0.3, 0.785])
    q[:, 7:] = ready + np.linspace(0.0, 1.0, 40)[:, None] * (folded - ready)
    t = np.linspace(0.0, 1.0, 40)
    brute = np.array([configuration_distances(scene, row) for row in q])
    report = check_configurations(scene, t, q)
    by_pair = {tuple(p["pair"]): p["min_clearance_m"] for p in report.per_pair}
    for k in range(len(scene.pairs)):
        assert by_pair[scene.pair_name(k)] == pytest.approx(brute[:, k].min(), abs=1e-9)
    assert report.min_clearance_m == pytest.approx(brute.min(), abs=1e-9) and report.min_clearance_m < 0.0
    # the hulls, less the slack for GJK's tolerance, are lower bounds of the meshes (every sample, every pair)
    hulls = hull_geometry(scene)
    data, hdata = scene.model.createData(), pin.GeometryData(hulls)
    for row, qi in zip(brute, q):
        pin.computeDistances(scene.model, data, hulls, hdata, qi)
        hull = np.array([hdata.distanceResults[k].min_distance for k in range(len(scene.pairs))])
        assert np.all(hull - HULL_SLACK_M <= row)


def test_rows_enforced_at_the_nodes_only_do_not_refine_the_mesh_nor_fail_verification():
    from ffspace.ocp import OptimalControlProblem
    from ffspace.ocp import solve as solve_ocp

    # a double integrator from rest at 0 to rest at 1 under x <= 0.45 + 8 (t - 0.5)^2, which bites mid-way
    x, u, t = ca.SX.sym("x", 2), ca.SX.sym("u"), ca.SX.sym("t")
    dyn = ca.Function("f", [x, u], [ca.vertcat(x[1], u)])
    cost = ca.Function("L", [x, u], [u**2])
    path = ca.Function("c", [x, u, ca.SX.sym("p", 0), t], [x[0] - 8.0 * (t - 0.5) ** 2])

    def problem(between: bool) -> OptimalControlProblem:
        return OptimalControlProblem(dynamics=dyn, lagrange=cost, path=path, path_lb=-np.inf, path_ub=0.45,
                                     path_between_nodes=[between], t0=0.0, tf=1.0, x0=[0.0, 0.0], xf=[1.0, 0.0])

    both = solve_ocp(problem(True), mesh=Mesh.uniform(2, 4), refine=True)
    nodes = solve_ocp(problem(False), mesh=Mesh.uniform(2, 4), refine=True)
    assert both.success and nodes.success
    # the row violated between the nodes split the first mesh; marked nodes-only it did not
    assert both.mesh_history[0].violation > 1e-3 and nodes.mesh_history[0].violation == 0.0
    assert nodes.mesh.intervals < both.mesh.intervals
    assert nodes.verification is not None and nodes.verification.max_path_violation < 1e-5
    with pytest.raises(Exception, match="path_between_nodes"):
        OptimalControlProblem(dynamics=dyn, lagrange=cost, path=path, path_between_nodes=[True, False],
                              t0=0.0, tf=1.0, x0=[0.0, 0.0], xf=[1.0, 0.0])


def test_play_draws_the_obstacles_of_solution_json_base_ones_moving_with_the_bus(tmp_path):
    import json

    from conftest import html_commands, paper_motion

    from ffspace.commands.play import _recorded_obstacles
    from ffspace.viz.playback import export_html

    obstacles = [{"name": "debris", "shape": "sphere", "size": [0.1], "xyz": [1.0, 0.5, 0.0], "rpy": [0, 0, 0],
                  "frame": "world"},
                 {"name": "antenna", "shape": "cylinder", "size": [0.05, 0.8], "xyz": [0.0, -0.6, 0.0],
                  "rpy": [0.0, 0.0, 0.3], "frame": "base"},
                 {"name": "tank", "shape": "capsule", "size": [0.1, 0.3], "xyz": [-0.7, 0.0, 0.0], "frame": "world"}]
    (tmp_path / "solution.json").write_text(json.dumps({"collision": {"pair": ["link2_0", "obstacle:debris"],
                                                                      "obstacles": obstacles}}))
    assert _recorded_obstacles(tmp_path / "solution.json") == obstacles
    assert _recorded_obstacles(tmp_path / "none.json") == []
    servicer = load_servicer(PAPER_URDF, ee_frame="end_effector")
    html = export_html(servicer, paper_motion(servicer, n=21), tmp_path / "play.html", obstacles=obstacles).read_text()
    commands = html_commands(html)
    objects = {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}
    placed = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in commands if c["type"] == "set_transform"}
    world = "/meshcat/ffspace/obstacles/0_debris"
    assert objects[f"{world}/0"]["geometries"][0]["type"] == "SphereGeometry"
    assert np.allclose(placed[world][:3, 3], [1.0, 0.5, 0.0])
    # the base obstacle is a child of the base link's node: the animation of the bus carries it
    base = [p for p in objects if p.endswith("/obstacles/1_antenna/0")]
    assert len(base) == 1 and "/robot/" in base[0] and objects[base[0]]["geometries"][0]["type"] == "CylinderGeometry"
    antenna = placed[base[0][:-2]]
    assert np.allclose(antenna[:3, 3], [0.0, -0.6, 0.0]) and np.allclose(antenna[:2, 0], [np.cos(0.3), np.sin(0.3)])
    # a capsule: its cylinder and two end spheres
    assert {p.rsplit("/", 1)[1] for p in objects if "/2_tank/" in p} == {"0", "1", "2"}
