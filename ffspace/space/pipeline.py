"""One pipeline for every base: problem -> servicer -> formulation -> GPM solve -> checked motion.

``SpaceProblem --bind--> BoundProblem --Formulation.transcribe--> SpaceOCP
--ffspace.ocp.solve--> Solution --Formulation.motion/check--> SpaceSolution``

:func:`load_context` does the model work once (URDF, dynamics, formulation,
binding), so that several objectives can be solved on one servicer;
:func:`solve` builds and solves one problem.  The formulation is picked from
the servicer's base kind, never from the problem file's keys.  Writing
results and drawing figures is done above this layer (:mod:`ffspace.results`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ChoiceError, FrameError, ModelError, ProblemFileError
from ..trajectory import Trajectory
from .baseline import BaselineResult, simulate_transpose_jacobian
from .formulations import Formulation, PlanarFormulation, SpaceOCP, formulation_for
from .formulations.base import adapt_guess, clipped_guess, samples_as_guess, split_torque_samples
from .formulations.planar import initial_full_state
from .objectives import parse_objective
from .problem import BoundProblem, SpaceProblem
from .record import contract_record, contract_status, diagnose
from .reference import (
    accel_inertia_ref,
    effective_objective,
    needs_reference,
    regularisation_weight,
    regularised_without_reference,
    term_values,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..dynamics import SymbolicDynamics
    from ..model import ServicerModel
    from ..ocp import Mesh, Solution
    from .motion import Motion

__all__ = ["N_SAMPLES", "SpaceContext", "SpaceSolution", "baseline_record", "load_context", "load_problem_servicer",
           "run_baseline", "solve"]

#: Uniform samples of a solved motion (trajectory.csv; the contract asks for >= 2000).
N_SAMPLES = 2001


@dataclass(frozen=True, eq=False)
class SpaceContext:
    """The model side of a problem, built once: servicer, dynamics, formulation, binding.

    Attributes
    ----------
    servicer
        The loaded servicer.
    dynamics
        Its symbolic dynamics.
    formulation
        The formulation of its base kind.
    bound
        The problem bound to the servicer.
    build_s
        Wall time spent building all this, s.
    """

    servicer: ServicerModel
    dynamics: SymbolicDynamics
    formulation: Formulation
    bound: BoundProblem
    build_s: float


def load_problem_servicer(problem: SpaceProblem, yourdfpy_check: bool = True) -> ServicerModel:
    """The servicer of a problem file: its URDF, base kind and end-effector frame.

    Parameters
    ----------
    problem
        The problem (``urdf``, ``base``, ``ee_frame``).
    yourdfpy_check
        Also load the URDF with yourdfpy (see :func:`ffspace.model.load_servicer`).

    Returns
    -------
    ServicerModel

    Raises
    ------
    UrdfError, ModelError
        If the URDF is not a valid servicer.
    ProblemFileError
        If ``ee_frame`` is no frame of it, or a joint's (the message names ``model.ee_frame``).
    """
    from ..model import load_servicer

    try:
        return load_servicer(problem.urdf, base=problem.base, ee_frame=problem.ee_frame,
                             yourdfpy_check=yourdfpy_check, wheels=problem.actuation.wheels)
    except FrameError as exc:  # the name came from the problem file: name its key
        raise ProblemFileError(problem.path, "model.ee_frame", str(exc)) from None
    except ModelError as exc:
        if problem.actuation.wheels is not None and str(exc).startswith("actuation.wheels"):
            raise ProblemFileError(problem.path, "actuation.wheels", str(exc).split(": ", 1)[1]) from None
        raise


def load_context(problem: SpaceProblem, servicer: ServicerModel | None = None) -> SpaceContext:
    """Load the servicer of a problem, build its dynamics and formulation, bind the problem.

    Parameters
    ----------
    problem
        The space problem.
    servicer
        The servicer, if the caller has loaded it already (e.g. with its own
        yourdfpy check elsewhere); default loaded from ``problem.urdf``.

    Returns
    -------
    SpaceContext

    Raises
    ------
    UrdfError
        If the URDF is not a valid servicer.
    ProblemFileError
        If the problem does not fit the servicer (see :meth:`SpaceProblem.bind`).
    ChoiceError
        If the problem's formulation is not one of the base kind's, or its backend unknown.
    ExporterBuildError
        With ``problem.backend == "pinocchio"``, if the exporter cannot be built
        (e.g. no C++ compiler; see :class:`ffspace.dynamics.SymbolicDynamics`).
    """
    from ..dynamics import SymbolicDynamics

    start = time.perf_counter()
    if servicer is None:
        servicer = load_problem_servicer(problem)
    bound = problem.bind(servicer)
    dynamics = SymbolicDynamics(servicer.model, backend=problem.backend, wheels=servicer.wheel_joint_names)
    formulation = formulation_for(servicer, dynamics)
    _check_formulation(formulation, bound)
    return SpaceContext(servicer=servicer, dynamics=dynamics, formulation=formulation, bound=bound,
                        build_s=time.perf_counter() - start)


def _check_formulation(formulation: Formulation, bound: BoundProblem) -> None:
    if formulation.base_kind == "planar" and bound.solver.formulation not in formulation.names:
        raise ChoiceError("solver.formulation", bound.solver.formulation, formulation.names)


@dataclass
class SpaceSolution:
    """One solved space problem, planar or spatial base.

    Attributes
    ----------
    context
        Its model side.
    space_ocp
        The bound problem as an OCP (formulation, guess, maps).
    solution
        The :class:`ffspace.ocp.Solution`.
    motion
        The solution sampled uniformly, completed with the dynamics' quantities.
    checks
        The formulation's independent checks (spatial: numeric-Pinocchio
        re-simulation); empty for a planar base.
    status
        ``"optimal"`` only when the solver converged and every verification
        passed; else what happened (``"infeasible"``, ``"unverified"``, ...).
    timing
        ``build_s`` (model, dynamics and OCP), ``solve_s``, ``verify_s``, ``total_s``.
    """

    context: SpaceContext
    space_ocp: SpaceOCP
    solution: Solution
    motion: Motion
    checks: dict[str, Any]
    status: str
    timing: dict[str, float]
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def problem(self) -> SpaceProblem:
        """The problem as solved (objective and solver options included)."""
        return self.space_ocp.bound.problem

    @property
    def bound(self) -> BoundProblem:
        """The bound problem as solved."""
        return self.space_ocp.bound

    @property
    def servicer(self) -> ServicerModel:
        """The servicer."""
        return self.context.servicer

    @property
    def optimal(self) -> bool:
        """Whether the solve converged and was verified."""
        return self.status == "optimal"

    def record(self) -> dict[str, Any]:
        """The ``solution.json`` object."""
        sol = self.solution
        motion = self.motion
        mesh_history = [asdict(m) for m in sol.mesh_history]
        record = {
            **contract_record(self.problem, sol, self.status, self.timing, motion.attitude_final_rad,
                              motion.attitude_max_abs_rad, self.servicer.urdf_path, self.servicer.ee_frame,
                              checks_passed=bool(self.checks.get("ok", True)) if self.checks else True),
            "mesh": {
                "iterations": len(mesh_history),
                "intervals": sol.mesh.intervals,
                "degrees": list(sol.mesh.degrees),
                "final": mesh_history[-1] if mesh_history else None,
                "history": mesh_history,
            },
            "metrics": motion.metrics(),
            # the implementation of the dynamics this solve used (the context's, which may
            # differ from self.problem.backend when a caller passed its own context)
            "backend": self.context.dynamics.backend,
            **self.context.formulation.record(self.space_ocp),
        }
        rate_max = self.bound.torque_rate_max
        # torques as states (a torque-rate term or limit): the limit per joint, N m / s, null where none
        record["torque_rate_max"] = None if rate_max is None else \
            [float(r) if np.isfinite(r) else None for r in rate_max]
        actuation = self.bound.actuation
        if actuation is not None and (actuation.wheels.n or actuation.mode != "free_floating"):
            from .actuation import actuation_report

            planar = self.bound.base_kind == "planar"
            omega = motion.v[:, 2] if planar else motion.v[:, 3:6]
            record["actuation"] = actuation_report(actuation, motion.t, omega, motion.v[:, 3:] if planar
                                                   else motion.v[:, 6:], motion.tau, getattr(motion, "thrust", None))
        null = self.bound.constraints.reaction_null
        if null is not None:
            from .problem import REACTION_NULL_ROWS

            rows = REACTION_NULL_ROWS[(self.bound.base_kind, null)]
            n_arm = self.bound.n_arm - len(self.servicer.wheel_joint_names)
            # the rank condition (checked by bind) and how well the motion kept the reaction at zero
            peaks = record["metrics"]
            peak = peaks.get("peak_abs_tau_r_com", peaks.get("peak_m_com"))
            record["reaction_null"] = {"held": null, "components": rows, "arm_joints": n_arm,
                                       "directions": n_arm - rows, "max_abs_moment_nm": peak}
        if self.bound.constraints.keep_out:
            record["keep_out"] = self.keep_out_clearance()
        if "collision" in self.info:
            record["collision"] = self.info["collision"]
        if self.checks:
            record["checks"] = {k: v for k, v in self.checks.items() if k != "ok"}
        record["reason"], record["advice"] = self.diagnosis()
        if "objective" in self.info:
            record["objective_terms"] = self.info["objective"]
        return record

    def keep_out_clearance(self, n_samples: int = N_SAMPLES) -> list[dict[str, Any]]:
        """How close the end effector came to each keep-out ball, on uniform samples of the solution.

        Returns
        -------
        list of dict
            Per ball: ``center`` and ``radius`` (m, base link frame), ``min_clearance_m`` (the least
            distance of the end-effector frame's origin from the ball's surface; negative inside)
            and ``t_closest_s``; ``active`` when that clearance is below 1 mm (the ball shaped
            the motion).
        """
        sol = self.solution
        ts = np.linspace(sol.t0, sol.tf, n_samples)
        nx = int(self.space_ocp.data.get("torque_state", self.space_ocp.ocp.nx))
        ee_base = self.space_ocp.data["ee_base"]
        xs = np.asarray(sol.x(ts), dtype=float)[:, :nx]
        p_base = np.asarray(ee_base.map(len(ts))(xs.T), dtype=float).T  # (N, 3)
        out = []
        for ball in self.bound.constraints.keep_out:
            gap = np.linalg.norm(p_base - np.asarray(ball.center), axis=1) - ball.radius
            k = int(np.argmin(gap))
            out.append({"center": list(ball.center), "radius": float(ball.radius),
                        "min_clearance_m": float(gap[k]), "t_closest_s": float(ts[k]),
                        "active": bool(gap[k] < 1e-3)})
        return out

    def diagnosis(self) -> tuple[str | None, list[str]]:
        """Why the solve is not optimal (``None`` if it is) and what to change (see :func:`.record.diagnose`)."""
        if self.optimal:
            return None, []
        if self.status == "collides":
            c = self.info["collision"]
            return (f"the exact check (coal, {c['samples']} samples) finds {c['pair'][0]} and {c['pair'][1]} "
                    f"{c['min_clearance_m']:.4g} m apart at t = {c['t_s']:.4g} s, below the margin "
                    f"{c['margin_m']:g} m, "
                    f"after {c['resolves']} re-solve(s) with a wider smooth margin"), [
                "a longer horizon ([time] tf), a smaller [collision] margin, or a finer first mesh "
                "([solver] intervals) so the clearance rows sit closer together"]
        opts = self.bound.solver
        constraints = self.bound.constraints
        demands = [f"the attitude bound ([constraints] {key})" for key in ("attitude_final_max", "attitude_max")
                   if getattr(constraints, key) is not None]
        if self.bound.ee_target is not None:
            demands.append("the end-effector target ([target])")
        if self.problem.collision is not None:
            demands.append("the clearance from the obstacles and between links ([[obstacles]], [collision] margin)")
        return diagnose(self.solution, self.checks, opts.tolerance, opts.max_mesh_iterations, demands,
                        self.bound.objective)

    def trajectory(self) -> Trajectory:
        """The :class:`ffspace.trajectory.Trajectory` of the sampled motion."""
        from ..trajectory import Trajectory

        m = self.motion
        return Trajectory.from_arrays(self.servicer, m.t, m.q, m.v, m.tau, extra=m.extra_columns())


def solve(problem: SpaceProblem, context: SpaceContext | None = None, *,
          guess: SpaceSolution | Solution | Trajectory | dict[str, Any] | None = None,
          progress: Callable[[str], None] | None = None, n_samples: int = N_SAMPLES, mesh: Mesh | None = None,
          refine: bool = True, **solve_options: Any) -> SpaceSolution:
    """Solve a space problem (any base) with the Gauss pseudospectral method and check it.

    Parameters
    ----------
    problem
        The space problem.
    context
        The model side from :func:`load_context` of this servicer (the problem
        may differ from the context's; it is bound to the servicer again);
        built (and timed) here if not given.
    guess
        Where to start: a previous :class:`SpaceSolution` or
        :class:`ffspace.ocp.Solution` of the same servicer and boundary
        conditions (e.g. the least-effort motion), the
        :class:`~ffspace.trajectory.Trajectory` of a results directory
        (``ffspace solve --guess DIR``), a guess dict as
        :func:`ffspace.ocp.solve` takes it, or ``None`` for the formulation's
        guess (a smooth joint blend, towards an inverse-kinematics solution
        for an end-effector target, base at rest).
    progress
        Called with one line of text per mesh iteration.
    n_samples
        Uniform samples of the returned motion; its rows also hold the LG points and both sides
        of every mesh break (:meth:`ffspace.ocp.Solution.sample_times`).
    mesh
        Initial mesh; default from the problem's solver options, ``intervals`` x ``degree``
        (8 x 5: :meth:`SolverOptions.first_mesh`).
    refine
        Refine the mesh to the problem's tolerance (at most
        ``max_mesh_iterations`` times).
    **solve_options
        Passed on to :func:`ffspace.ocp.solve`.

    Returns
    -------
    SpaceSolution
        Never raises on an unconverged or unverified solve: ``status`` says so.

    Raises
    ------
    FFSpaceError
        On bad input (see :func:`load_context`) or a solver that cannot run.
    """
    start = time.perf_counter()
    if context is None:
        context = load_context(problem)
        model_s = context.build_s
    else:
        model_s = 0.0
    limit = problem.solver.time_limit
    options = {"progress": progress, "n_samples": n_samples, "mesh": mesh, "refine": refine,
               "deadline": None if limit is None else start + limit, **solve_options}
    rate_horizon = problem.tf - problem.t0 if problem.uses_torque_state else None
    inertia_ref = accel_inertia_ref(_arm_inertia_max(context))
    if not needs_reference(problem.objective, problem.normalise, problem.regularisation):
        written = problem.objective
        minimised = regularised_without_reference(written, problem.regularisation, rate_horizon, inertia_ref)
        result = _solve_once(replace(problem, objective=minimised), context, guess, **options)
        if minimised != written:
            result.info["objective"] = {"as_written": written.name, "minimised": minimised.name,
                                        "normalise": False, "regularisation": 0.0,
                                        "added_terms": _added_terms(written, minimised),
                                        "accel_inertia_ref_kg_m2": inertia_ref, "reference_motion": None}
            result.motion.label = written.name
        result.timing["build_s"] += model_s
        result.timing["total_s"] = time.perf_counter() - start
        return result
    # the least-effort motion first: its term values scale the objective (normalisation,
    # regularisation), and it is where the disturbance solve starts
    if progress is not None:
        progress("reference: the least-effort motion (for the objective's scales and the first guess)")
    # torque states for the reference too when the problem has them: its torque_rate value is then the
    # integral of its rate controls, not of finite differences across the jumps of piecewise controls
    reference = _solve_once(replace(problem, objective=regularised_without_reference(
        parse_objective("effort"), problem.regularisation, rate_horizon, inertia_ref), normalise=False,
        regularisation=0.0,
        torque_state=problem.uses_torque_state), context, guess, good_enough=REFERENCE_RESOLVED,
        **{**options, "verify": False})
    names = tuple(dict.fromkeys([*problem.objective.weights, "effort"]))
    values = term_values(reference.motion, names)
    start_from = reference if reference.solution.success else guess
    history = reference.solution.mesh_history
    if (options["mesh"] is None and _reference_status(reference) == "resolved" and history
            and history[0].error > FIRST_MESH_RESOLVED):
        # a first mesh that did not resolve even the least-effort motion will not resolve the
        # disturbance one: the mesh that did is the disturbance solve's first (s7-s8 under base_com:
        # estimate 0.7 on the 8 x 5 default, 2.1e-4 on the reference's 163 points)
        options = {**options, "mesh": reference.solution.mesh}
    result, weight, effective, notes = _solve_regularised(
        problem, context, values, rate_horizon, inertia_ref, start_from, progress, options)
    result.info["objective"] = {"as_written": problem.objective.name, "minimised": effective.name,
                                "normalise": problem.normalise,
                                "regularisation": weight,
                                "added_terms": _added_terms(problem.objective, effective),
                                "accel_inertia_ref_kg_m2": inertia_ref,
                                "reference_motion": "effort", "reference_status": _reference_status(reference),
                                "reference_error_estimate": _last_error(reference),
                                "reference_values": values}
    if notes:
        result.info["objective"]["regularisation_notes"] = notes
    result.motion.label = problem.objective.name
    for key in ("build_s", "solve_s", "verify_s"):
        result.timing[key] += reference.timing[key]
    result.timing["build_s"] += model_s
    result.timing["reference_s"] = reference.timing["total_s"]
    result.timing["total_s"] = time.perf_counter() - start
    return result


#: The least-effort reference of a disturbance objective is refined until its error estimate is at
#: most this, not to the tolerance, and not verified: it only gives the objective's scales (to
#: about 1e-4) and the first guess.  The 7-joint generated servicer s7-s8's least effort met 2.4e-5
#: on its fourth mesh and spent six more meshes (41 of its 58 s) on bounds between nodes and the
#: re-simulation.
REFERENCE_RESOLVED = 1e-4

#: A first mesh whose least-effort motion has an error estimate above this did not resolve it: the
#: disturbance solve then starts on the reference's last mesh instead of the first mesh again.
FIRST_MESH_RESOLVED = 1e-3


def _reference_status(reference: SpaceSolution) -> str:
    """``"resolved"`` for a reference that converged on a mesh within :data:`REFERENCE_RESOLVED`."""
    if reference.solution.success and _last_error(reference) <= REFERENCE_RESOLVED:
        return "resolved"
    return reference.status


def _last_error(reference: SpaceSolution) -> float:
    history = reference.solution.mesh_history
    return float(history[-1].error) if history else math.inf


#: A mesh whose error estimate is above this has not resolved its motion at all (the collocated
#: states are no trajectory): under a weak regularisation, the sign of an ill-posed objective.
UNRESOLVED_ERROR = 0.1

#: With the automatic regularisation, the weights tried when the default one (5 %) leaves the
#: first mesh unresolved: solved at the larger one, then back at 5 % from that solution.
CONTINUATION_REGULARISATION = 0.5


def _solve_regularised(problem: SpaceProblem, context: SpaceContext, values: dict[str, float],
                       rate_horizon: float | None, inertia_ref: float, start_from: Any,
                       progress: Callable[[str], None] | None, options: dict[str, Any]
                       ) -> tuple[SpaceSolution, float, Any, list[str]]:
    """Solve the regularised objective; with ``regularisation = "auto"``, by continuation when needed.

    A disturbance objective (``attitude``, ``base_com``, ...) with a small effort term is nearly
    singular: on a redundant arm its optimum cycles the joints ever faster to counter the base
    (the free-floating system is nonholonomic), and on every mesh the NLP finds a motion faster
    than the mesh resolves (the generated 4-link planar servicer p4-s2 under ``attitude``: 13
    meshes, 60 s, error estimate 0.5-1.2 throughout, unverified).  When the default weight leaves
    the first mesh unresolved (estimate above :data:`UNRESOLVED_ERROR`), the problem is solved at
    :data:`CONTINUATION_REGULARISATION` (p4-s2: optimal in 4 meshes, 0.9 s), then again at the
    default weight from that solution; if that too is unresolved on its first mesh, the larger
    weight's solution is the result, and ``objective_terms`` says so.

    Returns
    -------
    tuple
        The result, the regularisation weight used, the objective minimised, and notes.
    """
    auto = problem.regularisation is None and regularisation_weight(problem.objective, None) > 0.0

    def at(weight: float | None):
        return effective_objective(problem.objective, values, problem.normalise, weight, rate_horizon, inertia_ref)

    def solve_at(weight: float | None, guess: Any, **changes: Any) -> tuple[SpaceSolution, Any]:
        objective = at(weight)
        if progress is not None:
            progress(f"objective minimised: {objective.name}")
        run = _solve_once(replace(problem, objective=objective, normalise=False, regularisation=0.0), context,
                          guess, **{**options, **changes})
        return run, objective

    weight = regularisation_weight(problem.objective, problem.regularisation)
    if not auto or not options.get("refine", True):
        result, effective = solve_at(problem.regularisation, start_from)
        return result, weight, effective, []
    # refined on from the first mesh when it resolves its motion; given up after it otherwise
    first, effective = solve_at(None, start_from, give_up_above=UNRESOLVED_ERROR)
    if not _unresolved_first(first):
        return first, weight, effective, []
    first_error = _first_error(first)
    strong = CONTINUATION_REGULARISATION
    if progress is not None:
        progress(f"regularisation {weight:g} leaves the first mesh unresolved (error estimate {first_error:.2g}): "
                 f"solving at {strong:g} first")
    # refined only until resolved, unverified: it is the start of the default weight's solve, and
    # is refined to the tolerance below only if it becomes the result
    stronger, strong_objective = solve_at(strong, start_from, good_enough=REFERENCE_RESOLVED, verify=False)
    _add_timing(stronger, first)
    notes = [f"the default regularisation {weight:g} left the first mesh unresolved (error estimate "
             f"{first_error:.2g}): solved at {strong:g} first"]
    if not stronger.solution.success:
        return stronger, strong, strong_objective, notes
    again, _ = solve_at(None, stronger, mesh=stronger.solution.mesh, give_up_above=UNRESOLVED_ERROR)
    _add_timing(again, stronger)
    if _unresolved_first(again):
        notes.append(f"back at {weight:g} from that solution the mesh was unresolved again (error estimate "
                     f"{_first_error(again):.2g}): the result is the solution at {strong:g}")
        finished, _ = solve_at(strong, stronger, mesh=stronger.solution.mesh)
        _add_timing(finished, again)
        return finished, strong, strong_objective, notes
    notes.append(f"then at {weight:g} from that solution")
    return again, weight, effective, notes


def _unresolved_first(run: SpaceSolution) -> bool:
    """Whether a solve stopped on its first mesh unresolved (``give_up_above``), or failed there."""
    history = run.solution.mesh_history
    if not run.solution.success:
        return len(history) <= 1
    return len(history) == 1 and _first_error(run) > UNRESOLVED_ERROR


def _first_error(run: SpaceSolution) -> float:
    """The error estimate of an unrefined solve's mesh (its last; inf when it did not converge)."""
    history = run.solution.mesh_history
    if not run.solution.success or not history:
        return math.inf
    error = history[-1].error
    return float(error) if math.isfinite(error) else math.inf


def _add_timing(result: SpaceSolution, earlier: SpaceSolution) -> None:
    # the earlier solves of the continuation count in the result's build and solve times
    for key in ("build_s", "solve_s", "verify_s"):
        result.timing[key] += earlier.timing.get(key, 0.0)


def _added_terms(written: Any, minimised: Any) -> dict[str, float]:
    # what the defaults added, so that "regularisation: 0.0" next to an accel term reads right
    return {name: w for name, w in minimised.weights.items() if name not in written.weights}


def _arm_inertia_max(context: SpaceContext) -> float | None:
    """The arm's largest joint-space inertia at its initial joint angles (kg m^2, or kg for a slider)."""
    import pinocchio as pin

    model = context.servicer.model
    q = pin.neutral(model)
    # the arm block of M does not depend on the base pose, so the base stays at neutral
    for name, value in zip(context.bound.joint_names, context.bound.q_arm0):
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 1:
            q[joint.idx_q] = value
    mass = pin.crba(model, model.createData(), q)
    arm = [model.joints[model.getJointId(name)].idx_v for name in context.bound.joint_names]
    diagonal = mass[arm, arm]
    return float(diagonal.max()) if diagonal.size else None


def _solve_once(problem: SpaceProblem, context: SpaceContext, guess: Any, *, progress: Callable[[str], None] | None,
                n_samples: int, mesh: Mesh | None, refine: bool, deadline: float | None = None,
                check_collision: bool = True, good_enough: float | None = None,
                give_up_above: float | None = None, **solve_options: Any) -> SpaceSolution:
    """One GPM solve of the problem's objective as written (see :func:`solve`).

    ``good_enough`` ends the refinement at a mesh whose error estimate is at most it
    (:attr:`ffspace.ocp.MeshRefinement.good_enough`; raised to the tolerance if below it);
    ``give_up_above`` stops after a first mesh that does not resolve its motion
    (:attr:`ffspace.ocp.MeshRefinement.give_up_above`).
    """
    from ..ocp import Mesh, MeshRefinement, Solution, VerifyOptions
    from ..ocp import solve as solve_ocp

    start = time.perf_counter()
    bound = problem.bind(context.servicer)  # cheap, and right whatever the problem changed
    _check_formulation(context.formulation, bound)
    scene = _collision_scene(context, bound)
    t_build = time.perf_counter()
    space_ocp = context.formulation.transcribe(bound)
    opts = bound.solver
    # under an attitude bound the first mesh has short low-degree intervals and a split keeps
    # its points per unit time: the optimiser would meet the bound through the discretisation
    # error of long high-degree intervals or of a long part at min_degree
    attitude_bound = bound.constraints.attitude_final_max is not None or bound.constraints.attitude_max is not None
    mesh = mesh if mesh is not None else Mesh.uniform(*opts.first_mesh(attitude_bound))
    refinement: bool | MeshRefinement = MeshRefinement(
        tol=opts.tolerance, max_iterations=opts.max_mesh_iterations, switch_times=opts.switch_times,
        min_degree=min(4, min(mesh.degrees)), keep_density=attitude_bound,
        mode_penalty=opts.mode_penalty,
        good_enough=None if good_enough is None else max(good_enough, opts.tolerance),
        give_up_above=give_up_above) if refine else False
    if opts.verify_tolerance is not None and "verify" not in solve_options:
        solve_options["verify"] = VerifyOptions(state_tol=float(opts.verify_tolerance))
    if deadline is not None and "time_limit" not in solve_options:
        # the whole solve's limit ([solver] time_limit): what the earlier solves left of it
        solve_options["time_limit"] = max(deadline - time.perf_counter(), 1e-3)
    if guess is None:
        guess = clipped_guess(space_ocp, np.linspace(bound.t0, bound.tf, 41))
    elif isinstance(guess, SpaceSolution):
        guess = adapt_guess(space_ocp, guess.solution)
    elif isinstance(guess, Solution):
        guess = adapt_guess(space_ocp, guess)
    elif isinstance(guess, Trajectory):
        guess.check_matches(context.servicer)
        x_guess, u_guess = samples_as_guess(space_ocp, guess.t,
                                            context.formulation.state_from_trajectory(space_ocp, guess.q, guess.v),
                                            guess.tau)
        guess = {"t": guess.t, "x": x_guess, "u": u_guess, "t0": float(guess.t[0]), "tf": float(guess.t[-1])}
    ocp_build_s = time.perf_counter() - t_build
    if scene is not None and check_collision and isinstance(guess, dict):
        guess = _clearance_continuation(problem, context, space_ocp, scene, guess, mesh, progress, solve_options)
    sol = solve_ocp(space_ocp.ocp, mesh=mesh, solver=opts.nlp_solver, refine=refinement, guess=guess,
                    callback=None if progress is None else _progress_line(progress), **solve_options)
    # uniform rows, the LG points and both sides of every mesh break: torques interpolated linearly
    # between the rows of trajectory.csv reproduce the verified motion (switches included)
    t = sol.sample_times(n_samples)
    xs = np.atleast_2d(np.asarray(sol.x(t), dtype=float))
    us = np.asarray(sol.u(t), dtype=float).reshape(t.size, -1)
    xs, taus, tau_rates = split_torque_samples(space_ocp, xs, us)
    motion = context.formulation.motion(space_ocp, t, xs, taus, label=bound.objective.name)
    motion.tau_rate = tau_rates
    checks = context.formulation.check(space_ocp, sol, motion)
    status = contract_status(sol, checks_passed=bool(checks.get("ok", True)))
    timing = {"build_s": ocp_build_s + float(sol.timing.get("build_s", 0.0) or 0.0),
              "solve_s": float(sol.timing.get("solve_s", 0.0) or 0.0),
              "verify_s": float(sol.timing.get("verify_s", 0.0) or 0.0),
              "total_s": time.perf_counter() - start}
    result = SpaceSolution(context=context, space_ocp=space_ocp, solution=sol, motion=motion, checks=checks,
                           status=status, timing=timing)
    if scene is not None and check_collision:
        result = _checked_clearance(result, scene, progress=progress, n_samples=n_samples, refine=refine,
                                    deadline=deadline, **solve_options)
    return result


#: Re-solves with a larger smooth margin when the exact check finds the plan too close between nodes.
MAX_COLLISION_RESOLVES = 2


def _clearance_continuation(problem: SpaceProblem, context: SpaceContext, space_ocp: SpaceOCP, scene: Any,
                            guess: dict[str, Any], mesh: Mesh, progress: Callable[[str], None] | None,
                            solve_options: dict[str, Any]) -> Any:
    """A guess that goes through an obstacle, moved out of it by solving at growing margins first.

    From a first guess that penetrates (the straight joint blend through the debris) IPOPT often
    stops at a point of local infeasibility.  The clearance rows are all bounded by one margin, so
    the problem is solved first with the margin below the guess's least clearance (the guess is
    then feasible for them), then half-way to the real margin, each from the last solution on the
    first mesh; the real solve starts from the last one that converged.
    """
    n_rows = len(scene.row_groups)  # the clearance rows, last among the path rows
    ocp = space_ocp.ocp
    if n_rows == 0 or ocp.f_path is None:
        return guess
    p = np.zeros(ocp.np)
    values = np.array([np.asarray(ocp.f_path(x, u, p, t), dtype=float).ravel()[-n_rows:]
                       for x, u, t in zip(guess["x"], guess["u"], guess["t"])])
    # against each row's own bound (a pair relaxed at t0 has its start value as bound)
    shortfall = float(np.min(values - np.asarray(ocp.path_lb, dtype=float)[-n_rows:]))
    if shortfall >= 0.0:
        return guess
    spec = problem.collision
    assert spec is not None
    target = problem.collision_smooth_margin if problem.collision_smooth_margin is not None else spec.margin
    lowest = target + shortfall
    start = lowest - 0.01
    start_from: Any = guess
    for margin in (start, 0.5 * (start + target)):
        if progress is not None:
            progress(f"the first guess comes {lowest:.4f} m close (smooth clearance): solving at margin "
                     f"{margin:.4f} m first")
        stage = _solve_once(replace(problem, collision_smooth_margin=margin), context, start_from, progress=progress,
                            n_samples=201, mesh=mesh, refine=False, check_collision=False, **solve_options)
        if not stage.solution.success:
            break
        start_from = stage.solution
    return start_from


def _split_at(mesh: Mesh, s: float) -> Mesh:
    """The mesh with the interval holding ``s`` (a fraction of the horizon) split there, both halves its degree."""
    from ..ocp import Mesh

    breaks = mesh.breaks
    k = int(np.clip(np.searchsorted(breaks, s, side="right") - 1, 0, mesh.intervals - 1))
    lo, hi = breaks[k], breaks[k + 1]
    # at least a tenth of the interval on either side
    cut = float(np.clip(s, lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo)))
    fractions = [*mesh.fractions[:k], cut - lo, hi - cut, *mesh.fractions[k + 1:]]
    degrees = [*mesh.degrees[:k], mesh.degrees[k], mesh.degrees[k], *mesh.degrees[k + 1:]]
    return Mesh(tuple(fractions), tuple(degrees))


def _collision_scene(context: SpaceContext, bound: BoundProblem) -> Any:
    """The collision scene of a problem with ``[[obstacles]]`` / ``[collision]``, its ends checked; else None."""
    spec = bound.problem.collision
    if spec is None:
        return None
    from .collision import check_endpoints, scene_for

    scene = scene_for(context.servicer, spec)
    check_endpoints(scene, bound, context.formulation)
    return scene


def _checked_clearance(result: SpaceSolution, scene: Any, **options: Any) -> SpaceSolution:
    """The exact clearance check of a solve; a too-close converged plan is solved again with a wider margin.

    The smooth rows hold at the collocation points, for the covering spheres; coal on the real
    shapes, sampled ten times denser, has the last word.  Where it finds less than the margin, the
    mesh interval holding that time is split there (new collocation points where the plan slipped
    between the old ones) and the problem solved again from the plan found; from the second time
    on the smooth margin is also raised by the shortfall.  At most :data:`MAX_COLLISION_RESOLVES`
    times; a plan still too close is reported with status ``"collides"``, its pair, time and
    clearance in ``solution.json``.
    """
    from .collision import check_solution, scene_record

    spec = result.problem.collision
    assert spec is not None
    history: list[dict[str, Any]] = []
    check_s = 0.0
    while True:
        problem = result.problem
        start = time.perf_counter()
        report = check_solution(scene, result.space_ocp, result.context.formulation, result.solution)
        check_s += time.perf_counter() - start
        smooth = problem.collision_smooth_margin if problem.collision_smooth_margin is not None else spec.margin
        history.append({"smooth_margin_m": smooth, "min_clearance_m": report.min_clearance_m,
                        "pair": list(report.pair), "t_s": report.t_s, "status": result.status})
        if report.ok or not result.solution.success or len(history) > MAX_COLLISION_RESOLVES:
            break
        # first the mesh is split where the plan comes too close (rows there, between the old nodes);
        # then, if that was not enough, the smooth margin is raised by the shortfall as well
        wider = smooth if len(history) == 1 else smooth + (spec.margin - report.min_clearance_m)
        sol = result.solution
        mesh = _split_at(sol.mesh, (report.t_s - sol.t0) / (sol.tf - sol.t0))
        progress = options.get("progress")
        if progress is not None:
            progress(f"collision check: {report.pair[0]} - {report.pair[1]} at t = {report.t_s:.3f} s, clearance "
                     f"{report.min_clearance_m:.4f} m < margin {spec.margin:g} m: solving again on a mesh split "
                     f"there, smooth margin {wider:.4f} m")
        again = _solve_once(replace(problem, collision_smooth_margin=wider), result.context, result.solution,
                            **{**options, "mesh": mesh, "check_collision": False})
        _add_timing(again, result)
        result = again
    result.info["collision"] = scene_record(scene, report, {
        "smooth_margin_m": smooth, "check_s": check_s, "resolves": len(history) - 1, "history": history,
        "relaxed_pairs": list(result.space_ocp.data.get("collision_relaxed", [])),
        "obstacles": [{"name": o.name, "shape": o.shape, "size": list(o.size), "xyz": list(o.xyz), "rpy": list(o.rpy),
                       "frame": o.frame, **({"mesh": str(o.mesh)} if o.mesh is not None else {})}
                      for o in spec.obstacles]})
    result.timing["verify_s"] = result.timing.get("verify_s", 0.0) + check_s
    if not report.ok and result.status == "optimal":
        result.status = "collides"
    return result


def _progress_line(progress: Callable[[str], None]) -> Callable[[Any], None]:
    def callback(record: Any) -> None:
        # the violation is the other reason a mesh is refined: a mesh whose error is already
        # below the tolerance is refined when a bound or path constraint is crossed between nodes
        violation = f", bound/path violation {record.violation:.1e}" if record.violation > 0.0 else ""
        progress(f"mesh {record.iteration}: {record.intervals} intervals, "
                 f"{sum(record.degrees)} LG points, {record.n_variables} variables; "
                 f"{record.nlp_iterations} solver iterations ({record.status}), "
                 f"objective {record.objective:.8g}, max rel. error {record.error:.2e}{violation}, "
                 f"{record.build_s + record.solve_s:.2f} s")
    return callback


def run_baseline(context: SpaceContext, n_samples: int = N_SAMPLES, find_settle_time: bool = False
                 ) -> BaselineResult:
    """Simulate the transpose-Jacobian baseline of a planar problem (its gains from ``[baseline]``).

    Parameters
    ----------
    context
        The model side; its bound problem gives the initial state, the final
        joint angles, the torque bounds and the horizon.
    n_samples
        Uniform output samples.
    find_settle_time
        If it has not settled by ``tf``, run on to ``4 (tf - t0)`` to find when.

    Returns
    -------
    BaselineResult
        The closed-loop motion.

    Raises
    ------
    ChoiceError
        If the base is not planar (the baseline is the paper's planar controller).
    """
    if not isinstance(context.formulation, PlanarFormulation):
        raise ChoiceError("baseline base kind", context.servicer.base_kind, ["planar"])
    bound = context.bound
    q0, v0 = initial_full_state(bound)
    opts = bound.problem.baseline
    # Free final joints come with an end-effector target; the baseline then
    # aims at the target itself (NaN joint targets would make it meaningless).
    q_armf = np.array(bound.q_armf)
    # the paper's controller drives the arm; a reaction wheel's angle is free at tf and no end-effector
    # position depends on it (its Jacobian column is zero): aim it where it starts, motor off
    wheels = list(context.servicer.wheel_indices)
    q_armf[wheels] = np.asarray(bound.q_arm0)[wheels]
    tau_max = np.array(bound.torque_max)
    tau_max[wheels] = 0.0
    target = bound.ee_target
    if bound.arm_targets and not np.all(np.isfinite(q_armf)):
        # one goal per arm: the controller aims at joints that meet them all (the first-guess IK)
        from ._ik import ik_arm_targets_guess

        q_pin0, _ = context.formulation.coords.to_pinocchio(q0)
        q_armf = ik_arm_targets_guess(context.servicer, q_pin0, bound.arm_targets, bound.position_lb,
                                      bound.position_ub, q_armf)
        q_armf = np.where(np.isfinite(q_armf), q_armf, np.asarray(bound.q_arm0))
    use_target = target is not None and not np.all(np.isfinite(q_armf))
    return simulate_transpose_jacobian(
        context.formulation.coords, context.servicer.ee_frame, q0, v0, None if use_target else q_armf,
        tau_max, bound.t0, bound.tf, kp=opts.kp, kd=opts.kd,
        settle_tolerance=opts.settle_tolerance, n_samples=n_samples,
        settle_horizon=bound.t0 + 4.0 * (bound.tf - bound.t0) if find_settle_time else None,
        p_target_world=np.array(target.position) if use_target and target is not None else None)


def baseline_record(baseline: BaselineResult) -> dict[str, Any]:
    """The ``baseline`` entry of ``solution.json``: gains, settling and metrics.

    Parameters
    ----------
    baseline
        A transpose-Jacobian run (see :func:`run_baseline`).

    Returns
    -------
    dict
        Controller, gains (N/m, N s/m), settling tolerance and times (s),
        the final end-effector error (m) and the motion's metrics.
    """
    return {
        "controller": "transpose-Jacobian PD, torques saturated at the box bounds",
        "kp_N_per_m": baseline.kp,
        "kd_Ns_per_m": baseline.kd,
        "settle_tolerance_m": baseline.settle_tolerance,
        "settle_time_s": baseline.settle_time,
        "settled_within_tf": baseline.settled,
        "settle_time_extended_s": baseline.settle_time_extended,
        "final_ee_error_m": float(baseline.ee_error[-1]),
        "metrics": baseline.motion.metrics(),
    }
