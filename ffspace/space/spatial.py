"""The spatial (6-DoF) free-floating servicer as an optimal control problem.

States are Pinocchio's own configuration and velocity, ``x = [q; v]``:
``q = [p_base (3), quat_base (qx, qy, qz, qw), joints]`` and
``v = [v_base (3), omega_base (3), joint rates]``, the base twist in base-body
axes.  The controls are the joint torques; the base is unactuated.

How the attitude is handled (see ``docs/spatial.md`` for the argument)
    The base quaternion is integrated by its exact kinematics
    ``quat' = 1/2 quat (x) (omega, 0)``, which is linear in ``quat`` and keeps
    ``|quat|`` constant for *any* ``omega(t)``: ``|quat|^2`` is a quadratic
    invariant.  The Gauss pseudospectral transcription is the Gauss-Legendre
    collocation method (the end state of an interval is the Gauss quadrature
    of the collocated derivative), and Gauss-Legendre collocation conserves
    quadratic invariants exactly.  So ``|quat| = 1`` holds at every mesh point
    to the NLP's feasibility tolerance with no extra constraint (a unit-norm
    constraint would be redundant there and degrade the NLP's constraint
    qualification); between mesh points the state polynomial may drift from
    the unit sphere by the discretisation error, which is why nothing that
    matters is computed from an un-normalised quaternion:

    * the dynamics of a free-floating body in base-body coordinates do not
      depend on the base pose at all (no gravity, no external force), so
      ``M``, ``nle``, the accelerations and the reaction wrench are evaluated
      at the base pose ``identity`` - exactly, and cheaper;
    * the base position rate ``R(quat) v_base`` uses the rotation of
      ``quat / |quat|`` (the homogeneous quadratic form divided by
      ``|quat|^2``), a true rotation for any non-zero ``quat``.

Objectives (weighted sums of the names of :mod:`ffspace.space.objectives`,
spatial meaning here):

``shoulder``
    ``|m_shoulder|^2``: squared norm of the moment (3-vector) that the arm
    exerts on the base about the first arm joint.  N^2 m^2.
``base_com``
    ``|m_com|^2``: the same moment about the base centre of mass (what turns
    the base).  N^2 m^2.
``attitude``
    ``|omega_base|^2``, squared base angular rate.  rad^2/s^2.
``effort``
    ``tau^T tau``.  N^2 m^2.
``attitude_final``
    ``4 |vec(quat_0^-1 (x) quat_f)|^2 = 4 sin^2(theta_f / 2)``, a smooth
    increasing function of the final attitude disturbance angle
    ``theta_f`` (~ ``theta_f^2`` for small angles).

The attitude disturbance is reported as an angle:
``theta(t) = 2 acos(|quat_0^-1 (x) quat(t)|_w|)``, the rotation angle of the base
relative to its initial attitude.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import pinocchio as pin

from ..errors import ModelError, ProblemFileError
from .formulation import rest_to_rest_blend
from .motion import trapezoid
from .objectives import ObjectiveSpec, sum_squares
from .problem_file import SpaceProblem, is_spatial_problem_file, parse_problem, read_problem_toml  # noqa: F401 (re-exported)
from .results import atomic_output_dir, contract_record, contract_status, write_json

if TYPE_CHECKING:
    from ..trajectory import Trajectory
    from ..dynamics import SymbolicDynamics
    from ..model import ServicerModel
    from ..ocp import Mesh

__all__ = [
    "EETarget",
    "SpatialMotion",
    "SpatialSolution",
    "SpatialTranscription",
    "attitude_angle",
    "build_spatial_ocp",
    "evaluate_spatial_motion",
    "is_spatial_problem_file",
    "solve_spatial_file",
    "load_spatial_problem",
    "resimulate_pinocchio",
    "solve_spatial_problem",
    "spatial_running_cost",
    "write_spatial_solution_dir",
    "SPATIAL_BASE_POSE_KEYS",
    "N_SAMPLES",
]

#: Keys of a spatial base pose in a problem file: position (m) and unit quaternion.
SPATIAL_BASE_POSE_KEYS = ("x", "y", "z", "qx", "qy", "qz", "qw")
#: Uniform samples written to trajectory.csv.
N_SAMPLES = 2001

_WRENCH_AXES = ("fx", "fy", "fz", "mx", "my", "mz")
_IDENTITY_POSE = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


# --------------------------------------------------------------------------------------
# quaternion helpers (Pinocchio order: x, y, z, w)
# --------------------------------------------------------------------------------------

def _quat_rate(quat, omega):
    """``1/2 quat (x) (omega, 0)``: rate of a quaternion under body angular velocity."""
    e, w = quat[0:3], quat[3]
    e_dot = 0.5 * (w * omega + ca.cross(e, omega))
    w_dot = -0.5 * ca.dot(e, omega)
    return ca.vertcat(e_dot, w_dot)


def _rotation_normalised(quat):
    """Rotation matrix of ``quat / |quat|`` (exact for any non-zero ``quat``)."""
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    n2 = x * x + y * y + z * z + w * w
    R = ca.vertcat(
        ca.horzcat(w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z),
    )
    return R / n2


def _relative_vector(quat0: np.ndarray, quat):
    """Vector part of ``quat0^-1 (x) quat`` (``quat0`` unit, numeric)."""
    e0, w0 = ca.DM(quat0[0:3]), float(quat0[3])
    e, w = quat[0:3], quat[3]
    return w0 * e - w * e0 - ca.cross(e0, e)


def attitude_angle(quat0: Sequence[float], quat: np.ndarray) -> np.ndarray:
    """Rotation angle of the base relative to its initial attitude.

    Parameters
    ----------
    quat0
        Initial base quaternion ``(qx, qy, qz, qw)``.
    quat
        Base quaternions, shape ``(4,)`` or ``(N, 4)``; normalised here.

    Returns
    -------
    numpy.ndarray
        ``2 acos(|w_rel|)`` in ``[0, pi]``, rad; a scalar array for one quaternion.
    """
    q0 = np.asarray(quat0, dtype=float)
    q0 = q0 / np.linalg.norm(q0)
    q = np.atleast_2d(np.asarray(quat, dtype=float))
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    # scalar part of q0^-1 (x) q is the 4-vector dot product
    w_rel = np.abs(q @ q0)
    angle = 2.0 * np.arccos(np.clip(w_rel, 0.0, 1.0))
    return angle[0] if np.ndim(quat) == 1 else angle


# --------------------------------------------------------------------------------------
# end-effector target
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class EETarget:
    """End-effector pose to reach at ``tf``, in the inertial (world) frame.

    Attributes
    ----------
    position
        Target position of the end-effector frame origin, m, shape ``(3,)``.
    rotation
        Target orientation as a rotation matrix (world from frame), or
        ``None`` to leave the orientation free.
    """

    position: np.ndarray
    rotation: np.ndarray | None = None

    @classmethod
    def from_rpy(cls, position: Sequence[float], rpy: Sequence[float] | None = None) -> "EETarget":
        """Build from a position (m) and optional roll-pitch-yaw angles (rad, URDF convention).

        Parameters
        ----------
        position
            ``(x, y, z)``, m.
        rpy
            ``(roll, pitch, yaw)``, rad, or ``None``.

        Returns
        -------
        EETarget

        Raises
        ------
        ModelError
            If a vector does not have three finite entries.
        """
        p = _finite3(position, "end-effector target position")
        R = None if rpy is None else pin.rpy.rpyToMatrix(*_finite3(rpy, "end-effector target rpy"))
        return cls(position=p, rotation=R)

    def rpy(self) -> list[float] | None:
        """Roll-pitch-yaw of :attr:`rotation` (rad), or ``None``."""
        return None if self.rotation is None else pin.rpy.matrixToRpy(self.rotation).tolist()


def _finite3(values, what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float).ravel()
    if arr.size != 3 or not np.all(np.isfinite(arr)):
        raise ModelError(f"{what}: expected three finite numbers, got {list(np.ravel(values))}")
    return arr


# --------------------------------------------------------------------------------------
# problem files: the spatial keys
# --------------------------------------------------------------------------------------

def load_spatial_problem(path: str | Path, objective: str | None = None, urdf: str | Path | None = None
                         ) -> tuple[SpaceProblem, EETarget | None, np.ndarray | None]:
    """Read a spatial problem file.

    The file is the schema of :mod:`ffspace.space.problem_file` plus:

    ``[target]``
        ``ee_position = [x, y, z]`` (m, world frame) and optionally
        ``ee_rpy = [roll, pitch, yaw]`` (rad): the end-effector pose at tf.
        With a target, ``[final] joints`` may be partial or absent.
    ``[initial] base_pose = {x, y, z, qx, qy, qz, qw}``
        The base pose at t0 (default identity); the base twist at t0 is the
        one that makes the total momentum zero.

    Parameters
    ----------
    path
        The TOML file.
    objective
        Overrides the file's objective.
    urdf
        Overrides the file's ``model.urdf`` (e.g. a servicer generated elsewhere).

    Returns
    -------
    tuple
        ``(problem, ee_target or None, base_pose0 (7,) or None)``.

    Raises
    ------
    ProblemFileError
        On a missing or malformed key (naming it).
    ChoiceError
        On an unknown objective.
    """
    path = Path(path)
    raw = read_problem_toml(path)
    path = path.resolve()
    if urdf is not None:
        if not isinstance(raw.get("model"), dict):
            raw["model"] = {}
        raw["model"]["urdf"] = str(Path(urdf).resolve())
    target_raw = raw.pop("target", None)
    target = None
    if target_raw is not None:
        if not isinstance(target_raw, dict):
            raise ProblemFileError(path, "target", "expected a table")
        unknown = sorted(set(target_raw) - {"ee_position", "ee_rpy"})
        if unknown:
            raise ProblemFileError(path, f"target.{unknown[0]}", "unknown key; valid keys here: ee_position, ee_rpy")
        if "ee_position" not in target_raw:
            raise ProblemFileError(path, "target.ee_position", "missing: [x, y, z] in m, world frame")
        try:
            target = EETarget.from_rpy(target_raw["ee_position"], target_raw.get("ee_rpy"))
        except (ModelError, TypeError, ValueError) as exc:
            raise ProblemFileError(path, "target", str(exc)) from None
    pose0 = None
    initial = raw.get("initial")
    if isinstance(initial, dict) and isinstance(initial.get("base_pose"), dict) and \
            set(initial["base_pose"]) - {"x", "y", "theta"}:
        pose_raw = initial.pop("base_pose")
        unknown = sorted(set(pose_raw) - set(SPATIAL_BASE_POSE_KEYS))
        if unknown:
            raise ProblemFileError(path, f"initial.base_pose.{unknown[0]}",
                                   f"unknown key; a spatial base pose has {', '.join(SPATIAL_BASE_POSE_KEYS)}")
        values = dict(zip(SPATIAL_BASE_POSE_KEYS, _IDENTITY_POSE))
        values.update({k: float(v) for k, v in pose_raw.items()})
        pose0 = np.array([values[k] for k in SPATIAL_BASE_POSE_KEYS])
        norm = np.linalg.norm(pose0[3:])
        if not abs(norm - 1.0) < 1e-6:
            raise ProblemFileError(path, "initial.base_pose", f"the quaternion (qx, qy, qz, qw) must be unit, "
                                   f"its norm is {norm:.9g}")
    problem = parse_problem(raw, path=path)
    if objective is not None:
        problem = problem.with_objective(objective)
    return problem, target, pose0


def solve_spatial_file(path: str | Path, objective: str | None = None, nlp_solver: str | None = None,
                       progress: Callable[[str], None] | None = None, **options) -> "SpatialSolution":
    """Read a spatial problem file, load its servicer and solve it (the ``ffspace solve`` path).

    Parameters
    ----------
    path
        The TOML file (see :func:`load_spatial_problem`).
    objective
        Overrides the file's objective.
    nlp_solver
        Overrides the file's NLP solver.
    progress
        Called with one line per mesh iteration.
    **options
        Passed on to :func:`solve_spatial_problem`.

    Returns
    -------
    SpatialSolution

    Raises
    ------
    FFSpaceError
        On a bad file, URDF or problem.
    """
    from ..dynamics import SymbolicDynamics
    from ..model import load_servicer

    problem, target, pose0 = load_spatial_problem(path, objective=objective)
    if nlp_solver:
        problem = problem.with_solver(nlp_solver=nlp_solver)
    servicer = load_servicer(problem.urdf, base=problem.base, ee_frame=problem.ee_frame)
    dynamics = SymbolicDynamics(servicer.model)
    return solve_spatial_problem(problem, servicer, dynamics, ee_target=target, base_pose0=pose0,
                                 progress=progress, **options)


def _bind(problem: SpaceProblem, servicer, has_target: bool):
    """Check the problem against the servicer; return (joints, position, torque bounds)."""
    joints = tuple(servicer.arm_joint_names)
    if servicer.base_kind != "spatial":
        raise ProblemFileError(problem.path, "model.urdf",
                               f"the spatial solver needs a spatial (floating) base; "
                               f"{servicer.urdf_path} has a {servicer.base_kind} base")
    for j in servicer.arm_joint_ids:
        jm = servicer.model.joints[j]
        if jm.nq != jm.nv:
            raise ModelError(f"{servicer.urdf_path}: joint {servicer.model.names[j]!r} is continuous "
                             f"({jm.nq} configuration entries for {jm.nv} velocity); the spatial solver "
                             "handles revolute and prismatic arm joints (give it limits)")
    problem.check_joint_names(joints)
    for side in ("initial", "final"):
        for key in ("base_pose", "base_twist"):
            if key not in getattr(problem, side):
                continue
            if side == "initial" and key == "base_pose":
                problem_text = ("a spatial base pose has keys x, y, z, qx, qy, qz, qw (read the file with "
                                "load_spatial_problem, or pass base_pose0=)")
            else:
                problem_text = ("not supported for a spatial base: the base is unactuated, starts with zero "
                                "momentum and ends where the motion takes it")
            raise ProblemFileError(problem.path, f"{side}.{key}", problem_text)
    missing = [j for j in joints if j not in problem.initial.get("joints", {})]
    if missing:
        raise ProblemFileError(problem.path, "initial.joints", f"no initial position for joint(s) {', '.join(missing)}")
    final_joints = problem.final.get("joints", {})
    if not has_target:
        missing = [j for j in joints if j not in final_joints]
        if missing:
            raise ProblemFileError(problem.path, "final.joints",
                                   f"no final position for joint(s) {', '.join(missing)} (and no end-effector "
                                   "target)")
    lo, hi = servicer.position_limits_arm
    limits = problem.effective_position_bounds(
        joints, {j: (float(lo[i]), float(hi[i])) for i, j in enumerate(joints)})
    problem.check_boundary_positions(limits)
    effort = servicer.effort_limits_arm
    torque = problem.effective_torque_bounds(joints, {j: float(effort[i]) for i, j in enumerate(joints)})
    return joints, limits, torque


# --------------------------------------------------------------------------------------
# the optimal control problem
# --------------------------------------------------------------------------------------

def spatial_running_cost(spec: ObjectiveSpec, quantities: Mapping[str, Any]) -> Any:
    """The objective's integrand for a spatial base.

    Parameters
    ----------
    spec
        The objective.
    quantities
        ``m_shoulder`` and ``m_com`` (moment of the arm on the base, 3-vectors,
        N m), ``omega_base`` (3-vector, rad/s), ``tau`` (joint torques).  CasADi
        column vectors, or numpy arrays with one row per sample.

    Returns
    -------
    object
        The weighted integrand (CasADi expression or ``(N,)`` array).
    """
    total = 0
    for name, weight in spec.terms:
        if name == "attitude_final":
            continue
        key = {"shoulder": "m_shoulder", "base_com": "m_com", "attitude": "omega_base", "effort": "tau"}[name]
        total = total + weight * sum_squares(quantities[key])
    return total


@dataclass
class SpatialTranscription:
    """A spatial space problem as an :class:`ffspace.ocp.OptimalControlProblem`.

    Attributes
    ----------
    ocp
        The optimal control problem; states ``q:<q_names>, v:<v_names>``,
        controls ``tau:<joint>``.
    q0, v0
        Initial configuration and velocity (zero total momentum).
    guess
        ``t -> (x[N, nx], u[N, nu])``, the initial guess.
    quantities
        ``(q, v, tau) -> (a, w_shoulder, w_com)`` (CasADi, base-pose free).
    joint_names
        Arm joints, Pinocchio order.
    torque_max
        ``{joint: max_abs}``, N m.
    ee_target
        The end-effector target, or ``None``.
    """

    ocp: Any
    q0: np.ndarray
    v0: np.ndarray
    guess: Callable
    quantities: ca.Function
    joint_names: tuple[str, ...]
    torque_max: dict[str, float]
    ee_target: EETarget | None = None


def _base_pose0(base_pose0) -> np.ndarray:
    if base_pose0 is None:
        return _IDENTITY_POSE.copy()
    if isinstance(base_pose0, Mapping):
        values = dict(zip(SPATIAL_BASE_POSE_KEYS, _IDENTITY_POSE))
        unknown = sorted(set(base_pose0) - set(SPATIAL_BASE_POSE_KEYS))
        if unknown:
            raise ModelError(f"base pose: unknown key {unknown[0]!r}; keys: {', '.join(SPATIAL_BASE_POSE_KEYS)}")
        values.update({k: float(v) for k, v in base_pose0.items()})
        pose = np.array([values[k] for k in SPATIAL_BASE_POSE_KEYS])
    else:
        pose = np.asarray(base_pose0, dtype=float).ravel()
    if pose.size != 7 or not np.all(np.isfinite(pose)) or abs(np.linalg.norm(pose[3:]) - 1.0) > 1e-6:
        raise ModelError(f"base pose {pose.tolist()}: expected x, y, z and a unit quaternion qx, qy, qz, qw")
    return pose


def _ik_guess(servicer, q_start: np.ndarray, target: EETarget, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Joint angles placing the end effector at the target with the base held still (a guess only)."""
    model = servicer.model
    data = model.createData()
    fid = servicer.ee_frame_id
    q = q_start.copy()
    n_arm = servicer.n_arm
    for _ in range(300):
        pin.forwardKinematics(model, data, q)
        oMf = pin.updateFramePlacement(model, data, fid)
        err_p = target.position - oMf.translation
        err = [err_p]
        if target.rotation is not None:
            err.append(oMf.rotation @ pin.log3(oMf.rotation.T @ target.rotation))
        err = np.concatenate(err)
        if np.linalg.norm(err) < 1e-9:
            break
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:, 6:]
        J = J if target.rotation is not None else J[:3]
        dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(J.shape[0]), err)
        step = min(1.0, 0.5 / max(np.abs(dq).max(), 1e-12))
        q[7:] = np.clip(q[7:] + step * dq, lo, hi)
    return q[7:7 + n_arm]


def build_spatial_ocp(problem: SpaceProblem, servicer: ServicerModel, dynamics: SymbolicDynamics, *, ee_target: EETarget | None = None,
                      base_pose0: Any = None) -> SpatialTranscription:
    """Transcribe a spatial space problem into an optimal control problem.

    Parameters
    ----------
    problem
        The space problem (joint-keyed boundary conditions, bounds, objective,
        horizon).  ``[final] joints`` may be partial or absent when
        ``ee_target`` is given.
    servicer
        The :class:`ffspace.model.ServicerModel`, spatial base.
    dynamics
        Its :class:`ffspace.dynamics.SymbolicDynamics`.
    ee_target
        End-effector pose to reach at tf (world frame), or ``None``.
    base_pose0
        Initial base pose: ``{x, y, z, qx, qy, qz, qw}`` or a 7-vector;
        default identity.  The initial base twist gives zero total momentum.

    Returns
    -------
    SpatialTranscription
        The OCP, the initial state and the guess.

    Raises
    ------
    ProblemFileError
        If the problem names joints the servicer lacks, misses boundary
        values, has values outside the bounds, or sets the final base state.
    ModelError
        If the base is not spatial, an arm joint is continuous, or the base
        pose is not a unit quaternion pose.
    """
    from ..ocp import OptimalControlProblem

    joints, pos_bounds, tau_max = _bind(problem, servicer, ee_target is not None)
    model = servicer.model
    nq, nv, n_arm = model.nq, model.nv, servicer.n_arm
    pose0 = _base_pose0(base_pose0)

    # initial state: joints as given, base twist for zero total momentum
    q0 = np.concatenate([pose0, [problem.initial["joints"][j] for j in joints]])
    rates0 = problem.initial.get("joint_rates", {})
    v_arm0 = np.array([rates0.get(j, 0.0) for j in joints])
    M0 = pin.crba(model, model.createData(), q0)
    v_base0 = -np.linalg.solve(M0[:6, :6], M0[:6, 6:] @ v_arm0)
    v0 = np.concatenate([v_base0, v_arm0])

    # state box: joints inside their bounds, rates inside the rate bounds
    x_lb = np.full(nq + nv, -np.inf)
    x_ub = np.full(nq + nv, np.inf)
    # no box on the quaternion: its values at the LG points (the collocation stages) leave the unit
    # sphere by the discretisation error, and a box at |q_i| <= 1 would bend the solution there
    for i, j in enumerate(joints):
        x_lb[7 + i], x_ub[7 + i] = pos_bounds[j]
        r = problem.rate_bounds.get(j, np.inf)
        x_lb[nq + 6 + i], x_ub[nq + 6 + i] = -r, r
    u_ub = np.array([tau_max[j] for j in joints])

    xf = np.full(nq + nv, np.nan)
    for i, j in enumerate(joints):
        xf[7 + i] = problem.final.get("joints", {}).get(j, np.nan)
        xf[nq + 6 + i] = problem.final.get("joint_rates", {}).get(j, np.nan)

    # dynamics: exact, evaluated at the base pose identity (the dynamics are invariant under it)
    x = ca.SX.sym("x", nq + nv)
    u = ca.SX.sym("tau", n_arm)
    q, v = x[:nq], x[nq:]
    q_dyn = ca.vertcat(ca.DM(_IDENTITY_POSE), q[7:])
    tau_full = ca.vertcat(ca.SX.zeros(6), u)
    a = dynamics.forward_dynamics(q_dyn, v, tau_full)
    w_shoulder, w_com = dynamics.reaction_wrench(q_dyn, v, a)
    quat = q[3:7]
    qdot = ca.vertcat(ca.mtimes(_rotation_normalised(quat), v[0:3]), _quat_rate(quat, v[3:6]), v[6:])
    f_dyn = ca.Function("spatial_dynamics", [x, u], [ca.vertcat(qdot, a)], ["x", "u"], ["xdot"])
    quantities = ca.Function("spatial_quantities", [x, u], [a, w_shoulder, w_com],
                             ["x", "u"], ["a", "w_shoulder", "w_com"])

    spec = problem.objective
    lagrange = None
    if spec.has_running_cost:
        L = spatial_running_cost(spec, {"m_shoulder": w_shoulder[3:6], "m_com": w_com[3:6],
                                        "omega_base": v[3:6], "tau": u})
        lagrange = ca.Function("spatial_cost", [x, u], [ca.SX(L)], ["x", "u"], ["L"])
    mayer = None
    if spec.has_terminal_cost:
        xa, xb = ca.SX.sym("x0", nq + nv), ca.SX.sym("xf", nq + nv)
        weight = spec.weights["attitude_final"]
        phi = weight * 4.0 * ca.sumsqr(_relative_vector(pose0[3:], xb[3:7]))
        f_phi = ca.Function("spatial_terminal", [xa, xb], [phi])
        mayer = (lambda x0_, t0_, xf_, tf_, p_: f_phi(x0_, xf_))

    boundary = boundary_lb = boundary_ub = None
    if ee_target is not None:
        xb = ca.SX.sym("xf", nq + nv)
        p_ee, R_ee = dynamics.frame_placement(servicer.ee_frame)(xb[:nq])
        rows = [p_ee - ca.DM(ee_target.position)]
        lb, ub = [0.0] * 3, [0.0] * 3
        if ee_target.rotation is not None:
            E = ca.mtimes(ca.DM(ee_target.rotation).T, R_ee)
            # the skew part of R_t^T R vanishes at theta = 0 and pi; the trace row excludes pi
            rows.append(0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]))
            rows.append(ca.trace(E) - 1.0)
            lb += [0.0] * 3 + [0.0]
            ub += [0.0] * 3 + [np.inf]
        f_b = ca.Function("ee_target", [xb], [ca.vertcat(*rows)])
        boundary = (lambda x0_, t0_, xf_, tf_, p_: f_b(xf_))
        boundary_lb, boundary_ub = lb, ub

    state_names = [f"q:{c}" for c in servicer.q_names] + [f"v:{c}" for c in servicer.v_names]
    ocp = OptimalControlProblem(
        dynamics=f_dyn, states=state_names, controls=[f"tau:{j}" for j in joints],
        lagrange=lagrange, mayer=mayer, boundary=boundary, boundary_lb=boundary_lb, boundary_ub=boundary_ub,
        x_lb=x_lb, x_ub=x_ub, u_lb=-u_ub, u_ub=u_ub, t0=problem.t0, tf=problem.tf,
        x0=np.concatenate([q0, v0]), xf=xf, name=f"spatial {spec.name}",
    )

    qa0 = q0[7:]
    lo = np.array([pos_bounds[j][0] for j in joints])
    hi = np.array([pos_bounds[j][1] for j in joints])
    qaf = np.array([problem.final.get("joints", {}).get(j, np.nan) for j in joints])
    if ee_target is not None:
        q_ik = _ik_guess(servicer, q0, ee_target, lo, hi)
        qaf = np.where(np.isnan(qaf), q_ik, qaf)
    qaf = np.where(np.isnan(qaf), qa0, qaf)
    duration = problem.tf - problem.t0

    def guess(t):
        t = np.asarray(t, dtype=float).reshape(-1)
        blend, blend_dot = rest_to_rest_blend(t, problem.t0, duration)
        q_g = np.tile(q0, (t.size, 1))
        q_g[:, 7:] = qa0 + blend[:, None] * (qaf - qa0)
        v_g = np.zeros((t.size, nv))
        v_g[:, 6:] = blend_dot[:, None] * (qaf - qa0)
        return np.column_stack([q_g, v_g]), np.zeros((t.size, n_arm))

    return SpatialTranscription(ocp=ocp, q0=q0, v0=v0, guess=guess, quantities=quantities,
                                joint_names=joints, torque_max=tau_max, ee_target=ee_target)


# --------------------------------------------------------------------------------------
# independent re-simulation with numeric Pinocchio on the Lie group
# --------------------------------------------------------------------------------------

def _bracket(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Lie bracket of two velocity vectors: se(3) on the base block, zero on the joints."""
    out = np.zeros_like(y)
    vx, wx, vy, wy = x[0:3], x[3:6], y[0:3], y[3:6]
    out[0:3] = np.cross(wx, vy) - np.cross(wy, vx)
    out[3:6] = np.cross(wx, wy)
    return out


def resimulate_pinocchio(servicer: ServicerModel, q0: np.ndarray, v0: np.ndarray, tau_of_t: Callable[[np.ndarray], np.ndarray],
                         breaks: Sequence[float], steps_per_interval: int = 200
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the servicer with numeric Pinocchio under given joint torques.

    A Runge-Kutta-Munthe-Kaas method of order 4 on the configuration Lie group:
    stage velocities from ``pin.aba``, stage configurations and the step by
    ``pin.integrate`` (``q exp(dv)``), with the ``dexp^-1`` series to the
    second bracket on the free-flyer block.  Steps never straddle a break
    (where the interpolated torques may jump).

    Parameters
    ----------
    servicer
        The servicer (spatial or not; its joint 1 the base).
    q0, v0
        Initial configuration and velocity.
    tau_of_t
        ``t[N] -> tau[N, n_arm]``: the joint torques.
    breaks
        Times from t0 to tf, the steps are uniform between consecutive ones.
    steps_per_interval
        RK steps per interval.

    Returns
    -------
    tuple of numpy.ndarray
        ``t`` (all step ends, including t0), ``q`` ``(N, nq)``, ``v`` ``(N, nv)``.
    """
    model = servicer.model
    data = model.createData()
    nb = model.nv - servicer.n_arm
    is_free = servicer.base_kind == "spatial"
    breaks = np.asarray(breaks, dtype=float)
    ts = [breaks[0]]
    for a, b in zip(breaks[:-1], breaks[1:]):
        ts.extend(np.linspace(a, b, steps_per_interval + 1)[1:])
    ts = np.array(ts)
    # the torques at every stage time in one call
    h_all = np.diff(ts)
    stage_t = np.column_stack([ts[:-1], ts[:-1] + h_all / 2, ts[:-1] + h_all / 2, ts[1:]])
    # evaluate mid-step values just inside each step so a break never selects the next interval
    eps = 1e-12 * max(1.0, abs(ts[-1]))
    stage_t[:, 0] += eps
    stage_t[:, 3] -= eps
    tau_stage = np.asarray(tau_of_t(stage_t.ravel()), dtype=float).reshape(len(h_all), 4, -1)

    def accel(q, v, tau_arm):
        return pin.aba(model, data, q, v, np.concatenate([np.zeros(nb), tau_arm]))

    def dexpinv(theta, xi):
        if not is_free:
            return xi
        b1 = _bracket(theta, xi)
        return xi + 0.5 * b1 + _bracket(theta, b1) / 12.0

    q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
    qs, vs = [q.copy()], [v.copy()]
    for k, h in enumerate(h_all):
        taus = tau_stage[k]
        # stage 1
        kq1 = h * v
        kv1 = h * accel(q, v, taus[0])
        # stage 2
        th = 0.5 * kq1
        v2 = v + 0.5 * kv1
        kq2 = h * dexpinv(th, v2)
        kv2 = h * accel(pin.integrate(model, q, th), v2, taus[1])
        # stage 3
        th = 0.5 * kq2
        v3 = v + 0.5 * kv2
        kq3 = h * dexpinv(th, v3)
        kv3 = h * accel(pin.integrate(model, q, th), v3, taus[2])
        # stage 4
        th = kq3
        v4 = v + kv3
        kq4 = h * dexpinv(th, v4)
        kv4 = h * accel(pin.integrate(model, q, th), v4, taus[3])
        q = pin.integrate(model, q, (kq1 + 2 * kq2 + 2 * kq3 + kq4) / 6.0)
        v = v + (kv1 + 2 * kv2 + 2 * kv3 + kv4) / 6.0
        qs.append(q.copy())
        vs.append(v.copy())
    return ts, np.array(qs), np.array(vs)


# --------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------

@dataclass
class SpatialMotion:
    """A sampled motion of a spatial servicer.

    Attributes
    ----------
    t
        Times, s, ``(N,)``.
    q, v
        Pinocchio configuration (base quaternion normalised) and velocity,
        ``(N, nq)`` and ``(N, nv)``.
    tau
        Joint torques, N m, ``(N, n_arm)``.
    a
        Accelerations, ``(N, nv)``.
    w_shoulder, w_com
        Wrench of the arm on the base, ``[force; moment]`` in base-body axes,
        moment about the shoulder / base CM, ``(N, 6)``, N and N m.
    ee_position
        End-effector position, world frame, m, ``(N, 3)``.
    momentum
        Total ``[linear; angular about the world origin]``, world axes, ``(N, 6)``.
    attitude
        Base attitude disturbance angle from t0, rad, ``(N,)``.
    quat_norm_error_samples
        ``max | |quat| - 1 |`` of the state polynomial on the samples (before normalising).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    a: np.ndarray
    w_shoulder: np.ndarray
    w_com: np.ndarray
    ee_position: np.ndarray
    momentum: np.ndarray
    attitude: np.ndarray
    quat_norm_error_samples: float = 0.0
    label: str = ""

    def metrics(self) -> dict[str, float]:
        """Summary numbers: integrals (trapezoid), peaks, attitude angle, momentum.

        Returns
        -------
        dict
            ``integral_m_shoulder_sq`` and ``integral_m_com_sq`` (N^2 m^2 s),
            ``peak_m_shoulder``, ``peak_m_com`` (N m), ``integral_omega_sq``
            (rad^2/s), ``integral_effort`` (N^2 m^2 s), ``attitude_final_rad``,
            ``attitude_max_rad``, ``max_abs_momentum``, ``ee_final`` (m, list).
        """
        m_sh = np.linalg.norm(self.w_shoulder[:, 3:], axis=1)
        m_com = np.linalg.norm(self.w_com[:, 3:], axis=1)
        return {
            "integral_m_shoulder_sq": trapezoid(m_sh**2, self.t),
            "peak_m_shoulder": float(m_sh.max()),
            "integral_m_com_sq": trapezoid(m_com**2, self.t),
            "peak_m_com": float(m_com.max()),
            "integral_omega_sq": trapezoid(np.sum(self.v[:, 3:6] ** 2, axis=1), self.t),
            "integral_effort": trapezoid(np.sum(self.tau**2, axis=1), self.t),
            "attitude_final_rad": float(self.attitude[-1]),
            "attitude_max_rad": float(self.attitude.max()),
            "max_abs_momentum": float(np.abs(self.momentum).max()),
            "ee_final": self.ee_position[-1].tolist(),
        }

    def extra_columns(self) -> dict[str, np.ndarray]:
        """Extra ``trajectory.csv`` columns: reaction wrenches, attitude angle, end effector."""
        out: dict[str, np.ndarray] = {}
        for name, w in (("w_com", self.w_com), ("w_shoulder", self.w_shoulder)):
            for k, axis in enumerate(_WRENCH_AXES):
                out[f"{name}:{axis}"] = w[:, k]
        out["attitude_rad"] = self.attitude
        for k, axis in enumerate("xyz"):
            out[f"ee:{axis}"] = self.ee_position[:, k]
        return out


def evaluate_spatial_motion(servicer: ServicerModel, dynamics: SymbolicDynamics,
                            transcription: SpatialTranscription, t: np.ndarray,
                            xs: np.ndarray, us: np.ndarray, label: str = "") -> SpatialMotion:
    """Complete sampled states and torques with the dynamics' quantities (see :class:`SpatialMotion`).

    The sampled quaternions are renormalised (their largest deviation from
    unit norm is kept as ``quat_norm_error_samples``).

    Parameters
    ----------
    servicer, dynamics
        The spatial servicer and its symbolic dynamics.
    transcription
        The transcription the samples come from (its ``quantities`` function
        and initial attitude).
    t
        Sample times, s, shape ``(N,)``.
    xs
        States ``[q; v]`` in Pinocchio's coordinates, shape ``(N, nq + nv)``.
    us
        Arm joint torques, shape ``(N, n_arm)``.
    label
        Name of the motion in figures and tables.

    Returns
    -------
    SpatialMotion
    """
    nq = servicer.model.nq
    n = len(t)
    q = np.array(xs[:, :nq], dtype=float)
    norm = np.linalg.norm(q[:, 3:7], axis=1)
    norm_err = float(np.abs(norm - 1.0).max())
    q[:, 3:7] /= norm[:, None]
    v = np.array(xs[:, nq:], dtype=float)
    x_norm = np.column_stack([q, v])
    a, w_sh, w_com = (np.array(z).T for z in transcription.quantities.map(n)(x_norm.T, us.T))
    p_ee = np.array(dynamics.frame_placement(servicer.ee_frame).map(n)(q.T)[0]).T
    h = np.array(dynamics.momentum.map(n)(q.T, v.T)).T
    return SpatialMotion(t=t, q=q, v=v, tau=us, a=a, w_shoulder=w_sh, w_com=w_com, ee_position=p_ee,
                         momentum=h, attitude=attitude_angle(transcription.q0[3:7], q[:, 3:7]),
                         quat_norm_error_samples=norm_err, label=label)


@dataclass
class SpatialSolution:
    """One solved spatial problem; the same interface as the planar planner's result.

    Attributes
    ----------
    problem
        The space problem.
    servicer, dynamics
        The model side.
    transcription
        The OCP and its maps.
    solution
        The :class:`ffspace.ocp.Solution`.
    motion
        The solution sampled uniformly.
    checks
        ``quat_norm_error_mesh`` (at the mesh points, where the collocation
        conserves it), ``quat_norm_error_samples``, and the numeric-Pinocchio
        re-simulation errors ``pinocchio_max_q_error`` (``|difference(q_sim,
        q)|``), ``pinocchio_max_v_error``, ``pinocchio_ok``.
    status
        ``"optimal"`` only when the solver converged and both re-simulations
        (the optimiser's and numeric Pinocchio's) agree; else what happened.
    timing
        ``build_s``, ``solve_s``, ``total_s``.
    """

    problem: SpaceProblem
    servicer: Any
    dynamics: Any
    transcription: SpatialTranscription
    solution: Any
    motion: SpatialMotion
    checks: dict
    status: str
    timing: dict[str, float]
    info: dict = field(default_factory=dict)

    @property
    def optimal(self) -> bool:
        """Whether the solve converged and was verified."""
        return self.status == "optimal"

    def record(self) -> dict:
        """The ``solution.json`` object."""
        sol = self.solution
        metrics = self.motion.metrics()
        target = self.transcription.ee_target
        return {
            **contract_record(self.problem, sol, self.status, self.timing, metrics["attitude_final_rad"],
                              metrics["attitude_max_rad"], self.servicer.urdf_path),
            "base_kind": "spatial",
            "attitude_handling": "quaternion kinematics in the state; |quat| conserved by Gauss collocation",
            "checks": dict(self.checks),
            "mesh": {"intervals": sol.mesh.intervals, "degrees": list(sol.mesh.degrees),
                     "history": [{"iteration": m.iteration, "intervals": m.intervals, "error": m.error,
                                  "status": m.status, "nlp_iterations": m.nlp_iterations}
                                 for m in sol.mesh_history]},
            "metrics": metrics,
            "ee_target": None if target is None else {"position": target.position.tolist(), "rpy": target.rpy()},
        }

    def trajectory(self) -> Trajectory:
        """The :class:`ffspace.trajectory.Trajectory` (``q:``/``v:`` Pinocchio's, wrench extras)."""
        from ..trajectory import Trajectory

        m = self.motion
        return Trajectory.from_arrays(self.servicer, m.t, m.q, m.v, m.tau, extra=m.extra_columns())


def _mesh_point_quat_error(solution, nq: int) -> float:
    # state points: per interval its start and LG points, then the final point;
    # interval starts and the final point are where Gauss quadrature conserves |quat|
    X = solution.nodes.X
    idx, offset = [], 0
    for n in solution.mesh.degrees:
        idx.append(offset)
        offset += n + 1
    idx.append(X.shape[1] - 1)
    norms = np.linalg.norm(X[3:7, idx], axis=0)
    return float(np.abs(norms - 1.0).max())


def solve_spatial_problem(problem: SpaceProblem, servicer: ServicerModel, dynamics: SymbolicDynamics, *,
                          ee_target: EETarget | None = None,
                          base_pose0: Any = None, n_samples: int = N_SAMPLES, mesh: Mesh | None = None,
                          refine: bool = True, progress: Callable[[str], None] | None = None,
                          pinocchio_tol: float = 1e-5, steps_per_interval: int = 100,
                          guess: "SpatialSolution | None" = None, **solve_options) -> SpatialSolution:
    """Solve a spatial space problem with the Gauss pseudospectral method and check it.

    Parameters
    ----------
    problem
        The space problem (see :func:`build_spatial_ocp`).
    servicer, dynamics
        The :class:`ffspace.model.ServicerModel` (spatial base) and its
        :class:`ffspace.dynamics.SymbolicDynamics`.
    ee_target
        End-effector pose at tf, or ``None``.
    base_pose0
        Initial base pose, default identity.
    n_samples
        Uniform samples of the returned motion.
    mesh
        Initial mesh; default ``Mesh.uniform(intervals, degree)`` of the
        problem's solver options.
    refine
        Refine the mesh to the problem's tolerance (at most
        ``max_mesh_iterations`` times).
    progress
        Called with one line per mesh iteration.
    pinocchio_tol
        Largest accepted numeric-Pinocchio re-simulation error, relative to
        ``max(1, max |x|)`` like the optimiser's own check.
    steps_per_interval
        RK steps per mesh interval of that re-simulation.
    guess
        A previous :class:`SpatialSolution` of the same servicer and boundary
        conditions (e.g. the least-effort motion) to start from; default a
        smooth joint blend (towards an inverse-kinematics solution for a
        target) with the base at rest.
    **solve_options
        Passed on to :func:`ffspace.ocp.solve`.

    Returns
    -------
    SpatialSolution
        Never raises on an unconverged or unverified solve: ``status`` says so.

    Raises
    ------
    FFSpaceError
        On bad input (see :func:`build_spatial_ocp`).
    """
    from ..ocp import Mesh, MeshRefinement, solve

    start = time.perf_counter()
    tr = build_spatial_ocp(problem, servicer, dynamics, ee_target=ee_target, base_pose0=base_pose0)
    opts = problem.solver
    mesh = mesh if mesh is not None else Mesh.uniform(opts.intervals, opts.degree)
    refinement = MeshRefinement(tol=opts.tolerance, max_iterations=opts.max_mesh_iterations,
                                min_degree=min(4, min(mesh.degrees))) if refine else False
    t_guess = np.linspace(problem.t0, problem.tf, 41)
    xg, ug = tr.guess(t_guess)
    build_s = time.perf_counter() - start
    callback = None
    if progress is not None:
        def callback(rec):
            progress(f"mesh {rec.iteration}: {rec.intervals} intervals, {sum(rec.degrees)} LG points, "
                     f"{rec.n_variables} variables; {rec.nlp_iterations} iterations ({rec.status}), "
                     f"objective {rec.objective:.8g}, max rel. error {rec.error:.2e}, "
                     f"{rec.build_s + rec.solve_s:.2f} s")
    start_from = guess.solution if guess is not None else {"t": t_guess, "x": xg, "u": ug}
    sol = solve(tr.ocp, mesh=mesh, solver=opts.nlp_solver, refine=refinement,
                guess=start_from, callback=callback, **solve_options)
    t = np.linspace(problem.t0, problem.tf, n_samples)
    xs = np.atleast_2d(sol.x(t))
    us = np.atleast_2d(sol.u(t)).reshape(n_samples, -1)
    motion = evaluate_spatial_motion(servicer, dynamics, tr, t, xs, us, label=problem.objective.name)

    # independent check: numeric Pinocchio on the Lie group under the interpolated torques
    nq = servicer.model.nq
    breaks = sol.t0 + (sol.tf - sol.t0) * sol.mesh.breaks
    x_start = sol.x(sol.t0)
    q_start = x_start[:nq] / np.r_[np.ones(3), np.full(4, np.linalg.norm(x_start[3:7])),
                                   np.ones(nq - 7)]
    ts, q_sim, v_sim = resimulate_pinocchio(servicer, q_start, x_start[nq:], sol.u, breaks,
                                            steps_per_interval)
    x_pol = sol.x(ts)
    q_pol = x_pol[:, :nq].copy()
    q_pol[:, 3:7] /= np.linalg.norm(q_pol[:, 3:7], axis=1, keepdims=True)
    model = servicer.model
    dq = np.array([pin.difference(model, a, b) for a, b in zip(q_sim, q_pol)])
    scale_q = max(1.0, float(np.abs(x_pol[:, :nq]).max()))
    scale_v = np.maximum(1.0, np.abs(x_pol[:, nq:]).max(axis=0))
    q_err = float(np.abs(dq).max() / scale_q)
    v_err = float((np.abs(v_sim - x_pol[:, nq:]) / scale_v).max())
    checks = {
        "quat_norm_error_mesh": _mesh_point_quat_error(sol, nq),
        "quat_norm_error_samples": motion.quat_norm_error_samples,
        "quat_norm_error_pinocchio": float(np.abs(np.linalg.norm(q_sim[:, 3:7], axis=1) - 1.0).max()),
        "pinocchio_max_q_error": q_err,
        "pinocchio_max_v_error": v_err,
        "pinocchio_final_ee_error_m": None,
        "pinocchio_tol": pinocchio_tol,
        "pinocchio_ok": bool(q_err <= pinocchio_tol and v_err <= pinocchio_tol),
        "max_abs_momentum": float(np.abs(motion.momentum).max()),
    }
    if ee_target is not None:
        data = model.createData()
        pin.framesForwardKinematics(model, data, q_sim[-1])
        checks["pinocchio_final_ee_error_m"] = float(
            np.linalg.norm(data.oMf[servicer.ee_frame_id].translation - ee_target.position))
    status = contract_status(sol, checks_passed=bool(checks["pinocchio_ok"]))
    total = time.perf_counter() - start
    timing = {"build_s": build_s + float(sol.timing.get("build_s", 0.0)),
              "solve_s": float(sol.timing.get("solve_s", 0.0)),
              "verify_s": float(sol.timing.get("verify_s", 0.0)),
              "total_s": total}
    return SpatialSolution(problem=problem, servicer=servicer, dynamics=dynamics, transcription=tr,
                           solution=sol, motion=motion, checks=checks, status=status, timing=timing)


def write_spatial_solution_dir(out_dir: str | Path, result: SpatialSolution,
                               extra_files: Callable[[Path], None] | None = None,
                               html: bool = False) -> Path:
    """Write ``solution.json`` and ``trajectory.csv`` (and optionally ``playback.html``), atomically.

    Parameters
    ----------
    out_dir
        Results directory (replaced as a whole on success, untouched on failure).
    result
        The solved problem.
    extra_files
        Called with the temporary directory to add more files before the swap.
    html
        Also export the meshcat playback as ``playback.html``.

    Returns
    -------
    pathlib.Path
        ``out_dir``.
    """
    record = result.record()
    with atomic_output_dir(out_dir) as tmp:
        write_json(tmp / "solution.json", record)
        traj = result.trajectory()
        traj.write_csv(tmp / "trajectory.csv")
        if html:
            from ..viz.playback import export_html

            export_html(result.servicer, traj, tmp / "playback.html")
        if extra_files is not None:
            extra_files(tmp)
    return Path(out_dir)
