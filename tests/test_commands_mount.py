"""Tests of ``ffspace mount`` (ffspace.commands.mount) as a user runs it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ffspace.cli import main
from ffspace.model import load_servicer

_INERTIAL = ('<inertial><origin xyz="0.2 0 0"/><mass value="2"/>'
             '<inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>')


@pytest.fixture
def planar_arm(write_urdf):
    """A one-joint arm turning about its z axis (so it fits a planar base)."""
    return write_urdf(
        '<?xml version="1.0"?>\n<robot name="flat">\n'
        f'<link name="arm_root">{_INERTIAL}</link>\n<link name="upper">{_INERTIAL}</link>\n'
        '<joint name="j1" type="revolute"><parent link="arm_root"/><child link="upper"/>'
        '<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-2" upper="2" effort="5" velocity="1"/></joint>\n</robot>\n',
        name="flat.urdf",
    )


def test_cli_mount(planar_arm, tmp_path, capsys):
    out = tmp_path / "cli.urdf"
    status = main([
        "mount", str(planar_arm), "--base-mass", "1100", "--base-inertia", "183", "183", "183",
        "--mount-xyz", "0.5", "0", "0", "--planar", "-o", str(out),
    ])
    assert status == 0
    assert "planar base 'servicer_base'" in capsys.readouterr().out
    servicer = load_servicer(out)
    assert servicer.model.jointPlacements[2].translation == pytest.approx([0.5, 0, 0])


def test_cli_mount_error_is_one_line(planar_arm, tmp_path, capsys):
    status = main([
        "mount", str(planar_arm), "--base-mass", "-5", "--base-inertia", "1", "1", "1",
        "--mount-xyz", "0", "0", "0", "--spatial", "-o", str(tmp_path / "x.urdf"),
    ])
    assert status == 2
    err = capsys.readouterr().err
    assert err.startswith("ffspace mount: error:") and "must be positive" in err
    assert "Traceback" not in err


def _mount_argv(arm, out):
    return ["mount", str(arm), "--base-mass", "100", "--base-inertia", "10", "10", "10",
            "--mount-xyz", "0", "-0.5", "-1e-05", "--planar", "-o", str(out)]


def test_cli_mount_output_is_a_directory(planar_arm, tmp_path, capsys):
    assert main(_mount_argv(planar_arm, tmp_path)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a directory" in err and str(tmp_path) in err


def test_cli_mount_unwritable_output(planar_arm, tmp_path, capsys):
    # /proc is not writable even for root: the same OSError as a read-only filesystem
    out = "/proc/ffspace-test-servicer.urdf"
    assert main(_mount_argv(planar_arm, out)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write the servicer URDF" in err and out in err


def test_mount_holds_a_gripper_joint_fixed(erd_arm_urdfs, tmp_path, capsys):
    out = tmp_path / "panda_servicer.urdf"
    rc = main(["mount", str(erd_arm_urdfs["panda"]), "--base-mass", "300", "--base-inertia", "50", "50", "50",
               "--mount-xyz", "0", "0", "0.5", "--spatial", "--fixed-joint", "panda_finger_joint1",
               "--fixed-joint", "panda_finger_joint2", "-o", str(out)])
    assert rc == 0
    servicer = load_servicer(out)
    assert len(servicer.arm_joint_names) == 7 and "panda_finger_joint1" not in servicer.arm_joint_names
    assert main(["mount", str(erd_arm_urdfs["panda"]), "--base-mass", "300", "--base-inertia", "50", "50", "50",
                 "--mount-xyz", "0", "0", "0.5", "--spatial", "-o", str(tmp_path / "free.urdf")]) == 0
    free = load_servicer(tmp_path / "free.urdf")
    # the fingers' mass stays on the arm
    mass = sum(i.mass for i in servicer.model.inertias)
    assert mass == pytest.approx(sum(i.mass for i in free.model.inertias))
    rc = main(["mount", str(erd_arm_urdfs["panda"]), "--base-mass", "300", "--base-inertia", "50", "50", "50",
               "--mount-xyz", "0", "0", "0.5", "--spatial", "--fixed-joint", "panda_wrist", "-o",
               str(tmp_path / "bad.urdf")])
    err = capsys.readouterr().err
    assert rc == 2 and "joint 'panda_wrist': no movable joint of that name to hold fixed; movable joints:" in err


def test_mount_rpy_takes_multiples_of_pi(erd_arm_urdfs, tmp_path, capsys):
    # the spellings a problem file accepts, negative ones included (argparse took -pi/2 for an option)
    common = ["mount", str(erd_arm_urdfs["ur5"]), "--base-mass", "300", "--base-inertia", "50", "50", "50",
              "--mount-xyz", "0", "0", "0.5", "--spatial"]
    assert main(common + ["--mount-rpy", "0", "-pi/2", "0.25*pi", "-o", str(tmp_path / "a.urdf")]) == 0
    assert main(common + ["--mount-rpy", "0", str(-math.pi / 2), str(math.pi / 4), "-o", str(tmp_path / "b.urdf")]) == 0
    a, b = (load_servicer(tmp_path / name) for name in ("a.urdf", "b.urdf"))
    assert np.allclose(a.model.jointPlacements[2].rotation, b.model.jointPlacements[2].rotation, atol=1e-12)
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        main(common + ["--mount-rpy", "0", "pi/zero", "0", "-o", str(tmp_path / "c.urdf")])
    assert exit_info.value.code == 2
    assert "multiple of pi such as 'pi/2'" in capsys.readouterr().err


def test_held_joints_sit_where_the_movable_joint_would_put_them(erd_arm_urdfs, tmp_path, capsys):
    # a revolute joint held at 0.7 rad and a prismatic finger held at 0.02 m: every link lands exactly
    # where the full arm puts it with those joint values
    import pinocchio as pin

    common = ["mount", str(erd_arm_urdfs["panda"]), "--base-mass", "300", "--base-inertia", "50", "50", "50",
              "--mount-xyz", "0", "0", "0.5", "--spatial"]
    assert main(common + ["-o", str(tmp_path / "full.urdf")]) == 0
    kept = [f"panda_joint{i}" for i in (1, 2, 3, 5, 6, 7)]
    assert main(common + [a for j in kept for a in ("--arm-joint", j)]
                + ["--fixed-joint", "panda_joint4=-0.7", "--fixed-joint", "panda_finger_joint1=0.02",
                   "-o", str(tmp_path / "held.urdf")]) == 0
    full, held = load_servicer(tmp_path / "full.urdf"), load_servicer(tmp_path / "held.urdf")
    assert held.arm_joint_names == tuple(kept)
    rng = np.random.default_rng(1)
    values = dict(zip(kept, rng.uniform(-1, 1, len(kept))))
    values.update({"panda_joint4": -0.7, "panda_finger_joint1": 0.02, "panda_finger_joint2": 0.0})
    placements = []
    for servicer in (full, held):
        model = servicer.model
        q = pin.neutral(model)
        for name in servicer.arm_joint_names:
            q[model.joints[model.getJointId(name)].idx_q] = values[name]
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        placements.append({f.name: data.oMf[i] for i, f in enumerate(model.frames)
                           if f.name in ("panda_link7", "panda_hand", "panda_leftfinger", "panda_rightfinger")})
    for name, placement in placements[0].items():
        assert placements[1][name].isApprox(placement, 1e-10), name
    # the mass held fixed stays on the arm
    assert sum(i.mass for i in held.model.inertias) == pytest.approx(sum(i.mass for i in full.model.inertias))
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(common + ["--fixed-joint", "=1", "-o", str(tmp_path / "bad.urdf")])
    assert main(common + ["--arm-joint", "panda_joint9", "-o", str(tmp_path / "bad.urdf")]) == 2
    assert "no movable joint of that name to keep" in capsys.readouterr().err


def test_an_angle_of_more_than_a_turn_is_warned_about():
    # --mount-rpy 0 90 0 is 90 rad: degrees, most likely
    from ffspace.commands._common import angle_rad

    with pytest.warns(UserWarning, match=r"angle 90 is 90 rad \(5157 deg\): angles are radians"):
        assert angle_rad("90") == 90.0
    assert angle_rad("-pi/2") == pytest.approx(-math.pi / 2)
