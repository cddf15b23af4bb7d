"""``ffspace map PROBLEM.toml --x KEY=LO:HI:N --y KEY=LO:HI:N --out DIR``: the disturbance map.

A preset of ``ffspace sweep``: for a grid of two keys of the problem file
(usually the final joint angles, e.g. ``--x final.joints.shoulder=-1.5:1.5:9
--y final.joints.elbow=-1.5:1.5:9``), the least base attitude change reached
in the problem's tf, as DIR/map.png (points without a verified solution
marked), with the same results table, resumption and Dask options as
``ffspace sweep``.  The generated sweep file is DIR/sweep.toml.
"""

from __future__ import annotations

import argparse

__all__ = ["add_parser", "run", "parse_grid", "parse_setting"]


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``ffspace map`` (a preset of ``ffspace sweep``) on the command line's subparsers."""
    from .sweep import add_cluster_arguments

    parser = subparsers.add_parser(
        "map",
        help="the optimal disturbance map: least attitude change over a grid of two problem keys",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("problem", help="problem file (TOML)")
    parser.add_argument("--x", required=True, metavar="KEY=LO:HI:N", help="first axis (a dotted key of the problem)")
    parser.add_argument("--y", required=True, metavar="KEY=LO:HI:N", help="second axis")
    parser.add_argument("--starts", type=int, default=1, metavar="K",
                        help="initial guesses per point: the straight line + K-1 random paths (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="settings",
                        help="override a key on every point, e.g. --set time.tf=4 (repeatable)")
    parser.add_argument("--objective", default="attitude_final + 1e-5*effort",
                        help="objective of every point (default: least terminal attitude, as ffspace reproduce)")
    parser.add_argument("--timeout", type=float, default=300.0, metavar="S", help="per-task time limit, s")
    add_cluster_arguments(parser)
    parser.set_defaults(func=run)


def parse_grid(text: str, option: str) -> tuple[str, dict]:
    """``KEY=LO:HI:N`` -> (key, ``{"grid": [lo, hi, n]}``).

    Raises
    ------
    ProblemFileError
        If the text is not of that form.
    """
    from ..errors import ProblemFileError

    key, sep, rng = text.partition("=")
    parts = rng.split(":")
    try:
        if not sep or not key or len(parts) != 3:
            raise ValueError
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ProblemFileError(None, option,
                               f"expected KEY=LO:HI:N (e.g. final.joints.elbow=-1.5:1.5:9), got {text!r}") from None
    return key, {"grid": [lo, hi, n]}


def parse_setting(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` -> (key, value): VALUE read as a TOML value, else taken as a string."""
    import tomllib

    from ..errors import ProblemFileError

    key, sep, value = text.partition("=")
    if not sep or not key:
        raise ProblemFileError(None, "--set", f"expected KEY=VALUE, got {text!r}")
    try:
        return key, tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        return key, value


def run(args: argparse.Namespace) -> int:
    """Run ``ffspace map``: the least attitude change over a grid of two keys; the exit status."""
    from pathlib import Path

    from ..sweep import load_sweep, run_sweep
    from ..sweep._toml import dumps
    from .sweep import report

    xkey, xaxis = parse_grid(args.x, "--x")
    ykey, yaxis = parse_grid(args.y, "--y")
    fixed = {"objective.name": args.objective}
    if "attitude_final" in args.objective:
        # as ffspace reproduce: the terminal-attitude optimum verifies only on a finer mesh
        fixed.update({"solver.tolerance": 1e-7, "solver.max_mesh_iterations": 20})
    fixed.update(dict(parse_setting(s) for s in args.settings))
    data = {"sweep": {"problem": str(Path(args.problem).resolve()), "starts": args.starts, "seed": args.seed,
                      "timeout_s": args.timeout},
            "set": fixed, "axes": {xkey: xaxis, ykey: yaxis}}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "sweep.toml"
    path.write_text("# written by ffspace map\n" + dumps(data), encoding="utf-8")
    spec = load_sweep(path)
    summary = run_sweep(spec, out, scheduler=args.scheduler, n_workers=args.workers,
                        progress=not args.no_progress, plots=not args.no_plots)
    return report(summary, spec)
