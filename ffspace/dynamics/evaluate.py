"""The dynamics of a servicer at one state, as plain arrays (what ``ffspace eval`` prints).

A planar base is evaluated in the paper's minimal coordinates
(:class:`~ffspace.dynamics.coordinates.PlanarCoordinates`), a spatial one in
Pinocchio's own.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ModelError

if TYPE_CHECKING:  # pragma: no cover
    from ..model import ServicerModel

__all__ = ["evaluate_state"]


def evaluate_state(servicer: ServicerModel, q: ArrayLike, v: ArrayLike | None = None,
                   tau: ArrayLike | None = None) -> dict[str, Any]:
    """Evaluate the dynamics of a servicer at one state.

    Parameters
    ----------
    servicer
        A loaded :class:`~ffspace.model.ServicerModel`.
    q, v
        Configuration and velocity: the paper's minimal coordinates for a
        planar base, Pinocchio's for a spatial one.  ``v`` defaults to zero.
    tau
        Arm joint torques, or None (then the reaction is that of the motion
        under zero joint torques).

    Returns
    -------
    dict
        ``coordinates``, ``M``, ``C``, ``nle``, ``ddq`` (only with ``tau``),
        ``reaction`` with ``shoulder`` and ``base_com`` force/moment.

    Raises
    ------
    ModelError
        If a vector has the wrong length (the message lists the coordinates).
    """
    from .coordinates import PlanarCoordinates
    from .symbolic import SymbolicDynamics

    dynamics = SymbolicDynamics(servicer.model)
    n_arm = servicer.n_arm
    if servicer.base_kind == "planar":
        coords = PlanarCoordinates(servicer, dynamics)
        names, nq, nv = list(coords.names), coords.n, coords.n
    else:
        coords = None
        names, nq, nv = list(servicer.q_names), servicer.nq, servicer.nv
    q = np.asarray(q, dtype=float)
    v = np.zeros(nv) if v is None else np.asarray(v, dtype=float)
    tau_arm = np.zeros(n_arm) if tau is None else np.asarray(tau, dtype=float)
    for label, vec, size, labels in (("q", q, nq, names),
                                     ("v", v, nv, names if coords else list(servicer.v_names)),
                                     ("tau", tau_arm, n_arm, list(servicer.arm_joint_names))):
        if vec.size != size:
            raise ModelError(
                f"{servicer.urdf_path}: --{label} needs {size} values ({', '.join(labels)}), "
                f"got {vec.size}"
            )
    if coords is not None:
        mass = np.array(coords.mass_matrix(q))
        coriolis = np.array(coords.coriolis_matrix(q, v))
        nle = np.array(coords.nonlinear_effects(q, v)).reshape(-1)
        ddq = np.array(coords.forward_dynamics(q, v, tau_arm)).reshape(-1)
        w_shoulder, w_com = coords.reaction_wrench(q, v, ddq)
    else:
        norm = np.linalg.norm(q[3:7])
        if abs(norm - 1.0) > 1e-6:
            raise ModelError(f"--q: the base quaternion (qx, qy, qz, qw) has norm {norm:.6g}, not 1")
        mass = np.array(dynamics.mass_matrix(q))
        coriolis = np.array(dynamics.coriolis_matrix(q, v))
        nle = np.array(dynamics.nonlinear_effects(q, v)).reshape(-1)
        tau_full = np.concatenate([np.zeros(6), tau_arm])
        ddq = np.array(dynamics.forward_dynamics(q, v, tau_full)).reshape(-1)
        w_shoulder, w_com = dynamics.reaction_wrench(q, v, ddq)
    w_shoulder = np.array(w_shoulder).reshape(-1)
    w_com = np.array(w_com).reshape(-1)
    result = {
        "coordinates": names,
        "M": mass,
        "C": coriolis,
        "nle": nle,
        "reaction": {
            "frame": "base body axes; wrench the arm exerts on the base",
            "shoulder": {"force": w_shoulder[:3], "moment": w_shoulder[3:]},
            "base_com": {"force": w_com[:3], "moment": w_com[3:]},
        },
    }
    if tau is not None:
        result["ddq"] = ddq
    return result
