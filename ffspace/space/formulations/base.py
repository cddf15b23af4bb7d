"""The interface every base kind implements: from a bound problem to an OCP and back.

A formulation owns the choice of states for one kind of floating base, and
everything that depends on it: the optimal control problem, its first guess,
the named physical quantities that objectives square (one name-to-quantity
map, so an objective term is written once for every base, see
:data:`ffspace.space.objectives.TERM_QUANTITIES`), the sampled motion, and any
check of a solution that is independent of the optimiser.  The pipeline
(:func:`ffspace.space.solve`) only talks to this interface.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import casadi as ca
import numpy as np

from ..objectives import RATE_TERMS, ObjectiveSpec, running_cost, terminal_cost

if TYPE_CHECKING:  # pragma: no cover
    from ...dynamics import SymbolicDynamics
    from ...model import ServicerModel
    from ...ocp import OptimalControlProblem, Solution
    from ..motion import Motion
    from ..problem import BoundProblem, ConstraintOptions

__all__ = ["Formulation", "SpaceOCP", "adapt_guess", "clipped_guess", "collision_rows", "constraint_rows",
           "objective_functions",
           "ocp_constraints", "samples_as_guess", "split_torque_samples", "time_arguments", "torque_function",
           "torque_state_ocp"]

#: ``t[N] -> (x[N, nx], u[N, nu])``.
GuessFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True, eq=False)
class SpaceOCP:
    """A bound problem written as an :class:`ffspace.ocp.OptimalControlProblem` by one formulation.

    Attributes
    ----------
    bound
        The bound problem it was built from.
    ocp
        The optimal control problem.
    formulation
        The formulation's name (``"reduced"``, ``"full"``, ``"spatial"``).
    guess
        ``t -> (x[N, nx], u[N, nu])``: the first guess.
    data
        What the formulation keeps for sampling and checking its solutions.
    """

    bound: BoundProblem
    ocp: OptimalControlProblem
    formulation: str
    guess: GuessFunction
    data: Mapping[str, Any] = field(default_factory=dict)


class Formulation(ABC):
    """One kind of floating base as optimal control problems.

    Parameters
    ----------
    servicer
        The servicer model (its base kind is :attr:`base_kind`).
    dynamics
        Its symbolic dynamics.
    """

    #: The :attr:`ffspace.model.ServicerModel.base_kind` this formulation handles.
    base_kind: ClassVar[str]
    #: The formulation names it accepts (``[solver] formulation``); the first is the default.
    names: ClassVar[tuple[str, ...]]

    def __init__(self, servicer: ServicerModel, dynamics: SymbolicDynamics) -> None:
        self.servicer = servicer
        self.dynamics = dynamics

    @abstractmethod
    def transcribe(self, bound: BoundProblem) -> SpaceOCP:
        """Build the optimal control problem of a bound problem (its objective included)."""

    @abstractmethod
    def state_from_trajectory(self, space_ocp: SpaceOCP, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """States ``x[N, nx]`` of this formulation from trajectory.csv's ``q:``/``v:`` columns."""

    @abstractmethod
    def motion(self, space_ocp: SpaceOCP, t: np.ndarray, xs: np.ndarray, us: np.ndarray,
               label: str = "") -> Motion:
        """Complete sampled states and torques with the dynamics' quantities."""

    def check(self, space_ocp: SpaceOCP, solution: Solution, motion: Motion) -> dict[str, Any]:
        """Checks of a solution (and its sampled motion) that do not use the optimiser's own code.

        Returns
        -------
        dict
            Named check values and ``"ok"`` (whether they pass); empty when
            the formulation has none beyond the optimiser's verification.
        """
        return {}

    def record(self, space_ocp: SpaceOCP) -> dict[str, Any]:
        """Base-specific entries of ``solution.json``."""
        return {}


#: One constraint row: an expression, its lower and its upper bound.
Row = tuple[Any, float, float]


def objective_functions(spec: ObjectiveSpec, x: ca.SX, u: ca.SX, quantities: Mapping[str, Any],
                        x_initial: ca.SX, x_final: ca.SX, end_quantities: Mapping[str, Any]
                        ) -> tuple[ca.Function | None, Callable[..., Any] | None]:
    """The Lagrange and Mayer terms of an objective from a formulation's named quantities.

    Parameters
    ----------
    spec
        The objective.
    x, u
        State and control symbols.
    quantities
        Running quantities of ``x`` and ``u`` (see :func:`~ffspace.space.objectives.running_cost`).
    x_initial, x_final
        Symbols of the state at t0 and tf.
    end_quantities
        End-point quantities of ``x_initial`` and ``x_final`` (see
        :func:`~ffspace.space.objectives.terminal_cost`); ``duration`` (``tf - t0``) is added here.

    Returns
    -------
    lagrange : casadi.Function or None
        ``(x, u) -> L``, without the terms of the torque rate (:data:`~ffspace.space.objectives.RATE_TERMS`:
        the rate is not a quantity of ``x`` and ``u``; :func:`torque_state_ocp` adds them), so possibly zero.
    mayer : callable or None
        ``(x0, t0, xf, tf, p) -> phi`` as :class:`ffspace.ocp.OptimalControlProblem` takes it.
    """
    lagrange = None
    if spec.has_running_cost:
        without_rate = spec.without(RATE_TERMS) or ObjectiveSpec(())
        lagrange = ca.Function("space_cost", [x, u], [ca.SX(running_cost(without_rate, quantities))],
                               ["x", "u"], ["L"])
    if not spec.has_terminal_cost:
        return lagrange, None
    t_a, t_b = ca.SX.sym("t0"), ca.SX.sym("tf")
    phi = terminal_cost(spec, {**end_quantities, "duration": t_b - t_a})
    f_phi = ca.Function("space_terminal", [x_initial, t_a, x_final, t_b], [ca.SX(phi)])
    return lagrange, f_phi


def constraint_rows(constraints: ConstraintOptions, attitude_measure: Callable[[float], float],
                    attitude_change_sq_final: Any, attitude_change_sq: Any, ee_position_base: Any
                    ) -> tuple[list[Row], list[Row]]:
    """The ``[constraints]`` table as path and end-point constraint rows, written once for every base.

    Parameters
    ----------
    constraints
        The problem's constraints.
    attitude_measure
        The formulation's ``attitude_change_sq`` of a given angle (rad -> rad^2): planar
        ``angle^2``, spatial ``4 sin^2(angle / 2)``.
    attitude_change_sq_final
        Expression of the end-point symbols: the attitude change measure at tf.
    attitude_change_sq
        Expression of the state: the attitude change measure from t0.
    ee_position_base
        Expression of the state: the end-effector position in the base link frame, m, 3-vector.

    Returns
    -------
    path_rows, end_rows : list
        ``(expression, lower, upper)`` rows.  An attitude row (rad^2) is divided by its bound
        (rad), so that its slope in the angle is about 2 whatever the bound: the solver's and the
        verification's tolerances are absolute, and the unscaled row of a 0.0005 rad bound
        (2.5e-7 rad^2, slope 1e-3) ended 2 % above it, 0.00051 rad, "verified".  Divided by the
        bound squared (slope 4000 at 0.0005 rad) the constraint dominated the first iterations
        and IPOPT ended in worse local optima (Kinova J 0.458 against 0.174, Baxter 10.65
        against 8.50).
    """
    path: list[Row] = []
    end: list[Row] = []
    if constraints.attitude_final_max is not None:
        bound = constraints.attitude_final_max
        end.append((attitude_change_sq_final / bound, -np.inf, attitude_measure(bound) / bound))
    if constraints.attitude_max is not None:
        bound = constraints.attitude_max
        path.append((attitude_change_sq / bound, -np.inf, attitude_measure(bound) / bound))
    for sphere in constraints.keep_out:
        gap = ee_position_base - ca.DM(sphere.center)
        path.append((ca.sumsqr(gap), sphere.radius**2, np.inf))
    return path, end


#: How much closer than at t0 (m, in the smooth measure) a pair may come whose start is already below the margin.
START_SLACK_M = 0.005


def collision_rows(bound: BoundProblem, servicer: ServicerModel, dynamics: SymbolicDynamics, q_pin_base: Any,
                   base_in_world: Callable[[], tuple[Any, Any]], start: tuple[Any, np.ndarray, Any, float]
                   ) -> tuple[list[Row], list[dict[str, Any]]]:
    """Clearance rows of the problem's ``[[obstacles]]`` / ``[collision]`` (none without them).

    Parameters
    ----------
    bound
        The bound problem (``bound.problem.collision``).
    servicer, dynamics
        The servicer and its symbolic dynamics (frame placements).
    q_pin_base
        Pinocchio configuration with the base frame at its identity pose (the joints from the
        state), SX: the link frames in the base frame.
    base_in_world
        Called when a world-fixed obstacle is checked: ``(p[3], R[3, 3])`` of the base frame in the
        world, SX of the state (and of time for the reduced planar formulation).
    start
        ``(x, x0, t, t0)``: the state and time symbols and their values at t0.  A pair whose
        smooth clearance at t0 is already below the margin (the covering spheres of links that sit
        close by design, such as a UR5's forearm and second wrist) would make the problem
        infeasible: its row's bound is lowered to that start value less :data:`START_SLACK_M`
        (the exact check still judges the true clearance).

    Returns
    -------
    rows : list
        ``(clearance, bound, inf)`` rows (see :func:`ffspace.space.collision.clearance_rows`).
    relaxed : list of dict
        The pairs whose bound was lowered: names, smooth clearance at t0 and the bound, m.
    """
    from ..collision import clearance_rows, scene_for
    from ..collision.geometry import BASE_JOINT

    spec = bound.problem.collision
    if spec is None:
        return [], []
    scene = scene_for(servicer, spec)
    base_placement = servicer.model.jointPlacements[BASE_JOINT]
    R_b0, p_b0 = ca.DM(np.asarray(base_placement.rotation)), ca.DM(np.asarray(base_placement.translation))

    def frame_in_base(name: str) -> tuple[Any, Any]:
        p, R = dynamics.frame_placement(name)(q_pin_base)
        # with the base at its identity configuration the base frame sits at its joint placement
        return ca.mtimes(R_b0.T, p - p_b0), ca.mtimes(R_b0.T, R)

    needs_world = any(o.joint != BASE_JOINT for o in scene.obstacles.values())
    smooth_margin = float(bound.problem.collision_smooth_margin if bound.problem.collision_smooth_margin is not None
                          else spec.margin)
    rows = clearance_rows(scene, frame_in_base, base_in_world() if needs_world else None, smooth_margin)
    x_sym, x0, t_sym, t0 = start
    at_start = ca.Function("clearance_start", [x_sym, t_sym], [ca.vertcat(*[r[0] for r in rows])])
    values = np.asarray(at_start(x0, t0), dtype=float).ravel()
    relaxed = []
    for k, value in enumerate(values):
        if value < smooth_margin:
            rows[k] = (rows[k][0], float(value) - START_SLACK_M, rows[k][2])
            relaxed.append({"pair": list(scene.row_name(k)), "smooth_clearance_t0_m": float(value),
                            "bound_m": float(value) - START_SLACK_M})
    return rows, relaxed


def ocp_constraints(x: ca.SX, u: ca.SX, path_rows: list[Row], x_initial: ca.SX, x_final: ca.SX, t_final: ca.SX,
                    end_rows: list[Row], t: ca.SX | None = None, nodes_only: int = 0) -> dict[str, Any]:
    """Keyword arguments of :class:`ffspace.ocp.OptimalControlProblem` for path and end-point rows.

    Parameters
    ----------
    x, u
        State and control symbols of the path rows.
    path_rows
        ``(expression of x and u, lower, upper)``.
    x_initial, x_final, t_final
        Symbols of the end-point rows.
    end_rows
        ``(expression of x_initial, x_final, t_final, lower, upper)``.
    t
        The time symbol, when a path row depends on time (``path(x, u, p, t)`` then).
    nodes_only
        The last ``nodes_only`` path rows are enforced at the collocation points only (the
        clearance rows, which the exact collision check judges between them, densely and on
        the real shapes; the mesh is then not refined for them).

    Returns
    -------
    dict
        ``path``, ``path_lb``, ``path_ub``, ``path_between_nodes``, ``boundary``, ``boundary_lb``,
        ``boundary_ub`` (those present).
    """
    out: dict[str, Any] = {}
    if path_rows:
        rows = ca.vertcat(*[r[0] for r in path_rows])
        if t is not None and ca.depends_on(rows, t):
            out["path"] = ca.Function("space_path", [x, u, ca.SX.sym("p", 0), t], [rows])
        else:
            out["path"] = ca.Function("space_path", [x, u], [rows])
        out["path_lb"] = [r[1] for r in path_rows]
        out["path_ub"] = [r[2] for r in path_rows]
        if nodes_only:
            out["path_between_nodes"] = [True] * (len(path_rows) - nodes_only) + [False] * nodes_only
    if end_rows:
        t_initial = ca.SX.sym("t0")
        out["boundary"] = ca.Function("space_boundary", [x_initial, t_initial, x_final, t_final],
                                      [ca.vertcat(*[r[0] for r in end_rows])])
        out["boundary_lb"] = [r[1] for r in end_rows]
        out["boundary_ub"] = [r[2] for r in end_rows]
    return out


def time_arguments(bound: BoundProblem) -> dict[str, Any]:
    """``t0``/``tf`` of the OCP: fixed, or ``tf`` a box for a free final time."""
    return {"t0": bound.t0, "tf": bound.tf if bound.tf_bounds is None else tuple(bound.tf_bounds)}


def clipped_guess(space_ocp: SpaceOCP, t: np.ndarray) -> dict[str, Any]:
    """The formulation's guess on ``t``, clipped into the box bounds (a guess is not a constraint).

    A smooth rest-to-rest blend can exceed a tight rate bound; the NLP then starts from the
    nearest point of the box instead of refusing the guess as bad input.
    """
    ocp = space_ocp.ocp
    xs, us = space_ocp.guess(t)
    guess: dict[str, Any] = {"t": t, "x": np.clip(xs, ocp.x_lb, ocp.x_ub), "u": np.clip(us, ocp.u_lb, ocp.u_ub)}
    if space_ocp.bound.tf_bounds is not None:
        guess["tf"] = float(t[-1])
    return guess


# ---- joint torques as states -------------------------------------------------------------------
# A rate limit or penalty needs dtau/dt.  The GPM's controls live at the LG points of each interval and
# jump between intervals, so their derivative is not a quantity of the transcription.  Writing the
# torques as states, tau' = r, with the rate r the control, makes tau continuous by construction
# (a state polynomial per interval, joined at the breaks), puts the torque bound on every state point
# (interval ends included), makes the rate limit a plain control bound, and the penalty the ordinary
# Lagrange term |r|^2 (integrated by the same Gauss quadrature).  The derivative of the torque's state
# polynomial at the LG points *is* r there, so this is the control-interpolant derivative of the other
# choice, with the continuity that choice would need as extra rows.  Nothing in ffspace.ocp changes.


def torque_state_ocp(space_ocp: SpaceOCP) -> SpaceOCP:
    """The same problem with the joint torques as states and their rates as controls (when it asks for it).

    Applied by every formulation at the end of its transcription: a bound problem with
    ``torque_rate_max`` (a ``[bounds] torque_rate`` limit, a ``torque_rate`` term, or
    ``torque_state``) gets the states ``[x; tau]``, the controls ``r = dtau/dt`` (N m / s, bounded by
    ``torque_rate_max``), the dynamics ``[f(x, tau); r]``, the torque bounds as state bounds, the
    objective plus ``w |r|^2`` (``w`` the ``torque_rate`` weight), and every other function of the
    formulation evaluated on ``x`` and ``tau``.  The torques at t0 and tf are free (within their bounds).

    Parameters
    ----------
    space_ocp
        The formulation's problem, its torques the controls.

    Returns
    -------
    SpaceOCP
        ``space_ocp`` itself when ``bound.torque_rate_max`` is ``None``; else the augmented problem,
        ``data["torque_state"]`` the number of the formulation's own states.
    """
    from ...ocp import Box, OptimalControlProblem

    bound = space_ocp.bound
    rate_max = bound.torque_rate_max
    if rate_max is None:
        return space_ocp
    ocp = space_ocp.ocp
    nx, nu, n_par = ocp.nx, ocp.nu, ocp.np
    x, tau, rate = ca.SX.sym("x", nx), ca.SX.sym("tau", nu), ca.SX.sym("tau_rate", nu)
    p, t = ca.SX.sym("p", n_par), ca.SX.sym("t")
    xt = ca.vertcat(x, tau)
    xt_a, xt_b = ca.SX.sym("x0", nx + nu), ca.SX.sym("xf", nx + nu)
    t_a, t_b = ca.SX.sym("t0"), ca.SX.sym("tf")
    args = ["x", "u", "p", "t"]

    def running(f: ca.Function | None, name: str, extra: Any = 0) -> ca.Function | None:
        if f is None:
            return None
        out = f(x, tau, p, t) + extra
        return ca.Function(name, [xt, rate, p, t], [out], args, ["out"])

    def end_point(f: ca.Function | None, name: str) -> ca.Function | None:
        if f is None:
            return None
        out = f(xt_a[:nx], t_a, xt_b[:nx], t_b, p)
        return ca.Function(name, [xt_a, t_a, xt_b, t_b, p], [out], ["x0", "t0", "xf", "tf", "p"], ["out"])

    w_rate = float(bound.objective.weights.get("torque_rate", 0.0))
    lagrange = running(ocp.f_lagrange, "space_cost_rate", w_rate * ca.sumsqr(rate))
    if lagrange is None and w_rate > 0.0:
        lagrange = ca.Function("space_cost_rate", [xt, rate, p, t], [w_rate * ca.sumsqr(rate)], args, ["out"])
    dynamics = ca.Function("space_dynamics_rate", [xt, rate, p, t],
                           [ca.vertcat(ocp.f_dynamics(x, tau, p, t), rate)], args, ["xdot"])
    free = np.full(nu, np.inf)
    extra: dict[str, Any] = {}
    if ocp.f_path is not None:
        extra.update(path=running(ocp.f_path, "space_path_rate"), path_lb=ocp.path_lb, path_ub=ocp.path_ub,
                     path_between_nodes=ocp.path_between_nodes)
    if ocp.f_boundary is not None:
        extra.update(boundary=end_point(ocp.f_boundary, "space_boundary_rate"), boundary_lb=ocp.boundary_lb,
                     boundary_ub=ocp.boundary_ub)
    augmented = OptimalControlProblem(
        dynamics=dynamics, states=[*ocp.state_names, *ocp.control_names],
        controls=[f"tau_rate:{j}" for j in bound.joint_names], parameters=ocp.parameter_names or 0,
        lagrange=lagrange, mayer=end_point(ocp.f_mayer, "space_terminal_rate"),
        x_lb=np.concatenate([ocp.x_lb, ocp.u_lb]), x_ub=np.concatenate([ocp.x_ub, ocp.u_ub]),
        u_lb=-rate_max, u_ub=rate_max, p_lb=ocp.p_lb, p_ub=ocp.p_ub,
        x0=Box(np.concatenate([ocp.x0_lb, -free]), np.concatenate([ocp.x0_ub, free])),
        xf=Box(np.concatenate([ocp.xf_lb, -free]), np.concatenate([ocp.xf_ub, free])),
        min_duration=ocp.min_duration, name=f"{ocp.name} (torque states)", **time_arguments(bound), **extra,
    )
    inner_guess = space_ocp.guess

    def guess(t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xs, us = inner_guess(t_s)
        return _guess_arrays(np.asarray(t_s, dtype=float).reshape(-1), xs, us)

    return SpaceOCP(bound=bound, ocp=augmented, formulation=space_ocp.formulation, guess=guess,
                    data={**space_ocp.data, "torque_state": nx})


def _rate_of(t_s: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Finite-difference rates of torque samples, N m / s (zero for a single sample)."""
    tau = np.atleast_2d(np.asarray(tau, dtype=float))
    if tau.shape[0] < 2:
        return np.zeros_like(tau)
    rate: np.ndarray = np.gradient(tau, np.asarray(t_s, dtype=float).reshape(-1), axis=0)
    return rate


def _guess_arrays(t_s: np.ndarray, xs: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``([x, tau], dtau/dt)`` of sampled states and torques (the torque-state problem's guess arrays)."""
    tau = np.asarray(tau, dtype=float).reshape(len(t_s), -1)
    return np.column_stack([np.asarray(xs, dtype=float).reshape(len(t_s), -1), tau]), _rate_of(t_s, tau)


def samples_as_guess(space_ocp: SpaceOCP, t_s: np.ndarray, xs: np.ndarray, tau: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """States and controls of ``space_ocp`` from sampled formulation states and torques.

    Parameters
    ----------
    space_ocp
        The problem (torques as controls, or as states).
    t_s
        Sample times, s, ``(N,)``.
    xs
        The formulation's own states, ``(N, nx)``.
    tau
        Joint torques, N m, ``(N, n_arm)``.

    Returns
    -------
    x, u : numpy.ndarray
        ``(xs, tau)``, or ``([xs, tau], dtau/dt)`` (finite differences) for torque states, the
        torques and rates clipped to their bounds.
    """
    if "torque_state" not in space_ocp.data:
        return np.asarray(xs, dtype=float), np.asarray(tau, dtype=float)
    x, rate = _guess_arrays(np.asarray(t_s, dtype=float).reshape(-1), xs, tau)
    # the torques and their finite-difference rates are derived here, so they are put inside their boxes
    # (a torque with jumps, or faster than a rate limit, is still a fair start); the states are not
    ocp = space_ocp.ocp
    n_core = space_ocp.data["torque_state"]
    x[:, n_core:] = np.clip(x[:, n_core:], ocp.x_lb[n_core:], ocp.x_ub[n_core:])
    return x, np.clip(rate, ocp.u_lb, ocp.u_ub)


def split_torque_samples(space_ocp: SpaceOCP, xs: np.ndarray, us: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The formulation's states, the torques and the torque rates of sampled OCP states and controls.

    Parameters
    ----------
    space_ocp
        The problem.
    xs, us
        Samples of its states and controls, ``(N, nx)`` / ``(N, nu)``.

    Returns
    -------
    x : numpy.ndarray
        The formulation's own states.
    tau : numpy.ndarray
        Joint torques, N m.
    tau_rate : numpy.ndarray or None
        The rate controls, N m / s, for torque states; ``None`` when the torques are the controls.
    """
    n_core = space_ocp.data.get("torque_state")
    if n_core is None:
        return xs, us, None
    return xs[:, :n_core], xs[:, n_core:], us


def torque_function(space_ocp: SpaceOCP, solution: Solution) -> Callable[[Any], np.ndarray]:
    """``t -> tau(t)`` of a solution: its control interpolant, or the torque states' polynomial.

    Parameters
    ----------
    space_ocp
        The problem the solution solves.
    solution
        Its solution.

    Returns
    -------
    callable
        Times (s) to torques (N m), ``(nu,)`` or ``(len(t), nu)`` like :meth:`ffspace.ocp.Solution.u`.
    """
    n_core = space_ocp.data.get("torque_state")
    if n_core is None:
        return solution.u

    def tau(t: Any) -> np.ndarray:
        x = np.asarray(solution.x(t), dtype=float)
        return x[..., n_core:]
    return tau


def adapt_guess(space_ocp: SpaceOCP, solution: Solution, n_samples: int = 201) -> Solution | dict[str, Any]:
    """A previous solution as a guess of ``space_ocp``, across the two torque representations.

    Parameters
    ----------
    space_ocp
        The problem to solve.
    solution
        A solution of the same servicer and boundary conditions.
    n_samples
        Uniform samples of the converted guess.

    Returns
    -------
    Solution or dict
        ``solution`` itself when its states match; else a sampled guess dict (states, torques as
        controls or as states with finite-difference rates).
    """
    if solution.problem.nx == space_ocp.ocp.nx and solution.problem.nu == space_ocp.ocp.nu:
        return solution
    t_s = np.linspace(solution.t0, solution.tf, n_samples)
    xs = np.atleast_2d(np.asarray(solution.x(t_s), dtype=float))
    us = np.asarray(solution.u(t_s), dtype=float).reshape(n_samples, -1)
    n_arm = space_ocp.bound.n_arm
    if xs.shape[1] == space_ocp.ocp.nx - n_arm:  # torques were controls
        x_core, tau = xs, us
    else:  # torques were states
        x_core, tau = xs[:, :-n_arm], xs[:, -n_arm:]
    x, u = samples_as_guess(space_ocp, t_s, x_core, tau)
    return {"t": t_s, "x": x, "u": u, "t0": float(solution.t0), "tf": float(solution.tf)}
