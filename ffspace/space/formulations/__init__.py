"""Formulations: one module per kind of floating base, one interface (:class:`Formulation`).

``planar``
    :class:`PlanarFormulation`, the paper's minimal coordinates, ``"reduced"``
    (base translation eliminated by momentum conservation, the default) or
    ``"full"``.
``spatial``
    :class:`SpatialFormulation`, Pinocchio's configuration and velocity of a
    free-flying base.

:func:`formulation_for` picks the formulation from the servicer's base kind.
Adding a base kind is one module here and one entry in :data:`FORMULATIONS`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ...errors import ChoiceError
from .base import Formulation, SpaceOCP, objective_functions
from .planar import PlanarFormulation
from .spatial import SpatialFormulation

if TYPE_CHECKING:  # pragma: no cover
    from ...dynamics import SymbolicDynamics
    from ...model import ServicerModel

__all__ = ["FORMULATIONS", "Formulation", "PlanarFormulation", "SpaceOCP", "SpatialFormulation",
           "formulation_for", "objective_functions"]

#: Base kind -> formulation class.
FORMULATIONS: dict[str, type[Formulation]] = {
    PlanarFormulation.base_kind: PlanarFormulation,
    SpatialFormulation.base_kind: SpatialFormulation,
}


def formulation_for(servicer: ServicerModel, dynamics: SymbolicDynamics) -> Formulation:
    """The formulation of a servicer's base kind.

    Parameters
    ----------
    servicer
        The servicer model.
    dynamics
        Its symbolic dynamics.

    Returns
    -------
    Formulation

    Raises
    ------
    ChoiceError
        If no formulation handles the servicer's base kind.
    ModelError
        If the formulation refuses the servicer (e.g. a continuous arm joint on a spatial base).
    """
    try:
        cls = FORMULATIONS[servicer.base_kind]
    except KeyError:
        raise ChoiceError("base kind", servicer.base_kind, sorted(FORMULATIONS)) from None
    return cls(servicer, dynamics)
