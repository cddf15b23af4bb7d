"""The collision scene of a servicer: its URDF's collision geometry, the obstacles, the pairs to check.

One :class:`CollisionScene` holds two descriptions of the same bodies:

* the exact one, a :class:`pinocchio.GeometryModel` of coal shapes (the URDF's ``<collision>``
  meshes and primitives, and the problem's obstacles), which the post-solve check
  (:mod:`.exact`) measures with coal;
* the smooth one the optimiser sees (:mod:`.smooth`): every robot shape covered by a chain of
  spheres fixed to its joint, every obstacle kept as its primitive (a mesh obstacle as the
  capsule that bounds it).

Frames.  ``"base"`` is the frame of the servicer's floating joint, which is its base link's frame
(a URDF ``planar``/``floating`` joint's child link frame); ``"world"`` is the inertial frame of the
servicer file's root (Pinocchio's universe).

Pairs.  Shapes on the same joint are one rigid body and never checked against each other; nor are
shapes on a joint and on its parent joint (adjacent links, which touch at the joint by design),
nor link pairs an SRDF's ``<disable_collisions>`` names.  Without ``[collision] self`` only the
robot-obstacle pairs are kept.  An obstacle fixed to the base is not checked against the shapes of
the base body (neither can move relative to the other).
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..._frames import find_frame_id
from ...errors import ModelError, ProblemFileError
from .spec import CollisionSpec, Obstacle

if TYPE_CHECKING:  # pragma: no cover
    from ...model import ServicerModel

__all__ = ["BASE_JOINT", "CollisionScene", "SmoothObstacle", "SphereChain", "build_scene", "bounding_capsule",
           "capsule_spheres", "cylinder_spheres"]

#: Pinocchio's index of the floating-base joint of every servicer model.
BASE_JOINT = 1

#: Radius of the sphere used for a link shape ffspace cannot read (a refused mesh), m.
STAND_IN_RADIUS_M = 0.05

#: Most spheres in the chain covering one robot shape (a long thin link is covered by more).
MAX_SPHERES = 24

#: Prefix of the geometry objects that are obstacles (the rest are the servicer's).
OBSTACLE_PREFIX = "obstacle:"


@dataclass(frozen=True)
class SphereChain:
    """The smooth stand-in of one robot shape: spheres fixed to its parent joint.

    Attributes
    ----------
    joint
        Pinocchio joint index the shape moves with.
    centers
        Sphere centres in that joint's frame, m, ``(k, 3)``.
    radii
        Sphere radii, m, ``(k,)``.  The union of the spheres contains the shape.
    frame
        A Pinocchio frame on that joint (the shape's link frame), by name.
    centers_frame
        The centres in that frame, m, ``(k, 3)``.
    """

    joint: int
    centers: np.ndarray
    radii: np.ndarray
    frame: str = ""
    centers_frame: np.ndarray | None = None


@dataclass(frozen=True)
class SmoothObstacle:
    """An obstacle as the smooth constraints see it.

    Attributes
    ----------
    kind
        ``"box"``, ``"sphere"``, ``"capsule"`` or ``"cylinder"`` (a mesh is its bounding capsule).
    half
        ``box``: half extents (3); ``sphere``: ``(r,)``; ``capsule``/``cylinder``: ``(r, half length)``.
    placement
        Pose of the primitive in its frame (``joint``): centre, its axis along local z.
    joint
        0 (world) or :data:`BASE_JOINT` (base) for an obstacle; a robot box's own joint.
    frame
        For a robot box: the link frame its ``placement`` is given in (empty for an obstacle:
        ``placement`` is then in the world or base frame).
    """

    kind: str
    half: tuple[float, ...]
    placement: pin.SE3
    joint: int
    frame: str = ""


@dataclass(frozen=True, eq=False)
class CollisionScene:
    """The collision geometry of one servicer with one problem's obstacles.

    Attributes
    ----------
    model
        The servicer's Pinocchio model.
    geometry
        Every shape, robot first (``n_robot`` of them), then the obstacles; its collision
        pairs are :attr:`pairs`.
    pairs
        ``(a, b)`` geometry indices that are checked.
    chains
        Robot geometry index -> its :class:`SphereChain`.
    primitives
        Robot geometry index -> the box it is (:class:`SmoothObstacle` in its link frame), for the
        robot's boxes (the bus, its panels): measured against the other shape's spheres as a box,
        which its bounding capsule would overstate by far.
    obstacles
        Obstacle geometry index -> its :class:`SmoothObstacle`.
    margin
        Least clearance, m.
    notes
        What was assumed on the way (stand-ins, visuals used), for ``solution.json``.
    """

    model: pin.Model
    geometry: pin.GeometryModel
    pairs: tuple[tuple[int, int], ...]
    chains: dict[int, SphereChain]
    obstacles: dict[int, SmoothObstacle]
    margin: float
    notes: tuple[str, ...] = ()
    primitives: dict[int, SmoothObstacle] = field(default_factory=dict)

    @property
    def n_robot(self) -> int:
        """Number of the servicer's own shapes (the first geometry objects)."""
        return len(self.chains)

    def pair_name(self, k: int) -> tuple[str, str]:
        """The two shapes of pair ``k`` by name (a link's ``LINK_0``, an obstacle's ``obstacle:NAME``)."""
        a, b = self.pairs[k]
        return self.geometry.geometryObjects[a].name, self.geometry.geometryObjects[b].name

    @cached_property
    def row_groups(self) -> tuple[tuple[int, ...], ...]:
        """The pairs (indices into :attr:`pairs`) that share one clearance row: those of the same two bodies.

        A body is what moves as one: the shapes of one joint (a link, the links fixed to it, such as
        a Panda's hand and its eight finger pieces on the seventh joint), or one obstacle.  The rows
        of one body pair are nearly the same function of the state, so one row per shape pair makes
        the constraint Jacobian nearly rank-deficient: IPOPT's multipliers on such rows can cancel in
        pairs at any size, and their curvature does not (a Panda's 90 rows under self-collision:
        multipliers at 1e8 on inactive finger-bus rows, Hessian regularisation at 1e11, 117 iterations
        of 1.2 s on a 40-point mesh).  One soft minimum over every sphere distance of the two bodies
        is the same bound on their clearance.  In the order of the pairs' first appearance.
        """
        objs = self.geometry.geometryObjects
        groups: dict[tuple[int, ...], list[int]] = {}
        for k, (a, b) in enumerate(self.pairs):
            if b in self.obstacles:
                key: tuple[int, ...] = (int(objs[a].parentJoint), -1 - b)
            else:
                key = tuple(sorted((int(objs[a].parentJoint), int(objs[b].parentJoint))))
            groups.setdefault(key, []).append(k)
        return tuple(tuple(ks) for ks in groups.values())

    def row_name(self, r: int) -> tuple[str, str]:
        """The two bodies of clearance row ``r`` by the names of their first pair's shapes' links (or obstacle)."""
        a, b = self.pairs[self.row_groups[r][0]]
        objs = self.geometry.geometryObjects
        name_b = objs[b].name if b in self.obstacles else _link_of(self.model, objs[b])
        return _link_of(self.model, objs[a]), name_b


def _pose(xyz: Any, rpy: Any) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(*[float(v) for v in rpy]), np.asarray(xyz, dtype=float))


def bounding_capsule(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """A capsule containing a point set: its axis the points' principal direction.

    Parameters
    ----------
    points
        ``(n, 3)``, m.

    Returns
    -------
    a, b : numpy.ndarray
        The ends of its axis segment (equal for a ball), m.
    radius : float
        m; every point lies within ``radius`` of the segment ``[a, b]``.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    centre = pts.mean(axis=0)
    spread = pts - centre
    if pts.shape[0] < 2 or float(np.abs(spread).max()) == 0.0:
        return centre, centre.copy(), 0.0
    axis = np.linalg.svd(spread, full_matrices=False)[2][0]
    s = spread @ axis
    rho = np.linalg.norm(spread - np.outer(s, axis), axis=1)
    radius = float(rho.max())
    # the shortest segment along the axis that keeps every point within `radius`: the caps cover the ends
    reach = np.sqrt(np.maximum(radius**2 - rho**2, 0.0))
    lo, hi = float((s + reach).min()), float((s - reach).max())
    if lo > hi:  # a short fat shape: a ball around the middle
        mid = 0.5 * (s.min() + s.max())
        point = centre + mid * axis
        return point, point.copy(), float(np.linalg.norm(pts - point, axis=1).max())
    return centre + lo * axis, centre + hi * axis, radius


def capsule_spheres(a: np.ndarray, b: np.ndarray, radius: float, max_spheres: int = MAX_SPHERES
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Spheres along a capsule's segment whose union contains the capsule.

    ``k`` equal spheres at spacing ``s`` along the segment, each of radius ``sqrt(r^2 + (s/2)^2)``:
    the ball of radius ``r`` around any point of the segment lies within the nearest sphere.

    Parameters
    ----------
    a, b
        The segment's ends, m.
    radius
        The capsule's radius, m.
    max_spheres
        Most spheres (spacing at most ``radius`` below that).

    Returns
    -------
    centers : numpy.ndarray
        ``(k, 3)``, m.
    radii : numpy.ndarray
        ``(k,)``, m.
    """
    length = float(np.linalg.norm(np.asarray(b) - np.asarray(a)))
    if length == 0.0:
        return np.asarray(a, dtype=float).reshape(1, 3), np.array([radius])
    k = int(min(max_spheres, max(2, math.ceil(length / max(radius, 1e-9)) + 1)))
    spacing = length / (k - 1)
    centers = np.linspace(np.asarray(a, dtype=float), np.asarray(b, dtype=float), k)
    return centers, np.full(k, math.sqrt(radius**2 + (0.5 * spacing) ** 2))


def cylinder_spheres(a: np.ndarray, b: np.ndarray, radius: float, max_spheres: int = MAX_SPHERES
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Spheres whose union contains a solid cylinder: one per slab of its length.

    ``k`` slabs of length ``s`` (at most ``radius``); the sphere at a slab's centre with radius
    ``sqrt(r^2 + (s/2)^2)`` reaches its rim corners, so it contains the slab.  Beyond the flat ends it
    bulges by ``sqrt(r^2 + (s/2)^2) - s/2`` (0.62 r at ``s = r``), where a capsule would by ``r``.

    Parameters
    ----------
    a, b
        Centres of the end faces, m.
    radius
        m.
    max_spheres
        Most spheres.

    Returns
    -------
    centers : numpy.ndarray
        ``(k, 3)``, m.
    radii : numpy.ndarray
        ``(k,)``, m.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    length = float(np.linalg.norm(b - a))
    k = int(min(max_spheres, max(1, math.ceil(length / max(radius, 1e-9)))))
    spacing = length / k
    centers = a + np.outer((np.arange(k) + 0.5) / k, b - a)
    return centers, np.full(k, math.sqrt(radius**2 + (0.5 * spacing) ** 2))


def _local_points(geometry: Any) -> tuple[np.ndarray | None, tuple[np.ndarray, np.ndarray, float] | None]:
    """Points bounding a coal shape in its own frame, or the capsule it is (sphere, capsule, cylinder)."""
    import coal

    if isinstance(geometry, coal.Sphere):
        z = np.zeros(3)
        return None, (z, z.copy(), float(geometry.radius))
    if isinstance(geometry, (coal.Capsule, coal.Cylinder)):
        h = float(geometry.halfLength)
        return None, (np.array([0.0, 0.0, -h]), np.array([0.0, 0.0, h]), float(geometry.radius))
    if isinstance(geometry, coal.Box):
        half = np.asarray(geometry.halfSide, dtype=float)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        return corners * half, None
    if hasattr(geometry, "vertices") and getattr(geometry, "num_vertices", 0) > 0:
        return np.asarray(geometry.vertices(), dtype=float).reshape(-1, 3), None
    geometry.computeLocalAABB()
    lo, hi = np.asarray(geometry.aabb_local.min_), np.asarray(geometry.aabb_local.max_)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]), None


def _body_frame(model: pin.Model, obj: pin.GeometryObject) -> int:
    """A body frame on the shape's joint (its own link's when the geometry names it)."""
    joint = int(obj.parentJoint)
    if 0 <= obj.parentFrame < model.nframes and model.frames[obj.parentFrame].parentJoint == joint:
        frame = model.frames[obj.parentFrame]
        if find_frame_id(model, frame.name) == obj.parentFrame:
            return int(obj.parentFrame)
    for k, frame in enumerate(model.frames):
        if frame.parentJoint == joint and find_frame_id(model, frame.name) == k:
            return k
    raise ModelError(f"no frame on joint {model.names[joint]!r} for collision shape {obj.name!r}")


def _chain(model: pin.Model, obj: pin.GeometryObject) -> SphereChain:
    points, capsule = _local_points(obj.geometry)
    placement = obj.placement
    R, p = np.asarray(placement.rotation), np.asarray(placement.translation)
    if capsule is None:
        assert points is not None
        a, b, r = bounding_capsule(points @ R.T + p)
    else:
        a, b, r = R @ capsule[0] + p, R @ capsule[1] + p, capsule[2]
    import coal

    cylinder = isinstance(obj.geometry, coal.Cylinder)
    centers, radii = cylinder_spheres(a, b, r) if cylinder else capsule_spheres(a, b, r)
    frame_id = _body_frame(model, obj)
    frame = model.frames[frame_id]
    in_frame = np.array([frame.placement.actInv(c) for c in centers])
    return SphereChain(joint=int(obj.parentJoint), centers=centers, radii=radii, frame=str(frame.name),
                       centers_frame=in_frame)


def _is_box(obj: pin.GeometryObject) -> bool:
    import coal

    return isinstance(obj.geometry, coal.Box)


def _box_primitive(model: pin.Model, obj: pin.GeometryObject, chain: SphereChain) -> SmoothObstacle:
    """A robot box as a primitive placed in its link frame (the frame of its sphere chain)."""
    frame = model.frames[model.getFrameId(chain.frame)] if chain.frame else None
    in_joint = obj.placement
    in_frame = in_joint if frame is None else frame.placement.actInv(in_joint)
    half = tuple(float(h) for h in np.asarray(obj.geometry.halfSide))
    return SmoothObstacle("box", half, in_frame, int(obj.parentJoint), frame=chain.frame)


def _resolved_urdf_text(servicer: ServicerModel, use_visuals: bool) -> tuple[str, list[str]]:
    """The servicer URDF with every mesh name absolute (or a stand-in sphere), and visuals as collisions if asked."""
    from ...model.meshes import MeshPolicy, MeshRefused

    notes: list[str] = []
    root = ET.parse(servicer.urdf_path).getroot()
    policy = MeshPolicy(servicer.urdf_path, tuple(servicer.package_dirs), check_content=False)
    if use_visuals:
        copied = []
        for link in root.findall("link"):
            if link.find("collision") is None and link.findall("visual"):
                for visual in link.findall("visual"):
                    collision = ET.SubElement(link, "collision")
                    for child in visual:
                        if child.tag in ("origin", "geometry"):
                            collision.append(child)
                copied.append(link.get("name", ""))
        if copied:
            notes.append(f"visuals used as collision shapes ([collision] use_visuals) for: {', '.join(copied)}")
    refused: list[str] = []
    for collision in root.iter("collision"):
        geometry = collision.find("geometry")
        mesh = None if geometry is None else geometry.find("mesh")
        if geometry is None or mesh is None:
            continue
        try:
            mesh.set("filename", str(policy.resolve(mesh.get("filename") or "")))
        except MeshRefused as exc:
            refused.append(str(exc))
            geometry.remove(mesh)
            ET.SubElement(geometry, "sphere", radius=repr(STAND_IN_RADIUS_M))
    if refused:
        warnings.warn(f"{len(refused)} collision mesh(es) could not be read and are checked as spheres of radius "
                      f"{STAND_IN_RADIUS_M:g} m: {refused[0]}", stacklevel=3)
        notes.append(f"{len(refused)} collision mesh(es) replaced by stand-in spheres")
    return ET.tostring(root, encoding="unicode"), notes


def _stand_ins(servicer: ServicerModel, geometry: pin.GeometryModel) -> None:
    """Spheres at every arm joint and at the end effector: the servicer's stand-ins without collision geometry."""
    import coal

    model = servicer.model
    for j in range(BASE_JOINT + 1, model.njoints):
        obj = pin.GeometryObject(f"stand_in:{model.names[j]}", j, pin.SE3.Identity(), coal.Sphere(STAND_IN_RADIUS_M))
        geometry.addGeometryObject(obj)
    frame = model.frames[model.getFrameId(servicer.ee_frame)]
    geometry.addGeometryObject(pin.GeometryObject(f"stand_in:{servicer.ee_frame}", int(frame.parentJoint),
                                                  frame.placement, coal.Sphere(STAND_IN_RADIUS_M)))


def _obstacle_shape(obstacle: Obstacle, where: str) -> Any:
    import coal

    size = obstacle.size
    if obstacle.shape == "box":
        return coal.Box(*size)
    if obstacle.shape == "sphere":
        return coal.Sphere(size[0])
    if obstacle.shape == "capsule":
        return coal.Capsule(size[0], size[1])
    if obstacle.shape == "cylinder":
        return coal.Cylinder(size[0], size[1])
    assert obstacle.mesh is not None  # Obstacle.check
    try:
        return coal.MeshLoader().load(str(obstacle.mesh), np.asarray(size, dtype=float))
    except Exception as exc:  # coal's loader raises plain runtime errors
        raise ProblemFileError(None, f"{where}.mesh", f"cannot read {obstacle.mesh}: {exc}") from None


def _smooth_obstacle(obstacle: Obstacle, shape: Any, placement: pin.SE3, joint: int) -> SmoothObstacle:
    size = obstacle.size
    if obstacle.shape == "box":
        return SmoothObstacle("box", tuple(0.5 * s for s in size), placement, joint)
    if obstacle.shape == "sphere":
        return SmoothObstacle("sphere", (size[0],), placement, joint)
    if obstacle.shape in ("capsule", "cylinder"):
        return SmoothObstacle(obstacle.shape, (size[0], 0.5 * size[1]), placement, joint)
    # a mesh: the capsule that bounds its vertices, its axis as local z
    a, b, r = bounding_capsule(np.asarray(shape.vertices(), dtype=float))
    axis = b - a
    length = float(np.linalg.norm(axis))
    z = axis / length if length > 0 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    local = pin.SE3(np.column_stack([x, np.cross(z, x), z]), 0.5 * (a + b))
    return SmoothObstacle("capsule", (r, 0.5 * length), placement * local, joint)


def _srdf_disabled(srdf: Path) -> set[frozenset[str]]:
    try:
        root = ET.parse(srdf).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ProblemFileError(None, "collision.srdf", f"cannot read {srdf}: {exc}") from None
    return {frozenset((e.get("link1", ""), e.get("link2", ""))) for e in root.iter("disable_collisions")}


def _link_of(model: pin.Model, obj: pin.GeometryObject) -> str:
    return str(model.frames[obj.parentFrame].name)


def build_scene(servicer: ServicerModel, spec: CollisionSpec) -> CollisionScene:
    """The collision scene of a servicer and a problem's collision spec.

    Parameters
    ----------
    servicer
        The servicer (its URDF's ``<collision>`` elements are read; mesh names resolved as
        :class:`ffspace.model.meshes.MeshPolicy` resolves them, ``package://`` included).
    spec
        Obstacles and options.

    Returns
    -------
    CollisionScene

    Warns
    -----
    UserWarning
        When the URDF has no collision geometry (stand-in spheres at the arm joints and the end
        effector are checked; ``[collision] use_visuals = true`` uses the visuals instead), and for
        collision meshes that cannot be read (checked as stand-in spheres).

    Raises
    ------
    ModelError
        If Pinocchio cannot build the geometry from the URDF.
    ProblemFileError
        A mesh obstacle or SRDF that cannot be read.
    """
    model = servicer.model
    text, notes = _resolved_urdf_text(servicer, spec.use_visuals)
    try:
        geometry = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.COLLISION)
    except Exception as exc:  # Pinocchio's parser raises ValueError / RuntimeError
        raise ModelError(f"{servicer.urdf_path}: Pinocchio cannot build the collision geometry: {exc}") from None
    if geometry.ngeoms == 0:
        hint = "" if spec.use_visuals else "; [collision] use_visuals = true uses the <visual> shapes instead"
        warnings.warn(f"{servicer.urdf_path}: no <collision> geometry: only [[obstacles]] against stand-in spheres "
                      f"(radius {STAND_IN_RADIUS_M:g} m) at the arm joints and the end effector can be "
                      f"checked{hint}", stacklevel=2)
        notes.append("no collision geometry in the URDF: stand-in spheres at the arm joints and the end effector")
        _stand_ins(servicer, geometry)
    n_robot = geometry.ngeoms
    chains = {k: _chain(model, geometry.geometryObjects[k]) for k in range(n_robot)}
    primitives = {k: _box_primitive(model, geometry.geometryObjects[k], chains[k]) for k in range(n_robot)
                  if _is_box(geometry.geometryObjects[k])}
    obstacles: dict[int, SmoothObstacle] = {}
    for k, obstacle in enumerate(spec.obstacles):
        where = f"obstacles[{k}]"
        joint = BASE_JOINT if obstacle.frame == "base" else 0
        placement = _pose(obstacle.xyz, obstacle.rpy)
        shape = _obstacle_shape(obstacle, where)
        index = geometry.addGeometryObject(pin.GeometryObject(f"{OBSTACLE_PREFIX}{obstacle.name}", joint,
                                                              placement, shape))
        obstacles[index] = _smooth_obstacle(obstacle, shape, placement, joint)
    disabled = _srdf_disabled(spec.srdf) if spec.srdf is not None else set()
    pairs: list[tuple[int, int]] = []
    objs = geometry.geometryObjects
    if spec.self_collision:
        for a in range(n_robot):
            for b in range(a + 1, n_robot):
                ja, jb = int(objs[a].parentJoint), int(objs[b].parentJoint)
                if ja == jb or model.parents[jb] == ja or model.parents[ja] == jb:
                    continue
                if frozenset((_link_of(model, objs[a]), _link_of(model, objs[b]))) in disabled:
                    continue
                pairs.append((a, b))
    for index, smooth in obstacles.items():
        for a in range(n_robot):
            if smooth.joint == BASE_JOINT and int(objs[a].parentJoint) == BASE_JOINT:
                continue
            pairs.append((a, index))
    for a, b in pairs:
        geometry.addCollisionPair(pin.CollisionPair(a, b))
    return CollisionScene(model=model, geometry=geometry, pairs=tuple(pairs), chains=chains, obstacles=obstacles,
                          margin=float(spec.margin), notes=tuple(notes), primitives=primitives)
