"""ffspace.model: URDF validation, the free-floating servicer, arm mounting."""

from .servicer import BASE_KINDS, ServicerModel, load_servicer
from .urdf import validate_urdf

__all__ = ["BASE_KINDS", "ServicerModel", "load_servicer", "validate_urdf"]
