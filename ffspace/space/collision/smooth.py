"""Clearance as smooth path constraints: sphere chains against spheres and primitives, in CasADi.

Every robot shape is covered by a chain of spheres fixed to its link
(:class:`.geometry.SphereChain`); an obstacle keeps its primitive, and so does a robot box (the bus,
a panel) against another link.  The distance of a sphere to

* a sphere is ``|c - p| - r``;
* a capsule (a segment with radius) is the distance to the clamped nearest point of the segment;
* a cylinder is the signed distance to the solid cylinder (radial and axial excess);
* a box is the signed distance to the box (the outside excess's norm, or the largest inside one);

minus the sphere's radius; two spheres are ``|c_a - c_b| - r_a - r_b``.  Each of these is a distance
to a convex set, continuously differentiable outside it, and written in CasADi SX, so IPOPT gets
exact first and second derivatives of the expression.  Norms are ``sqrt(|d|^2 + eps^2) - eps``
(smooth at ``d = 0``, where a plain norm's gradient does not exist).

One row per checked pair of bodies (:attr:`.geometry.CollisionScene.row_groups`: the shapes of one
joint move as one): the soft minimum of all their sphere distances,
``m - log(sum exp(-beta (d_i - m))) / beta`` with ``m = min d_i`` (exact algebra: the shift
cancels), which is below the true minimum by at most ``log(n) / beta``; ``beta`` is chosen so that
this is :data:`SOFTMIN_BIAS_M`.  Below means conservative, like the covering spheres.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from .geometry import BASE_JOINT, CollisionScene, SmoothObstacle

__all__ = ["EPS_M", "SOFTMIN_BIAS_M", "clearance_rows", "softmin"]

#: Smoothing length of the norms, m.
EPS_M = 1e-4

#: Largest amount by which a pair's soft minimum undercuts its least sphere distance, m.
SOFTMIN_BIAS_M = 0.003

#: ``name -> (p[3], R[3, 3])``: the placement of a frame in the *base* frame, as CasADi expressions of the state.
FrameInBase = Callable[[str], tuple[Any, Any]]


def _norm(d: Any) -> Any:
    return ca.sqrt(ca.sumsqr(d) + EPS_M**2) - EPS_M


def softmin(values: list[Any], bias_m: float = SOFTMIN_BIAS_M) -> Any:
    """A smooth lower bound of ``min(values)``, within ``bias_m`` of it.

    Parameters
    ----------
    values
        CasADi scalar expressions (m).
    bias_m
        Largest gap below the true minimum, m.

    Returns
    -------
    casadi.SX
        The soft minimum (the single value itself for one).
    """
    if len(values) == 1:
        return values[0]
    d = ca.vertcat(*values)
    beta = math.log(len(values)) / bias_m
    m = ca.mmin(d)
    return m - ca.log(ca.sum1(ca.exp(-beta * (d - m)))) / beta


def _to_obstacle(point: Any, obstacle: SmoothObstacle) -> Any:
    R = ca.DM(np.asarray(obstacle.placement.rotation))
    p = ca.DM(np.asarray(obstacle.placement.translation))
    return ca.mtimes(R.T, point - p)


def _to_box(point_base: Any, box: SmoothObstacle, link: tuple[Any, Any]) -> Any:
    """A base-frame point in the frame of a robot box, through its link's placement in the base frame."""
    p_link, R_link = link
    R_box = ca.mtimes(R_link, ca.DM(np.asarray(box.placement.rotation)))
    p_box = p_link + ca.mtimes(R_link, ca.DM(np.asarray(box.placement.translation)))
    return ca.mtimes(R_box.T, point_base - p_box)


def _signed_distance(local: Any, obstacle: SmoothObstacle) -> Any:
    """Signed distance of a point (obstacle frame) to the obstacle's primitive, m."""
    half = obstacle.half
    if obstacle.kind == "sphere":
        return _norm(local) - half[0]
    if obstacle.kind == "capsule":
        z = ca.fmin(ca.fmax(local[2], -half[1]), half[1])
        return _norm(ca.vertcat(local[0], local[1], local[2] - z)) - half[0]
    if obstacle.kind == "cylinder":
        rho = _norm(local[0:2])
        excess = ca.vertcat(rho - half[0], ca.sqrt(local[2] ** 2 + EPS_M**2) - half[1])
        outside = _norm(ca.fmax(excess, 0.0))
        return outside + ca.fmin(ca.fmax(excess[0], excess[1]), 0.0)
    # box
    excess = ca.sqrt(local**2 + EPS_M**2) - ca.DM(half)
    outside = _norm(ca.fmax(excess, 0.0))
    return outside + ca.fmin(ca.fmax(ca.fmax(excess[0], excess[1]), excess[2]), 0.0)


def clearance_rows(scene: CollisionScene, frame_in_base: FrameInBase, base_in_world: tuple[Any, Any] | None,
                   margin_m: float) -> list[tuple[Any, float, float]]:
    """Path-constraint rows ``clearance(bodies) >= margin`` for every checked pair of bodies of a scene.

    Parameters
    ----------
    scene
        The collision scene.
    frame_in_base
        The placement of a link frame in the base frame, from the formulation's state.
    base_in_world
        ``(p_base_world[3], R_base_world[3, 3])``, the base frame's pose in the world as the
        optimiser computes it (the base moves): needed when a world-fixed obstacle is checked.
    margin_m
        The least clearance, m.

    Returns
    -------
    list
        ``(expression, margin_m, inf)`` rows, one per ``scene.row_groups`` entry, in its order.
    """
    cache: dict[str, tuple[Any, Any]] = {}

    def centers(index: int, in_world: bool) -> list[Any]:
        chain = scene.chains[index]
        if chain.frame not in cache:
            cache[chain.frame] = frame_in_base(chain.frame)
        p, R = cache[chain.frame]
        assert chain.centers_frame is not None
        out = [p + ca.mtimes(R, ca.DM(c)) for c in chain.centers_frame]
        if in_world:
            assert base_in_world is not None
            out = [base_in_world[0] + ca.mtimes(base_in_world[1], c) for c in out]
        return out

    def link_placement(box: SmoothObstacle) -> tuple[Any, Any]:
        if box.frame not in cache:
            cache[box.frame] = frame_in_base(box.frame)
        return cache[box.frame]

    def pair_distances(a: int, b: int) -> list[Any]:
        chain_a = scene.chains[a]
        if b in scene.obstacles:
            obstacle = scene.obstacles[b]
            world = obstacle.joint != BASE_JOINT
            distances = [_signed_distance(_to_obstacle(c, obstacle), obstacle) - float(r)
                         for c, r in zip(centers(a, world), chain_a.radii)]
        elif a in scene.primitives or b in scene.primitives:
            # a robot box (the bus, a panel) against the other shape's spheres, both in the base frame
            box, other = (a, b) if a in scene.primitives else (b, a)
            distances = [_signed_distance(_to_box(c, scene.primitives[box], link_placement(scene.primitives[box])),
                                          scene.primitives[box]) - float(r)
                         for c, r in zip(centers(other, False), scene.chains[other].radii)]
        else:
            chain_b = scene.chains[b]
            distances = [_norm(ca_ - cb) - float(ra + rb)
                         for ca_, ra in zip(centers(a, False), chain_a.radii)
                         for cb, rb in zip(centers(b, False), chain_b.radii)]
        return distances

    # one row per pair of bodies (CollisionScene.row_groups), not per pair of shapes
    return [(softmin([d for k in group for d in pair_distances(*scene.pairs[k])]), float(margin_m), math.inf)
            for group in scene.row_groups]
