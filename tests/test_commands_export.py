"""Tests of ``ffspace export DIR --mcap FILE`` (ffspace.commands.export) as a user runs it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ffspace.cli import main
from ffspace.model import load_servicer
from ffspace.trajectory import Trajectory
from conftest import mcap_matches_trajectory, mcap_matrix, quick_paper_problem


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """``ffspace solve --out DIR`` of the paper's problem, with quick settings."""
    folder = tmp_path_factory.mktemp("solved")
    problem = quick_paper_problem(folder, intervals=4, degree=6, mesh_iterations=1)
    out = folder / "res"
    assert main(["solve", str(problem), "--out", str(out), "--no-plots", "--quiet"]) in (0, 1)
    assert (out / "trajectory.csv").is_file()
    return out


def test_export_of_a_solved_paper_problem_matches_its_trajectory(solved, tmp_path, capsys):
    out = tmp_path / "motion.mcap"
    assert main(["export", str(solved), "--mcap", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    record = json.loads((solved / "solution.json").read_text())
    servicer = load_servicer(record["urdf"])
    trajectory = Trajectory.read_csv(solved / "trajectory.csv")
    by_topic = mcap_matches_trajectory(out, servicer, trajectory)
    assert "/target" not in by_topic  # the paper's problem targets joints, not an end-effector pose
    # the planar base, independently of Pinocchio: its CM at (base_x, base_y), turned by base_theta
    base = servicer.base_link
    for k in (0, len(trajectory.t) // 2, len(trajectory.t) - 1):
        (item,) = [x for x in by_topic["/tf"][k][1]["transforms"] if x["child_frame_id"] == base]
        assert item["parent_frame_id"] == "world"
        placement = mcap_matrix(item)
        com = servicer.model.inertias[1].lever
        world_com = placement[:3, :3] @ com + placement[:3, 3]
        assert np.allclose(world_com[:2], [trajectory.column("q:base_x")[k], trajectory.column("q:base_y")[k]],
                           atol=1e-9)
        assert math.isclose(math.atan2(placement[1, 0], placement[0, 0]), trajectory.column("q:base_theta")[k],
                            abs_tol=1e-9)
    # written again over its own file: allowed
    assert main(["export", str(solved), "--mcap", str(out)]) == 0


def test_bad_inputs_are_one_line_and_write_nothing(solved, tmp_path, paper_urdf, capsys):
    def fails(args, match):
        assert main(["export", *args]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and match in err, err

    fails([str(tmp_path / "nowhere"), "--mcap", str(tmp_path / "a.mcap")], "no such results folder")
    empty = tmp_path / "empty"
    empty.mkdir()
    fails([str(empty), "--mcap", str(tmp_path / "a.mcap")], "results folder has no trajectory.csv")
    csv = solved / "trajectory.csv"
    before = csv.read_bytes()
    fails([str(solved), "--mcap", str(csv)], "is this run's input")
    fails([str(solved), "--mcap", str(solved / "solution.json")], "is this run's input")
    assert csv.read_bytes() == before
    urdf_copy = tmp_path / "servicer.urdf"
    urdf_copy.write_bytes(paper_urdf.read_bytes())
    fails([str(solved), "--urdf", str(urdf_copy), "--mcap", str(urdf_copy)], "is this run's input")
    mine = tmp_path / "mine.mcap"
    mine.write_text("a user's file")
    fails([str(solved), "--mcap", str(mine)], "was not written by ffspace")
    assert mine.read_text() == "a user's file"
    assert not (tmp_path / "a.mcap").exists()
    assert not [p for p in tmp_path.iterdir() if "ffspace-p" in p.name]
