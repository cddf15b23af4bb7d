"""Frame look-up when a URDF gives a link and a joint the same name (as Unitree Z1 does)."""

import numpy as np
import pinocchio as pin
import pytest

from ffspace._frames import find_frame_id
from ffspace.dynamics import SymbolicDynamics
from ffspace.errors import ModelError
from ffspace.model import load_servicer

URDF = """<robot name="same_names">
  <link name="world"/>
  <joint name="base_float" type="floating"><parent link="world"/><child link="base"/></joint>
  <link name="base"><inertial><mass value="100"/><inertia ixx="10" iyy="10" izz="10" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="3" velocity="1"/></joint>
  <link name="arm"><inertial><origin xyz="0.5 0 0"/><mass value="5"/><inertia ixx="0.1" iyy="0.5" izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tip" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="1 0 0"/></joint>
  <link name="tip"/>
</robot>
"""


@pytest.fixture()
def servicer(tmp_path):
    path = tmp_path / "same_names.urdf"
    path.write_text(URDF)
    return load_servicer(path, ee_frame="tip")


def test_body_frame_wins_over_the_joint_frame(servicer):
    model = servicer.model
    assert sum(f.name == "tip" for f in model.frames) == 2  # the fixed joint and the link
    frame_id = find_frame_id(model, "tip")
    assert model.frames[frame_id].type == pin.FrameType.BODY
    assert servicer.ee_frame_id == frame_id
    assert find_frame_id(model, "no_such_frame") is None


def test_dynamics_place_the_shared_name_at_the_link(servicer):
    dynamics = SymbolicDynamics(servicer.model)
    q = pin.neutral(servicer.model)
    q[servicer.model.joints[2].idx_q] = 0.3
    p, _ = dynamics.frame_placement("tip")(q)
    expected = [0.5 + np.cos(0.3), np.sin(0.3), 0.0]
    np.testing.assert_allclose(np.array(p).reshape(-1), expected, atol=1e-12)
    with pytest.raises(ModelError, match="unknown frame"):
        dynamics.frame_placement("no_such_frame")


def test_function_name_takes_any_frame_name():
    import casadi as ca

    from ffspace._frames import function_name

    for frame in ("px100/left_finger_link", "link-1.b", "__x__", "tool0"):
        name = function_name("placement", frame)
        x = ca.SX.sym("x")
        assert ca.Function(name, [x], [x]).name() == name
    assert function_name("placement", "px100/left_finger_link") == "placement_px100_left_finger_link"
