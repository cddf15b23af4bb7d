"""From a space problem to an optimal control problem, full or reduced.

Full formulation
    States ``x = [q; v]`` in the paper's minimal coordinates (base CM
    position, base attitude, joints) with inertial velocities; controls the
    joint torques; ``x' = [v; a(q, v, tau)]`` with the base unactuated.

Reduced formulation
    No external force acts on a free-floating servicer, so its linear
    momentum ``p = M_bb v_b + M_br v_r`` (``b`` = base translation, ``r`` =
    attitude and joints) is constant, and the base translation is cyclic (the
    mass matrix does not depend on it).  On the invariant set ``p = p0`` the
    base velocity is ``v_b = M_bb^-1 (p0 - M_br v_r)`` and the rows ``r`` of
    the full dynamics close on themselves: the states are
    ``[theta, joints, omega, joint rates]`` only, four fewer for a planar
    base.  The base position is recovered afterwards from the system centre
    of mass, which moves uniformly (it stays put when ``p0 = 0``): nothing is
    approximated, so both formulations have the same optimum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import casadi as ca
import numpy as np

from ..errors import ProblemFileError
from .objectives import running_cost, terminal_cost
from .problem_file import PLANAR_BASE_POSE_KEYS, PLANAR_BASE_TWIST_KEYS, SpaceProblem

if TYPE_CHECKING:  # pragma: no cover
    from ..model.coordinates import PlanarCoordinates

__all__ = ["PlanarTranscription", "build_planar_ocp", "initial_full_state", "rest_to_rest_blend"]


def rest_to_rest_blend(t_s: np.ndarray, t0_s: float, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The smooth rest-to-rest profile of the initial guesses, and its rate.

    ``b(s) = 3 s^2 - 2 s^3`` with ``s = (t - t0) / duration`` goes from 0 to 1
    with zero slope at both ends, so a joint moved along ``q0 + b (qf - q0)``
    starts and ends at rest and never leaves the interval between ``q0`` and
    ``qf`` (which keeps the guess inside the bounds).

    Parameters
    ----------
    t_s
        Times, s, shape ``(N,)``.
    t0_s
        Start time, s.
    duration_s
        ``tf - t0``, s, > 0.

    Returns
    -------
    blend : numpy.ndarray
        ``b``, shape ``(N,)``.
    blend_rate : numpy.ndarray
        ``db/dt``, 1/s, shape ``(N,)``.
    """
    s = (t_s - t0_s) / duration_s
    return 3 * s**2 - 2 * s**3, (6 * s - 6 * s**2) / duration_s


@dataclass
class PlanarTranscription:
    """An optimal control problem built from a space problem.

    Attributes
    ----------
    ocp
        The :class:`ffspace.ocp.OptimalControlProblem`.
    formulation
        ``"full"`` or ``"reduced"``.
    to_full
        ``(t[N], x[N, nx]) -> (q[N, n], v[N, n])``: the minimal coordinates
        and inertial velocities of the whole servicer at the given states.
    guess
        ``t -> (x[N, nx], u[N, nu])``: the initial guess (joints move
        linearly from the initial to the final angles, base at rest).
    x0_full
        The full initial state ``[q0; v0]``.
    """

    ocp: object
    formulation: str
    to_full: Callable
    guess: Callable
    x0_full: np.ndarray


def initial_full_state(problem: SpaceProblem, coords: "PlanarCoordinates") -> tuple[np.ndarray, np.ndarray]:
    """The full initial state ``(q0, v0)`` of a planar problem.

    What the file leaves out of ``[initial]`` defaults to rest at the origin:
    base pose ``(0, 0, 0)``, base twist ``0``, joint rates ``0``.

    Parameters
    ----------
    problem
        The space problem (already bound to the servicer).
    coords
        The minimal coordinates.

    Returns
    -------
    tuple of numpy.ndarray
        ``q0`` and ``v0``, shape ``(n,)`` each.
    """
    joints = coords.names[3:]
    init = problem.initial
    pose = init.get("base_pose", {})
    twist = init.get("base_twist", {})
    rates = init.get("joint_rates", {})
    q0 = np.array([pose.get(k, 0.0) for k in PLANAR_BASE_POSE_KEYS] + [init["joints"][j] for j in joints])
    v0 = np.array([twist.get(k, 0.0) for k in PLANAR_BASE_TWIST_KEYS] + [rates.get(j, 0.0) for j in joints])
    return q0, v0


def _final_full(problem: SpaceProblem, coords: "PlanarCoordinates") -> np.ndarray:
    """Final ``[q; v]`` with NaN where free."""
    joints = coords.names[3:]
    fin = problem.final
    pose = fin.get("base_pose", {})
    twist = fin.get("base_twist", {})
    rates = fin.get("joint_rates", {})
    qf = [pose.get(k, math.nan) for k in PLANAR_BASE_POSE_KEYS] + [fin["joints"][j] for j in joints]
    vf = [twist.get(k, math.nan) for k in PLANAR_BASE_TWIST_KEYS] + [rates.get(j, math.nan) for j in joints]
    return np.array(qf + vf, dtype=float)


def _total_mass(coords: "PlanarCoordinates", m_at_q0: np.ndarray) -> float:
    """The servicer's mass, checked against the translation block of M.

    In the minimal coordinates (base *CM* position) that block is
    ``m_total * I`` at every configuration; the forward dynamics below rely
    on it, so it is checked here rather than assumed.
    """
    m_total = float(sum(inertia.mass for inertia in coords.servicer.model.inertias))
    rng = np.random.default_rng(0)
    for m_q in (m_at_q0, np.array(coords.mass_matrix(rng.uniform(-1, 1, coords.n)))):
        if not np.allclose(m_q[0:2, 0:2], m_total * np.eye(2), rtol=1e-10, atol=1e-9):
            raise ValueError("the translation block of the mass matrix is not m_total * I; "
                             "the minimal coordinates are not those of the base CM")
    return m_total


def _forward_dynamics(coords: "PlanarCoordinates", q: ca.SX, v: ca.SX, tau_arm: ca.SX,
                      m_total: float) -> ca.SX:
    """Free-floating forward dynamics with the translation block eliminated in closed form.

    With ``b`` the base translation (block ``m_total * I``) and ``r`` the rest,
    the translation rows give ``a_b = -(M_br a_r + nle_b) / m_total``, and
    the remaining rows ``(M_rr - M_rb M_br / m_total) a_r = tau_r - nle_r +
    M_rb nle_b / m_total``: an ``(n - 2)``-square solve instead of an
    ``n``-square one, which keeps the NLP's Hessian small.  Exactly the
    same accelerations as ``coords.forward_dynamics``.
    """
    m_q = coords.mass_matrix(q)
    nle = coords.nonlinear_effects(q, v)
    m_br = m_q[0:2, 2:]
    m_red = m_q[2:, 2:] - (m_br.T @ m_br) / m_total
    tau_r = ca.vertcat(0, tau_arm)  # base rotation unactuated
    a_r = ca.solve(m_red, tau_r - nle[2:] + m_br.T @ nle[0:2] / m_total)
    a_b = -(m_br @ a_r + nle[0:2]) / m_total
    return ca.vertcat(a_b, a_r)


def _planar_base_reaction(coords: "PlanarCoordinates", q: ca.SX, v: ca.SX, a: ca.SX) -> tuple:
    """Plane-normal reaction moments of the arm on the base, at the shoulder and about the base CM.

    When the arm is the base body's only child, the arm's wrench is the only
    one on the base body, so it is the base's Newton-Euler rate of momentum:
    the force is ``m_0`` times the base-CM acceleration ``a[0:2]`` (these are
    CM coordinates) and the moment about the base CM is ``I_0 a[2]`` (planar:
    no gyroscopic term).  The shoulder moment moves that wrench to the first
    arm joint.  This is the same quantity as ``coords.reaction_wrench`` (the
    RNEA joint force; the tests compare them) at a fraction of its expression
    size, which matters in the NLP Hessian.  Otherwise that function is used.
    """
    model = coords.servicer.model
    base_joint = 1
    children = [j for j in range(2, model.njoints) if model.parents[j] == base_joint]
    if len(children) != 1:
        w_shoulder, w_com = coords.reaction_wrench(q, v, a)
        return w_shoulder[5], w_com[5]
    inertia = model.inertias[base_joint]
    m_base = float(inertia.mass)
    i_base = float(inertia.inertia[2, 2])  # about the base body's CM, plane normal
    lever = np.asarray(inertia.lever[:2], dtype=float)
    shoulder_xy = np.asarray(model.jointPlacements[children[0]].translation[:2], dtype=float)
    d_base = ca.DM(shoulder_xy - lever)  # base CM -> shoulder, base axes
    cos_t, sin_t = ca.cos(q[2]), ca.sin(q[2])
    d_world = ca.vertcat(cos_t * d_base[0] - sin_t * d_base[1], sin_t * d_base[0] + cos_t * d_base[1])
    force = m_base * a[0:2]
    tau_com = i_base * a[2]
    tau_shoulder = tau_com - (d_world[0] * force[1] - d_world[1] * force[0])
    return tau_shoulder, tau_com


def build_planar_ocp(problem: SpaceProblem, coords: "PlanarCoordinates",
                     joint_names: tuple[str, ...],
                     position_limits: dict[str, tuple[float, float]] | None = None,
                     effort_limits: dict[str, float] | None = None,
                     formulation: str | None = None) -> PlanarTranscription:
    """Transcribe a planar space problem into an optimal control problem.

    Parameters
    ----------
    problem
        The space problem, bound to the servicer.
    coords
        The servicer's minimal coordinates.
    joint_names
        Arm joints, Pinocchio order.
    position_limits, effort_limits
        URDF limits, ``{joint: (lo, hi)}`` rad and ``{joint: max_abs}`` N m,
        used where the file gives no bound.
    formulation
        ``"full"`` or ``"reduced"``; default the problem's.

    Returns
    -------
    PlanarTranscription
        The OCP and the maps back to the servicer's coordinates.

    Raises
    ------
    ProblemFileError
        If the reduced formulation is asked for a problem that fixes the
        final base position (the reduced states do not contain it).
    """
    from ..ocp import OptimalControlProblem

    formulation = formulation or problem.solver.formulation
    n, n_arm = coords.n, coords.n_arm
    names = coords.names
    q0, v0 = initial_full_state(problem, coords)
    xf_full = _final_full(problem, coords)
    pos = problem.effective_position_bounds(joint_names, position_limits)
    tau_max = problem.effective_torque_bounds(joint_names, effort_limits)
    rate = problem.rate_bounds
    q_lb = np.array([-np.inf] * 3 + [pos[j][0] for j in joint_names])
    q_ub = np.array([np.inf] * 3 + [pos[j][1] for j in joint_names])
    v_ub = np.array([np.inf] * 3 + [rate.get(j, np.inf) for j in joint_names])
    u_ub = np.array([tau_max[j] for j in joint_names])

    m0 = np.array(coords.mass_matrix(q0))
    m_total = _total_mass(coords, m0)

    q_sym = ca.SX.sym("q", n)
    v_sym = ca.SX.sym("v", n)
    tau = ca.SX.sym("tau", n_arm)

    if formulation == "full":
        x = ca.vertcat(q_sym, v_sym)
        q_full, v_full = q_sym, v_sym
        state_names = [f"q:{c}" for c in names] + [f"v:{c}" for c in names]
        x_lb = np.concatenate([q_lb, -v_ub])
        x_ub = np.concatenate([q_ub, v_ub])
        x0 = np.concatenate([q0, v0])
        xf = xf_full
        keep = slice(0, n)
    elif formulation == "reduced":
        if not (np.isnan(xf_full[0:2]).all() and np.isnan(xf_full[n:n + 2]).all()):
            raise ProblemFileError(problem.path, "final.base_pose",
                                   "the reduced formulation leaves the base translation free at tf; "
                                   "use solver.formulation = 'full' to fix it")
        # Linear momentum at t0, conserved throughout.
        p0 = m_total * np.eye(2) @ v0[0:2] + m0[0:2, 2:] @ v0[2:]
        q_r = ca.SX.sym("q_r", n - 2)
        v_r = ca.SX.sym("v_r", n - 2)
        m_full = coords.mass_matrix(ca.vertcat(0, 0, q_r))
        v_b = (ca.DM(p0) - m_full[0:2, 2:] @ v_r) / m_total
        x = ca.vertcat(q_r, v_r)
        q_full = ca.vertcat(0, 0, q_r)  # base translation does not enter M, nle, reactions
        v_full = ca.vertcat(v_b, v_r)
        state_names = [f"q:{c}" for c in names[2:]] + [f"v:{c}" for c in names[2:]]
        x_lb = np.concatenate([q_lb[2:], -v_ub[2:]])
        x_ub = np.concatenate([q_ub[2:], v_ub[2:]])
        x0 = np.concatenate([q0[2:], v0[2:]])
        xf = np.concatenate([xf_full[2:n], xf_full[n + 2:]])
        keep = slice(2, n)
    else:
        from ..errors import ChoiceError

        raise ChoiceError("formulation", formulation, ["reduced", "full"])

    a_full = _forward_dynamics(coords, q_full, v_full, tau, m_total)
    tau_r, tau_r_com = _planar_base_reaction(coords, q_full, v_full, a_full)
    xdot = ca.vertcat(v_full[keep], a_full[keep])
    lagrange = running_cost(problem.objective, {
        "tau_r": tau_r, "tau_r_com": tau_r_com, "omega_base": v_full[2], "tau": tau,
    })
    f_dyn = ca.Function("space_dynamics", [x, tau], [xdot], ["x", "u"], ["xdot"])
    spec = problem.objective
    f_cost = ca.Function("space_cost", [x, tau], [ca.SX(lagrange)], ["x", "u"], ["L"]) \
        if spec.has_running_cost else None
    f_mayer = None
    if spec.has_terminal_cost:
        x_a = ca.SX.sym("x0", x.numel())
        x_b = ca.SX.sym("xf", x.numel())
        i_theta = 2 if formulation == "full" else 0
        f_mayer = ca.Function("space_terminal", [x_a, x_b],
                              [ca.SX(terminal_cost(spec, x_a[i_theta], x_b[i_theta]))])
    ocp = OptimalControlProblem(
        dynamics=f_dyn, states=state_names, controls=[f"tau:{j}" for j in joint_names],
        lagrange=f_cost, mayer=(None if f_mayer is None else
                                (lambda x0, t0, xf, tf, p: f_mayer(x0, xf))),
        x_lb=x_lb, x_ub=x_ub, u_lb=-u_ub, u_ub=u_ub,
        t0=problem.t0, tf=problem.tf, x0=x0, xf=xf, name=problem.objective.name,
    )

    if formulation == "full":
        def to_full(t, xs):
            xs = np.atleast_2d(xs)
            return xs[:, :n].copy(), xs[:, n:].copy()
    else:
        com = ca.Function("com_offset", [q_sym, v_sym],
                          [coords.dynamics.com(coords.to_pinocchio_function(q_sym, v_sym)[0])[0:2]])
        vb_fun = ca.Function("v_base", [q_r, v_r], [v_b])
        zero_v = np.zeros(n)
        c0 = np.array(com(q0, zero_v)).ravel()
        v_com = p0 / m_total

        def to_full(t, xs):
            xs = np.atleast_2d(xs)
            t = np.asarray(t, dtype=float).reshape(-1)
            n_s = xs.shape[0]
            q_r_s, v_r_s = xs[:, :n - 2], xs[:, n - 2:]
            q_rel = np.column_stack([np.zeros((n_s, 2)), q_r_s])
            # System CM moves uniformly; the base CM sits at CM - offset(q).
            offset = np.array(com.map(n_s)(q_rel.T, np.zeros((n, n_s)))).T
            c_t = c0[None, :] + (t - problem.t0)[:, None] * v_com[None, :]
            q_out = np.column_stack([c_t - offset, q_r_s])
            vb = np.array(vb_fun.map(n_s)(q_r_s.T, v_r_s.T)).T
            v_out = np.column_stack([vb, v_r_s])
            return q_out, v_out

    qa0 = q0[3:]
    qaf = np.array([problem.final["joints"][j] for j in joint_names])
    duration = problem.tf - problem.t0

    def guess(t):
        t = np.asarray(t, dtype=float).reshape(-1)
        blend, blend_dot = rest_to_rest_blend(t, problem.t0, duration)
        q_arm = qa0[None, :] + blend[:, None] * (qaf - qa0)[None, :]
        v_arm = blend_dot[:, None] * (qaf - qa0)[None, :]
        base_q = np.tile(q0[:3], (len(t), 1))
        base_v = np.zeros((len(t), 3))
        q_g = np.column_stack([base_q, q_arm])
        v_g = np.column_stack([base_v, v_arm])
        xs = np.column_stack([q_g[:, keep], v_g[:, keep]])
        return xs, np.zeros((len(t), n_arm))

    return PlanarTranscription(ocp=ocp, formulation=formulation, to_full=to_full, guess=guess,
                               x0_full=np.concatenate([q0, v0]))
