"""The scene of a bound problem, the refusal of an overlapping start or end, the check of a solution."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import ProblemFileError
from .exact import DENSITY, MIN_SAMPLES, ClearanceReport, check_configurations, configuration_distances
from .geometry import BASE_JOINT, CollisionScene, build_scene

if TYPE_CHECKING:  # pragma: no cover
    from ...model import ServicerModel
    from ...ocp import Solution
    from ..formulations import Formulation, SpaceOCP
    from ..problem import BoundProblem
    from .spec import CollisionSpec

__all__ = ["check_endpoints", "check_solution", "scene_for", "scene_record", "solution_configurations"]


@functools.lru_cache(maxsize=8)
def scene_for(servicer: ServicerModel, spec: CollisionSpec) -> CollisionScene:
    """:func:`.geometry.build_scene`, once per servicer and spec (the meshes are read once)."""
    return build_scene(servicer, spec)


def _pinocchio_q(formulation: Formulation, q_formulation: np.ndarray) -> np.ndarray:
    """Pinocchio configurations of a formulation's configuration rows (planar: minimal coordinates)."""
    q = np.atleast_2d(np.asarray(q_formulation, dtype=float))
    coords = getattr(formulation, "coords", None)
    if coords is None:  # spatial: Pinocchio's own, the quaternion normalised
        out = q.copy()
        out[:, 3:7] /= np.linalg.norm(out[:, 3:7], axis=1, keepdims=True)
        return out
    return np.array([coords.to_pinocchio(row)[0] for row in q])


def solution_configurations(space_ocp: SpaceOCP, formulation: Formulation, solution: Solution,
                            t_s: np.ndarray) -> np.ndarray:
    """Pinocchio configurations of a solution at given times (the base's world pose included).

    Parameters
    ----------
    space_ocp
        The problem solved.
    formulation
        Its formulation.
    solution
        The solution.
    t_s
        Times, s, ``(N,)``.

    Returns
    -------
    numpy.ndarray
        ``(N, nq)``.
    """
    t_s = np.asarray(t_s, dtype=float).reshape(-1)
    nx = int(space_ocp.data.get("torque_state", space_ocp.ocp.nx))
    xs = np.atleast_2d(np.asarray(solution.x(t_s), dtype=float))[:, :nx]
    if "to_full" in space_ocp.data:
        q, _ = space_ocp.data["to_full"](t_s, xs)
    else:
        q = xs[:, :formulation.servicer.model.nq]
    return _pinocchio_q(formulation, q)


def check_solution(scene: CollisionScene, space_ocp: SpaceOCP, formulation: Formulation,
                   solution: Solution) -> ClearanceReport:
    """The exact clearance of a solution, re-sampled at :data:`.exact.DENSITY` x its collocation points.

    Parameters
    ----------
    scene
        The scene.
    space_ocp, formulation, solution
        The solved problem.

    Returns
    -------
    ClearanceReport
    """
    n_points = int(sum(solution.mesh.degrees))
    n = max(MIN_SAMPLES, DENSITY * n_points + 1)
    t_s = np.linspace(solution.t0, solution.tf, n)
    return check_configurations(scene, t_s, solution_configurations(space_ocp, formulation, solution, t_s))


def _end_configurations(bound: BoundProblem, formulation: Formulation) -> list[tuple[str, np.ndarray, bool]]:
    """``(side, q_pin, base pose known)`` at t0, and at tf when the final joints are all given."""
    out: list[tuple[str, np.ndarray, bool]] = []
    if bound.base_kind == "planar":
        assert bound.base_twist0 is not None
        q0 = np.concatenate([bound.base_pose0, bound.q_arm0])
        out.append(("initial", q0, True))
        qf_arm = np.asarray(bound.q_armf, dtype=float)
        if np.all(np.isfinite(qf_arm)):
            posef = np.asarray(bound.base_posef, dtype=float)
            known = bool(np.all(np.isfinite(posef)))
            out.append(("final", np.concatenate([posef if known else bound.base_pose0, qf_arm]), known))
    else:
        out.append(("initial", np.concatenate([bound.base_pose0, bound.q_arm0]), True))
        qf_arm = np.asarray(bound.q_armf, dtype=float)
        if np.all(np.isfinite(qf_arm)):
            out.append(("final", np.concatenate([bound.base_pose0, qf_arm]), False))
    return [(side, _pinocchio_q(formulation, q)[0], known) for side, q, known in out]


def check_endpoints(scene: CollisionScene, bound: BoundProblem, formulation: Formulation) -> None:
    """Refuse a problem whose robot already overlaps a shape at t0, or at tf where tf's pose is given.

    At tf the base pose is usually the result of the motion: then only the pairs that do not
    depend on it (self pairs, obstacles fixed to the base) are checked.

    Parameters
    ----------
    scene
        The scene.
    bound
        The bound problem (its initial and final joints).
    formulation
        Its formulation (for the configuration map).

    Raises
    ------
    ProblemFileError
        Naming the pair, the time and the depth of the overlap (key ``obstacles[k]`` for an
        obstacle, else ``initial.joints`` / ``final.joints``).
    """
    path = bound.problem.path
    names = [o.name for o in scene.geometry.geometryObjects]
    obstacle_keys = {index: f"obstacles[{k}]" for k, index in enumerate(sorted(scene.obstacles))}
    for side, q, base_known in _end_configurations(bound, formulation):
        distances = configuration_distances(scene, q)
        for k in np.argsort(distances):
            if distances[k] >= 0.0:
                break
            a, b = scene.pairs[int(k)]
            obstacle = scene.obstacles.get(b)
            if obstacle is not None and obstacle.joint != BASE_JOINT and not base_known:
                continue
            key = obstacle_keys[b] if obstacle is not None else f"{side}.joints"
            when = "t0" if side == "initial" else "tf"
            raise ProblemFileError(path, key, f"{names[a]} and {names[b]} overlap at {when} by "
                                              f"{-float(distances[k]):.4g} m (depth): no collision-free motion "
                                              "starts or ends there; move the obstacle or the joints")


def scene_record(scene: CollisionScene, report: ClearanceReport | None, extra: dict[str, Any]) -> dict[str, Any]:
    """The ``collision`` entry of ``solution.json``: the exact check and how the constraints were built."""
    out: dict[str, Any] = {"checked_with": "coal (pinocchio.computeDistances) on the URDF collision shapes",
                           "smooth_model": "sphere chains covering each link shape; obstacles as primitives",
                           "pairs": len(scene.pairs), "rows": len(scene.row_groups), "notes": list(scene.notes),
                           **extra}
    if report is not None:
        out.update(report.record())
    return out
