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

from ..objectives import ObjectiveSpec, running_cost, terminal_cost

if TYPE_CHECKING:  # pragma: no cover
    from ...dynamics import SymbolicDynamics
    from ...model import ServicerModel
    from ...ocp import OptimalControlProblem, Solution
    from ..motion import Motion
    from ..problem import BoundProblem, ConstraintOptions

__all__ = ["Formulation", "SpaceOCP", "clipped_guess", "constraint_rows", "objective_functions", "ocp_constraints",
           "time_arguments"]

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
        ``(x, u) -> L``.
    mayer : callable or None
        ``(x0, t0, xf, tf, p) -> phi`` as :class:`ffspace.ocp.OptimalControlProblem` takes it.
    """
    lagrange = None
    if spec.has_running_cost:
        lagrange = ca.Function("space_cost", [x, u], [ca.SX(running_cost(spec, quantities))], ["x", "u"], ["L"])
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
        ``(expression, lower, upper)`` rows.
    """
    path: list[Row] = []
    end: list[Row] = []
    if constraints.attitude_final_max is not None:
        end.append((attitude_change_sq_final, -np.inf, attitude_measure(constraints.attitude_final_max)))
    if constraints.attitude_max is not None:
        path.append((attitude_change_sq, -np.inf, attitude_measure(constraints.attitude_max)))
    for sphere in constraints.keep_out:
        gap = ee_position_base - ca.DM(sphere.center)
        path.append((ca.sumsqr(gap), sphere.radius**2, np.inf))
    return path, end


def ocp_constraints(x: ca.SX, u: ca.SX, path_rows: list[Row], x_initial: ca.SX, x_final: ca.SX, t_final: ca.SX,
                    end_rows: list[Row]) -> dict[str, Any]:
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

    Returns
    -------
    dict
        ``path``, ``path_lb``, ``path_ub``, ``boundary``, ``boundary_lb``, ``boundary_ub`` (those present).
    """
    out: dict[str, Any] = {}
    if path_rows:
        out["path"] = ca.Function("space_path", [x, u], [ca.vertcat(*[r[0] for r in path_rows])])
        out["path_lb"] = [r[1] for r in path_rows]
        out["path_ub"] = [r[2] for r in path_rows]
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
