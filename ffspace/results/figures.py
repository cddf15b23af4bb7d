"""The figures of a solve, chosen by its base kind, as jobs that any executor can run.

A job is a module-level plotting function of :mod:`ffspace.viz.plots` and
plain data, so it can run in this process or in a helper process; the
command layer decides which (``ffspace solve`` forks two helpers).
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Future
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:  # pragma: no cover
    from ..space import SpaceSolution
    from ..space.baseline import BaselineResult
    from ..space.motion import Motion

__all__ = ["Executor", "figure_jobs", "run_jobs", "wait_for"]

#: ``key -> (function, *arguments)``; ``function(*arguments)`` writes one figure and returns its path.
Jobs = dict[str, tuple[Any, ...]]


class Executor(Protocol):
    """Anything that runs a function elsewhere and returns a future (``concurrent.futures``-like)."""

    def submit(self, fn: Any, /, *args: Any) -> Future[Any]:
        """Schedule ``fn(*args)`` and return its future."""
        ...


def figure_jobs(out_dir: str | Path, result: SpaceSolution, baseline: BaselineResult | None = None,
                others: Sequence[Motion] = ()) -> Jobs:
    """The figures of one solve.

    Parameters
    ----------
    out_dir
        Existing directory the figures go into.
    result
        The solved problem: a planar base gets the paper's Figures 2-7 (6-7
        with the baseline) and the attitude overlay (with ``others``); a
        spatial base its joint torques, end-effector path, base rotation angle
        and reaction wrench about the base CM.
    baseline
        The planar baseline, or ``None``.
    others
        Motions under other objectives, for the planar overlay.

    Returns
    -------
    dict
        Figure key -> job.
    """
    from ..viz.plots import FigureMarks, paper_figure_jobs, spatial_figure_jobs

    tau_max = [float(x) for x in result.bound.torque_max]
    joints = list(result.bound.joint_names)
    constraints, target = result.bound.constraints, result.bound.ee_target
    marks = FigureMarks(attitude_max_rad=constraints.attitude_max,
                        attitude_final_max_rad=constraints.attitude_final_max,
                        ee_target_xy=None if target is None else (float(target.position[0]), float(target.position[1])))
    if result.servicer.base_kind == "spatial":
        return spatial_figure_jobs(out_dir, result.motion, joint_names=joints, tau_max=tau_max,  # type: ignore[arg-type]
                                   marks=marks)
    return paper_figure_jobs(out_dir, result.motion, None if baseline is None else baseline.motion,
                             others=others, joint_names=joints, tau_max=tau_max, marks=marks)


def run_jobs(jobs: Jobs, executor: Executor | None = None) -> dict[str, Path]:
    """Run figure jobs here, or on an executor, and wait for all of them.

    Parameters
    ----------
    jobs
        From :func:`figure_jobs` (or :func:`ffspace.viz.plots.paper_figure_jobs`).
    executor
        Where to run them; default one after the other, here.

    Returns
    -------
    dict
        Figure key -> written path.

    Raises
    ------
    Exception
        Whatever a figure's rendering raised (after every job has finished).
    """
    if executor is None:
        return {key: fn(*args) for key, (fn, *args) in jobs.items()}
    return wait_for({key: executor.submit(fn, *args) for key, (fn, *args) in jobs.items()})


def wait_for(futures: dict[str, Future[Any]]) -> dict[str, Any]:
    """Wait for every future; their results by key, or the first exception raised.

    Every job finishes before anything is raised, so none is left writing
    into a directory the caller is about to discard.
    """
    from .._background import collect

    return collect(futures)
