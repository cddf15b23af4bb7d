"""ffspace's own SQP method on ProxQP (proxsuite's sparse backend).

Why an own loop rather than CasADi's ``sqpmethod`` with its ``proxqp``
plugin (measured in ``benchmarks/bench_sqp.py``, docs/explanation/gpm.md): CasADi's
interface sets the QP up from scratch at every iteration, and with the exact
Hessian its convexification either crawled or aborted.  Here

* the QP's sparsity (Hessian, equality and inequality matrices) is given to
  ProxQP once per NLP (one mesh); each iteration updates values only;
* every QP is warm-started: the primal from a zero step, the duals from the
  current multipliers (which the QP's solution differs little from near a
  solution, so the QP takes a few ProxQP iterations);
* the fixed variables' columns are left out of the QP's constraint matrices
  (a fixed ``tf`` would make dense columns, which ProxQP's factorisation does
  not survive);
* ProxQP's penalties and proximal weight follow the KKT error (its defaults
  far from a solution, stiff near one: 1-3 ProxQP iterations per QP);
* the Hessian is the exact Lagrangian Hessian, taken from the transcription's
  structured derivatives when the NLP dict brings them; ``H + delta I`` with
  the smallest delta for which an inertia test (a sparse LU of
  ``H + J'J / reg``, ``J`` the equality and active rows) shows the QP convex
  on the null space of its active constraints, as IPOPT's inertia
  correction; a QP that still fails gets the delta that makes it convex on
  the null space of the equalities alone, then larger tries;
* the objective is scaled up when it is far below 1 (the tolerances and delta
  are absolute);
* the globalisation is an l1 merit function with Armijo backtracking, and a
  second-order correction (one more QP with the constraints re-linearised at
  the trial point, same matrices) when the full step is rejected: that is
  where the Maratos effect shows.

The solver object is a drop-in for the ``casadi.Function`` that
:func:`~ffspace.ocp.solvers.make_solver` returns: called with ``x0, p, lbx,
ubx, lbg, ubg, lam_x0, lam_g0`` it returns ``x, f, g, lam_x, lam_g`` with
CasADi's (and IPOPT's) multiplier convention (Lagrangian ``f + lam_g' g +
lam_x' x``: positive at an active upper bound), which is also ProxQP's; its
``stats()`` gives ``return_status``, ``success`` and ``iter_count`` and the
counts and times of the QP solves.
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from ..errors import SolverError

__all__ = ["SQP_DEFAULTS", "ProxqpSQP"]

#: Options of :class:`ProxqpSQP` (``solver_options`` merge over them).
SQP_DEFAULTS: dict[str, Any] = {
    "objective_scale": "auto",  # the SQP minimises this times f (its tolerances and delta are absolute);
                                # "auto": 1 / |f(x0)| if that is below 0.1, or when |f| < 0.1 after
                                # the first iteration, a restart on f / |f| (attitude objective,
                                # J ~ 1e-3: 8 instead of 149 iterations on the paper's first mesh,
                                # to IPOPT's optimum)
    "max_iter": 300,            # SQP iterations (then "Maximum_Iterations_Exceeded", a failure)
    "tol_pr": 1e-9,             # max violation of the (scaled) constraints and bounds
    "tol_du": 1e-8,             # max |grad L|, times IPOPT's s_d = max(1, mean |multiplier| / 100)
    "acceptable_tol_pr": 1e-8,  # a line-search stall within these counts as converged ...
    "acceptable_tol_du": 1e-6,  # ... ("Solved_To_Acceptable_Level", as IPOPT's acceptable_tol) ...
    "acceptable_iter": 4,       # ... and so do this many iterations in a row within them
    "qp_eps_abs": 1e-11,        # ProxQP's absolute tolerance for each QP
    "qp_eps_factor": 1e-6,      # ... or this times the KKT error, if larger (at most 1e-6; 1e-4: 17 instead
                                # of 14 SQP iterations on the paper problem, effort)
    "qp_max_iter": 400,         # ProxQP iterations of a cold-started QP
    "qp_warm_max_iter": 60,     # ProxQP iterations of the warm-started try (then a cold start)
    "convexify": "none",        # per-block eigenvalues of the Lagrangian Hessian: none | reflect | clip
    "eig_floor": 1e-8,          # smallest eigenvalue a convexified block keeps
    "max_block": 64,            # blocks up to this size are convexified (larger ones: delta I only)
    "curvature": 1e-8,          # kappa: a step needs d' H d >= kappa |d|^2 ...
    "delta_init": 1e-4,         # ... else H + delta I, delta from here ...
    "delta_growth": 100.0,      # ... times this per failed try (each costs a QP solve) ...
    "delta_max": 1e8,           # ... up to this (then the iteration fails)
    "inertia": True,            # delta from inertia tests of the KKT matrix (sparse LU), not failed QPs
    "inertia_reg": 1e-7,        # -this on the KKT's constraint block: definiteness of H + A'A / this
    "elastic_delta": 1.0,       # still "infeasible" at this delta: a relaxed linearisation
    "qp_rho": (1e-6, 1e-3),     # ProxQP's proximal weight (its default 1e-6): in this range, 10 x the
                                # equality penalty (1e-3 far from a solution, where the Hessian can be
                                # singular: 3x fewer iterations; 1e-6 near one: 1-2 iterations per QP)
    "qp_mu_eq": (1e-7, 1e-3),   # ProxQP's initial equality penalty (its default 1e-3): in this range,
                                # qp_mu_factor times the KKT error (stiff near a solution, where the
                                # warm start is good: 1-3 ProxQP iterations instead of 10-20)
    "qp_mu_factor": 1e-2,
    "qp_mu_ratio": 100.0,       # inequality penalty = this times the equality one (ProxQP's 1e-1 : 1e-3)
    "qp_max_iter_in": 20,       # ProxQP inner iterations per outer one (a failing QP fails sooner)
    "armijo": 1e-4,             # sufficient decrease of the merit function
    "merit_noise": 1e-13,       # relative rounding level of the merit function (steps below it pass)
    "min_step": 1e-10,          # smallest line-search step before "stalled"
    "short_step": 1e-2,         # a step shorter than this is retried with more regularisation ...
    "short_step_retries": 2,    # ... this many times (delta 10x each)
    "soc": True,                # second-order correction when the full step is rejected
    "penalty_margin": 1e-6,     # nu >= |lam|_inf + margin (l1 merit)
    "update_preconditioner": False,  # ProxQP's equilibration: computed on the first QP only
}

_INF = 1e20  # ProxQP takes large finite values for absent bounds
_SMALL_F = 0.1  # objective_scale "auto": an |f| below this is scaled up to 1

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
#: A SciPy sparse matrix (SciPy ships no type information).
Sparse = Any
#: One QP's step and multipliers: ``(d, lam_g, lam_x)``.
QPStep = tuple[FloatArray, FloatArray, FloatArray]


def _csc_from_sparsity(sp: ca.Sparsity, values: FloatArray) -> Sparse:
    import scipy.sparse

    colind, row = sp.get_ccs()
    return scipy.sparse.csc_matrix((values, np.asarray(row), np.asarray(colind)), shape=(sp.size1(), sp.size2()))


class _Stacked:
    """A CSC matrix made of selected rows of a CasADi-pattern matrix and identity rows.

    Built once: ``values(nz)`` maps the source nonzeros (CasADi's column-major
    order) to the stacked matrix's data without any sparse algebra per call.
    """

    def __init__(self, sp: ca.Sparsity, rows: IntArray, ident_cols: IntArray, n: int, drop_cols: IntArray):
        import scipy.sparse

        nnz = sp.nnz()
        # tag each source nonzero with its (1-based) index, then select rows
        tagged = _csc_from_sparsity(sp, np.arange(1, nnz + 1, dtype=float)).tocsr()
        sel = tagged[rows, :] if rows.size else scipy.sparse.csr_matrix((0, n))
        if drop_cols.size:
            keep = np.ones(n)
            keep[drop_cols] = 0.0
            sel = (sel @ scipy.sparse.diags(keep)).tocsr()
            sel.eliminate_zeros()
        # identity rows are tagged with negative numbers -1, -2, ...
        eye = scipy.sparse.csr_matrix((-np.arange(1, ident_cols.size + 1, dtype=float),
                                       (np.arange(ident_cols.size), ident_cols)), shape=(ident_cols.size, n))
        full = scipy.sparse.vstack([sel, eye], format="csc")
        full.sort_indices()
        tags = full.data.astype(np.int64)
        self.matrix = full
        self.src = np.where(tags > 0, tags - 1, 0)
        self.is_ident = tags < 0
        self.shape = full.shape

    def values(self, nz: FloatArray) -> Sparse:
        m = self.matrix
        m.data = np.where(self.is_ident, 1.0, nz[self.src]) if self.src.size else m.data
        return m

    def mask(self) -> Sparse:
        out = self.matrix.copy()
        out.data = np.ones_like(out.data)
        return out.astype(bool)


class ProxqpSQP:
    """SQP on ProxQP for the NLP ``min f(x) s.t. lbg <= g(x) <= ubg, lbx <= x <= ubx``.

    Parameters
    ----------
    nlp
        CasADi NLP dict ``{x, f, g}`` (optionally ``p``); the extra key
        ``"derivatives"`` (a
        :class:`~ffspace.ocp._derivatives.StructuredDerivatives`) supplies the
        gradient, Jacobian and Lagrangian Hessian, else they are formed by
        CasADi's AD; ``"expand"`` expands those functions to SX.
    options
        Over :data:`SQP_DEFAULTS`.
    verbose
        Print one line per iteration.

    Raises
    ------
    SolverError
        An unknown option.
    """

    def __init__(self, nlp: dict[str, Any], options: dict[str, Any] | None = None, verbose: bool = False):
        nlp = dict(nlp)
        unknown = sorted(set(options or {}) - set(SQP_DEFAULTS))
        if unknown:
            raise SolverError(f"solver 'sqp-proxqp': unknown option(s) {unknown}; valid: {sorted(SQP_DEFAULTS)}")
        self.opts = {**SQP_DEFAULTS, **(options or {})}
        scale = self.opts["objective_scale"]
        if scale != "auto" and not (isinstance(scale, (int, float)) and np.isfinite(scale) and scale > 0):
            raise SolverError(f"solver 'sqp-proxqp': option 'objective_scale' must be 'auto' or a positive "
                              f"number, got {scale!r}")
        self.verbose = bool(verbose)
        expand = bool(nlp.pop("expand", False))
        derivs = nlp.pop("derivatives", None)
        x = nlp["x"]
        p = nlp.get("p", type(x).sym("p", 0))
        f, g = nlp["f"], nlp.get("g", type(x)(0, 1))
        self.nx, self.ng, self.np = int(x.numel()), int(g.numel()), int(p.numel())
        fg = ca.Function("sqp_fg", [x, p], [f, g])
        if derivs is not None:
            grad_f, jac_g, hess = derivs.grad_f, derivs.jac_g, derivs.hess_lag_triu
        else:
            lam_f, lam_g = type(x).sym("lam_f"), type(x).sym("lam_g", self.ng)
            grad_f = ca.Function("sqp_grad_f", [x, p], [f, ca.gradient(f, x)])
            jac_g = ca.Function("sqp_jac_g", [x, p], [g, ca.jacobian(g, x)])
            H = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])
            hess = ca.Function("sqp_hess", [x, p, lam_f, lam_g], [H])
        if expand:
            fg, grad_f, jac_g, hess = (fn.expand() if fn.is_a("MXFunction") else fn
                                       for fn in (fg, grad_f, jac_g, hess))
        self._fg, self._grad_f, self._jac_g, self._hess = fg, grad_f, jac_g, hess
        self.jac_sp = jac_g.sparsity_out(1)
        self.hess_sp_lag = hess.sparsity_out(0)
        self._stats: dict[str, Any] = {}
        self._structure: _QPStructure | None = None

    # ---- casadi.Function-like surface ------------------------------------------------------
    def stats(self) -> dict[str, Any]:
        """Statistics of the last call (``return_status``, ``success``, ``iter_count``, QP counts/times)."""
        return dict(self._stats)

    def __call__(self, x0: Any = None, p: Any = None, lbx: Any = None, ubx: Any = None, lbg: Any = None,
                 ubg: Any = None, lam_x0: Any = None, lam_g0: Any = None) -> dict[str, Any]:
        """Solve from ``x0``; the arguments and results of a CasADi ``nlpsol`` call."""
        n, m = self.nx, self.ng

        def vec(v: Any, size: int, fill: float) -> FloatArray:
            if v is None:
                return np.full(size, fill, dtype=float)
            a = np.asarray(v, dtype=float).ravel()
            return np.full(size, a[0]) if a.size == 1 and size != 1 else a

        x = vec(x0, n, 0.0)
        par = vec(p, self.np, 0.0)
        lbx, ubx = vec(lbx, n, -np.inf), vec(ubx, n, np.inf)
        lbg, ubg = vec(lbg, m, -np.inf), vec(ubg, m, np.inf)
        lam_g = vec(lam_g0, m, 0.0)
        lam_x = vec(lam_x0, n, 0.0).copy()  # its fixed components are written in place
        given = self.opts["objective_scale"]
        auto = given == "auto"
        w = 1.0 if auto else float(given)
        if auto:
            # a start at a small objective value (a refined mesh, a re-solve) is scaled at once
            f0 = abs(float(self._fg(np.clip(x, lbx, ubx), par)[0]))
            if 1e-9 < f0 < _SMALL_F:  # (a value within rounding of 0, as at a guess at rest, tells nothing)
                w, auto = min(1.0 / f0, 1e6), False
        out = self._solve(x, par, lbx, ubx, lbg, ubg, lam_x * w, lam_g * w, w, probe=auto)
        if self._stats["return_status"] == "probe":
            # |f| far below 1 after the first step (the guess's value can be 0):
            # the tolerances and the regularisation are absolute, so start again
            # on f / |f| (the first step's cost is counted in the stats)
            first = self._stats
            w = min(1.0 / abs(float(out["f"])), 1e6)
            assert self._structure is not None
            self._structure.initialised = False  # ProxQP's equilibration for the new scale
            out = self._solve(x, par, lbx, ubx, lbg, ubg, lam_x * w, lam_g * w, w)
            for key, value in first.items():
                if key.startswith(("n_", "t_")) and key != "t_per_qp" and isinstance(value, (int, float)):
                    self._stats[key] += value
            self._stats["iter_count"] += first["iter_count"]
            self._stats["n_scale_restarts"] = 1
        # the SQP minimised w f: its multipliers are w times f's
        out["f"], out["lam_x"], out["lam_g"] = out["f"] / w, out["lam_x"] / w, out["lam_g"] / w
        return out

    # ---- the method --------------------------------------------------------------------------
    def _setup_qp(self, lbx: FloatArray, ubx: FloatArray, lbg: FloatArray, ubg: FloatArray) -> "_QPStructure":
        """The QP structure for these bounds (built once, reused while the bounds' kinds stay the same).

        Only which variables are fixed or bounded and which rows are
        equalities shape the QP; the bound values enter its right-hand sides,
        so a re-solve with moved bounds (a new target) keeps the ProxQP
        instance (and its warm start).
        """
        key = ((lbx == ubx).tobytes(), (np.isfinite(lbx) | np.isfinite(ubx)).tobytes(), (lbg == ubg).tobytes())
        if self._structure is None or self._structure.key != key:
            self._structure = _QPStructure(key, self, lbx, ubx, lbg, ubg)
        return self._structure

    def _solve(self, x: FloatArray, par: FloatArray, lbx: FloatArray, ubx: FloatArray, lbg: FloatArray,
               ubg: FloatArray, lam_x: FloatArray, lam_g: FloatArray, w_f: float,
               probe: bool = False) -> dict[str, Any]:
        import scipy.sparse
        from proxsuite import proxqp

        o = self.opts
        t_start = time.perf_counter()
        times = {"t_eval": 0.0, "t_qp": 0.0, "t_setup": 0.0, "t_convexify": 0.0, "t_inertia": 0.0}
        counts = {"n_qp": 0, "n_qp_iter": 0, "n_qp_cold": 0, "n_soc": 0, "n_soc_accepted": 0,
                  "n_convexified": 0, "n_regularised": 0, "n_short_step_retries": 0, "n_relaxed": 0,
                  "n_noise_steps": 0, "n_f_eval": 0, "n_deriv_eval": 0, "n_inertia": 0, "n_convex_global": 0}
        t0 = time.perf_counter()
        st = self._setup_qp(lbx, ubx, lbg, ubg)
        times["t_setup"] += time.perf_counter() - t0
        qp, eq_rows, in_rows, boxed, fixed = st.qp, st.eq_rows, st.in_rows, st.boxed, st.fixed
        x = np.clip(x, lbx, ubx)  # bounds are linear: every iterate keeps them
        n_eq, n_in = st.n_eq, st.n_in
        lbx_b = np.where(np.isfinite(lbx[boxed]), lbx[boxed], -_INF)
        ubx_b = np.where(np.isfinite(ubx[boxed]), ubx[boxed], _INF)
        lbg_i = np.where(np.isfinite(lbg[in_rows]), lbg[in_rows], -_INF)
        ubg_i = np.where(np.isfinite(ubg[in_rows]), ubg[in_rows], _INF)
        Jsp = self.jac_sp

        def f_g(xv: FloatArray) -> tuple[float, FloatArray]:
            t = time.perf_counter()
            fv, gv = self._fg(xv, par)
            times["t_eval"] += time.perf_counter() - t
            counts["n_f_eval"] += 1
            return w_f * float(fv), np.asarray(gv, dtype=float).ravel()

        def violation(gv: FloatArray) -> FloatArray:
            return np.maximum(np.maximum(lbg - gv, gv - ubg), 0.0)

        def derivatives(xv: FloatArray,
                        lam: FloatArray) -> tuple[float, FloatArray, FloatArray, FloatArray, FloatArray]:
            t = time.perf_counter()
            fv, grad = self._grad_f(xv, par)
            gv, jac = self._jac_g(xv, par)
            hess = self._hess(xv, par, w_f, lam)
            times["t_eval"] += time.perf_counter() - t
            counts["n_deriv_eval"] += 1
            return (w_f * float(fv), w_f * np.asarray(grad, dtype=float).ravel(), np.asarray(gv, dtype=float).ravel(),
                    np.asarray(jac.nonzeros()), np.asarray(hess.nonzeros()))

        def rhs(gv: FloatArray, relax: float = 1.0) -> tuple[FloatArray | None, FloatArray | None, FloatArray | None]:
            # relax < 1: only that fraction of each violation is to be removed
            # (Powell's relaxation; d = 0 is feasible for relax = 0)
            lo_g, hi_g = lbg_i - gv[in_rows], ubg_i - gv[in_rows]
            lo_g = np.where(lo_g > 0, relax * lo_g, lo_g)
            hi_g = np.where(hi_g < 0, relax * hi_g, hi_g)
            b = np.concatenate([relax * (lbg[eq_rows] - gv[eq_rows]), np.zeros(fixed.size)])
            lo = np.concatenate([lo_g, lbx_b - x[boxed]])
            hi = np.concatenate([hi_g, ubx_b - x[boxed]])
            return (b if n_eq else None), (lo if n_in else None), (hi if n_in else None)

        def qp_run(y0: FloatArray, z0: FloatArray) -> bool:
            t = time.perf_counter()
            qp.solve(np.zeros(self.nx), y0, z0)
            times["t_qp"] += time.perf_counter() - t
            counts["n_qp"] += 1
            counts["n_qp_iter"] += int(qp.results.info.iter)
            return qp.results.info.status in (proxqp.QPSolverOutput.PROXQP_SOLVED,
                                              proxqp.QPSolverOutput.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE)

        def qp_solve(H: Sparse, grad: FloatArray, Jnz: FloatArray, gv: FloatArray, lam_g_now: FloatArray,
                     lam_x_now: FloatArray, new_matrices: bool, relax: float = 1.0) -> QPStep | None:
            """Step and QP multipliers (lam_g, lam_x); None if ProxQP did not solve it."""
            b, lo, hi = rhs(gv, relax)
            if new_matrices:
                Am = st.A.values(Jnz) if n_eq else None
                Cm = st.C.values(Jnz) if n_in else None
                if not st.initialised:
                    qp.init(H, grad, Am, b, Cm, lo, hi, rho=rho, mu_eq=mu_eq,
                            mu_in=mu_eq * float(o["qp_mu_ratio"]))
                    st.initialised = True
                else:
                    qp.update(H=H, g=grad, A=Am, b=b, C=Cm, l=lo, u=hi,
                              update_preconditioner=bool(o["update_preconditioner"]), rho=rho, mu_eq=mu_eq,
                              mu_in=mu_eq * float(o["qp_mu_ratio"]))
            else:  # same matrices, new right-hand sides (second-order correction)
                qp.update(b=b, l=lo, u=hi)
            # dual warm start: the current multipliers; if that fails (a poor
            # guess after a long step can make ProxQP crawl), a cold start
            y0 = np.concatenate([lam_g_now[eq_rows], lam_x_now[fixed]])
            z0 = np.concatenate([lam_g_now[in_rows], lam_x_now[boxed]])
            qp.settings.max_iter = int(o["qp_warm_max_iter"])
            qp.settings.eps_abs = qp_eps
            ok = qp_run(y0, z0)
            # "infeasible" on a feasible linearisation is ProxQP's answer to a
            # non-convex QP: more regularisation, not a cold start, is the cure
            # (only for a regularised QP: an unregularised one that does not
            # converge is far more often non-convex than badly started)
            if not ok and delta_now[0] > 0.0 and \
                    qp.results.info.status == proxqp.QPSolverOutput.PROXQP_MAX_ITER_REACHED:
                counts["n_qp_cold"] += 1
                qp.settings.max_iter = int(o["qp_max_iter"])
                ok = qp_run(np.zeros(n_eq), np.zeros(n_in))
            if not ok:
                return None
            d = np.array(qp.results.x)
            y, z = np.asarray(qp.results.y), np.asarray(qp.results.z)
            lg = np.zeros(self.ng)
            lg[eq_rows] = y[:eq_rows.size]
            lg[in_rows] = z[:in_rows.size]
            lx = np.zeros(self.nx)
            lx[fixed] = y[eq_rows.size:]
            lx[boxed] = z[in_rows.size:]
            return d, lg, lx

        def convex_step(Hbase: FloatArray, delta: float, grad: FloatArray, Jnz: FloatArray, gv: FloatArray,
                        lam_g: FloatArray, lam_x: FloatArray) -> tuple[QPStep | None, float]:
            """The QP step with H + delta I, delta chosen by inertia tests before any QP is tried.

            First the smallest delta (0, then delta_init x10) for which H + delta I
            is positive definite on the null space of the equality rows and the
            inequality rows active at the current multipliers (the QP's local
            convexity, which keeps Newton's convergence near a solution); if
            ProxQP does not solve that QP, the smallest delta (x4) that makes it
            convex on the whole null space of the equalities, where ProxQP
            converges whatever its active set; only then larger tries.
            """
            state["relax"] = 1.0
            use_inertia = bool(o["inertia"])
            z_act = np.concatenate([lam_g[in_rows], lam_x[boxed]]) != 0.0
            if use_inertia:
                delta = inertia_delta(Hbase, delta, Jnz, z_act, o["delta_init"], 10.0)
            tried_global = not use_inertia
            while True:
                delta_now[0] = delta
                Hq = Hbase.copy()
                Hq[st.diag_free] += delta
                st.H.data = Hq
                res = qp_solve(st.H, grad, Jnz, gv, lam_g, lam_x, True)
                if res is not None:
                    d = res[0]
                    if float(d @ _sym_mult(st.H, d)) >= o["curvature"] * float(d @ d):
                        return res, delta
                infeasible = qp.results.info.status == proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE
                if res is None and infeasible and delta >= o["elastic_delta"]:
                    # regularised and still infeasible: the linearisation is, not
                    # the QP's convexity (SNOPT would go elastic): ask the step to
                    # remove only a fraction of the violation
                    for relax in (0.5, 0.1, 0.01, 0.0):
                        counts["n_relaxed"] += 1
                        res = qp_solve(st.H, grad, Jnz, gv, lam_g, lam_x, False, relax=relax)
                        if res is not None:
                            state["relax"] = relax
                            return res, delta
                counts["n_regularised"] += 1
                if not tried_global:
                    tried_global = True
                    counts["n_convex_global"] += 1
                    delta = inertia_delta(Hbase, max(delta, o["delta_init"]), Jnz, None, o["delta_init"], 4.0)
                    continue
                delta = o["delta_init"] if delta == 0.0 else o["delta_growth"] * delta
                if delta > o["delta_max"]:
                    return None, delta

        def inertia_delta(Hbase: FloatArray, delta: float, Jnz: FloatArray, z_act: BoolArray | None,
                          delta_init: float, growth: float) -> float:
            """Smallest delta from ``delta`` on (times ``growth``) with the KKT inertia (n, m).

            ``z_act``: the inequality rows counted as equalities (None: none).
            """
            t = time.perf_counter()
            rows = st.A.values(Jnz) if n_eq else None
            if z_act is not None and z_act.any() and n_in:
                act = st.C.values(Jnz)[:, :].tocsr()[np.flatnonzero(z_act)]
                rows = act if rows is None else scipy.sparse.vstack([rows, act])
            Hq = Hbase.copy()
            H_up = st.H.copy()
            try:
                while delta <= o["delta_max"]:
                    counts["n_inertia"] += 1
                    H_up.data = Hq.copy()
                    H_up.data[st.diag_free] += delta
                    if _inertia_ok(H_up, rows, float(o["inertia_reg"])):
                        return delta
                    delta = delta_init if delta == 0.0 else growth * delta
                return delta
            finally:
                times["t_inertia"] += time.perf_counter() - t

        def line_search(d: FloatArray, nu: float, viol: FloatArray, lam_g_qp: FloatArray, lam_x_qp: FloatArray,
                        Jnz: FloatArray) -> tuple[bool, float, FloatArray | None]:
            """Armijo on the l1 merit function, with a second-order correction of the full step."""
            theta = float(viol.sum())
            phi0 = fx + nu * theta
            slope = float(grad @ d) - nu * state["relax"] * theta
            f_new, g_new = f_g(x + d)
            phi1 = f_new + nu * float(violation(g_new).sum())
            if phi1 <= phi0 + o["armijo"] * slope:
                return True, 1.0, x + d
            # near a solution the predicted decrease falls below the rounding of
            # the merit function itself: no test can see it; take the step
            # when the merit function is flat to rounding along it
            noise = o["merit_noise"] * max(1.0, abs(phi0))
            if -slope <= noise and phi1 - phi0 <= noise:
                counts["n_noise_steps"] += 1
                return True, 1.0, x + d
            if o["soc"]:
                # second-order correction: the constraints re-linearised at x + d
                counts["n_soc"] += 1
                g_soc = g_new - np.asarray(ca.mtimes(ca.DM(Jsp, Jnz), ca.DM(d))).ravel()
                res = qp_solve(st.H, grad, Jnz, g_soc, lam_g_qp, lam_x_qp, False)
                if res is not None:
                    x_soc = np.clip(x + res[0], lbx, ubx)
                    f_s, g_s = f_g(x_soc)
                    if f_s + nu * float(violation(g_s).sum()) <= phi0 + o["armijo"] * slope:
                        counts["n_soc_accepted"] += 1
                        return True, 1.0, x_soc
            alpha = 1.0
            while alpha >= o["min_step"]:
                alpha *= 0.5
                f_new, g_new = f_g(x + alpha * d)
                if f_new + nu * float(violation(g_new).sum()) <= phi0 + o["armijo"] * alpha * slope:
                    return True, alpha, x + alpha * d
            return False, alpha, None

        state = {"relax": 1.0}
        delta_now = [0.0]
        fx, grad, gv, Jnz, Hnz = derivatives(x, lam_g)
        nu = 0.0
        delta_last = 0.0
        alpha_last = 0.0
        n_acceptable = 0
        status, success = "Maximum_Iterations_Exceeded", False
        it = 0
        pr_inf = du_inf = np.inf
        while True:
            # ---- convergence test at the current iterate
            viol = violation(gv)
            pr_inf = float(viol.max(initial=0.0))
            grad_lag = grad + np.asarray(ca.mtimes(ca.DM(Jsp, Jnz).T, ca.DM(lam_g))).ravel()
            # a fixed variable's bound multiplier is whatever makes its
            # component of grad L vanish (the QP does not see its columns)
            lam_x[fixed] = -grad_lag[fixed]
            grad_lag = grad_lag + lam_x
            du_inf = float(np.abs(grad_lag).max(initial=0.0))
            # as IPOPT's s_d: large multipliers loosen the dual test
            s_d = max(1.0, (np.abs(lam_g).sum() + np.abs(lam_x).sum()) / max(1, self.ng + self.nx) / 100.0)
            if self.verbose:
                print(f"sqp {it:4d}  f {fx: .10e}  pr {pr_inf:.2e}  du {du_inf:.2e}  delta {delta_last:.1e}  "
                      f"nu {nu:.2e}  alpha {alpha_last:.1e}  qp {counts['n_qp']} ({counts['n_qp_iter']} it)")
            if pr_inf <= o["tol_pr"] and du_inf <= o["tol_du"] * s_d:
                status, success = "Solve_Succeeded", True
                break
            acceptable = pr_inf <= o["acceptable_tol_pr"] and du_inf <= o["acceptable_tol_du"] * s_d
            n_acceptable = n_acceptable + 1 if acceptable else 0
            if n_acceptable > o["acceptable_iter"]:
                status, success = "Solved_To_Acceptable_Level", True
                break
            if it >= o["max_iter"]:
                status = "Maximum_Iterations_Exceeded"
                break
            it += 1

            # ---- QP step on a convex model of the Lagrangian, solved as
            # accurately as the iterate deserves (inexact SQP far from a solution)
            # (but below the current violation: else the QP's own residual
            # hides the decrease of the merit function near a solution)
            qp_eps = float(np.clip(min(o["qp_eps_factor"] * max(pr_inf, du_inf), 0.01 * pr_inf),
                                   o["qp_eps_abs"], 1e-6))
            mu_lo, mu_hi = (float(v) for v in o["qp_mu_eq"])
            mu_eq = float(np.clip(o["qp_mu_factor"] * max(pr_inf, du_inf), mu_lo, mu_hi))
            rho_lo, rho_hi = (float(v) for v in o["qp_rho"])
            rho = float(np.clip(10.0 * mu_eq, rho_lo, rho_hi))
            qp.settings.default_mu_eq, qp.settings.default_mu_in = mu_eq, mu_eq * float(o["qp_mu_ratio"])
            t = time.perf_counter()
            Hbase, changed = st.convex_hessian(Hnz, o["convexify"], o["eig_floor"])
            times["t_convexify"] += time.perf_counter() - t
            counts["n_convexified"] += int(changed)
            delta = delta_last / 10.0 if delta_last > o["delta_init"] else 0.0
            short_retries = 0
            while True:
                step, delta = convex_step(Hbase, delta, grad, Jnz, gv, lam_g, lam_x)
                if step is None:
                    break
                d, lam_g_qp, lam_x_qp = step
                # Powell's update: the penalty follows the multipliers down as well as
                # up (a monotone one stays at the first QP's, often huge, multipliers
                # and then only feasibility counts: short steps for dozens of iterations)
                lam_max = float(np.abs(lam_g_qp).max(initial=0.0))
                nu_try = max(lam_max + o["penalty_margin"], 0.5 * (nu + lam_max))
                # and large enough that the step decreases the merit function's
                # model (Nocedal & Wright, eq. 18.36, rho = 1/2): the multipliers
                # of a relaxed QP alone can be too small for that
                removed = state["relax"] * float(viol.sum())
                if removed > 0.0:
                    model = float(grad @ d) + 0.5 * float(d @ _sym_mult(st.H, d))
                    nu_try = max(nu_try, 2.0 * model / removed)
                accepted, alpha, x_new = line_search(d, nu_try, viol, lam_g_qp, lam_x_qp, Jnz)
                if (accepted and alpha >= o["short_step"]) or short_retries >= o["short_step_retries"]:
                    break
                # a short step means a model too weakly convex along d (a huge
                # step in a direction of almost no curvature): regularise more
                short_retries += 1
                counts["n_short_step_retries"] += 1
                delta = max(o["delta_init"], 10.0 * delta)
            if step is None:
                status = "QP_Failure (no convex QP step up to delta_max)"
                break
            nu = nu_try
            delta_last = delta
            if not accepted:
                # as IPOPT's acceptable level: a stall close enough to a KKT point
                if pr_inf <= o["acceptable_tol_pr"] and du_inf <= o["acceptable_tol_du"] * s_d:
                    status, success = "Solved_To_Acceptable_Level", True
                else:
                    status = "Stalled (line search: no decrease of the merit function)"
                break
            assert x_new is not None  # accepted
            x = np.clip(x_new, lbx, ubx)
            alpha_last = alpha
            lam_g = lam_g + alpha * (lam_g_qp - lam_g)
            lam_x = lam_x + alpha * (lam_x_qp - lam_x)
            fx, grad, gv, Jnz, Hnz = derivatives(x, lam_g)
            if probe and it == 1 and 0.0 < abs(fx) < _SMALL_F:
                status = "probe"  # the caller starts again with f scaled
                break

        wall = time.perf_counter() - t_start
        self._stats = {
            "return_status": status, "success": success, "iter_count": it, "objective_scale": w_f,
            "pr_inf": pr_inf, "du_inf": du_inf, "t_wall": wall, **times, **counts,
            "t_per_qp": times["t_qp"] / max(1, counts["n_qp"]),
            "qp_size": {"n": self.nx, "n_eq": int(n_eq), "n_in": int(n_in),
                        "nnz_H": int(st.H.nnz), "nnz_J": int(Jsp.nnz())},
        }
        # casadi.DM as from a CasADi solver (column vectors; float() works on f)
        return {"x": ca.DM(x), "f": ca.DM(fx), "g": ca.DM(gv), "lam_x": ca.DM(lam_x), "lam_g": ca.DM(lam_g)}


class _QPStructure:
    """What is fixed for one NLP and one set of bounds: row split, patterns, ProxQP instance.

    Rows: the equality rows of ``g`` and the fixed variables (``lbx == ubx``)
    are ProxQP's ``A``; the other rows of ``g`` and the variables with a finite
    bound are its ``C``.  Hessian: the Lagrangian's upper triangle on the free
    variables, the whole diagonal, and every small connected block of the
    Hessian's graph dense (the per-node blocks of the transcription when the
    times are fixed), so that a block can be convexified in place.
    """

    def __init__(self, key: tuple[bytes, ...], sqp: "ProxqpSQP", lbx: FloatArray, ubx: FloatArray, lbg: FloatArray,
                 ubg: FloatArray):
        import scipy.sparse
        from proxsuite import proxqp
        from scipy.sparse.csgraph import connected_components

        self.key = key
        n = sqp.nx
        self.fixed = np.flatnonzero(lbx == ubx)
        free = np.ones(n, dtype=bool)
        free[self.fixed] = False
        self.eq_rows = np.flatnonzero(lbg == ubg)
        self.in_rows = np.flatnonzero(lbg != ubg)
        self.boxed = np.flatnonzero((np.isfinite(lbx) | np.isfinite(ubx)) & free)
        # the fixed variables' columns are left out of the Jacobian rows (their
        # step is 0 by an identity row): with a fixed t0 or tf, those columns
        # meet every collocation row, and ProxQP's factorisation fills in
        # completely (UR5 on a spatial base: 0.9 s per ProxQP iteration with
        # them, 0.1 s without); their bound multipliers come from
        # stationarity instead (``_solve``)
        self.A = _Stacked(sqp.jac_sp, self.eq_rows, self.fixed, n, self.fixed)
        self.C = _Stacked(sqp.jac_sp, self.in_rows, self.boxed, n, self.fixed)
        self.n_eq, self.n_in = self.A.shape[0], self.C.shape[0]

        # ---- Hessian pattern
        hr, hc = (np.asarray(a, dtype=np.int64) for a in sqp.hess_sp_lag.get_triplet())
        keep = free[hr] & free[hc]
        self.h_keep = np.flatnonzero(keep)
        off = keep & (hr != hc)
        adj = scipy.sparse.coo_matrix((np.ones(int(off.sum())), (hr[off], hc[off])), shape=(n, n))
        n_comp, label = connected_components(adj, directed=False)
        label = np.where(free, label, -1)
        sizes = np.bincount(label[free], minlength=n_comp)
        max_block = int(sqp.opts["max_block"])
        blocks: dict[int, list[np.ndarray]] = {}
        order = np.argsort(label, kind="stable")
        starts = np.searchsorted(label[order], np.arange(n_comp))
        for c in np.flatnonzero((sizes > 0) & (sizes <= max_block)):
            members = order[starts[c]:starts[c] + sizes[c]]
            blocks.setdefault(int(sizes[c]), []).append(members)
        rows, cols = [hr[keep], np.arange(n)], [hc[keep], np.arange(n)]
        for size, comps in blocks.items():
            M = np.asarray(comps)  # (k, size)
            a, b = np.triu_indices(size)
            rows.append(np.minimum(M[:, a], M[:, b]).ravel())
            cols.append(np.maximum(M[:, a], M[:, b]).ravel())
        r_all, c_all = np.concatenate(rows), np.concatenate(cols)
        keys = np.unique(c_all * n + r_all)  # column-major: CSC order
        kc, kr = np.divmod(keys, n)
        colptr = np.searchsorted(kc, np.arange(n + 1))
        self.H = scipy.sparse.csc_matrix((np.ones(keys.size), kr, colptr), shape=(n, n))

        def pos(r: IntArray, c: IntArray) -> IntArray:
            lo, hi = np.minimum(r, c), np.maximum(r, c)
            return np.searchsorted(keys, hi * n + lo)

        self.h_pos = pos(hr[keep], hc[keep])
        self.diag_free = pos(np.flatnonzero(free), np.flatnonzero(free))
        self.diag_fixed = pos(self.fixed, self.fixed)
        # per block size: (k, s, s) positions of the symmetric dense blocks
        self.block_pos = [pos(np.asarray(c)[:, :, None], np.asarray(c)[:, None, :]) for c in blocks.values()]
        self.n_blocks = sum(len(c) for c in blocks.values())
        self.largest_free_block = int(sizes.max(initial=0))

        self.qp = qp = proxqp.sparse.QP(self.H.astype(bool), self.A.mask(), self.C.mask())
        s = qp.settings
        s.eps_abs, s.eps_rel = float(sqp.opts["qp_eps_abs"]), 0.0
        s.verbose = False
        s.max_iter_in = int(sqp.opts["qp_max_iter_in"])
        s.initial_guess = proxqp.InitialGuess.WARM_START
        s.compute_timings = False
        self.initialised = False

    def convex_hessian(self, hess_nz: np.ndarray, mode: str, floor: float) -> tuple[np.ndarray, bool]:
        """QP Hessian values: the Lagrangian's, each small block made positive (semi)definite.

        ``mode``: ``"reflect"`` (eigenvalues ``max(|w|, floor)``), ``"clip"``
        (``max(w, floor)``) or ``"none"``.  Returns the values and whether any
        block was changed.
        """
        H = np.zeros(self.H.nnz)
        H[self.h_pos] = hess_nz[self.h_keep]
        H[self.diag_fixed] = 1.0  # fixed variables: d = 0 by an equality row anyway
        changed = False
        if mode == "none":
            return H, changed
        for P in self.block_pos:
            B = H[P]  # (k, s, s), symmetric
            w, V = np.linalg.eigh(B)
            bad = w < 0.0  # zero curvature (a state entering linearly) is left alone
            if not bad.any():
                continue
            rows = bad.any(axis=1)
            w2 = np.abs(w[rows]) if mode == "reflect" else w[rows]
            w2 = np.maximum(w2, floor)
            Vb = V[rows]
            H[P[rows]] = np.einsum("kij,kj,klj->kil", Vb, w2, Vb)
            changed = True
        return H, changed


def _inertia_ok(H_triu: Sparse, rows: Sparse | None, reg: float) -> bool:
    """Whether ``H + J'J / reg`` is positive definite (the KKT matrix ``[[H, J'], [J, -reg I]]`` has inertia (n, m, 0)).

    ``H`` on the null space of ``J`` is then positive definite (for ``reg``
    small), which is the QP's convexity on that subspace; the matrix is what
    ProxQP factorises with its stiffest penalty.  A sparse LU with diagonal
    pivots only (SuperLU, symmetric mode) has positive pivots exactly when the
    matrix is positive definite; a pivot that is not positive, or one that
    forced an off-diagonal pivot (zero), means it is not.
    """
    import scipy.sparse
    import scipy.sparse.linalg

    M = H_triu + H_triu.T - scipy.sparse.diags(H_triu.diagonal())
    if rows is not None and rows.shape[0]:
        M = M + (rows.T @ rows) / reg
    try:
        lu = scipy.sparse.linalg.splu(M.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                      options={"SymmetricMode": True})
    except RuntimeError:  # exactly singular
        return False
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return False
    return bool(np.all(lu.U.diagonal() > 0.0))


def _sym_mult(H_triu: Sparse, d: FloatArray) -> FloatArray:
    """``H d`` for a matrix given by its upper triangle."""
    upper = H_triu @ d
    return np.asarray(upper + H_triu.T @ d - H_triu.diagonal() * d, dtype=float)
