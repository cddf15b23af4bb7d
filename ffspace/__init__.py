"""ffspace: optimal motion planning for free-floating space manipulators.

The package is laid out as the pipeline it implements:

``model``     URDF validation, floating base, the paper's minimal coordinates
``dynamics``  CasADi functions of a Pinocchio model (CRBA, RNEA, Coriolis, reaction wrench)
``checks``    cross-checks against numeric Pinocchio and the paper's Appendix A
``ocp``       a problem-agnostic Gauss pseudospectral optimiser
``space``     free-floating manipulation problems, objectives, the transpose-Jacobian baseline
``viz``       matplotlib figures and meshcat playback
"""

from .errors import FFSpaceError

__version__ = "0.1.0"

__all__ = ["FFSpaceError", "__version__"]
