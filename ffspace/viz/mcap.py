"""MCAP export of a motion, with Foxglove schemas: ``ffspace export DIR --mcap FILE.mcap``.

One message per trajectory sample and topic, stamped with the sample's time
(``t`` of ``trajectory.csv``, in nanoseconds):

``/tf``            ``foxglove.FrameTransforms``: every link of the servicer (the base
                   among them) from its parent link; the base link from ``world``, the
                   inertial frame.
``/joint_states``  ``ffspace.JointStates``: the arm joints' positions (rad or m),
                   velocities and torques, in the field names of ROS's
                   ``sensor_msgs/JointState``.
``/ee_pose``       ``foxglove.PoseInFrame``: the end-effector frame in ``world``.
``/ee_path``       ``foxglove.PosesInFrame``: the whole end-effector path, once, at the
                   first sample's time (the 3D panel draws it as a line).
``/target``        ``foxglove.PoseInFrame``: the end-effector target of the solve, once,
                   when ``solution.json`` names one (``ee_target``; identity orientation
                   for a position-only target).

Encoding: JSON messages with JSON-Schema schemas (``mcap`` alone), rather than
``foxglove-schemas-protobuf`` + ``mcap-protobuf-support``.  Foxglove reads both
alike: it recognises its schemas by name (``foxglove.FrameTransforms``), whatever
the encoding.  Protobuf would add, on top of ``mcap`` (and its lz4 and zstandard,
needed either way), protobuf's runtime and the two packages: 3.4 MB installed
(protobuf 2.7 MB, the compiled schemas 0.6 MB), for files that are small anyway
(the paper's solved motion, 2085 samples: 0.7 MB, zstd-compressed).  JSON keeps
every number as Python writes it (``repr``: it reads back bit for bit) and lets
``ffspace.JointStates``, which no Foxglove schema covers, be declared in a few lines.

The placements are the playback's: :meth:`ffspace.trajectory.Trajectory.to_pinocchio`
for the configurations and :meth:`ffspace.viz.scene.RobotScene.link_placements`
for the frames, so the file and ``ffspace play`` show the same motion.  The file
is written atomically (a temporary next to it, then a rename) and only over an
MCAP file ffspace wrote (:data:`MCAP_MARK` in its header) that is none of the
export's inputs.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .._io import atomic_write_bytes
from .._ownership import check_replaceable_file
from ..errors import FFSpaceError, TrajectoryError
from ..trajectory import Trajectory
from .scene import RobotScene

__all__ = ["MCAP_MARK", "WORLD_FRAME", "TOPICS", "McapExport", "export_mcap", "ee_target_of"]

#: In the header (library field) of every MCAP file ffspace writes: the only MCAP files it overwrites.
MCAP_MARK = "ffspace MCAP export"

#: The inertial frame's name in the transforms.
WORLD_FRAME = "world"

#: The topics written (``/target`` only when there is a target).
TOPICS: tuple[str, ...] = ("/tf", "/joint_states", "/ee_pose", "/ee_path", "/target")


# -- JSON Schemas (Foxglove's, composed here from their parts) ----------------------------------

def _number_object(title: str, keys: str) -> dict[str, Any]:
    return {"title": title, "type": "object", "properties": {k: {"type": "number"} for k in keys},
            "required": list(keys)}


_TIME = {"type": "object", "title": "time",
         "properties": {"sec": {"type": "integer", "minimum": 0},
                        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}
_VECTOR3 = _number_object("foxglove.Vector3", "xyz")
_QUATERNION = _number_object("foxglove.Quaternion", "xyzw")
_POSE = {"title": "foxglove.Pose", "type": "object",
         "properties": {"position": _VECTOR3, "orientation": _QUATERNION}, "required": ["position", "orientation"]}
_FRAME_TRANSFORM = {
    "title": "foxglove.FrameTransform", "type": "object",
    "properties": {"timestamp": _TIME, "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
                   "translation": _VECTOR3, "rotation": _QUATERNION},
    "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"]}
_NUMBERS = {"type": "array", "items": {"type": "number"}}
_SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.FrameTransforms": {"type": "object", "properties": {"transforms": {"type": "array",
                                                                                  "items": _FRAME_TRANSFORM}},
                                 "required": ["transforms"]},
    "foxglove.PoseInFrame": {"type": "object", "properties": {"timestamp": _TIME, "frame_id": {"type": "string"},
                                                              "pose": _POSE},
                             "required": ["timestamp", "frame_id", "pose"]},
    "foxglove.PosesInFrame": {"type": "object",
                              "properties": {"timestamp": _TIME, "frame_id": {"type": "string"},
                                             "poses": {"type": "array", "items": _POSE}},
                              "required": ["timestamp", "frame_id", "poses"]},
    "ffspace.JointStates": {
        "type": "object",
        "description": "Arm joint states of a servicer (the fields of ROS sensor_msgs/JointState): position in rad "
                       "or m, velocity in rad/s or m/s, effort (joint torque or force) in N m or N",
        "properties": {"timestamp": _TIME, "name": {"type": "array", "items": {"type": "string"}},
                       "position": _NUMBERS, "velocity": _NUMBERS, "effort": _NUMBERS},
        "required": ["timestamp", "name", "position", "velocity", "effort"]},
}
_TOPIC_SCHEMA = {"/tf": "foxglove.FrameTransforms", "/joint_states": "ffspace.JointStates",
                 "/ee_pose": "foxglove.PoseInFrame", "/ee_path": "foxglove.PosesInFrame",
                 "/target": "foxglove.PoseInFrame"}


@dataclass(frozen=True)
class McapExport:
    """What :func:`export_mcap` wrote.

    Attributes
    ----------
    path
        The MCAP file.
    messages
        Messages per topic.
    links
        The child frames of ``/tf``, in message order.
    """

    path: Path
    messages: dict[str, int]
    links: tuple[str, ...]


def _time(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _vector(p: np.ndarray) -> dict[str, float]:
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


def _quaternion(rotation: np.ndarray) -> dict[str, float]:
    quat = pin.Quaternion(np.asarray(rotation, dtype=float))
    quat.normalize()
    return {"x": float(quat.x), "y": float(quat.y), "z": float(quat.z), "w": float(quat.w)}


def _relative(parent: np.ndarray, child: np.ndarray) -> np.ndarray:
    """parent^-1 child of two 4x4 rigid placements (the inverse written out: R^T, -R^T p)."""
    out = np.eye(4)
    rotation_t = parent[:3, :3].T
    out[:3, :3] = rotation_t @ child[:3, :3]
    out[:3, 3] = rotation_t @ (child[:3, 3] - parent[:3, 3])
    return out


def _pose(transform: np.ndarray) -> dict[str, Any]:
    return {"position": _vector(transform[:3, 3]), "orientation": _quaternion(transform[:3, :3])}


def _link_tree(servicer: Any) -> dict[str, tuple[str, int]]:
    """Every link (body frame) of the model -> (its parent link, or :data:`WORLD_FRAME`; its frame id), in tree order.

    A root link named like the world frame (a servicer URDF's massless ``world``) is the world frame itself.
    """
    model = servicer.model
    out: dict[str, tuple[str, int]] = {}
    for fid, frame in enumerate(model.frames):
        if frame.type != pin.FrameType.BODY:
            continue
        parent = int(frame.parentFrame)
        while parent > 0 and model.frames[parent].type != pin.FrameType.BODY:
            parent = int(model.frames[parent].parentFrame)
        parent_name = model.frames[parent].name if parent > 0 else WORLD_FRAME
        if frame.name == WORLD_FRAME and parent_name == WORLD_FRAME:
            continue
        out[frame.name] = (parent_name, fid)
    return out


def _joint_columns(servicer: Any, trajectory: Trajectory, q_pin: np.ndarray) -> tuple[list[str], np.ndarray,
                                                                                     np.ndarray, np.ndarray]:
    """Names, positions, velocities and torques of the arm joints, one row per sample."""
    model = servicer.model
    names, position = [], []
    for jid in servicer.arm_joint_ids:
        joint = model.joints[jid]
        names.append(model.names[jid])
        if joint.nq == 1:
            position.append(q_pin[:, joint.idx_q])
        else:  # a continuous joint: (cos, sin)
            position.append(np.arctan2(q_pin[:, joint.idx_q + 1], q_pin[:, joint.idx_q]))
    velocity = [trajectory.column(f"v:{name}") for name in names]
    effort = [trajectory.column(f"tau:{name}") for name in names]
    return names, np.column_stack(position), np.column_stack(velocity), np.column_stack(effort)


def ee_target_of(solution: Mapping[str, Any], path: str | os.PathLike[str] = "solution.json") -> np.ndarray | None:
    """The end-effector target a ``solution.json`` records, as a 4x4 world placement, or None.

    Parameters
    ----------
    solution
        The record (:func:`ffspace.results.read_solution`).
    path
        Its file, for messages.

    Returns
    -------
    numpy.ndarray or None
        ``ee_target.position`` with ``ee_target.rpy`` (identity when the target is a position only).

    Raises
    ------
    TrajectoryError
        If ``ee_target`` is there but not a position (three finite numbers) and an optional rpy.
    """
    target = solution.get("ee_target")
    if target is None:
        return None
    try:
        position = np.asarray(target["position"], dtype=float).reshape(3)
        rpy = target.get("rpy")
        rotation = np.eye(3) if rpy is None else pin.rpy.rpyToMatrix(*np.asarray(rpy, dtype=float).reshape(3))
    except (TypeError, ValueError, KeyError, AttributeError):
        raise TrajectoryError(f"{path}: \"ee_target\" is not {{\"position\": [x, y, z], \"rpy\": [r, p, y] or "
                              "null}") from None
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(rotation))):
        raise TrajectoryError(f"{path}: \"ee_target\" holds a number that is not finite")
    placement = np.eye(4)
    placement[:3, :3], placement[:3, 3] = rotation, position
    return placement


def export_mcap(servicer: Any, trajectory: Trajectory, path: str | os.PathLike[str], *,
                ee_target: np.ndarray | None = None, inputs: Sequence[str | os.PathLike[str]] = ()) -> McapExport:
    """Write a motion as an MCAP file with Foxglove schemas (the topics of this module's docstring).

    Parameters
    ----------
    servicer
        The :class:`ffspace.model.ServicerModel` the motion is of.
    trajectory
        The motion; every sample becomes one message per topic.  Its ``q:``, ``v:`` and ``tau:``
        columns must be the servicer's.
    path
        The ``.mcap`` file to write; its folder must exist.
    ee_target
        The end-effector target (4x4 world placement), published on ``/target``; None for none.
    inputs
        Further input files (the trajectory, ``solution.json``) that ``path`` must not be.

    Returns
    -------
    McapExport

    Raises
    ------
    OutputRefused
        If ``path`` is an input (the servicer's URDF included), or an existing file ffspace
        did not write.
    TrajectoryError
        If the trajectory does not match the servicer.
    FFSpaceError
        If the file cannot be written.

    Warns
    -----
    UserWarning
        When the motion starts before t = 0 (MCAP times are unsigned): every time is shifted
        so that it starts at 0.
    """
    from mcap.writer import Writer

    path = Path(path)
    check_replaceable_file(path, MCAP_MARK.encode(), inputs=(servicer.urdf_path, *inputs), option="--mcap")
    if not path.parent.is_dir():
        raise FFSpaceError(f"{path}: the output folder {str(path.parent)!r} does not exist")
    trajectory.check_matches(servicer)
    q_pin = trajectory.to_pinocchio(servicer)
    times = np.asarray(trajectory.t, dtype=float)
    shift = 0.0
    if times[0] < 0.0:
        shift = -float(times[0])
        warnings.warn(f"{trajectory.source or 'the trajectory'}: starts at t = {times[0]:g} s; MCAP times cannot "
                      f"be negative, so every time is shifted by {shift:g} s", stacklevel=2)
    stamps = [int(round((t + shift) * 1e9)) for t in times]

    tree = _link_tree(servicer)
    frames = {name: fid for name, (_, fid) in tree.items()}
    ee = servicer.ee_frame
    scene = RobotScene(servicer=servicer, visuals=[], link_frames={**frames, ee: servicer.ee_frame_id},
                       base_link=servicer.base_link)
    names, position, velocity, effort = _joint_columns(servicer, trajectory, q_pin)
    data = servicer.model.createData()
    placements = [scene.link_placements(q, data) for q in q_pin]  # each sample's placements, once
    ee_path = [_pose(frame[ee]) for frame in placements]

    def write(stream: Any) -> dict[str, int]:
        writer = Writer(stream)
        writer.start(profile="", library=MCAP_MARK)
        channels = {}
        for topic, schema in _TOPIC_SCHEMA.items():
            if topic == "/target" and ee_target is None:
                continue
            schema_id = writer.register_schema(name=schema, encoding="jsonschema",
                                               data=json.dumps({"title": schema, **_SCHEMAS[schema]}).encode())
            channels[topic] = writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id)
        counts = dict.fromkeys(channels, 0)

        def add(topic: str, ns: int, message: dict[str, Any]) -> None:
            writer.add_message(channels[topic], log_time=ns, publish_time=ns,
                               data=json.dumps(message, separators=(",", ":")).encode(), sequence=counts[topic])
            counts[topic] += 1

        for k, ns in enumerate(stamps):
            stamp = _time(ns)
            transforms = []
            for link, (parent, _) in tree.items():
                relative = placements[k][link] if parent == WORLD_FRAME else \
                    _relative(placements[k][parent], placements[k][link])
                transforms.append({"timestamp": stamp, "parent_frame_id": parent, "child_frame_id": link,
                                   "translation": _vector(relative[:3, 3]), "rotation": _quaternion(relative[:3, :3])})
            add("/tf", ns, {"transforms": transforms})
            add("/joint_states", ns, {"timestamp": stamp, "name": names, "position": position[k].tolist(),
                                      "velocity": velocity[k].tolist(), "effort": effort[k].tolist()})
            add("/ee_pose", ns, {"timestamp": stamp, "frame_id": WORLD_FRAME, "pose": ee_path[k]})
            if k == 0:
                # once, at the start: Foxglove shows the latest message of a topic, so they stay up
                add("/ee_path", ns, {"timestamp": stamp, "frame_id": WORLD_FRAME, "poses": ee_path})
                if ee_target is not None:
                    add("/target", ns, {"timestamp": stamp, "frame_id": WORLD_FRAME, "pose": _pose(ee_target)})
        writer.finish()
        return counts

    counts: dict[str, int] = {}
    try:
        atomic_write_bytes(path, lambda stream: counts.update(write(stream)))
    except OSError as exc:
        raise FFSpaceError(f"{path}: cannot write the MCAP file: {exc.strerror or exc}") from None
    return McapExport(path=path, messages=counts, links=tuple(tree))
