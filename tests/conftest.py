"""Shared test fixtures: where the robots are, small URDFs written on demand, playback helpers."""

from __future__ import annotations

import base64
import importlib.metadata
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

# No C compilers of node functions from the suite (ffspace.ocp._compiled): a fresh cache
# (CI) would compile every problem the tests build.  tests/test_ocp_compiled.py switches
# them on, with its own cache folder.
os.environ.setdefault("FFSPACE_COMPILE", "0")

REPO_DIR = Path(__file__).resolve().parents[1]
ROBOTS_DIR = REPO_DIR / "robots"
PAPER_URDF = ROBOTS_DIR / "crain_ulrich_2dof.urdf"

# example-robot-data ships no Python module, only files under its cmeel prefix.
_ERD_ARMS = {
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
}


def _erd_robots_dir() -> Path | None:
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    path = Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))
    return path if path.is_dir() else None


@pytest.fixture(scope="session")
def robots_dir() -> Path:
    """The repository's ``robots/`` folder."""
    return ROBOTS_DIR


@pytest.fixture(scope="session")
def paper_urdf() -> Path:
    """The Crain & Ulrich Table 1 servicer: ``robots/crain_ulrich_2dof.urdf``."""
    return PAPER_URDF


@pytest.fixture(scope="session")
def erd_robots_dir() -> Path:
    """example-robot-data's ``robots/`` folder (a test dependency)."""
    path = _erd_robots_dir()
    if path is None:
        pytest.fail("example-robot-data is not installed (pip install example-robot-data)")
    return path


@pytest.fixture(scope="session")
def erd_arm_urdfs(erd_robots_dir) -> dict[str, Path]:
    """The example-robot-data arms ffspace supports: ur5, panda, kinova, xarm7, z1."""
    return {name: erd_robots_dir / rel for name, rel in _ERD_ARMS.items()}


@pytest.fixture
def write_urdf(tmp_path):
    """Write a URDF string to ``tmp_path``; ``write_urdf(text, name="robot.urdf") -> Path``."""

    def write(text: str, name: str = "robot.urdf") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


# -- playback helpers, shared by test_viz_playback.py and test_commands_play.py ------------------

_HTML_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def paper_motion(servicer, tf: float = 4.0, n: int = 401):
    """Smooth joint motion of the paper's servicer with a base counter-rotation, as a Trajectory."""
    from ffspace.trajectory import Trajectory

    t = np.linspace(0.0, tf, n)
    s = t / tf
    s = 3 * s**2 - 2 * s**3
    q = np.column_stack([0.02 * s, -0.01 * s, -0.3 * s, 1.2 * s - 0.6, 0.5 - 1.0 * s])
    return Trajectory.from_arrays(servicer, t, q)


def paper_with_mesh(folder: Path, filename: str, link: str = "link2") -> Path:
    """``folder/robot.urdf``: the paper's servicer with ``link``'s visual a ``<mesh filename=...>``."""
    text = (REPO_DIR / "robots" / "crain_ulrich_2dof.urdf").read_text()
    start = text.index("<geometry>", text.index(f'<link name="{link}">'))
    end = text.index("</geometry>", start) + len("</geometry>")
    folder.mkdir(parents=True, exist_ok=True)
    urdf = folder / "robot.urdf"
    urdf.write_text(text[:start] + f'<geometry><mesh filename="{filename}"/></geometry>' + text[end:])
    return urdf


def quick_paper_problem(folder: Path, intervals: int = 8, degree: int = 8, mesh_iterations: int = 2,
                        **replace: str) -> Path:
    """``folder/problem.toml``: the paper's problem file with the smooth ``effort`` objective and quick settings.

    ``replace`` maps a text of the file to what replaces it (each must be there).
    """
    import re

    text = (REPO_DIR / "problems" / "crain_ulrich.toml").read_text(encoding="utf-8")
    text = text.replace('urdf = "../robots/crain_ulrich_2dof.urdf"', f'urdf = "{PAPER_URDF}"')
    text = text.replace('name = "shoulder"', 'name = "effort"')
    text = re.sub(r"(?m)^intervals = \d+", f"intervals = {intervals}", text)
    text = re.sub(r"(?m)^degree = \d+", f"degree = {degree}", text)
    text = re.sub(r"(?m)^max_mesh_iterations = \d+", f"max_mesh_iterations = {mesh_iterations}", text)
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = folder / "problem.toml"
    path.write_text(text, encoding="utf-8")
    return path


def paper_sharing_a_mesh(folder: Path, subdivisions: int = 3) -> Path:
    """``folder/robot.urdf``: the paper's servicer whose link1 and link2 both draw ``ball.stl``, an icosphere.

    The sphere (radius 0.1 m) has ``20 * 4**subdivisions`` triangles.
    """
    import trimesh

    urdf = paper_with_mesh(folder, "ball.stl", link="link2")
    trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.1).export(folder / "ball.stl")
    text = urdf.read_text()
    start = text.index("<geometry>", text.index('<link name="link1">'))
    end = text.index("</geometry>", start) + len("</geometry>")
    urdf.write_text(text[:start] + '<geometry><mesh filename="ball.stl"/></geometry>' + text[end:])
    return urdf


def previous_results(out: Path, **files: str) -> Path:
    """A results folder an earlier ffspace run wrote at ``out`` (default: ``old.txt``), manifest and all."""
    from ffspace._io import atomic_output_dir

    with atomic_output_dir(out) as tmp:
        for name, text in (files or {"old.txt": "previous results"}).items():
            (tmp / name).write_text(text)
    return out


def html_commands(html: str) -> list[dict]:
    """The meshcat commands embedded in an exported HTML page, decoded."""
    import umsgpack

    return [umsgpack.unpackb(base64.b64decode(m)) for m in _HTML_COMMAND.findall(html)]


# -- MCAP helpers, shared by test_viz_mcap.py and test_commands_export.py -------------------------

def _mcap_messages(path):
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        messages = [(channel.topic, message.log_time, json.loads(message.data))
                    for _, channel, message in reader.iter_messages(log_time_order=True)]
    return header, schemas, messages


def mcap_matrix(transform: dict, position: str = "translation", orientation: str = "rotation") -> np.ndarray:
    """The 4x4 placement of a JSON transform or pose of an exported MCAP file."""
    import pinocchio as pin

    p, r = transform[position], transform[orientation]
    out = np.eye(4)
    out[:3, :3] = pin.Quaternion(r["w"], r["x"], r["y"], r["z"]).matrix()
    out[:3, 3] = [p["x"], p["y"], p["z"]]
    return out


def mcap_matches_trajectory(path, servicer, trajectory):
    """Check every message of an exported MCAP file against the trajectory, to 1e-9; return the messages by topic."""
    header, schema_records, messages = _mcap_messages(path)
    assert header.library == "ffspace MCAP export"
    schemas = {topic: record.name for topic, record in schema_records.items()}
    for topic, _, data in messages:  # each message has the fields its JSON Schema declares, the required ones all
        schema = json.loads(schema_records[topic].data)
        assert schema_records[topic].encoding == "jsonschema" and schema["title"] == schemas[topic]
        assert set(schema["required"]) <= set(data) <= set(schema["properties"]), topic
        if topic == "/tf":
            item = schema["properties"]["transforms"]["items"]
            assert all(set(item["required"]) <= set(x) <= set(item["properties"]) for x in data["transforms"])
    assert schemas["/tf"] == "foxglove.FrameTransforms" and schemas["/ee_pose"] == "foxglove.PoseInFrame"
    assert schemas["/ee_path"] == "foxglove.PosesInFrame" and schemas["/joint_states"] == "ffspace.JointStates"
    by_topic: dict[str, list] = {}
    for topic, log_time, data in messages:
        by_topic.setdefault(topic, []).append((log_time, data))
    import pinocchio as pin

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
            world[item["child_frame_id"]] = world[item["parent_frame_id"]] @ mcap_matrix(item)
        assert sorted(world) == sorted(["world", *links])
        pin.framesForwardKinematics(model, data_pin, q_pin[k])
        for link in links:
            expected = data_pin.oMf[model.getFrameId(link, pin.FrameType.BODY)].homogeneous
            assert np.abs(world[link] - expected).max() <= 1e-9, (k, link)
        assert np.abs(mcap_matrix(ee["pose"], "position", "orientation")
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


# -- the Pinocchio backend's exporter ------------------------------------------------------------

def pytest_collection_finish(session):
    """Start compiling the Pinocchio backend's exporter now, so it overlaps the other tests.

    Only when a collected test needs it, and only the first run on a machine (per
    pin/casadi version) compiles; those tests wait through the ``pinocchio_exporter`` fixture.
    """
    if not any("pinocchio_exporter" in getattr(item, "fixturenames", ()) for item in session.items):
        return
    from ffspace.dynamics import start_build

    try:
        start_build()
    except Exception:  # reported by the fixture, which knows whether to fail or skip
        pass


@pytest.fixture(scope="session")
def pinocchio_exporter() -> Path:
    """The compiled exporter of ``backend="pinocchio"``; in CI a failed build fails the test."""
    import os

    from ffspace.dynamics import ExporterBuildError, build_exporter

    try:
        return build_exporter()
    except ExporterBuildError as error:
        if os.environ.get("CI"):
            pytest.fail(f"CI must build the Pinocchio exporter: {error}")
        pytest.skip(f"the Pinocchio backend cannot be built here: {error}")


def pytest_terminal_summary(terminalreporter):
    """The fuzz suite's outcome counts per category (tests/fuzz/_fuzz.py), when it ran."""
    import sys

    fuzz = sys.modules.get("_fuzz")
    if fuzz is not None:
        fuzz.summary(terminalreporter)
