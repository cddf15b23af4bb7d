"""Quaternion helpers of the spatial base (Pinocchio order: x, y, z, w).

CasADi expressions for the quaternion kinematics and the rotation of a
not-quite-unit quaternion, and the numeric attitude angle the results report.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["attitude_angle", "quat_rate", "relative_vector", "rotation_normalised"]


def quat_rate(quat: Any, omega: Any) -> Any:
    """``1/2 quat (x) (omega, 0)``: rate of a quaternion under body angular velocity."""
    e, w = quat[0:3], quat[3]
    e_dot = 0.5 * (w * omega + ca.cross(e, omega))
    w_dot = -0.5 * ca.dot(e, omega)
    return ca.vertcat(e_dot, w_dot)


def rotation_normalised(quat: Any) -> Any:
    """Rotation matrix of ``quat / |quat|`` (exact for any non-zero ``quat``)."""
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    n2 = x * x + y * y + z * z + w * w
    R = ca.vertcat(
        ca.horzcat(w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z),
    )
    return R / n2


def relative_vector(quat0: np.ndarray, quat: Any) -> Any:
    """Vector part of ``quat0^-1 (x) quat`` (``quat0`` unit, numeric)."""
    e0, w0 = ca.DM(quat0[0:3]), float(quat0[3])
    e, w = quat[0:3], quat[3]
    return w0 * e - w * e0 - ca.cross(e0, e)


def attitude_angle(quat0: Sequence[float], quat: np.ndarray) -> np.ndarray:
    """Rotation angle of the base relative to its initial attitude.

    Parameters
    ----------
    quat0
        Initial base quaternion ``(qx, qy, qz, qw)``.
    quat
        Base quaternions, shape ``(4,)`` or ``(N, 4)``; normalised here.

    Returns
    -------
    numpy.ndarray
        ``2 acos(|w_rel|)`` in ``[0, pi]``, rad; a scalar array for one quaternion.
    """
    q0 = np.asarray(quat0, dtype=float)
    q0 = q0 / np.linalg.norm(q0)
    q = np.atleast_2d(np.asarray(quat, dtype=float))
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    # scalar part of q0^-1 (x) q is the 4-vector dot product
    w_rel = np.abs(q @ q0)
    angle = 2.0 * np.arccos(np.clip(w_rel, 0.0, 1.0))
    return angle[0] if np.ndim(quat) == 1 else angle
