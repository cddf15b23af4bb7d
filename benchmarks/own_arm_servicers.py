"""Write the servicer URDFs of the own-arm benchmark (benchmarks/bench_own_arm.py).

Each arm from ``example-robot-data`` is mounted with ``ffspace mount ... --spatial`` on a
300 kg free-flying base (principal inertia 50 kg m^2, the arm's root 0.5 m above the base
CM) and written to ``benchmarks/out/own_arm/<arm>_servicer.urdf`` (ignored by git; the
problem files in ``benchmarks/problems/`` read them from there).  The Panda's two finger
joints (prismatic) are held closed: the arm is mounted from a copy of ``panda.urdf`` with
them fixed, so it has its 7 arm joints only.

Run from the repository root::

    python benchmarks/own_arm_servicers.py [--force]
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "out" / "own_arm"

#: base 300 kg; a homogeneous 1 m cube has I = m s^2 / 6 = 50 kg m^2; the arm on its top face
MOUNT = ["--base-mass", "300", "--base-inertia", "50", "50", "50", "--mount-xyz", "0", "0", "0.5"]

#: arm name -> (path inside example-robot-data's robots/, joints to hold fixed at 0)
ARMS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", ()),
    "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2")),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", ()),
}

_PACKAGE_PREFIX = "package://example-robot-data/robots/"


def robots_dir() -> Path:
    """example-robot-data's ``robots/`` folder."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))


def _with_fixed_joints(arm_urdf: Path, joints: tuple[str, ...], out: Path) -> Path:
    """A copy of ``arm_urdf`` with ``joints`` made fixed (at q = 0), mesh paths made relative."""
    tree = ET.parse(arm_urdf)
    found = {j.get("name"): j for j in tree.getroot().iter("joint") if j.get("name") in joints}
    missing = sorted(set(joints) - set(found))
    if missing:
        raise SystemExit(f"{arm_urdf}: no joint {missing[0]!r}")
    for joint in found.values():
        joint.set("type", "fixed")
        for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller"):
            for child in joint.findall(tag):
                joint.remove(child)
    for mesh in tree.getroot().iter("mesh"):
        filename = mesh.get("filename", "")
        if filename.startswith(_PACKAGE_PREFIX):
            target = robots_dir() / filename[len(_PACKAGE_PREFIX):]
            mesh.set("filename", os.path.relpath(target, out.parent.resolve()))
    tree.write(out, encoding="unicode", xml_declaration=True)
    return out


def servicer_urdf(arm: str, out_dir: Path = OUT) -> Path:
    """Where the servicer URDF of ``arm`` is written."""
    return out_dir / f"{arm}_servicer.urdf"


def write_servicers(force: bool = False, arms: tuple[str, ...] | None = None, out_dir: Path = OUT) -> list[Path]:
    """Mount every arm (or those given) unless its servicer URDF exists; return the paths."""
    from ffspace.cli import main as ffspace_main

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for arm in arms or tuple(ARMS):
        relpath, fixed = ARMS[arm]
        out = servicer_urdf(arm, out_dir)
        paths.append(out)
        if out.exists() and not force:
            continue
        src = robots_dir() / relpath
        if fixed:
            src = _with_fixed_joints(src, fixed, out_dir / f"{arm}_arm.urdf")
        rc = ffspace_main(["mount", str(src), *MOUNT, "--spatial", "-o", str(out)])
        if rc:
            raise SystemExit(f"ffspace mount failed for {arm} (exit {rc})")
    return paths


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--force", action="store_true", help="rewrite existing servicer URDFs")
    args = parser.parse_args()
    for p in write_servicers(force=args.force):
        print(p)
    sys.exit(0)
