"""``solve``: transcribe, solve, refine the mesh, verify."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ChoiceError, ProblemDefinitionError
from ._derivatives import built_node_functions, node_functions
from .error_estimate import interval_errors, misplaced_junctions
from .guess import check_guess, guess_nodes
from .layout import NodeValues, layout_of
from .mesh import IntervalError, Mesh, MeshRefinement, refine_mesh
from .problem import OptimalControlProblem
from .scaling import Scaling
from .solution import MeshRecord, Solution, tolerance_shortfall
from .solvers import Options, _merge, make_solver, require_solver, solver_outcome
from .switching import SwitchTimeProblem, detect_switches
from .transcription import DERIVATIVES, Transcription, end_controls_outside
from .verify import VerifyOptions, verify_solution

__all__ = ["solve"]


def _stats(fn: ca.Function) -> dict[str, Any]:
    try:
        return dict(fn.stats())
    except RuntimeError:  # sqpmethod can fail to report stats after an abort
        return {}


def _multiplier_estimate(tr: Any) -> np.ndarray:
    """Least-squares multipliers ``argmin |grad f + J^T lam|`` at the guess.

    An SQP method started with zero multipliers sees only the objective's
    curvature in its first QP; for a Mayer cost that is none at all, and the
    first step runs to the bounds.  Multipliers consistent with the guess give
    the QP the constraints' curvature from the start.
    """
    if tr.derivatives is not None:
        grad = tr.derivatives.grad_f(tr.z0, [])[1]
        jac = tr.derivatives.jac_g(tr.z0, [])[1]
    else:
        f = ca.Function("fg", [tr.nlp["x"]], [ca.gradient(tr.nlp["f"], tr.nlp["x"]),
                                              ca.jacobian(tr.nlp["g"], tr.nlp["x"])])
        grad, jac = f(tr.z0)
    import scipy.sparse  # only the SQP back end needs it; SciPy is slow to import
    import scipy.sparse.linalg

    grad = np.array(grad).ravel()
    rows, cols = jac.sparsity().get_triplet()
    jac_sp = scipy.sparse.csr_matrix((np.array(jac.nonzeros()), (rows, cols)), shape=jac.shape)
    lam = scipy.sparse.linalg.lsqr(jac_sp.T, -grad, atol=1e-12, btol=1e-12)[0]
    return np.where(np.isfinite(lam), lam, 0.0)


#: A mesh slower than this (build + solve, wall s) starts compiling node functions that a first
#: solve leaves interpreted (a 6- or 7-joint arm's, :data:`ffspace.ocp._compiled.EAGER_INSTRUCTIONS`),
#: and the later meshes of the refinement use the library once it is there.  Interpreted, such
#: an arm's node Hessian is two thirds of a mesh's CPU time (``s7-s8`` least effort, 40 LG
#: points: 2.6 of 3.7 CPU s in function evaluations, compiled 0.75 of 1.6 s); its -O0 compile
#: takes 6-15 s on the other core, so it pays from the second or third slow mesh on.
COMPILE_DURING_SOLVE_S = 2.0

#: Interpreted node-Hessian instructions per evaluation (instructions x LG points) from which a mesh
#: starts that compile before it is solved rather than after: about 0.1 s per Hessian evaluation
#: in the virtual machine, so that mesh is slow whatever its iteration count, and the next one can
#: be compiled (``s7-s9`` under ``attitude``: the first disturbance mesh of 208 points took 66 s
#: interpreted, 111 iterations; the -O0 library of its 7-joint node functions lands 8-10 s after
#: its start).
COMPILE_BEFORE_MESH = 15_000_000


#: IPOPT options on a mesh warm-started from the previous mesh's primal-dual
#: solution: start near the central path instead of at mu = 0.1 (paper problem:
#: 16 -> 9 iterations on a refined mesh).
_IPOPT_WARM = {"ipopt": {"warm_start_init_point": "yes", "mu_init": 1e-4,
                         "warm_start_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6,
                         "warm_start_slack_bound_push": 1e-6, "warm_start_bound_frac": 1e-6,
                         "warm_start_slack_bound_frac": 1e-6}}


@dataclass(frozen=True)
class _MeshSolve:
    """The outcome of one mesh's NLP solve.

    Attributes
    ----------
    transcription
        The NLP of the mesh.
    solver
        The CasADi solver function (its ``stats()``).
    z_scaled
        The solver's (scaled) final point.
    nodes
        Its node values.
    objective
        The unscaled objective value there.
    lam_g
        The (scaled) constraint multipliers returned by the solver.
    success, status, iterations
        The solver's verdict, status text and iteration count.
    build_s, solve_s
        Wall time building the NLP and solver, and solving (s).
    """

    transcription: Transcription
    solver: ca.Function
    z_scaled: np.ndarray
    nodes: NodeValues
    objective: float
    lam_g: np.ndarray
    success: bool
    status: str
    iterations: int
    build_s: float
    solve_s: float


def _solve_mesh(problem: OptimalControlProblem, mesh: Mesh, nodes0: NodeValues, solver: str,
                scaling: str | Scaling, solver_options: Options | None, expand: bool | str, derivatives: str,
                verbose: bool, previous: Solution | None = None, mode_penalty: float = 0.0,
                bound_end_controls: bool = False) -> _MeshSolve:
    t_start = time.perf_counter()
    tr = Transcription(problem, mesh, nodes0, scaling=scaling, expand=expand, derivatives=derivatives,
                       mode_penalty=mode_penalty, bound_end_controls=bound_end_controls)
    transcribe_s = time.perf_counter() - t_start
    built = built_node_functions(problem)
    if built is not None and built.interpreted_instructions * tr.layout.n_lg >= COMPILE_BEFORE_MESH:
        # a mesh this large is slow interpreted whatever its iterations: compile from now, for the next
        built.compile_during_solve()
    # the previous mesh's costates: for the SQP, its first QPs see the constraints' curvature
    # as at the solution (least-squares multipliers at the interpolated guess made those QPs
    # indefinite)
    warm = None if previous is None else (lambda: tr.warm_multipliers(previous))
    res, fn, build_s, solve_s = run_nlp(tr, solver, solver_options, verbose, warm)
    success, status, iters = solver_outcome(fn)
    zs = np.array(res["x"]).ravel()
    nodes = tr.unpack(zs)
    objective = float(res["f"]) * tr.obj_scale - tr.penalty_value(zs)
    lam = np.array(res["lam_g"]).ravel()
    return _MeshSolve(tr, fn, zs, nodes, objective, lam, success, status, iters, transcribe_s + build_s, solve_s)


def run_nlp(nlp: Any, solver: str, solver_options: Options | None, verbose: bool,
            warm: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None
            ) -> tuple[dict[str, Any], Any, float, float]:
    """Build the solver of a transcribed NLP, start it and solve it.

    Parameters
    ----------
    nlp
        A :class:`~ffspace.ocp.transcription.Transcription`, or the NLP of several phases
        (:class:`~ffspace.ocp.phases.nlp.PhaseNLP`): its ``nlp``, ``expand``, ``derivatives``,
        ``z0``, ``lbg``, ``ubg``, ``nz``, ``n_constraints`` and ``bounds_scaled()``.
    solver, solver_options, verbose
        As :func:`solve`.
    warm
        Returns the scaled ``(lam_g, lam_x)`` of a warm start (IPOPT then starts near the
        central path), or None: zero multipliers (least-squares ones for the SQP).

    Returns
    -------
    tuple
        The solver's result, the solver, and the seconds building it and solving.
    """
    t_start = time.perf_counter()
    lam0: np.ndarray | None = None
    lam_x0: np.ndarray | None = None
    if warm is not None and solver in ("ipopt", "sqp-proxqp"):
        lam0, lam_x0 = warm()
        if solver == "ipopt":
            solver_options = _merge(_IPOPT_WARM, solver_options)
    spec = dict(nlp.nlp)
    spec["expand"] = nlp.expand
    if nlp.derivatives is not None:
        spec["derivatives"] = nlp.derivatives
    fn = make_solver(solver, spec, solver_options, verbose)
    build_s = time.perf_counter() - t_start
    lbz, ubz = nlp.bounds_scaled()
    if lam0 is None or lam_x0 is None:
        lam0 = _multiplier_estimate(nlp) if solver == "sqp-proxqp" else np.zeros(nlp.n_constraints)
        lam_x0 = np.zeros(nlp.nz)
    t_start = time.perf_counter()
    res = fn(x0=nlp.z0, lbx=lbz, ubx=ubz, lbg=nlp.lbg, ubg=nlp.ubg, lam_g0=lam0, lam_x0=lam_x0)
    return res, fn, build_s, time.perf_counter() - t_start


def _until(deadline: float | None, solver: str, options: Options | None) -> Options | None:
    """The caller's solver options, with IPOPT told to stop at ``deadline`` (its ``max_wall_time``)."""
    if deadline is None or solver != "ipopt":
        return options
    return _merge({"ipopt": {"max_wall_time": max(deadline - time.perf_counter(), 1e-3)}}, options)


#: Refinements of the switch-time problem before the original problem takes over.
_ARC_REFINEMENTS = 4

#: IPOPT's tolerance on the switch-time meshes (default 1e-10).  Their solutions
#: only place the switch times and the breaks of the mesh that the original
#: problem is then solved on, at the full tolerance; 1e-9 moves the optimum by
#: 1e-11 relative (paper objective: 5 meshes and 44 iterations instead of 6 and 48;
#: 1e-8 leaves the controls of the final solve further from their bounds).
_ARC_IPOPT_TOL = 1e-9


def _arc_options(solver: str, options: Options | None) -> Options | None:
    """Solver options of the switch-time solves: the caller's, with :data:`_ARC_IPOPT_TOL` unless it set ``tol``."""
    if solver != "ipopt":
        return options
    given = dict(options or {})
    if "ipopt.tol" in given or "tol" in (given.get("ipopt") or {}):
        return options
    return _merge({"ipopt": {"tol": _ARC_IPOPT_TOL}}, options)


def _solve_switch_times(problem: OptimalControlProblem, first: Solution, settings: MeshRefinement, solver: str,
                        scaling: str | Scaling, solver_options: Options | None, expand: bool | str,
                        derivatives: str, verbose: bool,
                        callback: Callable[[MeshRecord], None] | None,
                        deadline: float | None = None) -> Solution | None:
    """Solve with the switch structure of ``first`` enforced and its times free.

    Returns the solution mapped to the original problem (not verified), or None
    when it does not apply (a free ``t0``, no jump, a singular arc).  The mesh is refined within the arcs (kinks of
    controls that enter or leave a bound are split there), so that the switch
    times are those of a converged discretisation.
    """
    if problem.t0_box[0] != problem.t0_box[1]:
        return None  # the arcs' clock starts at a fixed t0
    structure = detect_switches(first)
    if structure.times.size == 0:
        return None
    # a control that enters H linearly and is free on an arc is on a singular
    # arc there: not smooth either, and its own switches are not jumps; the arcs
    # would not help, leave it to hp refinement
    curved = node_functions(problem).curved_controls
    if np.any((structure.activity == 0) & ~curved[None, :]):
        return None
    rewritten = SwitchTimeProblem(problem, structure, first.tf,
                                  pin_weight=1e-3 * max(1.0, abs(first.objective)) / structure.n_arcs)
    degree = max(settings.min_degree, min(max(first.mesh.degrees), settings.max_degree))
    shifted: Callable[[MeshRecord], None] | None = None
    if callback is not None:
        report = callback

        def shifted(record: MeshRecord) -> None:
            report(replace(record, iteration=record.iteration + len(first.mesh_history)))
    # a few meshes place the switches; what is left (a singular arc, say) is
    # refined on the original problem from the mesh they give
    inner = replace(settings, switch_times=False, kinks=True,
                    max_iterations=max(min(settings.max_iterations - 2, _ARC_REFINEMENTS), 0))
    arc_mesh = rewritten.mesh(degree, first.mesh.intervals)
    arc_guess = rewritten.guess(first)
    nodes0, from_user = guess_nodes(rewritten.problem, arc_mesh, arc_guess)
    check_guess(rewritten.problem, arc_mesh, nodes0, from_user)
    sol = _refine(rewritten.problem, arc_mesh, nodes0, arc_guess, solver, inner, scaling,
                  _arc_options(solver, solver_options), None, expand, derivatives, verbose, shifted,
                  junctions_refine=False, deadline=deadline)
    return rewritten.physical_solution(sol, history_before=first.mesh_history)


def _split_junctions(problem: OptimalControlProblem, sol: Solution, settings: MeshRefinement) -> Mesh:
    """The mesh of ``sol`` with its misplaced kink junctions split (see :attr:`MeshRefinement.kinks`).

    The switch-time solve stops on a mesh that meets the tolerances; the
    re-solve of the original problem then runs on this mesh instead of the
    switch-time problem being solved once more on it (paper problem: one mesh
    and 6 iterations fewer, the same optimum to 1e-11).
    """
    junctions = misplaced_junctions(problem, layout_of(sol.mesh), sol.nodes)
    if all(j is None for j in junctions):
        return sol.mesh
    # only the junctions: every interval already meets the tolerances
    return refine_mesh(sol.mesh, [IntervalError(0.0, junction=j) for j in junctions], settings)


def solve(
    problem: OptimalControlProblem,
    mesh: Mesh | None = None,
    solver: str = "ipopt",
    refine: bool | MeshRefinement | None = None,
    guess: Any = None,
    scaling: str | Scaling = "auto",
    solver_options: Options | None = None,
    verify: bool | VerifyOptions = True,
    expand: bool | str = "auto",
    derivatives: str = "auto",
    verbose: bool = False,
    callback: Callable[[MeshRecord], None] | None = None,
    time_limit: float | None = None,
) -> Solution:
    """Solve an optimal control problem with the Gauss pseudospectral method.

    Parameters
    ----------
    problem
        The problem.
    mesh
        The (first) mesh; default 4 intervals of ``refine.min_degree`` points
        with refinement, one interval of 10 LG points without.
    solver
        ``"ipopt"`` (default), ``"sqp-proxqp"`` or ``"snopt"`` (if installed).
    refine
        False, True (default :class:`MeshRefinement`) or a :class:`MeshRefinement`;
        None (the default): refine, with the default settings, unless a ``mesh`` is
        given (a mesh chosen by hand is solved as it is).
    guess
        None (from bounds and boundary conditions), a previous :class:`Solution`
        (on any mesh) or a dict ``{"t", "x", "u", "p", "t0", "tf"}``.
    scaling
        ``"auto"``, ``"none"`` or a :class:`Scaling`.
    solver_options
        Options merged over the back end's defaults (e.g. ``{"ipopt": {"max_iter": 50}}``).
    verify
        True (default tolerances), False, or :class:`VerifyOptions`.
    expand
        Expand the NLP to SX (``"auto"``: when the graph stays small).
    derivatives
        ``"auto"`` / ``"structured"``: exact NLP derivatives assembled from
        per-node derivative functions, built once per problem (fast on costly
        dynamics); ``"casadi"``: CasADi's AD through the whole NLP graph.
    verbose
        Print the solver's log.
    callback
        Called with the :class:`MeshRecord` after each mesh.
    time_limit
        Wall seconds for the whole solve, or None.  No mesh is started after it, and IPOPT
        stops a mesh at it (``max_wall_time``); the last mesh's solution is returned, not
        optimal (its status says ``"time limit"``).

    Returns
    -------
    Solution
        Check ``success`` (solver converged), ``verified`` and ``optimal``; a
        non-converged result carries the last iterate and ``violations``.

    Raises
    ------
    ChoiceError
        Unknown solver or scaling name.
    ProblemDefinitionError
        Bad guess, a guess outside the bounds, NaN/inf in a function at the guess.
    """
    if not isinstance(problem, OptimalControlProblem):
        hint = "; a MultiPhaseProblem is solved by solve_phases" if type(problem).__name__ == "MultiPhaseProblem" \
            else ""
        raise ProblemDefinitionError(
            f"solve: expected an OptimalControlProblem, got {type(problem).__name__}{hint}"
        )
    require_solver(solver)
    if isinstance(scaling, str) and scaling not in ("auto", "none"):
        raise ChoiceError("scaling", scaling, ["auto", "none", "Scaling(...)"])
    if derivatives not in DERIVATIVES:
        raise ChoiceError("derivatives", derivatives, list(DERIVATIVES))
    if refine is None:
        # what a user expects from solve(problem): a mesh found for the tolerance, and verified
        refine = mesh is None
    settings = MeshRefinement() if refine is True else (refine or None)
    if mesh is None:
        mesh = Mesh.uniform(4, settings.min_degree) if settings else Mesh.uniform(1, 10)
    if not isinstance(mesh, Mesh):
        raise ProblemDefinitionError(f"solve: mesh must be a Mesh, got {type(mesh).__name__}")
    verify_opts = VerifyOptions() if verify is True else (verify or None)
    if time_limit is not None and not (time_limit > 0):
        raise ProblemDefinitionError(f"solve: time_limit must be a positive number of seconds, got {time_limit!r}")
    deadline = None if time_limit is None else time.perf_counter() + float(time_limit)
    nodes0, from_user = guess_nodes(problem, mesh, guess)
    check_guess(problem, mesh, nodes0, from_user)
    return _refine(problem, mesh, nodes0, guess, solver, settings, scaling, solver_options, verify_opts,
                   expand, derivatives, verbose, callback, deadline=deadline)


def _refine(problem: OptimalControlProblem, mesh: Mesh, nodes0: NodeValues, guess: Any, solver: str,
            settings: MeshRefinement | None, scaling: str | Scaling, solver_options: Options | None,
            verify_opts: VerifyOptions | None, expand: bool | str, derivatives: str, verbose: bool,
            callback: Callable[[MeshRecord], None] | None, junctions_refine: bool = True,
            deadline: float | None = None) -> Solution:
    """The mesh-refinement loop of :func:`solve` (its arguments checked, the first guess built).

    ``junctions_refine=False`` stops at a mesh that meets both tolerances even
    when it misplaces a kink junction: the switch-time solve leaves that split
    to the re-solve of the original problem (see :func:`_split_junctions`).
    ``deadline`` (``time.perf_counter()`` seconds) ends the refinement (see :func:`solve`'s
    ``time_limit``).
    """
    bound_tol = (verify_opts or VerifyOptions()).path_tol
    bound_samples = (verify_opts or VerifyOptions()).samples_per_interval

    previous: Solution | None = None  # the last mesh's solution: warm start of the next one
    history: list[MeshRecord] = []
    totals = {"build_s": 0.0, "solve_s": 0.0, "verify_s": 0.0}
    total_iters = 0
    iteration = 0
    restored = False  # a failed first mesh is retried once, from a bounded restoration
    timed_out = False
    # the last mesh that converged, with its transcription and run (see the time limit below)
    good: tuple[Solution, Transcription, _MeshSolve, MeshRecord] | None = None
    # a mesh that meets the tolerance can still miss the re-simulation: the estimate is of each
    # interval's own defect, while the re-simulation integrates them, amplified by the
    # dynamics, over the whole horizon; then the tolerance is tightened and refinement goes on
    user_tol = settings.tol if settings else None
    verification = None  # of ``sol``, when it was computed in the loop
    tightened = 0
    last_miss: float | None = None  # the re-simulation's miss / tolerance at the last tightening
    gave_up = False  # the first mesh unresolved (MeshRefinement.give_up_above): no verification
    end_bounded = False  # the controls at t0 and tf kept in their boxes (Transcription.bound_end_controls)
    stall = ""  # why refinement stopped early, when its estimate stopped falling
    while True:
        built = built_node_functions(problem)
        if built is not None:
            built.adopt_compiled()  # compiled since the last mesh (see COMPILE_DURING_SOLVE_S)
        run = _solve_mesh(problem, mesh, nodes0, solver, scaling, _until(deadline, solver, solver_options),
                          expand, derivatives, verbose, previous, _mode_penalty(settings, history), end_bounded)
        tr, success = run.transcription, run.success
        totals["build_s"] += run.build_s
        totals["solve_s"] += run.solve_s
        total_iters += max(run.iterations, 0)
        errors = interval_errors(problem, tr.layout, run.nodes, bound_samples,
                                 kinks=bool(settings and settings.kinks))
        max_err = float(max(e.error for e in errors))
        max_viol = float(max(e.violation for e in errors))
        record = MeshRecord(iteration, mesh.intervals, mesh.degrees, max_err, max_viol, tr.nz,
                            tr.n_constraints, run.status, success, run.iterations, run.build_s, run.solve_s,
                            run.objective)
        history.append(record)
        if callback is not None:
            callback(record)
        sol = Solution(problem=problem, mesh=mesh, nodes=run.nodes, status=run.status, success=success,
                       objective=run.objective, iterations=total_iters,
                       costate_nodes=tr.costates(run.lam_g, run.nodes), timing=dict(totals),
                       mesh_history=history, stats=_stats(run.solver), solver=solver)
        if not success and good is not None and "walltime" in run.status.lower():
            # the time limit stopped this mesh half way: what was found is the last converged one
            (sol, tr, run, record), success, timed_out = good, True, True
            sol.mesh_history = history
            sol.timing = dict(totals)
            break
        if success:
            good = (sol, tr, run, record)
        if (success and settings and settings.give_up_above is not None and len(history) == 1
                and max_err > settings.give_up_above):
            gave_up = True
            break
        if not success and iteration == 0 and not restored and (
                _restorable(run.status) or _horizon_restorable(problem, run.status)):
            restored = True
            if _restorable(run.status):
                rest = _solve_restoration(problem, mesh, nodes0, guess, settings, solver, scaling, solver_options,
                                          expand, derivatives, verbose, callback, len(history), deadline)
            else:
                rest = _solve_fixed_horizon(problem, mesh, nodes0, guess, solver, scaling, solver_options, expand,
                                            derivatives, verbose, callback, len(history), deadline)
            if rest is not None:
                base = len(history)
                history.extend(replace(r, iteration=base + i) for i, r in enumerate(rest.mesh_history))
                for key in ("build_s", "solve_s"):
                    totals[key] += rest.timing.get(key, 0.0)
                total_iters += rest.iterations
                if rest.success:
                    # the original problem, warm-started from the restoration's solution
                    iteration = len(history)
                    mesh = rest.mesh
                    nodes0, _ = guess_nodes(problem, mesh, rest)
                    previous = rest
                    continue
        # refine until the verification's bound check can pass (its tolerance,
        # also when verification is off, so that the refined mesh is the same)
        misplaced = junctions_refine and any(e.junction is not None for e in errors)
        converged = max_err <= settings.tol and max_viol <= bound_tol and not misplaced if settings else True
        if (converged and settings and success and verify_opts is not None and tightened < _MAX_TIGHTENINGS
                and iteration < settings.max_iterations
                and (deadline is None or time.perf_counter() < deadline)):
            t_start = time.perf_counter()
            verification = verify_solution(sol, verify_opts)
            totals["verify_s"] += time.perf_counter() - t_start
            miss = verification.max_state_error / verify_opts.state_tol
            # a tightening that did not halve the miss met a floor (the solver's precision amplified
            # by an open-loop unstable motion: s7-s8 under base_com, 1.9e-3 at estimates 8e-6 and
            # 5e-9), not the mesh: another would only cost meshes
            futile = last_miss is not None and miss > 0.5 * last_miss
            last_miss = miss
            bounds_ok = (verification.max_path_violation <= verify_opts.path_tol
                         and verification.max_boundary_violation <= verify_opts.boundary_tol)
            local = verification.interval_state_errors
            if (not verification.verified and not end_bounded and local is not None and bounds_ok
                    and int(np.argmax(local)) in (0, mesh.intervals - 1) and max(local) > verify_opts.state_tol
                    and end_controls_outside(problem, mesh, sol.nodes.U)):
                # the miss is in the first or last interval, whose control leaves its box past the
                # outermost LG point and is clipped there: this mesh again, with it kept in its box
                end_bounded = True
                last_miss = None
                nodes0, _ = guess_nodes(problem, mesh, sol)
                previous = sol
                verification = None
                iteration += 1
                continue
            if not verification.verified and math.isfinite(miss) and miss > 1.0 and not futile and bounds_ok:
                # a tenth of the tolerance at the least; the error falls about as the estimate does
                settings = replace(settings, tol=max_err * min(0.1, 0.3 / miss))
                tightened += 1
                converged = False
                verification = None
        if not settings or not success or converged or iteration >= settings.max_iterations:
            break
        if settings.good_enough is not None and max_err <= settings.good_enough:
            break  # resolved enough for its use; the status says the tolerance was not reached
        if deadline is not None and time.perf_counter() >= deadline:
            timed_out = True
            break
        if iteration == 0 and settings.switch_times:
            arcs = _solve_switch_times(problem, sol, settings, solver, scaling, solver_options,
                                       expand, derivatives, verbose, callback, deadline)
            if arcs is not None:
                # its meshes count (and are reported) whether or not it is used
                history.extend(arcs.mesh_history[len(history):])
                for key in ("build_s", "solve_s"):
                    totals[key] += arcs.timing.get(key, 0.0)
                total_iters += arcs.iterations
                iteration = len(history) - 1
                # used only if it converged and its mesh is better than the first one
                # (a wrong structure, e.g. read off a chattering first solution, is not)
                improved = arcs.mesh_history[-1].error < max_err
                if arcs.success and improved and iteration < settings.max_iterations:
                    # re-solve the original problem with its full boxes on the mesh
                    # whose breaks are the optimised switch times (see switching.py)
                    iteration += 1
                    mesh = _split_junctions(problem, arcs, settings)
                    nodes0, _ = guess_nodes(problem, mesh, arcs)
                    previous = arcs
                    continue
                if iteration >= settings.max_iterations:
                    break
        stall = _stalled(history, user_tol or 0.0)
        if stall:
            break
        built = built_node_functions(problem)
        if built is not None and run.build_s + run.solve_s >= COMPILE_DURING_SOLVE_S:
            built.compile_during_solve()
        new_mesh = refine_mesh(mesh, errors, settings, bound_tol)
        if new_mesh == mesh:
            break
        mesh = new_mesh
        nodes0, _ = guess_nodes(problem, mesh, sol)  # warm start from the last mesh
        previous = sol
        verification = None
        iteration += 1

    if timed_out:
        sol.status = f"{sol.status}; time limit reached"
    if not success:
        sol.violations = tr.violations(run.z_scaled)
    elif settings is not None and user_tol is not None:
        # refinement stopped (at its mesh cap, or with nothing left to split)
        # before the estimate met its tolerance (the caller's: a tightened one is the
        # re-simulation's business): not an optimal solution
        sol.mesh_tol = user_tol
        shortfall = tolerance_shortfall(record, user_tol, bound_tol)
        sol.tolerance_reached = not shortfall
        if shortfall:
            sol.status = f"{sol.status}; {shortfall} after {len(history)} meshes"
            if stall:
                sol.status = f"{sol.status} ({stall})"
    # a failed solve is not re-simulated: its last iterate is no trajectory to
    # check (integrating it floods stderr with the integrator's warnings)
    if verify_opts is not None and success and not gave_up:
        if verification is None or sol.tolerance_reached is False:
            t_start = time.perf_counter()
            verification = verify_solution(sol, verify_opts)
            totals["verify_s"] += time.perf_counter() - t_start
        sol.verification = verification
    sol.timing = dict(totals)
    return sol


#: The mode penalty is left out of a mesh once the previous one's error estimate is below this:
#: the motion is resolved, and the last meshes then solve the problem as posed (penalised to the
#: end, a 3-link arm under a 1.5 deg bound met the 1e-5 estimate with a re-simulation 4x off,
#: where the unpenalised refinement verified).
PENALTY_RESOLVED = 1e-3


def _mode_penalty(settings: MeshRefinement | None, history: list[MeshRecord]) -> float:
    """The mode penalty of the next mesh: the refinement's, until a mesh has resolved the motion."""
    if settings is None or not settings.mode_penalty > 0.0:
        return 0.0
    if history and history[-1].success and history[-1].error < PENALTY_RESOLVED:
        return 0.0
    return settings.mode_penalty


#: How often a mesh that meets the tolerance but misses the re-simulation tightens the tolerance.
_MAX_TIGHTENINGS = 2

#: Refinement stops when this many meshes in a row have not halved the best error estimate before them.
STALL_MESHES = 4

#: ... unless their best estimate is within this factor of the tolerance.
STALL_NEAR = 10.0


def _stalled(history: list[MeshRecord], tol: float = 0.0) -> str:
    """Why refinement should stop (its estimate no longer falls), or ``""``.

    The hp estimate of a converging solve falls by a factor each mesh or two, even where it
    alternates (the hypersensitive problem's boundary layers: a new best every second mesh).
    Meshes that go on growing while the best estimate does not halve chase something the
    refinement cannot resolve (chattering on a singular arc, a kink it keeps bracketing):
    more meshes only cost time.  Within :data:`STALL_NEAR` times the tolerance ``tol`` a
    refinement is not stopped: it is converging slowly, not chasing (a 7-joint arm's least
    effort was stopped at 3.1e-5 against a tolerance of 1e-5, its optimum found).
    """
    # the first mesh's estimate is left out: too coarse to see what it has not resolved, it can
    # be lower than the next meshes' while they still converge (a spatial 6-joint arm: 0.023,
    # then 0.38, 0.91, 0.39, 0.05 as the refinement found the motion)
    errors = [r.error for r in history if r.success and math.isfinite(r.error)][1:]
    if len(errors) <= STALL_MESHES:
        return ""
    best_before = min(errors[:-STALL_MESHES])
    recent = errors[-STALL_MESHES:]
    if min(recent) > 0.5 * best_before and min(recent) > STALL_NEAR * tol:
        return (f"refinement stalled: the error estimate did not halve over the last {STALL_MESHES} meshes "
                f"(best {best_before:.2g} before them, {min(recent):.2g} since)")
    return ""


#: Solver statuses that a restoration cannot help: boxes only shrink an infeasible set, and an
#: interrupted, aborted or timed-out solve must stop.
_NOT_RESTORABLE = ("infeasib", "exception", "user_requested_stop", "interrupt", "walltime", "cputime")


def _restorable(status: str) -> bool:
    """Whether a failed first mesh with this solver status is worth a bounded restoration."""
    low = status.lower()
    return not any(word in low for word in _NOT_RESTORABLE)


def _horizon_restorable(problem: OptimalControlProblem, status: str) -> bool:
    """Whether a first mesh the solver calls infeasible is worth a fixed-horizon restoration.

    IPOPT's verdict is local: from the default guess of a minimum-time problem (the harmonic
    oscillator with four switches) it converges to a point of least infeasibility while the
    same NLP at any fixed horizon in the box, and the free one from that solution, solve.
    """
    tf_lb, tf_ub = problem.tf_box
    return "infeasib" in status.lower() and tf_ub > tf_lb


def _solve_fixed_horizon(problem: OptimalControlProblem, mesh: Mesh, nodes0: NodeValues, guess: Any, solver: str,
                         scaling: str | Scaling, solver_options: Options | None, expand: bool | str,
                         derivatives: str, verbose: bool, callback: Callable[[MeshRecord], None] | None,
                         history_len: int, deadline: float | None = None) -> Solution | None:
    """Solve a free-horizon problem on the same mesh with tf fixed: at the guess's, then at the box's top.

    The fixed-horizon NLP has no time variable scaling every defect, so it is far better
    conditioned from a poor guess; the caller re-solves the original problem from its
    solution.  Returns the first converged solution, or the last failed one.
    """
    tf_lb, tf_ub = problem.tf_box
    guess_tf = min(max(float(nodes0.tf), tf_lb), tf_ub)
    horizons = [guess_tf] + ([tf_ub] if math.isfinite(tf_ub) and tf_ub != guess_tf else [])
    # a guess of its own horizon would contradict the fixed one: only its other entries are kept
    fixed_guess = {k: v for k, v in guess.items() if k != "tf"} if isinstance(guess, dict) else None
    earlier: list[MeshRecord] = []
    rest: Solution | None = None
    for tf in horizons:
        offset = history_len + len(earlier)

        def shifted(record: MeshRecord, offset: int = offset) -> None:
            if callback is not None:
                callback(replace(record, iteration=record.iteration + offset))
        remaining = None if deadline is None else max(deadline - time.perf_counter(), 1e-3)
        fixed = replace(problem, tf=tf, name=f"{problem.name} (fixed-horizon restoration, tf = {tf:g})")
        rest = solve(fixed, mesh, solver=solver, refine=False, guess=fixed_guess, scaling=scaling,
                     solver_options=solver_options, verify=False, expand=expand, derivatives=derivatives,
                     verbose=verbose, callback=shifted, time_limit=remaining)
        rest.mesh_history = earlier + rest.mesh_history
        if rest.success:
            return rest
        earlier = list(rest.mesh_history)
    return rest


#: Half-width of the temporary box of an unbounded variable in the restoration
#: of a failed first mesh, in units of the problem's own scale of that variable.
_RESTORATION_WIDTH = 10.0


def _restoration_box(lb: np.ndarray, ub: np.ndarray, values: np.ndarray,
                     *known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Finite bounds where ``lb``/``ub`` are infinite: around the guess, ``_RESTORATION_WIDTH`` times its scale.

    ``values`` is ``(n, m)`` (the guess of each component at ``m`` points);
    ``known`` are further ``(n,)`` vectors (bounds, end-point values) whose
    finite entries set the scale too.
    """
    n = lb.size
    if n == 0:
        return lb.copy(), ub.copy()
    vals = np.asarray(values, dtype=float).reshape(n, -1)
    scale = np.ones(n)
    for v in (vals, lb[:, None], ub[:, None], *(np.asarray(k, dtype=float)[:, None] for k in known)):
        scale = np.maximum(scale, np.where(np.isfinite(v), np.abs(v), 0.0).max(axis=1, initial=0.0))
    centre = vals.mean(axis=1) if vals.shape[1] else np.zeros(n)
    half = _RESTORATION_WIDTH * scale
    return (np.where(np.isfinite(lb), lb, centre - half), np.where(np.isfinite(ub), ub, centre + half))


def _solve_restoration(problem: OptimalControlProblem, mesh: Mesh, nodes0: NodeValues, guess: Any,
                       settings: MeshRefinement | None, solver: str, scaling: str | Scaling,
                       solver_options: Options | None, expand: bool | str, derivatives: str, verbose: bool,
                       callback: Callable[[MeshRecord], None] | None, history_len: int,
                       deadline: float | None = None) -> Solution | None:
    """Solve the problem with a temporary box on every unbounded state, control and parameter.

    A first mesh that fails from the default guess of a problem without
    bounds has usually run off along a direction that the coarse
    discretisation does not penalise (Garg et al.'s problem: the objective to
    -1e12 on 4 x 4 LG points).  Inside the temporary boxes the same mesh (and
    its refinement) finds the solution; the caller then re-solves the
    original problem from it.  Returns None when every variable is bounded
    already (there is nothing to restore).
    """
    pr = problem
    eb = pr.endpoint_bounds()
    x_lb, x_ub = _restoration_box(pr.x_lb, pr.x_ub, nodes0.X, eb["x0_lb"], eb["x0_ub"], eb["xf_lb"], eb["xf_ub"])
    u_lb, u_ub = _restoration_box(pr.u_lb, pr.u_ub, nodes0.U)
    p_lb, p_ub = _restoration_box(pr.p_lb, pr.p_ub, nodes0.p[:, None])
    unchanged = all(np.array_equal(a, b) for a, b in ((x_lb, pr.x_lb), (x_ub, pr.x_ub), (u_lb, pr.u_lb),
                                                       (u_ub, pr.u_ub), (p_lb, pr.p_lb), (p_ub, pr.p_ub)))
    if unchanged:
        return None
    bounded = replace(pr, x_lb=x_lb, x_ub=x_ub, u_lb=u_lb, u_ub=u_ub, p_lb=p_lb, p_ub=p_ub,
                      name=f"{pr.name} (bounded restoration)")
    shifted: Callable[[MeshRecord], None] | None = None
    if callback is not None:
        report = callback

        def shifted(record: MeshRecord) -> None:
            report(replace(record, iteration=record.iteration + history_len))
    remaining = None if deadline is None else max(deadline - time.perf_counter(), 1e-3)
    return solve(bounded, mesh, solver=solver, refine=settings or False, guess=guess, scaling=scaling,
                 solver_options=solver_options, verify=False, expand=expand, derivatives=derivatives,
                 verbose=verbose, callback=shifted, time_limit=remaining)
