"""Franka Panda (7 DoF) on a 300 kg free-flying servicer: hand between two poses, least base disturbance.

Run ``python examples/panda_servicer.py``; see examples/README.md.

panda.urdf ends in two prismatic finger joints; ``--fixed-joint`` holds them at zero (the
fingers' mass stays on the hand), so the servicer has the arm's seven joints.
"""

import sys

from _spatial_example import run

MOUNT = ["--base-mass", "300", "--base-inertia", "50", "50", "50", "--mount-xyz", "0", "0", "0.5",
         "--fixed-joint", "panda_finger_joint1", "--fixed-joint", "panda_finger_joint2"]

if __name__ == "__main__":
    sys.exit(run("panda", "panda_description/urdf/panda.urdf", MOUNT))
