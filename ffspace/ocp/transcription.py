"""Multi-interval Gauss pseudospectral transcription of an :class:`OptimalControlProblem`.

On interval ``k`` with ``N_k`` Legendre–Gauss (LG) points, the state is the
Lagrange polynomial through ``tau = -1`` and the LG points; the NLP imposes
(Benson et al. 2006; Garg et al. 2010)

* collocation at the LG points: ``D X = (h_k / 2) F(X, U)``,
* the end state by Gauss quadrature: ``X_end = X_start + (h_k / 2) w^T F``,
* the running cost by Gauss quadrature,

with ``h_k = (tf - t0) * fraction_k``.  The end state of interval ``k`` *is*
the start state of interval ``k + 1`` (one shared variable), which makes the
state continuous.  Controls live at the LG points only.

The dynamics, cost and path functions are ``map``-ped over all LG points at
once: one copy of the expression graph, no Python loop over nodes.  The exact
NLP derivatives are assembled from per-node derivative functions
(:mod:`ffspace.ocp._derivatives`; ``derivatives="casadi"`` leaves them to
CasADi's AD of the whole graph instead).

Costates (with CasADi's multiplier sign, see :mod:`ffspace.ocp.solvers`, and
the Hamiltonian ``H = L + lambda^T f + mu^T c``, ``lambda' = -dH/dx``):

* at LG point ``i`` of interval ``k``: ``lambda_i = -(Lambda_i / w_i + Lambda_E,k)``,
* at the end of interval ``k``: ``lambda = -Lambda_E,k``,
* at its start: ``lambda = sum_i D_i0 Lambda_i - Lambda_E,k``,

where ``Lambda`` are the multipliers of the collocation rows and ``Lambda_E``
those of the quadrature (end state) rows; path multipliers are
``mu_i = nu_i / (w_i h_k / 2)``.  This is the Gauss pseudospectral costate
mapping of Benson et al. (2006), written for CasADi's sign convention.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ChoiceError, ProblemDefinitionError
from ._derivatives import StructuredDerivatives
from .mesh import IntervalError, Mesh
from ._violation import relative_violation
from .nodes import gauss_matrices, interpolation_matrix
from .problem import OptimalControlProblem
from .scaling import Scaling, auto_scale, constraint_scale

__all__ = ["Transcription", "NodeValues", "default_guess", "guess_nodes", "check_guess", "DERIVATIVES"]

#: Choices of ``derivatives=``: how the NLP's first and second derivatives are formed.
DERIVATIVES = ("auto", "structured", "casadi")


@dataclass
class NodeValues:
    """Raw values on a mesh.

    Attributes
    ----------
    t0, tf : float
    p : numpy.ndarray
        Static parameters ``(np,)``.
    X : numpy.ndarray
        States at the state points ``(nx, n_points)``: per interval its start
        and its LG points, then the final point.
    U : numpy.ndarray
        Controls at the LG points ``(nu, n_lg)``.
    """

    t0: float
    tf: float
    p: np.ndarray
    X: np.ndarray
    U: np.ndarray


# IPOPT relaxes bounds by 1e-8 (bound_relax_factor): violations below this are
# the solver's, not the polynomial's, and locate nothing
_VIOLATION_NOISE = 1e-7


#: A control within this fraction of its box's width of a bound is on it (IPOPT
#: stops within bound_relax_factor = 1e-8 of an active bound).
_ON_BOUND = 1e-6


def _kink(taus: np.ndarray, u: np.ndarray, bound: float, on: np.ndarray) -> float | None:
    """Where a continuous control leaves (or reaches) a bound inside an interval.

    The control's free values next to the junction (at most four) are
    extrapolated by their interpolating polynomial to the bound; the root
    between the last point on the bound and the first free point is the
    junction (in ``tau``).  None when the activity changes more than once or
    no root lies there.
    """
    change = np.flatnonzero(on[1:] != on[:-1])
    if change.size != 1:
        return None
    c = int(change[0])
    if on[c]:  # bound ... bound | free ...
        last_on, free = c, np.arange(c + 1, taus.size)
    else:      # free ... free | bound ...
        last_on, free = c + 1, np.arange(c, -1, -1)
    free = free[:4]
    if free.size < 2:
        return None
    a, b = sorted((taus[last_on], taus[free[0]]))
    return _root_nearest(taus[free], u[free] - bound, a, b, taus[last_on])


def _root_nearest(x: np.ndarray, y: np.ndarray, lo: float, hi: float, near: float) -> float | None:
    """The real root in ``[lo, hi]`` nearest ``near`` of the polynomial through ``(x, y)``, or None."""
    if x.size < 2:
        return None
    poly = np.polynomial.Polynomial.fit(x, y, x.size - 1)
    roots = [z.real for z in poly.roots() if abs(z.imag) < 1e-9 and lo <= z.real <= hi]
    return float(min(roots, key=lambda z: abs(z - near))) if roots else None


#: A junction closer than this (fraction of an interval) to its break is where it belongs.
_JUNCTION_EDGE = 1e-4


@functools.lru_cache(maxsize=64)
def _check_points(n: int, bound_samples: int) -> tuple[np.ndarray, ...]:
    """Points and interpolation matrices of :meth:`Transcription.interval_errors` for degree ``n``.

    ``(tau_b, state->fine, control->fine, state->tau_b, control->tau_b)``: the
    fine points are the ``n + 1`` LG points, ``tau_b`` those and the uniform samples.
    """
    g, fine = gauss_matrices(n), gauss_matrices(n + 1)
    tau_b = np.concatenate((fine.tau, np.linspace(-1.0, 1.0, max(bound_samples, 2 * n))))
    out = (tau_b, interpolation_matrix(g.support, fine.tau), interpolation_matrix(g.tau, fine.tau),
           interpolation_matrix(g.support, tau_b), interpolation_matrix(g.tau, tau_b))
    for a in out:
        a.setflags(write=False)  # shared between calls
    return out


class _Layout:
    """Index bookkeeping of a mesh (pure numpy)."""

    def __init__(self, mesh: Mesh):
        self.mesh = mesh
        self.K = mesh.intervals
        self.breaks = mesh.breaks
        self.gm = [gauss_matrices(n) for n in mesh.degrees]
        start, lg, s_pts = [], [], []
        s_lg, w_lg, frac_lg, interval_lg = [], [], [], []
        offset = 0
        for k, g in enumerate(self.gm):
            a, frac = self.breaks[k], mesh.fractions[k]
            start.append(offset)
            lg.extend(range(offset + 1, offset + 1 + g.n))
            s_pts.extend(a + frac * (g.support + 1.0) / 2.0)
            s_lg.extend(a + frac * (g.tau + 1.0) / 2.0)
            w_lg.extend(g.w)
            frac_lg.extend([frac] * g.n)
            interval_lg.extend([k] * g.n)
            offset += g.n + 1
        s_pts.append(1.0)
        self.n_points = offset + 1
        self.start = np.array(start, dtype=int)
        self.end = np.append(self.start[1:], self.n_points - 1)
        self.lg = np.array(lg, dtype=int)
        self.n_lg = self.lg.size
        self.s_points = np.array(s_pts)
        self.s_lg = np.array(s_lg)
        self.w_lg = np.array(w_lg)
        self.frac_lg = np.array(frac_lg)
        self.interval_lg = np.array(interval_lg, dtype=int)
        # block-diagonal GPM differentiation matrix (n_lg x n_points) and the
        # quadrature matrix (n_lg x K) of the end-state rows, as triplets
        rows, cols, vals = [], [], []
        q_rows, q_cols, q_vals = [], [], []
        row = 0
        for k, g in enumerate(self.gm):
            for i in range(g.n):
                for j in range(g.n + 1):
                    rows.append(row + i)
                    cols.append(self.start[k] + j)
                    vals.append(g.D[i, j])
                q_rows.append(row + i)
                q_cols.append(k)
                q_vals.append(g.w[i] * mesh.fractions[k])
            row += g.n
        self.D_T = ca.DM.triplet(cols, rows, ca.DM(vals), self.n_points, self.n_lg)
        self.Q = ca.DM.triplet(q_rows, q_cols, ca.DM(q_vals), self.n_lg, self.K)
        self.frac_diag = ca.DM.triplet(list(range(self.n_lg)), list(range(self.n_lg)),
                                       ca.DM(self.frac_lg), self.n_lg, self.n_lg)
        self.cost_weights = ca.DM(self.w_lg * self.frac_lg)


def _fixed_or_mid(lb: float, ub: float, fallback: float) -> float:
    if np.isfinite(lb) and np.isfinite(ub):
        return 0.5 * (lb + ub)
    if np.isfinite(lb):
        return max(lb, fallback)
    if np.isfinite(ub):
        return min(ub, fallback)
    return fallback


def _box_default(lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Zero where the box allows it, else the middle (or the finite side) of the box."""
    out = np.zeros(lb.size)
    for i in range(lb.size):
        if lb[i] <= 0.0 <= ub[i]:
            continue
        out[i] = _fixed_or_mid(lb[i], ub[i], 0.0)
    return out


def default_guess(problem: OptimalControlProblem) -> dict[str, Any]:
    """The default initial guess: from the boundary conditions and the bounds.

    States go linearly from the (known or box-middle) initial value to the final
    one; controls and parameters are zero or the middle of their box; free times
    are the middle of their box (or ``t0 + 1``).

    Parameters
    ----------
    problem
        The problem.

    Returns
    -------
    dict
        ``{"t0", "tf", "p", "x": callable(s) -> (nx, len(s)), "u": callable(s)}``
        with ``s`` the normalised time in ``[0, 1]``.
    """
    eb = problem.endpoint_bounds()
    t0 = _fixed_or_mid(*problem.t0_box, 0.0)
    tf_fallback = t0 + 1.0
    tf = _fixed_or_mid(*problem.tf_box, tf_fallback)
    if tf <= t0:
        tf = t0 + max(1.0, problem.min_duration)
        tf = min(tf, problem.tf_box[1])

    def end_value(lb, ub):
        v = np.full(problem.nx, np.nan)
        for i in range(problem.nx):
            if np.isfinite(lb[i]) or np.isfinite(ub[i]):
                v[i] = _fixed_or_mid(lb[i], ub[i], 0.0)
        return v

    xa = end_value(eb["x0_lb"], eb["x0_ub"])
    xb = end_value(eb["xf_lb"], eb["xf_ub"])
    box = _box_default(problem.x_lb, problem.x_ub)
    xa = np.where(np.isnan(xa), np.where(np.isnan(xb), box, xb), xa)
    xb = np.where(np.isnan(xb), xa, xb)
    u = _box_default(problem.u_lb, problem.u_ub)
    p = _box_default(problem.p_lb, problem.p_ub)

    def x_of_s(s):
        s = np.atleast_1d(s)
        return np.clip(xa[:, None] + (xb - xa)[:, None] * s[None, :],
                       problem.x_lb[:, None], problem.x_ub[:, None])

    def u_of_s(s):
        return np.repeat(u[:, None], np.atleast_1d(s).size, axis=1)

    return {"t0": t0, "tf": tf, "p": p, "x": x_of_s, "u": u_of_s}


def guess_nodes(problem: OptimalControlProblem, layout_mesh: Mesh, guess: Any) -> tuple[NodeValues, bool]:
    """Node values of an initial guess on a mesh.

    Parameters
    ----------
    problem
        The problem.
    layout_mesh
        The mesh to put the guess on.
    guess
        None (default guess), a :class:`~ffspace.ocp.solution.Solution` (warm
        start, interpolated) or a dict with ``t`` (times) and any of ``x``
        (``(len(t), nx)``), ``u`` (``(len(t), nu)``), ``p``, ``t0``, ``tf``.

    Returns
    -------
    NodeValues, bool
        The values and whether they came from the user (and must be checked
        against the bounds rather than clipped).

    Raises
    ------
    ProblemDefinitionError
        Malformed guess dict.
    """
    lay = _Layout(layout_mesh)
    base = default_guess(problem)
    if guess is None:
        X = base["x"](lay.s_points)
        U = base["u"](lay.s_lg)
        return NodeValues(base["t0"], base["tf"], base["p"], X, U), False
    if hasattr(guess, "x") and hasattr(guess, "u") and hasattr(guess, "tf") and callable(guess.x):
        t0, tf = float(guess.t0), float(guess.tf)
        X = np.asarray(guess.x(t0 + (tf - t0) * lay.s_points)).T.reshape(problem.nx, -1)
        U = np.asarray(guess.u(t0 + (tf - t0) * lay.s_lg)).T.reshape(problem.nu, -1)
        p = np.asarray(guess.p, dtype=float).ravel() if problem.np else np.zeros(0)
        X = np.clip(X, problem.x_lb[:, None], problem.x_ub[:, None])
        U = np.clip(U, problem.u_lb[:, None], problem.u_ub[:, None])
        return NodeValues(t0, tf, p, X, U), False
    if not isinstance(guess, dict):
        raise ProblemDefinitionError(
            f"initial guess: expected None, a Solution or a dict, got {type(guess).__name__}"
        )
    unknown = set(guess) - {"t", "x", "u", "p", "t0", "tf"}
    if unknown:
        raise ProblemDefinitionError(f"initial guess: unknown keys {sorted(unknown)}; "
                                     "valid: t, x, u, p, t0, tf")
    t0 = float(guess.get("t0", base["t0"]))
    tf = float(guess.get("tf", base["tf"]))
    if not tf > t0:
        raise ProblemDefinitionError(f"initial guess: tf ({tf:g}) must be greater than t0 ({t0:g})")
    p = np.asarray(guess.get("p", base["p"]), dtype=float).ravel()
    if p.size != problem.np:
        raise ProblemDefinitionError(f"initial guess 'p': expected {problem.np} values, got {p.size}")

    def interp(key, n, s_query, fallback):
        if key not in guess:
            return fallback(s_query)
        vals = np.asarray(guess[key], dtype=float)
        if "t" not in guess:
            vals = vals.reshape(-1)
            if vals.size != n:
                raise ProblemDefinitionError(
                    f"initial guess '{key}': without 't' give one constant vector of {n} values"
                )
            return np.repeat(vals[:, None], s_query.size, axis=1)
        t = np.asarray(guess["t"], dtype=float).ravel()
        vals = vals.reshape(t.size, -1) if vals.ndim == 1 and n == 1 else vals
        if vals.shape != (t.size, n):
            raise ProblemDefinitionError(
                f"initial guess '{key}': expected shape ({t.size}, {n}) for {t.size} times, "
                f"got {vals.shape}"
            )
        tq = t0 + (tf - t0) * s_query
        return np.vstack([np.interp(tq, t, vals[:, i]) for i in range(n)]) if n else np.zeros((0, s_query.size))

    X = interp("x", problem.nx, lay.s_points, base["x"])
    U = interp("u", problem.nu, lay.s_lg, base["u"])
    return NodeValues(t0, tf, p, X, U), True


def check_guess(problem: OptimalControlProblem, mesh: Mesh, nodes: NodeValues, user: bool) -> None:
    """Raise if a user guess is outside the bounds or any function is NaN/inf at the guess.

    Parameters
    ----------
    problem, mesh, nodes
        The problem, the mesh and the guess on it.
    user
        Whether the guess came from the user (bounds are then checked, not clipped).

    Raises
    ------
    ProblemDefinitionError
        Naming the item (state, control, parameter, time, function output) and where.
    """
    lay = _Layout(mesh)
    t_pts = nodes.t0 + (nodes.tf - nodes.t0) * lay.s_points
    t_lg = nodes.t0 + (nodes.tf - nodes.t0) * lay.s_lg
    if user:
        for vals, lb, ub, names, times, what in (
            (nodes.X, problem.x_lb, problem.x_ub, problem.state_names, t_pts, "state"),
            (nodes.U, problem.u_lb, problem.u_ub, problem.control_names, t_lg, "control"),
        ):
            excess = np.maximum(lb[:, None] - vals, vals - ub[:, None])
            if (excess > 1e-12).any():
                i, j = np.unravel_index(np.argmax(excess), excess.shape)  # the worst offender
                raise ProblemDefinitionError(
                    f"initial guess of {what} '{names[i]}' is {vals[i, j]:g} at t={times[j]:g}, "
                    f"outside its bounds [{lb[i]:g}, {ub[i]:g}]"
                )
        for i in range(problem.np):
            if not problem.p_lb[i] <= nodes.p[i] <= problem.p_ub[i]:
                raise ProblemDefinitionError(
                    f"initial guess of parameter '{problem.parameter_names[i]}' is {nodes.p[i]:g}, "
                    f"outside its bounds [{problem.p_lb[i]:g}, {problem.p_ub[i]:g}]"
                )
        for label, val, (lb, ub) in (("t0", nodes.t0, problem.t0_box), ("tf", nodes.tf, problem.tf_box)):
            if not lb <= val <= ub:
                raise ProblemDefinitionError(
                    f"initial guess of {label} is {val:g}, outside its bounds [{lb:g}, {ub:g}]"
                )
    Xlg = nodes.X[:, lay.lg]
    P = np.repeat(nodes.p.reshape(-1, 1), lay.n_lg, axis=1)
    for fun, label in ((problem.f_dynamics, "dynamics"), (problem.f_lagrange, "lagrange"),
                       (problem.f_path, "path")):
        if fun is None:
            continue
        vals = np.array(fun.map(lay.n_lg)(Xlg, nodes.U, P, t_lg.reshape(1, -1)))
        bad = ~np.isfinite(vals)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ProblemDefinitionError(
                f"{label} output {i} is {vals[i, j]} at the initial guess (t={t_lg[j]:g}); "
                "give a guess where the functions are finite"
            )
    for fun, label in ((problem.f_mayer, "mayer"), (problem.f_boundary, "boundary")):
        if fun is None:
            continue
        vals = np.array(fun(nodes.X[:, 0], nodes.t0, nodes.X[:, -1], nodes.tf, nodes.p)).ravel()
        bad = ~np.isfinite(vals)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ProblemDefinitionError(f"{label} output {i} is {vals[i]} at the initial guess")


class Transcription:
    """The NLP of one mesh: variables, constraints, bounds, scaling and unpacking.

    Parameters
    ----------
    problem
        The problem.
    mesh
        The mesh.
    guess
        Node values of the initial guess on this mesh.
    scaling
        ``"auto"``, ``"none"`` or a :class:`~ffspace.ocp.scaling.Scaling`.
    expand
        Expand the MX graph to SX (faster evaluation for cheap functions);
        ``"auto"`` does so when the expanded graph stays small.
    derivatives
        ``"structured"`` (and ``"auto"``): the NLP gradient, Jacobian and
        Lagrangian Hessian assembled from per-node derivatives
        (:mod:`ffspace.ocp._derivatives`, attribute ``derivatives``);
        ``"casadi"``: left to CasADi's AD of the whole NLP graph
        (``derivatives`` is None).
    """

    def __init__(self, problem: OptimalControlProblem, mesh: Mesh, guess: NodeValues,
                 scaling: Scaling | str = "auto", expand: bool | str = "auto",
                 derivatives: str = "auto"):
        if isinstance(scaling, str) and scaling not in ("auto", "none"):
            raise ChoiceError("scaling", scaling, ["auto", "none", "Scaling(...)"])
        if derivatives not in DERIVATIVES:
            raise ChoiceError("derivatives", derivatives, list(DERIVATIVES))
        self.problem = problem
        self.mesh = mesh
        self.layout = lay = _Layout(mesh)
        pr = problem
        nx, nu, npar = pr.nx, pr.nu, pr.np
        spec = scaling
        given = spec if isinstance(spec, Scaling) else Scaling()

        # ---- variable scaling ------------------------------------------------------
        eb = pr.endpoint_bounds()
        mag_x = np.max(np.abs(guess.X), axis=1) if guess.X.size else np.ones(nx)
        mag_u = np.max(np.abs(guess.U), axis=1) if guess.U.size else np.ones(nu)
        sx, cx = auto_scale(spec, pr.x_lb, pr.x_ub, mag_x, given.states, "states")
        su, cu = auto_scale(spec, pr.u_lb, pr.u_ub, mag_u, given.controls, "controls")
        sp, cp = auto_scale(spec, pr.p_lb, pr.p_ub, np.abs(guess.p), given.parameters, "parameters")
        t_mag = max(1.0, abs(guess.t0), abs(guess.tf))
        st = t_mag if (given.time is None and spec != "none") else (1.0 if spec == "none" else float(given.time))
        self.x_scale, self.u_scale = sx, su
        n_X, n_U = nx * lay.n_points, nu * lay.n_lg
        self.slices = {
            "X": slice(0, n_X), "U": slice(n_X, n_X + n_U),
            "p": slice(n_X + n_U, n_X + n_U + npar),
            "t0": n_X + n_U + npar, "tf": n_X + n_U + npar + 1,
        }
        self.nz = n_X + n_U + npar + 2
        self.z_scale = np.concatenate([np.tile(sx, lay.n_points), np.tile(su, lay.n_lg), sp, [st, st]])
        self.z_shift = np.concatenate([np.tile(cx, lay.n_points), np.tile(cu, lay.n_lg), cp, [0.0, 0.0]])

        # ---- bounds on the unscaled variables ---------------------------------------
        Xlb = np.repeat(pr.x_lb[:, None], lay.n_points, axis=1)
        Xub = np.repeat(pr.x_ub[:, None], lay.n_points, axis=1)
        Xlb[:, 0], Xub[:, 0] = eb["x0_lb"], eb["x0_ub"]
        Xlb[:, -1], Xub[:, -1] = eb["xf_lb"], eb["xf_ub"]
        lbz = np.concatenate([Xlb.T.ravel(), np.tile(pr.u_lb, lay.n_lg), pr.p_lb,
                              [pr.t0_box[0], pr.tf_box[0]]])
        ubz = np.concatenate([Xub.T.ravel(), np.tile(pr.u_ub, lay.n_lg), pr.p_ub,
                              [pr.t0_box[1], pr.tf_box[1]]])
        self.lbz, self.ubz = lbz, ubz

        # ---- expressions ------------------------------------------------------------
        zs = ca.MX.sym("z", self.nz)
        z = ca.DM(self.z_scale) * zs + ca.DM(self.z_shift)
        X = ca.reshape(z[self.slices["X"]], nx, lay.n_points)
        U = ca.reshape(z[self.slices["U"]], nu, lay.n_lg)
        p = z[self.slices["p"]]
        t0, tf = z[self.slices["t0"]], z[self.slices["tf"]]
        T = tf - t0
        t_lg = t0 + T * ca.DM(lay.s_lg).T
        X_lg = X[:, lay.lg.tolist()]
        P = ca.repmat(p, 1, lay.n_lg)
        F = pr.f_dynamics.map(lay.n_lg)(X_lg, U, P, t_lg)
        F_frac = ca.mtimes(F, lay.frac_diag)
        defect = ca.mtimes(X, lay.D_T) - (T / 2) * F_frac
        quad = X[:, lay.end.tolist()] - X[:, lay.start.tolist()] - (T / 2) * ca.mtimes(F, lay.Q)
        J = 0
        if pr.f_lagrange is not None:
            Lv = pr.f_lagrange.map(lay.n_lg)(X_lg, U, P, t_lg)
            J = J + (T / 2) * ca.mtimes(Lv, lay.cost_weights)
        if pr.f_mayer is not None:
            J = J + pr.f_mayer(X[:, 0], t0, X[:, -1], tf, p)
        g_blocks = [ca.vec(defect), ca.vec(quad)]
        lbg = [np.zeros(nx * lay.n_lg), np.zeros(nx * lay.K)]
        ubg = [np.zeros(nx * lay.n_lg), np.zeros(nx * lay.K)]
        # defect and quadrature rows have the units of their state
        g_scale = [np.tile(sx, lay.n_lg), np.tile(sx, lay.K)]
        # numeric values of the constraint blocks at the guess, for their scaling
        Xg = guess.X
        tg_lg = guess.t0 + (guess.tf - guess.t0) * lay.s_lg
        Pg = np.repeat(guess.p.reshape(-1, 1), lay.n_lg, axis=1)
        if pr.nc:
            C = pr.f_path.map(lay.n_lg)(X_lg, U, P, t_lg)
            Cg = np.array(pr.f_path.map(lay.n_lg)(Xg[:, lay.lg], guess.U, Pg, tg_lg.reshape(1, -1)))
            mag = np.max(np.abs(Cg), axis=1)
            g_blocks.append(ca.vec(C))
            lbg.append(np.tile(pr.path_lb, lay.n_lg))
            ubg.append(np.tile(pr.path_ub, lay.n_lg))
            g_scale.append(np.tile(constraint_scale(given.path, pr.path_lb, pr.path_ub, mag, "path", spec),
                                   lay.n_lg))
        if pr.nb:
            B = pr.f_boundary(X[:, 0], t0, X[:, -1], tf, p)
            Bg = np.array(pr.f_boundary(Xg[:, 0], guess.t0, Xg[:, -1], guess.tf, guess.p)).ravel()
            g_blocks.append(ca.vec(B))
            lbg.append(pr.boundary_lb)
            ubg.append(pr.boundary_ub)
            g_scale.append(constraint_scale(given.boundary, pr.boundary_lb, pr.boundary_ub, Bg,
                                            "boundary", spec))
        self.has_duration_row = not pr.fixed_time
        if self.has_duration_row:
            g_blocks.append(T)
            lbg.append(np.array([pr.min_duration]))
            ubg.append(np.array([np.inf]))
            g_scale.append(np.array([st]))
        self.g_scale = np.concatenate(g_scale)
        self.lbg = np.concatenate(lbg) / self.g_scale
        self.ubg = np.concatenate(ubg) / self.g_scale
        self.obj_scale = 1.0 if spec == "none" else float(given.objective)
        g = ca.vertcat(*g_blocks) / ca.DM(self.g_scale)
        self.rows = {"defect": nx * lay.n_lg, "quad": nx * lay.K, "path": pr.nc * lay.n_lg, "boundary": pr.nb}

        if expand == "auto":
            cost = sum(f.n_instructions() for f in (pr.f_dynamics, pr.f_lagrange, pr.f_path)
                       if f is not None and f.is_a("SXFunction"))
            all_sx = all(f.is_a("SXFunction") for f in (pr.f_dynamics, pr.f_lagrange, pr.f_path,
                                                         pr.f_mayer, pr.f_boundary) if f is not None)
            # Expanding pays for cheap functions (faster evaluation), but the SX
            # Hessian of many expanded copies of a costly one takes seconds to
            # build (robot dynamics: 5 s build for 0.8 s saved), so keep it small.
            expand = bool(all_sx and cost * lay.n_lg < 5_000)
        self.expand = bool(expand)
        self.nlp = {"x": zs, "f": J / self.obj_scale, "g": g}
        self.n_constraints = int(self.g_scale.size)
        self._zs, self._J, self._g = zs, J, g
        self.z0 = self.pack(guess)
        self.derivatives = None if derivatives == "casadi" else StructuredDerivatives(self)

    # ---- packing ------------------------------------------------------------------------
    def pack(self, nodes: NodeValues) -> np.ndarray:
        """Scaled NLP vector of node values."""
        z = np.concatenate([nodes.X.T.ravel(), nodes.U.T.ravel(), nodes.p, [nodes.t0, nodes.tf]])
        return (z - self.z_shift) / self.z_scale

    def unpack(self, zs: np.ndarray) -> NodeValues:
        """Node values of a scaled NLP vector."""
        z = np.asarray(zs, dtype=float).ravel() * self.z_scale + self.z_shift
        pr, lay = self.problem, self.layout
        return NodeValues(
            t0=float(z[self.slices["t0"]]), tf=float(z[self.slices["tf"]]),
            p=z[self.slices["p"]].copy(),
            X=z[self.slices["X"]].reshape(lay.n_points, pr.nx).T.copy(),
            U=z[self.slices["U"]].reshape(lay.n_lg, pr.nu).T.copy(),
        )

    def bounds_scaled(self) -> tuple[np.ndarray, np.ndarray]:
        """Scaled variable bounds."""
        return (self.lbz - self.z_shift) / self.z_scale, (self.ubz - self.z_shift) / self.z_scale

    # ---- multipliers ----------------------------------------------------------------------
    def costates(self, lam_g_scaled: np.ndarray, nodes: NodeValues) -> dict[str, Any]:
        """Costates and path multipliers from the (scaled) constraint multipliers.

        Parameters
        ----------
        lam_g_scaled
            ``lam_g`` as returned by the solver.
        nodes
            The solution's node values (for the interval lengths).

        Returns
        -------
        dict
            ``lambda_lg (nx, n_lg)``, ``lambda_start (nx, K)``, ``lambda_end (nx, K)``,
            ``mu_lg (nc, n_lg)``, ``nu_boundary (nb,)``.
        """
        pr, lay = self.problem, self.layout
        lam = np.asarray(lam_g_scaled, dtype=float).ravel() * self.obj_scale / self.g_scale
        r = 0
        Lam = lam[r:r + self.rows["defect"]].reshape(lay.n_lg, pr.nx).T
        r += self.rows["defect"]
        LamE = lam[r:r + self.rows["quad"]].reshape(lay.K, pr.nx).T
        r += self.rows["quad"]
        nu_path = lam[r:r + self.rows["path"]].reshape(lay.n_lg, pr.nc).T
        r += self.rows["path"]
        nu_b = lam[r:r + self.rows["boundary"]]
        lam_lg = -(Lam / lay.w_lg[None, :] + LamE[:, lay.interval_lg])
        lam_start = np.zeros((pr.nx, lay.K))
        off = 0
        for k, g in enumerate(lay.gm):
            lam_start[:, k] = Lam[:, off:off + g.n] @ g.D[:, 0] - LamE[:, k]
            off += g.n
        lam_end = -LamE
        T = nodes.tf - nodes.t0
        mu = nu_path / ((T / 2) * (lay.w_lg * lay.frac_lg))[None, :] if pr.nc else np.zeros((0, lay.n_lg))
        return {"lambda_lg": lam_lg, "lambda_start": lam_start, "lambda_end": lam_end,
                "mu_lg": mu, "nu_boundary": nu_b}

    def warm_multipliers(self, previous: Any) -> tuple[np.ndarray, np.ndarray]:
        """Scaled ``(lam_g, lam_x)`` on this mesh from a solution on another one.

        The inverse of :meth:`costates`: the previous solution's costates and
        path multipliers, interpolated to this mesh's points, give the
        collocation, quadrature and path multipliers; the boundary multipliers
        carry over.  The bound multipliers are what stationarity of the
        Lagrangian leaves at the initial point, on the variables at a bound.

        Parameters
        ----------
        previous
            A :class:`~ffspace.ocp.solution.Solution` of the same problem.

        Returns
        -------
        numpy.ndarray, numpy.ndarray
        """
        pr, lay = self.problem, self.layout
        nodes = self.unpack(self.z0)
        T = nodes.tf - nodes.t0
        t_lg = nodes.t0 + T * lay.s_lg
        t_end = nodes.t0 + T * lay.breaks[1:]
        lam_lg = np.asarray(previous.costate(t_lg), dtype=float).reshape(-1, pr.nx).T
        lam_end = np.asarray(previous.costate(t_end), dtype=float).reshape(-1, pr.nx).T
        parts = [(-lay.w_lg[None, :] * (lam_lg - lam_end[:, lay.interval_lg])).T.ravel(), (-lam_end).T.ravel()]
        if pr.nc:
            mu = np.asarray(previous.path_multipliers(t_lg), dtype=float).reshape(-1, pr.nc).T
            parts.append((mu * ((T / 2) * lay.w_lg * lay.frac_lg)[None, :]).T.ravel())
        if pr.nb:
            parts.append(np.asarray(previous.costate_nodes["nu_boundary"], dtype=float).ravel())
        if self.has_duration_row:
            parts.append(np.zeros(1))
        lam_g = np.concatenate(parts) * self.g_scale / self.obj_scale
        lam_g = np.where(np.isfinite(lam_g), lam_g, 0.0)
        lam_x = np.zeros(self.nz)
        if self.derivatives is not None:
            grad = np.array(self.derivatives.grad_f(self.z0, [])[1]).ravel()
            jac = self.derivatives.jac_g(self.z0, [])[1]
            resid = grad + np.array(ca.mtimes(jac.T, ca.DM(lam_g))).ravel()
            lbz, ubz = self.bounds_scaled()
            tol = 1e-6 * np.maximum(1.0, np.abs(self.z0))
            at_bound = (np.abs(self.z0 - lbz) <= tol) | (np.abs(self.z0 - ubz) <= tol)
            lam_x = np.where(at_bound & np.isfinite(resid), -resid, 0.0)
        return lam_g, lam_x

    # ---- constraint violations ----------------------------------------------------------
    def violations(self, zs: np.ndarray, tol: float = 1e-6) -> list[dict[str, Any]]:
        """Named constraints violated at a (scaled) NLP point, worst first.

        Parameters
        ----------
        zs
            Scaled NLP vector.
        tol
            Report rows violated by more than this (in unscaled units).

        Returns
        -------
        list of dict
            ``{"constraint", "index", "t", "value", "lower", "upper", "violation"}``.
        """
        gfun = ca.Function("g", [self._zs], [self._g])
        gv = np.array(gfun(zs)).ravel() * self.g_scale
        lb, ub = self.lbg * self.g_scale, self.ubg * self.g_scale
        viol = np.maximum(lb - gv, gv - ub)
        viol = np.where(np.isfinite(viol), viol, 0.0)
        pr, lay = self.problem, self.layout
        nodes = self.unpack(zs)
        T = nodes.tf - nodes.t0
        out = []
        z = np.asarray(zs).ravel() * self.z_scale + self.z_shift
        bviol = np.maximum(self.lbz - z, z - self.ubz)
        for idx in np.flatnonzero(bviol > tol):
            out.append(self._describe_var(idx, z[idx], bviol[idx], nodes))
        for idx in np.flatnonzero(viol > tol):
            out.append(self._describe_row(idx, gv[idx], lb[idx], ub[idx], viol[idx], nodes, T))
        out.sort(key=lambda d: -d["violation"])
        return out

    def _describe_var(self, idx, value, violation, nodes):
        pr, lay = self.problem, self.layout
        T = nodes.tf - nodes.t0
        if idx < self.slices["X"].stop:
            j, i = divmod(idx, pr.nx)
            name, t = f"bound of state '{pr.state_names[i]}'", nodes.t0 + T * lay.s_points[j]
        elif idx < self.slices["U"].stop:
            j, i = divmod(idx - self.slices["U"].start, pr.nu)
            name, t = f"bound of control '{pr.control_names[i]}'", nodes.t0 + T * lay.s_lg[j]
        elif idx < self.slices["p"].stop:
            i = idx - self.slices["p"].start
            name, t = f"bound of parameter '{pr.parameter_names[i]}'", None
        else:
            name, t = ("bound of t0" if idx == self.slices["t0"] else "bound of tf"), None
        return {"constraint": name, "index": int(idx), "t": t, "value": float(value),
                "lower": float(self.lbz[idx]), "upper": float(self.ubz[idx]), "violation": float(violation)}

    def _describe_row(self, idx, value, lower, upper, violation, nodes, T):
        pr, lay = self.problem, self.layout
        r = idx
        t = None
        if r < self.rows["defect"]:
            j, i = divmod(r, pr.nx)
            name, t = f"dynamics defect of state '{pr.state_names[i]}'", nodes.t0 + T * lay.s_lg[j]
        elif (r := r - self.rows["defect"]) < self.rows["quad"]:
            k, i = divmod(r, pr.nx)
            name = f"end-of-interval quadrature of state '{pr.state_names[i]}' (interval {k})"
            t = nodes.t0 + T * lay.breaks[k + 1]
        elif (r := r - self.rows["quad"]) < self.rows["path"]:
            j, i = divmod(r, pr.nc)
            name, t = f"path constraint {i}", nodes.t0 + T * lay.s_lg[j]
        elif (r := r - self.rows["path"]) < self.rows["boundary"]:
            name = f"boundary constraint {r}"
        else:
            name = "duration tf - t0"
        return {"constraint": name, "index": int(idx), "t": t, "value": float(value),
                "lower": float(lower), "upper": float(upper), "violation": float(violation)}

    # ---- mesh error -----------------------------------------------------------------------
    def interval_errors(self, nodes: NodeValues, bound_samples: int = 25, kinks: bool = False) -> list[IntervalError]:
        """Error estimate per interval, between the collocation points.

        On each interval the state polynomial is compared, at ``N + 1`` LG points
        of a finer rule and at the interval end, with the integral of the
        dynamics evaluated along the interpolated state and control
        (Patterson & Rao 2014 style relative error).  The interval is flagged
        as not smooth when a control or state bound, or a path constraint, is
        active on part of it only.  On the same fine points, and on the
        verification's uniform samples, the boxes and path constraints are checked (:attr:`IntervalError.violation`); a violation
        with no change of activity at the LG points gets the bracket of LG points
        around its worst sample.

        Parameters
        ----------
        nodes
            Solution node values on this mesh.
        bound_samples
            The bounds are also checked at this many uniform samples per interval
            (at least ``2 N``), the verification's ``samples_per_interval``.
        kinks
            Locate kink junctions (see :attr:`MeshRefinement.kinks`).

        Returns
        -------
        list of IntervalError
        """
        pr, lay = self.problem, self.layout
        T = nodes.tf - nodes.t0
        x_mag = 1.0 + np.max(np.abs(nodes.X), axis=1)
        out = []
        off = 0
        fun = pr.f_dynamics
        for k, g in enumerate(lay.gm):
            fine = gauss_matrices(g.n + 1)
            support = nodes.X[:, lay.start[k]:lay.start[k] + g.n + 1]
            U_k = nodes.U[:, off:off + g.n]
            tau_b, Ix_f, Iu_f, Ix_b, Iu_b = _check_points(g.n, bound_samples)
            Xf = support @ Ix_f.T
            Uf = U_k @ Iu_f.T if pr.nu else np.zeros((0, fine.n))
            Uf = np.clip(Uf, pr.u_lb[:, None], pr.u_ub[:, None])
            a, frac = lay.breaks[k], self.mesh.fractions[k]
            tf_k = nodes.t0 + T * (a + frac * (fine.tau + 1) / 2)
            P = np.repeat(nodes.p.reshape(-1, 1), fine.n, axis=1)
            F = np.array(fun.map(fine.n)(Xf, Uf, P, tf_k.reshape(1, -1)))
            h2 = T * frac / 2
            x_int = support[:, [0]] + h2 * F @ fine.integration.T
            x_end = support[:, 0] + h2 * F @ fine.w
            err_pts = np.abs(x_int - Xf) / x_mag[:, None]
            err_end = np.abs(x_end - nodes.X[:, lay.end[k]]) / x_mag
            e = float(max(err_pts.max(initial=0.0), err_end.max(initial=0.0)))
            # bounds: on the fine points and on the verification's own uniform
            # samples (an overshoot peak between LG points can fall between the
            # fine points: 9e-6 there against 6e-5 at the samples on the Z1 arm)
            Xb = support @ Ix_b.T
            Ub = U_k @ Iu_b.T if pr.nu else np.zeros((0, tau_b.size))
            Ub = np.clip(Ub, pr.u_lb[:, None], pr.u_ub[:, None])
            tb_k = nodes.t0 + T * (a + frac * (tau_b + 1) / 2)
            Pb = np.repeat(nodes.p.reshape(-1, 1), tau_b.size, axis=1)
            viol_pts = self._fine_violation(Xb, Ub, Pb, tb_k, U_k)
            viol = float(viol_pts.max(initial=0.0))
            smooth, bracket, kink = self._smoothness(k, off, g, nodes, kinks)
            if bracket is None and kink is None and viol > _VIOLATION_NOISE:
                # no change of activity at the LG points, yet the polynomial
                # leaves the box between two of them: the bound becomes active
                # there, so that pair is the bracket to split at
                bracket = self._bracket_around(g.tau, tau_b[int(np.argmax(viol_pts))])
            switch = kink if kink is not None else (None if bracket is None else 0.5 * sum(bracket))
            out.append(IntervalError(e, smooth, switch, bracket, viol))
            off += g.n
        return self._check_junctions(nodes, out) if kinks else out

    def _check_junctions(self, nodes: NodeValues, out: list[IntervalError]) -> list[IntervalError]:
        """Move misplaced kink junctions: where a break separates an interval on a bound from a free one.

        A control with curvature in ``H`` is continuous, so the free interval's
        control polynomial must reach the bound at the break.  When it reaches
        it elsewhere (inside either neighbour, by more than the split
        threshold), the junction is there: that interval is marked for a split
        at the root.  This is what refines a junction estimate after the first
        split, when every LG point of both neighbours already has one activity.
        """
        pr, lay = self.problem, self.layout
        if not pr.nu or lay.K < 2:
            return out
        curved = self._curved_controls()
        span = np.where(np.isfinite(pr.u_ub - pr.u_lb), pr.u_ub - pr.u_lb, 1.0)
        offs = np.concatenate(([0], np.cumsum(self.mesh.degrees)))
        fr = np.asarray(self.mesh.fractions)
        for k in range(lay.K - 1):
            for r in np.flatnonzero(curved):
                for bound in (pr.u_lb[r], pr.u_ub[r]):
                    if not np.isfinite(bound):
                        continue
                    on = [np.all(np.abs(nodes.U[r, offs[j]:offs[j + 1]] - bound) < _ON_BOUND * span[r])
                          for j in (k, k + 1)]
                    free = [np.all(np.abs(nodes.U[r, offs[j]:offs[j + 1]] - bound) >= _ON_BOUND * span[r])
                            for j in (k, k + 1)]
                    if on[0] and free[1]:
                        j_free, j_on, edge = k + 1, k, -1.0
                    elif free[0] and on[1]:
                        j_free, j_on, edge = k, k + 1, 1.0
                    else:
                        continue
                    g = lay.gm[j_free]
                    # the root nearest the break, within the neighbour's length beyond it
                    reach = 2.0 * fr[j_on] / fr[j_free]
                    tau = _root_nearest(g.tau, nodes.U[r, offs[j_free]:offs[j_free + 1]] - bound,
                                        -1.0 - (reach if edge < 0 else 0.0), 1.0 + (reach if edge > 0 else 0.0),
                                        edge)
                    if tau is None:
                        continue
                    inside = -1.0 < tau < 1.0
                    # position as a fraction of the interval the junction falls in
                    if inside:
                        j_split, pos = j_free, (tau + 1.0) / 2.0
                    else:
                        j_split = j_on
                        beyond = abs(tau - edge) / 2.0 * fr[j_free] / fr[j_on]  # fraction of j_on
                        pos = 1.0 - beyond if edge < 0 else beyond
                    if not (_JUNCTION_EDGE < pos < 1.0 - _JUNCTION_EDGE):
                        continue
                    if out[j_split].junction is None:
                        out[j_split] = replace(out[j_split], junction=float(pos))
        return out

    def _fine_violation(self, Xf, Uf, P, t_fine, U_lg) -> np.ndarray:
        """Violation of the boxes and path constraints at each fine point.

        The measure is the verification's (relative to ``max(1, |bound|)``), so
        that an interval passes here exactly when its samples would pass there.
        The interpolated control is clipped to its box (as :meth:`Solution.u`
        does), so its box is checked at the raw LG values, like the verification.
        """
        pr = self.problem
        v = relative_violation(Xf, pr.x_lb[:, None], pr.x_ub[:, None]).max(axis=0, initial=0.0)
        if pr.nu:
            v = np.maximum(v, relative_violation(U_lg, pr.u_lb[:, None], pr.u_ub[:, None]).max(initial=0.0))
        if pr.nc:
            C = np.array(pr.f_path.map(t_fine.size)(Xf, Uf, P, t_fine.reshape(1, -1)), dtype=float)
            v = np.maximum(v, relative_violation(C, pr.path_lb[:, None], pr.path_ub[:, None]).max(axis=0))
        return v

    @staticmethod
    def _bracket_around(tau_lg: np.ndarray, tau: float) -> tuple[float, float]:
        """The neighbouring collocation points (normalised to ``[0, 1]``) around ``tau``."""
        pts = np.concatenate(([-1.0], tau_lg, [1.0]))
        c = int(np.clip(np.searchsorted(pts, tau) - 1, 0, pts.size - 2))
        return float((pts[c] + 1) / 2), float((pts[c + 1] + 1) / 2)

    def _curved_controls(self) -> np.ndarray:
        """Controls that can reach a bound continuously (see :class:`NodeFunctions`)."""
        from ._derivatives import node_functions

        return node_functions(self.problem).curved_controls

    def _smoothness(self, k, off, g, nodes, kinks: bool = False) -> tuple[bool, tuple[float, float] | None, float | None]:
        """Whether a bound's activity changes inside interval ``k``; where to split if so.

        Returns ``(smooth, bracket, kink)``: the bracket of LG points around the
        first change, and, when that change is a control entering or leaving a
        bound (a kink of a continuous control), the junction estimated by
        extrapolating the control's free LG values to the bound (normalised
        to ``[0, 1]``; then no bracket).
        """
        pr = self.problem
        taus = g.tau
        changes = []  # (lo, hi, kink estimate or None)
        if pr.nu:
            U = nodes.U[:, off:off + g.n]
            span = np.where(np.isfinite(pr.u_ub - pr.u_lb), pr.u_ub - pr.u_lb, 1.0 + np.abs(U).max())
            # 1% of the range counts as "at the bound": near a switch the LG values
            # approach the bound only slowly
            tol = 1e-2 * span[:, None]
            curved = self._curved_controls() if kinks else np.zeros(pr.nu, dtype=bool)
            for bound, other in ((pr.u_ub, pr.u_lb), (pr.u_lb, pr.u_ub)):
                near = np.abs(U - bound[:, None]) < tol
                near_other = np.abs(U - other[:, None]) < tol
                on = np.abs(U - bound[:, None]) < _ON_BOUND * span[:, None]
                for r in range(pr.nu):
                    # a control with curvature in H reaches its bound continuously:
                    # its LG values are on the bound or clearly off it, and the
                    # change is a kink; the others jump, and ring on the way
                    continuous = bool(curved[r] and not near_other[r].any())
                    row = on[r] if continuous else near[r]
                    if not row.any() or row.all():
                        continue
                    c = int(np.flatnonzero(row[1:] != row[:-1])[0])
                    kink = _kink(taus, U[r], float(bound[r]), on[r]) if continuous else None
                    changes.append((taus[c], taus[c + 1], kink))
        lay = self.layout
        Xs = nodes.X[:, lay.lg[off:off + g.n]]
        span = np.where(np.isfinite(pr.x_ub - pr.x_lb), pr.x_ub - pr.x_lb, 1.0 + np.abs(Xs).max())
        tolx = 1e-3 * span[:, None]
        flags = [np.abs(Xs - pr.x_ub[:, None]) < tolx, np.abs(Xs - pr.x_lb[:, None]) < tolx]
        if pr.nc:
            T = nodes.tf - nodes.t0
            t = nodes.t0 + T * lay.s_lg[off:off + g.n]
            P = np.repeat(nodes.p.reshape(-1, 1), g.n, axis=1)
            C = np.array(pr.f_path.map(g.n)(Xs, nodes.U[:, off:off + g.n], P, t.reshape(1, -1)))
            scale = 1.0 + np.abs(C).max()
            flags.append(np.abs(C - pr.path_ub[:, None]) < 1e-4 * scale)
            flags.append(np.abs(C - pr.path_lb[:, None]) < 1e-4 * scale)
        for fl in flags:
            for row in fl:
                if row.any() and not row.all():
                    c = int(np.flatnonzero(row[1:] != row[:-1])[0])
                    changes.append((taus[c], taus[c + 1], None))
        if not changes:
            return True, None, None
        lo, hi, kink = min(changes, key=lambda ch: ch[0])
        if kink is not None:
            return False, None, float((kink + 1) / 2)
        return False, (float((lo + 1) / 2), float((hi + 1) / 2)), None
