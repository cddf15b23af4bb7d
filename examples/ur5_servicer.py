"""UR5 on a 100 kg free-flying servicer: tool between two poses, least base disturbance.

Run ``python examples/ur5_servicer.py``; see examples/README.md.
"""

import sys

from _spatial_example import run

MOUNT = ["--base-mass", "100", "--base-inertia", "16", "16", "16", "--mount-xyz", "0", "0", "0.5"]

if __name__ == "__main__":
    sys.exit(run("ur5", "ur_description/urdf/ur5_robot.urdf", MOUNT))
