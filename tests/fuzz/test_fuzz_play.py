"""Trajectory and solution.json mutations for ``ffspace play --html``: exit 0 or a one-line exit 2, no half-written page."""

from __future__ import annotations

import json
import warnings

import numpy as np
from hypothesis import given, strategies as st

from ffspace.cli import main
from ffspace.model import load_servicer
from ffspace.trajectory import Trajectory
import pytest as _pytest

from _fuzz import PAPER_URDF, budget, record

pytestmark = _pytest.mark.fuzz

_SERVICER = load_servicer(PAPER_URDF)
_t = np.linspace(0.0, 4.0, 9)
_q = np.column_stack([np.zeros(9), np.zeros(9), 0.1 * _t, np.sin(_t), np.cos(_t)])

_cells = st.one_of(st.sampled_from(["nan", "inf", "-inf", "", "x", "1e308", "-1e308", "1e7", "0", "-0",
                                    "1e-300", "1,2", '"3"']),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr))


def _good_csv(tmp) -> list[list[str]]:
    path = tmp / "good.csv"
    Trajectory(t=_t, q=_q, q_names=("base_x", "base_y", "base_theta", "shoulder", "elbow")).write_csv(path)
    return [line.split(",") for line in path.read_text().splitlines()]


@budget(25)
@given(st.data())
def test_mutated_results_play_or_are_refused_cleanly(tmp_path_factory, capsys, data):
    tmp = tmp_path_factory.mktemp("play")
    rows = _good_csv(tmp)
    for _ in range(data.draw(st.integers(0, 2))):
        kind = data.draw(st.sampled_from(["cell", "cell", "drop_row", "drop_col", "header", "dup_t"]))
        if kind == "cell" and len(rows) > 1:
            r = data.draw(st.integers(1, len(rows) - 1))
            c = data.draw(st.integers(0, len(rows[r]) - 1))
            rows[r][c] = data.draw(_cells)
        elif kind == "drop_row" and len(rows) > 1:
            rows.pop(data.draw(st.integers(0, len(rows) - 1)))
        elif kind == "drop_col" and rows and len(rows[0]) > 1:
            c = data.draw(st.integers(0, len(rows[0]) - 1))
            rows = [r[:c] + r[c + 1:] for r in rows]
        elif kind == "header" and rows:
            rows[0][data.draw(st.integers(0, len(rows[0]) - 1))] = data.draw(
                st.sampled_from(["t", "q:shoulder", "q:", "", "q:nope", "v:elbow"]))
        elif kind == "dup_t" and len(rows) > 2:
            rows[2][0] = rows[1][0]
    folder = tmp / "results"
    folder.mkdir()
    (folder / "trajectory.csv").write_text("\n".join(",".join(r) for r in rows) + "\n")
    solution = {"urdf": str(PAPER_URDF), "base": "planar", "objective": 1.0}
    if data.draw(st.booleans()):
        key = data.draw(st.sampled_from(["urdf", "base"]))
        solution[key] = data.draw(st.one_of(st.none(), st.integers(), st.text(max_size=8),
                                            st.sampled_from(["spatial", "/etc/passwd", "../x.urdf"])))
    text = json.dumps(solution)
    if data.draw(st.integers(0, 9)) == 0:
        text = text[: len(text) // 2]
    (folder / "solution.json").write_text(text)
    out = tmp / "page.html"
    fps = data.draw(st.sampled_from(["30", "1e7", "0.001", "5"]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        status = main(["play", str(folder), "--html", str(out), "--fps", fps])
    err = capsys.readouterr().err
    assert status in (0, 2), err
    if status == 0:
        assert out.is_file() and out.read_text().rstrip().endswith("</html>")
        record("play mutations", "played")
    else:
        assert not out.exists() and err.count("\n") == 1 and err.startswith("ffspace play: error:"), err
        record("play mutations", "clean error")
    assert not [p for p in tmp.iterdir() if p.name.startswith(".page.html.")]
