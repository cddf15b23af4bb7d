"""The result of :func:`ffspace.ocp.solve`: node values, interpolants and diagnostics."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .layout import NodeValues, layout_of
from .mesh import Mesh
from .nodes import gauss_matrices, interpolation_matrix
from .problem import OptimalControlProblem

__all__ = ["Solution", "MeshRecord", "Verification"]


@dataclass(frozen=True)
class MeshRecord:
    """One solved mesh of a (possibly refined) solve.

    Attributes
    ----------
    iteration : int
    intervals : int
    degrees : tuple of int
    error : float
        Max estimated relative error over intervals (see
        :func:`~ffspace.ocp.error_estimate.interval_errors`).
    violation : float
        Max relative violation of the boxes and path constraints by the
        interpolated solution on the same fine points (0 when none).
    n_variables, n_constraints : int
        NLP size.
    status : str
    success : bool
    nlp_iterations : int
    build_s, solve_s : float
        Wall-clock seconds.
    objective : float
    """

    iteration: int
    intervals: int
    degrees: tuple[int, ...]
    error: float
    violation: float
    n_variables: int
    n_constraints: int
    status: str
    success: bool
    nlp_iterations: int
    build_s: float
    solve_s: float
    objective: float


@dataclass(frozen=True)
class Verification:
    """Re-simulation check of a solution (see :mod:`ffspace.ocp.verify`).

    Attributes
    ----------
    max_state_error : float
        Max over time and states of ``|x_sim - x_interp| / max(1, max|x|)``.
    final_state_error : float
        The same at ``tf``.
    max_path_violation : float
        Largest path-constraint or box-bound violation on a dense sampling,
        relative to ``max(1, |bound|)``.
    max_boundary_violation : float
        Largest boundary-condition violation (end-point boxes and ``boundary``).
    tolerances : dict
        ``state``, ``path``, ``boundary``, ``rtol``, ``atol`` used.
    verified : bool
        All three below their tolerances, and the mesh refinement (if any)
        reached its own tolerance.
    integrator : str
    n_samples : int
    tolerance_reached : bool or None
        Whether the refinement's error estimate met ``MeshRefinement.tol``
        (None without refinement); see :attr:`Solution.tolerance_reached`.
    mesh_error : float or None
        The final mesh's error estimate (:attr:`MeshRecord.error`).
    notes : tuple of str
        Why the check failed beyond the numbers, e.g. ``"tolerance not reached: ..."``.
    worst_time : float or None
        Time of ``max_state_error``, s (None when the re-simulation failed).
    worst_state : str or None
        Name of the state (:attr:`OptimalControlProblem.state_names`) where it is.
    simulated_final : tuple of float or None
        The re-simulated state at ``tf`` (None when the re-simulation failed): where a next
        phase's re-simulation starts from (:func:`ffspace.ocp.solve_phases`).
    interval_state_error : float or None
        When ``max_state_error`` misses its tolerance: the same error with every mesh interval
        re-simulated from the solution's own state at its start (None otherwise).  The plan's
        own defect; far below ``max_state_error``, the dynamics amplify small defects over the
        horizon (an open-loop unstable motion), which a finer mesh does not cure.
    interval_state_errors : tuple of float or None
        The same per mesh interval: where the plan itself misses.
    """

    max_state_error: float
    final_state_error: float
    max_path_violation: float
    max_boundary_violation: float
    tolerances: dict[str, float]
    verified: bool
    integrator: str = ""
    n_samples: int = 0
    tolerance_reached: bool | None = None
    mesh_error: float | None = None
    notes: tuple[str, ...] = ()
    worst_time: float | None = None
    worst_state: str | None = None
    simulated_final: tuple[float, ...] | None = None
    interval_state_error: float | None = None
    interval_state_errors: tuple[float, ...] | None = None


def tolerance_shortfall(record: MeshRecord, tol: float, bound_tol: float) -> str:
    """Say which refinement tolerance a mesh misses: ``"tolerance not reached: ..."`` (empty if none).

    Parameters
    ----------
    record
        The mesh's record (its error estimate and bound violation).
    tol
        ``MeshRefinement.tol``.
    bound_tol
        The accepted bound violation (the verification's ``path_tol``).

    Returns
    -------
    str
    """
    parts = []
    if not record.error <= tol:
        parts.append(f"mesh error estimate {record.error:.2g} > tol {tol:g}")
    if not record.violation <= bound_tol:
        parts.append(f"bound violation between the collocation points {record.violation:.2g} > {bound_tol:g}")
    return "tolerance not reached: " + ", ".join(parts) if parts else ""


#: Gap (fraction of the horizon) between the two rows that :meth:`Solution.sample_times` puts at a
#: mesh break: the left interval's controls just before it, the right interval's at it.
JUMP_GAP = 1e-9


def _locate(mesh: Mesh, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval index and local tau in [-1, 1] of normalised times s."""
    breaks = mesh.breaks
    k = np.clip(np.searchsorted(breaks, s, side="right") - 1, 0, mesh.intervals - 1)
    frac = np.asarray(mesh.fractions)[k]
    tau = 2.0 * (s - breaks[k]) / frac - 1.0
    return k, tau


class Verdict:
    """The summary flags of a solution, read off its ``success``, ``verification`` and ``tolerance_reached``.

    Shared by :class:`Solution` and :class:`~ffspace.ocp.MultiPhaseSolution`.
    """

    success: bool
    verification: Any
    tolerance_reached: bool | None

    @property
    def verified(self) -> bool:
        """True when the re-simulation check passed (False if it was not run)."""
        return bool(self.verification is not None and self.verification.verified)

    @property
    def optimal(self) -> bool:
        """Solver converged, the solution verified and the mesh tolerance (if any) reached."""
        return bool(self.success and self.verified and self.tolerance_reached is not False)


@dataclass
class Solution(Verdict):
    """Solution of an optimal control problem on its final mesh.

    The state is the piecewise Lagrange polynomial of the Gauss pseudospectral
    method (through each interval's start and its LG points); controls are the
    Lagrange polynomial through the LG points of each interval, clipped to the
    control bounds; costates the polynomial through the interval start, the LG
    points and the interval end.  Outside ``[t0, tf]`` the end intervals are
    extrapolated.

    Attributes
    ----------
    status : str
        The solver's own return status.
    success : bool
        The NLP solver converged on the final mesh.
    objective : float
    t0, tf : float
    p : numpy.ndarray
    nodes : NodeValues
        Raw values at the mesh points.
    mesh : Mesh
        The final mesh.
    iterations : int
        NLP iterations summed over meshes.
    timing : dict
        ``build_s``, ``solve_s``, ``verify_s`` (seconds, summed over meshes).
    mesh_history : list of MeshRecord
    verification : Verification or None
    violations : list of dict
        Constraints violated at the returned point (empty when feasible).
    stats : dict
        The solver's statistics of the final mesh.
    costate_nodes : dict
        ``lambda_lg``, ``lambda_start``, ``lambda_end``, ``mu_lg``, ``nu_boundary``.
    tolerance_reached : bool or None
        With mesh refinement and a converged solver: whether the final mesh's
        error estimate and bound violation met ``MeshRefinement.tol`` and the
        verification's ``path_tol``.  False when refinement stopped at its
        cap (or could split no further) short of them: the status then says
        ``"tolerance not reached"`` and the solution is not :attr:`optimal`.
        None without refinement or when the solver failed.
    mesh_tol : float or None
        The refinement's tolerance (None without refinement).
    """

    problem: OptimalControlProblem
    mesh: Mesh
    nodes: NodeValues
    status: str
    success: bool
    objective: float
    iterations: int
    costate_nodes: dict[str, np.ndarray]
    timing: dict[str, float] = field(default_factory=dict)
    mesh_history: list[MeshRecord] = field(default_factory=list)
    verification: Verification | None = None
    violations: list[dict[str, Any]] = field(default_factory=list)
    stats: dict[str, Any] = field(default_factory=dict)
    solver: str = "ipopt"
    tolerance_reached: bool | None = None
    mesh_tol: float | None = None

    @property
    def t0(self) -> float:
        """Initial time (s)."""
        return self.nodes.t0

    @property
    def tf(self) -> float:
        """Final time (s)."""
        return self.nodes.tf

    @property
    def p(self) -> np.ndarray:
        """Static parameters ``(np,)``."""
        return self.nodes.p

    def __repr__(self) -> str:
        """Return a one-line summary: verdict, status, objective, tf and mesh."""
        flag = "optimal" if self.optimal else ("converged, NOT verified" if self.success else "NOT converged")
        return (f"Solution({flag}, status={self.status!r}, objective={self.objective:.10g}, "
                f"tf={self.tf:.6g}, {self.mesh})")

    # ---- interpolation --------------------------------------------------------------
    def _eval(self, t: ArrayLike, which: str) -> np.ndarray:
        t_arr = np.asarray(t, dtype=float)
        scalar = t_arr.ndim == 0
        t_arr = np.atleast_1d(t_arr).ravel()
        T = self.tf - self.t0
        s = (t_arr - self.t0) / T
        k_of, tau = _locate(self.mesh, s)
        n_out = {"x": self.problem.nx, "u": self.problem.nu, "costate": self.problem.nx,
                 "mu": self.problem.nc}[which]
        out = np.zeros((t_arr.size, n_out))
        start = 0
        x_off = 0
        for k, n in enumerate(self.mesh.degrees):
            g = gauss_matrices(n)
            sel = k_of == k
            if sel.any() and n_out:
                if which == "x":
                    pts, vals = g.support, self.nodes.X[:, x_off:x_off + n + 1]
                elif which == "u":
                    pts, vals = g.tau, self.nodes.U[:, start:start + n]
                elif which == "costate":
                    c = self.costate_nodes
                    pts = np.concatenate(([-1.0], g.tau, [1.0]))
                    vals = np.hstack([c["lambda_start"][:, [k]], c["lambda_lg"][:, start:start + n],
                                      c["lambda_end"][:, [k]]])
                else:
                    pts, vals = g.tau, self.costate_nodes["mu_lg"][:, start:start + n]
                out[sel] = interpolation_matrix(pts, tau[sel]) @ vals.T
            start += n
            x_off += n + 1
        if which == "u":
            out = np.clip(out, self.problem.u_lb, self.problem.u_ub)
        return out[0] if scalar else out

    def x(self, t: ArrayLike) -> np.ndarray:
        """States at time(s) ``t``: ``(nx,)`` for a scalar, else ``(len(t), nx)``."""
        return self._eval(t, "x")

    def u(self, t: ArrayLike) -> np.ndarray:
        """Evaluate the controls at time(s) ``t``, clipped to their bounds: ``(nu,)`` or ``(len(t), nu)``."""
        return self._eval(t, "u")

    def costate(self, t: ArrayLike) -> np.ndarray:
        """Costates at time(s) ``t``: ``(nx,)`` or ``(len(t), nx)``.

        Convention: ``H = L + lambda^T f + mu^T c``, ``lambda' = -dH/dx``,
        ``lambda(tf) = dPhi/dxf + (boundary multipliers)``.
        """
        return self._eval(t, "costate")

    def path_multipliers(self, t: ArrayLike) -> np.ndarray:
        """Path-constraint multipliers ``mu(t)``: ``(nc,)`` or ``(len(t), nc)``.

        Positive where the upper bound is active, negative at the lower bound.
        """
        return self._eval(t, "mu")

    def sample(self, n: int = 200) -> dict[str, np.ndarray]:
        """Dense, uniform sampling of the solution.

        Parameters
        ----------
        n
            Number of time samples (``>= 2``), including ``t0`` and ``tf``.

        Returns
        -------
        dict
            ``t (n,)``, ``x (n, nx)``, ``u (n, nu)``, ``costate (n, nx)``,
            ``path_multipliers (n, nc)``.
        """
        t = np.linspace(self.t0, self.tf, max(int(n), 2))
        return {"t": t, "x": self.x(t), "u": self.u(t), "costate": self.costate(t),
                "path_multipliers": self.path_multipliers(t)}

    def sample_times(self, n: int = 2001) -> np.ndarray:
        """Times at which samples of the solution can be interpolated linearly without losing its motion.

        ``n`` uniform times, every LG point, and both sides of every mesh break: the break itself
        (the right interval's controls there) and :data:`JUMP_GAP` times the horizon before it
        (the left interval's).  The controls are a polynomial per interval that may jump at a
        break (a bang-bang switch, or the small jumps of any mesh); with rows on both sides of
        each break, torques interpolated linearly between rows reproduce the re-simulated motion
        (between rows closer than ``1e-6`` of the horizon there is a jump, not a rate).

        Parameters
        ----------
        n
            Number of uniform times (``>= 2``), ``t0`` and ``tf`` included.

        Returns
        -------
        numpy.ndarray
            Strictly increasing times from ``t0`` to ``tf``.
        """
        T = self.tf - self.t0
        uniform = np.linspace(self.t0, self.tf, max(int(n), 2))
        breaks = self.t0 + T * np.asarray(self.mesh.breaks[1:-1], dtype=float)
        gap = JUMP_GAP * T
        if breaks.size:
            # a uniform or LG time that close to a break would fall between its two rows
            near = np.abs(uniform[:, None] - breaks[None, :]).min(axis=1) <= 2 * gap
            near[[0, -1]] = False
            uniform = uniform[~near]
        times = np.concatenate([uniform, self.t_collocation, breaks, breaks - gap])
        return np.unique(times)

    @property
    def t_collocation(self) -> np.ndarray:
        """Times of the LG (collocation) points."""
        lay = layout_of(self.mesh)
        return self.t0 + (self.tf - self.t0) * lay.s_lg
