"""Tests of ``ffspace check`` (ffspace.commands.check) as a user runs it."""

from __future__ import annotations

import json
from pathlib import Path

from ffspace.cli import main
from conftest import PAPER_URDF

ROBOT = str(PAPER_URDF)


def _json(capsys, argv):
    status = main(argv)
    return status, json.loads(capsys.readouterr().out)


def test_check_paper_json(capsys):
    status, data = _json(capsys, ["check", ROBOT, "--paper", "--samples", "40", "--json"])
    assert status == 0
    assert data["samples"] == 40
    assert len(data["entries"]) == 50
    assert data["disagree"] == ["M44", "C34"]
    assert {e["name"] for e in data["errata"]} >= {"M44", "C34", "eq. (36)"}


def test_check_paper_table(capsys):
    assert main(["check", ROBOT, "--paper", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    assert "M44    DISAGREE" in out
    assert "48 of 50 entries agree" in out
    assert "Errata" in out


def test_check_numeric_json(capsys):
    status, data = _json(capsys, ["check", ROBOT, "--samples", "5", "--json"])
    assert status == 0
    assert data["passed"] is True
    names = " ".join(c["name"] for c in data["checks"])
    for word in ("mass", "coriolis", "momentum"):
        assert word in names.lower()
    assert all(c["passed"] for c in data["checks"])


def test_check_numeric_table(capsys):
    assert main(["check", ROBOT, "--samples", "3"]) == 0
    assert "all checks passed" in capsys.readouterr().out


def test_check_paper_refuses_a_spatial_arm(capsys, tmp_path):
    text = Path(ROBOT).read_text().replace('type="planar"', 'type="floating"')
    path = tmp_path / "spatial.urdf"
    path.write_text(text)
    assert main(["check", str(path), "--paper"]) == 2
    assert "planar base" in capsys.readouterr().err


def test_check_missing_file_is_one_clear_line(capsys, tmp_path):
    assert main(["check", str(tmp_path / "nope.urdf")]) == 2
    err = capsys.readouterr().err
    assert "nope.urdf" in err and "Traceback" not in err


def test_check_samples_must_be_positive(capsys):
    for samples in ("-3", "0", "1000001"):
        assert main(["check", ROBOT, "--samples", samples]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--samples" in err and samples in err


def test_check_seed_must_be_a_valid_seed(capsys):
    # found by tests/fuzz: numpy refused a negative seed with a traceback
    for seed in ("-1", str(2**64)):
        assert main(["check", ROBOT, "--seed", seed]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--seed" in err and seed in err


def _two_hands_servicer(write_urdf):
    """A spatial servicer whose arm ends in 'left_hand'; 'right_hand', fixed to the base, comes last.

    Like a humanoid mounted by one arm (trial 2, G1): the model's last frame is a hand that
    does not move, while mount and solve use the arm's hand.
    """
    inertial = ('<inertial><origin xyz="0.1 0 0"/><mass value="{m}"/>'
                '<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>')
    limit = '<limit lower="-2" upper="2" effort="5" velocity="1"/>'
    return write_urdf(
        '<robot name="two_hands">'
        '<link name="world"/>'
        f'<link name="servicer_base">{inertial.format(m=50)}</link>'
        '<joint name="servicer_float" type="floating"><parent link="world"/><child link="servicer_base"/>'
        '</joint>'
        f'<link name="upper">{inertial.format(m=2)}</link>'
        f'<link name="left_hand">{inertial.format(m=1)}</link>'
        f'<link name="right_hand">{inertial.format(m=1)}</link>'
        '<joint name="j1" type="revolute"><parent link="servicer_base"/><child link="upper"/>'
        f'<origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>{limit}</joint>'
        '<joint name="j2" type="revolute"><parent link="upper"/><child link="left_hand"/>'
        f'<origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>{limit}</joint>'
        '<joint name="right_fixed" type="fixed"><parent link="servicer_base"/><child link="right_hand"/>'
        '<origin xyz="-0.3 0 0"/></joint>'
        '</robot>', name="two_hands.urdf")


def test_check_uses_the_end_effector_of_mount_and_solve(capsys, write_urdf):
    # trial 2, finding 12: check checked a frame fixed to the base (the model's last frame)
    from ffspace.model import load_servicer

    path = _two_hands_servicer(write_urdf)
    servicer = load_servicer(path)
    assert servicer.ee_frame == "left_hand"
    assert servicer.model.frames[-1].name == "right_hand"  # what the old rule checked
    status, data = _json(capsys, ["check", str(path), "--samples", "2", "--json"])
    assert status == 0 and data["ee_frame"] == "left_hand"
    frames = {c["name"].split("[")[1].rstrip("]") for c in data["checks"] if c["name"].startswith("frame_")}
    assert frames == {"servicer_base", "left_hand"}
    # the table says which end effector it checked; --ee-frame picks another, as solve's ee_frame does
    assert main(["check", str(path), "--samples", "2", "--ee-frame", "right_hand"]) == 0
    out = capsys.readouterr().out
    assert "end effector 'right_hand'" in out and "frame_placement[right_hand]" in out
    assert "frame_placement[left_hand]" not in out
