"""Physical invariants of a :class:`~ffspace.dynamics.SymbolicDynamics`.

These checks need no reference implementation: a correct model of a free-floating
system must satisfy them whatever the numbers are.

* ``M`` is symmetric and positive definite;
* ``dM/dt - 2 C`` is skew-symmetric, with ``dM/dt`` by a finite difference of ``M``
  along ``integrate(q, +-h v)`` (Richardson-extrapolated), not from the symbolic graph;
* the total linear and angular momentum stay constant along a free motion driven by
  joint torques only (base unactuated), simulated with RK4 on ``(q, v)``;
* the reaction wrench equals the rate of change of the base body's own momentum
  (Newton-Euler on the base), pointwise with Pinocchio's numeric base acceleration and
  along the simulated motion by finite differences of the base momentum.  This is an
  independent check of the wrench's sign and reference point.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import pinocchio as pin

from ..errors import ModelError
from ._result import CheckResult, compare
from ._sampling import random_states

if TYPE_CHECKING:
    from ..dynamics import SymbolicDynamics

__all__ = ["check_invariants"]

_FLOATING = ("JointModelFreeFlyer", "JointModelPlanar")


def _free_directions(model) -> list[int]:
    """Rows of a 6-vector (in joint 1's frame) along which joint 1 transmits no force."""
    kind = model.joints[1].shortname()
    if kind == "JointModelFreeFlyer":
        return [0, 1, 2, 3, 4, 5]
    if kind == "JointModelPlanar":
        return [0, 1, 5]
    raise ModelError(
        f"check_invariants needs a floating base as joint 1 ({' or '.join(_FLOATING)}); "
        f"joint {model.names[1]!r} is a {kind}"
    )


def _base_entries(model) -> slice:
    return slice(model.joints[1].idx_v, model.joints[1].idx_v + model.joints[1].nv)


def _configuration_rate(dynamics) -> ca.Function:
    """``(q, v) -> dq/dt``: the derivative of ``integrate(q, eps v)`` at ``eps = 0``."""
    q = ca.SX.sym("q", dynamics.nq)
    v = ca.SX.sym("v", dynamics.nv)
    eps = ca.SX.sym("eps")
    rate = ca.substitute(ca.jacobian(dynamics.integrate(q, eps * v), eps), eps, 0)
    return ca.Function("configuration_rate", [q, v], [rate])


def _simulate(dynamics, q0, v0, torque, dt, steps):
    """RK4 on ``x = (q, v)``; ``torque(t)`` gives tau (nv); returns q, v at every step."""
    nq, nv = dynamics.nq, dynamics.nv
    rate = _configuration_rate(dynamics)
    fd = dynamics.forward_dynamics
    x = ca.MX.sym("x", nq + nv)
    u = ca.MX.sym("u", 3 * nv)  # tau at t, t + dt/2, t + dt

    def f(x_, tau_):
        q_, v_ = x_[:nq], x_[nq:]
        return ca.vertcat(rate(q_, v_), fd(q_, v_, tau_))

    tau0, tau_mid, tau1 = u[:nv], u[nv : 2 * nv], u[2 * nv :]
    k1 = f(x, tau0)
    k2 = f(x + dt / 2 * k1, tau_mid)
    k3 = f(x + dt / 2 * k2, tau_mid)
    k4 = f(x + dt * k3, tau1)
    step = ca.Function("rk4", [x, u], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    times = dt * np.arange(steps)
    U = np.hstack([np.concatenate([torque(t), torque(t + dt / 2), torque(t + dt)])[:, None] for t in times])
    X = np.asarray(step.mapaccum("simulate", steps)(np.concatenate([q0, v0]), U))
    X = np.hstack([np.concatenate([q0, v0])[:, None], X])
    return X[:nq, :], X[nq:, :], dt * np.arange(steps + 1)


def _smooth_torque(model, dynamics, q0, rng, duration):
    """Joint torques as sums of three sines, base zero.

    Each joint's amplitude is its effective inertia ``1 / (M^-1)_jj`` (what it feels with
    every other joint free) times 0.5 rad/s^2, so light wrists do not spin up.
    """
    nv = model.nv
    base = _base_entries(model)
    scale = 0.5 / np.diag(np.linalg.inv(np.asarray(dynamics.mass_matrix(q0))))
    scale[base] = 0.0
    amplitude = rng.uniform(-1.0, 1.0, (nv, 3)) * scale[:, None]
    omega = 2 * np.pi * np.array([1.0, 2.0, 3.0]) / duration
    phase = rng.uniform(0.0, 2 * np.pi, (nv, 3))
    return lambda t: np.sum(amplitude * np.sin(omega * t + phase), axis=1)


def _world_wrench(model, data, q, w_base_com) -> np.ndarray:
    """A wrench in base axes, moment about the base CM, as world axes about the world origin."""
    pin.forwardKinematics(model, data, q)
    oM1 = data.oMi[1]
    R, p = oM1.rotation, oM1.translation
    c = np.asarray(model.inertias[1].lever, dtype=float)
    force_world = R @ w_base_com[:3]
    moment_world = R @ w_base_com[3:] + np.cross(p + R @ c, force_world)
    return np.concatenate([force_world, moment_world])


def _in_joint1_parent(model, h_world) -> np.ndarray:
    """A world wrench expressed in the frame joint 1 moves in (its parent frame after placement)."""
    return model.jointPlacements[1].actInv(pin.Force(h_world)).vector


def check_invariants(
    model: pin.Model,
    dynamics: SymbolicDynamics | None = None,
    samples: int = 10,
    seed: int = 0,
    duration: float = 2.0,
    dt: float = 1e-3,
) -> list[CheckResult]:
    """Check the physical invariants of a free-floating model's dynamics.

    Parameters
    ----------
    model
        The Pinocchio model: joint 1 a free flyer or planar joint (the base), gravity
        zero, at least one joint below the base.
    dynamics
        Its :class:`~ffspace.dynamics.SymbolicDynamics`; built with the default backend
        (``"own"``) if omitted.
    samples
        Number of random states for the pointwise checks.
    seed
        Random seed (states, initial velocity and torque profile).
    duration, dt
        Length and RK4 step of the simulated free motion, s.

    Returns
    -------
    list of CheckResult
        ``mass_matrix_symmetric``, ``mass_matrix_positive_definite`` (its error is the
        most negative eigenvalue, if any), ``coriolis_skew``, ``momentum_conservation``
        (the components joint 1 leaves free), ``reaction_wrench_newton_euler`` and
        ``reaction_wrench_momentum_rate``.

    Raises
    ------
    ModelError
        If joint 1 is not a floating joint, nothing hangs below it, or gravity is not zero.
    """
    free = _free_directions(model)
    if not any(model.parents[j] == 1 for j in range(2, model.njoints)):
        raise ModelError("check_invariants needs an arm: no joint has joint 1 (the base) as parent")
    if np.any(np.asarray(model.gravity.vector) != 0.0):
        raise ModelError(
            "check_invariants needs zero gravity (momentum is only conserved in free fall); "
            "set model.gravity to zero"
        )
    if dynamics is None:
        from ..dynamics import SymbolicDynamics

        dynamics = SymbolicDynamics(model)
    data = model.createData()
    base = _base_entries(model)
    states = random_states(model, samples, seed)
    results: list[CheckResult] = []

    # -- M symmetric positive definite; dM/dt - 2C skew ------------------------------
    sym_pairs, skew_pairs = [], []
    worst_eig, worst_eig_rel = 0.0, 0.0
    definite = True
    M_fn, C_fn, integrate = dynamics.mass_matrix, dynamics.coriolis_matrix, dynamics.integrate

    def M_along(q, v, h):
        return np.asarray(M_fn(integrate(q, h * v)))

    for q, v, _, _ in states:
        M = np.asarray(M_fn(q))
        sym_pairs.append((M, M.T))
        eig = np.linalg.eigvalsh(0.5 * (M + M.T))
        definite = definite and eig[0] > 0.0
        worst_eig = max(worst_eig, -eig[0])
        worst_eig_rel = max(worst_eig_rel, -eig[0] / max(1.0, abs(eig[-1])))
        h = 1e-3 / max(1.0, float(np.max(np.abs(v))))
        d_h = (M_along(q, v, h) - M_along(q, v, -h)) / (2 * h)
        d_h2 = (M_along(q, v, h / 2) - M_along(q, v, -h / 2)) / h
        Mdot = (4 * d_h2 - d_h) / 3
        S = Mdot - 2 * np.asarray(C_fn(q, v))
        skew_pairs.append((S + S.T, np.zeros_like(S), np.max(np.abs(Mdot))))
    results.append(compare("mass_matrix_symmetric", sym_pairs, 1e-12))
    results.append(
        CheckResult("mass_matrix_positive_definite", worst_eig, worst_eig_rel, 0.0, bool(definite))
    )
    results.append(compare("coriolis_skew", skew_pairs, 1e-7))

    # -- Newton-Euler on the base body, pointwise -------------------------------------
    ne_pairs = []
    inertia_base = model.inertias[1]
    c_base = np.asarray(inertia_base.lever, dtype=float)
    for q, v, _, tau in states:
        tau = tau.copy()
        tau[base] = 0.0
        a = np.asarray(dynamics.forward_dynamics(q, v, tau)).reshape(-1)
        _, w_base_com = dynamics.reaction_wrench(q, v, a)
        w = np.asarray(w_base_com).reshape(-1)
        w_origin = np.concatenate([w[:3], w[3:] + np.cross(c_base, w[:3])])
        pin.forwardKinematics(model, data, q, v, a)
        v1, a1 = data.v[1], data.a[1]
        rate = (inertia_base * a1).vector + v1.cross(inertia_base * v1).vector
        ne_pairs.append((w_origin[free], rate[free]))
    results.append(compare("reaction_wrench_newton_euler", ne_pairs, 1e-10))

    # -- a free motion: momentum conservation, base momentum rate = reaction wrench ----
    rng = np.random.default_rng(seed + 7)
    q0 = states[0][0]
    v0 = 0.1 * rng.standard_normal(model.nv)
    torque = _smooth_torque(model, dynamics, q0, rng, duration)
    steps = int(round(duration / dt))
    Q, V, times = _simulate(dynamics, q0, v0, torque, dt, steps)
    H = np.asarray(dynamics.momentum.map(steps + 1)(Q, V))
    H_free = np.array([_in_joint1_parent(model, H[:, k])[free] for k in range(steps + 1)])
    results.append(
        compare("momentum_conservation", [(H_free[k], H_free[0]) for k in range(steps + 1)], 1e-8)
    )

    def base_momentum(k):
        pin.forwardKinematics(model, data, Q[:, k], V[:, k])
        return data.oMi[1].act(inertia_base * data.v[1]).vector

    rate_pairs = []
    for k in np.linspace(2, steps - 2, 11).astype(int):
        hb = [base_momentum(k + d) for d in (-2, -1, 1, 2)]
        rate_fd = (hb[0] - 8 * hb[1] + 8 * hb[2] - hb[3]) / (12 * dt)
        q, v = Q[:, k], V[:, k]
        a = np.asarray(dynamics.forward_dynamics(q, v, torque(times[k]))).reshape(-1)
        _, w_base_com = dynamics.reaction_wrench(q, v, a)
        w_world = _world_wrench(model, data, q, np.asarray(w_base_com).reshape(-1))
        rate_pairs.append(
            (_in_joint1_parent(model, w_world)[free], _in_joint1_parent(model, rate_fd)[free])
        )
    results.append(compare("reaction_wrench_momentum_rate", rate_pairs, 1e-6))
    return results
