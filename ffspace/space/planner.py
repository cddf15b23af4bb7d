"""Solve a space problem end to end and write its results directory.

``URDF -> servicer -> dynamics -> minimal coordinates -> OCP -> GPM solve ->
verification -> sampled motion -> solution.json, trajectory.csv, figures``.

:func:`load_context` does the model work once (reproduce solves several
objectives on one servicer); :func:`solve_space_problem` builds and solves one
OCP; :func:`write_solution_dir` writes the contract's files atomically.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ProblemFileError
from .baseline import BaselineResult, simulate_transpose_jacobian
from .formulation import PlanarTranscription, build_planar_ocp, initial_full_state
from .motion import SampledMotion, evaluate_motion
from .problem_file import SpaceProblem
from .results import atomic_output_dir, contract_record, contract_status, write_json

if TYPE_CHECKING:
    from ..trajectory import Trajectory
    from ..ocp import Mesh

__all__ = [
    "PlanarContext",
    "SpaceSolution",
    "load_context",
    "solve_space_problem",
    "run_baseline",
    "write_solution_dir",
    "baseline_record",
    "N_SAMPLES",
]

#: Uniform samples written to trajectory.csv (the contract asks for >= 2000).
N_SAMPLES = 2001


@dataclass
class PlanarContext:
    """The model side of a planar space problem, built once.

    Attributes
    ----------
    servicer
        The :class:`ffspace.model.ServicerModel`.
    dynamics
        Its :class:`ffspace.dynamics.SymbolicDynamics`.
    coords
        Its :class:`ffspace.model.coordinates.PlanarCoordinates`.
    ee_frame
        End-effector frame name.
    joint_names
        Arm joints, Pinocchio order.
    position_limits, effort_limits
        URDF limits keyed by joint.
    build_s
        Wall time spent building all this, s.
    """

    servicer: Any
    dynamics: Any
    coords: Any
    ee_frame: str
    joint_names: tuple[str, ...]
    position_limits: dict[str, tuple[float, float]]
    effort_limits: dict[str, float]
    build_s: float


def load_context(problem: SpaceProblem, yourdfpy_check: bool = True) -> PlanarContext:
    """Load the servicer of a problem and build its dynamics; check the problem against it.

    Parameters
    ----------
    problem
        The space problem.
    yourdfpy_check
        Load the URDF with yourdfpy as the last validation step (False: the
        caller does, see :func:`ffspace.model.urdf.yourdfpy_problem`).

    Returns
    -------
    PlanarContext
        The model side.

    Raises
    ------
    UrdfError
        If the URDF is not a valid servicer.
    ProblemFileError
        If the problem names joints the URDF lacks, has boundary values
        outside the bounds, or its base is not planar.
    """
    from ..dynamics import SymbolicDynamics
    from ..model import load_servicer
    from ..model.coordinates import PlanarCoordinates

    start = time.perf_counter()
    servicer = load_servicer(problem.urdf, base=problem.base, ee_frame=problem.ee_frame,
                             yourdfpy_check=yourdfpy_check)
    if servicer.base_kind != "planar":
        raise ProblemFileError(problem.path, "model.urdf",
                               f"this solver handles planar bases; {servicer.urdf_path} has a "
                               f"{servicer.base_kind} base")
    joints = tuple(servicer.arm_joint_names)
    lo, hi = servicer.position_limits_arm
    position_limits = {j: (float(lo[i]), float(hi[i])) for i, j in enumerate(joints)}
    effort = servicer.effort_limits_arm
    effort_limits = {j: float(effort[i]) for i, j in enumerate(joints)}
    problem.bind(joints, position_limits, effort_limits)
    dynamics = SymbolicDynamics(servicer.model)
    coords = PlanarCoordinates(servicer, dynamics)
    return PlanarContext(servicer=servicer, dynamics=dynamics, coords=coords, ee_frame=servicer.ee_frame,
                         joint_names=joints, position_limits=position_limits, effort_limits=effort_limits,
                         build_s=time.perf_counter() - start)


@dataclass
class SpaceSolution:
    """One solved space problem.

    Attributes
    ----------
    problem
        The space problem.
    context
        Its model side.
    transcription
        The OCP and maps back to the servicer's coordinates.
    solution
        The :class:`ffspace.ocp.Solution`.
    motion
        The solution sampled uniformly (``N_SAMPLES`` times), completed with
        reaction moments and end-effector path.
    status
        ``"optimal"`` only when the solver converged and verification passed;
        else what happened (``"infeasible"``, ``"unverified"``, ...).
    timing
        ``build_s`` (model, dynamics and OCP), ``solve_s``, ``total_s``.
    """

    problem: SpaceProblem
    context: PlanarContext
    transcription: PlanarTranscription
    solution: Any
    motion: SampledMotion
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
        mesh_history = [asdict(m) for m in sol.mesh_history]
        return {
            **contract_record(self.problem, sol, self.status, self.timing, metrics["attitude_final_rad"],
                              metrics["attitude_max_abs_rad"], self.context.servicer.urdf_path),
            "mesh": {
                "iterations": len(mesh_history),
                "final": mesh_history[-1] if mesh_history else None,
                "history": mesh_history,
            },
            "metrics": metrics,
            "formulation": self.transcription.formulation,
        }

    def trajectory(self) -> Trajectory:
        """The :class:`ffspace.trajectory.Trajectory` of the sampled motion."""
        from ..trajectory import Trajectory

        m = self.motion
        return Trajectory.from_arrays(self.context.servicer, m.t, m.q, m.v, m.tau,
                                      extra={"tau_r": m.tau_r, "tau_r_com": m.tau_r_com})


def solve_space_problem(problem: SpaceProblem, context: PlanarContext | None = None,
                        formulation: str | None = None, progress: Callable[[str], None] | None = None,
                        n_samples: int = N_SAMPLES, mesh: Mesh | None = None, yourdfpy_check: bool = True,
                        **solve_options: Any) -> SpaceSolution:
    """Solve a planar space problem with the Gauss pseudospectral method.

    Parameters
    ----------
    problem
        The space problem.
    context
        Its model side; built (and timed) here if not given.
    formulation
        ``"reduced"`` or ``"full"``; default the problem's.
    progress
        Called with one line of text per mesh iteration (and solver summary).
    n_samples
        Uniform samples of the returned motion.
    mesh
        Initial mesh; default ``Mesh.uniform(intervals, degree)`` from the
        problem's solver options.
    yourdfpy_check
        Passed to :func:`load_context` when the context is built here.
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
    from ..ocp import Mesh, MeshRefinement, VerifyOptions, solve

    start = time.perf_counter()
    if context is None:
        context = load_context(problem, yourdfpy_check=yourdfpy_check)
        model_s = context.build_s
    else:
        model_s = 0.0
    t_build = time.perf_counter()
    transcription = build_planar_ocp(problem, context.coords, context.joint_names,
                                     context.position_limits, context.effort_limits, formulation)
    opts = problem.solver
    mesh = mesh if mesh is not None else Mesh.uniform(opts.intervals, opts.degree)
    refinement = MeshRefinement(tol=opts.tolerance, max_iterations=opts.max_mesh_iterations,
                                 switch_times=opts.switch_times)
    ocp_build_s = time.perf_counter() - t_build
    t_guess = np.linspace(problem.t0, problem.tf, 41)
    x_guess, u_guess = transcription.guess(t_guess)
    callback = None
    if progress is not None:
        def callback(record):
            progress(f"mesh {record.iteration}: {record.intervals} intervals, "
                     f"{sum(record.degrees)} LG points, {record.n_variables} variables; "
                     f"{record.nlp_iterations} solver iterations ({record.status}), "
                     f"objective {record.objective:.8g}, max rel. error {record.error:.2e}, "
                     f"{record.build_s + record.solve_s:.2f} s")
    if opts.verify_tolerance is not None and "verify" not in solve_options:
        solve_options["verify"] = VerifyOptions(state_tol=float(opts.verify_tolerance))
    solution = solve(transcription.ocp, mesh=mesh, solver=opts.nlp_solver, refine=refinement,
                     guess={"t": t_guess, "x": x_guess, "u": u_guess}, callback=callback,
                     **solve_options)
    sol_timing = solution.timing
    t = np.linspace(problem.t0, problem.tf, n_samples)
    xs = np.asarray(solution.x(t), dtype=float)  # (n_samples, nx)
    us = np.asarray(solution.u(t), dtype=float)
    q, v = transcription.to_full(t, xs)
    motion = evaluate_motion(context.coords, context.ee_frame, t, q, v, us, label=problem.objective.name)
    total = time.perf_counter() - start
    build_s = model_s + ocp_build_s + float(sol_timing.get("build_s", 0.0) or 0.0)
    solve_s = float(sol_timing.get("solve_s", total - build_s))
    status = contract_status(solution)
    return SpaceSolution(problem=problem, context=context, transcription=transcription, solution=solution,
                         motion=motion, status=status,
                         timing={"build_s": build_s, "solve_s": solve_s, "total_s": total})


def run_baseline(problem: SpaceProblem, context: PlanarContext, n_samples: int = N_SAMPLES,
                 find_settle_time: bool = False) -> BaselineResult:
    """Simulate the transpose-Jacobian baseline of a problem (its gains from ``[baseline]``).

    Parameters
    ----------
    problem
        The space problem: its initial state, final joint angles, torque
        bounds and horizon are the baseline's.
    context
        Its model side.
    n_samples
        Uniform output samples.
    find_settle_time
        If it has not settled by ``tf``, run on to ``4 (tf - t0)`` to find when.

    Returns
    -------
    BaselineResult
        The closed-loop motion.
    """
    q0, v0 = initial_full_state(problem, context.coords)
    joints = context.joint_names
    target = np.array([problem.final["joints"][j] for j in joints])
    tau_max = problem.effective_torque_bounds(joints, context.effort_limits)
    opts = problem.baseline
    return simulate_transpose_jacobian(
        context.coords, context.ee_frame, q0, v0, target, np.array([tau_max[j] for j in joints]),
        problem.t0, problem.tf, kp=opts.kp, kd=opts.kd, settle_tolerance=opts.settle_tolerance,
        n_samples=n_samples,
        settle_horizon=problem.t0 + 4.0 * (problem.tf - problem.t0) if find_settle_time else None)


def write_solution_dir(out_dir: str | Path, result: SpaceSolution, baseline: BaselineResult | None = None,
                       plots: bool = True, others: Sequence[SampledMotion] = (),
                       extra_files: Callable[[Path], None] | None = None,
                       submit: Callable[..., Any] | None = None) -> Path:
    """Write ``solution.json``, ``trajectory.csv`` and the figures, atomically.

    Parameters
    ----------
    out_dir
        Results directory (replaced as a whole on success, untouched on failure).
    result
        The solved problem.
    baseline
        The baseline, for Figures 6-7 and the ``baseline`` entry of the JSON.
    plots
        Whether to draw the figures.
    others
        Motions under other objectives, for the attitude overlay.
    extra_files
        Called with the temporary directory to add more files (or to raise,
        which leaves ``out_dir`` untouched) before the swap.
    submit
        Where to render the figures (``Background.submit``); default inline.

    Returns
    -------
    pathlib.Path
        ``out_dir``.
    """
    record = result.record()
    if baseline is not None:
        record["baseline"] = baseline_record(baseline)
    with atomic_output_dir(out_dir) as tmp:
        write_json(tmp / "solution.json", record)
        result.trajectory().write_csv(tmp / "trajectory.csv")
        if plots:
            from ..viz.plots import write_paper_figures

            tau_max = result.problem.effective_torque_bounds(result.context.joint_names,
                                                             result.context.effort_limits)
            write_paper_figures(tmp, result.motion, None if baseline is None else baseline.motion,
                                others=others, joint_names=result.context.joint_names,
                                tau_max=list(tau_max.values()), submit=submit)
        if extra_files is not None:
            extra_files(tmp)
    return Path(out_dir)


def baseline_record(baseline: BaselineResult) -> dict:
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
