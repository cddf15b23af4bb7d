"""Robustness benchmark: the example arms under every objective the docs offer (issue 19, item 2).

The four arms of ``examples/`` (example-robot-data's UR5, Unitree Z1 with its gripper held
closed, xArm7 and Panda with its fingers fixed), mounted with ``ffspace mount`` exactly as the
example scripts mount them, each under the objective classes of
``benchmarks/robustness_servicers.py``, written onto the example's own problem file (its
boundary conditions, target, bounds and horizon; nothing else changed):

==================  ==============================================================================
label               what the example's problem file becomes
==================  ==============================================================================
``effort``          ``name = "effort"``
``base_com``        ``name = "base_com"`` (ffspace adds its 5 % effort term)
``attitude``        ``name = "attitude"`` (the same)
``attfinal_effort`` ``"attitude_final + 0.05*effort"``, ``normalise = true``
``constrained``     ``name = "effort"`` under ``[constraints] attitude_final_max`` = half the
                    base rotation of this arm's least-effort motion (solved first, in this run;
                    at least 0.1 deg)
``free_tf``         ``tf = [0.5 tf, 1.5 tf]``, ``"time + 0.1*effort"``, ``normalise = true``
==================  ==============================================================================

The examples set a ``[target]`` pose (UR5, Z1, Panda: joints free at tf) or final joints
(xArm7), so the pose class of the generated servicers is in every case here.  Each case is one
``ffspace solve FILE --out DIR --no-plots`` process with an empty compile cache (a first
solve), killed after ``--timeout`` seconds, and the paper's problem is solved in the same run
for the ratio, as in ``robustness_servicers.py`` (whose runner this file uses).

Run from the repository root::

    python benchmarks/robustness_examples.py [--cases 'ur5-*'] [--timeout 120] [--json rows.json]
        [--keep DIR] [--list]
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import shutil
import sys
import tempfile
import tomllib
from pathlib import Path
from typing import Any, NamedTuple

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from robustness_servicers import FFSPACE, ROOT, _fmt, _run, measure_paper, solve_row  # noqa: E402

from ffspace.sweep._toml import dumps  # noqa: E402

__all__ = ["ARMS", "OBJECTIVES", "Case", "cases", "main"]


class Arm(NamedTuple):
    """An example arm: its problem file and how the example script mounts it."""

    name: str
    urdf: str  # relative to example-robot-data's robots/
    mount: tuple[str, ...]


def _example_mount(module: str) -> tuple[str, ...]:
    mod = __import__(module)
    return tuple(mod.MOUNT)


ARMS = (
    Arm("ur5", "ur_description/urdf/ur5_robot.urdf", _example_mount("ur5_servicer")),
    Arm("z1", "z1_description/urdf/z1.urdf", _example_mount("z1_servicer")),
    Arm("xarm7", "xarm_description/urdf/xarm7.urdf", _example_mount("xarm7_servicer")),
    Arm("panda", "panda_description/urdf/panda.urdf", _example_mount("panda_servicer")),
)

#: Objective classes, in the order they are solved (``constrained`` reads ``effort``'s result).
OBJECTIVES = ("effort", "base_com", "attitude", "attfinal_effort", "constrained", "free_tf")

#: The least rotation a constrained case asks for at tf (rad).
ATTITUDE_FLOOR_RAD = math.radians(0.1)


class Case(NamedTuple):
    """One arm under one objective class."""

    name: str
    arm: Arm
    label: str


def cases() -> list[Case]:
    """Every arm under every objective class, effort first per arm."""
    return [Case(f"{arm.name}-{label}", arm, label) for arm in ARMS for label in OBJECTIVES]


def mount(arm: Arm, out: Path) -> Path:
    """``ffspace mount`` the arm as its example script does; the servicer URDF."""
    from _spatial_example import robots_dir

    out.mkdir(parents=True, exist_ok=True)
    source = robots_dir() / arm.urdf
    if arm.name == "z1":
        from z1_servicer import gripper_closed

        source = gripper_closed(source, out)
    servicer = out / f"{arm.name}_servicer.urdf"
    proc = _run([*FFSPACE, "mount", str(source), *arm.mount, "--spatial", "-o", str(servicer)], 300, cwd=ROOT)
    if proc.returncode:
        raise SystemExit(f"ffspace mount {source} failed: {proc.stderr.strip()}")
    return servicer


def problem(arm: Arm, label: str, urdf: Path, effort_row: dict[str, Any] | None) -> dict[str, Any] | None:
    """The example's problem file under one objective class (None: ``constrained`` without an effort result)."""
    raw = tomllib.loads((ROOT / "examples" / f"{arm.name}_servicer.toml").read_text(encoding="utf-8"))
    raw["model"]["urdf"] = str(urdf)
    raw.pop("solver", None)
    raw.pop("constraints", None)
    raw["objective"] = {"name": {"effort": "effort", "base_com": "base_com", "attitude": "attitude",
                                 "attfinal_effort": "attitude_final + 0.05*effort", "constrained": "effort",
                                 "free_tf": "time + 0.1*effort"}[label]}
    if label in ("attfinal_effort", "free_tf"):
        raw["objective"]["normalise"] = True
    if label == "free_tf":
        tf = float(raw["time"]["tf"])
        raw["time"]["tf"] = [0.5 * tf, 1.5 * tf]
    if label == "constrained":
        final = (effort_row or {}).get("attitude_final_rad")
        if (effort_row or {}).get("status") != "optimal" or final is None:
            return None
        raw["constraints"] = {"attitude_final_max": max(0.5 * abs(float(final)), ATTITUDE_FLOOR_RAD)}
    return raw


HEADER = (f"{'case':24s} {'objective':15s} {'status':>14s} {'J':>11s} {'meshes':>6s} {'LG':>5s} "
          f"{'b+s s':>7s} {'proc s':>7s} {'x paper':>8s}")


def format_row(row: dict[str, Any]) -> str:
    """One printed line of the table."""
    return (f"{row['case']:24s} {row['label']:15s} {str(row['status'])[:14]:>14s} "
            f"{_fmt(row.get('objective'), '.5g'):>11s} {_fmt(row.get('meshes'), 'd'):>6s} "
            f"{_fmt(row.get('lg_points'), 'd'):>5s} {_fmt(row.get('build_solve_s'), '.2f'):>7s} "
            f"{_fmt(row.get('process_s'), '.1f'):>7s} {_fmt(row.get('ratio'), '.1f'):>8s}")


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring); exit 0 when every case is optimal, else 1."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", default=None, help="comma-separated glob patterns, e.g. 'ur5-*,*-attitude'")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds before a solve is stopped")
    parser.add_argument("--json", type=Path, default=None, help="write every row here")
    parser.add_argument("--keep", type=Path, default=None, help="folder for servicers/, problems/ and results/")
    parser.add_argument("--list", action="store_true", help="print the cases and exit")
    args = parser.parse_args(argv)
    chosen = cases()
    if args.cases:
        pats = [p.strip() for p in args.cases.split(",") if p.strip()]
        chosen = [c for c in chosen if any(fnmatch.fnmatchcase(c.name, p) for p in pats)]
        if not chosen:
            raise SystemExit(f"--cases {args.cases!r} matches no case (--list shows them)")
    if args.list:
        for case in chosen:
            print(case.name)
        return 0
    work = args.keep or Path(tempfile.mkdtemp(prefix="robustness_examples_", dir=ROOT / "benchmarks" / "out"
                                              if (ROOT / "benchmarks" / "out").is_dir() else None))
    for sub in ("servicers", "problems", "results", "cache"):
        (work / sub).mkdir(parents=True, exist_ok=True)
    paper = measure_paper(work / "results", args.timeout, work / "cache")
    print(f"paper problem: first solve build + solve {paper['build_solve_s']:.2f} s (the ratios' reference)",
          flush=True)
    print(HEADER, flush=True)
    rows: list[dict[str, Any]] = []
    urdfs: dict[str, Path] = {}
    effort: dict[str, dict[str, Any]] = {}
    for case in chosen:
        if case.arm.name not in urdfs:
            urdfs[case.arm.name] = mount(case.arm, work / "servicers")
        raw = problem(case.arm, case.label, urdfs[case.arm.name], effort.get(case.arm.name))
        if raw is None:
            row: dict[str, Any] = {"status": "skipped", "reason": "needs this arm's optimal effort case first",
                                   "process_s": 0.0}
        else:
            path = work / "problems" / f"{case.name}.toml"
            path.write_text(f"# {case.name}: written by benchmarks/robustness_examples.py\n" + dumps(raw),
                            encoding="utf-8")
            cache = work / "cache" / case.name
            shutil.rmtree(cache, ignore_errors=True)
            row = solve_row(path, work / "results" / case.name, args.timeout, {"FFSPACE_CACHE_DIR": str(cache)})
        row.update(case=case.name, label=case.label)
        if row.get("build_solve_s") is not None and paper["build_solve_s"]:
            row["ratio"] = row["build_solve_s"] / paper["build_solve_s"]
        if case.label == "effort":
            effort[case.arm.name] = row
        rows.append(row)
        print(format_row(row), flush=True)
    ok = [r for r in rows if r["status"] == "optimal" and r.get("verified")]
    print(f"success (optimal and verified): {len(ok)}/{len(rows)}")
    over = [r["case"] for r in rows if r.get("process_s", 0.0) > 60.0]
    print(f"over 60 s (process): {', '.join(over) if over else 'none'}")
    for r in rows:
        if r not in ok:
            print(f"  {r['case']}: {r['status']}: {r.get('reason')}")
    if args.json:
        args.json.write_text(json.dumps({"paper": paper, "rows": rows}, indent=1, default=str), encoding="utf-8")
    return 0 if len(ok) == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
