"""Frame look-up by name that survives URDFs reusing a name for a link and a joint.

Pinocchio's ``getFrameId(name)`` refuses a name that several frames carry (a
link called like a joint, e.g. Unitree Z1's ``gripperStator``).  A link's
body frame is what a user means by a frame name, so it wins; then any frame.
"""

from __future__ import annotations

import pinocchio as pin

__all__ = ["find_frame_id"]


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
