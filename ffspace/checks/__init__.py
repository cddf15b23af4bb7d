r"""Is the model right?  Numeric cross-checks of the symbolic dynamics.

``compare_with_pinocchio``  every :class:`~ffspace.dynamics.SymbolicDynamics` function
                            against numeric Pinocchio at random states
``check_invariants``        physical invariants: M symmetric positive definite,
                            dM/dt - 2C skew, momentum conservation in free motion,
                            reaction wrench = rate of the base's momentum
``three_way_check``         own transcription vs Pinocchio on casadi::SX vs numeric
                            Pinocchio (``compare_backends``: the two symbolic backends)
``paper_appendix``          the paper's Appendix A (and its errata), either backend

Every check returns :class:`CheckResult`\ s.
"""

from ._result import CheckResult
from .backends import compare_backends, three_way_check
from .invariants import check_invariants
from .pinocchio_reference import compare_with_pinocchio

__all__ = [
    "CheckResult", "check_invariants", "compare_backends", "compare_with_pinocchio",
    "three_way_check",
]
