"""The non-optimal baseline: a closed-loop transpose-Jacobian PD controller.

The paper's Figures 6-7 compare the optimal motion with a "closed-loop
transpose Jacobian non-optimal feedback controller".  When the problem gives
final joint angles, ours drives the end effector to the position they put it
at, measured in the base frame (so that, once settled, the arm is in the same
final configuration as the optimal motion's, whatever the base did)::

    e      = p_target_base - p_ee_base(q_arm)             (m, base axes)
    tau    = sat( J_arm(q_arm)^T (kp e - kd J_arm(q_arm) q_arm_dot) )

``J_arm`` is the Jacobian of the end-effector position in the base frame with
respect to the joint angles, and ``sat`` clips each torque to the problem's
box bound.  When the problem gives an end-effector ``[target]`` instead (an
inertial position), the same law runs on the inertial position error, with
``J_arm`` the Jacobian of the inertial end-effector position with respect to
the joint angles at the current base pose: the arm, not the base, is what the
controller moves, so the base's reaction is what it leaves uncorrected.

The closed loop runs on the same free-floating dynamics as the optimiser
(:attr:`PlanarCoordinates.forward_dynamics`: base unactuated), from the same
initial state, integrated by CVODES (Adams, error-controlled, step capped at
tf/400 for the saturation's corners).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .motion import PlanarMotion, evaluate_motion

if TYPE_CHECKING:  # pragma: no cover
    from ..dynamics.coordinates import PlanarCoordinates

__all__ = ["BaselineResult", "simulate_transpose_jacobian"]


@dataclass
class BaselineResult:
    """The baseline's closed-loop motion.

    Attributes
    ----------
    motion
        The sampled motion (label ``"baseline"``).
    kp, kd
        The gains used, N/m and N s/m.
    ee_error
        End-effector position error norm at every sample, m.
    settle_time
        First time after which the error stays below ``settle_tolerance``
        until the end of the simulation, s; ``None`` if it never settles.
    settle_tolerance
        m.
    settle_time_extended
        The settle time found by running the same closed loop on past
        ``tf`` (up to ``settle_horizon``) when it has not settled by ``tf``;
        ``None`` if it does not settle within that either.
    """

    motion: PlanarMotion
    kp: float
    kd: float
    ee_error: np.ndarray
    settle_time: float | None
    settle_tolerance: float
    settle_time_extended: float | None = None

    @property
    def settled(self) -> bool:
        """Whether the end effector settled within the simulated horizon."""
        return self.settle_time is not None


def _closed_loop(coords: "PlanarCoordinates", ee_frame: str, q_arm_target: np.ndarray | None,
                 p_target_world: np.ndarray | None, tau_max: np.ndarray, kp: float, kd: float):
    """CasADi functions ``x -> xdot`` and ``x -> (tau, error)`` of the closed loop."""
    n, n_arm = coords.n, coords.n_arm
    q = ca.SX.sym("q", n)
    v = ca.SX.sym("v", n)
    q_arm = q[3:]
    position = coords.frame_position(ee_frame)
    if p_target_world is None:
        # End effector in the base frame: the minimal coordinates with the base
        # CM at the origin and zero attitude.
        p_rel = position(ca.vertcat(0, 0, 0, q_arm))[0:2]
        p_target = ca.substitute(p_rel, q_arm, ca.DM(q_arm_target))
    else:
        p_rel = position(q)[0:2]
        p_target = ca.DM(p_target_world)
    jac = ca.jacobian(p_rel, q_arm)
    error = p_target - p_rel
    tau_pd = jac.T @ (kp * error - kd * (jac @ v[3:]))
    tau = ca.fmin(ca.fmax(tau_pd, -ca.DM(tau_max)), ca.DM(tau_max))
    a = coords.forward_dynamics(q, v, tau)
    x = ca.vertcat(q, v)
    xdot = ca.Function("baseline_xdot", [x], [ca.vertcat(v, a)])
    law = ca.Function("baseline_law", [x], [tau, ca.norm_2(error)])
    assert tau.numel() == n_arm
    return xdot, law


def simulate_transpose_jacobian(coords: "PlanarCoordinates", ee_frame: str, q0: np.ndarray,
                                v0: np.ndarray, q_arm_target: np.ndarray | None, tau_max: np.ndarray,
                                t0: float, tf: float, kp: float = 20.0, kd: float = 40.0,
                                settle_tolerance: float = 0.01, n_samples: int = 2001,
                                settle_horizon: float | None = None,
                                p_target_world: np.ndarray | None = None) -> BaselineResult:
    """Simulate the transpose-Jacobian PD baseline on the free-floating dynamics.

    Parameters
    ----------
    coords
        The servicer's minimal coordinates.
    ee_frame
        End-effector frame.
    q0, v0
        Initial minimal coordinates and inertial velocities.
    q_arm_target
        Joint angles whose end-effector position (base frame) is the target;
        ``None`` when ``p_target_world`` is given.
    tau_max
        Torque bound per joint, N m; the PD torque is clipped to it.
    t0, tf
        Simulated horizon, s.
    kp, kd
        Cartesian stiffness (N/m) and damping (N s/m).
    settle_tolerance
        End-effector error below which it counts as settled, m.
    n_samples
        Uniform samples of the output.
    settle_horizon
        If the end effector has not settled by ``tf``, run on to this time
        to find when it does (``settle_time_extended``); ``None`` skips it.
    p_target_world
        Inertial ``(x, y)`` end-effector target, m, used instead of
        ``q_arm_target`` (a problem's ``[target]``).

    Returns
    -------
    BaselineResult
        The closed-loop motion and its settling.

    Raises
    ------
    ValueError
        If neither target (or both) is given, or a target is not finite: a NaN
        error would never exceed the settle tolerance and pass as "settled".
    """
    if (q_arm_target is None) == (p_target_world is None):
        raise ValueError("the baseline needs exactly one target: final joint angles or an inertial "
                         "end-effector position")
    target = np.asarray(q_arm_target if p_target_world is None else p_target_world, float)
    if not np.all(np.isfinite(target)):
        raise ValueError(f"the baseline's target must be finite, got {target.tolist()} (final joint "
                         "angles left free need an end-effector [target])")
    xdot, law = _closed_loop(coords, ee_frame, None if q_arm_target is None else target,
                             None if p_target_world is None else target,
                             np.asarray(tau_max, float), float(kp), float(kd))
    x0 = np.concatenate([np.asarray(q0, float), np.asarray(v0, float)])
    t, x, tau, ee_error = _simulate(xdot, law, x0, t0, tf, n_samples)
    n = coords.n
    motion = evaluate_motion(coords, ee_frame, t, x[:, :n], x[:, n:], tau, label="baseline")
    settle = _settle_time(t, ee_error, settle_tolerance)
    extended = settle
    if settle is None and settle_horizon is not None and settle_horizon > tf:
        n_ext = int(np.ceil(n_samples * (settle_horizon - t0) / (tf - t0)))
        t_e, _x, _tau, err_e = _simulate(xdot, law, x0, t0, settle_horizon, min(n_ext, 8001))
        extended = _settle_time(t_e, err_e, settle_tolerance)
    motion.info.update({"kp": kp, "kd": kd, "settle_time": settle, "final_ee_error": float(ee_error[-1])})
    return BaselineResult(motion=motion, kp=float(kp), kd=float(kd), ee_error=ee_error,
                          settle_time=settle, settle_tolerance=float(settle_tolerance),
                          settle_time_extended=extended)


def _simulate(xdot, law, x0, t0, t1, n_samples):
    t = np.linspace(t0, t1, n_samples)
    x_sym = ca.SX.sym("x", xdot.numel_in(0))
    # The saturation makes the right-hand side only piecewise smooth; a
    # capped step keeps the corners resolved.  (CVODES, Adams: the closed loop
    # is not stiff; a Python right-hand side under SciPy took 0.3 s here.)
    opts = {"abstol": 1e-11, "reltol": 1e-9, "max_step_size": (t1 - t0) / 400, "max_num_steps": 200000,
            "linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"}
    sim = ca.integrator("baseline_sim", "cvodes", {"x": x_sym, "ode": xdot(x_sym)}, float(t0), t[1:], opts)
    try:
        xs = np.asarray(sim(x0=x0)["xf"], dtype=float)
    except RuntimeError as exc:  # pragma: no cover - the closed loop is smooth enough
        raise RuntimeError(f"baseline simulation failed: {exc}") from None
    x = np.vstack([x0, xs.T])
    tau_err = law.map(len(t))(x.T)
    return t, x, np.array(tau_err[0]).T, np.array(tau_err[1]).ravel()


def _settle_time(t, ee_error, tolerance):
    above = np.flatnonzero(ee_error >= tolerance)
    if above.size == 0:
        return float(t[0])
    if above[-1] == len(t) - 1:
        return None
    return float(t[above[-1] + 1])
