"""Benchmark: a user's own arm, with default settings (issue 10).

Each case is one ``ffspace solve FILE --out DIR --no-plots [--objective NAME]`` process (the
command line is the contract: the numbers come from ``DIR/solution.json``).  Cases:

* ``p3-*``: the hand-written planar three-link arm (``benchmarks/problems/planar_3link.toml``:
  500 kg base, 15 / 10 / 5 kg links, rest to rest in 5 s, |tau| <= 5 / 4 / 2 N m) under every
  objective;
* ``<arm>-joint-*`` / ``<arm>-ee-*``: UR5, UR10, Panda and xArm7 (example-robot-data) on a
  300 kg 6-DoF base, pose to pose (a joint target / an end-effector target), least effort
  (``effort``) and least disturbance (``dist``: ``attitude_final + 0.01*effort``, the files'
  own objective).  The servicer URDFs are written first by ``own_arm_servicers.py`` (into
  ``benchmarks/out/own_arm/``, not committed) when missing.

Prints one row per case, medians over ``--repeat`` runs: status, verified, objective value,
base attitude change at tf, meshes solved, IPOPT iterations (summed over meshes), build s and
solve s (from solution.json), process wall s and process CPU s (user + system of the child:
less sensitive than wall time to other load on a shared machine).  Each run is killed after
``--timeout`` seconds (reported as ``timeout``).

Run from the repository root::

    python benchmarks/bench_own_arm.py [--repeat 1] [--cases 'p3-*,ur5-*'] [--timeout 300]
        [--env NAME=VALUE ...] [--json rows.json]
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "benchmarks" / "problems"
DISTURBANCE = "attitude_final + 0.01*effort"

#: case name -> (problem file, objective or None for the file's own)
CASES: dict[str, tuple[Path, str | None]] = {}
for _obj, _label in (("shoulder", "shoulder"), ("base_com", "base_com"), ("attitude", "attitude"),
                     ("effort", "effort"), ("attitude_final + 1e-4*effort", "attfinal"),
                     ("base_com + 0.01*effort", "base_com_reg"),
                     # candidate regularisations of the singular objectives (issue 10, item 3)
                     ("shoulder + 0.1*effort", "shoulder_reg"), ("attitude + 0.001*effort", "attitude_reg"),
                     ("base_com + 0.1*effort", "base_com_reg10")):
    CASES[f"p3-{_label}"] = (PROBLEMS / "planar_3link.toml", _obj)
for _arm in ("ur5", "ur10", "panda", "xarm7"):
    for _kind in ("joint", "ee"):
        CASES[f"{_arm}-{_kind}-effort"] = (PROBLEMS / f"{_arm}_{_kind}.toml", "effort")
        CASES[f"{_arm}-{_kind}-dist"] = (PROBLEMS / f"{_arm}_{_kind}.toml", None)


def _run_group(cmd, timeout_s, **kw):
    """``subprocess.run`` in a new process group, the whole group killed on timeout.

    (``ffspace solve`` forks helper processes; killing only the parent would leave them.)
    """
    import signal

    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kw)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def select(patterns: str | None) -> list[str]:
    """Case names matching any of the comma-separated glob patterns (all when None)."""
    if not patterns:
        return list(CASES)
    pats = [p.strip() for p in patterns.split(",") if p.strip()]
    chosen = [name for name in CASES if any(fnmatch.fnmatchcase(name, p) for p in pats)]
    if not chosen:
        raise SystemExit(f"--cases {patterns!r} matches none of: {', '.join(CASES)}")
    return chosen


def run_case(name: str, timeout_s: float, env_extra: dict[str, str]) -> dict:
    """One ``ffspace solve`` process; the row read from its solution.json."""
    path, objective = CASES[name]
    with tempfile.TemporaryDirectory(prefix="bench_own_arm_") as tmp:
        out = Path(tmp) / "out"
        cmd = [sys.executable, "-m", "ffspace.cli", "solve", str(path), "--out", str(out), "--no-plots",
               "--quiet"]
        if objective is not None:
            cmd += ["--objective", objective]
        env = dict(os.environ, **env_extra)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        try:
            proc = _run_group(cmd, timeout_s, cwd=ROOT, env=env)
            rc = proc.returncode
        except subprocess.TimeoutExpired:
            rc = None
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        row = {"case": name, "objective_name": objective or "(file)", "rc": rc, "process_s": wall, "cpu_s": cpu}
        sol = out / "solution.json"
        if rc is None or not sol.exists():
            row["status"] = "timeout" if rc is None else f"exit {rc}: {proc.stderr.strip()[-200:]}"
            return row
        rec = json.loads(sol.read_text())
    history = rec.get("mesh", {}).get("history", [])
    row.update({
        "objective_name": rec.get("objective_name", row["objective_name"]),
        "status": rec.get("status"),
        "verified": rec.get("verified"),
        "objective": rec.get("objective"),
        "attitude_final_rad": (rec.get("attitude") or {}).get("final_rad"),
        "meshes": len(history),
        "ipopt_iterations": sum(max(int(m.get("nlp_iterations", 0) or 0), 0) for m in history),
        "last_mesh_error": history[-1].get("error") if history else None,
        "build_s": (rec.get("timing") or {}).get("build_s"),
        "solve_s": (rec.get("timing") or {}).get("solve_s"),
        "max_state_error": (rec.get("verification") or {}).get("max_state_error"),
        "checks": {k: rec.get("checks", {}).get(k) for k in ("pinocchio_max_q_error", "pinocchio_max_v_error")},
    })
    return row


def _median(rows: list[dict], key: str):
    vals = [r[key] for r in rows if isinstance(r.get(key), (int, float)) and not isinstance(r.get(key), bool)]
    return statistics.median(vals) if vals else None


def _fmt(value, spec: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


def summarise(name: str, rows: list[dict]) -> dict:
    """Medians of the numeric columns; status / verified of the majority (ties: the first run)."""
    statuses = [r.get("status") for r in rows]
    out = {"case": name, "objective_name": rows[0].get("objective_name"), "runs": len(rows),
           "status": max(set(statuses), key=statuses.count),
           "verified": all(bool(r.get("verified")) for r in rows)}
    for key in ("objective", "attitude_final_rad", "meshes", "ipopt_iterations", "build_s", "solve_s",
                "process_s", "cpu_s", "last_mesh_error", "max_state_error"):
        out[key] = _median(rows, key)
    return out


HEADER = (f"{'case':22s} {'objective':30s} {'status':>12s} {'ver':>5s} {'J':>12s} {'att deg':>8s} "
          f"{'meshes':>6s} {'iters':>6s} {'build s':>8s} {'solve s':>8s} {'proc s':>7s} {'cpu s':>7s} "
          f"{'mesh err':>9s} {'sim err':>9s}")


def format_row(s: dict) -> str:
    """One printed line of the table."""
    att = None if s["attitude_final_rad"] is None else math.degrees(abs(s["attitude_final_rad"]))
    return (f"{s['case']:22s} {str(s['objective_name'])[:30]:30s} {str(s['status'])[:12]:>12s} "
            f"{'yes' if s['verified'] else 'no':>5s} {_fmt(s['objective'], '.6g'):>12s} {_fmt(att, '.3f'):>8s} "
            f"{_fmt(s['meshes'], '.0f'):>6s} {_fmt(s['ipopt_iterations'], '.0f'):>6s} "
            f"{_fmt(s['build_s'], '.2f'):>8s} {_fmt(s['solve_s'], '.2f'):>8s} {_fmt(s['process_s'], '.1f'):>7s} "
            f"{_fmt(s['cpu_s'], '.1f'):>7s} {_fmt(s['last_mesh_error'], '.1e'):>9s} "
            f"{_fmt(s['max_state_error'], '.1e'):>9s}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=1, help="runs per case (medians)")
    parser.add_argument("--cases", default=None, help="comma-separated glob patterns, e.g. 'p3-*,ur5-joint-*'")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds before a run is killed")
    parser.add_argument("--env", action="append", default=[], metavar="NAME=VALUE",
                        help="extra environment of the solve processes (repeatable)")
    parser.add_argument("--json", type=Path, default=None, help="also write every run's row here")
    parser.add_argument("--list", action="store_true", help="list the cases and exit")
    args = parser.parse_args(argv)
    if args.list:
        for name, (path, obj) in CASES.items():
            print(f"{name:22s} {path.relative_to(ROOT)}  {obj or '(file objective)'}")
        return 0
    names = select(args.cases)
    if any(not n.startswith("p3-") for n in names):
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from own_arm_servicers import write_servicers

        write_servicers()
    env_extra = dict(item.split("=", 1) for item in args.env)
    print(HEADER, flush=True)
    all_rows = []
    for name in names:
        rows = [run_case(name, args.timeout, env_extra) for _ in range(args.repeat)]
        all_rows += rows
        print(format_row(summarise(name, rows)), flush=True)
        if args.json:
            args.json.write_text(json.dumps(all_rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
