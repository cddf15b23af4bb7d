"""``ffspace export DIR --mcap FILE.mcap``: a solved motion for the robotics tool chain.

DIR is a results folder (``ffspace solve --out DIR``): ``trajectory.csv`` and
``solution.json``, whose ``"urdf"`` names the servicer (a relative path is taken
from DIR, then from the current folder), unless ``--urdf`` is given.  The MCAP
file holds, per trajectory sample, the transforms of every link (the base among
them) on ``/tf``, the arm's joint states on ``/joint_states``, the end-effector
pose on ``/ee_pose``, and once the whole end-effector path (``/ee_path``) and
the solve's end-effector target (``/target``, when there is one), in Foxglove's
schemas (JSON-encoded): open it in Foxglove and add a 3D panel.
"""

from __future__ import annotations

import argparse

from ._common import add_base_argument

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``export`` subcommand to the ``ffspace`` command line.

    Parameters
    ----------
    subparsers
        The subcommand group of the ``ffspace`` parser; the new parser calls :func:`run`.
    """
    parser = subparsers.add_parser(
        "export",
        help="export a solved motion (a results folder) as an MCAP file for Foxglove",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("source", metavar="DIR",
                        help="results folder (trajectory.csv + solution.json) or a trajectory.csv")
    parser.add_argument("--mcap", required=True, metavar="FILE.mcap", help="the MCAP file to write")
    parser.add_argument("--urdf", default=None, help="servicer URDF (default: solution.json's \"urdf\")")
    add_base_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ffspace export`` on parsed arguments.

    Parameters
    ----------
    args
        The command line, parsed by the parser of :func:`add_parser`.

    Returns
    -------
    int
        Exit status 0 once the file is written.

    Raises
    ------
    FFSpaceError
        A results folder, trajectory or URDF that cannot be read or do not match, or an
        output file that is an input or a file ffspace did not write.
    """
    from ..model import load_servicer
    from ..results import SOLUTION_FILE, read_solution, resolve_results
    from ..trajectory import Trajectory
    from ..viz.mcap import ee_target_of, export_mcap

    trajectory_path, urdf_path, base = resolve_results(args.source, args.urdf, args.base)
    solution_path = trajectory_path.parent / SOLUTION_FILE
    solution = read_solution(solution_path) if solution_path.is_file() else {}
    target = ee_target_of(solution, solution_path)
    servicer = load_servicer(urdf_path, base=base)
    trajectory = Trajectory.read_csv(trajectory_path)
    inputs = (trajectory_path, *([solution_path] if solution_path.is_file() else []))
    written = export_mcap(servicer, trajectory, args.mcap, ee_target=target, inputs=inputs)
    counts = ", ".join(f"{topic} {n}" for topic, n in written.messages.items())
    print(f"wrote {written.path} ({written.path.stat().st_size / 1e6:.2f} MB): {sum(written.messages.values())} "
          f"messages ({counts}), {len(written.links)} link frames")
    return 0
