"""ffspace's own CasADi transcription of Pinocchio's algorithms.

Used when ``pinocchio.casadi`` is not importable (the PyPI ``pin`` wheel).  The
algorithms follow Featherstone / Pinocchio with all quantities in local joint
frames: a forward pass for placements, velocities and accelerations, the
recursive Newton-Euler algorithm (RNEA) and the composite-rigid-body algorithm
(CRBA).  They read only the generic structure of the ``pin.Model`` (joint kinds,
``jointPlacements``, ``inertias``, ``parents``, ``gravity``), never per-robot
formulas.

Both backends expose the same small interface (see :class:`Transcription`); the
generic parts of :class:`ffspace.dynamics.SymbolicDynamics` (Christoffel symbols,
forward dynamics, reaction wrench, frames) are built on top of it.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from . import _spatial as sp
from ._joints import make_joint

__all__: list[str] = []


class Transcription:
    """SX versions of Pinocchio's kinematics and dynamics for one ``pin.Model``.

    Parameters
    ----------
    model
        The Pinocchio model; it is read once, here.

    Raises
    ------
    ModelError
        If a joint kind is not supported.
    """

    name = "ffspace"

    def __init__(self, model):
        self.nq = model.nq
        self.nv = model.nv
        self.njoints = model.njoints
        self.parents = [int(p) for p in model.parents]
        self.joints = self._make_joints(model)
        self.joint_placements = [sp.placement_from_se3(M) for M in model.jointPlacements]
        self.inertias = [sp.Inertia.from_pinocchio(I) for I in model.inertias]
        self.masses = [float(I.mass) for I in model.inertias]
        self.levers = [np.asarray(I.lever, dtype=float).copy() for I in model.inertias]
        g = np.asarray(model.gravity.vector, dtype=float)
        self.has_gravity = bool(np.any(g != 0.0))
        self.a_world = sp._sx(-g.reshape(6, 1))

    def _make_joints(self, model):
        return [None] + [make_joint(model, i) for i in range(1, model.njoints)]

    # -- slices -----------------------------------------------------------------------

    def _q(self, q, i):
        j = self.joints[i]
        return q[j.idx_q : j.idx_q + j.nq]

    def _v(self, v, i):
        j = self.joints[i]
        return v[j.idx_v : j.idx_v + j.nv]

    # -- algorithms ----------------------------------------------------------------------

    def forward_kinematics(self, q, v=None, a=None, gravity=True):
        """Placements ``liMi``, ``oMi`` and local velocities / accelerations of all joints.

        With ``gravity`` the root acceleration is ``-g`` (Pinocchio's trick to fold gravity
        into RNEA); accelerations are then not the true ones.
        """
        liMi = [None] * self.njoints
        oMi = [None] * self.njoints
        vel = [None] * self.njoints
        acc = [None] * self.njoints
        oMi[0] = (ca.SX.eye(3), ca.SX.zeros(3, 1))
        if v is not None:
            vel[0] = ca.SX.zeros(6, 1)
        if a is not None:
            acc[0] = self.a_world if gravity else ca.SX.zeros(6, 1)
        for i in range(1, self.njoints):
            joint = self.joints[i]
            p = self.parents[i]
            liMi[i] = sp.compose(self.joint_placements[i], joint.placement(self._q(q, i)))
            oMi[i] = sp.compose(oMi[p], liMi[i])
            if v is not None:
                v_joint = ca.mtimes(joint.S, self._v(v, i))
                vel[i] = sp.motion_act_inv(liMi[i], vel[p]) + v_joint
                if a is not None:
                    acc[i] = (
                        sp.motion_act_inv(liMi[i], acc[p])
                        + ca.mtimes(joint.S, self._v(a, i))
                        + sp.motion_cross(vel[i], v_joint)
                    )
        return liMi, oMi, vel, acc

    def rnea(self, q, v, a, gravity=True):
        """Generalised forces and the joint forces ``f[i]`` (in frame i), as Pinocchio's RNEA.

        Returns
        -------
        tau, f, liMi
        """
        liMi, _, vel, acc = self.forward_kinematics(q, v, a, gravity=gravity)
        f = [None] * self.njoints
        for i in range(1, self.njoints):
            inertia = self.inertias[i]
            f[i] = inertia.apply(acc[i]) + sp.motion_cross_force(vel[i], inertia.apply(vel[i]))
        tau = [None] * self.njoints
        for i in range(self.njoints - 1, 0, -1):
            tau[i] = ca.mtimes(self.joints[i].S.T, f[i])
            p = self.parents[i]
            if p > 0:
                f[p] = f[p] + sp.force_act(liMi[i], f[i])
        return ca.vertcat(*tau[1:]), f, liMi

    def crba(self, q):
        """The joint-space inertia matrix (full, symmetric)."""
        liMi, _, _, _ = self.forward_kinematics(q)
        ycrb = list(self.inertias)
        blocks = {}
        for i in range(self.njoints - 1, 0, -1):
            joint = self.joints[i]
            F = ycrb[i].apply_columns(ca.SX(joint.S))
            blocks[(i, i)] = ca.mtimes(joint.S.T, F)
            j = i
            while self.parents[j] > 0:
                F = sp.force_act_columns(liMi[j], F)
                j = self.parents[j]
                blocks[(j, i)] = ca.mtimes(self.joints[j].S.T, F)
            p = self.parents[i]
            if p > 0:
                ycrb[p] = ycrb[p] + ycrb[i].transformed(liMi[i])
        M = ca.SX(self.nv, self.nv)
        for (j, i), block in blocks.items():
            rj = slice(self.joints[j].idx_v, self.joints[j].idx_v + self.joints[j].nv)
            ri = slice(self.joints[i].idx_v, self.joints[i].idx_v + self.joints[i].nv)
            M[rj, ri] = block
            if j != i:
                M[ri, rj] = block.T
        return M

    def momentum(self, q, v):
        """Total momentum ``[linear; angular about the world origin]`` in world axes."""
        _, oMi, vel, _ = self.forward_kinematics(q, v)
        h = ca.SX.zeros(6, 1)
        for i in range(1, self.njoints):
            h = h + sp.force_act(oMi[i], self.inertias[i].apply(vel[i]))
        return h

    def com(self, q):
        """System centre of mass in the world frame."""
        _, oMi, _, _ = self.forward_kinematics(q)
        total = sum(self.masses[1:])
        c = ca.SX.zeros(3, 1)
        for i in range(1, self.njoints):
            if self.masses[i] != 0.0:
                c = c + self.masses[i] * sp.act_point(oMi[i], ca.DM(self.levers[i].reshape(3, 1)))
        return c / total

    def joint_kinematics(self, q, v, joint_index):
        """``oMi`` of one joint and its local velocity (for frames)."""
        _, oMi, vel, _ = self.forward_kinematics(q, v)
        return oMi[joint_index], (None if v is None else vel[joint_index])

    # -- Lie-group maps ---------------------------------------------------------------

    def integrate(self, q, dv):
        return ca.vertcat(*[j.integrate(self._q(q, i), self._v(dv, i)) for i, j in self._each()])

    def difference(self, q0, q1):
        return ca.vertcat(*[j.difference(self._q(q0, i), self._q(q1, i)) for i, j in self._each()])

    def tangent(self, q):
        """``d integrate(q, e) / d e`` at ``e = 0`` (nq x nv, block diagonal)."""
        T = ca.SX(self.nq, self.nv)
        for i, j in self._each():
            T[j.idx_q : j.idx_q + j.nq, j.idx_v : j.idx_v + j.nv] = j.tangent(self._q(q, i))
        return T

    def ad(self, v):
        """The Lie bracket ``[v, .]`` of the configuration group (nv x nv, block diagonal)."""
        A = ca.SX(self.nv, self.nv)
        for i, j in self._each():
            A[j.idx_v : j.idx_v + j.nv, j.idx_v : j.idx_v + j.nv] = j.ad(self._v(v, i))
        return A

    def _each(self):
        return ((i, self.joints[i]) for i in range(1, self.njoints))
