"""Tests of ffspace.viz.mcap and ``ffspace export DIR --mcap FILE``: read back with the ``mcap`` reader."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest
from mcap.reader import make_reader

from ffspace.cli import main
from ffspace.model import load_servicer
from ffspace.trajectory import Trajectory
from conftest import quick_paper_problem


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """``ffspace solve --out DIR`` of the paper's problem, with quick settings."""
    folder = tmp_path_factory.mktemp("solved")
    problem = quick_paper_problem(folder, intervals=4, degree=6, mesh_iterations=1)
    out = folder / "res"
    assert main(["solve", str(problem), "--out", str(out), "--no-plots", "--quiet"]) in (0, 1)
    assert (out / "trajectory.csv").is_file()
    return out


def _messages(path):
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        messages = [(channel.topic, message.log_time, json.loads(message.data))
                    for _, channel, message in reader.iter_messages(log_time_order=True)]
    return header, schemas, messages


def _matrix(transform: dict, position: str = "translation", orientation: str = "rotation") -> np.ndarray:
    p, r = transform[position], transform[orientation]
    out = np.eye(4)
    out[:3, :3] = pin.Quaternion(r["w"], r["x"], r["y"], r["z"]).matrix()
    out[:3, 3] = [p["x"], p["y"], p["z"]]
    return out


def check_against_trajectory(path, servicer, trajectory):
    """Every message's time and content against the trajectory, to 1e-9; returns the messages by topic."""
    header, schemas, messages = _messages(path)
    assert header.library == "ffspace MCAP export"
    assert schemas["/tf"] == "foxglove.FrameTransforms" and schemas["/ee_pose"] == "foxglove.PoseInFrame"
    assert schemas["/ee_path"] == "foxglove.PosesInFrame" and schemas["/joint_states"] == "ffspace.JointStates"
    by_topic: dict[str, list] = {}
    for topic, log_time, data in messages:
        by_topic.setdefault(topic, []).append((log_time, data))
    t = trajectory.t
    model = servicer.model
    data_pin = model.createData()
    q_pin = trajectory.to_pinocchio(servicer)
    links = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.name != "world"]
    for topic in ("/tf", "/joint_states", "/ee_pose"):
        assert len(by_topic[topic]) == len(t), topic
    for k, ((log_tf, tf), (log_js, js), (log_ee, ee)) in enumerate(zip(by_topic["/tf"], by_topic["/joint_states"],
                                                                     by_topic["/ee_pose"])):
        for log_time, stamp in ((log_tf, tf["transforms"][0]["timestamp"]), (log_js, js["timestamp"]),
                                (log_ee, ee["timestamp"])):
            assert abs(log_time * 1e-9 - t[k]) <= 1e-9
            assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == log_time
        # the transform tree composed back to world placements: Pinocchio's forward kinematics at the sample
        world = {"world": np.eye(4)}
        pending = list(tf["transforms"])
        while pending:
            item = pending.pop(0)
            if item["parent_frame_id"] not in world:
                pending.append(item)
                continue
            world[item["child_frame_id"]] = world[item["parent_frame_id"]] @ _matrix(item)
        assert sorted(world) == sorted(["world", *links])
        pin.framesForwardKinematics(model, data_pin, q_pin[k])
        for link in links:
            expected = data_pin.oMf[model.getFrameId(link, pin.FrameType.BODY)].homogeneous
            assert np.abs(world[link] - expected).max() <= 1e-9, (k, link)
        assert np.abs(_matrix(ee["pose"], "position", "orientation")
                      - data_pin.oMf[servicer.ee_frame_id].homogeneous).max() <= 1e-9
        assert js["name"] == list(servicer.arm_joint_names)
        for name, position, velocity, effort in zip(js["name"], js["position"], js["velocity"], js["effort"]):
            assert position == trajectory.column(f"q:{name}")[k]
            assert velocity == trajectory.column(f"v:{name}")[k]
            assert effort == trajectory.column(f"tau:{name}")[k]
    (log_path, ee_path), = by_topic["/ee_path"]
    assert log_path == by_topic["/tf"][0][0] and len(ee_path["poses"]) == len(t)
    assert ee_path["poses"][-1] == by_topic["/ee_pose"][-1][1]["pose"]
    return by_topic


def test_export_of_a_solved_paper_problem_matches_its_trajectory(solved, tmp_path, capsys):
    out = tmp_path / "motion.mcap"
    assert main(["export", str(solved), "--mcap", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    record = json.loads((solved / "solution.json").read_text())
    servicer = load_servicer(record["urdf"])
    trajectory = Trajectory.read_csv(solved / "trajectory.csv")
    by_topic = check_against_trajectory(out, servicer, trajectory)
    assert "/target" not in by_topic  # the paper's problem targets joints, not an end-effector pose
    # the planar base, independently of Pinocchio: its CM at (base_x, base_y), turned by base_theta
    base = servicer.base_link
    for k in (0, len(trajectory.t) // 2, len(trajectory.t) - 1):
        (item,) = [x for x in by_topic["/tf"][k][1]["transforms"] if x["child_frame_id"] == base]
        assert item["parent_frame_id"] == "world"
        placement = _matrix(item)
        com = servicer.model.inertias[1].lever
        world_com = placement[:3, :3] @ com + placement[:3, 3]
        assert np.allclose(world_com[:2], [trajectory.column("q:base_x")[k], trajectory.column("q:base_y")[k]],
                           atol=1e-9)
        assert math.isclose(math.atan2(placement[1, 0], placement[0, 0]), trajectory.column("q:base_theta")[k],
                            abs_tol=1e-9)
    # written again over its own file: allowed
    assert main(["export", str(solved), "--mcap", str(out)]) == 0


def test_a_spatial_motion_with_a_target(erd_arm_urdfs, tmp_path, capsys):
    servicer = load_servicer(erd_arm_urdfs["ur5"], base="spatial")
    t = np.linspace(0.0, 2.0, 21)
    s = t / 2.0
    half = 0.5 * 0.4 * s  # a base turn of up to 0.4 rad about (1, 2, 2) / 3
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    q = np.column_stack([0.1 * s, -0.05 * s, 0.02 * s, *(np.sin(half)[None, :] * axis[:, None]), np.cos(half),
                         *[0.3 * (j + 1) * s - 0.2 for j in range(servicer.n_arm)]])
    trajectory = Trajectory.from_arrays(servicer, t, q, tau=np.outer(s, np.arange(1, servicer.n_arm + 1)))
    folder = tmp_path / "res"
    folder.mkdir()
    trajectory.write_csv(folder / "trajectory.csv")
    target = {"position": [0.4, 0.1, 0.3], "rpy": [0.1, -0.2, 0.3]}
    (folder / "solution.json").write_text(json.dumps({"urdf": str(erd_arm_urdfs["ur5"]), "base": "spatial",
                                                      "ee_target": target}))
    out = tmp_path / "ur5.mcap"
    assert main(["export", str(folder), "--mcap", str(out)]) == 0
    by_topic = check_against_trajectory(out, servicer, Trajectory.read_csv(folder / "trajectory.csv"))
    (log_time, message), = by_topic["/target"]
    assert log_time == 0 and message["frame_id"] == "world"
    placement = _matrix(message["pose"], "position", "orientation")
    assert np.abs(placement[:3, 3] - target["position"]).max() <= 1e-12
    assert np.abs(placement[:3, :3] - pin.rpy.rpyToMatrix(*target["rpy"])).max() <= 1e-12


def test_bad_inputs_are_one_line_and_write_nothing(solved, tmp_path, paper_urdf, capsys):
    def fails(args, match):
        assert main(["export", *args]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and match in err, err

    fails([str(tmp_path / "nowhere"), "--mcap", str(tmp_path / "a.mcap")], "no such results folder")
    empty = tmp_path / "empty"
    empty.mkdir()
    fails([str(empty), "--mcap", str(tmp_path / "a.mcap")], "results folder has no trajectory.csv")
    csv = solved / "trajectory.csv"
    before = csv.read_bytes()
    fails([str(solved), "--mcap", str(csv)], "is this run's input")
    fails([str(solved), "--mcap", str(solved / "solution.json")], "is this run's input")
    assert csv.read_bytes() == before
    urdf_copy = tmp_path / "servicer.urdf"
    urdf_copy.write_bytes(paper_urdf.read_bytes())
    fails([str(solved), "--urdf", str(urdf_copy), "--mcap", str(urdf_copy)], "is this run's input")
    mine = tmp_path / "mine.mcap"
    mine.write_text("a user's file")
    fails([str(solved), "--mcap", str(mine)], "was not written by ffspace")
    assert mine.read_text() == "a user's file"
    assert not (tmp_path / "a.mcap").exists()
    assert not [p for p in tmp_path.iterdir() if "ffspace-p" in p.name]
