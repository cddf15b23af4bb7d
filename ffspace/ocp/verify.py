"""Independent check of a solution by re-simulation.

The dynamics are integrated from the solution's ``x(t0)`` under the
*interpolated* controls, one mesh interval at a time so that the integrator
never steps across a control discontinuity, while the state carries over.
The integrator is SUNDIALS CVODES through CasADi (variable-order BDF with
error control, the control polynomial compiled into the right-hand side) by
default, or SciPy's ``DOP853`` (an explicit Runge–Kutta method of order 8 with
error control; about ten times slower, a Python call per evaluation).  A
CVODES miss of the state tolerance is re-run with DOP853, whose verdict stands:
on a badly conditioned arm CVODES missed its own tolerances by orders of
magnitude (TIAGo's arm: 2.3e-4 against 1.1e-6).  The
simulated states are compared with the solution's state polynomial on a dense
sampling; path constraints and box bounds are evaluated on the same sampling,
boundary conditions at the end points.  Nothing here reuses the collocation
equations, so a transcription error shows up as a mismatch.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..errors import ChoiceError, ProblemDefinitionError
from ._violation import relative_violation
from .nodes import barycentric_weights, gauss_matrices
from .problem import OptimalControlProblem
from .solution import Solution, Verification, tolerance_shortfall

__all__ = ["VerifyOptions", "verify_solution"]


@dataclass(frozen=True)
class VerifyOptions:
    """Tolerances of :func:`verify_solution`.

    Parameters
    ----------
    state_tol
        Max accepted ``|x_sim - x| / max(1, max_t |x_i|)`` (per state) along the trajectory.
    path_tol
        Max accepted path/box violation relative to ``max(1, |bound|)``.
    boundary_tol
        Max accepted boundary violation relative to ``max(1, |bound|)``.
    rtol, atol
        Integrator tolerances.
    samples_per_interval
        Dense samples per mesh interval (at least 2 LG-degrees' worth are used).
    integrator
        ``"cvodes"`` (default) or ``"dop853"``.
    """

    state_tol: float = 1e-5
    path_tol: float = 1e-5
    boundary_tol: float = 1e-6
    rtol: float = 1e-10
    atol: float = 1e-11
    samples_per_interval: int = 25
    integrator: str = "cvodes"

    def __post_init__(self) -> None:
        """Check the integrator name."""
        if self.integrator not in INTEGRATORS:
            raise ChoiceError("VerifyOptions.integrator", self.integrator, list(INTEGRATORS))


#: Choices of :attr:`VerifyOptions.integrator`.
INTEGRATORS = ("cvodes", "dop853")


@functools.lru_cache(maxsize=32)
def _lagrange_basis(n: int) -> ca.Function:
    """``s -> ell[n]``: the Lagrange polynomials through the ``n`` LG points at ``tau = 2 s - 1``.

    In product form (no division by ``tau - tau_j``: finite at the LG points themselves).
    Built once per degree: written out term by term it is most of the cost of setting up
    an integrator (about 6 ms for 10 points).
    """
    s = ca.SX.sym("s")
    tau_lg = gauss_matrices(n).tau
    tau = 2 * s - 1
    ells = []
    for i in range(n):
        ell: Any = 1
        for j in range(n):
            if j != i:
                ell = ell * (tau - tau_lg[j]) / (tau_lg[i] - tau_lg[j])
        ells.append(ell)
    return ca.Function(f"lagrange_lg{n}", [s], [ca.vertcat(*ells)])


class _CvodesIntervals:
    """One CVODES integrator per LG degree, the control interpolant inside its right-hand side.

    On an interval ``[a, b]`` with ``n`` LG points the integrator's parameters
    are the interval ends, the ``nu x n`` LG controls and the static
    parameters; the control is the Lagrange polynomial through the LG points
    (the product form, exact in exact arithmetic), clipped to its bounds, as
    :meth:`Solution.u` evaluates it.  The output grid is normalised to
    ``[0, 1]`` and the time scaled, so one integrator serves every interval.
    """

    def __init__(self, problem: OptimalControlProblem, n_out: int, rtol: float, atol: float) -> None:
        self.pr = problem
        self.n_out = n_out
        # a trajectory that blows up is reported by its error, not by a
        # warning per failed step and per evaluation (hundreds of lines)
        self.opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 100000,
                     "show_eval_warnings": False, "disable_internal_warnings": True}
        self._cache: dict[int, ca.Function] = {}

    def _integrator(self, n: int) -> ca.Function:
        if n not in self._cache:
            pr = self.pr
            sym: Any = ca.SX if pr.f_dynamics.is_a("SXFunction") else ca.MX
            x = sym.sym("x", pr.nx)
            s = sym.sym("s")  # normalised time on the interval, [0, 1]
            a, b = sym.sym("a"), sym.sym("b")
            U = sym.sym("U", pr.nu, n)
            p = sym.sym("p", pr.np)
            u: Any = ca.mtimes(U, _lagrange_basis(n)(s))
            u = ca.fmin(ca.fmax(u, ca.DM(pr.u_lb)), ca.DM(pr.u_ub)) if pr.nu else u
            t = a + (b - a) * s
            ode = (b - a) * pr.f_dynamics(x, u, p, t)
            dae = {"x": x, "t": s, "p": ca.vertcat(a, b, ca.vec(U), p), "ode": ode}
            grid = np.linspace(0.0, 1.0, self.n_out)
            self._cache[n] = ca.integrator(f"verify_{n}", "cvodes", dae, 0.0, grid[1:], self.opts)
        return self._cache[n]

    def run(self, x0: np.ndarray, a: float, b: float, U_k: np.ndarray, p: np.ndarray) -> np.ndarray:
        """States at ``n_out`` uniform times of ``[a, b]`` (``(n_out, nx)``)."""
        F = self._integrator(U_k.shape[1])
        res = F(x0=x0, p=np.concatenate(([a, b], U_k.ravel(order="F"), p)))
        xs = np.asarray(res["xf"], dtype=float)
        return np.vstack([x0, xs.T])


def _interval_rhs(f: ca.Function, tau_lg: np.ndarray, U_k: np.ndarray, p: np.ndarray, a: float, b: float,
                  u_lb: np.ndarray, u_ub: np.ndarray) -> Callable[[float, np.ndarray], np.ndarray]:
    """Right-hand side on one interval with the control polynomial evaluated in numpy.

    This is the same interpolant as :meth:`Solution.u` (Lagrange through the LG
    points, clipped to the bounds), written out for speed: the integrator calls it
    thousands of times.
    """
    bw = barycentric_weights(tau_lg)
    scale = 2.0 / (b - a)
    fn = f.wrap() if hasattr(f, "wrap") else f
    p_dm = ca.DM(p)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        tau = (t - a) * scale - 1.0
        d = tau - tau_lg
        hit = np.flatnonzero(np.abs(d) < 1e-14)
        if hit.size:
            u = U_k[:, hit[0]]
        else:
            wts = bw / d
            u = U_k @ wts / wts.sum()
        u = np.minimum(np.maximum(u, u_lb), u_ub)
        return np.asarray(fn(y, u, p_dm, t)).ravel()

    return rhs


def _simulate(sol: Solution, opt: VerifyOptions, integrator: str,
              x0: np.ndarray | None = None, restart: bool = False) -> tuple[bool, np.ndarray, np.ndarray | None]:
    """Integrate the dynamics under the solution's interpolated controls, interval by interval.

    From ``x0`` (default the solution's ``x(t0)``); with ``restart``, each interval from the
    solution's own state at its start instead of the simulated one.  Returns ``(ok, t, x_sim)``:
    ``ok`` False when the integrator gave up or left the finite numbers (then ``t`` is a uniform
    grid and ``x_sim`` None).
    """
    pr = sol.problem
    f = pr.f_dynamics
    p = sol.p
    T = sol.tf - sol.t0
    breaks = sol.t0 + T * sol.mesh.breaks
    x = np.asarray(sol.x(sol.t0) if x0 is None else x0, dtype=float).ravel()
    t_all, xs_all = [], []
    u_off = 0
    n_eval = max(opt.samples_per_interval, 2 * max(sol.mesh.degrees))
    cvodes = _CvodesIntervals(pr, n_eval, opt.rtol, opt.atol) if integrator == "cvodes" else None
    for k in range(sol.mesh.intervals):
        a, b = breaks[k], breaks[k + 1]
        if restart:
            x = np.asarray(sol.x(a), dtype=float).ravel()
        g = gauss_matrices(sol.mesh.degrees[k])
        U_k = sol.nodes.U[:, u_off:u_off + g.n]
        u_off += g.n
        t_eval = np.linspace(a, b, n_eval)
        if cvodes is not None:
            try:
                xs = cvodes.run(x, a, b, U_k, p)
            except RuntimeError:  # CVODES gave up (e.g. a finite-time blow-up)
                return False, np.linspace(sol.t0, sol.tf, 200), None
            if not np.all(np.isfinite(xs)):
                return False, np.linspace(sol.t0, sol.tf, 200), None
        else:
            from scipy.integrate import solve_ivp  # slow to import; CVODES is the default

            rhs = _interval_rhs(f, g.tau, U_k, p, a, b, pr.u_lb, pr.u_ub)
            res = solve_ivp(rhs, (a, b), x, method="DOP853", t_eval=t_eval, rtol=opt.rtol, atol=opt.atol)
            if not res.success or res.y.shape[1] != t_eval.size:
                return False, np.linspace(sol.t0, sol.tf, 200), None
            xs = res.y.T
        t_all.append(t_eval)
        xs_all.append(xs)
        x = xs[-1]
    return True, np.concatenate(t_all), np.vstack(xs_all)


def _relative_errors(sol: Solution, t: np.ndarray, x_sim: np.ndarray) -> np.ndarray:
    """``|x_sim - x| / max(1, max_t |x_i|)`` at the times ``t`` (one row per time)."""
    x_int = sol.x(t)
    scale = np.maximum(1.0, np.max(np.abs(x_int), axis=0))
    return np.asarray(np.abs(x_sim - x_int) / scale, dtype=float)


def _state_errors(sol: Solution, run: tuple[bool, np.ndarray, np.ndarray | None]
                  ) -> tuple[float, float, tuple[float | None, str | None]]:
    """Largest and final relative state error of a re-simulation, and where the largest is."""
    ok, t, x_sim = run
    if not ok or x_sim is None:
        return math.inf, math.inf, (None, None)
    err = _relative_errors(sol, t, x_sim)
    i_worst, j_worst = np.unravel_index(int(err.argmax()), err.shape)
    return float(err.max()), float(err[-1].max()), (float(t[i_worst]), sol.problem.state_names[j_worst])


def _interval_errors(sol: Solution, run: tuple[bool, np.ndarray, np.ndarray | None]) -> np.ndarray | None:
    """Per mesh interval, the largest relative state error of a restarted re-simulation (None if it failed)."""
    ok, t, x_sim = run
    if not ok or x_sim is None:
        return None
    # _simulate samples every interval at the same number of times
    per_interval = _relative_errors(sol, t, x_sim).max(axis=1).reshape(sol.mesh.intervals, -1).max(axis=1)
    return per_interval if np.all(np.isfinite(per_interval)) else None


def verify_solution(sol: Solution, options: VerifyOptions | None = None,
                    x0: ArrayLike | None = None) -> Verification:
    """Re-simulate a solution and measure its mismatch and violations.

    Parameters
    ----------
    sol
        A solution from :func:`ffspace.ocp.solve`.
    options
        Tolerances; defaults of :class:`VerifyOptions`.
    x0
        The state to start the re-simulation from, default the solution's ``x(t0)``: a phase
        of a multi-phase problem starts from the re-simulated end of the phase before it
        through their linkage (:func:`ffspace.ocp.solve_phases`).

    Returns
    -------
    Verification
    """
    opt = options or VerifyOptions()
    pr = sol.problem
    integrator = "CVODES (CasADi)" if opt.integrator == "cvodes" else "scipy DOP853"
    notes: list[str] = []
    start = None if x0 is None else np.asarray(x0, dtype=float).ravel()
    if start is not None and start.size != pr.nx:
        raise ProblemDefinitionError(f"verify_solution: x0 has {start.size} values, the problem {pr.nx} states")
    run = _simulate(sol, opt, opt.integrator, start)
    errors = _state_errors(sol, run)
    if opt.integrator == "cvodes" and math.isfinite(errors[0]) and errors[0] > opt.state_tol:
        # CVODES can miss its own tolerances by orders of magnitude on a badly conditioned arm
        # (TIAGo, cond(M) ~ 1e8: 2.3e-4 at rtol 1e-10, 2.7e-5 at 1e-12, against 1.1e-6 from
        # DOP853 and 1.5e-6 from numeric Pinocchio): a miss is confirmed by the explicit
        # integrator, whose verdict stands
        confirm = _simulate(sol, opt, "dop853", start)
        confirmed = _state_errors(sol, confirm)
        if math.isfinite(confirmed[0]):
            notes.append(f"CVODES's re-simulation missed by {errors[0]:.2g}; scipy DOP853 by {confirmed[0]:.2g}, "
                         "which stands")
            integrator = "scipy DOP853 (CVODES's miss not confirmed)" if confirmed[0] <= opt.state_tol \
                else "scipy DOP853 (confirming CVODES)"
            run, errors = confirm, confirmed
    ok, t, x_run = run
    max_state, final_state, worst = errors
    interval_state = None
    per_interval: tuple[float, ...] | None = None
    if math.isfinite(max_state) and max_state > opt.state_tol:
        # each interval from the solution's own state: the plan's own defect, which the whole
        # horizon's re-simulation can amplify by orders of magnitude on an open-loop unstable
        # motion (a 7-joint arm whose light wrist joint runs fast: 1e-8 grows 1.4e5-fold in 3.5 s)
        local = _interval_errors(sol, _simulate(sol, opt, "dop853" if "DOP853" in integrator else opt.integrator,
                                                start, restart=True))
        if local is not None:
            per_interval = tuple(float(e) for e in local)
            interval_state = max(per_interval)
        if interval_state is not None and interval_state <= opt.state_tol:
            notes.append(f"each mesh interval re-simulated from the solution's own state misses by at most "
                         f"{interval_state:.2g}: the dynamics amplify that over the horizon to "
                         f"{max_state:.2g} (an open-loop unstable motion), a finer mesh barely changes it")
    p = sol.p
    xs = sol.x(t)
    us = sol.u(t)
    path_v = [relative_violation(xs, pr.x_lb, pr.x_ub).max(initial=0.0)]
    if pr.nu:
        # controls are clipped when interpolated, so check the raw LG values
        path_v.append(relative_violation(sol.nodes.U.T, pr.u_lb, pr.u_ub).max(initial=0.0))
    if pr.nc and pr.f_path is not None:
        P = np.repeat(p.reshape(-1, 1), t.size, axis=1)
        C = np.asarray(pr.f_path.map(t.size)(xs.T, us.T, P, t.reshape(1, -1)), dtype=float).T
        rows = pr.path_between_nodes  # rows enforced at the nodes only are judged by their own check
        path_v.append(relative_violation(C[:, rows], pr.path_lb[rows], pr.path_ub[rows]).max(initial=0.0))
    if pr.np:
        path_v.append(relative_violation(p, pr.p_lb, pr.p_ub).max(initial=0.0))
    max_path = float(max(path_v))
    x0, xf = sol.nodes.X[:, 0], sol.nodes.X[:, -1]
    bnd_v = [relative_violation(x0, pr.x0_lb, pr.x0_ub).max(initial=0.0),
             relative_violation(xf, pr.xf_lb, pr.xf_ub).max(initial=0.0),
             relative_violation(np.array([sol.t0]), np.array([pr.t0_box[0]]), np.array([pr.t0_box[1]])).max(),
             relative_violation(np.array([sol.tf]), np.array([pr.tf_box[0]]), np.array([pr.tf_box[1]])).max()]
    if pr.nb and pr.f_boundary is not None:
        B = np.asarray(pr.f_boundary(x0, sol.t0, xf, sol.tf, p), dtype=float).ravel()
        bnd_v.append(relative_violation(B, pr.boundary_lb, pr.boundary_ub).max(initial=0.0))
    max_bnd = float(max(bnd_v))
    tolerances = {"state": opt.state_tol, "path": opt.path_tol, "boundary": opt.boundary_tol,
                  "rtol": opt.rtol, "atol": opt.atol}
    verified = bool(max_state <= opt.state_tol and max_path <= opt.path_tol and max_bnd <= opt.boundary_tol)
    if not ok:
        notes.append("re-simulation failed (the integrator gave up or left the finite numbers)")
    mesh_error = float(sol.mesh_history[-1].error) if sol.mesh_history else None
    if sol.tolerance_reached is False:
        # the solution's own error estimate says the mesh is too coarse
        verified = False
        shortfall = ""
        if sol.mesh_history and sol.mesh_tol is not None:
            shortfall = tolerance_shortfall(sol.mesh_history[-1], sol.mesh_tol, opt.path_tol)
        notes.append(shortfall or "tolerance not reached")
    return Verification(max_state, final_state, max_path, max_bnd, tolerances, verified,
                        integrator=integrator,
                        n_samples=int(t.size), tolerance_reached=sol.tolerance_reached, mesh_error=mesh_error,
                        notes=tuple(notes), worst_time=worst[0], worst_state=worst[1],
                        simulated_final=None if x_run is None else tuple(float(v) for v in x_run[-1]),
                        interval_state_error=interval_state, interval_state_errors=per_interval)
