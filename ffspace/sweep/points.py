"""Points of a sweep (one value per axis) and their tasks (one per start).

A point's identifier is a hash of its values, so a rerun of the same sweep
finds the rows it already has whatever the order of the points.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from typing import Any

from .spec import Scalar, SweepSpec
from .starts import start_seed

__all__ = ["Point", "Task", "point_id", "sweep_points", "sweep_tasks"]


@dataclass(frozen=True)
class Point:
    """One combination of axis values.

    Attributes
    ----------
    index
        Position in the sweep (0-based).
    point_id
        Stable identifier (12 hex digits) of the values.
    values
        Axis key -> value.
    """

    index: int
    point_id: str
    values: dict[str, Scalar]


@dataclass(frozen=True)
class Task:
    """One start of one point: what a worker solves.

    Attributes
    ----------
    point
        The point.
    start
        0 = straight-line guess, ``k >= 1`` a random joint path.
    seed
        Seed of that random path.
    """

    point: Point
    start: int
    seed: int

    @property
    def task_id(self) -> str:
        """``"<point_id>-s<start>"``: the row key for resumption."""
        return f"{self.point.point_id}-s{self.start}"


def point_id(values: dict[str, Any]) -> str:
    """The identifier of a point's values.

    Parameters
    ----------
    values
        Axis key -> value.

    Returns
    -------
    str
        12 hex digits of a SHA-256 of the sorted values.
    """
    blob = json.dumps(values, sort_keys=True, default=repr)
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


def sweep_points(spec: SweepSpec) -> list[Point]:
    """The points of a sweep, in order (the first axis varies slowest).

    Parameters
    ----------
    spec
        The sweep.

    Returns
    -------
    list of Point
        One point with no values when the sweep has no axes.
    """
    keys = spec.axis_keys
    columns = [a.values for a in spec.axes]
    combos = zip(*columns) if spec.combine == "zip" else itertools.product(*columns)
    points = []
    for i, combo in enumerate(combos):
        values = dict(zip(keys, combo))
        points.append(Point(index=i, point_id=point_id(values), values=values))
    return points


def sweep_tasks(spec: SweepSpec, points: list[Point] | None = None) -> list[Task]:
    """Every (point, start) task of a sweep, start-major within each point.

    Parameters
    ----------
    spec
        The sweep.
    points
        Its points (default :func:`sweep_points`).

    Returns
    -------
    list of Task
    """
    points = sweep_points(spec) if points is None else points
    return [Task(point=p, start=k, seed=start_seed(spec.seed, p.point_id, k))
            for p in points for k in range(spec.starts)]
