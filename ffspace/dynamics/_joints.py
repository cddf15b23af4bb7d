"""Joint models on CasADi SX, driven by the joints of a ``pin.Model``.

Each joint gives, for its slice of the configuration ``q_j`` and velocity ``v_j``:

* ``placement(q_j)``: the joint transform ``M_J`` (child joint frame in the frame
  fixed after ``model.jointPlacements[j]``);
* ``S``: the motion subspace (6 x nv_j, constant in the child frame for every kind
  supported here, so the joint bias acceleration ``c_J`` is zero);
* ``tangent(q_j)``: ``d/de integrate(q_j, e)`` at ``e = 0`` (nq_j x nv_j): the
  velocity directions as vectors in configuration space; the Christoffel symbols
  are derivatives along these, not along raw ``q``, because ``nq != nv`` for
  planar, free-flyer, spherical and continuous joints;
* ``ad(v_j)``: the Lie bracket ``[v_j, .]`` of the joint's group (zero for abelian
  joints).  Local-frame velocities of a planar or free-flyer base do not commute,
  and the Coriolis matrix needs this structure term;
* ``integrate`` / ``difference``: the Lie-group maps, matching Pinocchio's
  (``q * exp(v)`` and ``log(q0^-1 q1)`` on SE(2), SE(3), SO(3), SO(2)).

Everything here is private to :mod:`ffspace.dynamics`.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from ..errors import ModelError
from ._spatial import skew

__all__: list[str] = []

# Below these angles the closed forms of exp/log are replaced by Taylor series so that
# values and derivatives stay finite at zero rotation.
_SMALL_ANGLE = 1e-3
_SMALL_SIN = 1e-5

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _safe(x2: ca.SX, small: float) -> ca.SX:
    """``sqrt(x2)`` where it is not small, else 1: keeps the unused branch finite."""
    return ca.sqrt(ca.if_else(x2 < small * small, 1.0, x2))


def _rodrigues(axis: Any, c: ca.SX, s: ca.SX) -> ca.SX:
    u_hat = ca.sparsify(ca.DM(skew(ca.SX(axis))))
    return ca.SX.eye(3) + s * u_hat + (1 - c) * ca.mtimes(u_hat, u_hat)


def quat_to_matrix(quat: ca.SX) -> ca.SX:
    """The rotation of a unit quaternion stored ``(x, y, z, w)``."""
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def quat_mul(a: ca.SX, b: ca.SX) -> ca.SX:
    """Hamilton product of quaternions stored ``(x, y, z, w)``."""
    av, aw = a[0:3], a[3]
    bv, bw = b[0:3], b[3]
    return ca.vertcat(aw * bv + bw * av + ca.cross(av, bv), aw * bw - ca.dot(av, bv))


def quat_conj(a: ca.SX) -> ca.SX:
    return ca.vertcat(-a[0:3], a[3])


def exp3_quat(omega: ca.SX) -> ca.SX:
    """Quaternion ``(x, y, z, w)`` of the rotation ``exp(omega^)``."""
    theta2 = ca.dot(omega, omega)
    theta = _safe(theta2, _SMALL_ANGLE)
    small = theta2 < _SMALL_ANGLE**2
    k = ca.if_else(small, 0.5 - theta2 / 48 + theta2 * theta2 / 3840, ca.sin(theta / 2) / theta)
    w = ca.if_else(small, 1 - theta2 / 8 + theta2 * theta2 / 384, ca.cos(theta / 2))
    return ca.vertcat(k * omega, w)


def log3_quat(quat: ca.SX) -> ca.SX:
    """The rotation vector of a unit quaternion ``(x, y, z, w)``, angle in [0, pi]."""
    flip = ca.if_else(quat[3] < 0, -1.0, 1.0)
    vec = flip * quat[0:3]
    w = flip * quat[3]
    n2 = ca.dot(vec, vec)
    n = _safe(n2, _SMALL_SIN)
    small = n2 < _SMALL_SIN**2
    factor = ca.if_else(small, 2 / w - 2 * n2 / (3 * w * w * w), 2 * ca.atan2(n, w) / n)
    return factor * vec


def _se3_V(omega: ca.SX) -> ca.SX:
    """Left Jacobian of SO(3): the translation part of exp6 is ``V(omega) v``."""
    theta2 = ca.dot(omega, omega)
    theta = _safe(theta2, _SMALL_ANGLE)
    small = theta2 < _SMALL_ANGLE**2
    alpha = ca.if_else(
        small, 0.5 - theta2 / 24 + theta2 * theta2 / 720, 2 * ca.sin(theta / 2) ** 2 / theta2
    )
    gamma = ca.if_else(
        small, 1.0 / 6 - theta2 / 120 + theta2 * theta2 / 5040, (theta - ca.sin(theta)) / (theta2 * theta)
    )
    w_hat = skew(omega)
    return ca.SX.eye(3) + alpha * w_hat + gamma * ca.mtimes(w_hat, w_hat)


def _se3_V_inv(omega: ca.SX) -> ca.SX:
    theta2 = ca.dot(omega, omega)
    theta = _safe(theta2, _SMALL_ANGLE)
    small = theta2 < _SMALL_ANGLE**2
    beta = ca.if_else(
        small,
        1.0 / 12 + theta2 / 720 + theta2 * theta2 / 30240,
        (1 - theta * ca.sin(theta) / (4 * ca.sin(theta / 2) ** 2)) / theta2,
    )
    w_hat = skew(omega)
    return ca.SX.eye(3) - 0.5 * w_hat + beta * ca.mtimes(w_hat, w_hat)


def _se2_V(phi: ca.SX) -> ca.SX:
    """The 2x2 matrix with translation of exp on SE(2) = ``V(phi) [vx, vy]``."""
    phi_safe = ca.if_else(ca.fabs(phi) < _SMALL_ANGLE, 1.0, phi)
    small = ca.fabs(phi) < _SMALL_ANGLE
    p2 = phi * phi
    a = ca.if_else(small, 1 - p2 / 6 + p2 * p2 / 120, ca.sin(phi_safe) / phi_safe)
    b = ca.if_else(small, phi / 2 - phi * p2 / 24 + phi * p2 * p2 / 720, (1 - ca.cos(phi_safe)) / phi_safe)
    return ca.vertcat(ca.horzcat(a, -b), ca.horzcat(b, a))


def _se2_V_inv(phi: ca.SX) -> ca.SX:
    phi_safe = ca.if_else(ca.fabs(phi) < _SMALL_ANGLE, 1.0, phi)
    small = ca.fabs(phi) < _SMALL_ANGLE
    p2 = phi * phi
    a = ca.if_else(
        small, 1 - p2 / 12 - p2 * p2 / 720, phi_safe * ca.sin(phi_safe) / (4 * ca.sin(phi_safe / 2) ** 2)
    )
    return ca.vertcat(ca.horzcat(a, phi / 2), ca.horzcat(-phi / 2, a))


class _Joint:
    """Base class; subclasses fill in the kind-specific maps."""

    kind = ""
    nq = 0
    nv = 0

    def __init__(self, index: int, idx_q: int, idx_v: int) -> None:
        self.index = index
        self.idx_q = idx_q
        self.idx_v = idx_v

    # motion subspace (6 x nv), constant in the child frame
    S: ca.DM

    def placement(self, q_j: ca.SX) -> tuple[ca.SX, ca.SX]:
        raise NotImplementedError

    def tangent(self, q_j: ca.SX) -> ca.SX:
        return ca.SX.eye(self.nv)

    def ad(self, v_j: ca.SX) -> ca.SX:
        return ca.SX(self.nv, self.nv)

    def integrate(self, q_j: ca.SX, dv_j: ca.SX) -> ca.SX:
        return q_j + dv_j

    def difference(self, q0_j: ca.SX, q1_j: ca.SX) -> ca.SX:
        return q1_j - q0_j


class _Revolute(_Joint):
    nq = nv = 1

    def __init__(self, index: int, idx_q: int, idx_v: int, axis: Any, kind: str) -> None:
        super().__init__(index, idx_q, idx_v)
        self.axis = ca.sparsify(ca.DM(np.asarray(axis, dtype=float).reshape(3, 1)))
        self.kind = kind
        self.S = ca.vertcat(ca.DM(3, 1), self.axis)

    def placement(self, q_j: ca.SX) -> tuple[ca.SX, ca.SX]:
        return _rodrigues(self.axis, ca.cos(q_j[0]), ca.sin(q_j[0])), ca.SX.zeros(3, 1)


class _RevoluteUnbounded(_Revolute):
    """Continuous joint: ``q_j = (cos, sin)``, one velocity."""

    nq = 2
    nv = 1

    def placement(self, q_j: ca.SX) -> tuple[ca.SX, ca.SX]:
        return _rodrigues(self.axis, q_j[0], q_j[1]), ca.SX.zeros(3, 1)

    def tangent(self, q_j: ca.SX) -> ca.SX:
        return ca.vertcat(-q_j[1], q_j[0])

    def integrate(self, q_j: ca.SX, dv_j: ca.SX) -> ca.SX:
        c, s = ca.cos(dv_j[0]), ca.sin(dv_j[0])
        return ca.vertcat(q_j[0] * c - q_j[1] * s, q_j[1] * c + q_j[0] * s)

    def difference(self, q0_j: ca.SX, q1_j: ca.SX) -> ca.SX:
        c0, s0, c1, s1 = q0_j[0], q0_j[1], q1_j[0], q1_j[1]
        return ca.atan2(c0 * s1 - s0 * c1, c0 * c1 + s0 * s1)


class _Prismatic(_Joint):
    nq = nv = 1

    def __init__(self, index: int, idx_q: int, idx_v: int, axis: Any, kind: str) -> None:
        super().__init__(index, idx_q, idx_v)
        self.axis = ca.sparsify(ca.DM(np.asarray(axis, dtype=float).reshape(3, 1)))
        self.kind = kind
        self.S = ca.vertcat(self.axis, ca.DM(3, 1))

    def placement(self, q_j: ca.SX) -> tuple[ca.SX, ca.SX]:
        return ca.SX.eye(3), self.axis * q_j[0]


class _Translation(_Joint):
    kind = "JointModelTranslation"
    nq = nv = 3
    S = ca.sparsify(ca.DM(np.vstack([np.eye(3), np.zeros((3, 3))])))

    def placement(self, q_j: ca.SX) -> tuple[ca.SX, ca.SX]:
        return ca.SX.eye(3), q_j[0:3]


class _Planar(_Joint):
    """``q_j = (x, y, cos, sin)``, ``v_j = (vx, vy, wz)`` in the child frame; group SE(2)."""

    kind = "JointModelPlanar"
    nq = 4
    nv = 3
    S = ca.sparsify(ca.DM(np.eye(6)[:, [0, 1, 5]]))

    def placement(self, q_j: ca.SX) -> tuple[ca.SX, ca.SX]:
        c, s = q_j[2], q_j[3]
        R = ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
        return R, ca.vertcat(q_j[0], q_j[1], 0)

    def tangent(self, q_j: ca.SX) -> ca.SX:
        c, s = q_j[2], q_j[3]
        return ca.vertcat(
            ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, -s), ca.horzcat(0, 0, c)
        )

    def ad(self, v_j: ca.SX) -> ca.SX:
        vx, vy, w = v_j[0], v_j[1], v_j[2]
        return ca.vertcat(ca.horzcat(0, -w, vy), ca.horzcat(w, 0, -vx), ca.horzcat(0, 0, 0))

    def integrate(self, q_j: ca.SX, dv_j: ca.SX) -> ca.SX:
        c, s = q_j[2], q_j[3]
        R2 = ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))
        dp = ca.mtimes(R2, ca.mtimes(_se2_V(dv_j[2]), dv_j[0:2]))
        cw, sw = ca.cos(dv_j[2]), ca.sin(dv_j[2])
        return ca.vertcat(q_j[0:2] + dp, c * cw - s * sw, s * cw + c * sw)

    def difference(self, q0_j: ca.SX, q1_j: ca.SX) -> ca.SX:
        c0, s0, c1, s1 = q0_j[2], q0_j[3], q1_j[2], q1_j[3]
        phi = ca.atan2(c0 * s1 - s0 * c1, c0 * c1 + s0 * s1)
        R0 = ca.vertcat(ca.horzcat(c0, -s0), ca.horzcat(s0, c0))
        t_rel = ca.mtimes(R0.T, q1_j[0:2] - q0_j[0:2])
        return ca.vertcat(ca.mtimes(_se2_V_inv(phi), t_rel), phi)


class _FreeFlyer(_Joint):
    """``q_j = (x, y, z, qx, qy, qz, qw)``, ``v_j = [v; w]`` in the child frame; group SE(3)."""

    kind = "JointModelFreeFlyer"
    nq = 7
    nv = 6
    S = ca.sparsify(ca.DM.eye(6))

    def placement(self, q_j: ca.SX) -> tuple[ca.SX, ca.SX]:
        return quat_to_matrix(q_j[3:7]), q_j[0:3]

    def tangent(self, q_j: ca.SX) -> ca.SX:
        quat = q_j[3:7]
        R = quat_to_matrix(quat)
        # d quat / d omega = 1/2 quat * (omega, 0)
        dquat = ca.horzcat(*[0.5 * quat_mul(quat, ca.vertcat(e, 0)) for e in np.eye(3)])
        return ca.vertcat(ca.horzcat(R, ca.SX(3, 3)), ca.horzcat(ca.SX(4, 3), dquat))

    def ad(self, v_j: ca.SX) -> ca.SX:
        v_hat, w_hat = skew(v_j[0:3]), skew(v_j[3:6])
        return ca.vertcat(ca.horzcat(w_hat, v_hat), ca.horzcat(ca.SX(3, 3), w_hat))

    def integrate(self, q_j: ca.SX, dv_j: ca.SX) -> ca.SX:
        quat = q_j[3:7]
        omega = dv_j[3:6]
        dp = ca.mtimes(quat_to_matrix(quat), ca.mtimes(_se3_V(omega), dv_j[0:3]))
        quat_next = quat_mul(quat, exp3_quat(omega))
        # Pinocchio's SE(3) integrate keeps the result in the input's hemisphere
        quat_next = ca.if_else(ca.dot(quat_next, quat) < 0, -quat_next, quat_next)
        return ca.vertcat(q_j[0:3] + dp, quat_next)

    def difference(self, q0_j: ca.SX, q1_j: ca.SX) -> ca.SX:
        quat0, quat1 = q0_j[3:7], q1_j[3:7]
        omega = log3_quat(quat_mul(quat_conj(quat0), quat1))
        p_rel = ca.mtimes(quat_to_matrix(quat0).T, q1_j[0:3] - q0_j[0:3])
        return ca.vertcat(ca.mtimes(_se3_V_inv(omega), p_rel), omega)


class _Spherical(_Joint):
    """``q_j = (qx, qy, qz, qw)``, ``v_j = w`` in the child frame; group SO(3)."""

    kind = "JointModelSpherical"
    nq = 4
    nv = 3
    S = ca.sparsify(ca.DM(np.vstack([np.zeros((3, 3)), np.eye(3)])))

    def placement(self, q_j: ca.SX) -> tuple[ca.SX, ca.SX]:
        return quat_to_matrix(q_j), ca.SX.zeros(3, 1)

    def tangent(self, q_j: ca.SX) -> ca.SX:
        return ca.horzcat(*[0.5 * quat_mul(q_j, ca.vertcat(e, 0)) for e in np.eye(3)])

    def ad(self, v_j: ca.SX) -> ca.SX:
        return skew(v_j)

    def integrate(self, q_j: ca.SX, dv_j: ca.SX) -> ca.SX:
        return quat_mul(q_j, exp3_quat(dv_j))

    def difference(self, q0_j: ca.SX, q1_j: ca.SX) -> ca.SX:
        return log3_quat(quat_mul(quat_conj(q0_j), q1_j))


SUPPORTED_JOINTS = (
    "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
    "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned",
    "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
    "JointModelTranslation", "JointModelPlanar", "JointModelFreeFlyer", "JointModelSpherical",
)


def _axis(jm: Any, angular: bool) -> np.ndarray:
    """The axis of a one-DoF joint, read from its motion subspace.

    Not from ``.axis``: the Python bindings do not expose it for every kind (e.g.
    ``JointModelRevoluteUnboundedUnaligned``), but ``calc`` fills ``S`` for all.
    """
    jdata = jm.createData()
    q_neutral = np.zeros(jm.nq)
    q_neutral[0] = 1.0 if jm.nq == 2 else 0.0  # (cos, sin) = (1, 0) for unbounded joints
    jm.calc(jdata, q_neutral)
    S = np.asarray(jdata.S, dtype=float).reshape(6)
    return S[3:6] if angular else S[0:3]


def make_joint(model: pin.Model, index: int) -> _Joint:
    """The SX joint model of ``model.joints[index]``.

    Raises
    ------
    ModelError
        If the joint kind is not one of :data:`SUPPORTED_JOINTS`.
    """
    jm = model.joints[index]
    kind = jm.shortname()
    args = (index, jm.idx_q, jm.idx_v)
    if kind in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return _Revolute(*args, _AXES[kind[-1]], kind)
    if kind in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        return _RevoluteUnbounded(*args, _AXES[kind[-1]], kind)
    if kind in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return _Prismatic(*args, _AXES[kind[-1]], kind)
    if kind == "JointModelRevoluteUnaligned":
        return _Revolute(*args, _axis(jm, angular=True), kind)
    if kind == "JointModelRevoluteUnboundedUnaligned":
        return _RevoluteUnbounded(*args, _axis(jm, angular=True), kind)
    if kind == "JointModelPrismaticUnaligned":
        return _Prismatic(*args, _axis(jm, angular=False), kind)
    if kind == "JointModelTranslation":
        return _Translation(*args)
    if kind == "JointModelPlanar":
        return _Planar(*args)
    if kind == "JointModelFreeFlyer":
        return _FreeFlyer(*args)
    if kind == "JointModelSpherical":
        return _Spherical(*args)
    name = model.names[index]
    raise ModelError(
        f"joint {name!r} (index {index}) is a {kind}, which ffspace's CasADi transcription "
        f"does not support; supported kinds: {', '.join(SUPPORTED_JOINTS)}"
    )
