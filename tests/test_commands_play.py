"""Tests of ``ffspace play`` (ffspace.commands.play) as a user runs it."""

from __future__ import annotations

import json

import pytest

from ffspace.cli import main
from ffspace.model import load_servicer
from conftest import html_commands, paper_motion


@pytest.fixture(scope="module")
def paper(paper_urdf):
    return load_servicer(paper_urdf)


def _results_dir(tmp_path, paper, urdf):
    folder = tmp_path / "results"
    folder.mkdir()
    paper_motion(paper, n=41).write_csv(folder / "trajectory.csv")
    if urdf is not None:
        (folder / "solution.json").write_text(json.dumps({"urdf": str(urdf), "objective": 1.0}))
    return folder


def test_cli_play_dir_writes_html(paper, paper_urdf, tmp_path, capsys):
    folder = _results_dir(tmp_path, paper, paper_urdf)
    out = tmp_path / "out.html"
    assert main(["play", str(folder), "--html", str(out), "--fps", "10"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    (animation,) = [c for c in html_commands(out.read_text()) if c["type"] == "set_animation"]
    assert len(animation["animations"][0]["clip"]["tracks"][0]["times"].data) == 41 * 4  # float32 frame keys


def test_cli_play_mesh_budget_and_full_meshes(tmp_path, capsys):
    import trimesh

    from conftest import paper_with_mesh

    urdf = paper_with_mesh(tmp_path / "robot", "ball.stl")
    trimesh.creation.icosphere(subdivisions=3, radius=0.1).export(tmp_path / "robot" / "ball.stl")
    servicer = load_servicer(urdf)
    folder = _results_dir(tmp_path, servicer, urdf)

    def ball(*options):
        out = tmp_path / "ball.html"
        assert main(["play", str(folder), "--html", str(out), *options]) == 0
        (geometry,) = [c["object"]["geometries"][0] for c in html_commands(out.read_text())
                       if c["type"] == "set_object" and c["path"].endswith("link2/visual_0")]
        return geometry

    assert len(ball("--mesh-budget", "300")["data"]["index"]["array"].data) <= 300 * 3 * 2  # uint16 indices
    assert len(ball()["data"]["index"]["array"].data) == 1280 * 3 * 2  # under the default budget: all kept
    assert ball("--full-meshes")["format"] == "stl"
    capsys.readouterr()
    for bad in (["--mesh-budget", "0"], ["--mesh-budget", "many"], ["--mesh-budget", "10", "--full-meshes"]):
        with pytest.raises(SystemExit):
            main(["play", str(folder), "--html", str(tmp_path / "x.html"), *bad])
        err = capsys.readouterr().err
        assert "--mesh-budget" in err and ("whole number" in err or "not allowed with" in err), err


def test_cli_play_needs_a_urdf(paper, paper_urdf, tmp_path, capsys):
    folder = _results_dir(tmp_path, paper, None)
    assert main(["play", str(folder), "--html", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert "no solution.json" in err and "pass --urdf URDF" in err
    (folder / "solution.json").write_text(json.dumps({"objective": 1.0}))
    assert main(["play", str(folder), "--html", str(tmp_path / "x.html")]) == 2
    assert 'no "urdf" key' in capsys.readouterr().err
    # --urdf with the CSV file itself works without solution.json's key.
    csv_path = folder / "trajectory.csv"
    assert main(["play", str(csv_path), "--urdf", str(paper_urdf), "--html", str(tmp_path / "y.html")]) == 0
    assert (tmp_path / "y.html").is_file()


def test_cli_play_reports_a_mismatching_urdf(paper, erd_arm_urdfs, tmp_path, capsys):
    folder = _results_dir(tmp_path, paper, erd_arm_urdfs["ur5"])
    (folder / "solution.json").write_text(json.dumps({"urdf": str(erd_arm_urdfs["ur5"]), "base": "spatial"}))
    assert main(["play", str(folder), "--html", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert "does not match the model" in err and "the model's are shoulder_pan_joint" in err
    assert not (tmp_path / "x.html").exists()
