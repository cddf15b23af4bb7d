"""The ``solution.json`` record of a solve: the status word and the keys every base shares.

What a solution *is* (status, verification, objective, timing) is decided
here, once for every base; writing and reading the files is the results
layer's job (:mod:`ffspace.results`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["verification_record", "contract_status", "contract_record", "diagnose"]


def verification_record(verification: Any) -> dict[str, float | None]:
    """The ``verification`` entry of ``solution.json``.

    Parameters
    ----------
    verification
        A :class:`ffspace.ocp.Verification`, or ``None`` when the solve was
        not re-simulated.

    Returns
    -------
    dict
        ``max_state_error``, ``final_state_error``,
        ``max_constraint_violation`` (the larger of the path and boundary
        violations), and where the state error is largest: ``max_state_error_t_s``
        and ``max_state_error_state``; ``interval_state_error`` (each mesh interval re-simulated
        from the plan's own state, when the state error misses its tolerance); all ``None``
        without a verification.
    """
    if verification is None:
        return {"max_state_error": None, "final_state_error": None, "max_constraint_violation": None,
                "max_state_error_t_s": None, "max_state_error_state": None, "interval_state_error": None}
    return {
        "max_state_error": float(verification.max_state_error),
        "final_state_error": float(verification.final_state_error),
        "max_constraint_violation": float(max(verification.max_path_violation,
                                              verification.max_boundary_violation)),
        "max_state_error_t_s": verification.worst_time,
        "max_state_error_state": verification.worst_state,
        "interval_state_error": verification.interval_state_error,
    }


def contract_status(solution: Any, checks_passed: bool = True) -> str:
    """The ``status`` word of ``solution.json``, the same for planar and spatial bases.

    Parameters
    ----------
    solution
        An :class:`ffspace.ocp.Solution`.
    checks_passed
        Further checks of the caller (the spatial base's numeric-Pinocchio
        re-simulation); False makes a verified solution ``"unverified"``.

    Returns
    -------
    str
        ``"optimal"`` (converged, verified and checked), ``"unverified"``
        (converged, not verified), ``"infeasible"`` (the solver says so), or the
        solver's own status for any other failure -- never ``"optimal"`` then.
    """
    if solution.success:
        return "optimal" if solution.verified and checks_passed else "unverified"
    raw = str(solution.status)
    if "infeasib" in raw.lower():
        return "infeasible"
    return raw if raw != "optimal" else "failed"


def contract_record(problem: Any, solution: Any, status: str, timing: dict, attitude_final_rad: float,
                    attitude_max_abs_rad: float, urdf: Any, ee_frame: str | None = None,
                    checks_passed: bool = True) -> dict:
    """The keys of ``solution.json`` that planar and spatial bases share.

    Parameters
    ----------
    problem
        The space problem (objective, t0, tf, solver options, path).
    solution
        The :class:`ffspace.ocp.Solution`.
    status
        From :func:`contract_status`.
    timing
        ``build_s``, ``solve_s``, ``total_s``.
    attitude_final_rad, attitude_max_abs_rad
        Base attitude displacement at tf and its peak.
    urdf
        The servicer's URDF path.
    ee_frame
        The end-effector frame the targets and figures used.
    checks_passed
        The formulation's own re-simulation (a spatial base's numeric Pinocchio) agrees:
        ``verified`` is true only when every re-simulation verifies the solution
        (``verification`` holds the optimiser's own, ``checks`` the other).

    Returns
    -------
    dict
        The caller adds its base's own entries (mesh, metrics, ...).
    """
    return {
        "status": status,
        "objective_name": problem.objective.name,
        "objective": float(solution.objective),
        "t0": float(solution.t0),
        "tf": float(solution.tf),
        "tf_bounds": None if problem.tf_bounds is None else list(problem.tf_bounds),
        "verified": bool(solution.verified and checks_passed),
        "verification": verification_record(solution.verification),
        "timing": dict(timing),
        "attitude": {"final_rad": attitude_final_rad, "max_abs_rad": attitude_max_abs_rad},
        "nlp_solver": problem.solver.nlp_solver,
        "solver_status": str(solution.status),
        "urdf": str(urdf),
        "ee_frame": ee_frame,
        "problem_file": None if problem.path is None else str(problem.path),
    }


def _largest_miss(verification: Any, checks: dict[str, Any] | None) -> float:
    """The largest re-simulation error, the optimiser's and numeric Pinocchio's (``verify_tolerance`` sets both)."""
    checks = checks or {}
    return max(verification.max_state_error, checks.get("pinocchio_max_q_error", 0.0),
               checks.get("pinocchio_max_v_error", 0.0))


def _round_up(x: float) -> float:
    """The next 1, 2 or 5 times a power of ten at or above ``x`` (a tolerance to suggest)."""
    if not (x > 0.0) or not np.isfinite(x):
        return x
    exponent = np.floor(np.log10(x))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        if mantissa * 10.0**exponent >= x * (1 - 1e-12):
            return float(mantissa * 10.0**exponent)
    return float(10.0 ** (exponent + 1))


#: Errors above this (relative) are no near miss: no tolerance advice for them.
_NEAR_MISS = 1e-2
#: An end effector this far from its target at tf (m) in the re-simulation is reported.
_EE_MISS_M = 1e-2


#: Objective terms of the base disturbance: singular in the torques (see :data:`.reference.SINGULAR_TERMS`).
_DISTURBANCE_TERMS = ("shoulder", "base_com", "attitude", "attitude_final")


def _disturbance_advice(objective: Any) -> str | None:
    """What to change in a disturbance objective whose meshes keep finding unresolved motion, or None.

    Such an objective is singular in the torques: the less the effort term weighs, the faster
    its optimal motion cycles the joints to hold the base (docs/robustness.md, class 1).  A
    tenfold effort weight (p4-s2 under ``attitude_final + 0.05*effort``: unverified after 7
    meshes; ``+ 0.5*effort``: optimal, 9 meshes) or the constrained form (least effort under
    the rotation accepted) gives a motion the mesh resolves.
    """
    weights = dict(getattr(objective, "weights", {}) or {})
    disturbance = [n for n in _DISTURBANCE_TERMS if n in weights]
    if not disturbance:
        return None
    heavier = dict(weights)
    # without an effort term the default regularisation (5 % at the least-effort motion) applied
    heavier["effort"] = 10.0 * weights.get("effort", 0.05 * weights[disturbance[0]])
    written = " + ".join(n if w == 1.0 else f"{w:g}*{n}" for n, w in heavier.items())
    if "effort" not in weights:
        written += '", normalise = true'
    else:
        written += '"'
    bound = "attitude_final_max" if "attitude_final" in disturbance or "attitude" in disturbance else None
    constrained = (f' or state the rotation you accept instead (name = "effort" with [constraints] {bound}: '
                   "least effort under that bound)") if bound else ""
    return (f"the objective rewards motion faster than the mesh resolves: weigh effort more "
            f"(name = \"{written}){constrained}")


def _stalled(history: list[Any], tolerance: float, demands: Sequence[str] = (),
             objective: Any = None) -> tuple[str, str] | None:
    """A refinement that is not converging: the reason and the advice, or None.

    Stalled: four meshes or more, and the last three error estimates all above half the best
    one before them and far above the tolerance.  Raising the mesh cap does not help such a
    run (TALOS's arm with an end-effector pose target under a 0.5 deg bound: the estimate
    stayed at 5e-2 to 2e-1 over nine meshes while the objective rose from 0.30 to 1.78, each
    mesh's optimum a wrist flick as fast as that mesh could not resolve).
    """
    if len(history) < 4:
        return None
    errors = [float(h.error) for h in history]
    before, recent = errors[:-3], errors[-3:]
    if not (min(recent) > 0.5 * min(before) and min(recent) > 100.0 * tolerance):
        return None
    objectives = [float(h.objective) for h in history]
    rising = all(b > a for a, b in zip(objectives[-4:], objectives[-3:])) and objectives[-1] > 1.1 * objectives[-4]
    reason = (f"the error estimate stalled at {min(recent):.2g}-{max(recent):.2g} over the last 3 meshes "
              f"(best before them {min(before):.2g})")
    if rising:
        reason += (f" while the objective rose on each refined mesh ({objectives[-4]:.4g} -> {objectives[-1]:.4g}): "
                   "each mesh's optimum exploits motion faster than it resolves, and the true optimum "
                   "costs more than any of them")
    loosen = ", ".join([*demands, "lengthen [time] tf"])
    disturbance = _disturbance_advice(objective)
    advice = (f"more meshes are unlikely to help: {disturbance + '; or ' if disturbance else ''}"
              f"{'loosen ' if demands else ''}{loosen}, start from a "
              "related solution (ffspace solve --guess DIR), or bound the joint rates ([bounds] rate) so "
              "the motion cannot hide in fast flicks of light joints")
    return reason, advice


def diagnose(solution: Any, checks: dict[str, Any], tolerance: float, max_mesh_iterations: int,
             demands: Sequence[str] = (), objective: Any = None) -> tuple[str | None, list[str]]:
    """Why a solve is not optimal, and what to change: the ``reason`` and ``advice`` of solution.json.

    Parameters
    ----------
    solution
        The :class:`ffspace.ocp.Solution`.
    checks
        The formulation's independent checks (``pinocchio_ok`` and errors for a spatial base).
    tolerance
        The mesh-refinement tolerance (``[solver] tolerance``).
    max_mesh_iterations
        The mesh-refinement cap (``[solver] max_mesh_iterations``).
    demands
        What the problem asks that could be loosened, as the user wrote it (e.g.
        ``"the attitude bound ([constraints] attitude_final_max)"``); named in the advice.
    objective
        The :class:`~ffspace.space.objectives.ObjectiveSpec` minimised as written: a
        disturbance objective whose refinement stalls is told how to weigh effort more.

    Returns
    -------
    reason : str or None
        One sentence with the measured numbers and the tolerances they missed;
        ``None`` for an optimal solution.
    advice : list of str
        What to try, naming the problem-file keys.
    """
    reasons: list[str] = []
    advice: list[str] = []
    history = list(solution.mesh_history)
    last = history[-1] if history else None
    time_advice = ("raise [solver] time_limit (or ffspace solve --time-limit), or start from a related "
                   "solution (ffspace solve --guess DIR)")
    if not solution.success:
        where = f" on mesh {last.iteration}" if last is not None else ""
        reasons.append(f"the NLP solver stopped with status {solution.status!r}{where}")
        if "walltime" in str(solution.status).lower():
            reasons[-1] += ": the [solver] time_limit ran out"
            advice.append(time_advice)
        elif "infeasib" in str(solution.status).lower():
            advice.append("check that the boundary values can be reached within [bounds] torque/rate "
                          "and the time horizon (a longer [time] tf, wider bounds)"
                          + (f"; or loosen {', '.join(demands)}" if demands else ""))
        else:
            advice.append("start from another guess (ffspace solve --guess DIR with a related solution) "
                          "or add a small effort term to the objective (e.g. '+ 0.01*effort')")
        return "; ".join(reasons), advice
    stall = _stalled(history, tolerance, demands, objective)
    if "time limit" in str(solution.status):
        error = f" (error estimate {last.error:.2g} > [solver] tolerance {tolerance:.2g})" if last is not None and \
            last.error > tolerance else ""
        reasons.append(f"the [solver] time_limit stopped the mesh refinement after {len(history)} meshes{error}")
        advice.append(time_advice if not stall else stall[1])
        if stall:
            reasons.append(stall[0])
    elif last is not None and last.error > tolerance:
        # the optimiser stops a refinement whose estimate no longer falls before its cap
        stopped = ("stopped early, its estimate no longer falling," if "refinement stalled" in str(solution.status)
                   else f"stopped at its cap of {max_mesh_iterations} iterations")
        reasons.append(f"mesh refinement {stopped} after {len(history)} meshes with error "
                       f"estimate {last.error:.2g} > [solver] tolerance {tolerance:.2g}")
        if stall:
            reasons.append(stall[0])
            advice.append(stall[1])
        else:
            advice.append(f"raise [solver] max_mesh_iterations (now {max_mesh_iterations}) or loosen "
                          f"[solver] tolerance (now {tolerance:g})")
    ver = solution.verification
    unstable = False
    if ver is not None and not ver.verified:
        tol = ver.tolerances
        parts = []
        if ver.max_state_error > tol.get("state", float("inf")):
            where = (f" at t = {ver.worst_time:.3g} s in {ver.worst_state}"
                     if ver.worst_time is not None and ver.worst_state else "")
            parts.append(f"state error {ver.max_state_error:.2g} > verify tolerance {tol['state']:.2g}{where}")
        if ver.max_path_violation > tol.get("path", float("inf")):
            parts.append(f"bound/path violation {ver.max_path_violation:.2g} > {tol['path']:.2g}")
        if ver.max_boundary_violation > tol.get("boundary", float("inf")):
            parts.append(f"boundary violation {ver.max_boundary_violation:.2g} > {tol['boundary']:.2g}")
        if parts:
            reasons.append("the re-simulation under the solution's torques misses it: " + ", ".join(parts))
        local = getattr(ver, "interval_state_error", None)
        unstable = local is not None and local <= tol.get("state", 0.0) and ver.max_state_error > tol["state"]
        if unstable:
            # the plan is right to its own precision: the miss is the dynamics', not the mesh's
            reasons.append(f"the motion is open-loop unstable: each mesh interval re-simulated from the plan's own "
                           f"state misses by at most {local:.2g}, and the dynamics amplify that to "
                           f"{ver.max_state_error:.2g} over the horizon")
            advice.append(f"a finer mesh will not close it: a replay of the torques without feedback drifts from "
                          f"this motion; execute it with feedback tracking, accept it as planned with [solver] "
                          f"verify_tolerance = {_round_up(_largest_miss(ver, checks)):g}, or make it less sensitive "
                          f"(slower joints, e.g. a longer tf or a larger effort weight, may be)")
        # (a stalled refinement or an error far beyond any tolerance: no finer mesh will close it)
        elif parts and not stall and ver.max_state_error > _NEAR_MISS:
            advice.append(f"a state error of {ver.max_state_error:.2g} is no tolerance question: the torques do "
                          "not produce this motion; where they saturate or chatter, add a small effort term or "
                          "a torque-rate penalty (objective '... + 1e-2*torque_rate'), or start from a related "
                          "solution (ffspace solve --guess DIR)")
        if parts and not stall and not unstable and ver.max_state_error <= _NEAR_MISS:
            advice.append("a finer mesh (lower [solver] tolerance, more max_mesh_iterations) usually closes "
                          "it; where torques saturate or chatter, add a small effort term or a torque-rate "
                          "penalty (objective '... + 1e-2*torque_rate'); [solver] verify_tolerance sets the "
                          "accepted error")
    if checks and not checks.get("ok", True):
        reasons.append(f"the numeric-Pinocchio re-simulation misses it: q error "
                       f"{checks.get('pinocchio_max_q_error', float('nan')):.2g}, v error "
                       f"{checks.get('pinocchio_max_v_error', float('nan')):.2g} > "
                       f"{checks.get('pinocchio_tol', float('nan')):.2g}")
        worst = max(checks.get("pinocchio_max_q_error", 0.0), checks.get("pinocchio_max_v_error", 0.0))
        if unstable:
            pass  # the same amplification: the advice above stands
        elif worst <= _NEAR_MISS:
            advice.append(f"a finer mesh (lower [solver] tolerance, now {tolerance:g}) makes the interpolated "
                          f"torques reproduce the states more closely; [solver] verify_tolerance = "
                          f"{_round_up(worst):g} would accept this one (its error is {worst:.2g})")
        else:
            advice.append(f"an error of {worst:.2g} is no tolerance question: the torques do not produce this "
                          "motion; see the other reasons")
    ee_miss = checks.get("pinocchio_final_ee_error_m") if checks else None
    where = "in the numeric-Pinocchio re-simulation"
    if ee_miss is None and checks:
        ee_miss, where = checks.get("final_ee_error_m"), "in the solution"  # a planar base
    if ee_miss is not None and ee_miss > _EE_MISS_M:
        reasons.append(f"{where} the end effector ends {ee_miss:.3g} m from the [target]")
    # (after a stalled refinement the miss is the unresolved motion's, not the target's fault)
    if ee_miss is not None and ee_miss > _EE_MISS_M and not stall:
        advice.append("the target may be out of the arm's reach from this start (the reach check before "
                      "solving is only a necessary condition), or the solve settled on a motion toward "
                      "another arm configuration: solve a [final] joints target that reaches it (its pose: "
                      "ffspace eval) and start from that (ffspace solve --guess DIR), or try a nearer target")
    if not reasons:
        return None, []
    return "; ".join(reasons), advice
