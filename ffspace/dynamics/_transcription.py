r"""ffspace's own CasADi transcription of Pinocchio's algorithms (``backend="own"``).

The algorithms follow Featherstone / Pinocchio with all quantities in local joint
frames: a forward pass for placements, velocities and accelerations, the
recursive Newton-Euler algorithm (RNEA) and the composite-rigid-body algorithm
(CRBA).  They read only the generic structure of the ``pin.Model`` (joint kinds,
``jointPlacements``, ``inertias``, ``parents``, ``gravity``), never per-robot
formulas.

Both backends (this one and :mod:`._pinocchio_backend`, Pinocchio's C++ algorithms
on ``casadi::SX``) expose the same small interface, :class:`Transcription`'s public
methods; :class:`ffspace.dynamics.SymbolicDynamics` wraps them in ``casadi.Function``\ s
and builds the reaction wrench on top.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING, Any, cast

import casadi as ca
import numpy as np

from . import _spatial as sp
from ._joints import _Joint, make_joint

if TYPE_CHECKING:
    import pinocchio as pin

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

    name = "own"

    def __init__(self, model: pin.Model) -> None:
        self.nq = model.nq
        self.nv = model.nv
        self.njoints = model.njoints
        self.parents = [int(p) for p in model.parents]
        self.joints = self._make_joints(model)
        self.joint_placements = [sp.placement_from_se3(M) for M in model.jointPlacements]
        self.inertias = [sp.Inertia.from_pinocchio(inertia) for inertia in model.inertias]
        self.masses = [float(inertia.mass) for inertia in model.inertias]
        self.levers = [np.asarray(inertia.lever, dtype=float).copy() for inertia in model.inertias]
        g = np.asarray(model.gravity.vector, dtype=float)
        self.has_gravity = bool(np.any(g != 0.0))
        self.a_world = sp._sx(-g.reshape(6, 1))
        self.frames = [
            (int(f.parentJoint), sp.placement_from_se3(f.placement)) for f in model.frames
        ]
        self._placement_memo: tuple[Any, ...] | None = None
        self._velocity_memo: tuple[Any, ...] | None = None

    def _make_joints(self, model: pin.Model) -> list[_Joint]:
        # index 0 is the universe, which has no joint model and is never read
        return [cast(_Joint, None)] + [make_joint(model, i) for i in range(1, model.njoints)]

    # -- slices -----------------------------------------------------------------------

    def _q(self, q: ca.SX, i: ca.SX) -> ca.SX:
        j = self.joints[i]
        return q[j.idx_q : j.idx_q + j.nq]

    def _v(self, v: ca.SX, i: ca.SX) -> ca.SX:
        j = self.joints[i]
        return v[j.idx_v : j.idx_v + j.nv]

    # -- algorithms ----------------------------------------------------------------------

    def forward_kinematics(
        self, q: ca.SX, v: ca.SX | None = None, a: ca.SX | None = None, gravity: bool = True
    ) -> tuple[list[Any], list[Any], list[Any], list[Any]]:
        """Placements ``liMi``, ``oMi`` and local velocities / accelerations of all joints.

        With ``gravity`` the root acceleration is ``-g`` (Pinocchio's trick to fold gravity
        into RNEA); accelerations are then not the true ones.
        """
        liMi, oMi = self._placements(q)
        vel: list[Any] = [None] * self.njoints
        acc: list[Any] = [None] * self.njoints
        if v is not None:
            vel = self._velocities(q, v, liMi)
        if a is not None:
            acc[0] = self.a_world if gravity else ca.SX.zeros(6, 1)
        if v is not None and a is not None:
            for i in range(1, self.njoints):
                joint = self.joints[i]
                v_joint = ca.mtimes(joint.S, self._v(v, i))
                acc[i] = (
                    sp.motion_act_inv(liMi[i], acc[self.parents[i]])
                    + ca.mtimes(joint.S, self._v(a, i))
                    + sp.motion_cross(vel[i], v_joint)
                )
        return liMi, oMi, vel, acc

    # SymbolicDynamics passes one q (and one v) symbol to every algorithm: CRBA, RNEA and the
    # reaction wrench then share the placements and velocities instead of building them again
    # (a third of the paper model's symbolic build).  The memo holds its q and v, so their ids
    # are never reused while it lives.

    def _placements(self, q: ca.SX) -> tuple[list[Any], list[Any]]:
        """``liMi`` and ``oMi`` of every joint at ``q`` (remembered for the last ``q``)."""
        memo = self._placement_memo
        if memo is None or memo[0] is not q:
            liMi: list[Any] = [None] * self.njoints
            oMi: list[Any] = [None] * self.njoints
            oMi[0] = (ca.SX.eye(3), ca.SX.zeros(3, 1))
            for i in range(1, self.njoints):
                liMi[i] = sp.compose(self.joint_placements[i], self.joints[i].placement(self._q(q, i)))
                oMi[i] = sp.compose(oMi[self.parents[i]], liMi[i])
            memo = self._placement_memo = (q, tuple(liMi), tuple(oMi))
        return list(memo[1]), list(memo[2])

    def _velocities(self, q: ca.SX, v: ca.SX, liMi: list[Any]) -> list[Any]:
        """Local spatial velocities of every joint at ``(q, v)`` (remembered for the last pair)."""
        memo = self._velocity_memo
        if memo is None or memo[0] is not q or memo[1] is not v:
            vel: list[Any] = [None] * self.njoints
            vel[0] = ca.SX.zeros(6, 1)
            for i in range(1, self.njoints):
                v_joint = ca.mtimes(self.joints[i].S, self._v(v, i))
                vel[i] = sp.motion_act_inv(liMi[i], vel[self.parents[i]]) + v_joint
            memo = self._velocity_memo = (q, v, tuple(vel))
        return list(memo[2])

    def rnea(
        self, q: ca.SX, v: ca.SX, a: ca.SX, gravity: bool = True
    ) -> tuple[ca.SX, list[Any], list[Any]]:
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

    def nle(self, q: ca.SX, v: ca.SX) -> ca.SX:
        """Nonlinear effects: RNEA with zero acceleration."""
        tau, _, _ = self.rnea(q, v, ca.SX.zeros(self.nv, 1))
        return tau

    def aba(self, q: ca.SX, v: ca.SX, tau: ca.SX) -> ca.SX:
        """Forward dynamics: ``M a = tau - nle`` solved by Cholesky on SX."""
        return cholesky_solve(self.crba(q), tau - self.nle(q, v))

    def crba(self, q: ca.SX) -> ca.SX:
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

    def momentum(self, q: ca.SX, v: ca.SX) -> ca.SX:
        """Total momentum ``[linear; angular about the world origin]`` in world axes."""
        _, oMi, vel, _ = self.forward_kinematics(q, v)
        h = ca.SX.zeros(6, 1)
        for i in range(1, self.njoints):
            h = h + sp.force_act(oMi[i], self.inertias[i].apply(vel[i]))
        return h

    def com(self, q: ca.SX) -> ca.SX:
        """System centre of mass in the world frame."""
        _, oMi, _, _ = self.forward_kinematics(q)
        total = sum(self.masses[1:])
        c = ca.SX.zeros(3, 1)
        for i in range(1, self.njoints):
            if self.masses[i] != 0.0:
                c = c + self.masses[i] * sp.act_point(oMi[i], ca.DM(self.levers[i].reshape(3, 1)))
        return c / total

    def joint_kinematics(
        self, q: ca.SX, v: ca.SX | None, joint_index: int
    ) -> tuple[sp.Placement, ca.SX | None]:
        """``oMi`` of one joint and its local velocity (for frames)."""
        _, oMi, vel, _ = self.forward_kinematics(q, v)
        return oMi[joint_index], (None if v is None else vel[joint_index])

    # -- frames -------------------------------------------------------------------------

    def frame_placement(self, q: ca.SX, frame_id: int) -> tuple[ca.SX, ca.SX]:
        """``(p, R)`` of frame ``frame_id`` in the world."""
        joint, jMf = self.frames[frame_id]
        oMj, _ = self.joint_kinematics(q, None, joint)
        R, p = sp.compose(oMj, jMf)
        return p, R

    def frame_velocity(self, q: ca.SX, v: ca.SX, frame_id: int) -> ca.SX:
        """``[linear; angular]`` velocity of a frame, LOCAL_WORLD_ALIGNED."""
        joint, jMf = self.frames[frame_id]
        oMj, v_joint = self.joint_kinematics(q, v, joint)
        assert v_joint is not None  # v was given
        R_j = oMj[0]
        v_lin, w = v_joint[0:3], v_joint[3:6]
        r = jMf[1]
        return ca.vertcat(ca.mtimes(R_j, v_lin + ca.cross(w, r)), ca.mtimes(R_j, w))

    def frame_jacobian(self, q: ca.SX, frame_id: int) -> ca.SX:
        """Frame Jacobian, LOCAL_WORLD_ALIGNED (the velocity is linear in v)."""
        v = ca.SX.sym("v_jac", self.nv)
        J = ca.jacobian(self.frame_velocity(q, v, frame_id), v)
        # J does not depend on v; substitute to drop the dummy symbol
        return ca.substitute(J, v, ca.SX.zeros(self.nv, 1))

    # -- Coriolis matrix and derivatives ------------------------------------------------

    def coriolis(self, q: ca.SX, v: ca.SX) -> ca.SX:
        """Coriolis matrix from the Christoffel symbols of ``M`` with the Lie-bracket terms.

        In exponential coordinates xi about q (q(xi) = integrate(q, xi)) the velocity is
        v = J(xi) dxi/dt with J = I - ad(xi)/2 + O(xi^2), so the mass matrix there is
        M~(xi) = J^T M(q(xi)) J and its derivatives at xi = 0 are
        D_i = d_i M + A_i^T M + M A_i, A_i = -ad(e_i)/2.  The classical Christoffel matrix
        of M~ gives C~ with C~ v = nle; C = C~ + M ad(v)/2 keeps C v (ad(v) v = 0) and
        makes dM/dt - 2C skew.  Written out with d_i M only:
        C = (Mdot + W - W^T)/2 - ad(v)^T M/2 + (P^T - P)/4 + M ad(v)/2,
        W[:, j] = (d_j M) v,  Mdot = sum_i v_i d_i M,  P[k, j] = (M v) . ad(e_j) e_k.
        """
        M = self.crba(q)
        T = self.tangent(q)
        W = ca.mtimes(ca.jacobian(ca.mtimes(M, v), q), T)
        Mdot = ca.jtimes(M, q, ca.mtimes(T, v))
        ad_v = self.ad(v)
        p = ca.mtimes(M, v)
        ad_basis = ca.Function("ad", [v], [ad_v])
        P = ca.horzcat(*[ca.mtimes(ad_basis(e).T, p) for e in np.eye(self.nv)])
        return (
            0.5 * (Mdot + W - W.T)
            - 0.5 * ca.mtimes(ad_v.T, M)
            + 0.25 * (P.T - P)
            + 0.5 * ca.mtimes(M, ad_v)
        )

    def rnea_derivatives(self, q: ca.SX, v: ca.SX, a: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(dtau/dq, dtau/dv, dtau/da)`` by CasADi's AD; ``dq`` along ``integrate(q, dq)``."""
        tau, _, _ = self.rnea(q, v, a)
        T = self.tangent(q)
        return ca.mtimes(ca.jacobian(tau, q), T), ca.jacobian(tau, v), ca.jacobian(tau, a)

    def aba_derivatives(self, q: ca.SX, v: ca.SX, tau: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(da/dq, da/dv, da/dtau)`` of :meth:`aba` by CasADi's AD, as :meth:`rnea_derivatives`."""
        acc = self.aba(q, v, tau)
        T = self.tangent(q)
        return ca.mtimes(ca.jacobian(acc, q), T), ca.jacobian(acc, v), ca.jacobian(acc, tau)

    # -- Lie-group maps ---------------------------------------------------------------

    def integrate(self, q: ca.SX, dv: ca.SX) -> ca.SX:
        return ca.vertcat(*[j.integrate(self._q(q, i), self._v(dv, i)) for i, j in self._each()])

    def difference(self, q0: ca.SX, q1: ca.SX) -> ca.SX:
        return ca.vertcat(*[j.difference(self._q(q0, i), self._q(q1, i)) for i, j in self._each()])

    def tangent(self, q: ca.SX) -> ca.SX:
        """``d integrate(q, e) / d e`` at ``e = 0`` (nq x nv, block diagonal)."""
        T = ca.SX(self.nq, self.nv)
        for i, j in self._each():
            T[j.idx_q : j.idx_q + j.nq, j.idx_v : j.idx_v + j.nv] = j.tangent(self._q(q, i))
        return T

    def ad(self, v: ca.SX) -> ca.SX:
        """The Lie bracket ``[v, .]`` of the configuration group (nv x nv, block diagonal)."""
        A = ca.SX(self.nv, self.nv)
        for i, j in self._each():
            A[j.idx_v : j.idx_v + j.nv, j.idx_v : j.idx_v + j.nv] = j.ad(self._v(v, i))
        return A

    def _each(self) -> Iterator[tuple[int, _Joint]]:
        return ((i, self.joints[i]) for i in range(1, self.njoints))


def cholesky_solve(M: ca.SX, b: ca.SX) -> ca.SX:
    """Solve ``M x = b`` for a symmetric positive definite SX matrix by Cholesky.

    Written out on SX (rather than ``ca.solve``, which falls back to a symbolic QR) so that
    the graph stays small and the solve exploits symmetry.
    """
    n = M.shape[0]
    L: list[list[Any]] = [[None] * n for _ in range(n)]
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        L[j][j] = ca.sqrt(s)
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s / L[j][j]
    y: list[Any] = [None] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - L[i][k] * y[k]
        y[i] = s / L[i][i]
    x: list[Any] = [None] * n
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s = s - L[k][i] * x[k]
        x[i] = s / L[i][i]
    return ca.vertcat(*x)
