"""Mount an arm URDF on a servicer spacecraft: write a servicer URDF.

The servicer file has a massless root link ``world`` (the inertial frame), a
``planar`` or ``floating`` joint to a new ``servicer_base`` link (the
spacecraft bus: given mass and inertia, CM at its origin, a box visual), and
a fixed joint from ``servicer_base`` to the arm's root link at the mount pose.
Everything else of the arm file is copied as it is, except mesh references:
those :class:`~ffspace.model.meshes.MeshPolicy` allows are rewritten so they
still resolve from the output file's folder, the others (traversal paths,
``file:///etc/...``, files that are not meshes) are warned about and replaced
by a small sphere.
"""

from __future__ import annotations

import copy
import math
import os
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._io import atomic_write_text
from .._ownership import check_replaceable_file
from ..errors import ChoiceError, FFSpaceError, ModelError, UrdfError
from .meshes import MeshPolicy, MeshRefused
from .servicer import BASE_KINDS, load_servicer
from .urdf import (
    MAX_LINK_INERTIA_KGM2,
    MAX_LINK_MASS_KG,
    _check_physics,
    _load_yourdfpy,
    _parse_tree,
    _Tree,
    _warn_unknown_elements,
)
from .wheels import WheelSpec, add_wheels
from .xacro import UrdfInput, urdf_input

__all__ = [
    "ROOT_LINK",
    "BASE_LINK",
    "BASE_JOINT",
    "MOUNT_JOINT",
    "STAND_IN_RADIUS_M",
    "CONTINUOUS_DEFAULT_RANGE_RAD",
    "MountReport",
    "Panel",
    "mount_arm",
    "mount_arm_report",
]

#: Names that the mounted servicer adds; arm links and joints must not use them.
ROOT_LINK = "world"
BASE_LINK = "servicer_base"
BASE_JOINT = "servicer_float"
MOUNT_JOINT = "servicer_mount"

_URDF_BASE_JOINT = {"planar": "planar", "spatial": "floating"}

#: Radius of the sphere written in place of a refused mesh, m.
STAND_IN_RADIUS_M = 0.05

# In the first line of every servicer file mount writes: the only files ``-o`` overwrites.
MOUNT_MARK = b"Servicer written by ffspace mount"

# Smallest box side written for a derived visual, so a flat bus still shows.
_MIN_BOX_SIDE_M = 0.01

#: Position range written for a continuous joint made revolute whose URDF
#: ``<limit>`` gives no lower/upper: one full turn either way, rad.
CONTINUOUS_DEFAULT_RANGE_RAD: tuple[float, float] = (-2.0 * math.pi, 2.0 * math.pi)


@dataclass(frozen=True)
class MountReport:
    """What :func:`mount_arm_report` wrote, beyond the arm copied as it is.

    Attributes
    ----------
    path
        The servicer URDF written.
    held_joints
        Movable arm joints written as ``fixed`` (``--fixed-joint``, or every
        joint not kept by ``--arm-joint``) and the position each is held at
        (rad or m), in file order; their links are part of the rigid base body.
    revolute_from_continuous
        Continuous arm joints written as revolute: name -> (lower, upper, from
        the file), the range in rad and whether the URDF's ``<limit>`` gave it
        (else :data:`CONTINUOUS_DEFAULT_RANGE_RAD`).
    continuous_joints
        Continuous arm joints left continuous (``continuous_as_revolute``
        False), in file order.
    dropped_links, dropped_mass_kg
        The links left out by ``drop_rest`` (file order) and their total mass, kg.
    """

    path: Path
    held_joints: dict[str, float] = field(default_factory=dict)
    revolute_from_continuous: dict[str, tuple[float, float, bool]] = field(default_factory=dict)
    continuous_joints: tuple[str, ...] = ()
    dropped_links: tuple[str, ...] = ()
    dropped_mass_kg: float = 0.0


def _vector(name: str, values: Sequence[float], n: int) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ModelError(f"servicer {name} must be {n} numbers, got {values!r}") from None
    if array.shape != (n,) or not np.all(np.isfinite(array)):
        raise ModelError(f"servicer {name} must be {n} finite numbers, got {values!r}")
    return array


def _check_base_body(mass_kg: float, inertia_diag: np.ndarray) -> None:
    if not (math.isfinite(mass_kg) and mass_kg > 0.0):
        raise ModelError(f"servicer base mass {mass_kg!r} kg must be positive")
    # the bounds of every link of a URDF (ffspace.model.urdf), checked here before the box
    # arithmetic below overflows on 1e308
    if mass_kg > MAX_LINK_MASS_KG:
        raise ModelError(f"servicer base mass {mass_kg:g} kg is beyond any spacecraft's (at most "
                         f"{MAX_LINK_MASS_KG:g} kg): a typing or unit error?")
    if np.any(inertia_diag > MAX_LINK_INERTIA_KGM2):
        raise ModelError(f"servicer base inertia {inertia_diag.tolist()} kg m^2 is beyond any spacecraft's "
                         f"(at most {MAX_LINK_INERTIA_KGM2:g} kg m^2 per moment): a typing or unit error?")
    if np.any(inertia_diag <= 0.0):
        raise ModelError(
            f"servicer base inertia {inertia_diag.tolist()} kg m^2: "
            "every principal moment must be positive"
        )
    i1, i2, i3 = np.sort(inertia_diag)
    if i1 + i2 < i3:
        raise ModelError(
            f"servicer base inertia {inertia_diag.tolist()} kg m^2 breaks the "
            f"triangle inequality ({i1:g} + {i2:g} < {i3:g}): no rigid body has it"
        )


def _equivalent_box(mass_kg: float, inertia_diag: np.ndarray) -> np.ndarray:
    # The homogeneous box with these principal moments:
    # Ixx = m (y^2 + z^2) / 12 and so on, solved for the squared sides.
    ixx, iyy, izz = inertia_diag
    squares = 6.0 / mass_kg * np.array([iyy + izz - ixx, ixx + izz - iyy, ixx + iyy - izz])
    return np.maximum(np.sqrt(np.maximum(squares, 0.0)), _MIN_BOX_SIDE_M)


def _num(value: float) -> str:
    return repr(float(value))


def _triple(values: Iterable[float]) -> str:
    return " ".join(_num(v) for v in values)


def _compose(
    xyz_a: np.ndarray, rpy_a: np.ndarray, xyz_b: np.ndarray, rpy_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Origin of B expressed after A: returns (xyz, rpy) of A * B."""
    pose_a = pin.SE3(pin.rpy.rpyToMatrix(*rpy_a), xyz_a)
    pose_b = pin.SE3(pin.rpy.rpyToMatrix(*rpy_b), xyz_b)
    pose = pose_a * pose_b
    return np.array(pose.translation), np.array(pin.rpy.matrixToRpy(pose.rotation))


def _rewrite_mesh_paths(
    robot: ET.Element, arm_urdf: Path, out_dir: Path, mesh_dirs: Sequence[str | os.PathLike[str]] = (),
    package_dirs: Sequence[str | os.PathLike[str]] = (),
) -> None:
    # The servicer file usually lives elsewhere than the arm's package tree, so
    # every mesh the policy allows is rewritten relative to the output folder.
    # A mesh it refuses (not found, outside the arm's folder, its packages and
    # mesh_dirs, or not a mesh) is named in a warning and replaced by a small
    # sphere, so the servicer file never points at a file the arm did not own.
    policy = MeshPolicy(arm_urdf, tuple(package_dirs), tuple(mesh_dirs))
    out_real = out_dir.resolve()
    # what `ffspace play` of the servicer file will allow without being told more
    later = MeshPolicy(out_real / "servicer.urdf", check_content=False)
    outside: set[Path] = set()
    # meshes refused for one shared reason (their package not found): one warning for all
    shared: dict[str, list[str]] = {}
    for geometry in robot.iter("geometry"):
        mesh = geometry.find("mesh")
        if mesh is None:
            continue
        filename = mesh.get("filename") or ""
        try:
            target = policy.resolve(filename)
        except MeshRefused as exc:
            if exc.shared_reason is not None:
                shared.setdefault(exc.shared_reason, []).append(filename)
            else:
                warnings.warn(f"{exc}; the servicer gets a sphere of radius {STAND_IN_RADIUS_M:g} m "
                              "in its place", stacklevel=4)
            geometry.remove(mesh)
            ET.SubElement(geometry, "sphere", radius=repr(STAND_IN_RADIUS_M))
            continue
        mesh.set("filename", os.path.relpath(target, out_real))
        if not later.allows(target):
            outside.add(target.parent)
    for reason, names in shared.items():
        unique = list(dict.fromkeys(names))
        more = f" and {len(unique) - 1} more ({len(names)} references)" if len(names) > 1 else ""
        warnings.warn(f"{arm_urdf}: mesh {unique[0]!r}{more}: {reason}; the servicer gets a sphere of "
                      f"radius {STAND_IN_RADIUS_M:g} m in place of each", stacklevel=4)
    if outside:
        dirs = " ".join(f"--mesh-dir {d}" for d in sorted(outside)[:3])
        warnings.warn(
            f"{len(outside)} mesh folder(s) of the arm lie outside the servicer's folder "
            f"{out_real} and outside the ROS packages installed with ffspace; ffspace play reads them "
            f"only when told to, e.g. {dirs}", stacklevel=4)


def _base_link_element(
    mass_kg: float, inertia_diag: np.ndarray, size_m: np.ndarray
) -> ET.Element:
    link = ET.Element("link", name=BASE_LINK)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=_num(mass_kg))
    ET.SubElement(
        inertial,
        "inertia",
        ixx=_num(inertia_diag[0]),
        ixy="0",
        ixz="0",
        iyy=_num(inertia_diag[1]),
        iyz="0",
        izz=_num(inertia_diag[2]),
    )
    visual = ET.SubElement(link, "visual")
    ET.SubElement(visual, "origin", xyz="0 0 0", rpy="0 0 0")
    geometry = ET.SubElement(visual, "geometry")
    ET.SubElement(geometry, "box", size=_triple(size_m))
    material = ET.SubElement(visual, "material", name="servicer_bus")
    ET.SubElement(material, "color", rgba="0.85 0.7 0.25 1")
    # the same box as the bus's collision shape: what collision checks measure the arm against
    collision = ET.SubElement(link, "collision", name="servicer_bus")
    ET.SubElement(collision, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(ET.SubElement(collision, "geometry"), "box", size=_triple(size_m))
    return link


@dataclass(frozen=True)
class Panel:
    """A solar panel fixed to the bus: a massless box, as a visual and a collision shape of ``servicer_base``.

    Attributes
    ----------
    size
        Full extents (x, y, z) of the box, m, each positive.
    xyz, rpy
        Pose of its centre in the base frame (from the base CM), m and rad.
    """

    size: tuple[float, float, float]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def add_to(self, link: ET.Element) -> None:
        """Append the panel's visual and collision boxes to the base link element.

        Raises
        ------
        ModelError
            If a side is not positive, or the pose not finite.
        """
        size = _vector("panel size", self.size, 3)
        if np.any(size <= 0.0):
            raise ModelError(f"panel size {size.tolist()} m: every side must be positive")
        xyz, rpy = _vector("panel xyz", self.xyz, 3), _vector("panel rpy", self.rpy, 3)
        for tag in ("visual", "collision"):
            elem = ET.SubElement(link, tag, name="solar_panel")
            ET.SubElement(elem, "origin", xyz=_triple(xyz), rpy=_triple(rpy))
            ET.SubElement(ET.SubElement(elem, "geometry"), "box", size=_triple(size))
            if tag == "visual":
                ET.SubElement(ET.SubElement(elem, "material", name="solar_panel"), "color", rgba="0.1 0.15 0.45 1")


def _joint_element(name: str, jtype: str, parent: str, child: str, xyz, rpy) -> ET.Element:
    joint = ET.Element("joint", name=name, type=jtype)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    ET.SubElement(joint, "origin", xyz=_triple(xyz), rpy=_triple(rpy))
    if jtype == "planar":
        ET.SubElement(joint, "axis", xyz="0 0 1")
    return joint


def _hold_fixed(robot: ET.Element, held: dict[str, float]) -> None:
    """Make the named joints ``fixed`` at the given positions, dropping what only movable joints have.

    The held position is folded into the joint's origin: a revolute joint's
    origin turns by the angle about its axis, a prismatic one's moves along it,
    so the child link sits exactly where the movable joint would put it.
    """
    for joint in robot.findall("joint"):  # (not a <transmission>'s <joint>)
        name = joint.get("name")
        if name not in held:
            continue
        value = float(held[name])
        if value != 0.0:
            axis_elem = joint.find("axis")
            axis = np.array([float(x) for x in (axis_elem.get("xyz", "1 0 0") if axis_elem is not None
                                                 else "1 0 0").split()])
            axis = axis / np.linalg.norm(axis)
            origin = joint.find("origin")
            if origin is None:
                origin = ET.SubElement(joint, "origin")
            xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
            rpy = np.array([float(x) for x in origin.get("rpy", "0 0 0").split()])
            if joint.get("type") == "prismatic":
                motion_xyz, motion_rpy = axis * value, np.zeros(3)
            else:
                motion_xyz = np.zeros(3)
                motion_rpy = np.array(pin.rpy.matrixToRpy(pin.AngleAxis(value, axis).matrix()))
            new_xyz, new_rpy = _compose(xyz, rpy, motion_xyz, motion_rpy)
            origin.set("xyz", _triple(new_xyz))
            origin.set("rpy", _triple(new_rpy))
        joint.set("type", "fixed")
        for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
            for child in joint.findall(tag):
                joint.remove(child)


def _continuous_to_revolute(robot: ET.Element) -> dict[str, tuple[float, float, bool]]:
    """Write every continuous joint left in ``robot`` as revolute; return name -> (lower, upper, from file)."""
    done: dict[str, tuple[float, float, bool]] = {}
    for joint in robot.iter("joint"):
        if joint.get("type") != "continuous":
            continue
        limit = joint.find("limit")
        if limit is None:
            # a revolute <limit> must carry effort and velocity (urdfdom refuses it
            # otherwise); effort 0, like the missing limit before, is no usable torque
            # bound, so a problem file must still give [bounds.torque]
            limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
        lower_text, upper_text = limit.get("lower"), limit.get("upper")
        from_file = lower_text is not None and upper_text is not None
        # validate_urdf has checked both are finite numbers where given
        lower = float(lower_text) if lower_text is not None else CONTINUOUS_DEFAULT_RANGE_RAD[0]
        upper = float(upper_text) if upper_text is not None else CONTINUOUS_DEFAULT_RANGE_RAD[1]
        if not lower < upper:
            lower, upper, from_file = *CONTINUOUS_DEFAULT_RANGE_RAD, False
        limit.set("lower", _num(lower))
        limit.set("upper", _num(upper))
        joint.set("type", "revolute")
        done[joint.get("name", "")] = (lower, upper, from_file)
    return done


def mount_arm(
    arm_urdf: str | Path,
    base_mass_kg: float,
    base_inertia_diag: Sequence[float],
    mount_xyz: Sequence[float],
    *,
    out_path: str | Path,
    mount_rpy: Sequence[float] = (0.0, 0.0, 0.0),
    base_kind: str = "planar",
    base_size: Sequence[float] | None = None,
    mesh_dirs: Sequence[str | os.PathLike[str]] = (),
    fixed_joints: Sequence[str] | Mapping[str, float] = (),
    arm_joints: Sequence[str] | None = None,
    continuous_as_revolute: bool = False,
    drop_rest: bool = False,
    package_dirs: Sequence[str | os.PathLike[str]] = (),
    xacro_args: Mapping[str, str] | Sequence[str] = (),
    wheels: WheelSpec | None = None,
    panel: Panel | None = None,
) -> Path:
    """Write a servicer URDF: the arm mounted on a free-floating spacecraft base.

    The arm's root link is fixed to ``servicer_base`` at the mount pose.  An
    arm whose root is a massless link named ``world`` (the ROS convention for
    "bolted to the ground", as in the UR, xArm and Z1 files) has that link
    replaced by ``servicer_base``: its joints hang from the base at the mount
    pose composed with their own origins.

    Parameters
    ----------
    arm_urdf
        The arm URDF, fixed to its root link (no floating or planar joint), or a
        xacro file of it (its name ends in ``.xacro``).
    base_mass_kg
        Mass of the spacecraft base, kg.
    base_inertia_diag
        Principal moments (Ixx, Iyy, Izz) of the base about its CM, in the
        base frame, kg m^2.
    mount_xyz
        Position of the arm's root frame in the base frame (from the base
        CM), m.
    out_path
        The servicer URDF to write (atomically: a temporary file in the same
        folder, then a rename).
    mount_rpy
        Orientation of the arm's root frame in the base frame (URDF
        roll-pitch-yaw), rad.
    base_kind
        ``"planar"`` (a URDF ``planar`` joint, motion in the world x-y plane)
        or ``"spatial"`` (a ``floating`` joint).
    base_size
        Sides (x, y, z) of the base's box visual, m.  Default: the
        homogeneous box with the given mass and inertia.
    mesh_dirs
        Further folders the arm's meshes may come from (see
        :class:`ffspace.model.meshes.MeshPolicy`).
    package_dirs
        Package folders that resolve the arm's ``package://NAME/`` meshes (and a xacro
        arm's ``$(find NAME)``): ``"NAME=PATH"`` or a package folder (``--package-dir``).
    xacro_args
        For a xacro arm (``arm.urdf.xacro``, expanded by :mod:`ffspace.model.xacro`):
        the values of its ``<xacro:arg>`` arguments, a mapping or ``"NAME:=VALUE"`` strings.
    wheels
        Reaction wheels to put on the bus (``--wheels``, :func:`ffspace.model.wheels.add_wheels`),
        or ``None``.
    panel
        A solar panel fixed to the bus (:class:`Panel`), or ``None``.
    fixed_joints
        Movable joints of the arm to hold (made ``fixed``), e.g. a gripper's
        jaws: their links' mass stays on the arm.  Names hold them at zero; a
        mapping ``{name: position}`` (rad or m) holds them there instead.
    arm_joints
        The movable joints to keep (e.g. one arm of a humanoid); every other
        movable joint is held at zero, or at its ``fixed_joints`` position.
    continuous_as_revolute
        Write each continuous arm joint as revolute, with the ``<limit
        lower/upper>`` of the URDF where it gives both, else
        :data:`CONTINUOUS_DEFAULT_RANGE_RAD` ([-2 pi, 2 pi]); the spatial
        formulation handles revolute and prismatic arm joints only.
    drop_rest
        Leave out every link that is neither on the way from the arm file's root to an
        arm joint nor carried by one (a humanoid's other limbs and head, a mobile
        robot's wheels): without it they are welded to the base and add to its mass.

    Returns
    -------
    Path
        ``out_path``.  :func:`mount_arm_report` also says what was held,
        and which joints were made revolute.

    Warns
    -----
    UserWarning
        For each mesh the policy refuses (replaced by a sphere; once for all
        meshes of a package that is not found), when kept meshes lie where
        ``ffspace play`` needs ``--mesh-dir`` to read them, and when a spatial
        servicer keeps a continuous arm joint (``continuous_as_revolute`` False).

    Raises
    ------
    UrdfError
        If the arm URDF does not validate, already has a floating or planar
        joint, has no movable joint (after ``fixed_joints``), names a joint
        to fix that it has no movable joint of, or uses a link or joint name the
        servicer adds (``world``, ``servicer_base``, ``servicer_float``,
        ``servicer_mount``).
    ChoiceError
        If ``base_kind`` is not ``"planar"`` or ``"spatial"``.
    ModelError
        If the base mass, inertia, size or mount pose is not physical, the
        output folder does not exist, ``out_path`` is the arm file itself, or
        the mounted servicer does not load (e.g. an arm joint leaving the
        plane of a planar base).
    """
    return mount_arm_report(
        arm_urdf, base_mass_kg, base_inertia_diag, mount_xyz, out_path=out_path, mount_rpy=mount_rpy,
        base_kind=base_kind, base_size=base_size, mesh_dirs=mesh_dirs, fixed_joints=fixed_joints,
        arm_joints=arm_joints, continuous_as_revolute=continuous_as_revolute, drop_rest=drop_rest,
        package_dirs=package_dirs, xacro_args=xacro_args, wheels=wheels, panel=panel,
    ).path


def mount_arm_report(
    arm_urdf: str | Path,
    base_mass_kg: float,
    base_inertia_diag: Sequence[float],
    mount_xyz: Sequence[float],
    *,
    out_path: str | Path,
    mount_rpy: Sequence[float] = (0.0, 0.0, 0.0),
    base_kind: str = "planar",
    base_size: Sequence[float] | None = None,
    mesh_dirs: Sequence[str | os.PathLike[str]] = (),
    fixed_joints: Sequence[str] | Mapping[str, float] = (),
    arm_joints: Sequence[str] | None = None,
    continuous_as_revolute: bool = False,
    drop_rest: bool = False,
    package_dirs: Sequence[str | os.PathLike[str]] = (),
    xacro_args: Mapping[str, str] | Sequence[str] = (),
    wheels: WheelSpec | None = None,
    panel: Panel | None = None,
) -> MountReport:
    """Write a servicer URDF as :func:`mount_arm` does, and say what was changed on the way.

    Parameters
    ----------
    arm_urdf, base_mass_kg, base_inertia_diag, mount_xyz, out_path, mount_rpy, base_kind, base_size, \
mesh_dirs, fixed_joints, arm_joints, continuous_as_revolute, drop_rest, package_dirs, xacro_args, wheels, panel
        As :func:`mount_arm`.

    Returns
    -------
    MountReport
        The file written, the joints held fixed, and the continuous joints
        made revolute (or left continuous).

    Warns
    -----
    UserWarning
        As :func:`mount_arm`.

    Raises
    ------
    UrdfError, ChoiceError, ModelError
        As :func:`mount_arm`.
    """
    arm_urdf = Path(arm_urdf)
    out_path = Path(out_path)
    if base_kind not in BASE_KINDS:
        raise ChoiceError("base kind", base_kind, BASE_KINDS)
    # before any work: never over the arm file itself, nor over a file ffspace did not write
    check_replaceable_file(out_path, MOUNT_MARK, inputs=(arm_urdf,), option="-o")
    with urdf_input(arm_urdf, xacro_args, package_dirs, mesh_dirs) as given:
        # nor over a file a xacro arm includes
        check_replaceable_file(out_path, MOUNT_MARK, inputs=given.files, option="-o")
        mounted = _mount_tree(given, base_mass_kg, base_inertia_diag, mount_xyz, out_path, mount_rpy, base_kind,
                              base_size, mesh_dirs, fixed_joints, arm_joints, continuous_as_revolute, drop_rest,
                              package_dirs)
        return _write_mounted(mounted, given, base_mass_kg, base_kind, out_path, wheels, panel)


def _mount_tree(
    given: UrdfInput,
    base_mass_kg: float,
    base_inertia_diag: Sequence[float],
    mount_xyz: Sequence[float],
    out_path: Path,
    mount_rpy: Sequence[float],
    base_kind: str,
    base_size: Sequence[float] | None,
    mesh_dirs: Sequence[str | os.PathLike[str]],
    fixed_joints: Sequence[str] | Mapping[str, float],
    arm_joints: Sequence[str] | None,
    continuous_as_revolute: bool,
    drop_rest: bool,
    package_dirs: Sequence[str | os.PathLike[str]],
) -> "_Mounted":
    """The arm of ``given`` (the arm file, or its xacro expansion) on the bus, as a tree not yet written."""
    arm_urdf = given.source
    inertia_diag = _vector("base inertia", base_inertia_diag, 3)
    _check_base_body(float(base_mass_kg), inertia_diag)
    xyz = _vector("mount xyz", mount_xyz, 3)
    rpy = _vector("mount rpy", mount_rpy, 3)
    if base_size is None:
        size = _equivalent_box(float(base_mass_kg), inertia_diag)
    else:
        size = _vector("base size", base_size, 3)
        if np.any(size <= 0.0):
            raise ModelError(f"servicer base size {size.tolist()} m: every side must be positive")

    # structure now; physics once it is known which links the held joints weld to the base
    stuck: dict[str, float] = {}  # joints whose limits leave one position (Centauro's wheels)
    tree = _parse_tree(given.path, stuck=stuck)
    for joint in tree.joints:
        if joint.type in ("planar", "floating"):
            raise UrdfError(
                arm_urdf,
                f"joint {joint.name!r}",
                f"the arm already has its own {joint.type} joint; mount a fixed-base arm, "
                "or load this file directly as a servicer",
            )
    movable = [joint.name for joint in tree.joints if joint.type != "fixed"]
    held = dict(fixed_joints) if isinstance(fixed_joints, Mapping) else {name: 0.0 for name in fixed_joints}
    for name in held:
        if name not in movable:
            raise UrdfError(arm_urdf, f"joint {name!r}",
                            f"no movable joint of that name to hold fixed; movable joints: {', '.join(movable)}")
        if not math.isfinite(held[name]):
            raise UrdfError(arm_urdf, f"joint {name!r}", f"cannot be held at {held[name]!r}")
    if arm_joints is not None:
        for name in arm_joints:
            if name not in movable:
                raise UrdfError(arm_urdf, f"joint {name!r}",
                                f"no movable joint of that name to keep; movable joints: {', '.join(movable)}")
            if name in held:
                raise UrdfError(arm_urdf, f"joint {name!r}", "both kept (arm joint) and held fixed")
            if name in stuck:
                raise UrdfError(arm_urdf, f"joint {name!r}",
                                f"limit lower = upper = {stuck[name]:g}: the joint cannot move, so it cannot "
                                "be an arm joint")
    auto = {name: value for name, value in stuck.items() if name not in held}
    held.update(auto)
    if arm_joints is not None:
        held.update({name: 0.0 for name in movable if name not in arm_joints and name not in held})
    if not set(movable) - set(held):
        why = f" (joints whose limits leave one position: {', '.join(map(repr, auto))})" if auto else ""
        raise UrdfError(arm_urdf, "<robot>", f"no movable joint: there is no arm to mount{why}")
    dropped = _rest_of_robot(tree, set(movable) - set(held)) if drop_rest else set()
    child_of = {joint.name: joint.child for joint in tree.joints}
    kept_auto = {name: value for name, value in auto.items() if child_of[name] not in dropped}
    if kept_auto:
        warnings.warn(f"{arm_urdf}: joint(s) whose limits leave one position (lower = upper), held fixed there: "
                      + ", ".join(f"{name!r} at {value:g}" for name, value in kept_auto.items()), stacklevel=4)
    _warn_no_effort(tree, [name for name in movable if name not in held and child_of[name] not in dropped])
    rigid = _rigid_links(tree, set(held))
    repairs = _check_physics(tree, frozenset(rigid), frozenset(held))
    repairs = {name: tensor for name, tensor in repairs.items() if name not in dropped}
    _warn_unknown_elements(tree)
    _load_yourdfpy(tree.path)

    # A massless root link called "world" stands for the ground: it becomes
    # the servicer base rather than a second "world".
    root_inertial = tree.inertials[tree.root_link]
    drop_root = tree.root_link == ROOT_LINK and (
        root_inertial is None or root_inertial.is_massless_frame
    )
    taken_links = set(tree.link_names) - ({ROOT_LINK} if drop_root else set())
    for name in (ROOT_LINK, BASE_LINK):
        if name in taken_links:
            raise UrdfError(
                arm_urdf,
                f"link {name!r}",
                f"the name is used by the mounted servicer ({ROOT_LINK!r}, {BASE_LINK!r}); "
                "rename the arm's link",
            )
    joint_names = {joint.name for joint in tree.joints}
    for name in (BASE_JOINT, MOUNT_JOINT):
        if name in joint_names:
            raise UrdfError(
                arm_urdf,
                f"joint {name!r}",
                f"the name is used by the mounted servicer ({BASE_JOINT!r}, {MOUNT_JOINT!r}); "
                "rename the arm's joint",
            )

    out_dir = out_path.parent if str(out_path.parent) else Path(".")
    if not out_dir.is_dir():
        raise ModelError(f"{out_path}: the output folder {str(out_dir)!r} does not exist")

    robot = _servicer_tree(
        tree, drop_root, xyz, rpy, base_kind, float(base_mass_kg), inertia_diag, size
    )
    _drop_links(robot, dropped)
    _hold_fixed(robot, held)
    _repair_inertias(robot, repairs, tree, arm_urdf)
    revolute = _continuous_to_revolute(robot) if continuous_as_revolute else {}
    continuous = tuple(j.get("name", "") for j in robot.iter("joint") if j.get("type") == "continuous")
    if continuous and base_kind == "spatial":
        warnings.warn(
            f"{arm_urdf}: continuous arm joint(s) {', '.join(map(repr, continuous))}: ffspace solve refuses "
            "continuous joints on a spatial base; mount again with --continuous-as-revolute "
            "(mount_arm(..., continuous_as_revolute=True)) to write them as revolute, with the URDF's "
            "<limit lower/upper> or [-2 pi, 2 pi]", stacklevel=4)
    _rewrite_mesh_paths(robot, arm_urdf, out_dir, mesh_dirs, package_dirs)
    order = [j.name for j in tree.joints]
    report = MountReport(
        path=out_path,
        held_joints={name: float(held[name]) for name in order if name in held},
        revolute_from_continuous=revolute,
        continuous_joints=continuous,
        dropped_links=tuple(name for name in tree.link_names if name in dropped),
        dropped_mass_kg=float(sum(inertial.mass_kg for inertial in (tree.inertials[name] for name in dropped)
                                  if inertial is not None)),
    )
    return _Mounted(robot, report, xyz, rpy, drop_root, tree.root_link)


@dataclass
class _Mounted:
    """One arm on the bus, as a URDF tree not yet written (:func:`_mount_tree`)."""

    robot: ET.Element
    report: MountReport
    xyz: np.ndarray
    rpy: np.ndarray
    root_dropped: bool  # the arm's massless "world" root became the bus: its joints hang from it
    root_link: str


def _write_mounted(mounted: _Mounted, given: UrdfInput, base_mass_kg: float, base_kind: str, out_path: Path,
                   wheels: WheelSpec | None = None, panel: Panel | None = None) -> MountReport:
    """Write the mounted tree of :func:`_mount_tree` (with the panel and the wheels) to ``out_path``."""
    arm_urdf = given.source
    robot, xyz, rpy, revolute = mounted.robot, mounted.xyz, mounted.rpy, mounted.report.revolute_from_continuous
    out_dir = out_path.parent if str(out_path.parent) else Path(".")
    if panel is not None:
        panel.add_to(next(link for link in robot.iter("link") if link.get("name") == BASE_LINK))
    if wheels is not None:  # after the arm: the wheels' continuous joints are not the arm's
        add_wheels(robot, BASE_LINK, wheels, base_kind)
    ET.indent(robot, space="  ")
    text = ET.tostring(robot, encoding="unicode")
    header = (
        '<?xml version="1.0"?>\n'
        f"<!-- {MOUNT_MARK.decode()}: arm {arm_urdf.name} on a {base_kind} base "
        f"({_num(base_mass_kg)} kg), mounted at xyz {_triple(xyz)} rpy {_triple(rpy)} "
        "from the base CM. -->\n"
    )
    if revolute:
        # "--" may not appear inside an XML comment; joint names come from the arm file
        listed = ", ".join(f"{name} [{lo:g}, {hi:g}] rad" for name, (lo, hi, _) in revolute.items())
        header += f"<!-- Continuous joints written as revolute: {listed.replace('--', '- -')}. -->\n"
    _write_checked(out_path, out_dir, header + text + "\n")
    return mounted.report


def _warn_no_effort(tree: _Tree, arm: list[str]) -> None:
    """Warn, once, about arm joints without a positive effort limit: a problem file must bound their torques."""
    # ffspace solve takes a joint's torque bound from [bounds] torque, else from the URDF's
    # <limit effort>; a file with effort="0" everywhere (rtb-data's, some exporters') mounts
    # fine and only fails at the solve, one joint per run before it said them all
    elements = {elem.get("name"): elem for elem in tree.root.findall("joint")}
    unbounded = []
    for name in arm:
        limit = elements[name].find("limit")
        try:
            effort = float(limit.get("effort", "0")) if limit is not None else 0.0
        except ValueError:  # _parse_tree refused it already; no second message here
            continue
        if not effort > 0.0:
            unbounded.append(name)
    if not unbounded:
        return
    which = (f"every arm joint ({len(arm)})" if len(unbounded) == len(arm)
             else f"{len(unbounded)} of the {len(arm)} arm joints ({', '.join(map(repr, unbounded))})")
    warnings.warn(f"{tree.path}: the effort limit of {which} is zero or absent: a problem file for this servicer "
                  "needs [bounds] torque (torque = N for every joint, N m, or torque = {joint = N, ...})",
                  stacklevel=5)


def _rest_of_robot(tree: _Tree, arm: set[str]) -> set[str]:
    """The links neither on the way from the root to an arm joint nor below one (``drop_rest``)."""
    keep: set[str] = set()
    for joint in tree.joints:
        if joint.name not in arm:
            continue
        link = joint.parent  # the way up to the root
        while link not in keep:
            keep.add(link)
            if link not in tree.joint_of_child:
                break
            link = tree.joint_of_child[link].parent
        stack = [joint.child]  # what the arm joint carries
        while stack:
            link = stack.pop()
            keep.add(link)
            stack.extend(j.child for j in tree.children.get(link, []))
    return set(tree.link_names) - keep


def _drop_links(robot: ET.Element, dropped: set[str]) -> None:
    """Remove the links ``dropped``, the joints that carry them, and what refers to those from the written tree.

    A kept joint that mimics a dropped one loses its ``<mimic>``; a ``<transmission>`` of a
    dropped joint and a ``<gazebo reference>`` to a dropped link or joint go.
    """
    gone = set(dropped)
    for elem in list(robot):
        child = elem.find("child")
        if (elem.tag == "link" and elem.get("name") in dropped) or \
                (elem.tag == "joint" and child is not None and child.get("link") in dropped):
            if elem.tag == "joint":
                gone.add(elem.get("name", ""))
            robot.remove(elem)
    for elem in list(robot):
        if elem.tag == "joint":
            mimic = elem.find("mimic")
            if mimic is not None and mimic.get("joint") in gone:
                elem.remove(mimic)
        elif elem.tag == "transmission" and any(j.get("name") in gone for j in elem.findall("joint")):
            robot.remove(elem)
        elif elem.tag == "gazebo" and elem.get("reference") in gone:
            robot.remove(elem)


def _rigid_links(tree: _Tree, held: set[str]) -> set[str]:
    """The arm's links welded to its root link through fixed and held joints."""
    rigid, stack = {tree.root_link}, [tree.root_link]
    while stack:
        for joint in tree.children.get(stack.pop(), []):
            if joint.type == "fixed" or joint.name in held:
                rigid.add(joint.child)
                stack.append(joint.child)
    return rigid


def _repair_inertias(robot: ET.Element, repairs: dict[str, np.ndarray], tree: _Tree, arm_urdf: Path) -> None:
    """Write the nearest physical inertia for each rigid-base link whose own is not a body's, and say so.

    Such a link (TIAGo's 1 mg antenna links, PR2's head sensor mounts) moves with the bus, so
    only the rigid base's total inertia matters; refusing the whole robot for it helps nobody.
    """
    for name, tensor in repairs.items():
        link = next(elem for elem in robot.iter("link") if elem.get("name") == name)
        inertia = link.find("inertial/inertia")
        inertial = tree.inertials[name]
        # only a link with a mass is repaired, and it has its <inertia> (the parser checked)
        assert inertia is not None and inertial is not None
        before = inertial.inertia
        for key, (i, j) in {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2),
                            "izz": (2, 2)}.items():
            inertia.set(key, f"{tensor[i, j]:.9g}")
        moments = np.linalg.eigvalsh(before)
        warnings.warn(
            f"{arm_urdf}: link {name!r} (mass {inertial.mass_kg:g} kg): its inertia "
            f"(principal moments {', '.join(f'{m:.3g}' for m in moments)} kg m^2) is not a rigid body's; "
            f"it is welded to the servicer base here, so it is written with the nearest physical one "
            f"(principal moments {', '.join(f'{m:.3g}' for m in np.linalg.eigvalsh(tensor))} kg m^2, a change "
            f"of {np.abs(tensor - before).max():.2g} kg m^2); fix the URDF to silence this", stacklevel=4)


def _servicer_tree(
    tree, drop_root, xyz, rpy, base_kind, mass_kg, inertia_diag, size
) -> ET.Element:
    robot = ET.Element("robot", name=f"{tree.robot_name or 'arm'}_servicer")
    robot.append(ET.Element("link", name=ROOT_LINK))
    robot.append(_base_link_element(mass_kg, inertia_diag, size))
    robot.append(
        _joint_element(
            BASE_JOINT, _URDF_BASE_JOINT[base_kind], ROOT_LINK, BASE_LINK, np.zeros(3), np.zeros(3)
        )
    )
    if not drop_root:
        robot.append(_joint_element(MOUNT_JOINT, "fixed", BASE_LINK, tree.root_link, xyz, rpy))
    for elem in tree.root:
        if elem.tag == "link" and drop_root and elem.get("name") == ROOT_LINK:
            continue
        elem = copy.deepcopy(elem)
        if elem.tag == "joint" and drop_root:
            parent = elem.find("parent")
            if parent is not None and parent.get("link") == ROOT_LINK:
                parent.set("link", BASE_LINK)
                _rehang(elem, xyz, rpy)
        robot.append(elem)
    return robot


def _rehang(joint: ET.Element, mount_xyz: np.ndarray, mount_rpy: np.ndarray) -> None:
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    own_xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    own_rpy = np.array([float(v) for v in origin.get("rpy", "0 0 0").split()])
    new_xyz, new_rpy = _compose(mount_xyz, mount_rpy, own_xyz, own_rpy)
    origin.set("xyz", _triple(new_xyz))
    origin.set("rpy", _triple(new_rpy))


def _write_checked(out_path: Path, out_dir: Path, text: str) -> None:
    # Loaded from its temporary file next to the target, so relative mesh paths
    # resolve exactly as they will for the real file; renamed only if it loads.
    def check(tmp_path: Path) -> None:
        try:
            # Its warnings would name the temporary file; the caller's load of
            # the real file gives them again, with the name the user knows.
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                load_servicer(tmp_path)
        except FFSpaceError as exc:
            message = str(exc).replace(str(tmp_path), str(out_path))
            raise ModelError(f"{out_path} not written: the mounted servicer would not load: {message}") from None

    try:
        atomic_write_text(out_dir / out_path.name, lambda stream: stream.write(text), check=check,
                          suffix=".tmp.urdf")
    except OSError as exc:
        raise ModelError(f"{out_path}: cannot write the servicer URDF: "
                         f"{exc.strerror or exc}") from None
