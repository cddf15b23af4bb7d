"""The dynamics backend in the optimiser: ``[model] backend``, ``ffspace solve --backend``, solution.json.

Both backends build the same NLP (the same functions of the same state), so the same
problem solved with either reaches the same optimum, to round-off.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from ffspace.cli import main
from ffspace.errors import ChoiceError
from ffspace.space import load_context, load_problem, solve
from ffspace.space.problem import BACKENDS
from ffspace.space.problem_file import parse_problem

from conftest import PAPER_URDF, REPO_DIR

PAPER = REPO_DIR / "problems" / "crain_ulrich.toml"


def _raw(**model):
    return {"model": {"urdf": str(PAPER_URDF), **model}, "time": {"tf": 4.0},
            "initial": {"joints": {"shoulder": 0.53, "elbow": 0.778}},
            "final": {"joints": {"shoulder": 0.615, "elbow": -0.326}},
            "bounds": {"torque": {"shoulder": 3.0, "elbow": 3.0}}}


def test_backend_key_is_read_and_defaults_to_own():
    assert parse_problem(_raw()).backend == "own"
    assert parse_problem(_raw(backend="pinocchio")).backend == "pinocchio"
    assert load_problem(PAPER).backend == "own"


def test_problem_file_and_cli_backends_are_the_dynamics_ones():
    import argparse

    from ffspace.commands import solve as solve_command
    from ffspace.dynamics import BACKENDS as DYNAMICS_BACKENDS

    assert BACKENDS == DYNAMICS_BACKENDS
    parser = argparse.ArgumentParser()
    subparsers = parser.add_subparsers()
    solve_command.add_parser(subparsers)
    assert parser.parse_args(["solve", "p.toml", "--out", "d"]).backend is None  # the file decides
    (choices,) = [a.choices for a in subparsers.choices["solve"]._actions if a.dest == "backend"]
    assert tuple(choices) == DYNAMICS_BACKENDS


@pytest.mark.parametrize("value", ["Pinocchio", "casadi", 1, True])
def test_bad_backend_names_file_key_and_choices(value):
    with pytest.raises(ChoiceError, match=r"x\.toml: unknown model\.backend .*; valid choices: 'own', 'pinocchio'"):
        parse_problem(_raw(backend=value), path=Path("x.toml"))


def test_paper_problem_with_the_pinocchio_backend_is_the_own_optimum(pinocchio_exporter):
    problem = load_problem(PAPER)
    results = {b: solve(replace(problem, backend=b)) for b in BACKENDS}
    for backend, result in results.items():
        assert result.context.dynamics.backend == backend
        assert result.status == "optimal" and result.solution.verified
        assert result.record()["backend"] == backend
    j_own, j_pin = (float(results[b].solution.objective) for b in BACKENDS)
    assert abs(j_pin - j_own) <= 1e-8 * abs(j_own)


def _quick_paper_file(tmp_path: Path, backend: str) -> Path:
    """The paper's file, least effort from an 8 x 8 mesh (two meshes at most), with a ``[model] backend``."""
    text = PAPER.read_text(encoding="utf-8")
    text = text.replace('urdf = "../robots/crain_ulrich_2dof.urdf"',
                        f'urdf = "{PAPER_URDF}"\nbackend = "{backend}"')
    text = text.replace('name = "shoulder"', 'name = "effort"')
    for key, value in (("intervals", 8), ("degree", 8), ("max_mesh_iterations", 2)):
        text = "\n".join(f"{key} = {value}" if line.startswith(f"{key} =") else line for line in text.splitlines())
    path = tmp_path / "problem.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_cli_backend_flag_overrides_the_file(tmp_path, capsys, pinocchio_exporter):
    problem = _quick_paper_file(tmp_path, "own")
    assert load_problem(problem).backend == "own"
    objectives = {}
    for flag, expected in ((["--backend", "pinocchio"], "pinocchio"), ([], "own")):
        out = tmp_path / f"res-{expected}"
        rc = main(["solve", str(problem), "--out", str(out), "--no-plots", *flag])
        text = capsys.readouterr().out
        assert rc == 0, text
        assert f"{expected} dynamics" in text.splitlines()[-1]  # the summary line
        rec = json.loads((out / "solution.json").read_text())
        assert rec["backend"] == expected and rec["status"] == "optimal"
        objectives[expected] = rec["objective"]
    assert abs(objectives["pinocchio"] - objectives["own"]) <= 1e-8 * objectives["own"]


def test_cli_refuses_an_unknown_backend(tmp_path, capsys):
    problem = _quick_paper_file(tmp_path, "own")
    with pytest.raises(SystemExit) as exit_info:
        main(["solve", str(problem), "--out", str(tmp_path / "res"), "--backend", "numeric"])
    assert exit_info.value.code == 2
    assert "invalid choice: 'numeric'" in capsys.readouterr().err
    assert not (tmp_path / "res").exists()


def test_cli_bad_backend_in_the_file_is_an_input_error(tmp_path, capsys):
    problem = _quick_paper_file(tmp_path, "fast")
    rc = main(["solve", str(problem), "--out", str(tmp_path / "res"), "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 2 and "unknown model.backend 'fast'; valid choices: 'own', 'pinocchio'" in err
    assert str(problem) in err


def test_spatial_servicer_solves_to_the_same_optimum_with_both_backends(tmp_path, pinocchio_exporter):
    """The 3-DoF arm on a 6-DoF base of the spatial-formulation tests, one coarse mesh."""
    sys.path.insert(0, str(Path(__file__).parent))
    from test_space_formulations_spatial import QF, Q0, mount_arm3

    urdf = mount_arm3(tmp_path)
    raw = {"model": {"urdf": str(urdf)}, "time": {"tf": 3.0}, "objective": {"name": "effort"},
           "initial": {"joints": dict(Q0)},
           "final": {"joints": dict(QF), "joint_rates": {j: 0.0 for j in QF}},
           "bounds": {"torque": {j: 4.0 for j in QF}},
           "solver": {"intervals": 3, "degree": 6, "max_mesh_iterations": 1}}
    objectives = {}
    for backend in BACKENDS:
        problem = parse_problem({**raw, "model": {**raw["model"], "backend": backend}})
        context = load_context(problem)
        assert context.dynamics.backend == backend
        result = solve(problem, context)
        assert result.status == "optimal", result.diagnosis()
        assert result.record()["backend"] == backend
        objectives[backend] = float(result.solution.objective)
    assert abs(objectives["pinocchio"] - objectives["own"]) <= 1e-8 * objectives["own"]


def test_sweep_points_follow_the_files_backend_key(pinocchio_exporter):
    """The sweep adapter reads the point's problem file as the CLI does: ``model.backend`` included."""
    import re

    from ffspace.errors import FFSpaceError
    from ffspace.sweep import parse_sweep
    from ffspace.sweep._solve import check_problem_texts, solve_point
    from ffspace.sweep.tasks import bundle_files, point_problem_text

    quick = {"objective.name": "effort", "solver.intervals": 8, "solver.degree": 8, "solver.max_mesh_iterations": 2}
    spec = parse_sweep({"sweep": {"problem": str(PAPER)}, "set": {**quick, "model.backend": "pinocchio"}})
    files = bundle_files(spec)
    text = point_problem_text(spec, {})
    assert re.search(r'backend = "pinocchio"', text)
    row = solve_point(text, files, solution_files=True)
    assert row["status"] == "optimal"
    assert json.loads(row["files"]["solution.json"])["backend"] == "pinocchio"
    bad = parse_sweep({"sweep": {"problem": str(PAPER)}, "set": {"model.backend": "numeric"}})
    with pytest.raises(FFSpaceError, match=r"point 0: .*unknown model\.backend 'numeric'"):
        check_problem_texts([point_problem_text(bad, {})], files)
