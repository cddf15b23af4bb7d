"""Where the unknowns of a Gauss pseudospectral mesh sit: points, weights and index maps.

On interval ``k`` with ``N_k`` Legendre–Gauss (LG) points, the state lives at
the interval's start (``tau = -1``) and at its LG points; the final point of the
horizon closes the list.  The end of interval ``k`` *is* the start of interval
``k + 1`` (one shared point), which keeps the state continuous.  Controls live
at the LG points only.

:class:`MeshLayout` is that bookkeeping for one :class:`~ffspace.ocp.mesh.Mesh`
(pure index and weight arrays, plus the constant sparse differentiation and
quadrature matrices of the transcription); :class:`NodeValues` holds values
laid out that way.  The transcription, the initial guess, the error estimate,
the switch-time rewrite and :class:`~ffspace.ocp.solution.Solution` all read
the same layout.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .mesh import Mesh
from .nodes import GaussMatrices, gauss_matrices

__all__ = ["MeshLayout", "NodeValues", "layout_of"]


@dataclass
class NodeValues:
    """Raw (unscaled) values of the NLP unknowns on a mesh.

    Attributes
    ----------
    t0, tf : float
        Initial and final time (s).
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


class MeshLayout:
    """Index bookkeeping of a mesh: where each state and control value sits.

    Parameters
    ----------
    mesh
        The mesh.

    Attributes
    ----------
    mesh : Mesh
        The mesh laid out.
    K : int
        Number of intervals.
    breaks : numpy.ndarray
        Interval boundaries in ``[0, 1]`` (``K + 1``).
    gm : list of GaussMatrices
        The LG rule of each interval.
    n_points, n_lg : int
        Number of state points (``sum(N_k + 1) + 1``) and of LG points.
    start, end : numpy.ndarray
        ``(K,)`` state-point index of each interval's start and end.
    lg : numpy.ndarray
        ``(n_lg,)`` state-point index of each LG point.
    s_points, s_lg : numpy.ndarray
        Normalised times in ``[0, 1]`` of the state points and of the LG points.
    w_lg, frac_lg : numpy.ndarray
        LG weight of each LG point and the fraction of the horizon of its interval.
    interval_lg : numpy.ndarray
        ``(n_lg,)`` interval of each LG point.
    D_T : casadi.DM
        ``(n_points, n_lg)`` transposed block-diagonal differentiation matrix:
        the collocation defect is ``X @ D_T - (T / 2) F diag(frac_lg)``.
    Q : casadi.DM
        ``(n_lg, K)`` quadrature of the end-state rows (weights times fractions).
    frac_diag : casadi.DM
        ``diag(frac_lg)``.
    cost_weights : casadi.DM
        ``(n_lg, 1)`` quadrature weights of the running cost over ``[0, 1]`` (times 2).
    """

    def __init__(self, mesh: Mesh) -> None:
        self.mesh = mesh
        self.K = mesh.intervals
        self.breaks = mesh.breaks
        self.gm: list[GaussMatrices] = [gauss_matrices(n) for n in mesh.degrees]
        start: list[int] = []
        lg: list[int] = []
        s_pts: list[float] = []
        s_lg: list[float] = []
        w_lg: list[float] = []
        frac_lg: list[float] = []
        interval_lg: list[int] = []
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
        self.n_lg = int(self.lg.size)
        self.s_points = np.array(s_pts)
        self.s_lg = np.array(s_lg)
        self.w_lg = np.array(w_lg)
        self.frac_lg = np.array(frac_lg)
        self.interval_lg = np.array(interval_lg, dtype=int)
        # block-diagonal GPM differentiation matrix (n_lg x n_points) and the
        # quadrature matrix (n_lg x K) of the end-state rows, as triplets
        rows: list[int] = []
        cols: list[int] = []
        vals: list[float] = []
        q_rows: list[int] = []
        q_cols: list[int] = []
        q_vals: list[float] = []
        row = 0
        for k, g in enumerate(self.gm):
            for i in range(g.n):
                for j in range(g.n + 1):
                    rows.append(row + i)
                    cols.append(int(self.start[k]) + j)
                    vals.append(float(g.D[i, j]))
                q_rows.append(row + i)
                q_cols.append(k)
                q_vals.append(float(g.w[i]) * mesh.fractions[k])
            row += g.n
        self.D_T = ca.DM.triplet(cols, rows, ca.DM(vals), self.n_points, self.n_lg)
        self.Q = ca.DM.triplet(q_rows, q_cols, ca.DM(q_vals), self.n_lg, self.K)
        self.frac_diag = ca.DM.triplet(list(range(self.n_lg)), list(range(self.n_lg)),
                                       ca.DM(self.frac_lg), self.n_lg, self.n_lg)
        self.cost_weights = ca.DM(self.w_lg * self.frac_lg)


@lru_cache(maxsize=64)
def layout_of(mesh: Mesh) -> MeshLayout:
    """Return the (shared, cached) :class:`MeshLayout` of a mesh.

    A refinement reads one mesh's layout several times (guess, transcription,
    error estimate, switch detection, solution); building it is a Python loop
    over every LG point.  The cached layout is shared: treat its arrays as
    read-only.

    Parameters
    ----------
    mesh
        The mesh (frozen, so it can be the cache key).

    Returns
    -------
    MeshLayout
    """
    layout = MeshLayout(mesh)
    for value in vars(layout).values():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)  # shared between callers: a write would corrupt them all
    return layout
