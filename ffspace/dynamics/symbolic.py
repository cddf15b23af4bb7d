"""CasADi functions of a Pinocchio model: :class:`SymbolicDynamics`."""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np
import pinocchio as pin

from .._frames import find_frame_id
from ..errors import ChoiceError, ModelError
from . import _spatial as sp
from ._transcription import Transcription

__all__ = ["SymbolicDynamics", "BACKENDS", "pinocchio_casadi_available"]

BACKENDS = ("auto", "pinocchio", "ffspace")


def pinocchio_casadi_available() -> bool:
    """Whether ``import pinocchio.casadi`` works in this environment."""
    try:
        import pinocchio.casadi  # noqa: F401
    except ImportError:
        return False
    return True


def _cholesky_solve(M: ca.SX, b: ca.SX) -> ca.SX:
    """Solve ``M x = b`` for a symmetric positive definite SX matrix by Cholesky.

    Written out on SX (rather than ``ca.solve``, which falls back to a symbolic QR) so that
    the graph stays small and the solve exploits symmetry.
    """
    n = M.shape[0]
    L = [[None] * n for _ in range(n)]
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
    y = [None] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - L[i][k] * y[k]
        y[i] = s / L[i][i]
    x = [None] * n
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s = s - L[k][i] * x[k]
        x[i] = s / L[i][i]
    return ca.vertcat(*x)


class SymbolicDynamics:
    """CasADi ``Function``\\ s for the kinematics and dynamics of a ``pin.Model``.

    All functions take column vectors in Pinocchio's coordinates: ``q`` (nq), ``v`` (nv,
    local-frame velocity of floating joints), ``a`` and ``tau`` (nv).  They are built
    on first access (SX inside) and cached.

    Parameters
    ----------
    model
        The Pinocchio model.  For :attr:`reaction_wrench`, joint 1 must be the floating
        base and its body the base; the arm is everything below it.  The model's gravity
        is honoured (set it to zero for orbit).
    backend
        ``"pinocchio"`` uses ``pinocchio.casadi`` (conda-forge Pinocchio), ``"ffspace"``
        ffspace's own transcription of the same algorithms, ``"auto"`` the former when
        importable.

    Raises
    ------
    ChoiceError
        If ``backend`` is not one of :data:`BACKENDS`.
    ModelError
        If ``backend="pinocchio"`` but ``pinocchio.casadi`` cannot be imported, or (with the
        ffspace backend) the model has a joint kind that is not supported, or it has no mass.

    Notes
    -----
    The Coriolis matrix is built from the Christoffel symbols of ``M`` (Crain & Ulrich,
    eqs. 12-15), ``C_kj = sum_i c_ijk v_i`` with
    ``c_ijk = 1/2 (d_i M_kj + d_j M_ki - d_k M_ij)``, where ``d_i`` differentiates along
    velocity direction ``i`` (``q -> integrate(q, eps e_i)``), i.e. in exponential
    coordinates centred at ``q``.  For a floating base Pinocchio's velocities are
    body-frame velocities, whose directions do not commute; the mass matrix in those
    exponential coordinates then carries the Lie bracket at first order, which adds
    terms in ``ad(v)`` to the classical formula.  With them ``C v = nle`` and
    ``dM/dt - 2 C`` is skew-symmetric; for joints whose directions commute (revolute,
    prismatic, a base in inertial coordinates) the terms vanish.
    """

    def __init__(self, model: pin.Model, backend: str = "auto"):
        if backend not in BACKENDS:
            raise ChoiceError("dynamics backend", backend, BACKENDS)
        if backend == "auto":
            backend = "pinocchio" if pinocchio_casadi_available() else "ffspace"
        if backend == "pinocchio":
            if not pinocchio_casadi_available():
                raise ModelError(
                    "dynamics backend 'pinocchio' needs pinocchio.casadi, which this Pinocchio "
                    f"({pin.__version__}, probably the PyPI 'pin' wheel) does not provide "
                    "(stack-of-tasks/pinocchio#2759); install Pinocchio from conda-forge, or use "
                    "backend='ffspace' (same algorithms, transcribed by ffspace)"
                )
            from ._pinocchio_backend import PinocchioCasadiTranscription

            self._tr = PinocchioCasadiTranscription(model)
            self.backend = "pinocchio.casadi"
        else:
            self._tr = Transcription(model)
            self.backend = "ffspace"
        if sum(float(I.mass) for I in model.inertias) <= 0.0:
            raise ModelError("the model has no mass: every body has zero mass")
        self.model = model
        self.nq = model.nq
        self.nv = model.nv
        self._q = ca.SX.sym("q", self.nq)
        self._v = ca.SX.sym("v", self.nv)
        self._a = ca.SX.sym("a", self.nv)
        self._tau = ca.SX.sym("tau", self.nv)
        self._frame_cache: dict[tuple[str, str], ca.Function] = {}

    def __repr__(self) -> str:
        return f"SymbolicDynamics(nq={self.nq}, nv={self.nv}, backend={self.backend!r})"

    # -- shared expressions ---------------------------------------------------------

    @cached_property
    def _M_expr(self) -> ca.SX:
        return self._tr.crba(self._q)

    @cached_property
    def _nle_expr(self) -> ca.SX:
        tau, _, _ = self._tr.rnea(self._q, self._v, ca.SX.zeros(self.nv, 1))
        return tau

    # -- functions ----------------------------------------------------------------------

    @cached_property
    def mass_matrix(self) -> ca.Function:
        """``(q) -> M[nv, nv]``: the joint-space inertia matrix (CRBA), symmetric."""
        return ca.Function("mass_matrix", [self._q], [self._M_expr], ["q"], ["M"])

    @cached_property
    def nonlinear_effects(self) -> ca.Function:
        """``(q, v) -> nle[nv]``: RNEA with zero acceleration (Coriolis, centrifugal, gravity)."""
        return ca.Function(
            "nonlinear_effects", [self._q, self._v], [self._nle_expr], ["q", "v"], ["nle"]
        )

    @cached_property
    def inverse_dynamics(self) -> ca.Function:
        """``(q, v, a) -> tau[nv]``: RNEA."""
        tau, _, _ = self._tr.rnea(self._q, self._v, self._a)
        return ca.Function(
            "inverse_dynamics", [self._q, self._v, self._a], [tau], ["q", "v", "a"], ["tau"]
        )

    @cached_property
    def forward_dynamics(self) -> ca.Function:
        """``(q, v, tau) -> a[nv]``: solves ``M a = tau - nle`` (Cholesky on SX)."""
        a = _cholesky_solve(self._M_expr, self._tau - self._nle_expr)
        return ca.Function(
            "forward_dynamics", [self._q, self._v, self._tau], [a], ["q", "v", "tau"], ["a"]
        )

    @cached_property
    def coriolis_matrix(self) -> ca.Function:
        """``(q, v) -> C[nv, nv]``: from the Christoffel symbols of ``M`` (see class notes).

        ``C v`` equals the velocity part of :attr:`nonlinear_effects` and ``dM/dt - 2 C`` is
        skew-symmetric.
        """
        # In exponential coordinates xi about q (q(xi) = integrate(q, xi)) the velocity is
        # v = J(xi) dxi/dt with J = I - ad(xi)/2 + O(xi^2), so the mass matrix there is
        # M~(xi) = J^T M(q(xi)) J and its derivatives at xi = 0 are
        # D_i = d_i M + A_i^T M + M A_i, A_i = -ad(e_i)/2.  The classical Christoffel matrix
        # of M~ gives C~ with C~ v = nle; C = C~ + M ad(v)/2 keeps C v (ad(v) v = 0) and
        # makes dM/dt - 2C skew.  Written out with d_i M only:
        #   C = (Mdot + W - W^T)/2 - ad(v)^T M/2 + (P^T - P)/4 + M ad(v)/2,
        # W[:, j] = (d_j M) v,  Mdot = sum_i v_i d_i M,  P[k, j] = (M v) . ad(e_j) e_k.
        q, v = self._q, self._v
        M = self._M_expr
        T = self._tr.tangent(q)
        # W[:, j] = (d_j M) v ;  Mdot = sum_i v_i d_i M
        W = ca.mtimes(ca.jacobian(ca.mtimes(M, v), q), T)
        Mdot = ca.jtimes(M, q, ca.mtimes(T, v))
        ad_v = self._tr.ad(v)
        p = ca.mtimes(M, v)
        # P[k, j] = p . [e_j, e_k]
        ad_basis = ca.Function("ad", [v], [ad_v])
        P = ca.horzcat(*[ca.mtimes(ad_basis(e).T, p) for e in np.eye(self.nv)])
        C = (
            0.5 * (Mdot + W - W.T)
            - 0.5 * ca.mtimes(ad_v.T, M)
            + 0.25 * (P.T - P)
            + 0.5 * ca.mtimes(M, ad_v)
        )
        return ca.Function("coriolis_matrix", [q, v], [C], ["q", "v"], ["C"])

    @cached_property
    def momentum(self) -> ca.Function:
        """``(q, v) -> h[6]``: total ``[linear; angular about the world origin]``, world axes."""
        h = self._tr.momentum(self._q, self._v)
        return ca.Function("momentum", [self._q, self._v], [h], ["q", "v"], ["h"])

    @cached_property
    def com(self) -> ca.Function:
        """``(q) -> c[3]``: the system centre of mass in the world frame."""
        return ca.Function("com", [self._q], [self._tr.com(self._q)], ["q"], ["c"])

    @cached_property
    def integrate(self) -> ca.Function:
        """``(q, dv) -> q``: Pinocchio's ``integrate`` (``q * exp(dv)`` joint by joint)."""
        dv = ca.SX.sym("dv", self.nv)
        out = self._tr.integrate(self._q, dv)
        return ca.Function("integrate", [self._q, dv], [out], ["q", "dv"], ["q_next"])

    @cached_property
    def difference(self) -> ca.Function:
        """``(q0, q1) -> dv``: Pinocchio's ``difference`` (``log(q0^-1 q1)`` joint by joint)."""
        q0 = ca.SX.sym("q0", self.nq)
        q1 = ca.SX.sym("q1", self.nq)
        out = self._tr.difference(q0, q1)
        return ca.Function("difference", [q0, q1], [out], ["q0", "q1"], ["dv"])

    @cached_property
    def configuration_rate(self) -> ca.Function:
        """``(q, v) -> dq/dt[nq]``: the time derivative of ``q`` moving with velocity ``v``.

        ``dq/dt = T(q) v`` with ``T = d integrate(q, e) / de`` at ``e = 0`` (e.g. ``R v`` and
        ``1/2 quat * (w, 0)`` for a free flyer); for an ODE in Pinocchio's coordinates.
        """
        qdot = ca.mtimes(self._tr.tangent(self._q), self._v)
        return ca.Function("configuration_rate", [self._q, self._v], [qdot], ["q", "v"], ["qdot"])

    @cached_property
    def reaction_wrench(self) -> ca.Function:
        """``(q, v, a) -> (w_shoulder[6], w_base_com[6])``: the wrench the arm exerts on the base.

        It is minus the spatial force that RNEA transmits through the joints whose parent
        is the base joint (joint 1), summed over them, as ``[force; moment]`` in base-body
        axes; the moment about the origin of the first such joint ("shoulder") and about
        the base body's centre of mass.

        Raises
        ------
        ModelError
            If no joint hangs from joint 1.
        """
        children = [j for j in range(2, self._tr.njoints) if self._tr.parents[j] == 1]
        if not children:
            raise ModelError(
                "reaction_wrench needs an arm: no joint has the base joint "
                f"{self.model.names[1]!r} (joint 1) as parent"
            )
        _, f, liMi = self._tr.rnea(self._q, self._v, self._a)
        f_base = ca.SX.zeros(6, 1)
        for j in children:
            f_base = f_base + sp.force_act(liMi[j], f[j])
        w_base = -f_base
        force, moment = w_base[0:3], w_base[3:6]
        r_shoulder = liMi[children[0]][1]
        r_com = ca.DM(self._tr.levers[1].reshape(3, 1))
        w_shoulder = ca.vertcat(force, moment - ca.cross(r_shoulder, force))
        w_base_com = ca.vertcat(force, moment - ca.cross(r_com, force))
        return ca.Function(
            "reaction_wrench",
            [self._q, self._v, self._a],
            [w_shoulder, w_base_com],
            ["q", "v", "a"],
            ["w_shoulder", "w_base_com"],
        )

    # -- frames -------------------------------------------------------------------------

    def _frame(self, name: str):
        frame_id = find_frame_id(self.model, name)
        if frame_id is None:
            names = [f.name for f in self.model.frames]
            shown = ", ".join(repr(n) for n in names[:40]) + (", ..." if len(names) > 40 else "")
            raise ModelError(f"unknown frame {name!r}; frames of the model: {shown}")
        frame = self.model.frames[frame_id]
        return int(frame.parentJoint), sp.placement_from_se3(frame.placement)

    def frame_placement(self, name: str) -> ca.Function:
        """``(q) -> (p[3], R[3, 3])``: placement of frame ``name`` in the world.

        Raises
        ------
        ModelError
            If the model has no frame of that name.
        """
        key = ("placement", name)
        if key not in self._frame_cache:
            joint, jMf = self._frame(name)
            oMj, _ = self._tr.joint_kinematics(self._q, None, joint)
            R, p = sp.compose(oMj, jMf)
            self._frame_cache[key] = ca.Function(
                f"placement_{name}", [self._q], [p, R], ["q"], ["p", "R"]
            )
        return self._frame_cache[key]

    def _frame_velocity_expr(self, name: str) -> ca.SX:
        joint, jMf = self._frame(name)
        oMj, v_joint = self._tr.joint_kinematics(self._q, self._v, joint)
        R_j = oMj[0]
        v_lin, w = v_joint[0:3], v_joint[3:6]
        r = jMf[1]
        # LOCAL_WORLD_ALIGNED: velocity of the frame origin and angular velocity, world axes
        return ca.vertcat(ca.mtimes(R_j, v_lin + ca.cross(w, r)), ca.mtimes(R_j, w))

    def frame_velocity(self, name: str) -> ca.Function:
        """``(q, v) -> v[6]``: ``[linear; angular]`` velocity of frame ``name``, LOCAL_WORLD_ALIGNED.

        Raises
        ------
        ModelError
            If the model has no frame of that name.
        """
        key = ("velocity", name)
        if key not in self._frame_cache:
            vel = self._frame_velocity_expr(name)
            self._frame_cache[key] = ca.Function(
                f"velocity_{name}", [self._q, self._v], [vel], ["q", "v"], ["v_frame"]
            )
        return self._frame_cache[key]

    def frame_jacobian(self, name: str) -> ca.Function:
        """``(q) -> J[6, nv]``: Jacobian of frame ``name``, LOCAL_WORLD_ALIGNED, ``[linear; angular]``.

        Raises
        ------
        ModelError
            If the model has no frame of that name.
        """
        key = ("jacobian", name)
        if key not in self._frame_cache:
            vel = self._frame_velocity_expr(name)
            # the velocity is linear in v, so its Jacobian w.r.t. v does not depend on v
            J = ca.jacobian(vel, self._v)
            self._frame_cache[key] = ca.Function(f"jacobian_{name}", [self._q], [J], ["q"], ["J"])
        return self._frame_cache[key]
