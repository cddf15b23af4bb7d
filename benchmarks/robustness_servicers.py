"""Robustness benchmark: generated servicers under every objective (issue 19, item 2).

Servicers nobody tuned ffspace for, drawn from a fixed seed (``numpy.random.default_rng(seed)``):

* **planar** servicers with 2, 3, 4, 5 and 4 links (``p<links>-s<i>``): a URDF written as text
  with a massless ``world`` root and a ``planar`` joint to a box-shaped base (as
  ``benchmarks/problems/planar_3link.urdf``), revolute-z links of 0.3-1.2 m and 1-30 kg, centres
  of mass off the link axis, inertia tensors of solid boxes turned about z (so ``ixy != 0``);
* **spatial** servicers with 6, 7, 6, 7 and 7 joints (``s<joints>-s<i>``): a fixed-base arm URDF
  written as text (revolute joints about z-y-y-z-y-z(-y), links of 0.1-0.6 m and 0.5-15 kg,
  centres of mass off the axis, full inertia tensors of solid boxes in random orientations),
  mounted on a 6-DoF base with ``ffspace mount ARM.urdf --base-mass ... --base-inertia ...
  --base-size ... --mount-xyz ... --spatial -o SERVICER.urdf``.

Base masses are 100-2000 kg (at least five times the arm), with the inertia of a uniform box
of 0.8-2.5 m sides; joint limits 1.5-3 rad either side of zero contain both configurations.
Effort limits are motor ratings: ``g * sum_k m_k d_k`` over the links a joint carries, ``d_k``
its lever in the straight arm and ``g`` = 1-3 m/s^2 drawn per servicer.  The manoeuvre time
follows from them: along the straight joint-space path with a cubic rest-to-rest profile (the
optimiser's own first guess) the free-floating inverse dynamics give each joint's peak torque,
which scales as ``1/tf^2``; ``tf`` is 1-1.6 times the time at which the busiest joint needs a
third of its rating (2-12 s), so every motion is feasible with a wide margin.

Each servicer gets one problem file per objective class (TOML, documented keys only, no
``[solver]`` table: what a new user writes).  What each minimises (README, "Objectives"):

==================  =======================================  =====================================
label               problem file                             what is minimised
==================  =======================================  =====================================
``effort``          ``name = "effort"``                      joint effort, integral of tau^T tau
``base_com``        ``name = "base_com"``                    the moment of the arm on the base
                                                             about the base CM (its angular
                                                             acceleration); ffspace adds a 5 %
                                                             effort term (singular objective)
``attitude``        ``name = "attitude"``                    the squared base angular rate (5 %
                                                             effort added as for base_com)
``attfinal_effort`` ``"attitude_final + 0.05*effort"``,      the base rotation at tf plus 5 % as
                    ``normalise = true``                     much effort (each term divided by
                                                             its value at the least-effort motion)
``constrained``     ``name = "effort"``, ``[constraints]``   least effort under the rotation
                    ``attitude_final_max``, ``attitude_max`` accepted (docs/how-to/least-disturbance.md, "State the
                                                             rotation you accept"): at tf 0.8 of
                                                             the straight path's (at least 0.1
                                                             deg), on the way 1.25 times that or
                                                             1.1 of the path's peak if larger
``free_tf``         ``tf = [0.5 tf, 1.5 tf]``,               manoeuvre time plus 10 % as much
                    ``"time + 0.1*effort"``, normalised      effort (at the least-effort motion)
``pose``            ``name = "effort"``, ``[target]``        least effort to an end-effector
                    (planar ``ee_position = [x, y]``;        target, final joints free; the
                    spatial ``ee_position``, ``ee_rpy``)     target is the pose the final joints
                                                             reach with the system CM kept where
                                                             it starts
==================  =======================================  =====================================

Every case is one ``ffspace solve FILE --out DIR --no-plots`` process, run one at a time and
killed after ``--timeout`` seconds; the row comes from ``DIR/solution.json``: ``status``
(``optimal`` = converged and verified by re-simulation), ``objective``, meshes solved, LG
points of the final mesh, ``timing.build_s + timing.solve_s``, and ``reason`` / ``advice`` when
not optimal.  The paper's problem (``problems/crain_ulrich.toml``) is solved in the same run,
three times as a first solve and three times compiled already; each case's build + solve is
given as a ratio to the median first solve.  The solves use an empty ``FFSPACE_CACHE_DIR`` of
the run's own (each paper first solve one of its own), so every case is a first solve, as
for a user who just wrote it (its node functions are compiled while it runs, for later runs),
whatever earlier runs left in the environment's cache.

Run from the repository root::

    python benchmarks/robustness_servicers.py [--seed 0] [--cases 'p3-*,s6-*-pose'] [--timeout 120]
        [--json rows.json] [--subset] [--list] [--keep DIR] [--check] [--follow-advice]

``--follow-advice`` tests the advice (issue 19, item 4): each case that is not optimal and whose
printed advice names an objective to write instead is solved again with that objective
(:func:`advised_problem`), and its row printed as ``CASE-advised``.

``--subset`` runs :data:`SUBSET` (six quick cases, for CI); ``--list`` prints the cases without
writing or running anything; ``--keep DIR`` is where the servicers, problem files and results
go (default: a new folder under ``benchmarks/out/``, which git ignores); ``--check`` runs
``ffspace check`` on every generated servicer URDF first.  In Python, :func:`generate_cases`
writes the files and returns the :class:`Case` list; :func:`run_case` runs one.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ffspace.sweep._toml import dumps as toml_dumps

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "out"
PAPER_PROBLEM = ROOT / "problems" / "crain_ulrich.toml"

#: Links of the planar servicers and joints of the spatial ones, in servicer order: fixed, so
#: that case names (and :data:`SUBSET`) do not depend on the seed.
PLANAR_LINKS = (2, 3, 4, 5, 4)
SPATIAL_JOINTS = (6, 7, 6, 7, 7)
#: Joint axes of the spatial arms (the first six, or all seven).
SPATIAL_AXES = "zyyzyzy"
#: Objective class (the last part of a case name) -> the problem file's [objective] name.
OBJECTIVE_NAMES = {"effort": "effort", "base_com": "base_com", "attitude": "attitude",
                   "attfinal_effort": "attitude_final + 0.05*effort", "constrained": "effort",
                   "free_tf": "time + 0.1*effort", "pose": "effort"}
OBJECTIVES = tuple(OBJECTIVE_NAMES)
#: Six cases of a few seconds each, one per kind of problem (for CI).
SUBSET = ("p2-s0-effort", "p3-s1-base_com", "p4-s2-constrained", "p2-s0-free_tf", "s6-s5-effort",
          "s6-s5-pose")

#: The busiest joint needs at most this fraction of its rating along the first-guess path.
TORQUE_FRACTION = 1.0 / 3.0
TF_RANGE_S = (2.0, 12.0)
#: The constrained case accepts this fraction of the straight path's final rotation ...
ATTITUDE_FINAL_FRACTION = 0.8
#: ... but not less than this (rad): on a light arm 0.8 of a tiny rotation would test the
#: solver's precision rather than the servicer (tight bounds: bench_tight_bound.py) ...
ATTITUDE_FLOOR_RAD = math.radians(0.1)
#: ... and stays below the 0.5 rad at which ffspace asks "did you mean degrees?".
ATTITUDE_CAP_RAD = 0.45
#: End-effector frame of every generated arm (a name ffspace's default rule also picks).
EE_LINK = "end_effector"


@dataclass(frozen=True)
class Body:
    """A rigid body: mass (kg), centre of mass (m) and inertia about it (kg m^2) in its link frame."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]
    size: tuple[float, float, float]


@dataclass(frozen=True)
class Joint:
    """A revolute joint: origin in the parent link frame (m), axis, limits (rad) and effort rating (N m)."""

    name: str
    origin: tuple[float, float, float]
    axis: str
    lower: float
    upper: float
    effort: float


@dataclass(frozen=True)
class Servicer:
    """One generated servicer and the rest-to-rest manoeuvre its problem files share.

    ``links[k]`` hangs from ``joints[k]``; ``root`` is the arm's own root link (spatial arms
    only), ``ee_origin`` the end-effector frame in the last link.  ``tf_slack`` multiplies the
    shortest manoeuvre time the effort ratings allow.
    """

    name: str
    kind: str
    index: int
    base: Body
    mount_xyz: tuple[float, float, float]
    root: Body | None
    joints: tuple[Joint, ...]
    links: tuple[Body, ...]
    ee_origin: tuple[float, float, float]
    q0: tuple[float, ...]
    qf: tuple[float, ...]
    tf_slack: float


@dataclass(frozen=True)
class Case:
    """A benchmark case: one servicer under one objective class, as a problem file."""

    name: str
    kind: str
    servicer: str
    objective: str
    problem: Path
    urdf: Path


# --------------------------------------------------------------------------- drawing


def _box_moments(mass: float, size: tuple[float, float, float]) -> np.ndarray:
    """Principal moments of a uniform box: physical (positive, triangle inequality) by construction."""
    a, b, c = size
    return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _body(mass: float, com: np.ndarray, size: tuple[float, float, float], rotation: np.ndarray) -> Body:
    inertia = rotation @ np.diag(_box_moments(mass, size)) @ rotation.T
    inertia = 0.5 * (inertia + inertia.T)
    return Body(float(mass), tuple(float(x) for x in com), tuple(tuple(float(x) for x in row) for row in inertia),
                size)


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _base(rng: np.random.Generator, arm_mass: float) -> Body:
    # a bus at least five times the arm: heavier arms on light buses are a different robot
    mass = _log_uniform(rng, max(100.0, 5.0 * arm_mass), 2000.0)
    size = tuple(float(round(x, 3)) for x in rng.uniform(0.8, 2.5, 3))
    return _body(round(mass, 1), np.zeros(3), size, np.eye(3))


def _ratings(joint_origins: list[np.ndarray], coms: list[np.ndarray], masses: list[float], g: float) -> list[float]:
    """Effort rating of each joint: ``g`` times the first moment of the links it carries, straight arm."""
    ratings = []
    for j, origin in enumerate(joint_origins):
        moment = sum(m * float(np.linalg.norm(c - origin)) for m, c in zip(masses[j:], coms[j:]))
        ratings.append(float(f"{max(g * moment, 0.5):.2g}"))
    return ratings


def _limits_and_configurations(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                          np.ndarray]:
    lower = rng.uniform(-3.0, -1.5, n)
    upper = rng.uniform(1.5, 3.0, n)
    q0 = rng.uniform(lower + 0.3, upper - 0.3)
    qf = np.clip(q0 + rng.uniform(-1.0, 1.0, n), lower + 0.2, upper - 0.2)
    return np.round(lower, 3), np.round(upper, 3), np.round(q0, 4), np.round(qf, 4)


def _draw_planar(rng: np.random.Generator, index: int, n: int) -> Servicer:
    lengths = rng.uniform(0.3, 1.2, n)
    masses = [round(_log_uniform(rng, 1.0, 30.0), 2) for _ in range(n)]
    links, coms_world, origins_world = [], [], []
    offsets_y = np.r_[rng.uniform(-0.2, 0.2), rng.uniform(-0.05, 0.05, n - 1)]
    base = _base(rng, sum(masses))
    origin = np.array([base.size[0] / 2.0, offsets_y[0], 0.0])
    for k in range(n):
        com = np.array([rng.uniform(0.3, 0.7) * lengths[k], rng.uniform(-0.03, 0.03), 0.0])
        width = rng.uniform(0.05, 0.15)
        # turned about z only: ixy != 0, while ixz = iyz = 0 keeps the body's motion in the plane
        links.append(_body(masses[k], np.round(com, 4), (float(lengths[k]), width, width),
                           _rot_z(rng.uniform(-0.4, 0.4))))
        origins_world.append(origin.copy())
        coms_world.append(origin + com)
        if k + 1 < n:
            origin = origin + np.array([lengths[k], offsets_y[k + 1], 0.0])
    ratings = _ratings(origins_world, coms_world, masses, rng.uniform(1.0, 3.0))
    lower, upper, q0, qf = _limits_and_configurations(rng, n)
    joint_origins = [(base.size[0] / 2.0, float(offsets_y[0]), 0.0)] + [
        (float(lengths[k]), float(offsets_y[k + 1]), 0.0) for k in range(n - 1)]
    joints = tuple(Joint(f"joint{k + 1}", tuple(round(x, 4) for x in joint_origins[k]), "z", float(lower[k]),
                         float(upper[k]), ratings[k]) for k in range(n))
    return Servicer(f"p{n}-s{index}", "planar", index, base, joint_origins[0], None, joints, tuple(links),
                    (round(float(lengths[-1]), 4), 0.0, 0.0), tuple(q0), tuple(qf), float(rng.uniform(1.0, 1.6)))


def _draw_spatial(rng: np.random.Generator, index: int, n: int) -> Servicer:
    axes = SPATIAL_AXES[:n]
    lengths = rng.uniform(0.1, 0.6, n)
    masses = [round(_log_uniform(rng, 0.5, 15.0), 2) for _ in range(n)]
    root_height = rng.uniform(0.05, 0.2)
    root = _body(round(rng.uniform(0.5, 3.0), 2), np.array([0.0, 0.0, root_height / 2.0]),
                 (0.15, 0.15, float(root_height)), np.eye(3))
    # joint k+1 sits at the far end of link k, with a lateral offset (as the UR's shoulder and elbow)
    origins = [np.array([0.0, 0.0, root_height])] + [
        np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.15, 0.15), lengths[k]]) for k in range(n - 1)]
    ee_origin = np.array([0.0, 0.0, lengths[-1]])
    links, coms_world, origins_world, position = [], [], [], np.zeros(3)
    for k in range(n):
        position = position + origins[k]
        tip = origins[k + 1] if k + 1 < n else ee_origin
        com = rng.uniform(0.3, 0.7) * tip + np.r_[rng.uniform(-0.03, 0.03, 2), 0.0]
        width = rng.uniform(0.05, 0.15)
        links.append(_body(masses[k], np.round(com, 4), (width, width, float(lengths[k])), _rotation(rng)))
        origins_world.append(position.copy())
        coms_world.append(position + com)
    ratings = _ratings(origins_world, coms_world, masses, rng.uniform(1.0, 3.0))
    lower, upper, q0, qf = _limits_and_configurations(rng, n)
    joints = tuple(Joint(f"joint{k + 1}", tuple(round(float(x), 4) for x in origins[k]), axes[k], float(lower[k]),
                         float(upper[k]), ratings[k]) for k in range(n))
    base = _base(rng, sum(masses) + root.mass)
    mount = (round(rng.uniform(-0.2, 0.2) * base.size[0], 3), round(rng.uniform(-0.2, 0.2) * base.size[1], 3),
             base.size[2] / 2.0)
    return Servicer(f"s{n}-s{index}", "spatial", index, base, mount, root, joints, tuple(links),
                    tuple(round(float(x), 4) for x in ee_origin), tuple(q0), tuple(qf), float(rng.uniform(1.0, 1.6)))


def draw_servicers(seed: int = 0) -> list[Servicer]:
    """The servicers of a seed: the planar ones of :data:`PLANAR_LINKS`, then the spatial ones.

    Parameters
    ----------
    seed
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    list of Servicer
        Numbered 0, 1, ... in that order (the ``s<i>`` of the names).
    """
    rng = np.random.default_rng(seed)
    out = [_draw_planar(rng, i, n) for i, n in enumerate(PLANAR_LINKS)]
    out += [_draw_spatial(rng, len(PLANAR_LINKS) + i, n) for i, n in enumerate(SPATIAL_JOINTS)]
    return out


# --------------------------------------------------------------------------- URDF text


def _xyz(values) -> str:
    return " ".join(f"{float(x):.6g}" for x in values)


def _inertial(body: Body) -> str:
    i = body.inertia
    return (f'    <inertial>\n      <origin xyz="{_xyz(body.com)}" rpy="0 0 0"/>\n'
            f'      <mass value="{body.mass:.6g}"/>\n'
            f'      <inertia ixx="{i[0][0]:.12g}" ixy="{i[0][1]:.12g}" ixz="{i[0][2]:.12g}" '
            f'iyy="{i[1][1]:.12g}" iyz="{i[1][2]:.12g}" izz="{i[2][2]:.12g}"/>\n    </inertial>\n')


def _link(name: str, body: Body, visual: str) -> str:
    return f'  <link name="{name}">\n{_inertial(body)}{visual}  </link>\n'


def _cylinder(length: float, radius: float, along: str) -> str:
    origin, rpy = ((f"{length / 2:.6g} 0 0", "0 1.5707963267948966 0") if along == "x"
                   else (f"0 0 {length / 2:.6g}", "0 0 0"))
    return (f'    <visual>\n      <origin xyz="{origin}" rpy="{rpy}"/>\n      <geometry>\n'
            f'        <cylinder radius="{radius:.4g}" length="{length:.6g}"/>\n      </geometry>\n    </visual>\n')


def _revolute(joint: Joint, parent: str, child: str) -> str:
    axis = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}[joint.axis]
    return (f'  <joint name="{joint.name}" type="revolute">\n    <parent link="{parent}"/>\n'
            f'    <child link="{child}"/>\n    <origin xyz="{_xyz(joint.origin)}" rpy="0 0 0"/>\n'
            f'    <axis xyz="{axis}"/>\n'
            f'    <limit lower="{joint.lower:.6g}" upper="{joint.upper:.6g}" effort="{joint.effort:.6g}" '
            f'velocity="3.0"/>\n  </joint>\n')


def _arm_chain(servicer: Servicer, first_parent: str, along: str) -> str:
    text, parent = "", first_parent
    for k, (joint, body) in enumerate(zip(servicer.joints, servicer.links)):
        child = f"link{k + 1}"
        length = body.size[0] if along == "x" else body.size[2]
        text += _revolute(joint, parent, child)
        text += _link(child, body, _cylinder(length, body.size[1] / 2.0, along))
        parent = child
    return (text + f'  <joint name="ee_fixed" type="fixed">\n    <parent link="{parent}"/>\n'
            f'    <child link="{EE_LINK}"/>\n    <origin xyz="{_xyz(servicer.ee_origin)}" rpy="0 0 0"/>\n'
            f'  </joint>\n  <link name="{EE_LINK}"/>\n')


def planar_urdf(servicer: Servicer, seed: int) -> str:
    """The planar servicer's URDF: a massless ``world`` root, a ``planar`` joint to the base, the arm.

    Parameters
    ----------
    servicer
        A planar servicer of :func:`draw_servicers`.
    seed
        The seed it was drawn with (named in the file's comment).

    Returns
    -------
    str
        The URDF text.
    """
    box = (f'    <visual>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n      <geometry>\n'
           f'        <box size="{_xyz(servicer.base.size)}"/>\n      </geometry>\n    </visual>\n')
    return (f'<?xml version="1.0"?>\n<!-- {servicer.name}: generated by benchmarks/robustness_servicers.py '
            f'(seed {seed}); base {servicer.base.mass:g} kg, links '
            f'{", ".join(f"{b.mass:g}" for b in servicer.links)} kg -->\n'
            f'<robot name="{servicer.name}">\n  <link name="world"/>\n'
            f'  <joint name="base_float" type="planar">\n    <parent link="world"/>\n    <child link="base"/>\n'
            f'    <origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>\n  </joint>\n'
            + _link("base", servicer.base, box) + _arm_chain(servicer, "base", "x") + "</robot>\n")


def arm_urdf(servicer: Servicer, seed: int) -> str:
    """The spatial servicer's arm as a fixed-base URDF (root link ``arm_root``), for ``ffspace mount``.

    Parameters
    ----------
    servicer
        A spatial servicer of :func:`draw_servicers`.
    seed
        The seed it was drawn with (named in the file's comment).

    Returns
    -------
    str
        The URDF text.
    """
    assert servicer.root is not None
    return (f'<?xml version="1.0"?>\n<!-- {servicer.name} arm: generated by benchmarks/robustness_servicers.py '
            f'(seed {seed}); links {", ".join(f"{b.mass:g}" for b in servicer.links)} kg -->\n'
            f'<robot name="{servicer.name}_arm">\n'
            + _link("arm_root", servicer.root, _cylinder(servicer.root.size[2], 0.075, "z"))
            + _arm_chain(servicer, "arm_root", "z") + "</robot>\n")


def _run(cmd: list[str], timeout_s: float | None = None, **kw) -> subprocess.CompletedProcess:
    """``subprocess.run`` in its own process group; on timeout SIGTERM, then SIGKILL, to the whole group.

    (``ffspace solve`` forks helpers and compilers; killing only the parent would leave them.)  The
    ``TimeoutExpired`` raised carries what the process printed until then.
    """
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kw)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            out, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate()
        raise subprocess.TimeoutExpired(cmd, timeout_s, out, err) from None
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


FFSPACE = [sys.executable, "-m", "ffspace.cli"]


def _mount(servicer: Servicer, arm: Path, out: Path) -> None:
    base = servicer.base
    moments = np.diag(np.array(base.inertia))
    cmd = [*FFSPACE, "mount", str(arm), "--base-mass", f"{base.mass:g}",
           "--base-inertia", *(f"{x:.10g}" for x in moments), "--base-size", *(f"{x:g}" for x in base.size),
           "--mount-xyz", *(f"{x:g}" for x in servicer.mount_xyz), "--spatial", "-o", str(out)]
    proc = _run(cmd, cwd=ROOT)
    if proc.returncode:
        raise RuntimeError(f"ffspace mount failed for {servicer.name} (exit {proc.returncode}): "
                           f"{proc.stderr.strip()}")


# --------------------------------------------------------------------------- what the problem files need


@dataclass(frozen=True)
class Manoeuvre:
    """What the problem files of one servicer take from its dynamics.

    ``peak_torque_1s`` is each joint's peak along the first-guess path done in 1 s (it scales as
    ``1/tf^2``); ``attitude_final_rad`` / ``attitude_peak_rad`` the base rotation along that
    path (independent of its timing); ``target`` the end-effector pose of the final joints with
    the system CM where it starts (``ee_position``, and ``ee_rpy`` for a spatial base).
    """

    tf: float
    peak_torque_1s: tuple[float, ...]
    torque_bounds: dict[str, float] | None
    attitude_final_rad: float
    attitude_peak_rad: float
    ee_position: tuple[float, ...]
    ee_rpy: tuple[float, ...] | None


def _mass_matrix(pin, model, data, q: np.ndarray) -> np.ndarray:
    m = np.array(pin.crba(model, data, q))
    return np.triu(m) + np.triu(m, 1).T  # crba fills the upper triangle


def _attitude(kind: str, q: np.ndarray) -> float:
    if kind == "planar":
        return abs(math.atan2(q[3], q[2]))
    return 2.0 * math.acos(min(1.0, abs(float(q[6]))))


def manoeuvre(servicer: Servicer, urdf: Path, steps: int = 400) -> Manoeuvre:
    """The free-floating dynamics along the straight joint path of ``servicer``'s manoeuvre.

    The arm follows ``q0 + (qf - q0)(3 s^2 - 2 s^3)`` (rest to rest), the base what zero momentum
    makes it do (the base rows of ``M v`` vanish), integrated by the midpoint rule on the
    configuration group (``pinocchio.integrate``); the torques are those of the unactuated-base
    inverse dynamics.

    Parameters
    ----------
    servicer
        The servicer drawn.
    urdf
        Its servicer URDF (planar, or as ``ffspace mount`` wrote it).
    steps
        Integration steps.

    Returns
    -------
    Manoeuvre
        The time, torque bounds (None when the URDF's ratings suffice), rotations and target.
    """
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    nb = model.joints[1].nv
    arm_q = np.array([model.joints[j].idx_q for j in range(2, model.njoints)])
    q0, qf = np.array(servicer.q0), np.array(servicer.qf)
    delta = qf - q0

    def arm(s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return q0 + delta * (3 * s * s - 2 * s ** 3), delta * 6 * (s - s * s), delta * 6 * (1 - 2 * s)

    def base_velocity(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        m = _mass_matrix(pin, model, data, q)
        return -np.linalg.solve(m[:nb, :nb], m[:nb, nb:] @ qd)

    def at(q: np.ndarray, s: float) -> np.ndarray:
        q = q.copy()
        q[arm_q] = arm(s)[0]
        return q

    q = at(pin.neutral(model), 0.0)
    peaks = np.zeros(len(q0))
    att_peak = 0.0
    ds = 1.0 / steps
    for k in range(steps + 1):
        s = k * ds
        _, qd, qdd = arm(s)
        v = np.r_[base_velocity(q, qd), qd]
        m = _mass_matrix(pin, model, data, q)
        h = np.array(pin.nonLinearEffects(model, data, q, v))
        a_base = -np.linalg.solve(m[:nb, :nb], m[:nb, nb:] @ qdd + h[:nb])
        tau = m[nb:, :nb] @ a_base + m[nb:, nb:] @ qdd + h[nb:]
        peaks = np.maximum(peaks, np.abs(tau))
        att_peak = max(att_peak, _attitude(servicer.kind, q))
        if k == steps:
            break
        q_mid = at(pin.integrate(model, q, v * ds / 2), s + ds / 2)
        qd_mid = arm(s + ds / 2)[1]
        q = at(pin.integrate(model, q, np.r_[base_velocity(q_mid, qd_mid), qd_mid] * ds), s + ds)
    att_final = _attitude(servicer.kind, q)

    ratings = np.array([j.effort for j in servicer.joints])
    t_min = math.sqrt(float(np.max(peaks / (TORQUE_FRACTION * ratings))))
    tf = min(max(math.ceil(2.0 * servicer.tf_slack * t_min) / 2.0, TF_RANGE_S[0]), TF_RANGE_S[1])
    needed = peaks / tf ** 2 / TORQUE_FRACTION
    bounds = None
    if np.any(needed > ratings):  # only when tf hit its cap: then the file raises the bounds
        bounds = {j.name: _ceil2(max(r, n)) for j, r, n in zip(servicer.joints, ratings, needed)}

    # the target: final joints, base shifted so that the system CM stays where it starts
    q_start, q_end = at(pin.neutral(model), 0.0), at(pin.neutral(model), 1.0)
    shift = np.array(pin.centerOfMass(model, data, q_start)) - np.array(pin.centerOfMass(model, data, q_end))
    q_end[:2 if servicer.kind == "planar" else 3] += shift[:2 if servicer.kind == "planar" else 3]
    pin.framesForwardKinematics(model, data, q_end)
    placement = data.oMf[model.getFrameId(EE_LINK)]
    if servicer.kind == "planar":
        position, rpy = tuple(float(x) for x in placement.translation[:2]), None
    else:
        position = tuple(float(x) for x in placement.translation)
        rpy = tuple(float(x) for x in pin.rpy.matrixToRpy(placement.rotation))
    return Manoeuvre(tf, tuple(float(x) for x in peaks), bounds, att_final, att_peak, position, rpy)


# --------------------------------------------------------------------------- problem files


def _ceil2(x: float) -> float:
    """``x`` rounded up to two significant digits."""
    scale = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.ceil(x / scale) * scale


def _num(x: float) -> str:
    return repr(float(f"{x:.6g}"))


def _table(names, values) -> str:
    return "{ " + ", ".join(f"{n} = {_num(v)}" for n, v in zip(names, values)) + " }"


def problem_toml(servicer: Servicer, urdf_rel: str, objective: str, plan: Manoeuvre, seed: int) -> str:
    """The problem file of ``servicer`` under one objective class of :data:`OBJECTIVES`.

    Parameters
    ----------
    servicer
        The servicer.
    urdf_rel
        Its URDF, relative to the problem file's folder.
    objective
        One of :data:`OBJECTIVES`.
    plan
        What :func:`manoeuvre` found.
    seed
        The seed (named in the comment).

    Returns
    -------
    str
        TOML text, documented keys only and no ``[solver]`` table.
    """
    names = [j.name for j in servicer.joints]
    zeros = [0.0] * len(names)
    tf = plan.tf
    lines = [f"# {servicer.name}-{objective}: generated by benchmarks/robustness_servicers.py (seed {seed}).",
             f"# First-guess path (straight in joint space, cubic in time) in {tf:g} s: peak torques "
             + ", ".join(f"{p / tf ** 2:.3g}" for p in plan.peak_torque_1s) + " N m against ratings "
             + ", ".join(f"{j.effort:g}" for j in servicer.joints) + ";",
             f"# base rotation {math.degrees(plan.attitude_final_rad):.3f} deg at tf, "
             f"{math.degrees(plan.attitude_peak_rad):.3f} deg at most.", "",
             "[model]", f'urdf = "{urdf_rel}"', f'ee_frame = "{EE_LINK}"', "", "[time]", "t0 = 0.0"]
    if objective == "free_tf":
        lines.append(f"tf = [{_num(0.5 * tf)}, {_num(1.5 * tf)}]")
    else:
        lines.append(f"tf = {_num(tf)}")
    lines += ["", "[objective]", f'name = "{OBJECTIVE_NAMES[objective]}"']
    if objective in ("attfinal_effort", "free_tf"):
        lines.append("normalise = true")
    lines += ["", "[initial]", f"joints = {_table(names, servicer.q0)}", f"joint_rates = {_table(names, zeros)}",
              "", "[final]"]
    if objective != "pose":
        lines.append(f"joints = {_table(names, servicer.qf)}")
    lines.append(f"joint_rates = {_table(names, zeros)}")
    if objective == "pose":
        lines += ["", "[target]", "ee_position = [" + ", ".join(_num(x) for x in plan.ee_position) + "]"]
        if plan.ee_rpy is not None:
            lines.append("ee_rpy = [" + ", ".join(_num(x) for x in plan.ee_rpy) + "]")
    if plan.torque_bounds is not None:
        lines += ["", "[bounds]", f"torque = {_table(list(plan.torque_bounds), plan.torque_bounds.values())}"]
    if objective == "constrained":
        final_max = min(max(ATTITUDE_FINAL_FRACTION * plan.attitude_final_rad, ATTITUDE_FLOOR_RAD), ATTITUDE_CAP_RAD)
        path_max = min(max(1.25 * final_max, 1.1 * plan.attitude_peak_rad), ATTITUDE_CAP_RAD)
        lines += ["", "[constraints]", f"attitude_final_max = {_num(final_max)}",
                  f"attitude_max = {_num(max(path_max, final_max))}"]
    return "\n".join(lines) + "\n"


def generate_cases(seed: int = 0, out_dir: Path | None = None) -> list[Case]:
    """The benchmark's cases; with ``out_dir``, the servicer URDFs and problem files are written there.

    Parameters
    ----------
    seed
        Seed of the servicers (:func:`draw_servicers`).
    out_dir
        Folder for ``servicers/`` (URDFs; spatial arms are mounted with ``ffspace mount``) and
        ``problems/`` (one TOML per case).  ``None``: nothing is written, the paths are where
        the files would go under ``benchmarks/out/robustness_servicers``.

    Returns
    -------
    list of Case
        Every servicer under every objective of :data:`OBJECTIVES`, servicer by servicer.
    """
    base_dir = out_dir if out_dir is not None else OUT / "robustness_servicers"
    servicers_dir, problems_dir = base_dir / "servicers", base_dir / "problems"
    if out_dir is not None:
        servicers_dir.mkdir(parents=True, exist_ok=True)
        problems_dir.mkdir(parents=True, exist_ok=True)
    cases = []
    for servicer in draw_servicers(seed):
        urdf = servicers_dir / f"{servicer.name}.urdf"
        if out_dir is not None:
            if servicer.kind == "planar":
                urdf.write_text(planar_urdf(servicer, seed))
            else:
                arm = servicers_dir / f"{servicer.name}_arm.urdf"
                arm.write_text(arm_urdf(servicer, seed))
                _mount(servicer, arm, urdf)
            plan = manoeuvre(servicer, urdf)
        for objective in OBJECTIVES:
            name = f"{servicer.name}-{objective}"
            path = problems_dir / f"{name}.toml"
            if out_dir is not None:
                path.write_text(problem_toml(servicer, os.path.relpath(urdf, problems_dir), objective, plan, seed))
            cases.append(Case(name, servicer.kind, servicer.name, objective, path, urdf))
    return cases


# --------------------------------------------------------------------------- running


def solve_row(problem: Path, out: Path, timeout_s: float, env: dict[str, str] | None = None) -> dict:
    """One ``ffspace solve PROBLEM --out OUT --no-plots`` process; the numbers from its solution.json.

    Parameters
    ----------
    problem
        The problem file.
    out
        The results folder (replaced); its console output goes to ``OUT.log`` beside it.
    timeout_s
        Seconds before the process group is stopped (the row's status is then ``timeout``).
    env
        Extra environment of the process.

    Returns
    -------
    dict
        ``status``, ``verified``, ``objective``, ``objective_name``, ``meshes``, ``lg_points``,
        ``build_s``, ``solve_s``, ``build_solve_s``, ``process_s``, ``rc``, ``tf``,
        ``attitude_final_rad``, ``reason``, ``advice``.
    """
    cmd = [*FFSPACE, "solve", str(problem), "--out", str(out), "--no-plots"]
    wall_start = time.time()
    start = time.perf_counter()
    try:
        proc = _run(cmd, timeout_s, cwd=ROOT, env=dict(os.environ, **(env or {})))
        rc, log = proc.returncode, proc.stdout + proc.stderr
    except subprocess.TimeoutExpired as exc:
        rc, log = None, (exc.output or "") + (exc.stderr or "")
    row: dict = {"rc": rc, "process_s": time.perf_counter() - start}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_name(out.name + ".log").write_text(log)
    sol = out / "solution.json"
    # a results folder of an earlier run (--keep) must not stand in for this one's
    fresh = sol.exists() and sol.stat().st_mtime >= wall_start
    if rc is None:
        meshes = [line for line in log.splitlines() if line.startswith("mesh ")]
        row.update(status="timeout", advice=[], reason=f"stopped after {timeout_s:g} s"
                   + (f"; {len(meshes)} meshes solved, the last: {meshes[-1]}" if meshes else ""))
        return row
    if rc == 2 or not fresh or "Traceback" in log:
        tail = log.strip().splitlines()[-1] if log.strip() else ""
        row.update(status=f"exit {rc}" + (" (traceback)" if "Traceback" in log else ""), reason=tail, advice=[])
        return row
    rec = json.loads(sol.read_text())
    timing = rec.get("timing") or {}
    final = (rec.get("mesh") or {}).get("final") or {}
    build, solve = timing.get("build_s"), timing.get("solve_s")
    row.update({
        "status": rec.get("status"),
        "verified": rec.get("verified"),
        "objective": rec.get("objective"),
        "objective_name": rec.get("objective_name"),
        "meshes": (rec.get("mesh") or {}).get("iterations"),
        "lg_points": sum(final.get("degrees") or []) or None,
        "build_s": build,
        "solve_s": solve,
        "build_solve_s": None if build is None or solve is None else build + solve,
        "tf": rec.get("tf"),
        "attitude_final_rad": (rec.get("attitude") or {}).get("final_rad"),
        "reason": rec.get("reason"),
        "advice": rec.get("advice") or [],
    })
    return row


def run_case(case: Case, results_dir: Path, timeout_s: float, cache: Path | None = None) -> dict:
    """Solve one case into ``results_dir/<case name>``; its row (see :func:`solve_row`) with the case's fields.

    ``cache`` is the solve's ``FFSPACE_CACHE_DIR`` (None: the environment's).
    """
    row = {"case": case.name, "kind": case.kind, "servicer": case.servicer, "label": case.objective,
           "problem": str(case.problem)}
    row.update(solve_row(case.problem, results_dir / case.name, timeout_s,
                         None if cache is None else {"FFSPACE_CACHE_DIR": str(cache)}))
    return row


def _median_optimal(runs: list[dict], key: str) -> float:
    values = [r[key] for r in runs if r.get("status") == "optimal" and r.get(key) is not None]
    if not values:
        raise RuntimeError(f"the paper's problem did not solve: {runs[0].get('status')} {runs[0].get('reason')}")
    return statistics.median(values)


def measure_paper(results_dir: Path, timeout_s: float, cache_root: Path, repeat: int = 3) -> dict:
    """The paper's problem solved ``repeat`` times as a first solve, and ``repeat`` times compiled already.

    Every generated case is a first solve (its node functions are compiled while it runs, for
    later runs: ffspace.ocp._compiled), so the paper's problem is measured the same way, each run
    with an empty ``FFSPACE_CACHE_DIR`` under ``cache_root`` (``first_*``, the ratios'
    reference), and then again in the last of those caches, where it is compiled (``cached_*``).

    Returns
    -------
    dict
        ``build_solve_s`` and ``process_s`` (medians of the first solves), ``cached_build_solve_s``,
        ``cached_process_s``, and the rows of every run (``first_runs``, ``cached_runs``).
    """
    caches = [cache_root / f"paper-{k}" for k in range(repeat)]
    first = [solve_row(PAPER_PROBLEM, results_dir / f"paper-first-{k}", timeout_s, {"FFSPACE_CACHE_DIR": str(cache)})
             for k, cache in enumerate(caches)]
    cached = [solve_row(PAPER_PROBLEM, results_dir / f"paper-cached-{k}", timeout_s,
                        {"FFSPACE_CACHE_DIR": str(caches[-1])}) for k in range(repeat)]
    return {"build_solve_s": _median_optimal(first, "build_solve_s"), "process_s": _median_optimal(first, "process_s"),
            "cached_build_solve_s": _median_optimal(cached, "build_solve_s"),
            "cached_process_s": _median_optimal(cached, "process_s"), "first_runs": first, "cached_runs": cached}


#: The objective the printed advice proposes for a disturbance objective that stalled
#: (ffspace.space.record: 'weigh effort more (name = "...", normalise = true)').
_ADVISED_OBJECTIVE = re.compile(r'weigh effort more \(name = "([^"]+)"(, normalise = true)?\)')


def advised_problem(case: Case, row: dict) -> Path | None:
    """The case's problem file rewritten as its printed advice says, beside it; None without such advice.

    Item 4 of issue 19: the advice is tested by following it.  The advice that names an objective
    (``weigh effort more (name = "...")``) is followed literally: ``[objective] name`` replaced,
    ``normalise = true`` added when the advice says so.
    """
    for line in row.get("advice") or []:
        match = _ADVISED_OBJECTIVE.search(line)
        if match is None:
            continue
        raw = tomllib.loads(case.problem.read_text(encoding="utf-8"))
        raw["objective"]["name"] = match.group(1)
        if match.group(2):
            raw["objective"]["normalise"] = True
        out = case.problem.with_name(case.problem.stem + "-advised.toml")
        out.write_text(f"# {case.name} as its advice says: {line}\n" + toml_dumps(raw), encoding="utf-8")
        return out
    return None


def select(cases: list[Case], patterns: str | None, subset: bool) -> list[Case]:
    """The cases named by :data:`SUBSET` or by comma-separated glob patterns (all when neither)."""
    if subset:
        return [c for c in cases if c.name in SUBSET]
    if not patterns:
        return cases
    pats = [p.strip() for p in patterns.split(",") if p.strip()]
    chosen = [c for c in cases if any(fnmatch.fnmatchcase(c.name, p) for p in pats)]
    if not chosen:
        raise SystemExit(f"--cases {patterns!r} matches no case (--list shows them)")
    return chosen


def check_urdfs(cases: list[Case], timeout_s: float) -> list[str]:
    """``ffspace check`` on each servicer URDF of ``cases``; the failures, one line each."""
    failures = []
    for urdf in sorted({c.urdf for c in cases}):
        proc = _run([*FFSPACE, "check", str(urdf)], timeout_s, cwd=ROOT)
        last = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else proc.stderr.strip()
        print(f"ffspace check {urdf.name}: exit {proc.returncode}: {last}", flush=True)
        if proc.returncode:
            failures.append(f"{urdf}: {proc.stderr.strip() or last}")
    return failures


# --------------------------------------------------------------------------- report


def _fmt(value, spec: str) -> str:
    if value is None or isinstance(value, bool) or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


HEADER = (f"{'case':24s} {'kind':7s} {'objective':15s} {'status':>14s} {'J':>11s} {'meshes':>6s} {'LG':>5s} "
          f"{'b+s s':>7s} {'proc s':>7s} {'x paper':>8s}")


def format_row(row: dict) -> str:
    """One printed line of the table."""
    return (f"{row['case']:24s} {row['kind']:7s} {row['label']:15s} {str(row['status'])[:14]:>14s} "
            f"{_fmt(row.get('objective'), '.5g'):>11s} {_fmt(row.get('meshes'), 'd'):>6s} "
            f"{_fmt(row.get('lg_points'), 'd'):>5s} {_fmt(row.get('build_solve_s'), '.2f'):>7s} "
            f"{_fmt(row.get('process_s'), '.1f'):>7s} {_fmt(row.get('ratio'), '.1f'):>8s}")


def _paper_line(paper: dict) -> str:
    return (f"paper problem (median of {len(paper['first_runs'])}): first solve build + solve "
            f"{paper['build_solve_s']:.2f} s, process {paper['process_s']:.1f} s (the ratios' reference); "
            f"compiled already {paper['cached_build_solve_s']:.2f} s, {paper['cached_process_s']:.1f} s")


def summary(rows: list[dict], paper: dict) -> list[str]:
    """The summary lines: success rate, planar ratios, spatial times, failures by objective class."""
    ok = [r for r in rows if r["status"] == "optimal" and r.get("verified")]
    lines = [_paper_line(paper),
             f"success (optimal and verified): {len(ok)}/{len(rows)} ({100.0 * len(ok) / max(len(rows), 1):.0f} %)"]
    for kind in ("planar", "spatial"):
        of_kind = [r for r in rows if r["kind"] == kind]
        if of_kind:
            n_ok = sum(1 for r in of_kind if r in ok)
            lines.append(f"  {kind}: {n_ok}/{len(of_kind)}")
    planar = [r["ratio"] for r in rows if r["kind"] == "planar" and r.get("ratio") is not None]
    if planar:
        lines.append(f"planar build + solve / paper's: median {statistics.median(planar):.1f}, "
                     f"max {max(planar):.1f}")
    spatial = [r for r in rows if r["kind"] == "spatial"]
    if spatial:
        slowest = max(spatial, key=lambda r: r["process_s"])
        bs = [r["build_solve_s"] for r in spatial if r.get("build_solve_s") is not None]
        lines.append(f"spatial: max process {slowest['process_s']:.1f} s ({slowest['case']})"
                     + (f", max build + solve {max(bs):.1f} s" if bs else ""))
    over = [r["case"] for r in rows if r["process_s"] > 60.0]
    lines.append(f"over 60 s (process): {', '.join(over) if over else 'none'}")
    advised = [r["advised"] for r in rows if r.get("advised")]
    if advised:
        fixed = [a for a in advised if a["status"] == "optimal" and a.get("verified")]
        lines.append(f"following the printed advice: {len(fixed)}/{len(advised)} of the cases it names an "
                     f"objective for become optimal ({', '.join(a['case'] for a in fixed) or 'none'})")
    failed = [r for r in rows if r not in ok]
    if failed:
        lines.append("failures by objective class:")
        for label in OBJECTIVES:
            for r in (r for r in failed if r["label"] == label):
                lines.append(f"  [{label}] {r['case']}: {r['status']}: {r.get('reason')}")
    return lines


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring); exit 0 when every case is optimal, else 1."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0, help="seed of the servicers (default 0)")
    parser.add_argument("--cases", default=None, help="comma-separated glob patterns, e.g. 'p3-*,s6-*-pose'")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds before a solve is stopped")
    parser.add_argument("--json", type=Path, default=None, help="write every row (and the paper's runs) here")
    parser.add_argument("--subset", action="store_true", help=f"only {', '.join(SUBSET)}")
    parser.add_argument("--list", action="store_true", help="print the cases and exit, writing nothing")
    parser.add_argument("--keep", type=Path, default=None,
                        help="folder for servicers/, problems/ and results/ (default: new under benchmarks/out/)")
    parser.add_argument("--check", action="store_true", help="run ffspace check on every servicer URDF first")
    parser.add_argument("--follow-advice", action="store_true",
                        help="solve each failed case again as its printed advice says (an objective it names)")
    args = parser.parse_args(argv)
    if args.list:
        for case in select(generate_cases(args.seed), args.cases, args.subset):
            print(f"{case.name:24s} {case.kind:8s} {case.objective}")
        return 0
    if args.keep is None:
        OUT.mkdir(parents=True, exist_ok=True)
        keep = Path(tempfile.mkdtemp(prefix="robustness_servicers_", dir=OUT))
    else:
        keep = args.keep.resolve()
    print(f"seed {args.seed}; servicers, problems and results in {keep}", flush=True)
    cases = select(generate_cases(args.seed, keep), args.cases, args.subset)
    if args.check:
        failures = check_urdfs(cases, args.timeout)
        if failures:
            print("\n".join(["ffspace check failed:", *failures]))
            return 1
    results = keep / "results"
    # an empty compiled-function cache for this run: each case is a first solve, whatever earlier
    # runs (of this benchmark or of anything else) left in the environment's cache
    with tempfile.TemporaryDirectory(prefix="ffspace-cache-") as tmp:
        cache_root = Path(tmp)
        paper = measure_paper(results, args.timeout, cache_root)
        print(_paper_line(paper), flush=True)
        print(HEADER, flush=True)
        rows = []
        for case in cases:
            row = run_case(case, results, args.timeout, cache_root / "cases")
            bs = row.get("build_solve_s")
            row["ratio"] = None if bs is None else bs / paper["build_solve_s"]
            rows.append(row)
            print(format_row(row), flush=True)
            advised = advised_problem(case, row) if args.follow_advice and row["status"] != "optimal" else None
            if advised is not None:
                again = solve_row(advised, results / f"{case.name}-advised", args.timeout,
                                  {"FFSPACE_CACHE_DIR": str(cache_root / "cases")})
                again.update(case=f"{case.name}-advised", kind=case.kind, label=case.objective)
                bs = again.get("build_solve_s")
                again["ratio"] = None if bs is None else bs / paper["build_solve_s"]
                row["advised"] = again
                print(format_row(again), flush=True)
            if args.json:
                args.json.write_text(json.dumps({"seed": args.seed, "paper": paper, "rows": rows}, indent=1))
    print()
    print("\n".join(summary(rows, paper)))
    return 0 if all(r["status"] == "optimal" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
