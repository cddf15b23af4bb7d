"""Unitree Z1 on a 100 kg free-flying servicer: flange between two poses, least base disturbance.

Run ``python examples/z1_servicer.py``; see examples/README.md.

z1.urdf has six arm joints and a seventh revolute joint, ``jointGripper``, the gripper's
moving jaw; ``ffspace mount`` would keep it as an actuated arm joint.  This example holds the
gripper closed instead: it mounts a copy of z1.urdf (written next to the results) in which
``jointGripper`` is a fixed joint at 0 rad, the closed position.  The jaw's mass and inertia
stay on the arm, rigidly attached to the flange.  (Left free, the 0.28 kg jaw is a joint
whose motion costs almost no torque, and the least-effort problem does not verify: see
examples/README.md.)
"""

import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from _spatial_example import robots_dir, run

MOUNT = ["--base-mass", "100", "--base-inertia", "16", "16", "16", "--mount-xyz", "0", "0", "0.5"]
GRIPPER_JOINT = "jointGripper"
_PACKAGE_PREFIX = "package://example-robot-data/robots/"


def gripper_closed(arm_urdf: Path, out_dir: Path) -> Path:
    """Write ``out_dir/z1_gripper_closed.urdf``: z1.urdf with the gripper joint fixed, closed."""
    tree = ET.parse(arm_urdf)
    joints = [j for j in tree.getroot().iter("joint") if j.get("name") == GRIPPER_JOINT]
    if len(joints) != 1 or joints[0].get("type") != "revolute":
        raise SystemExit(f"{arm_urdf}: expected one revolute joint {GRIPPER_JOINT!r}")
    joints[0].set("type", "fixed")  # at its origin, q = 0: the jaw closed (URDF limits [-1.5707, 0])
    for tag in ("axis", "limit", "dynamics"):
        for child in joints[0].findall(tag):
            joints[0].remove(child)
    # the copy lives outside example-robot-data: point its meshes at the package by relative path
    for mesh in tree.getroot().iter("mesh"):
        filename = mesh.get("filename", "")
        if filename.startswith(_PACKAGE_PREFIX):
            target = robots_dir() / filename[len(_PACKAGE_PREFIX):]
            mesh.set("filename", os.path.relpath(target, out_dir.resolve()))
    out = out_dir / "z1_gripper_closed.urdf"
    tree.write(out, encoding="unicode", xml_declaration=True)
    return out


if __name__ == "__main__":
    sys.exit(run("z1", "z1_description/urdf/z1.urdf", MOUNT, prepare_arm=gripper_closed))
