"""Benchmark: torque-rate penalty and limits against chattering (issue 10, item 3).

The hand-written planar three-link arm (``benchmarks/problems/planar_3link.toml``) under
``base_com`` with ``regularisation = 0`` chatters: the torques switch between their bounds and
no mesh verifies.  Each case solves it in this process (one shared model context) with a
different cure and prints one row, medians over ``--repeat`` runs: status, meshes solved, IPOPT
iterations (summed over meshes), the total variation of each joint torque on the 2001 samples
(N m), the largest finite-difference torque rate on them (N m / s), the ``base_com`` value of
the motion (N^2 m^2 s), solve s and total s (build + solve + verify, reference motion
included).

Run from the repository root::

    python benchmarks/bench_torque_rate.py [--repeat 1] [--cases 'pen*,auto'] [--json rows.json]
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import statistics
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "benchmarks" / "problems" / "planar_3link.toml"

#: case -> (objective, regularisation (None = auto), torque-rate limit N m / s or None)
CASES: dict[str, tuple[str, float | None, float | None]] = {
    "none": ("base_com", 0.0, None),
    "auto": ("base_com", None, None),  # the default cure: 5 % effort
    "pen1e-3": ("base_com + 1e-3*torque_rate", 0.0, None),
    "pen1e-2": ("base_com + 1e-2*torque_rate", 0.0, None),
    "lim2": ("base_com", 0.0, 2.0),
    "pen1e-2+lim2": ("base_com + 1e-2*torque_rate", 0.0, 2.0),
}


def run_case(name: str, context: Any) -> dict[str, Any]:
    """Solve one case and return its row."""
    from ffspace.space import load_problem, solve
    from ffspace.space.objectives import parse_objective

    objective, regularisation, limit = CASES[name]
    problem = replace(load_problem(PROBLEM, objective=objective), regularisation=regularisation,
                      torque_rate_bounds=None if limit is None else (limit,))
    result = solve(problem, context)
    motion = result.motion
    steps = np.abs(np.diff(motion.tau, axis=0))
    return {
        "case": name, "status": result.status, "meshes": len(result.solution.mesh_history),
        "ipopt_iterations": int(result.solution.iterations),
        "tv": steps.sum(axis=0).tolist(),
        "peak_rate": (steps / np.diff(motion.t)[:, None]).max(axis=0).tolist(),
        "base_com": motion.objective_value(parse_objective("base_com")),
        "solve_s": result.timing["solve_s"], "total_s": result.timing["total_s"],
    }


def _median_row(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out = dict(rows[0])
    for key in ("solve_s", "total_s"):
        out[key] = statistics.median(r[key] for r in rows)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the cases and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--cases", default="*", help="comma-separated fnmatch patterns of case names")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = parser.parse_args(argv)
    from ffspace.space import load_context, load_problem

    patterns = args.cases.split(",")
    names = [n for n in CASES if any(fnmatch.fnmatch(n, p) for p in patterns)]
    context = load_context(load_problem(PROBLEM))
    rows = []
    header = (f"{'case':<14} {'status':<11} {'meshes':>6} {'iters':>6} {'TV tau (N m)':>20} "
              f"{'peak rate (N m/s)':>24} {'base_com':>9} {'solve s':>8} {'total s':>8}")
    print(header)
    for name in names:
        row = _median_row([run_case(name, context) for _ in range(args.repeat)])
        rows.append(row)
        tv = "/".join(f"{v:.1f}" for v in row["tv"])
        rate = "/".join(f"{v:.3g}" for v in row["peak_rate"])
        print(f"{name:<14} {row['status']:<11} {row['meshes']:>6} {row['ipopt_iterations']:>6} {tv:>20} "
              f"{rate:>24} {row['base_com']:>9.4f} {row['solve_s']:>8.2f} {row['total_s']:>8.2f}", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
