"""Exact NLP derivatives of the GPM transcription, assembled from per-node functions.

Every nonlinear term of the transcription depends on the variables of one
collocation node only — ``v_i = (x_i, u_i, p, t0, tf)`` at LG point ``i`` —
or on the end points ``w = (x(t0), t0, x(tf), tf, p)``; the differentiation
and quadrature matrices enter linearly.  So

* the constraint Jacobian is a constant (the linear part) plus, per node, the
  Jacobian of ``[(T/2) f; c]`` with respect to ``v_i``, spread over the
  defect, quadrature and path rows with constant weights;
* the Lagrangian Hessian is the sum over nodes of the Hessian of the node's
  share ``(T/2) (a_i L + m_i^T f) + n_i^T c`` (``a_i, m_i, n_i`` are linear in
  the NLP multipliers), plus the end points' share.

The node functions are differentiated symbolically once per problem (on SX
with common-subexpression elimination when the problem's functions are SX,
which shares the robot dynamics between ``f`` and ``L``), mapped over the
nodes, and their outputs are scattered into the NLP's sparse matrices by
constant sparse matrices built from the mesh.  Building a mesh's derivatives
is then index bookkeeping, and an evaluation runs one small dense function
per node instead of CasADi's AD through the whole graph.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from . import _compiled
from .layout import MeshLayout
from .mesh import Mesh
from .problem import OptimalControlProblem

__all__ = ["NodeFunctions", "built_node_functions", "node_functions", "DerivativeFunctions", "StructuredDerivatives",
           "ScaledNLP"]


class ScaledNLP(Protocol):
    """What :class:`StructuredDerivatives` reads of a transcription (:class:`~ffspace.ocp.transcription.Transcription`).

    Its variables ``nlp["x"]`` are the scaled unknowns ``zs``; the unscaled
    ones are ``z_scale * zs + z_shift``, laid out by ``slices``; the rows of
    ``nlp["g"]`` are divided by ``g_scale`` and the cost by ``obj_scale``.
    """

    problem: OptimalControlProblem
    mesh: Mesh
    layout: MeshLayout
    nlp: dict[str, Any]
    slices: dict[str, Any]
    nz: int
    n_constraints: int
    z_scale: np.ndarray
    z_shift: np.ndarray
    g_scale: np.ndarray
    obj_scale: float
    has_duration_row: bool
    control_ends: tuple[np.ndarray, np.ndarray, np.ndarray]  # linear rows after the duration row
    penalty_Q: ca.DM | None  # the mode penalty's constant Hessian and gradient at zero (or None)
    penalty_b: ca.DM | None


#: (row, column) indices of the nonzeros of a sparse CasADi expression.
Pattern = tuple[np.ndarray, np.ndarray]


def _pattern(expr: Any) -> Pattern:
    rows, cols = expr.sparsity().get_triplet()
    return np.asarray(rows, dtype=int), np.asarray(cols, dtype=int)


class NodeFunctions:
    """Per-node derivative functions of a problem (mesh independent).

    Attributes
    ----------
    nv : int
        Node variables ``(x, u, p, t0, tf)``.
    n_mult : int
        Node multipliers ``(a, m[nx], n[nc])``.
    hess, jac, grad : casadi.Function
        ``hess(v, s, mult)`` -> upper-triangle nonzeros of the node share's
        Hessian in ``v``; ``jac(v, s)`` -> nonzeros of ``d[(T/2) f; c]/dv``;
        ``grad(v, s)`` -> nonzeros of ``d[(T/2) L]/dv`` (None without a
        running cost).  ``s`` is the node's normalised time in ``[0, 1]``.
    hess_rc, jac_rc, grad_rc : tuple of numpy.ndarray
        (row, column) of those nonzeros.
    curved_controls : numpy.ndarray
        ``(nu,)`` bools: the Hamiltonian has a (structurally) nonzero second
        derivative in that control.
    end_hess, end_jac, end_grad
        The same for the end points ``w = (x0, t0, xf, tf, p)``:
        ``end_hess(w, mult_end)`` with ``mult_end = (sigma, lam_b[nb])``,
        ``end_jac(w)`` of the boundary function, ``end_grad(w)`` of the Mayer
        cost (None when absent).
    compiled : bool
        Whether ``hess``, ``jac`` and ``grad`` are compiled libraries from the
        cache (:mod:`ffspace.ocp._compiled`) rather than SX functions.
    optimised : bool
        Whether that library is the optimised one (built once this process
        solves the problem again, see :func:`ffspace.ocp._compiled.upgrade_wanted`).
    """

    def __init__(self, problem: OptimalControlProblem) -> None:
        pr = problem
        nx, nu, npar, nc, nb = pr.nx, pr.nu, pr.np, pr.nc, pr.nb
        end_funs = [f for f in (pr.f_mayer, pr.f_boundary) if f is not None]
        self.nv = nx + nu + npar + 2
        self.n_mult = 1 + nx + nc
        self.nw = 2 * nx + 2 + npar

        # Node functions compiled and cached by an earlier solve of the same problem
        # (ffspace.ocp._compiled): load them and skip the symbolic differentiation.
        key = _compiled.problem_key([pr.f_dynamics, pr.f_lagrange, pr.f_path], nx, nu, npar, nc)
        self._key = key
        cached = _compiled.load(key, pr.f_lagrange is not None)
        self.compiled = cached is not None
        self.optimised = cached is not None and cached.optimised
        self.grad: ca.Function | None = None
        self.grad_rc: Pattern | None = None
        if cached is not None:
            self.hess, self.jac, self.grad = cached.functions
            self.hess_rc, self.jac_rc, self.grad_rc = cached.patterns
            self.curved_controls = cached.curved_controls
            if not cached.optimised and _compiled.upgrade_wanted(key):
                # solved again in this process (a benchmark, a session, a loop): worth the
                # optimised library, whose C needs the symbolic functions once more
                try:
                    source = object.__new__(type(self))
                    source.nv, source.n_mult, source.grad, source.grad_rc = self.nv, self.n_mult, None, None
                    source._differentiate_node_share(pr)
                    _compiled.start(key, (source.hess, source.jac, source.grad),
                                    (source.hess_rc, source.jac_rc, source.grad_rc), source.curved_controls,
                                    optimise=True)
                except Exception:  # noqa: BLE001 - optional: the loaded library serves as it is
                    pass
        else:
            self._differentiate_node_share(pr)
            # they run at every LG point in every solver iteration: compile them for the
            # next solve while this one runs interpreted
            _compiled.start(key, (self.hess, self.jac, self.grad), (self.hess_rc, self.jac_rc, self.grad_rc),
                            self.curved_controls)

        # ---- end-point share ---------------------------------------------------------
        self.end_hess: ca.Function | None = None
        self.end_jac: ca.Function | None = None
        self.end_grad: ca.Function | None = None
        self.end_hess_rc: Pattern | None = None
        self.end_jac_rc: Pattern | None = None
        self.end_grad_rc: Pattern | None = None
        if end_funs:
            sym = ca.SX if all(f.is_a("SXFunction") for f in end_funs) else ca.MX
            simplify = ca.cse if sym is ca.SX else _identity
            xa, xb, p = sym.sym("x0", nx), sym.sym("xf", nx), sym.sym("p", npar)
            ta, tb = sym.sym("t0"), sym.sym("tf")
            w = ca.vertcat(xa, ta, xb, tb, p)
            mult_e = sym.sym("mult_end", 1 + nb)
            share = 0
            if pr.f_mayer is not None:
                phi = pr.f_mayer(xa, ta, xb, tb, p)
                share = mult_e[0] * phi
                gphi = ca.jacobian(phi, w)
                self.end_grad = ca.Function("gpm_end_grad", [w], [simplify(ca.vec(gphi.nz[:]))])
                self.end_grad_rc = _pattern(gphi)
            if nb and pr.f_boundary is not None:
                B = pr.f_boundary(xa, ta, xb, tb, p)
                share = share + ca.dot(mult_e[1:], B)
                JB = ca.jacobian(B, w)
                self.end_jac = ca.Function("gpm_end_jac", [w], [simplify(ca.vec(JB.nz[:]))])
                self.end_jac_rc = _pattern(JB)
            He: Any = ca.triu(ca.hessian(share, w)[0])
            self.end_hess = ca.Function("gpm_end_hess", [w, mult_e], [simplify(ca.vec(He.nz[:]))])
            self.end_hess_rc = _pattern(He)

    @property
    def interpreted_instructions(self) -> int:
        """Instructions of the node Hessian in CasADi's virtual machine (0 once compiled)."""
        if self.compiled or not self.hess.is_a("SXFunction"):
            return 0
        return int(self.hess.n_instructions())

    def compile_during_solve(self) -> bool:
        """Start compiling the interpreted node functions now, for this solve's later meshes.

        For node functions too large to be compiled at a first solve (a 6- or 7-joint
        arm's, see :data:`ffspace.ocp._compiled.EAGER_INSTRUCTIONS`), when the refinement
        finds its meshes slow: the compiler runs on the other core while the next mesh is
        solved interpreted, and :meth:`adopt_compiled` swaps the library in when it is there.

        Returns
        -------
        bool
            Whether a compiler started.
        """
        if self.compiled:
            return False
        return _compiled.start(self._key, (self.hess, self.jac, self.grad), (self.hess_rc, self.jac_rc, self.grad_rc),
                               self.curved_controls, during_solve=True)

    def adopt_compiled(self) -> bool:
        """Use the compiled library of these node functions if it has landed in the cache since.

        The library holds the same functions (the key hashes them), so the answers
        are the interpreted ones bit for bit; only the patterns are compared, as a guard.

        Returns
        -------
        bool
            Whether the functions are compiled from now on.
        """
        if self.compiled or not _compiled.ready(self._key):
            return self.compiled
        cached = _compiled.load(self._key, self.grad is not None)
        if cached is None:
            return False
        same = all((a is None and b is None) or (a is not None and b is not None
                                                 and np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]))
                   for a, b in zip(cached.patterns, (self.hess_rc, self.jac_rc, self.grad_rc)))
        if not same:
            return False
        self.hess, self.jac, self.grad = cached.functions
        self.compiled = True
        return True

    def _differentiate_node_share(self, pr: OptimalControlProblem) -> None:
        """Build ``hess``, ``jac``, ``grad``, their patterns and ``curved_controls`` symbolically."""
        nx, nu, npar, nc = pr.nx, pr.nu, pr.np, pr.nc
        node_funs = [f for f in (pr.f_dynamics, pr.f_lagrange, pr.f_path) if f is not None]
        # ---- node share --------------------------------------------------------------
        # SX (with common-subexpression elimination) when every function is SX
        sym: Any = ca.SX if all(f.is_a("SXFunction") for f in node_funs) else ca.MX
        simplify: Callable[[Any], Any] = ca.cse if sym is ca.SX else _identity
        x, u, p = sym.sym("x", nx), sym.sym("u", nu), sym.sym("p", npar)
        t0, tf, s = sym.sym("t0"), sym.sym("tf"), sym.sym("s")
        mult = sym.sym("mult", self.n_mult)
        v = ca.vertcat(x, u, p, t0, tf)
        half_T = (tf - t0) / 2
        t = t0 + (tf - t0) * s
        F = half_T * pr.f_dynamics(x, u, p, t)
        rows = [F]
        if nc and pr.f_path is not None:
            rows.append(pr.f_path(x, u, p, t))
        G = simplify(ca.vertcat(*rows))
        share = ca.dot(mult[1:1 + nx], F)
        L: Any = None
        if pr.f_lagrange is not None:
            L = half_T * pr.f_lagrange(x, u, p, t)
            share = share + mult[0] * L
        if nc:
            share = share + ca.dot(mult[1 + nx:], G[nx:])
        # one expression for f, L and c: the robot dynamics inside them are shared
        share = simplify(share)
        H: Any = ca.triu(ca.hessian(share, v)[0])
        J = ca.jacobian(G, v)
        # (no second elimination on the Hessian itself: on a 6-joint arm it took
        # 0.7 s to save 2.5 % of the instructions)
        self.hess = ca.Function("gpm_node_hess", [v, s, mult], [ca.vec(H.nz[:])])
        self.hess_rc = _pattern(H)
        # controls with curvature in the Hamiltonian (a diagonal Hessian entry):
        # only these can enter a bound continuously (a kink); the others jump
        u_idx = np.arange(nx, nx + nu)
        diag = {int(r) for r, c in zip(*self.hess_rc) if r == c}
        self.curved_controls = np.array([i in diag for i in u_idx], dtype=bool)
        self.jac = ca.Function("gpm_node_jac", [v, s], [simplify(ca.vec(J.nz[:]))])
        self.jac_rc = _pattern(J)
        if L is not None:
            gL = ca.jacobian(simplify(L), v)  # 1 x nv row
            self.grad = ca.Function("gpm_node_grad", [v, s], [simplify(ca.vec(gL.nz[:]))])
            self.grad_rc = _pattern(gL)


# Node functions depend on the problem only: build them once and reuse them on
# every mesh of a refinement (the symbolic Hessian is the costly part).
_CACHE: dict[int, NodeFunctions] = {}


def built_node_functions(problem: OptimalControlProblem) -> NodeFunctions | None:
    """Return the problem's :class:`NodeFunctions` if a solve has built them already, else None.

    For the refinement, which must not differentiate a problem whose solver does
    not use them (``derivatives="casadi"``).
    """
    return _CACHE.get(id(problem))


def _identity(e: Any) -> Any:
    return e


def node_functions(problem: OptimalControlProblem) -> NodeFunctions:
    """Return the (cached) :class:`NodeFunctions` of a problem.

    Parameters
    ----------
    problem
        The problem.

    Returns
    -------
    NodeFunctions
    """
    key = id(problem)
    hit = _CACHE.get(key)
    if hit is None:
        hit = NodeFunctions(problem)
        _CACHE[key] = hit
        weakref.finalize(problem, _CACHE.pop, key, None)
    return hit


class _Scatter:
    """Triplets ``(row, col, source, weight)``: matrix nonzero (row, col) += weight * source."""

    def __init__(self) -> None:
        self.parts: list[tuple[np.ndarray, ...]] = []

    def add(self, rows: ArrayLike, cols: ArrayLike, src: ArrayLike, weight: ArrayLike) -> None:
        """Append triplets (broadcast against each other)."""
        r, c, s, w = np.broadcast_arrays(*(np.asarray(a).ravel() for a in (rows, cols, src, weight)))
        self.parts.append((r.astype(int), c.astype(int), s.astype(int), w.astype(float)))

    def build(self, n_rows: int, n_cols: int, n_src: int) -> tuple[ca.Sparsity, ca.DM]:
        """Sparsity of the matrix and the (nnz x n_src) map from sources to its nonzeros."""
        rows, cols, src, weight = (np.concatenate([p[k] for p in self.parts]) if self.parts
                                   else np.zeros(0, dtype=int if k < 3 else float) for k in range(4))
        # CasADi stores nonzeros column by column
        order, key, first = _sorted_keys(cols * n_rows + rows)
        nz_index = np.empty(order.size, dtype=np.int64)
        nz_index[order] = np.cumsum(_starts(key)) - 1
        sp = _ccs(key[first], n_rows, n_cols)
        return sp, _sparse_dm(nz_index, src, weight, (first.size, n_src), drop_zeros=True)


def _linear_map(rows: Sequence[ArrayLike], srcs: Sequence[ArrayLike], wts: Sequence[ArrayLike],
                shape: tuple[int, int]) -> ca.DM:
    """Sparse ``shape`` matrix with ``A[rows, srcs] += wts`` (lists of arrays)."""
    return _sparse_dm(np.concatenate([np.asarray(r).ravel() for r in rows]),
                      np.concatenate([np.asarray(c).ravel() for c in srcs]),
                      np.concatenate([np.asarray(w, dtype=float).ravel() for w in wts]), shape)


def _sparse_dm(row_idx: ArrayLike, col_idx: ArrayLike, values: ArrayLike, shape: tuple[int, int],
               drop_zeros: bool = False) -> ca.DM:
    """``casadi.DM`` of the triplets, duplicates summed (numpy only: SciPy costs 0.2 s to import)."""
    rows = np.asarray(row_idx, dtype=np.int64).ravel()
    cols = np.asarray(col_idx, dtype=np.int64).ravel()
    vals = np.asarray(values, dtype=float).ravel()
    order, key, first = _sorted_keys(cols * shape[0] + rows)
    uniq = key[first]
    summed = np.add.reduceat(vals[order], first) if uniq.size else np.zeros(0)
    if drop_zeros:
        keep = summed != 0.0
        uniq, summed = uniq[keep], summed[keep]
    # (a list converts to DM in half the time of an array)
    return ca.DM(_ccs(uniq, shape[0], shape[1]), summed.tolist())


def _starts(sorted_key: np.ndarray) -> np.ndarray:
    """True where a sorted key array starts a new value."""
    flag = np.empty(sorted_key.size, dtype=bool)
    flag[:1] = True
    np.not_equal(sorted_key[1:], sorted_key[:-1], out=flag[1:])
    return flag


def _sorted_keys(key: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(order, key[order], first)``: a stable sort and where each distinct key starts in it.

    ``np.unique`` would sort the sorted keys once more; a transcription builds
    five such maps per mesh.
    """
    order = np.argsort(key, kind="stable")
    ks = key[order]
    return order, ks, np.flatnonzero(_starts(ks))


def _ccs(keys: np.ndarray, n_rows: int, n_cols: int) -> ca.Sparsity:
    """The sparsity of the distinct, sorted column-major keys ``col * n_rows + row``."""
    c, r = np.divmod(keys, n_rows)
    colptr = np.searchsorted(c, np.arange(n_cols + 1), side="left")
    return ca.Sparsity(int(n_rows), int(n_cols), colptr.tolist(), r.tolist())


class DerivativeFunctions:
    """What a solver is handed: the NLP gradient, Jacobian and Lagrangian Hessian functions.

    A subclass sets ``grad_f`` and ``jac_g`` and builds the Hessian in :meth:`_hessian`
    (:class:`StructuredDerivatives` for one transcription, the multi-phase NLP's for
    several, :mod:`ffspace.ocp.phases.nlp`).

    Attributes
    ----------
    grad_f, jac_g : casadi.Function
        ``(x, p) -> (f, grad_f_x)`` and ``(x, p) -> (g, jac_g_x)`` in the
        scaled NLP variables.
    hess_lag_triu, hess_lag_full : casadi.Function
        ``(x, p, lam_f, lam_g) -> hess_gamma_x_x``, the upper triangle (IPOPT)
        and the whole symmetric matrix (sqpmethod).
    """

    grad_f: ca.Function
    jac_g: ca.Function

    def _hessian(self, full: bool) -> ca.Function:
        raise NotImplementedError  # pragma: no cover - every subclass builds its own

    @property
    def hess_lag_triu(self) -> ca.Function:
        """``(x, p, lam_f, lam_g) -> hess_gamma_x_x``, upper triangle (IPOPT)."""
        return self._hessian(False)

    @property
    def hess_lag_full(self) -> ca.Function:
        """``(x, p, lam_f, lam_g) -> hess_gamma_x_x``, the whole symmetric matrix (sqpmethod)."""
        return self._hessian(True)

    def solver_options(self, plugin: str) -> dict[str, ca.Function]:
        """Return the ``nlpsol`` options that hand these functions to a plugin.

        Parameters
        ----------
        plugin
            ``"ipopt"`` or ``"sqpmethod"`` (other plugins get none).

        Returns
        -------
        dict
        """
        if plugin == "ipopt":
            return {"grad_f": self.grad_f, "jac_g": self.jac_g, "hess_lag": self.hess_lag_triu}
        if plugin == "sqpmethod":
            x, p = self.grad_f.mx_in(0), self.grad_f.mx_in(1)
            f, grad = self.grad_f(x, p)
            g, jac = self.jac_g(x, p)
            jac_fg = ca.Function("gpm_jac_fg", [x, p], [f, grad, g, jac], ["x", "p"],
                                 ["f", "grad_f_x", "g", "jac_g_x"])
            return {"jac_fg": jac_fg, "hess_lag": self.hess_lag_full}
        return {}


class StructuredDerivatives(DerivativeFunctions):
    """The NLP gradient, Jacobian and Lagrangian Hessian of one transcription.

    Parameters
    ----------
    tr
        The transcription (its variables, scaling and row layout; see :class:`ScaledNLP`).

    Its ``grad_f``, ``jac_g``, ``hess_lag_triu`` and ``hess_lag_full`` are those of
    :class:`DerivativeFunctions`.
    """

    def __init__(self, tr: ScaledNLP) -> None:
        pr, lay = tr.problem, tr.layout
        nf = node_functions(pr)
        self.node = nf
        nx, nu, npar, nc, nb = pr.nx, pr.nu, pr.np, pr.nc, pr.nb
        N, nz, ng = lay.n_lg, tr.nz, tr.n_constraints
        sl = tr.slices
        zsc = tr.z_scale
        gsc = tr.g_scale
        os_ = tr.obj_scale

        # global index of every node variable (N x nv) and end-point variable (nw,)
        idx_v = np.empty((N, nf.nv), dtype=int)
        idx_v[:, :nx] = lay.lg[:, None] * nx + np.arange(nx)[None, :]
        idx_v[:, nx:nx + nu] = sl["U"].start + np.arange(N)[:, None] * nu + np.arange(nu)[None, :]
        idx_v[:, nx + nu:nx + nu + npar] = sl["p"].start + np.arange(npar)[None, :]
        idx_v[:, -2], idx_v[:, -1] = sl["t0"], sl["tf"]
        idx_w = np.concatenate([np.arange(nx), [sl["t0"]], (lay.n_points - 1) * nx + np.arange(nx),
                                [sl["tf"]], sl["p"].start + np.arange(npar)]).astype(int)
        k_of = lay.interval_lg
        q_w = lay.w_lg * np.asarray(tr.mesh.fractions, dtype=float)[k_of]  # Q_ik, k = k_of[i]
        frac = lay.frac_lg
        r_def, r_quad = 0, nx * N
        r_path = r_quad + nx * lay.K
        r_bnd = r_path + nc * N
        r_dur = r_bnd + nb

        # ---- multipliers: [a; m; n] per node and [sigma; lam_b] at the end points,
        # linear in y = [lam_f; lam_g] (the g rows are scaled by gsc, the cost by os_)
        i_all = np.arange(N)
        m_rows = [i_all * nf.n_mult]
        m_srcs = [np.zeros(N, dtype=int)]
        m_wts = [lay.w_lg * frac / os_]
        for j in range(nx):
            g_def = r_def + i_all * nx + j
            g_q = r_quad + k_of * nx + j
            m_rows += [i_all * nf.n_mult + 1 + j] * 2
            m_srcs += [1 + g_def, 1 + g_q]
            m_wts += [-frac / gsc[g_def], -q_w / gsc[g_q]]
        for i_c in range(nc):
            g_p = r_path + i_all * nc + i_c
            m_rows.append(i_all * nf.n_mult + 1 + nx + i_c)
            m_srcs.append(1 + g_p)
            m_wts.append(1.0 / gsc[g_p])
        self._mult_map = _linear_map(m_rows, m_srcs, m_wts, (nf.n_mult * N, 1 + ng))
        b_all = np.arange(nb)
        self._end_mult_map = _linear_map([[0], 1 + b_all], [[0], 1 + r_bnd + b_all],
                                         [[1.0 / os_], 1.0 / gsc[r_bnd + b_all]], (1 + nb, 1 + ng))

        # ---- symbols and the node / end-point arguments
        zs = tr.nlp["x"]  # the same symbol as f and g
        par = ca.MX.sym("p", 0)
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", ng)
        z = ca.DM(zsc) * zs + ca.DM(tr.z_shift)
        V = ca.reshape(z[idx_v.ravel().tolist()], nf.nv, N)
        W = z[idx_w.tolist()]
        s_row = ca.DM(lay.s_lg).T

        # ---- gradient of the objective
        src_parts, n_src = [], 0
        Sg = _Scatter()
        if nf.grad is not None and nf.grad_rc is not None:
            r, c = nf.grad_rc  # r == 0
            ne = c.size
            src_parts.append(ca.vec(nf.grad.map(N)(V, s_row)))
            cols = idx_v[:, c]  # N x ne
            wts = (lay.w_lg * frac / os_)[:, None] * zsc[cols]
            Sg.add(cols, 0, n_src + np.arange(N)[:, None] * ne + np.arange(ne)[None, :], wts)
            n_src += N * ne
        # (a constant Mayer cost, as a multi-phase problem's phase without a cost of its own has,
        # has no nonzeros: nothing to scatter)
        if nf.end_grad is not None and nf.end_grad_rc is not None and nf.end_grad_rc[1].size:
            r, c = nf.end_grad_rc
            src_parts.append(nf.end_grad(W))
            cols = idx_w[c]
            Sg.add(cols, 0, n_src + np.arange(c.size), zsc[cols] / os_)
            n_src += c.size
        sp_g, A_g = Sg.build(nz, 1, max(n_src, 1))
        grad = ca.densify(ca.MX(sp_g, ca.mtimes(A_g, ca.vertcat(*src_parts))) if src_parts
                          else ca.MX(nz, 1))
        # the mode penalty is quadratic in the scaled variables: its derivatives are exact constants
        Q_pen = tr.penalty_Q
        if Q_pen is not None and tr.penalty_b is not None:
            grad = grad + (ca.mtimes(ca.MX(Q_pen), zs) + ca.MX(tr.penalty_b)) / os_
        f = tr.nlp["f"]
        self.grad_f = ca.Function("gpm_grad_f", [zs, par], [f, grad], ["x", "p"], ["f", "grad_f_x"])

        # ---- constraint Jacobian
        Sj = _Scatter()
        src_parts, n_src = [], 0
        r, c = nf.jac_rc
        ne = r.size
        src_parts.append(ca.vec(nf.jac.map(N)(V, s_row)))
        src = n_src + np.arange(N)[:, None] * ne + np.arange(ne)[None, :]
        cols = idx_v[:, c]
        scale_c = zsc[cols]
        dyn = r < nx
        j_dyn = r[dyn]
        g_def = r_def + i_all[:, None] * nx + j_dyn[None, :]
        Sj.add(g_def, cols[:, dyn], src[:, dyn], -frac[:, None] * scale_c[:, dyn] / gsc[g_def])
        g_q = r_quad + k_of[:, None] * nx + j_dyn[None, :]
        Sj.add(g_q, cols[:, dyn], src[:, dyn], -q_w[:, None] * scale_c[:, dyn] / gsc[g_q])
        if nc:
            c_path = r[~dyn] - nx
            g_p = r_path + i_all[:, None] * nc + c_path[None, :]
            Sj.add(g_p, cols[:, ~dyn], src[:, ~dyn], scale_c[:, ~dyn] / gsc[g_p])
        n_src += N * ne
        if nf.end_jac is not None and nf.end_jac_rc is not None:
            r, c = nf.end_jac_rc
            src_parts.append(nf.end_jac(W))
            rows, cols = r_bnd + r, idx_w[c]
            Sj.add(rows, cols, n_src + np.arange(r.size), zsc[cols] / gsc[rows])
            n_src += r.size
        # the linear part: D X on the defect rows, X_end - X_start on the quadrature
        # rows and tf - t0 on the duration row, all from a constant source "1"
        one = n_src
        src_parts.append(ca.DM(1.0))
        n_src += 1
        D_T = lay.D_T  # n_points x n_lg: defect[:, i] = sum_p X[:, p] D_T[p, i]
        p_idx, i_idx = (np.asarray(a, dtype=int) for a in D_T.sparsity().get_triplet())
        d_val = np.asarray(D_T.nonzeros())
        for j in range(nx):
            rows, cols = r_def + i_idx * nx + j, p_idx * nx + j
            Sj.add(rows, cols, one, d_val * zsc[cols] / gsc[rows])
            rows = r_quad + np.arange(lay.K) * nx + j
            Sj.add(rows, lay.end * nx + j, one, zsc[lay.end * nx + j] / gsc[rows])
            Sj.add(rows, lay.start * nx + j, one, -zsc[lay.start * nx + j] / gsc[rows])
        if tr.has_duration_row:
            Sj.add(r_dur, sl["tf"], one, zsc[sl["tf"]] / gsc[r_dur])
            Sj.add(r_dur, sl["t0"], one, -zsc[sl["t0"]] / gsc[r_dur])
        e_rows, e_cols, e_wts = tr.control_ends
        if e_rows.size:
            rows = r_dur + int(tr.has_duration_row) + e_rows
            Sj.add(rows, e_cols, one, e_wts * zsc[e_cols] / gsc[rows])
        sp_j, A_j = Sj.build(ng, nz, n_src)
        jac = ca.MX(sp_j, ca.densify(ca.mtimes(A_j, ca.vertcat(*src_parts))))
        self.jac_g = ca.Function("gpm_jac_g", [zs, par], [tr.nlp["g"], jac], ["x", "p"], ["g", "jac_g_x"])

        # ---- Lagrangian Hessian
        y = ca.vertcat(lam_f, lam_g)
        mult = ca.reshape(ca.mtimes(self._mult_map, y), nf.n_mult, N)
        src_parts, n_src = [ca.vec(nf.hess.map(N)(V, s_row, mult))], 0
        r, c = nf.hess_rc
        ne = r.size
        hess_entries = [(idx_v[:, r], idx_v[:, c], n_src + np.arange(N)[:, None] * ne + np.arange(ne)[None, :])]
        n_src += N * ne
        if nf.end_hess is not None and nf.end_hess_rc is not None:
            r, c = nf.end_hess_rc
            src_parts.append(nf.end_hess(W, ca.mtimes(self._end_mult_map, y)))
            hess_entries.append((idx_w[r], idx_w[c], n_src + np.arange(r.size)))
            n_src += r.size
        src = ca.vertcat(*src_parts)
        # the two Hessian layouts are assembled on first use (a solver needs one)
        self._hess_args = (zs, par, lam_f, lam_g, src, hess_entries, zsc, nz, n_src)
        self._penalty_Q = Q_pen
        self._obj_scale = os_
        self._hess: dict[bool, ca.Function] = {}

    def _hessian(self, full: bool) -> ca.Function:
        if full not in self._hess:
            zs, par, lam_f, lam_g, src, hess_entries, zsc, nz, n_src = self._hess_args
            Sh = _Scatter()
            for a, b, s_idx in hess_entries:
                lo, hi = np.minimum(a, b), np.maximum(a, b)
                wts = zsc[lo] * zsc[hi]
                Sh.add(lo, hi, s_idx, wts)
                if full:
                    off = lo != hi
                    Sh.add(hi[off], lo[off], s_idx[off], wts[off])
            sp_h, A_h = Sh.build(nz, nz, n_src)
            H = ca.MX(sp_h, ca.densify(ca.mtimes(A_h, src)))
            if self._penalty_Q is not None:
                Qp = self._penalty_Q if full else ca.triu(self._penalty_Q)
                H = H + lam_f * ca.MX(Qp) / self._obj_scale
            self._hess[full] = ca.Function("gpm_hess_lag_full" if full else "gpm_hess_lag",
                                           [zs, par, lam_f, lam_g], [H],
                                           ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
        return self._hess[full]
