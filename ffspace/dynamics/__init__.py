"""CasADi functions of a Pinocchio model: dynamics of free-floating manipulators.

:class:`SymbolicDynamics` builds ``casadi.Function``\\ s (mass matrix, nonlinear effects,
Christoffel Coriolis matrix, inverse and forward dynamics, momentum, centre of mass,
reaction wrench on the base, frames, Lie-group maps) from any ``pin.Model``, with
``pinocchio.casadi`` when it is importable and ffspace's own transcription of the
same algorithms otherwise.  It knows nothing about optimisation.
"""

from ._joints import SUPPORTED_JOINTS
from .symbolic import BACKENDS, SymbolicDynamics, pinocchio_casadi_available

__all__ = ["SymbolicDynamics", "BACKENDS", "SUPPORTED_JOINTS", "pinocchio_casadi_available"]
