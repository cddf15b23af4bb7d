"""A damped least-squares inverse kinematics for first guesses (never a constraint).

The base is held at its initial pose; only arm joints with one configuration
entry per velocity (revolute, prismatic) move.  Good enough to point a
straight-line joint-space guess at an end-effector target.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:  # pragma: no cover
    from ..model import ServicerModel

__all__ = ["ik_joint_guess"]


def ik_joint_guess(servicer: ServicerModel, q_start: np.ndarray, position: np.ndarray, lo: np.ndarray,
                   hi: np.ndarray, rotation: np.ndarray | None = None, iterations: int = 300) -> np.ndarray:
    """Arm joint positions that put the end effector at ``position`` (and ``rotation``) with the base still.

    Parameters
    ----------
    servicer
        The servicer model.
    q_start
        Pinocchio configuration to start from (the initial one).
    position
        Target position in the world frame, m: 3 entries, or 2 (x, y) for a planar base.
    lo, hi
        Joint position bounds, one per arm joint; the iterates stay inside.
    rotation
        Target orientation (world from frame), or ``None`` for position only.
    iterations
        Largest number of damped Newton steps.

    Returns
    -------
    numpy.ndarray
        One position per arm joint (the start values where the joint cannot move).
    """
    model = servicer.model
    data = model.createData()
    fid = servicer.ee_frame_id
    dims = len(position)
    joints = [model.joints[j] for j in servicer.arm_joint_ids]
    movable = [i for i, jm in enumerate(joints) if jm.nq == jm.nv == 1]
    idx_q = np.array([joints[i].idx_q for i in movable], dtype=int)
    idx_v = np.array([joints[i].idx_v for i in movable], dtype=int)
    q = np.array(q_start, dtype=float)
    for _ in range(iterations):
        pin.forwardKinematics(model, data, q)
        placement = pin.updateFramePlacement(model, data, fid)
        errors = [np.asarray(position, dtype=float) - placement.translation[:dims]]
        if rotation is not None:
            errors.append(placement.rotation @ pin.log3(placement.rotation.T @ rotation))
        err = np.concatenate(errors)
        if np.linalg.norm(err) < 1e-9:
            break
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:, idx_v]
        jac = np.vstack([jac[:dims]] + ([jac[3:]] if rotation is not None else []))
        dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(jac.shape[0]), err)
        step = min(1.0, 0.5 / max(np.abs(dq).max(), 1e-12))
        q[idx_q] = np.clip(q[idx_q] + step * dq, np.asarray(lo)[movable], np.asarray(hi)[movable])
    out = np.array([q[jm.idx_q] if jm.nq == 1 else np.arctan2(q[jm.idx_q + 1], q[jm.idx_q]) for jm in joints])
    return out
