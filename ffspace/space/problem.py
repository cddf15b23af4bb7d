"""A free-floating manipulation problem, and the same problem bound to its servicer.

:class:`SpaceProblem` is what a problem file says, keyed by the URDF's joint
names and not yet checked against the model.  :meth:`SpaceProblem.bind` checks
it against a loaded :class:`~ffspace.model.ServicerModel` once and returns a
frozen :class:`BoundProblem`: the joint order, the bound arrays (the file's
bounds, else the URDF's limits), the boundary values and the targets, which
every later step (formulations, baseline, results) reads instead of
re-deriving them from name-keyed dictionaries.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import FFSpaceError, ModelError, ProblemFileError, ProblemFileErrors
from .actuation import ActuationOptions, BoundActuation, bind_actuation
from .collision.spec import CollisionSpec
from .objectives import ObjectiveSpec, parse_objective

if TYPE_CHECKING:  # pragma: no cover
    from ..model import ServicerModel
    from .capture.options import CaptureOptions, PostCaptureOptions
    from .target.table import TargetSpec

__all__ = [
    "BACKENDS",
    "BaselineOptions",
    "BoundProblem",
    "ConstraintOptions",
    "EVERY_JOINT",
    "KeepOutSphere",
    "NLP_SOLVERS",
    "EETarget",
    "SolverOptions",
    "SpaceProblem",
    "PLANAR_BASE_POSE_KEYS",
    "REACTION_NULL_KINDS",
    "REACTION_NULL_ROWS",
    "PLANAR_BASE_TWIST_KEYS",
    "SPATIAL_BASE_POSE_KEYS",
]

#: The key of a bound table that stands for every joint not named (``rate = 2.0`` in a file).
EVERY_JOINT = "*"

#: Keys of the planar base pose (CM position and attitude, inertial frame): m, m, rad.
PLANAR_BASE_POSE_KEYS = ("x", "y", "theta")
#: Keys of the planar base twist (CM velocity and angular rate, inertial frame).
PLANAR_BASE_TWIST_KEYS = ("vx", "vy", "omega")
#: Keys of a spatial base pose: position (m) and unit quaternion (Pinocchio order).
SPATIAL_BASE_POSE_KEYS = ("x", "y", "z", "qx", "qy", "qz", "qw")

_IDENTITY_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)

#: Dynamics backends a problem file may name (``[model] backend``): the same as
#: :data:`ffspace.dynamics.BACKENDS` (a test checks it), repeated so that reading a problem
#: file does not import the dynamics package.
BACKENDS = ("own", "pinocchio")

#: What ``[constraints] reaction_null`` may hold zero: the moment on the base, or the whole wrench.
REACTION_NULL_KINDS = ("attitude", "wrench")

#: Rows each kind holds, by base kind: the size of the reaction it zeroes.
REACTION_NULL_ROWS = {("planar", "attitude"): 1, ("planar", "wrench"): 3, ("spatial", "attitude"): 3,
                      ("spatial", "wrench"): 6}

#: NLP back ends a problem file may name (``[solver] nlp_solver``).
NLP_SOLVERS = ("ipopt", "sqp-proxqp", "sqpmethod-proxqp", "snopt")


@dataclass(frozen=True)
class SolverOptions:
    """How to transcribe and solve the problem (the ``[solver]`` table).

    Attributes
    ----------
    formulation
        Planar base: ``"reduced"`` (base translation eliminated through
        linear-momentum conservation) or ``"full"``.  A spatial base has one
        formulation and refuses any other value than the default.
    nlp_solver
        NLP back end passed to :func:`ffspace.ocp.solve`.
    tolerance
        Mesh-refinement tolerance (relative defect of the collocated dynamics);
        default 1e-5.
    intervals
        Number of mesh intervals of the initial mesh; None (default): 8 (see :meth:`first_mesh`).
    degree
        Collocation points per interval of the initial mesh; None (default): 5.
    max_mesh_iterations
        Cap on mesh-refinement iterations; default 12 (free where refinement converges earlier).
    verify_tolerance
        Largest relative state error of the re-simulation for the solution
        to count as verified; default 1e-4 (of ``max(1, |x|)``: 1e-4 rad on an
        attitude, where torques saturate on part of an interval the
        re-simulation of a GPM solution drifts by a few 1e-5 even when the
        collocation defect is 1e-7).
    switch_times
        Re-solve once with the switch times of bang-bang torques as unknowns
        before refining further (:mod:`ffspace.ocp.switching`).
    time_limit
        Wall seconds for the whole solve (every mesh, the least-effort reference included), or
        None: no mesh starts after it and IPOPT stops the running one; what was found is written,
        not optimal, with the reason.
    mode_penalty
        Weight of the penalty on motion the mesh does not resolve
        (:attr:`ffspace.ocp.MeshRefinement.mode_penalty`), relative to the cost at each mesh's
        guess; 0 turns it off.  It vanishes as the mesh resolves the motion (the paper's
        optimum moves by 1e-12 relative); on the generated arms of ``benchmarks/`` it keeps
        the first meshes from motions a tenth as costly as the true one (docs/robustness.md).
    """

    formulation: str = "reduced"
    nlp_solver: str = "ipopt"
    tolerance: float = 1e-5
    intervals: int | None = None
    degree: int | None = None
    max_mesh_iterations: int = 12
    verify_tolerance: float | None = 1e-4
    switch_times: bool = True
    time_limit: float | None = None
    mode_penalty: float = 1.0

    def first_mesh(self, attitude_bound: bool) -> tuple[int, int]:
        """Intervals and LG points per interval of the first mesh, the defaults filled in.

        8 x 5 (40 points).  On a 10-point interval an NLP finds motion that meets the dynamics
        at the LG points only, oscillating between them: least effort under a tight attitude
        bound meets the bound that way (node torques alternating in sign, error estimates of
        0.5-20 on the first meshes; docs/explanation/measured-limits.md: Kinova 140 s -> 14 s,
        SO-ARM100 112 s -> 7 s, UR3 22 s -> 7.5 s against 4 x 10), and so do the disturbance
        objectives and arms of uneven inertia without a bound; 5-point intervals leave it less
        room.  On the 70 generated cases of ``benchmarks/robustness_servicers.py`` (one run,
        side by side with 4 x 10, the same load): 47 optimal against 43, six gained and two
        lost (docs/robustness.md).  ``attitude_bound`` is kept for the callers: the bound
        also sets :attr:`~ffspace.ocp.MeshRefinement.keep_density`.
        """
        intervals, degree = 8, 5
        return (self.intervals if self.intervals is not None else intervals,
                self.degree if self.degree is not None else degree)


@dataclass(frozen=True)
class BaselineOptions:
    """Gains of the transpose-Jacobian PD baseline (see :mod:`.baseline`).

    Attributes
    ----------
    kp
        Cartesian stiffness on the end-effector position error, N/m.
    kd
        Cartesian damping on the end-effector velocity, N s/m.
    settle_tolerance
        The end effector has settled once its position error stays below
        this distance, m.
    """

    kp: float = 200.0
    kd: float = 170.0
    settle_tolerance: float = 0.01


@dataclass(frozen=True)
class KeepOutSphere:
    """A ball the end-effector frame origin must stay out of, fixed in the base link's frame.

    Attributes
    ----------
    center
        Centre in the base link frame (the URDF's base link), m, shape ``(3,)``
        (for a planar base the plane is the base frame's x-y plane).
    radius
        m, > 0.
    """

    center: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class ConstraintOptions:
    """Constraints beyond the bounds (the ``[constraints]`` table).

    Attributes
    ----------
    attitude_final_max
        Largest accepted base attitude change at tf, rad (planar ``|theta_f -
        theta_0|``, spatial the rotation angle), or ``None``.
    attitude_max
        Largest accepted base attitude change at any time, rad (a path
        constraint at the collocation points), or ``None``.
    keep_out
        Balls the end effector stays out of, in the base frame.
    reaction_null
        Reaction-null-space motion: ``"attitude"`` keeps the moment of the arm (and wheels)
        on the base about its CM zero at every collocation point, ``"wrench"`` the whole
        wrench, force too; ``None`` (default) neither.  An arm of ``n`` joints has ``n - k``
        such directions, ``k`` the rows held (planar: 1 or 3; spatial: 3 or 6); none is
        refused (:meth:`SpaceProblem.bind`).
    """

    attitude_final_max: float | None = None
    attitude_max: float | None = None
    keep_out: tuple[KeepOutSphere, ...] = ()
    reaction_null: str | None = None

    def __post_init__(self) -> None:
        """Refuse a bound that is not a positive angle (the constraint rows are divided by it)."""
        for key in ("attitude_final_max", "attitude_max"):
            value = getattr(self, key)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ProblemFileError(None, f"constraints.{key}", f"expected a positive angle, rad, got {value!r}")
        if self.reaction_null not in (None, *REACTION_NULL_KINDS):
            raise ProblemFileError(None, "constraints.reaction_null",
                                   f"expected one of {', '.join(map(repr, REACTION_NULL_KINDS))}, got "
                                   f"{self.reaction_null!r}")
        for k, sphere in enumerate(self.keep_out):
            if not sphere.radius > 0.0:
                raise ProblemFileError(None, f"constraints.keep_out[{k}].radius",
                                       f"expected a positive radius, m, got {sphere.radius!r}")

    @property
    def active(self) -> bool:
        """Whether any constraint is set."""
        return (self.attitude_final_max is not None or self.attitude_max is not None or bool(self.keep_out)
                or self.reaction_null is not None)


@dataclass(frozen=True)
class EETarget:
    """End-effector pose to reach at ``tf``, in the inertial (world) frame.

    Attributes
    ----------
    position
        Target position of the end-effector frame origin, m: shape ``(3,)``
        for a spatial base, ``(2,)`` (inertial x, y) for a planar one.
    rotation
        Target orientation as a rotation matrix (world from frame), or
        ``None`` to leave the orientation free (spatial base only).
    """

    position: np.ndarray
    rotation: np.ndarray | None = None

    @classmethod
    def from_rpy(cls, position: Sequence[float], rpy: Sequence[float] | None = None) -> EETarget:
        """Build from a position (m) and optional roll-pitch-yaw angles (rad, URDF convention).

        Parameters
        ----------
        position
            ``(x, y, z)``, m; ``(x, y)`` for a planar base.
        rpy
            ``(roll, pitch, yaw)``, rad, or ``None``.

        Returns
        -------
        EETarget

        Raises
        ------
        ModelError
            If a vector does not have three (position: two or three) finite entries.
        """
        import pinocchio as pin

        arr = np.asarray(position, dtype=float).ravel()
        p = arr if arr.size == 2 and np.all(np.isfinite(arr)) else _finite3(position, "end-effector target position")
        rot = None if rpy is None else pin.rpy.rpyToMatrix(*_finite3(rpy, "end-effector target rpy"))
        return cls(position=p, rotation=rot)

    def rpy(self) -> list[float] | None:
        """Roll-pitch-yaw of :attr:`rotation` (rad), or ``None``."""
        import pinocchio as pin

        return None if self.rotation is None else pin.rpy.matrixToRpy(self.rotation).tolist()


def _finite3(values: Any, what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float).ravel()
    if arr.size != 3 or not np.all(np.isfinite(arr)):
        raise ModelError(f"{what}: expected three finite numbers, got {[float(x) for x in np.ravel(values)]}")
    return arr


@dataclass(frozen=True)
class SpaceProblem:
    """A free-floating manipulation problem, as read from a problem file.

    Joint-keyed dictionaries use the URDF joint names.  Nothing here is
    checked against the URDF yet: :meth:`bind` does that.

    Attributes
    ----------
    path
        The problem file (``None`` for a problem built in code).
    urdf
        The servicer URDF, absolute.
    base
        Floating-base kind to add to a plain arm URDF, or ``None``.
    ee_frame
        End-effector frame name, or ``None`` for the model's default.
    backend
        Implementation of the dynamics (``[model] backend``, one of :data:`BACKENDS`):
        ``"own"`` (ffspace's transcription) or ``"pinocchio"`` (Pinocchio's C++
        algorithms on ``casadi::SX``, see :class:`ffspace.dynamics.SymbolicDynamics`).
    t0, tf
        Time horizon, s.
    objective
        The objective (a weighted sum of named terms).
    initial, final
        Boundary conditions: ``{"joints": {...}, "joint_rates": {...},
        "base_pose": {...}, "base_twist": {...}}``; an absent entry is free.
    torque_bounds
        ``{joint: max_abs}``, N m; the key :data:`EVERY_JOINT` (``"*"``) bounds every
        joint not named (``[bounds] torque = 20.0``), before the URDF's effort limits.
    position_bounds
        ``{joint: (lo, hi)}``, rad.
    rate_bounds
        ``{joint: max_abs}``, rad/s; the key :data:`EVERY_JOINT` (``"*"``) bounds every
        joint not named (``[bounds] rate = 2.0``).
    torque_rate_bounds
        Joint torque rate limits, N m / s (``[bounds] torque_rate``): one value
        for every joint ``(r,)``, one per arm joint in the URDF's (Pinocchio)
        joint order, or ``{joint: max_abs}``; ``None`` for none.  Checked
        against the joints by :meth:`bind`.
    torque_state
        Write the joint torques as states and their rates as controls even
        without a rate limit or a ``torque_rate`` term (the pipeline sets it
        for the reference motion of such a problem, so both motions have the
        same representation).
    ee_target
        End-effector pose at tf (``[target] ee_position``, ``ee_rpy``), or ``None``.
    arm_targets
        End-effector poses at tf per arm of a servicer with several (``[target.ARM]``): arm name
        -> target; checked against the servicer's arms by :meth:`bind`.
    target_body
        A target body to capture (``[target]`` with ``urdf`` or ``mass``), or ``None``; its base
        kind is checked by :meth:`bind`, which refuses it without :attr:`capture`.
    capture, post_capture
        The ``[capture]`` and ``[post_capture]`` tables (:mod:`ffspace.space.capture`), or ``None``;
        a capture problem is solved by :func:`ffspace.space.capture.solve_capture`.
    tf_bounds
        ``(lower, upper)`` for a free final time (``[time] tf = [lo, hi]``; ``tf``
        is then the midpoint, the first guess), or ``None`` for a fixed one.
    constraints
        The ``[constraints]`` table.
    normalise
        Divide each objective term by its value at the least-effort motion
        (``[objective] normalise``, see :mod:`.reference`).
    regularisation
        Relative size of the effort term added to a singular objective,
        ``None`` for automatic (``[objective] regularisation``, see :mod:`.reference`).
    solver, baseline
        Options.
    actuation
        The ``[actuation]`` table: the mode (free floating by default), the wheels
        (:mod:`.actuation`).
    collision
        Obstacles and collision options (``[[obstacles]]``, ``[collision]``), or ``None``: no
        collision constraint nor check.
    collision_smooth_margin
        The margin the smooth clearance rows keep, m, when it differs from ``collision.margin``
        (the pipeline raises it when the exact check finds the plan too close between nodes).
    """

    path: Path | None
    urdf: Path
    base: str | None
    ee_frame: str | None
    t0: float
    tf: float
    objective: ObjectiveSpec
    initial: dict[str, dict[str, float]]
    final: dict[str, dict[str, float]]
    torque_bounds: dict[str, float]
    position_bounds: dict[str, tuple[float, float]]
    rate_bounds: dict[str, float] = field(default_factory=dict)
    torque_rate_bounds: tuple[float, ...] | dict[str, float] | None = None
    torque_state: bool = False
    ee_target: EETarget | None = None
    arm_targets: dict[str, EETarget] = field(default_factory=dict)
    target_body: TargetSpec | None = None
    capture: CaptureOptions | None = None
    post_capture: PostCaptureOptions | None = None
    tf_bounds: tuple[float, float] | None = None
    constraints: ConstraintOptions = ConstraintOptions()
    normalise: bool = False
    regularisation: float | None = None
    solver: SolverOptions = SolverOptions()
    baseline: BaselineOptions = BaselineOptions()
    backend: str = "own"
    actuation: ActuationOptions = ActuationOptions()
    collision: CollisionSpec | None = None
    collision_smooth_margin: float | None = None

    def with_objective(self, objective: str | ObjectiveSpec) -> SpaceProblem:
        """Return a copy with another objective.

        Parameters
        ----------
        objective
            An objective name, a weighted-sum expression, or a spec.

        Returns
        -------
        SpaceProblem
            The same problem with the new objective.

        Raises
        ------
        ChoiceError
            If a term of the objective is unknown.
        """
        spec = objective if isinstance(objective, ObjectiveSpec) else parse_objective(objective)
        return replace(self, objective=spec)

    def with_solver(self, **changes: Any) -> SpaceProblem:
        """Return a copy with some solver options changed (keyword names of :class:`SolverOptions`)."""
        return replace(self, solver=replace(self.solver, **changes))

    @property
    def uses_torque_state(self) -> bool:
        """Whether the torques are states (a rate limit, a ``torque_rate`` term, or :attr:`torque_state`)."""
        return self.torque_state or self.torque_rate_bounds is not None or self.objective.has_rate_cost

    def _torque_rate_max(self, joints: tuple[str, ...]) -> np.ndarray | None:
        """The rate limits per joint, N m / s (``inf`` where none), or ``None`` when torques are controls."""
        if not self.uses_torque_state:
            return None
        limits = self.torque_rate_bounds
        if limits is None:
            return np.full(len(joints), math.inf)
        key = "bounds.torque_rate"
        if isinstance(limits, Mapping):
            values = np.array([float(limits.get(j, math.inf)) for j in joints])
        else:
            values = np.asarray(limits, dtype=float).ravel()
            if values.size == 1:
                values = np.full(len(joints), float(values[0]))
            elif values.size != len(joints):
                raise ProblemFileError(self.path, key,
                                       f"expected one value for all joints or one per arm joint ({len(joints)}: "
                                       f"{', '.join(joints)}), got {values.size}")
        for name, value in zip(joints, values):
            if not value > 0:  # NaN fails too
                raise ProblemFileError(self.path, f"{key}.{name}",
                                       f"needs a positive limit (N m / s), got {value:g}")
        return values

    def bind(self, servicer: ServicerModel) -> BoundProblem:
        """Check the problem against its servicer and fix everything the later steps read.

        Every joint named in the file must be an arm joint; every joint needs
        an initial position and a final one (unless an end-effector target
        fixes the final pose); boundary positions lie inside the position
        bounds (the file's, else the URDF's); every joint has a positive
        torque bound (the file's, else the URDF's effort limit); the base
        keys fit the servicer's base kind.

        Parameters
        ----------
        servicer
            The loaded servicer model.

        Returns
        -------
        BoundProblem
            The frozen, checked problem.

        Raises
        ------
        ProblemFileError
            Naming the file, the key and the problem; a :class:`ProblemFileErrors`
            (one line each) when several of the independent checks fail.
        """
        joints = tuple(servicer.arm_joint_names)
        # a wheel's angle is irrelevant (an axisymmetric rotor): 0 at t0 unless given, free at tf
        wheels = set(servicer.wheel_joint_names)
        # the checks against the servicer are independent of each other: every problem they find
        # is reported in one run, one line each (a 6-joint arm without effort limits used to take
        # six runs to learn its six missing torque bounds)
        problems: list[FFSpaceError] = list(self._unknown_joint_names(joints, tuple(servicer.wheel_joint_names)))
        capture = self.capture
        if (self.tf_bounds is None and any(name == "time" for name, _ in self.objective.terms)
                and (capture is None or capture.fixed)):
            # a fixed horizon makes the term a constant: the user meant a free final time
            problems.append(ProblemFileError(self.path, "objective.name",
                                             f"the term 'time' of {self.objective.name!r} needs a free final "
                                             f"time: give [time] tf = [lower, upper] in s (it is fixed at "
                                             f"{self.tf:g} s)"))
        initial_joints = self.initial.get("joints", {})
        final_joints = self.final.get("joints", {})
        missing = [j for j in joints if j not in initial_joints and j not in wheels]
        if missing:
            problems.append(ProblemFileError(self.path, "initial.joints",
                                             f"no initial position for joint(s) {', '.join(missing)}"))
        targeted: set[str] = set()  # the joints of the arms with a [target.ARM]
        arm_names = tuple(arm.name for arm in servicer.arms) if self.arm_targets else ()
        for name in self.arm_targets:
            if name not in arm_names:
                problems.append(ProblemFileError(
                    self.path, f"target.{name}", f"no arm {name!r} on the servicer; its arms are: "
                    f"{', '.join(arm_names)}" + ("" if len(arm_names) > 1 else
                                                  " (one arm: give its goal in [target] itself)")))
            else:
                targeted.update(servicer.arm(name).joint_names)
        missing = [j for j in joints if j not in final_joints and j not in wheels and j not in targeted]
        if missing and self.ee_target is None and capture is None and set(self.arm_targets) <= set(arm_names):
            problems.append(ProblemFileError(
                self.path, "final.joints", f"no final position for joint(s) {', '.join(missing)}"
                + (" (and no end-effector [target])" if servicer.base_kind == "spatial" else "")))
        lo_urdf, hi_urdf = servicer.position_limits_arm
        effort = servicer.effort_limits_arm
        lo = np.empty(len(joints))
        hi = np.empty(len(joints))
        torque = np.empty(len(joints))
        every_torque = self.torque_bounds.get(EVERY_JOINT)
        unbounded = []
        for i, name in enumerate(joints):
            lo[i], hi[i] = self.position_bounds.get(name, (float(lo_urdf[i]), float(hi_urdf[i])))
            if name in wheels and name not in self.position_bounds:
                # a wheel written as revolute (spatial base) carries an unreachable range; as a box it would
                # make the NLP's scaling of the angle (box half-width) 1e6
                lo[i], hi[i] = -math.inf, math.inf
            if name in self.torque_bounds:
                torque[i] = self.torque_bounds[name]
            elif name in wheels:  # a wheel's motor limit, not the arm's "every joint" bound
                torque[i] = float(effort[i])
            elif every_torque is not None:
                torque[i] = every_torque
            elif math.isfinite(float(effort[i])) and effort[i] > 0:
                torque[i] = float(effort[i])
            else:
                unbounded.append(name)
        if unbounded:
            example = ", ".join(f"{name} = ..." for name in unbounded[:2]) + (", ..." if len(unbounded) > 2 else "")
            problems.append(ProblemFileError(
                self.path, "bounds.torque",
                f"no torque bound in the file and no positive effort limit in the URDF for joint(s) "
                f"{', '.join(unbounded)}: give [bounds] torque = N (N m, every joint) or torque = {{ {example} }}"))
        for side, values in (("initial", initial_joints), ("final", final_joints)):
            for i, name in enumerate(joints):
                if name in values and not lo[i] <= values[name] <= hi[i]:
                    from ._reach import is_prismatic

                    prismatic = is_prismatic(servicer.model.joints[servicer.arm_joint_ids[i]])
                    unit = "m" if prismatic else "rad"
                    # (degrees written as radians, the likeliest slip: said when the value is over
                    # half a turn and would fit as degrees)
                    hint = ("; angles in a problem file are radians: if degrees were meant, "
                            f"{values[name]:g} deg is {math.radians(values[name]):.6g} rad"
                            if not prismatic and abs(values[name]) > math.pi
                            and lo[i] <= math.radians(values[name]) <= hi[i] else "")
                    problems.append(ProblemFileError(
                        self.path, f"{side}.joints.{name}",
                        f"{values[name]:g} {unit} is outside the joint's position bounds "
                        f"[{lo[i]:g}, {hi[i]:g}] {unit}{hint}"))
        v_arm0 = np.array([self.initial.get("joint_rates", {}).get(j, 0.0) for j in joints])
        actuation, actuation_problems = bind_actuation(self.actuation, servicer, self.path,
                                                       tuple(self.objective.weights), v_arm0, self.uses_torque_state)
        problems += actuation_problems
        null = self.constraints.reaction_null
        if null is not None:
            rows = REACTION_NULL_ROWS[(servicer.base_kind, null)]
            n_arm = len(joints) - len(wheels)
            if n_arm <= rows:
                problems.append(ProblemFileError(
                    self.path, "constraints.reaction_null",
                    f"{null!r} holds {rows} reaction component(s) of a {servicer.base_kind} base at zero, and the "
                    f"arm has {n_arm} joint(s): {n_arm} - {rows} = {n_arm - rows} reaction-null-space directions, "
                    "none to move in (an arm needs more joints than the components held)"))
        if self.target_body is not None and capture is None:
            problems.append(self._refuse_target_body(servicer.base_kind))
        elif self.target_body is not None:
            from .capture.options import check_for_base

            for check in (lambda: self.target_body.body(servicer.base_kind),  # type: ignore[union-attr]
                          lambda: check_for_base(capture, servicer.base_kind, self.path)):  # type: ignore[arg-type]
                try:
                    check()
                except ProblemFileError as exc:
                    problems.append(exc)
        ProblemFileErrors.raise_all(problems)
        every = self.rate_bounds.get(EVERY_JOINT, math.inf)
        rate = np.array([self.rate_bounds.get(j, every) for j in joints])
        for name, index, limit in zip(servicer.wheel_joint_names, servicer.wheel_indices,
                                      servicer.wheel_speed_limits):
            # the wheel's speed limit always holds (a file's rate bound may tighten it)
            rate[index] = min(float(self.rate_bounds.get(name, limit)), float(limit))
        q_arm0 = np.array([initial_joints.get(j, 0.0) for j in joints])
        q_armf = np.array([final_joints.get(j, math.nan) for j in joints])
        v_armf = np.array([self.final.get("joint_rates", {}).get(j, math.nan) for j in joints])
        if servicer.base_kind == "planar":
            base = self._planar_base()
        else:
            base = self._spatial_base()
        arm_targets = tuple((servicer.arm(name).ee_frame, self._arm_target_fits(name, target, servicer.base_kind))
                            for name, target in self.arm_targets.items())
        return BoundProblem(problem=self, base_kind=servicer.base_kind, joint_names=joints, arm_targets=arm_targets,
                            q_arm0=q_arm0, v_arm0=v_arm0, q_armf=q_armf, v_armf=v_armf,
                            position_lb=lo, position_ub=hi, rate_max=rate, torque_max=torque,
                            torque_rate_max=self._torque_rate_max(joints), actuation=actuation, **base)

    def _arm_target_fits(self, name: str, target: EETarget, base_kind: str) -> EETarget:
        """``[target.NAME]`` against the base kind: ``[x, y]`` planar (no ``ee_rpy``), ``[x, y, z]`` spatial."""
        if base_kind == "planar" and (target.position.size != 2 or target.rotation is not None):
            raise ProblemFileError(self.path, f"target.{name}", "a planar base's end-effector target is "
                                   "ee_position = [x, y] (m, inertial plane) without ee_rpy")
        if base_kind == "spatial" and target.position.size != 3:
            raise ProblemFileError(self.path, f"target.{name}.ee_position",
                                   "a spatial base's end-effector target needs [x, y, z] (m, world frame)")
        return target

    def _refuse_target_body(self, base_kind: str) -> FFSpaceError:
        """The problem with a target body: its keys against the base kind first, else that capture is not built."""
        assert self.target_body is not None
        try:
            self.target_body.body(base_kind)
        except ProblemFileError as exc:
            return exc
        # the table is read and checked, but nothing would use it: saying so beats solving without it
        return ProblemFileError(self.path, "target",
                                "a target body to capture (urdf / mass, initial_pose, initial_twist) without "
                                "[capture] is not supported yet: give [capture] time = ... to capture it "
                                "(docs/capture.md); for an end-effector goal at tf give [target] ee_position "
                                "instead")

    def _unknown_joint_names(self, joint_names: tuple[str, ...],
                             wheel_names: tuple[str, ...] = ()) -> list[ProblemFileError]:
        """A problem for each joint the file names that the URDF's arm (or its wheels) does not have."""
        known = set(joint_names)
        wheels = set(wheel_names)
        listed = ", ".join(name for name in joint_names if name not in wheels)
        if wheels:
            listed += "; its wheels: " + ", ".join(name for name in joint_names if name in wheels)
        tables = [(f"{side}.{key}", getattr(self, side).get(key, {}))
                  for side in ("initial", "final") for key in ("joints", "joint_rates")]
        tables += [("bounds.torque", {k: v for k, v in self.torque_bounds.items() if k != EVERY_JOINT}),
                   ("bounds.position", self.position_bounds),
                   ("bounds.rate", {k: v for k, v in self.rate_bounds.items() if k != EVERY_JOINT})]
        if isinstance(self.torque_rate_bounds, Mapping):
            tables.append(("bounds.torque_rate", self.torque_rate_bounds))
        return [ProblemFileError(self.path, f"{where}.{name}",
                                 f"the URDF has no arm joint {name!r}; its arm joints are: {listed}")
                for where, table in tables for name in table if name not in known]

    def _base_values(self, side: str, key: str, allowed: tuple[str, ...], kind: str) -> dict[str, float]:
        values = getattr(self, side).get(key, {})
        unknown = sorted(set(values) - set(allowed))
        if unknown:
            raise ProblemFileError(self.path, f"{side}.{key}.{unknown[0]}",
                                   f"unknown key; a {kind} base's {key} has {', '.join(allowed)}")
        return dict(values)

    def _planar_base(self) -> dict[str, Any]:
        target = self.ee_target
        if target is not None and (target.position.size != 2 or target.rotation is not None):
            raise ProblemFileError(self.path, "target",
                                   "a planar base's end-effector target is ee_position = [x, y] (m, inertial "
                                   "plane) without ee_rpy")
        pose0 = self._base_values("initial", "base_pose", PLANAR_BASE_POSE_KEYS, "planar")
        twist0 = self._base_values("initial", "base_twist", PLANAR_BASE_TWIST_KEYS, "planar")
        posef = self._base_values("final", "base_pose", PLANAR_BASE_POSE_KEYS, "planar")
        twistf = self._base_values("final", "base_twist", PLANAR_BASE_TWIST_KEYS, "planar")
        return {
            "base_pose0": np.array([pose0.get(k, 0.0) for k in PLANAR_BASE_POSE_KEYS]),
            "base_twist0": np.array([twist0.get(k, 0.0) for k in PLANAR_BASE_TWIST_KEYS]),
            "base_posef": np.array([posef.get(k, math.nan) for k in PLANAR_BASE_POSE_KEYS]),
            "base_twistf": np.array([twistf.get(k, math.nan) for k in PLANAR_BASE_TWIST_KEYS]),
            "ee_target": target,
        }

    def _spatial_base(self) -> dict[str, Any]:
        for side, key in (("initial", "base_twist"), ("final", "base_pose"), ("final", "base_twist")):
            if key in getattr(self, side):
                raise ProblemFileError(self.path, f"{side}.{key}",
                                       "not supported for a spatial base: the base is unactuated, starts with "
                                       "zero momentum and ends where the motion takes it")
        if self.ee_target is not None and self.ee_target.position.size != 3:
            raise ProblemFileError(self.path, "target.ee_position",
                                   "a spatial base's end-effector target needs [x, y, z] (m, world frame)")
        if self.solver.formulation != SolverOptions.formulation:
            raise ProblemFileError(self.path, "solver.formulation",
                                   "applies to a planar base only (a spatial base has one formulation: "
                                   "Pinocchio's configuration and velocity as states)")
        raw = self._base_values("initial", "base_pose", SPATIAL_BASE_POSE_KEYS, "spatial")
        values = dict(zip(SPATIAL_BASE_POSE_KEYS, _IDENTITY_POSE))
        values.update(raw)
        pose = np.array([values[k] for k in SPATIAL_BASE_POSE_KEYS])
        norm = float(np.linalg.norm(pose[3:]))
        if not abs(norm - 1.0) < 1e-6:
            raise ProblemFileError(self.path, "initial.base_pose",
                                   f"the quaternion (qx, qy, qz, qw) must be unit, its norm is {norm:.9g}")
        return {"base_pose0": pose, "base_twist0": None, "base_posef": None, "base_twistf": None,
                "ee_target": self.ee_target}


@dataclass(frozen=True, eq=False)
class BoundProblem:
    """A :class:`SpaceProblem` checked against its servicer (from :meth:`SpaceProblem.bind`).

    Arrays follow the servicer's arm joints in Pinocchio order.

    Attributes
    ----------
    problem
        The unbound problem (file, objective, horizon, options).
    base_kind
        ``"planar"`` or ``"spatial"``.
    joint_names
        Arm joints, Pinocchio order.
    q_arm0, v_arm0
        Initial joint positions (rad or m) and rates (default rest).
    q_armf, v_armf
        Final joint positions and rates, NaN where free.
    position_lb, position_ub
        Joint position bounds (the file's, else the URDF's; may be infinite).
    rate_max
        Joint rate bounds, ``inf`` where none.
    torque_max
        Joint torque bounds, N m (positive, finite).
    torque_rate_max
        Joint torque rate limits, N m / s (``inf`` where none), when the
        torques are states and their rates the controls; ``None`` when the
        torques are the controls.
    base_pose0
        Planar: ``(x, y, theta)`` of the base CM; spatial: ``(x, y, z, qx,
        qy, qz, qw)`` of the base frame.
    base_twist0
        Planar: ``(vx, vy, omega)`` of the base CM, inertial; spatial ``None``
        (the base twist that makes the total momentum zero).
    base_posef, base_twistf
        Planar: final base pose and twist, NaN where free; spatial ``None``.
    ee_target
        End-effector target at tf (spatial), or ``None``.
    arm_targets
        ``(ee_frame, target)`` per arm with a ``[target.ARM]`` (a servicer with several arms).
    actuation
        The ``[actuation]`` table bound to the servicer's wheels (free floating by default).
    """

    problem: SpaceProblem
    base_kind: str
    joint_names: tuple[str, ...]
    q_arm0: np.ndarray
    v_arm0: np.ndarray
    q_armf: np.ndarray
    v_armf: np.ndarray
    position_lb: np.ndarray
    position_ub: np.ndarray
    rate_max: np.ndarray
    torque_max: np.ndarray
    base_pose0: np.ndarray
    torque_rate_max: np.ndarray | None = None
    base_twist0: np.ndarray | None = None
    base_posef: np.ndarray | None = None
    base_twistf: np.ndarray | None = None
    ee_target: EETarget | None = None
    actuation: BoundActuation | None = None
    arm_targets: tuple[tuple[str, EETarget], ...] = ()

    def __post_init__(self) -> None:
        for name in ("q_arm0", "v_arm0", "q_armf", "v_armf", "position_lb", "position_ub", "rate_max",
                     "torque_max", "torque_rate_max", "base_pose0", "base_twist0", "base_posef", "base_twistf"):
            value = getattr(self, name)
            if value is not None:
                value.setflags(write=False)  # frozen means frozen: later steps cannot edit the bounds

    @property
    def t0(self) -> float:
        """Start time, s."""
        return self.problem.t0

    @property
    def tf(self) -> float:
        """Final time, s."""
        return self.problem.tf

    @property
    def objective(self) -> ObjectiveSpec:
        """The objective."""
        return self.problem.objective

    @property
    def solver(self) -> SolverOptions:
        """Solver options."""
        return self.problem.solver

    @property
    def tf_bounds(self) -> tuple[float, float] | None:
        """``(lower, upper)`` of a free final time, or ``None``."""
        return self.problem.tf_bounds

    @property
    def constraints(self) -> ConstraintOptions:
        """The ``[constraints]`` table."""
        return self.problem.constraints

    @property
    def n_arm(self) -> int:
        """Number of arm joints."""
        return len(self.joint_names)

    def with_objective(self, objective: str | ObjectiveSpec) -> BoundProblem:
        """The same bound problem with another objective (the binding does not depend on it)."""
        return replace(self, problem=self.problem.with_objective(objective))

    def with_solver(self, **changes: Any) -> BoundProblem:
        """The same bound problem with some solver options changed."""
        return replace(self, problem=self.problem.with_solver(**changes))

    def torque_bounds(self) -> Mapping[str, float]:
        """``{joint: max_abs}``, N m, for reports and figures."""
        return dict(zip(self.joint_names, (float(x) for x in self.torque_max)))
