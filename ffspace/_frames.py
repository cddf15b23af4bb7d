"""Frame look-up by name that survives URDFs reusing a name for a link and a joint.

Pinocchio's ``getFrameId(name)`` refuses a name that several frames carry (a
link called like a joint, e.g. Unitree Z1's ``gripperStator``).  A link's
body frame is what a user means by a frame name, so it wins; then any frame.
:func:`function_name` makes a frame name usable in the name of a casadi function.
"""

from __future__ import annotations

import re

import pinocchio as pin

__all__ = ["find_frame_id", "function_name"]


def find_frame_id(model: pin.Model, name: str) -> int | None:
    """Id of the frame called ``name``, preferring a link's body frame.

    Parameters
    ----------
    model
        A Pinocchio model.
    name
        Frame name.

    Returns
    -------
    int or None
        The frame id, or None if no frame has that name.
    """
    if not isinstance(name, str):
        return None
    if model.existFrame(name, pin.FrameType.BODY):
        return int(model.getFrameId(name, pin.FrameType.BODY))
    matches = [i for i, frame in enumerate(model.frames) if frame.name == name]
    return matches[0] if matches else None


def function_name(prefix: str, frame: str) -> str:
    """A casadi function name for ``prefix`` and a frame name: characters casadi refuses become ``_``.

    casadi accepts letters, digits and single underscores only; frame names of real
    URDFs carry ``/`` (Trossen's ``px100/left_finger_link``), ``-`` or ``.``.

    Parameters
    ----------
    prefix
        What the function computes, e.g. ``"placement"``.
    frame
        The frame name.

    Returns
    -------
    str
    """
    return re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", f"{prefix}_{frame}")).rstrip("_")
