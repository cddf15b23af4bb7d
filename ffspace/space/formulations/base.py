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
    from ..problem import BoundProblem

__all__ = ["Formulation", "SpaceOCP", "objective_functions"]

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
        :func:`~ffspace.space.objectives.terminal_cost`).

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
    f_phi = ca.Function("space_terminal", [x_initial, x_final], [ca.SX(terminal_cost(spec, end_quantities))])

    def mayer(x0: Any, t0: Any, xf: Any, tf: Any, p: Any) -> Any:
        return f_phi(x0, xf)
    return lagrange, mayer
