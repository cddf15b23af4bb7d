"""The paper's minimal coordinates for a planar free-floating servicer.

Crain & Ulrich write the configuration as ``q = [x0, y0, q0, q1, ..., qn]``: the
position of the base centre of mass in the inertial frame, the base attitude,
then the joint angles, with *inertial-frame* velocities.  Pinocchio's planar
joint instead stores ``[x, y, cos(theta), sin(theta)]`` of the base *frame
origin* and a velocity ``(vx, vy, omega)`` in the base's *local* frame.

The map between the two is exact: with ``R`` the base rotation, ``c`` the
base centre of mass in the base frame and ``S`` the 90-degree rotation,

``p_origin = r0 - R c``, ``v_local = R^T r0_dot - omega S c``,

so ``v_pin = T(theta) v_paper`` with ``T`` linear in the velocity.  Then
``M_paper = T^T M_pin T`` and ``nle_paper = T^T (M_pin T_dot v + nle_pin)``:
the equations of motion are the same, only the coordinates differ.  The
Coriolis matrix is rebuilt from the Christoffel symbols of ``M_paper`` in
these coordinates, exactly as the paper does (eqs. 12-15).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from .._frames import function_name
from ..errors import ModelError

if TYPE_CHECKING:  # pragma: no cover
    from ..model.servicer import ServicerModel
    from .symbolic import SymbolicDynamics

__all__ = ["PlanarCoordinates", "christoffel_coriolis", "minimal_to_pinocchio_configuration"]


def _configuration_entries(q: list[Any], com_base: np.ndarray, arm_layout: list[tuple[int, int, int]],
                           cos: Callable[[Any], Any], sin: Callable[[Any], Any]) -> list[Any]:
    """Pinocchio's planar configuration entries from the minimal coordinates ``q`` (any array kind).

    The base frame origin sits at the base CM minus ``R(theta) c``; the attitude
    becomes ``(cos, sin)``, and so does the angle of a continuous arm joint.
    Written once for CasADi scalars and numpy sample columns alike.
    """
    cos_t, sin_t = cos(q[2]), sin(q[2])
    entries = [q[0] - (cos_t * com_base[0] - sin_t * com_base[1]),
               q[1] - (sin_t * com_base[0] + cos_t * com_base[1]), cos_t, sin_t]
    for _idx_q, idx_v, kind in arm_layout:
        angle = q[idx_v]
        entries.extend([angle] if kind == 1 else [cos(angle), sin(angle)])
    return entries


def minimal_to_pinocchio_configuration(model: Any, q: np.ndarray) -> np.ndarray:
    """Pinocchio configurations of a planar-base model at samples of the paper's minimal coordinates.

    Parameters
    ----------
    model
        The ``pin.Model`` (its joint 1 the planar base).
    q
        Minimal coordinates ``(base_x, base_y, base_theta, joints...)``, shape ``(N, nv)``.

    Returns
    -------
    numpy.ndarray
        Shape ``(N, nq)``.

    Raises
    ------
    ModelError
        If an arm joint has no minimal planar coordinate.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    com_base = np.array(model.inertias[1].lever[:2], dtype=float)
    entries = _configuration_entries([q[:, i] for i in range(q.shape[1])], com_base,
                                     PlanarCoordinates._arm_joint_layout(model), np.cos, np.sin)
    return np.column_stack(entries)


def christoffel_coriolis(mass_matrix: ca.SX, q: ca.SX, v: ca.SX) -> ca.SX:
    """Coriolis matrix from the Christoffel symbols of a mass matrix.

    ``C[k, j] = sum_i c_ijk v_i`` with
    ``c_ijk = (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) / 2``, so that
    ``C v`` is the velocity-product term of Lagrange's equations and
    ``dM/dt - 2 C`` is skew-symmetric.

    Parameters
    ----------
    mass_matrix
        ``n x n`` symbolic mass matrix, a function of ``q`` only.
    q, v
        Symbolic minimal coordinates and their rates (``n`` each).

    Returns
    -------
    casadi.SX
        The ``n x n`` Coriolis matrix.
    """
    n = q.numel()
    # dM_dq[:, k*n + j]... one Jacobian call; column i of jac_M holds dM/dq_i
    # with M vectorised column-major, M[k, j] at row j*n + k.
    jac_m = ca.jacobian(ca.vec(mass_matrix), q)
    # First two Christoffel terms contracted with v: (dM/dt)[k, j] and
    # sum_i dM_ki/dq_j v_i; the last: sum_i dM_ij/dq_k v_i.
    m_dot = ca.reshape(jac_m @ v, n, n)
    dm_dq_times_v = ca.SX(n, n)  # [k, j] = sum_i dM_ki/dq_j v_i
    for j in range(n):
        dm_dqj = ca.reshape(jac_m[:, j], n, n)
        dm_dq_times_v[:, j] = dm_dqj @ v
    return 0.5 * (m_dot + dm_dq_times_v - dm_dq_times_v.T)


class PlanarCoordinates:
    """The paper's minimal coordinates for a servicer with a planar base.

    Parameters
    ----------
    servicer
        A loaded servicer whose ``base_kind`` is ``"planar"``.
    dynamics
        Its :class:`~ffspace.dynamics.SymbolicDynamics`.

    Attributes
    ----------
    names : tuple of str
        ``("base_x", "base_y", "base_theta", <arm joints>...)``.
    n : int
        Number of minimal coordinates (equal to Pinocchio's ``nv``).
    mass_matrix, coriolis_matrix, nonlinear_effects, forward_dynamics,
    reaction_wrench, state_derivative : casadi.Function
        See :meth:`__init__` body; all in minimal coordinates with
        inertial-frame velocities.  ``forward_dynamics(q, v, tau_arm)`` has an
        unactuated base; ``reaction_wrench(q, v, a)`` returns the wrench the
        arm exerts on the base, ``[force; moment]`` in base axes, about the
        shoulder and about the base centre of mass.

    Raises
    ------
    ModelError
        If the servicer's base is not planar, or an arm joint has a
        configuration space this map does not know.
    """

    def __init__(self, servicer: "ServicerModel", dynamics: "SymbolicDynamics") -> None:
        if servicer.base_kind != "planar":
            raise ModelError(
                f"{servicer.urdf_path}: the paper's minimal coordinates need a planar base, "
                f"this servicer's base is {servicer.base_kind!r}"
            )
        model = servicer.model
        self.servicer = servicer
        self.dynamics = dynamics
        self.n = model.nv
        self.n_arm = self.n - 3
        self.names: tuple[str, ...] = ("base_x", "base_y", "base_theta", *servicer.arm_joint_names)
        # Base CM in the base frame: Pinocchio lumps links fixed to the base
        # into the body of joint 1, so this is the CM of the whole base body.
        self._com_base = np.array(model.inertias[1].lever[:2], dtype=float)
        self._arm_layout = self._arm_joint_layout(model)

        q = ca.SX.sym("q", self.n)
        v = ca.SX.sym("v", self.n)
        a = ca.SX.sym("a", self.n)
        tau_arm = ca.SX.sym("tau_arm", self.n_arm)

        q_pin = self._q_to_pinocchio_sx(q)
        t_mat = self._velocity_map_sx(q[2])
        v_pin = t_mat @ v
        # T depends on theta only, so T_dot v = d(T v)/d(theta) * theta_dot.
        t_dot_v = ca.jacobian(v_pin, q[2]) * v[2]
        a_pin = t_mat @ a + t_dot_v

        m_pin = dynamics.mass_matrix(q_pin)
        m_min = t_mat.T @ m_pin @ t_mat
        m_min = 0.5 * (m_min + m_min.T)
        nle_min = t_mat.T @ (m_pin @ t_dot_v + dynamics.nonlinear_effects(q_pin, v_pin))
        c_min = christoffel_coriolis(m_min, q, v)
        tau_min = ca.vertcat(ca.SX.zeros(3), tau_arm)
        a_free = ca.solve(m_min, tau_min - nle_min)
        w_shoulder, w_com = dynamics.reaction_wrench(q_pin, v_pin, a_pin)

        self.to_pinocchio_function = ca.Function(
            "paper_to_pinocchio", [q, v], [q_pin, v_pin], ["q", "v"], ["q_pin", "v_pin"]
        )
        self.mass_matrix = ca.Function("M_paper", [q], [m_min], ["q"], ["M"])
        self.coriolis_matrix = ca.Function("C_paper", [q, v], [c_min], ["q", "v"], ["C"])
        self.nonlinear_effects = ca.Function("nle_paper", [q, v], [nle_min], ["q", "v"], ["nle"])
        self.forward_dynamics = ca.Function(
            "fd_paper", [q, v, tau_arm], [a_free], ["q", "v", "tau_arm"], ["a"]
        )
        self.reaction_wrench = ca.Function(
            "reaction_paper",
            [q, v, a],
            [w_shoulder, w_com],
            ["q", "v", "a"],
            ["w_shoulder", "w_base_com"],
        )
        x = ca.SX.sym("x", 2 * self.n)
        q_x, v_x = x[: self.n], x[self.n :]
        self.state_derivative = ca.Function(
            "xdot_paper",
            [x, tau_arm],
            [ca.vertcat(v_x, self.forward_dynamics(q_x, v_x, tau_arm))],
            ["x", "tau_arm"],
            ["xdot"],
        )

    # -- the map itself -------------------------------------------------
    @staticmethod
    def _arm_joint_layout(model: Any) -> list[tuple[int, int, int]]:
        """(idx_q, idx_v, kind) per arm joint; kind 1 = nq == nv, 2 = cos/sin pair."""
        layout = []
        for joint_id in range(2, model.njoints):
            joint = model.joints[joint_id]
            if joint.nq == joint.nv:
                layout.append((joint.idx_q, joint.idx_v, 1))
            elif joint.nq == 2 and joint.nv == 1:
                layout.append((joint.idx_q, joint.idx_v, 2))
            else:
                raise ModelError(
                    f"joint {model.names[joint_id]!r} ({joint.shortname()}, nq={joint.nq}, "
                    f"nv={joint.nv}) has no minimal planar coordinate; supported: revolute, "
                    "prismatic and continuous joints"
                )
        return layout

    def _q_to_pinocchio_sx(self, q: ca.SX) -> ca.SX:
        return ca.vertcat(*_configuration_entries([q[i] for i in range(self.n)], self._com_base,
                                                  self._arm_layout, ca.cos, ca.sin))

    def _velocity_map_sx(self, theta: ca.SX) -> ca.SX:
        cos_t, sin_t = ca.cos(theta), ca.sin(theta)
        t_mat = ca.SX.eye(self.n)
        t_mat[0, 0], t_mat[0, 1] = cos_t, sin_t
        t_mat[1, 0], t_mat[1, 1] = -sin_t, cos_t
        # -S c with S the +90 degree rotation: S c = (-c_y, c_x).
        t_mat[0, 2] = self._com_base[1]
        t_mat[1, 2] = -self._com_base[0]
        return t_mat

    def to_pinocchio(self, q: np.ndarray, v: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Map minimal coordinates (and inertial velocities) to Pinocchio's.

        Parameters
        ----------
        q
            Minimal configuration, shape ``(n,)``.
        v
            Inertial-frame velocity, shape ``(n,)``; zeros if omitted.

        Returns
        -------
        tuple of numpy.ndarray
            ``(q_pin, v_pin)``, shapes ``(nq,)`` and ``(nv,)``.

        Raises
        ------
        ModelError
            If ``q`` or ``v`` does not have ``n`` entries.
        """
        q = np.asarray(q, dtype=float).reshape(-1)
        v = np.zeros(self.n) if v is None else np.asarray(v, dtype=float).reshape(-1)
        if q.shape != (self.n,) or v.shape != (self.n,):
            raise ModelError(
                f"minimal coordinates need {self.n} values ({', '.join(self.names)}); "
                f"got q with {q.size} and v with {v.size}"
            )
        q_pin, v_pin = self.to_pinocchio_function(q, v)
        return np.array(q_pin).reshape(-1), np.array(v_pin).reshape(-1)

    def from_pinocchio(self, q_pin: np.ndarray, v_pin: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Map Pinocchio's planar configuration and local velocity to minimal coordinates.

        Parameters
        ----------
        q_pin
            Pinocchio configuration, shape ``(nq,)``.
        v_pin
            Pinocchio velocity, shape ``(nv,)``; zeros if omitted.

        Returns
        -------
        tuple of numpy.ndarray
            ``(q, v)`` in the paper's coordinates, shapes ``(n,)`` each.
        """
        q_pin = np.asarray(q_pin, dtype=float).reshape(-1)
        v_pin = np.zeros(self.n) if v_pin is None else np.asarray(v_pin, dtype=float).reshape(-1)
        theta = float(np.arctan2(q_pin[3], q_pin[2]))
        cos_t, sin_t = np.cos(theta), np.sin(theta)
        rot = np.array([[cos_t, -sin_t], [sin_t, cos_t]])
        q = np.empty(self.n)
        q[0:2] = q_pin[0:2] + rot @ self._com_base
        q[2] = theta
        for idx_q, idx_v, kind in self._arm_layout:
            q[idx_v] = q_pin[idx_q] if kind == 1 else np.arctan2(q_pin[idx_q + 1], q_pin[idx_q])
        omega = v_pin[2]
        s_c = np.array([-self._com_base[1], self._com_base[0]])
        v = v_pin.copy()
        v[0:2] = rot @ (v_pin[0:2] + omega * s_c)
        return q, v

    def frame_position(self, frame_name: str) -> ca.Function:
        """Inertial position of a frame as a function of the minimal coordinates.

        Parameters
        ----------
        frame_name
            A frame of the servicer's model (e.g. its end effector).

        Returns
        -------
        casadi.Function
            ``(q) -> p[3]``.

        Raises
        ------
        ModelError
            If the frame does not exist (from the dynamics layer).
        """
        q = ca.SX.sym("q", self.n)
        placement = self.dynamics.frame_placement(frame_name)
        position = placement(self._q_to_pinocchio_sx(q))[0]
        return ca.Function(function_name("p", frame_name), [q], [position], ["q"], ["p"])
