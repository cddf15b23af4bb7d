"""The ``solution.json`` record of a solve: the status word and the keys every base shares.

What a solution *is* (status, verification, objective, timing) is decided
here, once for every base; writing and reading the files is the results
layer's job (:mod:`ffspace.results`).
"""

from __future__ import annotations

from typing import Any

__all__ = ["verification_record", "contract_status", "contract_record"]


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
        ``max_state_error``, ``final_state_error`` and
        ``max_constraint_violation`` (the larger of the path and boundary
        violations); all ``None`` without a verification.
    """
    if verification is None:
        return {"max_state_error": None, "final_state_error": None, "max_constraint_violation": None}
    return {
        "max_state_error": float(verification.max_state_error),
        "final_state_error": float(verification.final_state_error),
        "max_constraint_violation": float(max(verification.max_path_violation,
                                              verification.max_boundary_violation)),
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
                    attitude_max_abs_rad: float, urdf: Any) -> dict:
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

    Returns
    -------
    dict
        The caller adds its base's own entries (mesh, metrics, ...).
    """
    return {
        "status": status,
        "objective_name": problem.objective.name,
        "objective": float(solution.objective),
        "t0": float(problem.t0),
        "tf": float(problem.tf),
        "verified": bool(solution.verified),
        "verification": verification_record(solution.verification),
        "timing": dict(timing),
        "attitude": {"final_rad": attitude_final_rad, "max_abs_rad": attitude_max_abs_rad},
        "nlp_solver": problem.solver.nlp_solver,
        "solver_status": str(solution.status),
        "urdf": str(urdf),
        "problem_file": None if problem.path is None else str(problem.path),
    }
