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
