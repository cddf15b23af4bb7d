"""The ``ffspace`` command line: thin by design.

Each subcommand lives in its own module under :mod:`ffspace.commands`, which
adds its parser and calls the library; no logic lives here that the Python
API lacks.  An :class:`~ffspace.errors.FFSpaceError` is printed as one line on
stderr with exit status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .errors import FFSpaceError

__all__ = ["main", "build_parser"]

# Modules under ffspace.commands, in the order of ``ffspace --help``; each
# defines ``add_parser(subparsers)`` (which names the subcommand) and ``run(args) -> int``.
_COMMAND_MODULES: tuple[str, ...] = ("check", "eval_state", "solve", "reproduce", "play", "mount",
                                      "sweep", "map")


def _load_command_modules() -> list:
    return [importlib.import_module(f"ffspace.commands.{name}") for name in _COMMAND_MODULES]


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every available subcommand.

    Returns
    -------
    argparse.ArgumentParser
        One subparser per module of :mod:`ffspace.commands`.
    """
    parser = argparse.ArgumentParser(
        prog="ffspace",
        description="Optimal motion planning for free-floating space manipulators.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"ffspace {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for module in _load_command_modules():
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv
        The arguments after the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        The process exit status: the subcommand's, 2 on bad input (an
        :class:`ffspace.errors.FFSpaceError`, printed as one line), 130 on
        Ctrl-C.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except FFSpaceError as exc:
        print(f"ffspace {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # Output piped into `head` and the like: not an error of ours.
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
