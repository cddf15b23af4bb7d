"""``ffspace play DIR|trajectory.csv``: watch a motion in the browser.

DIR is a results folder holding ``trajectory.csv`` and ``solution.json``;
the URDF is the one ``solution.json`` names under ``"urdf"`` (a relative path
is taken from DIR, then from the current folder), unless ``--urdf`` is given.
Without ``--html`` a local meshcat server plays the motion until Ctrl-C; with
``--html FILE`` the scene is written as one self-contained HTML file that
plays offline, and nothing is served.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import TrajectoryError
from ._common import add_base_argument

__all__ = ["add_parser", "run", "resolve_inputs"]


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "play",
        help="play a trajectory in meshcat (live, or as an offline HTML file)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("source", help="results folder (trajectory.csv + solution.json) or a trajectory.csv")
    parser.add_argument("--urdf", default=None, help="servicer URDF (default: solution.json's \"urdf\")")
    add_base_argument(parser)
    parser.add_argument("--html", default=None, metavar="FILE",
                        help="write a self-contained HTML file instead of serving")
    parser.add_argument("--fps", type=float, default=30.0, help="animation frames per second (default 30)")
    parser.add_argument("--no-browser", action="store_true",
                        help="live mode: do not open a web browser, only print the URL")
    parser.add_argument("--mesh-dir", action="append", default=[], metavar="DIR",
                        help="a further folder meshes may come from (repeatable); by default only "
                             "the URDF's folder tree and ROS packages (package://) are read")
    parser.add_argument("--host", default="127.0.0.1", metavar="ADDR",
                        help="live mode: address the viewer listens on (default 127.0.0.1, "
                             "loopback only; another address is reachable from the network "
                             "and warned about)")
    parser.set_defaults(func=run)


def _read_solution(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryError(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise TrajectoryError(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise TrajectoryError(f"{path}: expected a JSON object")
    return data


def resolve_inputs(
    source: str | Path, urdf: str | Path | None = None, base: str | None = None
) -> tuple[Path, Path, str | None]:
    """Find the trajectory file, the URDF and the base kind for ``ffspace play``.

    Parameters
    ----------
    source
        A results folder or a ``trajectory.csv`` file.
    urdf
        The URDF given on the command line, if any (it wins over solution.json).
    base
        ``--base`` from the command line, if any.

    Returns
    -------
    tuple
        ``(trajectory_path, urdf_path, base)``.

    Raises
    ------
    TrajectoryError
        If the folder has no ``trajectory.csv``, or no URDF is known: neither
        ``--urdf`` nor a ``"urdf"`` key in ``solution.json``, or a named URDF
        that does not exist.
    """
    source = Path(source)
    if source.is_dir():
        folder, trajectory_path = source, source / "trajectory.csv"
        if not trajectory_path.is_file():
            raise TrajectoryError(f"{source}: results folder has no trajectory.csv")
    elif source.is_file():
        folder, trajectory_path = source.parent, source
    else:
        raise TrajectoryError(f"{source}: no such results folder or trajectory file")
    if urdf is not None:
        urdf_path = Path(urdf)
        if not urdf_path.is_file():
            raise TrajectoryError(f"{urdf_path}: --urdf file does not exist")
        return trajectory_path, urdf_path, base
    solution_path = folder / "solution.json"
    if not solution_path.is_file():
        raise TrajectoryError(
            f"{trajectory_path}: no solution.json next to it to name the URDF; pass --urdf URDF"
        )
    solution = _read_solution(solution_path)
    named = solution.get("urdf")
    if not isinstance(named, str) or not named:
        raise TrajectoryError(f"{solution_path}: no \"urdf\" key naming the URDF; pass --urdf URDF")
    candidates = [Path(named)] if Path(named).is_absolute() else [folder / named, Path(named)]
    for candidate in candidates:
        if candidate.is_file():
            if base is None and isinstance(solution.get("base"), str):
                base = solution["base"]
            return trajectory_path, candidate, base
    raise TrajectoryError(
        f"{solution_path}: \"urdf\" names {named!r}, which does not exist "
        f"(looked at {', '.join(str(c) for c in candidates)}); pass --urdf URDF"
    )


def run(args: argparse.Namespace) -> int:
    from ..model import load_servicer
    from ..trajectory import Trajectory
    from ..viz.playback import export_html, play_live

    trajectory_path, urdf_path, base = resolve_inputs(args.source, args.urdf, args.base)
    servicer = load_servicer(urdf_path, base=base)
    trajectory = Trajectory.read_csv(trajectory_path)
    trajectory.check_matches(servicer, parts=("q",))
    if args.html is not None:
        path = export_html(servicer, trajectory, args.html, fps=args.fps, mesh_dirs=args.mesh_dir)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB); open it in a browser to play")
        return 0
    play_live(servicer, trajectory, fps=args.fps, open_browser=not args.no_browser, out=sys.stdout,
              host=args.host, mesh_dirs=args.mesh_dir)
    return 0
