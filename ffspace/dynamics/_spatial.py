"""Spatial algebra on CasADi SX, in Pinocchio's conventions.

A placement ``aMb`` is a pair ``(R, p)``: the rotation of frame b in frame a and the
position of b's origin in a.  Motions (twists) and forces (wrenches) are 6-vectors
``[linear; angular]``, both expressed in one frame and taken about that frame's
origin.  A rigid-body inertia is kept in the compact form ``(m, h, I_o)``: mass,
first moment of mass ``h = m c`` and rotational inertia about the frame origin;
this form transforms with a few 3x3 products instead of 6x6 ones, which keeps the
SX graphs of CRBA small.

Everything here is private to :mod:`ffspace.dynamics`.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

__all__: list[str] = []

Placement = tuple[Any, Any]  # (R: SX 3x3, p: SX 3x1); SX is Any to mypy


def _sx(value: ca.SX) -> ca.SX:
    """A constant as SX, numeric zeros kept out of the sparsity so products skip them."""
    return ca.SX(ca.sparsify(ca.DM(np.asarray(value, dtype=float))))


def skew(w: ca.SX) -> ca.SX:
    """The cross-product matrix of a 3-vector."""
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


# URDF angles such as rpy = pi/2 give rotation entries of 1e-17 instead of 0 (and
# 0.9999999999999999 instead of 1); snapping them lets SX drop whole products, about a
# third of the operations of CRBA for a typical arm, at a model change far below any
# tolerance of interest.
_SNAP = 1e-14


def _snapped(value: ca.SX) -> np.ndarray:
    a = np.array(value, dtype=float)
    a[np.abs(a) < _SNAP] = 0.0
    a[np.abs(np.abs(a) - 1.0) < _SNAP] = np.sign(a[np.abs(np.abs(a) - 1.0) < _SNAP])
    return a


def placement_from_se3(M: ca.SX) -> Placement:
    """A numeric ``pin.SE3`` as an SX placement (rotation and translation snapped, see ``_SNAP``)."""
    R = _snapped(M.rotation)
    p = _snapped(np.asarray(M.translation).reshape(3, 1))
    return _sx(R), _sx(p)


def compose(aMb: Placement, bMc: Placement) -> Placement:
    """``aMc = aMb * bMc``."""
    R_ab, p_ab = aMb
    R_bc, p_bc = bMc
    return ca.mtimes(R_ab, R_bc), p_ab + ca.mtimes(R_ab, p_bc)


def act_point(aMb: Placement, point_b: ca.SX) -> ca.SX:
    """A point given in frame b, expressed in frame a."""
    R, p = aMb
    return p + ca.mtimes(R, point_b)


def motion_act_inv(aMb: Placement, m_a: ca.SX) -> ca.SX:
    """A motion in frame a expressed in frame b."""
    R, p = aMb
    w_a = m_a[3:6]
    v_b = ca.mtimes(R.T, m_a[0:3] - ca.cross(p, w_a))
    return ca.vertcat(v_b, ca.mtimes(R.T, w_a))


def force_act(aMb: Placement, f_b: ca.SX) -> ca.SX:
    """A force in frame b (moment about b's origin) expressed in frame a."""
    R, p = aMb
    f_a = ca.mtimes(R, f_b[0:3])
    n_a = ca.mtimes(R, f_b[3:6]) + ca.cross(p, f_a)
    return ca.vertcat(f_a, n_a)


def force_act_columns(aMb: Placement, F_b: ca.SX) -> ca.SX:
    """:func:`force_act` on each column of a 6xk matrix."""
    R, p = aMb
    F_lin = ca.mtimes(R, F_b[0:3, :])
    F_ang = ca.mtimes(R, F_b[3:6, :]) + ca.mtimes(skew(p), F_lin)
    return ca.vertcat(F_lin, F_ang)


def motion_cross(m1: ca.SX, m2: ca.SX) -> ca.SX:
    """The motion cross product ``m1 x m2``."""
    v1, w1 = m1[0:3], m1[3:6]
    v2, w2 = m2[0:3], m2[3:6]
    return ca.vertcat(ca.cross(w1, v2) + ca.cross(v1, w2), ca.cross(w1, w2))


def motion_cross_force(m: ca.SX, f: ca.SX) -> ca.SX:
    """The dual cross product ``m x* f``."""
    v, w = m[0:3], m[3:6]
    f_lin, f_ang = f[0:3], f[3:6]
    return ca.vertcat(ca.cross(w, f_lin), ca.cross(w, f_ang) + ca.cross(v, f_lin))


class Inertia:
    """A rigid-body inertia ``(m, h = m c, I_o)`` about the origin of its frame."""

    __slots__ = ("mass", "h", "I_o")

    def __init__(self, mass: ca.SX, h: ca.SX, I_o: ca.SX) -> None:
        self.mass = mass
        self.h = h
        self.I_o = I_o

    @classmethod
    def from_pinocchio(cls, inertia: Any) -> "Inertia":
        """From a numeric ``pin.Inertia`` (rotational inertia about the CoM)."""
        m = float(inertia.mass)
        c = np.asarray(inertia.lever, dtype=float).reshape(3)
        I_c = np.asarray(inertia.inertia, dtype=float)
        I_o = I_c + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        return cls(ca.SX(m), _sx((m * c).reshape(3, 1)), _sx(I_o))

    def apply(self, m: ca.SX) -> ca.SX:
        """The momentum ``I m`` of a motion ``m``."""
        v, w = m[0:3], m[3:6]
        f_lin = self.mass * v - ca.cross(self.h, w)
        f_ang = ca.mtimes(self.I_o, w) + ca.cross(self.h, v)
        return ca.vertcat(f_lin, f_ang)

    def apply_columns(self, S: ca.SX) -> ca.SX:
        """:meth:`apply` on each column of a 6xk matrix."""
        V, W = S[0:3, :], S[3:6, :]
        h_hat = skew(self.h)
        F_lin = self.mass * V - ca.mtimes(h_hat, W)
        F_ang = ca.mtimes(self.I_o, W) + ca.mtimes(h_hat, V)
        return ca.vertcat(F_lin, F_ang)

    def transformed(self, aMb: Placement) -> "Inertia":
        """The inertia (given in frame b) expressed in frame a (parallel-axis theorem)."""
        R, p = aMb
        h_rot = ca.mtimes(R, self.h)
        I_rot = ca.mtimes(ca.mtimes(R, self.I_o), R.T)
        p_hat = skew(p)
        h_hat = skew(h_rot)
        I_o = I_rot - self.mass * ca.mtimes(p_hat, p_hat) - ca.mtimes(p_hat, h_hat) - ca.mtimes(h_hat, p_hat)
        return Inertia(self.mass, h_rot + self.mass * p, I_o)

    def __add__(self, other: "Inertia") -> "Inertia":
        return Inertia(self.mass + other.mass, self.h + other.h, self.I_o + other.I_o)
