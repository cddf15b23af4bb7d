"""``ffspace reproduce --out DIR``: the paper's study, end to end.

The Appendix A cross-check of the paper's mass and Coriolis matrices, a
solve of the paper's problem (``problems/crain_ulrich.toml``) under each
objective, the transpose-Jacobian baseline, the paper's Figures 2-7, an
overlay of the base attitude under every objective, and a comparison table
(printed, and written as ``DIR/summary.json`` and ``DIR/summary.md``), and a
self-contained meshcat page ``playback.html`` for every objective and the baseline.
Exit status 0 when every solve is optimal (converged and verified), else 1.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``reproduce`` subcommand to the ``ffspace`` command line.

    Parameters
    ----------
    subparsers
        The subcommand group of the ``ffspace`` parser; the new parser calls :func:`run`.
    """
    from ..results.study import DEFAULT_OBJECTIVES

    parser = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper: Appendix A check, every objective, baseline, figures, table",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="results directory (replaced atomically)")
    parser.add_argument("--problem", default=None,
                        help="problem file (default: the paper's problems/crain_ulrich.toml)")
    parser.add_argument("--objectives", default=",".join(DEFAULT_OBJECTIVES),
                        help="comma-separated objectives; the first is drawn in Figures 2-7 "
                             f"(default: {','.join(DEFAULT_OBJECTIVES)})")
    parser.add_argument("--skip-appendix", action="store_true", help="skip the Appendix A check")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--no-html", action="store_true",
                        help="skip the offline meshcat pages (playback.html per objective and baseline)")
    parser.add_argument("--quiet", action="store_true", help="print only the table")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ffspace reproduce`` on parsed arguments.

    Parameters
    ----------
    args
        The command line, parsed by the parser of :func:`add_parser`.

    Returns
    -------
    int
        Exit status 0 when every solve is optimal (converged and verified), else 1.

    Raises
    ------
    FFSpaceError
        An unknown objective or a problem file that cannot be read.
    """
    from .._background import Background
    from ..results.study import format_table, reproduce

    objectives = [o.strip() for o in args.objectives.split(",") if o.strip()]
    progress = None if args.quiet else (lambda line: print(line, flush=True))
    # Figures are drawn by two forked helpers while this process goes on solving
    # (FFSPACE_HELPERS=0 keeps everything in this process, see Background).
    plots = not args.no_plots
    with Background(workers=2 if plots else 0, preload=("matplotlib.pyplot",) if plots else ()) as helpers:
        summary = reproduce(args.out, problem=args.problem, objectives=objectives,
                            appendix=not args.skip_appendix, progress=progress, plots=plots,
                            html=not args.no_html, executor=helpers if plots else None)
    if args.quiet:
        print(format_table(summary.rows))
    print(f"-> {args.out} (summary.json, summary.md)")
    if not summary.all_optimal:
        print("ffspace reproduce: not every solve is optimal (see the status column of summary.json)",
              file=sys.stderr)
        return 1
    return 0
