"""The standing robustness benchmark, one command (issue 19, item 2): every part, one table each.

Runs, one after the other, each in its own process (so one part's compile cache and memory do
not leak into the next), and prints their tables and summaries:

1. ``robustness_classic.py``: classic hard problems through ``ffspace.ocp`` with default
   settings, each against its published optimum (Goddard, catalyst mixing, the
   hypersensitive problem, a minimum-time problem with four switches, Bryson-Denham and its
   touch-point variant);
2. ``robustness_servicers.py``: 70 generated servicers (planar 2-5 links, spatial 6-7
   joints, seed 0) under seven objective classes, ``ffspace solve`` with defaults;
3. ``robustness_examples.py``: the example arms (UR5, Z1, xArm7, Panda) under six objective
   classes on their own problem files.

Each part measures the paper's problem in the same run for its ratios.  docs/robustness.md
holds the tables of a full run and what they mean.

Run from the repository root::

    python benchmarks/robustness.py [--parts classic,servicers,examples] [--timeout 120]
        [--json-dir DIR]

Exit status 0 when every case of every part is optimal, else 1.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: The parts, in the order they run: name -> script.
PARTS = {"classic": "robustness_classic.py", "servicers": "robustness_servicers.py",
         "examples": "robustness_examples.py"}


def main(argv: list[str] | None = None) -> int:
    """Run the chosen parts; exit 0 when all of them pass."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--parts", default=",".join(PARTS), help=f"comma-separated, of {', '.join(PARTS)}")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds per solve before it is stopped")
    parser.add_argument("--json-dir", type=Path, default=None, help="write each part's rows as PART.json here")
    args = parser.parse_args(argv)
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        parser.error(f"unknown part(s) {', '.join(unknown)}; choose from {', '.join(PARTS)}")
    if args.json_dir is not None:
        args.json_dir.mkdir(parents=True, exist_ok=True)
    failed = []
    for part in parts:
        cmd = [sys.executable, str(HERE / PARTS[part])]
        cmd += ["--time-limit" if part == "classic" else "--timeout", f"{args.timeout:g}"]
        if part == "classic":
            cmd += ["--modes", "default"]
        if args.json_dir is not None:
            cmd += ["--json", str(args.json_dir / f"{part}.json")]
        print(f"== {part}: {' '.join(cmd[1:])}", flush=True)
        start = time.perf_counter()
        rc = subprocess.call(cmd, cwd=HERE.parent)
        print(f"== {part}: exit {rc} after {time.perf_counter() - start:.0f} s", flush=True)
        if rc:
            failed.append(part)
    print("all parts passed" if not failed else f"parts with failures: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
