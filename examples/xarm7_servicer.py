"""xArm7 on a 100 kg free-flying servicer: end effector between two poses, least base disturbance.

Run ``python examples/xarm7_servicer.py``; see examples/README.md (and its note on why this
one does not verify yet: the xArm7's light wrist makes the problem very ill-conditioned).
"""

import sys

from _spatial_example import run

MOUNT = ["--base-mass", "100", "--base-inertia", "16", "16", "16", "--mount-xyz", "0", "0", "0.5"]

if __name__ == "__main__":
    sys.exit(run("xarm7", "xarm_description/urdf/xarm7.urdf", MOUNT))
