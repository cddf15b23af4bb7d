"""Map and trade-off figures from rows: which points count as verified, unverified, failed."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np

from ffspace.sweep import parse_sweep, sweep_points
from ffspace.sweep.plots import plot_sweep, point_summary

PAPER = Path(__file__).resolve().parents[1] / "problems" / "crain_ulrich.toml"


def rows_for(spec, attitude_of, kind_of):
    rows = []
    for p in sweep_points(spec):
        kind = kind_of(p.values)
        for start in range(2):
            rows.append({"task_id": f"{p.point_id}-s{start}", "point_id": p.point_id, "start": start, **p.values,
                         "outcome": "error" if kind == "infeasible" else "solved",
                         "status": {"verified": "optimal", "unverified": "unverified", "infeasible": None}[kind],
                         "verified": kind == "verified", "objective": attitude_of(p.values) ** 2 + start,
                         "attitude_final_rad": attitude_of(p.values) * (1 + start)})
    return rows


def test_map_marks_points_and_takes_the_best_start(tmp_path):
    spec = parse_sweep({"sweep": {"problem": str(PAPER), "starts": 2},
                        "axes": {"final.joints.shoulder": {"grid": [-1.0, 1.0, 3]},
                                 "final.joints.elbow": {"grid": [-1.0, 1.0, 4]}}})
    def att(v):
        return 0.01 + 0.02 * abs(v["final.joints.shoulder"]) + 0.01 * abs(v["final.joints.elbow"])

    def kind(v):
        if v["final.joints.shoulder"] == 1.0 and v["final.joints.elbow"] == 1.0:
            return "infeasible"
        return "unverified" if v["final.joints.shoulder"] == -1.0 and v["final.joints.elbow"] == -1.0 else "verified"

    rows = rows_for(spec, att, kind)
    summary = {s["values"]: s for s in point_summary(rows, spec.axis_keys)}
    assert len(summary) == 12
    assert summary[(1.0, 1.0)]["kind"] == "infeasible" and math.isnan(summary[(1.0, 1.0)]["attitude_deg"])
    assert summary[(-1.0, -1.0)]["kind"] == "unverified"
    s = summary[(0.0, -1.0)]
    assert s["kind"] == "verified" and s["best"]["start"] == 0
    assert math.isclose(s["attitude_deg"], math.degrees(0.02))
    [path] = plot_sweep(rows, spec, tmp_path)
    assert path.name == "map.png"
    img = mpimg.imread(path)
    assert img.shape[0] > 200 and np.std(img[..., :3]) > 0.05  # a drawn figure, not a blank canvas


def test_one_axis_draws_the_tradeoff_curve(tmp_path):
    spec = parse_sweep({"sweep": {"problem": str(PAPER), "starts": 2},
                        "axes": {"time.tf": {"values": [2.0, 4.0, 8.0]}}})
    rows = rows_for(spec, lambda v: 0.1 / v["time.tf"], lambda v: "infeasible" if v["time.tf"] == 2.0 else "verified")
    [path] = plot_sweep(rows, spec, tmp_path)
    assert path.name == "tradeoff.png" and path.stat().st_size > 5000
    strings = parse_sweep({"sweep": {"problem": str(PAPER)}, "axes": {"objective.name": {"values": ["effort"]}}})
    assert plot_sweep(rows, strings, tmp_path) == []  # nothing numeric to plot against
