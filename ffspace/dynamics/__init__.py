r"""CasADi functions of a Pinocchio model: dynamics of free-floating manipulators.

:class:`SymbolicDynamics` builds ``casadi.Function``\ s (mass matrix, nonlinear effects,
Christoffel Coriolis matrix, inverse and forward dynamics and their derivatives, momentum,
centre of mass, reaction wrench on the base, frames, Lie-group maps) from any
``pin.Model``, with one of two backends (:data:`BACKENDS`): ffspace's own transcription
of the algorithms (``"own"``), or Pinocchio's C++ algorithms instantiated on
``casadi::SX`` by an exporter compiled against the installed wheels (``"pinocchio"``).
It knows nothing about optimisation.
"""

from ._joints import SUPPORTED_JOINTS
from ._pinocchio_build import CACHE_ENV, ExporterBuildError, build_exporter, start_build
from .symbolic import BACKENDS, SymbolicDynamics

__all__ = [
    "SymbolicDynamics",
    "BACKENDS",
    "SUPPORTED_JOINTS",
    "CACHE_ENV",
    "ExporterBuildError",
    "build_exporter",
    "start_build",
]
