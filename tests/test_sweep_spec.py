"""Sweep files: parsing, overrides by dotted path, points and tasks, the problem text a task gets."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from ffspace.errors import ProblemFileError
from ffspace.space.problem_file import load_problem
from ffspace.sweep import apply_overrides, load_sweep, parse_sweep, sweep_points, sweep_tasks
from ffspace.sweep._toml import dumps
from ffspace.sweep.tasks import URDF_NAME, bundle_files, point_problem_text

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "problems" / "crain_ulrich.toml"


def spec_of(axes=None, **sweep):
    return parse_sweep({"sweep": {"problem": str(PAPER), **sweep}, "axes": axes or {}})


def test_grid_values_random_and_product():
    spec = spec_of({"time.tf": {"grid": [2.0, 4.0, 3]}, "bounds.torque.*": {"values": [1.0, 3.0]}}, starts=2)
    assert spec.axes[0].values == (2.0, 3.0, 4.0)
    points = sweep_points(spec)
    assert len(points) == 6 and points[0].values == {"time.tf": 2.0, "bounds.torque.*": 1.0}
    assert len({p.point_id for p in points}) == 6
    tasks = sweep_tasks(spec)
    assert len(tasks) == 12 and len({t.seed for t in tasks}) == 12
    assert [t.start for t in tasks[:2]] == [0, 1]
    r1 = spec_of({"time.tf": {"random": [2.0, 4.0], "samples": 5}}, seed=7)
    r2 = spec_of({"time.tf": {"random": [2.0, 4.0], "samples": 5}}, seed=7)
    r3 = spec_of({"time.tf": {"random": [2.0, 4.0], "samples": 5}}, seed=8)
    assert r1.axes[0].values == r2.axes[0].values != r3.axes[0].values
    assert all(2.0 <= v <= 4.0 for v in r1.axes[0].values)


def test_zip_pairs_axes_and_needs_equal_lengths():
    spec = spec_of({"final.joints.shoulder": {"values": [0.1, 0.2]}, "final.joints.elbow": {"values": [0.3, 0.4]}},
                   combine="zip")
    assert [p.values["final.joints.elbow"] for p in sweep_points(spec)] == [0.3, 0.4]
    with pytest.raises(ProblemFileError, match="zip"):
        spec_of({"final.joints.shoulder": {"values": [0.1]}, "final.joints.elbow": {"values": [0.3, 0.4]}},
                combine="zip")


def test_point_ids_do_not_depend_on_order():
    a = {p.point_id for p in sweep_points(spec_of({"time.tf": {"values": [3.0, 4.0]}}))}
    b = {p.point_id for p in sweep_points(spec_of({"time.tf": {"values": [4.0, 3.0]}}))}
    assert a == b


@pytest.mark.parametrize("data, element", [
    ({"sweep": {"problem": str(PAPER), "strats": 2}}, "sweep.strats"),
    ({"sweep": {"problem": str(PAPER), "starts": 0}}, "sweep.starts"),
    ({"sweep": {"problem": str(PAPER)}, "axes": {"time.tff": {"values": [1.0]}}}, None),
    ({"sweep": {"problem": str(PAPER)}, "axes": {"nosuch.tf": {"values": [1.0]}}}, "no table [nosuch]"),
    ({"sweep": {"problem": str(PAPER)}, "axes": {"bounds.torque": {"values": [1.0]}}}, "not a scalar"),
    ({"sweep": {"problem": str(PAPER)}, "axes": {"time.tf": {"grid": [1.0, 2.0]}}}, "grid"),
    ({"sweep": {"problem": str(PAPER)}, "axes": {"time.tf": {"random": [1.0, 2.0]}}}, "samples"),
    ({"sweep": {"problem": str(PAPER)}, "set": {"time.tf": [1, 2]}}, "scalar"),
    ({"sweep": {"problem": "missing.toml"}}, "cannot read"),
])
def test_bad_sweeps_name_the_key(data, element, tmp_path):
    path = tmp_path / "s.toml"
    if element is None:  # an unknown leaf is allowed (it may be optional); its table must exist
        parse_sweep(data, path)
        return
    with pytest.raises(ProblemFileError, match=element.replace("[", r"\[").replace("]", r"\]")) as info:
        parse_sweep(data, path)
    assert str(path) in str(info.value)


def test_overrides_by_dotted_path_and_table_star():
    problem = tomllib.loads(PAPER.read_text())
    out = apply_overrides(problem, {"time.tf": 6.0, "bounds.torque.*": 1.5, "objective.name": "effort",
                                    "bounds.rate.elbow": 2.0})
    assert out["time"]["tf"] == 6.0 and out["objective"]["name"] == "effort"
    assert out["bounds"]["torque"] == {"shoulder": 1.5, "elbow": 1.5}
    assert out["bounds"]["rate"] == {"elbow": 2.0}
    assert problem["time"]["tf"] == 4.0  # the original is untouched


def test_toml_writer_round_trips_the_paper_problem():
    problem = tomllib.loads(PAPER.read_text())
    assert tomllib.loads(dumps(problem)) == problem
    odd = {"a": {"b c": [1, 2.5, "x\"y"], "inf": float("inf"), "t": True, "inline": [{"k": 1}]}}
    assert tomllib.loads(dumps(odd)) == odd


def test_point_problem_text_loads_with_the_bundled_urdf(tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'[sweep]\nproblem = "{PAPER}"\n[set]\n"objective.name" = "effort"\n'
                     '[axes]\n"time.tf" = { values = [5.5] }\n')
    spec = load_sweep(sweep)
    files = bundle_files(spec)
    assert list(files) == [URDF_NAME] and files[URDF_NAME] == (REPO / "robots" / "crain_ulrich_2dof.urdf").read_bytes()
    folder = tmp_path / "task"
    folder.mkdir()
    (folder / URDF_NAME).write_bytes(files[URDF_NAME])
    (folder / "problem.toml").write_text(point_problem_text(spec, sweep_points(spec)[0].values))
    problem = load_problem(folder / "problem.toml")
    assert problem.tf == 5.5 and problem.objective.name == "effort"
    assert problem.urdf == (folder / URDF_NAME).resolve()


def test_bundle_copies_meshes_and_rewrites_their_names(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "link.stl").write_bytes(b"solid x\nendsolid x\n")
    absolute = tmp_path / "abs.dae"
    absolute.write_bytes(b"<COLLADA/>")
    (tmp_path / "r.urdf").write_text(
        '<robot name="r"><link name="a"><visual><geometry><mesh filename="meshes/link.stl"/></geometry></visual>'
        f'<visual><geometry><mesh filename="file://{absolute}"/></geometry></visual>'
        '<visual><geometry><mesh filename="package://pkg/m.stl"/></geometry></visual></link></robot>')
    problem = tmp_path / "p.toml"
    problem.write_text('[model]\nurdf = "r.urdf"\n')
    spec = parse_sweep({"sweep": {"problem": str(problem)}})
    files = bundle_files(spec)
    assert files["meshes/0_link.stl"] == b"solid x\nendsolid x\n" and files["meshes/1_abs.dae"] == b"<COLLADA/>"
    urdf = files[URDF_NAME].decode()
    assert 'filename="meshes/0_link.stl"' in urdf and 'filename="meshes/1_abs.dae"' in urdf
    assert 'filename="package://pkg/m.stl"' in urdf
    (tmp_path / "meshes" / "link.stl").unlink()
    with pytest.raises(ProblemFileError, match="link.stl"):
        bundle_files(spec)


def test_map_preset_arguments():
    from ffspace.commands.map import parse_grid, parse_setting

    assert parse_grid("final.joints.elbow=-1.5:1.5:9", "--y") == ("final.joints.elbow", {"grid": [-1.5, 1.5, 9]})
    for bad in ("final.joints.elbow", "final.joints.elbow=-1.5:1.5", "x=a:b:c"):
        with pytest.raises(ProblemFileError, match="--y"):
            parse_grid(bad, "--y")
    assert parse_setting("time.tf=4") == ("time.tf", 4)
    assert parse_setting("objective.name=effort") == ("objective.name", "effort")
    assert parse_setting('objective.name="attitude + 0.1*effort"') == ("objective.name", "attitude + 0.1*effort")


def test_cli_lists_sweep_and_map():
    from ffspace.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["sweep", "s.toml", "--out", "d", "--workers", "3"])
    assert args.command == "sweep" and args.workers == 3 and args.scheduler is None
    args = parser.parse_args(["map", "p.toml", "--x", "a=0:1:2", "--y", "b=0:1:2", "--out", "d",
                              "--scheduler", "tcp://127.0.0.1:8786"])
    assert args.command == "map" and args.scheduler == "tcp://127.0.0.1:8786" and args.starts == 1


def test_more_points_or_starts_extend_a_sweep_other_settings_do_not():
    base = spec_of({"time.tf": {"values": [4.0]}}, starts=2)
    more = spec_of({"time.tf": {"values": [4.0, 5.0]}}, starts=4)
    assert base.fingerprint() == more.fingerprint()
    old = {t.task_id: t.seed for t in sweep_tasks(base)}
    new = {t.task_id: t.seed for t in sweep_tasks(more)}
    assert old.items() <= new.items()  # the tasks already run keep their ids and seeds
    assert spec_of(seed=1).fingerprint() != spec_of().fingerprint()
    other = parse_sweep({"sweep": {"problem": str(PAPER)}, "set": {"objective.name": "effort"}})
    assert other.fingerprint() != spec_of().fingerprint()
    r_few = spec_of({"time.tf": {"random": [2.0, 4.0], "samples": 3}})
    r_many = spec_of({"time.tf": {"random": [2.0, 4.0], "samples": 6}})
    assert r_many.axes[0].values[:3] == r_few.axes[0].values


def test_a_bad_point_fails_before_any_task_runs(tmp_path):
    from ffspace.errors import FFSpaceError
    from ffspace.sweep import run_sweep

    spec = parse_sweep({"sweep": {"problem": str(PAPER)},
                        "axes": {"time.tf": {"values": [4.0, -1.0]}}})
    with pytest.raises(FFSpaceError, match=r"point 1 \(time.tf = -1.0\)") as info:
        run_sweep(spec, tmp_path / "out", progress=False, plots=False, say=lambda _s: None)
    assert "tf" in str(info.value) and not (tmp_path / "out" / "rows.jsonl").exists()
