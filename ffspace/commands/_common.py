"""Helpers shared by several subcommands (argument types, JSON output)."""

from __future__ import annotations

import json
import math
import sys
from typing import Any

import numpy as np

__all__ = ["add_base_argument", "print_json", "to_jsonable"]


def add_base_argument(parser) -> None:
    """``--base planar|spatial`` for URDFs that do not carry their floating joint."""
    parser.add_argument(
        "--base",
        choices=("planar", "spatial"),
        default=None,
        help="floating base to add when the URDF has none (a servicer URDF carries its own)",
    )


def to_jsonable(value: Any) -> Any:
    """Numpy arrays and scalars to plain lists and floats; non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def print_json(obj: Any) -> None:
    """One JSON object on stdout."""
    json.dump(to_jsonable(obj), sys.stdout, indent=2)
    sys.stdout.write("\n")
