"""Helpers shared by several subcommands (argument types, JSON output)."""

from __future__ import annotations

import json
import math
import sys
import warnings
from typing import Any

__all__ = ["add_base_argument", "add_package_dir_argument", "add_xacro_arg_argument", "angle_rad", "print_json"]


def angle_rad(text: str) -> float:
    """An argparse type: a number of radians, or a multiple of pi such as ``pi/2`` or ``-0.25*pi``.

    Parameters
    ----------
    text
        The command-line token.

    Returns
    -------
    float
        The angle, rad.

    Raises
    ------
    argparse.ArgumentTypeError
        If it is neither (the same spellings as a problem file's angles).
    """
    import argparse

    from ..errors import ProblemFileError
    from ..space.problem_file import parse_angle

    try:
        value = parse_angle(float(text) if _is_float(text) else text, None, "angle")
    except ProblemFileError as exc:
        raise argparse.ArgumentTypeError(exc.problem) from None
    if abs(value) > 2 * math.pi:  # more than a turn: degrees written as radians, most likely
        warnings.warn(f"angle {text} is {value:g} rad ({math.degrees(value):.4g} deg): angles are radians "
                      f"(pi/2 or 1.5708 for 90 deg)", stacklevel=2)
    return value


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def add_package_dir_argument(parser) -> None:
    """``--package-dir NAME=PATH`` (repeatable): the package folders ``package://NAME/`` meshes come from."""
    import argparse

    from ..errors import ModelError
    from ..model.meshes import parse_package_dir

    def checked(text: str) -> str:
        try:
            return parse_package_dir(text)
        except ModelError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parser.add_argument("--package-dir", action="append", default=[], metavar="NAME=PATH", type=checked,
                        help="the folder of ROS package NAME, for package://NAME/ meshes (repeatable; PATH "
                             "alone: a package folder, or a folder of packages); package:// is never "
                             "looked up by a search up the folder tree")


def add_xacro_arg_argument(parser) -> None:
    """``--xacro-arg NAME:=VALUE`` (repeatable): the arguments of a xacro robot description."""
    import argparse

    from ..model.xacro import XacroError, parse_xacro_arg

    def checked(text: str) -> tuple[str, str]:
        try:
            return parse_xacro_arg(text)
        except XacroError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parser.add_argument("--xacro-arg", action="append", default=[], metavar="NAME:=VALUE", type=checked,
                        help="for a .xacro file: the value of its <xacro:arg> NAME (repeatable); $(find NAME) "
                             "is looked up where package:// is (--package-dir)")


def add_base_argument(parser) -> None:
    """``--base planar|spatial`` for URDFs that do not carry their floating joint."""
    parser.add_argument(
        "--base",
        choices=("planar", "spatial"),
        default=None,
        help="floating base to add when the URDF has none (a servicer URDF carries its own)",
    )


def print_json(obj: Any) -> None:
    """Write ``obj`` as one indented JSON object on stdout.

    Parameters
    ----------
    obj
        Anything :func:`ffspace._io.json_safe` turns into plain JSON
        (numpy arrays and scalars, paths; non-finite floats become ``null``).
    """
    # imported here: ffspace.space pulls in the optimiser, which `check`/`eval` do not need
    from .._io import json_safe

    json.dump(json_safe(obj), sys.stdout, indent=2)
    sys.stdout.write("\n")
