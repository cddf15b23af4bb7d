"""Benchmark: the offline playback page (``ffspace play DIR --html``), size and export time (issue 21, item 4).

Prints a table of medians over ``--repeat`` exports in one process (after one
first export, whose wall and CPU time are their own columns: it pays the
first imports, yourdfpy, trimesh and its loaders, as ``ffspace play --html`` does), wall time next to CPU time (of the process and of the meshcat
server an export starts, if it does; the machine is shared: CPU time is
what compares between runs), and the page's size with its parts (meshcat's
JavaScript, the meshes, the animation, the rest):

* the UR5 of ``examples/ur5_servicer.py`` (example-robot-data's meshes) on a
  spatial base, 4 s of motion with 2001 samples (as ``solution.json`` has),
  drawn at 30 fps; the lean page (the default budget) and ``--full-meshes``;
* the paper's servicer (``robots/crain_ulrich_2dof.urdf``, boxes and cylinders),
  4 s, 2001 samples.

``--before REF`` adds the same rows for the package as it was at git
revision ``REF`` (extracted with ``git archive`` into a temporary folder and
run from there), e.g. ``--before 7287ee3``, the last commit before the lean
pages.  Run from the repository root::

    python benchmarks/bench_playback_page.py [--repeat 5] [--before REF]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Runs in a child process with the package to measure first on sys.path: prints one JSON line.
_CHILD = r'''
import base64, inspect, json, re, resource, sys, time, tempfile, warnings
from pathlib import Path
import numpy as np, pinocchio as pin
from ffspace.model import load_servicer
from ffspace.trajectory import Trajectory
from ffspace.viz.playback import export_html

case, budget, repeat = sys.argv[1], sys.argv[2], int(sys.argv[3])
if case == "ur5":
    import importlib.metadata
    dist = importlib.metadata.distribution("example-robot-data")
    urdf = Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"))
    servicer = load_servicer(urdf, base="spatial")
    t = np.linspace(0.0, 4.0, 2001)
    s = 3 * (t / 4) ** 2 - 2 * (t / 4) ** 3
    q = np.tile(pin.neutral(servicer.model), (len(t), 1))
    q[:, 0], q[:, 1] = 0.02 * s, -0.01 * s
    q[:, 5], q[:, 6] = np.sin(0.05 * s), np.cos(0.05 * s)
    q[:, 7:13] = np.array([0.0, -1.2, 1.5, -1.8, -1.57, 0.0]) + np.outer(s, [1.2, 0.4, -0.5, 0.3, 0.0, 0.5])
else:
    servicer = load_servicer(sys.argv[4])
    t = np.linspace(0.0, 4.0, 2001)
    s = 3 * (t / 4) ** 2 - 2 * (t / 4) ** 3
    q = np.column_stack([0.02 * s, -0.01 * s, -0.3 * s, 1.2 * s - 0.6, 0.5 - 1.0 * s])
trajectory = Trajectory.from_arrays(servicer, t, q)
kwargs = {}
if "mesh_budget" not in inspect.signature(export_html).parameters:
    budget = "full"  # this version embeds the mesh files as they are
elif budget == "full":
    kwargs["mesh_budget"] = None
else:
    budget = inspect.signature(export_html).parameters["mesh_budget"].default
out = Path(tempfile.mkdtemp()) / "page.html"
def cpu():
    # this process and its finished children (the meshcat server an export may start and stop)
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime
walls, cpus = [], []
for k in range(repeat + 1):
    w0, c0 = time.perf_counter(), cpu()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        export_html(servicer, trajectory, out, **kwargs)
    walls.append(time.perf_counter() - w0)
    cpus.append(cpu() - c0)
html = out.read_text(encoding="utf-8")
start, end = html.find("<script>"), html.find("</script>")
parts = {"js": end - start, "meshes": 0, "animation": 0}
for m in re.finditer(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html):
    data = base64.b64decode(m.group(1))
    kind = "animation" if b"set_animation" in data[:40] else (
        "meshes" if b"/robot/" in data and (b"_meshfile" in data or b"normalized" in data) else None)
    if kind:
        parts[kind] += len(m.group(0))
print(json.dumps({"bytes": len(html.encode()), "parts": parts, "budget": budget,
                  "first_s": walls[0], "first_cpu_s": cpus[0], "wall_s": walls[1:], "cpu_s": cpus[1:]}))
'''


def _run(tree: Path, case: str, budget: str, repeat: int) -> dict:
    args = [sys.executable, "-c", _CHILD, case, budget, str(repeat), str(ROOT / "robots" / "crain_ulrich_2dof.urdf")]
    env = {**__import__("os").environ, "PYTHONPATH": str(tree)}
    # run in the tree: "python -c" puts the working folder first on sys.path
    done = subprocess.run(args, capture_output=True, text=True, env=env, check=False, cwd=tree)
    if done.returncode:
        sys.exit(f"{case} at {tree}: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _extract(ref: str, folder: Path) -> Path:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref, "ffspace"], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive.stdout, check=True)
    return folder


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="exports per row after the warm-up (default 5)")
    parser.add_argument("--before", metavar="REF", help="also measure the package at this git revision")
    args = parser.parse_args(argv)
    trees = [("now", ROOT)]
    with tempfile.TemporaryDirectory() as tmp:
        if args.before:
            trees.insert(0, (f"at {args.before}", _extract(args.before, Path(tmp))))
        print(f"{'version':<14} {'robot':<6} {'meshes':<12} {'page MB':>8} {'JS':>6} {'meshes':>7} {'anim':>6} "
              f"{'first s':>8} {'CPU':>5} {'wall s':>7} {'CPU s':>6}")
        for label, tree in trees:
            for case, budget in (("ur5", "default"), ("ur5", "full"), ("paper", "default")):
                if label != "now" and budget == "full":
                    continue
                r = _run(tree, case, budget, args.repeat)
                mb = {k: v / 1e6 for k, v in r["parts"].items()}
                shown = "files" if str(r["budget"]).startswith("full") else f"{r['budget']} tri"
                print(f"{label:<14} {case:<6} {shown:<12} {r['bytes'] / 1e6:>8.2f} {mb['js']:>6.2f} "
                      f"{mb['meshes']:>7.2f} {mb['animation']:>6.3f} {r['first_s']:>8.2f} {r['first_cpu_s']:>5.2f} "
                      f"{statistics.median(r['wall_s']):>7.2f} {statistics.median(r['cpu_s']):>6.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
