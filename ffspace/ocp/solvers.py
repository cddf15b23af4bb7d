"""NLP solver back ends, all through CasADi's ``nlpsol``.

Each back end is one function with the uniform signature
``backend(nlp, options, verbose) -> casadi.Function``; :data:`SOLVERS` is the
registry and :func:`available_solvers` lists the ones that can run here (SNOPT
only when CasADi can load its plugin, which needs the user's SNOPT library).

Multiplier convention: CasADi returns ``lam_g`` with the Lagrangian
``f + lam_g^T g``, so a multiplier is positive when the upper bound of a row is
active and negative at the lower bound; IPOPT, sqpmethod and SNOPT results are
all mapped to this one convention by CasADi.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import casadi as ca

from ..errors import ChoiceError, SolverError

if TYPE_CHECKING:  # pragma: no cover
    from .sqp import ProxqpSQP

__all__ = ["SOLVERS", "available_solvers", "make_solver", "require_solver", "solver_outcome"]

#: CasADi options and NLP dicts: string keys, values of any kind.
Options = dict[str, Any]

Backend = Callable[[Options, Options | None, bool], ca.Function]


def _merge(base: Options, extra: Options | None) -> Options:
    out = dict(base)
    for key, value in (extra or {}).items():
        if value is None:  # None removes a default option
            out.pop(key, None)
        elif isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _with_derivatives(nlp: Options, merged: Options, plugin: str) -> Options:
    """Hand the transcription's structured derivatives (``nlp["derivatives"]``) to the plugin.

    Functions the caller gave in the options win; a limited-memory Hessian
    needs no Hessian function.
    """
    derivs = nlp.pop("derivatives", None)
    if derivs is None:
        return merged
    inner = merged.get(plugin, {}) if plugin == "ipopt" else merged
    limited = inner.get("hessian_approximation", "exact") == "limited-memory"
    for key, fun in derivs.solver_options(plugin).items():
        if key == "hess_lag" and limited:
            continue
        merged.setdefault(key, fun)
    return merged


def _ipopt(nlp: Options, options: Options | None, verbose: bool) -> ca.Function:
    """IPOPT (interior point), exact Hessian, MUMPS."""
    base: dict[str, Any] = {
        "print_time": bool(verbose),
        "ipopt": {"print_level": 5 if verbose else 0, "sb": "yes", "tol": 1e-10, "mu_strategy": "adaptive",
                  "max_iter": 1000, "acceptable_tol": 1e-8,
                  # three iterates at the acceptable level, not IPOPT's 15: a converging solve passes
                  # 1e-8 to 1e-10 in one or two steps, so only a solve stuck at its rounding floor
                  # waits (inf_du ~1e-9 on a 5-link planar arm, objective ~300).  Generated servicer
                  # p5-s3 least effort: 539 -> 384 iterations, 30-36 -> 20-22 s, same optimum to 10 digits.
                  "acceptable_iter": 3,
                  # MUMPS's QAMD ordering instead of its automatic choice: the same iterates, 10-25 %
                  # less IPOPT time on every arm measured (paper problem 0.268 -> 0.258 s; UR3, G1,
                  # Kinova, Baxter under a tight bound: 1.87 -> 1.53, 1.64 -> 1.25, 10.1 -> 8.4,
                  # 28.6 -> 25.2 s).  Collocation's KKT is block-banded in time with a few dense
                  # rows (t0, tf, static parameters), which QAMD is made for.
                  "mumps_pivot_order": 6},
    }
    opts = dict(options or {})
    # accept both {"ipopt": {...}} and flat "ipopt.max_iter" style keys
    flat = {k: opts.pop(k) for k in list(opts) if k.startswith("ipopt.")}
    merged = _merge(base, opts)
    for k, v in flat.items():
        merged["ipopt"][k.split(".", 1)[1]] = v
    if "expand" in nlp:
        merged["expand"] = nlp.pop("expand")
    merged = _with_derivatives(nlp, merged, "ipopt")
    return ca.nlpsol("gpm_ipopt", "ipopt", nlp, merged)


def _sqp_proxqp(nlp: Options, options: Options | None, verbose: bool) -> "ProxqpSQP":
    """The own SQP on ProxQP (:mod:`ffspace.ocp.sqp`): exact Hessian, warm-started sparse QPs."""
    from .sqp import ProxqpSQP

    return ProxqpSQP(nlp, options, verbose)


def _sqpmethod_proxqp(nlp: Options, options: Options | None, verbose: bool) -> ca.Function:
    """CasADi ``sqpmethod`` with ProxQP for the QP subproblems (the former ``sqp-proxqp``).

    Default: a limited-memory BFGS Hessian.  It is positive definite, so every
    QP is convex, as ProxQP requires.  The exact Lagrangian Hessian
    (``{"hessian_approximation": "exact"}``) converges in far fewer iterations
    near a solution (2 on a linear-quadratic problem instead of ~50), but from
    a poor guess on a non-convex problem it is indefinite and the SQP stalled
    in our tests; CasADi's ``convexify_strategy="regularize"`` made it crawl
    (hundreds of iterations on a linear-quadratic problem) and the eigenvalue
    strategies aborted.  ``solve`` starts the SQP from least-squares
    multipliers, which the exact-Hessian variant needs (with zero multipliers
    its first QP carries no constraint curvature).
    """
    base: dict[str, Any] = {
        "qpsol": "proxqp",
        "hessian_approximation": "limited-memory",
        "lbfgs_memory": 20,
        "max_iter": 1000,
        "tol_pr": 1e-10,
        "tol_du": 1e-9,
        "min_step_size": 1e-14,
        "print_time": bool(verbose),
        "print_header": bool(verbose),
        "print_iteration": bool(verbose),
        "print_status": bool(verbose),
        "qpsol_options": {
            "error_on_fail": False,
            "proxqp": {"eps_abs": 1e-11, "eps_rel": 0.0, "max_iter": 1000, "verbose": False},
        },
    }
    merged = _merge(base, options)
    if "expand" in nlp:
        merged["expand"] = nlp.pop("expand")
    merged = _with_derivatives(nlp, merged, "sqpmethod")
    return ca.nlpsol("gpm_sqp_proxqp", "sqpmethod", nlp, merged)


def _snopt(nlp: Options, options: Options | None, verbose: bool) -> ca.Function:
    """SNOPT, if the user has it (CasADi plugin + SNOPT library)."""
    if not _snopt_loads():
        raise SolverError("solver 'snopt': CasADi cannot load its SNOPT plugin on this machine")
    base: dict[str, Any] = {"print_time": bool(verbose),
                            "snopt": {"Major optimality tolerance": 1e-10,
                                      "Major feasibility tolerance": 1e-10}}
    merged = _merge(base, options)
    if "expand" in nlp:
        merged["expand"] = nlp.pop("expand")
    nlp.pop("derivatives", None)  # SNOPT forms its own (first) derivatives
    return ca.nlpsol("gpm_snopt", "snopt", nlp, merged)


def _snopt_loads() -> bool:
    try:
        if not ca.has_nlpsol("snopt"):
            return False
        ca.load_nlpsol("snopt")
        return True
    except Exception:  # noqa: BLE001 - any failure means "not available"
        return False


SOLVERS: dict[str, Backend] = {
    "ipopt": _ipopt,
    "sqp-proxqp": _sqp_proxqp,
    "sqpmethod-proxqp": _sqpmethod_proxqp,
    "snopt": _snopt,
}


def available_solvers() -> list[str]:
    """Names of the back ends that can run on this machine.

    Returns
    -------
    list of str
    """
    names = ["ipopt", "sqp-proxqp", "sqpmethod-proxqp"]
    if _snopt_loads():
        names.append("snopt")
    return names


def require_solver(name: str) -> None:
    """Refuse a solver name that cannot run here, saying why.

    Parameters
    ----------
    name
        A solver name.

    Raises
    ------
    SolverError
        ``"snopt"`` without its library: what to install and where.
    ChoiceError
        Any other name not in :func:`available_solvers`, listing those.
    """
    if name == "ipopt":  # ships with CasADi; the probe of the others loads plugins
        return
    if name == "snopt" and not _snopt_loads():
        # a known solver whose library is missing: say what to install, not "unknown"
        raise SolverError("solver 'snopt' needs SNOPT 7 as a shared library, libsnopt7.so, which is not "
                          "distributed with CasADi: put it next to CasADi's libcasadi_nlpsol_snopt.so or on "
                          "LD_LIBRARY_PATH (docs/explanation/gpm.md, 'SNOPT'); available here: "
                          + ", ".join(available_solvers()))
    if name not in available_solvers():
        raise ChoiceError("solver", name, available_solvers())


def make_solver(name: str, nlp: Options, options: Options | None = None, verbose: bool = False) -> ca.Function:
    """Build the CasADi solver ``name`` for the NLP ``{x, f, g}``.

    Parameters
    ----------
    name
        One of :func:`available_solvers`.
    nlp
        CasADi NLP dict; an extra key ``"expand"`` is passed on as the option,
        an extra key ``"derivatives"`` (a
        :class:`~ffspace.ocp._derivatives.StructuredDerivatives`) supplies the
        gradient, Jacobian and Hessian functions (IPOPT, sqpmethod).
    options
        Back-end options merged over the defaults (nested dicts merge).
    verbose
        Print the solver's iteration log.

    Returns
    -------
    casadi.Function

    Raises
    ------
    ChoiceError
        Unknown or unavailable solver name; the message lists the available ones.
    SolverError
        The back end rejected the options, or SNOPT's library is missing.
    """
    require_solver(name)
    try:
        return SOLVERS[name](dict(nlp), options, verbose)
    except RuntimeError as exc:
        raise SolverError(f"solver {name!r} could not be created: {exc}") from exc


def solver_outcome(solver: ca.Function) -> tuple[bool, str, int]:
    """``(success, status, iterations)`` of the last call of a CasADi solver.

    Parameters
    ----------
    solver
        A solver created by :func:`make_solver` that has been called.

    Returns
    -------
    tuple

    Raises
    ------
    KeyboardInterrupt
        If Ctrl-C or SIGTERM arrived during the call: CasADi reports it as a
        failed solve (``NonIpopt_Exception_Thrown``), which must not be taken
        for a failed mesh.
    """
    from .._interrupt import raise_if_interrupted

    raise_if_interrupted()
    try:
        stats = solver.stats()
    except RuntimeError:  # CasADi can fail to report the stats of an aborted sqpmethod
        return False, "solver stats unavailable (aborted)", -1
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False))
    iterations = int(stats.get("iter_count", -1))
    return success, status, iterations
