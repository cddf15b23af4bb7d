"""``ffspace schema problem``: the problem file's JSON Schema, or its key reference.

Prints the JSON Schema (draft 7) of a problem file on standard output; written
beside a problem file and named on its first line, TOML editors (Taplo, Even
Better TOML) complete and check its keys::

    ffspace schema problem > problem.schema.json

    #:schema ./problem.schema.json
    [model]
    ...

With ``--markdown`` it prints the key reference instead (every table and key,
its type, unit, default and meaning).  Both come from the schema that
``ffspace solve`` checks a problem file against.
"""

from __future__ import annotations

import argparse
import json
import sys

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``schema`` subcommand to the ``ffspace`` command line.

    Parameters
    ----------
    subparsers
        The subcommand group of the ``ffspace`` parser; the new parser calls :func:`run`.
    """
    parser = subparsers.add_parser(
        "schema",
        help="print the JSON Schema of a problem file (for TOML editors), or its key reference",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("kind", choices=("problem",), help="which file: problem (a problem file)")
    parser.add_argument("--markdown", action="store_true",
                        help="print the key reference as Markdown instead of the JSON Schema")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ffspace schema`` on parsed arguments.

    Parameters
    ----------
    args
        The command line, parsed by the parser of :func:`add_parser`.

    Returns
    -------
    int
        Exit status 0 once the schema or the reference is printed.
    """
    from ..space.problem_schema import problem_file_reference, problem_json_schema

    if args.markdown:
        sys.stdout.write(problem_file_reference())
    else:
        json.dump(problem_json_schema(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    return 0
