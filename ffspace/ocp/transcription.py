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
CasADi's AD of the whole graph instead).  Where the unknowns sit is
:class:`~ffspace.ocp.layout.MeshLayout`; the initial guess is
:mod:`ffspace.ocp.guess`, the error estimate of a solved mesh
:mod:`ffspace.ocp.error_estimate`.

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

from typing import Any

import casadi as ca
import numpy as np

from ..errors import ChoiceError
from ._derivatives import StructuredDerivatives
from .layout import MeshLayout, NodeValues, layout_of
from .mesh import Mesh
from .nodes import gauss_matrices
from .problem import OptimalControlProblem
from .scaling import Scaling, auto_scale, constraint_scale
from .solution import Solution

__all__ = ["Transcription", "DERIVATIVES"]

#: Choices of ``derivatives=``: how the NLP's first and second derivatives are formed.
DERIVATIVES = ("auto", "structured", "casadi")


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
    mode_penalty
        Weight ``rho`` of a penalty on motion the mesh does not resolve (0: none): the cost
        gains ``rho |J(guess)| sum_k sum_i (a_ki / s_i)^2``, where ``a_ki`` is the highest
        Legendre coefficient of state ``i``'s polynomial on interval ``k`` and ``s_i`` its
        scale.  On a resolved motion these coefficients fall as fast as the error estimate
        (spectrally), so the penalty vanishes with the mesh (the paper's optimum moves by
        1e-12 relative); a motion that satisfies the dynamics at the LG points only,
        oscillating between them, pays for it (see :attr:`MeshRefinement.mode_penalty`).
        The reported objective leaves it out (:meth:`penalty_value`).
    bound_end_controls
        Keep the control polynomials at ``t0`` and ``tf`` in their boxes (linear rows after the
        others).  GPM has no LG point there: the interpolant extrapolates past the outermost
        ones, and a control that leaves its box there is clipped by the interpolant, a kink that
        the re-simulation meets and the error estimate does not.  Off by default: when the
        control's bound is active at an end, the rows pull its LG values off their converged
        ones (the brachistochrone's minimum time by 1e-7); :func:`ffspace.ocp.solve` turns it on
        when the re-simulation misses in the first or last interval for that reason.
    """

    def __init__(self, problem: OptimalControlProblem, mesh: Mesh, guess: NodeValues,
                 scaling: Scaling | str = "auto", expand: bool | str = "auto",
                 derivatives: str = "auto", mode_penalty: float = 0.0, bound_end_controls: bool = False) -> None:
        if isinstance(scaling, str) and scaling not in ("auto", "none"):
            raise ChoiceError("scaling", scaling, ["auto", "none", "Scaling(...)"])
        if derivatives not in DERIVATIVES:
            raise ChoiceError("derivatives", derivatives, list(DERIVATIVES))
        self.problem = problem
        self.mesh = mesh
        self.layout = layout_of(mesh)
        given = scaling if isinstance(scaling, Scaling) else Scaling()
        self._scale_variables(guess, scaling, given)
        self.mode_penalty = float(mode_penalty)
        self.bound_end_controls = bool(bound_end_controls)
        self.lbz, self.ubz = self._variable_bounds()
        zs = ca.MX.sym("z", self.nz)
        J, g = self._expressions(zs, guess, scaling, given)
        self.expand = _expand_choice(problem, self.layout, expand)
        # dense: a constant cost (a phase of a multi-phase problem without one of its own) is a
        # structural zero, which the solvers refuse
        self.nlp = {"x": zs, "f": ca.densify(J / self.obj_scale), "g": g}
        self.n_constraints = int(self.g_scale.size)
        self._zs, self._J, self._g = zs, J, g
        self.z0 = self.pack(guess)
        self.derivatives = None if derivatives == "casadi" else StructuredDerivatives(self)

    def _scale_variables(self, guess: NodeValues, spec: Scaling | str, given: Scaling) -> None:
        """Variable scales and shifts (from the boxes, else the guess) and the slices of ``z``."""
        pr, lay = self.problem, self.layout
        nx, nu, npar = pr.nx, pr.nu, pr.np
        mag_x = np.max(np.abs(guess.X), axis=1) if guess.X.size else np.ones(nx)
        mag_u = np.max(np.abs(guess.U), axis=1) if guess.U.size else np.ones(nu)
        sx, cx = auto_scale(spec, pr.x_lb, pr.x_ub, mag_x, given.states, "states")
        su, cu = auto_scale(spec, pr.u_lb, pr.u_ub, mag_u, given.controls, "controls")
        sp, cp = auto_scale(spec, pr.p_lb, pr.p_ub, np.abs(guess.p), given.parameters, "parameters")
        t_mag = max(1.0, abs(guess.t0), abs(guess.tf))
        if spec == "none":
            st = 1.0
        elif given.time is None:
            st = t_mag
        else:
            st = float(given.time)
        self.x_scale, self.u_scale, self.t_scale = sx, su, st
        n_X, n_U = nx * lay.n_points, nu * lay.n_lg
        self.slices: dict[str, Any] = {
            "X": slice(0, n_X), "U": slice(n_X, n_X + n_U),
            "p": slice(n_X + n_U, n_X + n_U + npar),
            "t0": n_X + n_U + npar, "tf": n_X + n_U + npar + 1,
        }
        self.nz = n_X + n_U + npar + 2
        self.z_scale = np.concatenate([np.tile(sx, lay.n_points), np.tile(su, lay.n_lg), sp, [st, st]])
        self.z_shift = np.concatenate([np.tile(cx, lay.n_points), np.tile(cu, lay.n_lg), cp, [0.0, 0.0]])

    def _variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on the unscaled variables: the boxes, the end-point boxes at the first and last point."""
        pr, lay = self.problem, self.layout
        eb = pr.endpoint_bounds()
        Xlb = np.repeat(pr.x_lb[:, None], lay.n_points, axis=1)
        Xub = np.repeat(pr.x_ub[:, None], lay.n_points, axis=1)
        Xlb[:, 0], Xub[:, 0] = eb["x0_lb"], eb["x0_ub"]
        Xlb[:, -1], Xub[:, -1] = eb["xf_lb"], eb["xf_ub"]
        lbz = np.concatenate([Xlb.T.ravel(), np.tile(pr.u_lb, lay.n_lg), pr.p_lb,
                              [pr.t0_box[0], pr.tf_box[0]]])
        ubz = np.concatenate([Xub.T.ravel(), np.tile(pr.u_ub, lay.n_lg), pr.p_ub,
                              [pr.t0_box[1], pr.tf_box[1]]])
        return lbz, ubz

    def _expressions(self, zs: ca.MX, guess: NodeValues, spec: Scaling | str,
                     given: Scaling) -> tuple[Any, ca.MX]:
        """Build the cost and the scaled constraint vector in the scaled variables ``zs``.

        Sets the row scales and bounds (``g_scale``, ``lbg``, ``ubg``), the
        objective scale, the row counts per block (``rows``) and whether a
        duration row closes the vector.
        """
        pr, lay = self.problem, self.layout
        nx = pr.nx
        sx, st = self.x_scale, self.t_scale
        z = ca.DM(self.z_scale) * zs + ca.DM(self.z_shift)
        X = ca.reshape(z[self.slices["X"]], nx, lay.n_points)
        U = ca.reshape(z[self.slices["U"]], pr.nu, lay.n_lg)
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
        J: Any = 0
        if pr.f_lagrange is not None:
            Lv = pr.f_lagrange.map(lay.n_lg)(X_lg, U, P, t_lg)
            J = J + (T / 2) * ca.mtimes(Lv, lay.cost_weights)
        if pr.f_mayer is not None:
            J = J + pr.f_mayer(X[:, 0], t0, X[:, -1], tf, p)
        self._mode_penalty(zs, X, J, guess, sx)
        if self.penalty is not None:
            J = J + self.penalty
        g_blocks = [ca.vec(defect), ca.vec(quad)]
        lbg = [np.zeros(nx * lay.n_lg), np.zeros(nx * lay.K)]
        ubg = [np.zeros(nx * lay.n_lg), np.zeros(nx * lay.K)]
        # defect and quadrature rows have the units of their state
        g_scale = [np.tile(sx, lay.n_lg), np.tile(sx, lay.K)]
        # numeric values of the constraint blocks at the guess, for their scaling
        Xg = guess.X
        tg_lg = guess.t0 + (guess.tf - guess.t0) * lay.s_lg
        Pg = np.repeat(guess.p.reshape(-1, 1), lay.n_lg, axis=1)
        if pr.nc and pr.f_path is not None:
            C = pr.f_path.map(lay.n_lg)(X_lg, U, P, t_lg)
            Cg = np.array(pr.f_path.map(lay.n_lg)(Xg[:, lay.lg], guess.U, Pg, tg_lg.reshape(1, -1)))
            mag = np.max(np.abs(Cg), axis=1)
            g_blocks.append(ca.vec(C))
            lbg.append(np.tile(pr.path_lb, lay.n_lg))
            ubg.append(np.tile(pr.path_ub, lay.n_lg))
            g_scale.append(np.tile(constraint_scale(given.path, pr.path_lb, pr.path_ub, mag, "path", spec),
                                   lay.n_lg))
        if pr.nb and pr.f_boundary is not None:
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
        # (bound_end_controls) p4-s2 under attitude: its end state 1.4e-4 off at an estimate of
        # 5.7e-7, 8e-9 with the extrapolated control unclipped.  Not at the interior breaks: a
        # switching interval's polynomial overshoots its ends by nature, and bounding it there
        # moved the LG values of bang-bang problems off their converged ones (switch detection).
        e_rows, e_cols, e_wts, e_ctrl = self._control_end_map()
        self.control_ends = (e_rows, e_cols, e_wts)
        n_ends = int(e_ctrl.size)
        if n_ends:
            A = ca.DM.triplet(e_rows.tolist(), e_cols.tolist(), ca.DM(e_wts), n_ends, self.nz)
            g_blocks.append(ca.mtimes(A, z))
            lbg.append(pr.u_lb[e_ctrl])
            ubg.append(pr.u_ub[e_ctrl])
            g_scale.append(self.u_scale[e_ctrl])
        self.g_scale = np.concatenate(g_scale)
        self.lbg = np.concatenate(lbg) / self.g_scale
        self.ubg = np.concatenate(ubg) / self.g_scale
        self.obj_scale = 1.0 if spec == "none" else float(given.objective)
        g = ca.vertcat(*g_blocks) / ca.DM(self.g_scale)
        self.rows = {"defect": nx * lay.n_lg, "quad": nx * lay.K, "path": pr.nc * lay.n_lg, "boundary": pr.nb,
                     "duration": int(self.has_duration_row), "control_ends": n_ends}
        return J, g

    def _control_end_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The bounded controls' polynomials at t0 and tf, as a linear map of ``z``.

        Returns ``(rows, cols, weights, control)``: the triplets of the map (columns index the
        unscaled ``z``) and, per row, the control it bounds.  An interval of one LG point has a
        constant control, already in its box.
        """
        pr, lay = self.problem, self.layout
        bounded = np.flatnonzero(np.isfinite(pr.u_lb) | np.isfinite(pr.u_ub)) if self.bound_end_controls \
            else np.zeros(0, dtype=int)
        rows, cols, wts, ctrl = [], [], [], []
        r, u0 = 0, self.slices["U"].start
        last = lay.K - 1
        offsets = np.cumsum([0] + [g.n for g in lay.gm])
        for k, end in ((0, -1.0), (last, 1.0)):
            g = lay.gm[k]
            if g.n < 2 or not bounded.size:
                continue
            weights = _lagrange_at(g.tau, np.array([end]))[0]
            for j in bounded:
                rows.append(np.full(g.n, r))
                cols.append(u0 + (offsets[k] + np.arange(g.n)) * pr.nu + j)
                wts.append(weights)
                ctrl.append(j)
                r += 1
        if not rows:
            empty = np.zeros(0, dtype=int)
            return empty, empty, np.zeros(0), empty
        return (np.concatenate(rows), np.concatenate(cols), np.concatenate(wts),
                np.asarray(ctrl, dtype=int))

    def _mode_penalty(self, zs: ca.MX, X: ca.MX, J: Any, guess: NodeValues, sx: np.ndarray) -> None:
        """Set ``penalty`` (an MX of ``zs``, or None) and its constant Hessian and gradient at zero.

        ``penalty_Q`` and ``penalty_b``, in the scaled variables: the penalty is quadratic in
        them, so :class:`~ffspace.ocp._derivatives.StructuredDerivatives` adds it exactly.
        Only the states: the controls of a bang-bang optimum jump inside an interval until a
        break lands on the switch, and a penalty on their modes would bias it until then.
        """
        self.penalty: Any = None
        self.penalty_Q: ca.DM | None = None
        self.penalty_b: ca.DM | None = None
        rho = self.mode_penalty
        if not rho > 0.0:
            return
        lay = self.layout
        terms = [ca.sumsqr(ca.mtimes(X[:, lay.start[k]:lay.start[k] + g.n + 1], ca.DM(_top_mode(g.support)))
                           / ca.DM(sx)) for k, g in enumerate(lay.gm)]
        # relative to the cost at the guess, so that rho means the same on any problem
        j_guess = float(ca.Function("j_guess", [zs], [J])(self.pack(guess)))
        P = rho * max(abs(j_guess), 1e-9) * ca.sum1(ca.vertcat(*terms))
        self.penalty = P
        Q, b, c = ca.Function("mode_penalty", [zs], [ca.hessian(P, zs)[0], ca.gradient(P, zs), P])(np.zeros(self.nz))
        self.penalty_Q, self.penalty_b, self._penalty_c = ca.sparsify(Q), ca.DM(b), float(c)

    def penalty_value(self, zs: np.ndarray) -> float:
        """The mode penalty at a (scaled) NLP point (0 without one): the cost minus it is the objective."""
        if self.penalty_Q is None or self.penalty_b is None:
            return 0.0
        z = ca.DM(np.asarray(zs, dtype=float).ravel())
        return float(0.5 * ca.dot(z, ca.mtimes(self.penalty_Q, z)) + ca.dot(self.penalty_b, z)) + self._penalty_c

    # ---- packing ------------------------------------------------------------------------
    def pack(self, nodes: NodeValues) -> np.ndarray:
        """Scaled NLP vector of node values."""
        z = np.concatenate([nodes.X.T.ravel(), nodes.U.T.ravel(), nodes.p, [nodes.t0, nodes.tf]])
        zs: np.ndarray = (z - self.z_shift) / self.z_scale
        return zs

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

    def warm_multipliers(self, previous: Solution) -> tuple[np.ndarray, np.ndarray]:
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
        parts.append(np.zeros(self.rows["control_ends"]))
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
        nodes = self.unpack(zs)
        T = nodes.tf - nodes.t0
        out: list[dict[str, Any]] = []
        z = np.asarray(zs).ravel() * self.z_scale + self.z_shift
        bviol = np.maximum(self.lbz - z, z - self.ubz)
        for idx in map(int, np.flatnonzero(bviol > tol)):
            out.append(self._describe_var(idx, z[idx], bviol[idx], nodes))
        for idx in map(int, np.flatnonzero(viol > tol)):
            out.append(self._describe_row(idx, gv[idx], lb[idx], ub[idx], viol[idx], nodes, T))
        out.sort(key=lambda d: -d["violation"])
        return out

    def _describe_var(self, idx: int, value: float, violation: float, nodes: NodeValues) -> dict[str, Any]:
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

    def _describe_row(self, idx: int, value: float, lower: float, upper: float, violation: float,
                      nodes: NodeValues, T: float) -> dict[str, Any]:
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
        elif (r := r - self.rows["boundary"]) < self.rows["duration"]:
            name = "duration tf - t0"
        else:
            r -= self.rows["duration"]
            j = int(self._control_end_map()[3][r])
            name = f"bound of control '{pr.control_names[j]}' extrapolated to t0 or tf"
        return {"constraint": name, "index": int(idx), "t": t, "value": float(value),
                "lower": float(lower), "upper": float(upper), "violation": float(violation)}


def end_controls_outside(problem: OptimalControlProblem, mesh: Mesh, U: np.ndarray, tol: float = 1e-9) -> bool:
    """Whether a bounded control's polynomial leaves its box at ``t0`` or ``tf`` (see ``bound_end_controls``).

    ``U`` holds the controls at the LG points (``nu x n_lg``).
    """
    if not problem.nu:
        return False
    first, last = mesh.degrees[0], mesh.degrees[-1]
    at_t0 = U[:, :first] @ _lagrange_at(gauss_matrices(first).tau, np.array([-1.0]))[0]
    at_tf = U[:, -last:] @ _lagrange_at(gauss_matrices(last).tau, np.array([1.0]))[0]
    slack = tol * (1.0 + np.abs(np.where(np.isfinite(problem.u_ub), problem.u_ub, 0.0)))
    ends = np.stack([at_t0, at_tf])  # 2 x nu
    return bool(np.any(ends > problem.u_ub + slack) or np.any(ends < problem.u_lb - slack))


def _lagrange_at(tau: np.ndarray, at: np.ndarray) -> np.ndarray:
    """``(len(at), len(tau))``: the Lagrange polynomials through ``tau`` evaluated at ``at``."""
    out = np.ones((at.size, tau.size))
    for i in range(tau.size):
        for j in range(tau.size):
            if j != i:
                out[:, i] *= (at - tau[j]) / (tau[i] - tau[j])
    return out


def _top_mode(tau: np.ndarray) -> np.ndarray:
    """Weights giving the highest Legendre coefficient of the polynomial through values at ``tau``."""
    V = np.polynomial.legendre.legvander(np.asarray(tau, dtype=float), tau.size - 1)
    out: np.ndarray = np.linalg.inv(V)[-1, :]
    return out


def _expand_choice(problem: OptimalControlProblem, layout: MeshLayout, expand: bool | str) -> bool:
    """Whether to expand the NLP graph to SX (``"auto"``: all functions SX and the expansion small)."""
    if expand == "auto":
        pr = problem
        cost = sum(f.n_instructions() for f in (pr.f_dynamics, pr.f_lagrange, pr.f_path)
                   if f is not None and f.is_a("SXFunction"))
        all_sx = all(f.is_a("SXFunction") for f in (pr.f_dynamics, pr.f_lagrange, pr.f_path,
                                                     pr.f_mayer, pr.f_boundary) if f is not None)
        # Expanding pays for cheap functions (faster evaluation), but the SX
        # Hessian of many expanded copies of a costly one takes seconds to
        # build (robot dynamics: 5 s build for 0.8 s saved), so keep it small.
        return bool(all_sx and cost * layout.n_lg < 5_000)
    return bool(expand)
