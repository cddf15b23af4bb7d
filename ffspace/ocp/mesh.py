"""Meshes of Gauss pseudospectral intervals and hp-adaptive refinement.

A :class:`Mesh` splits the normalised horizon ``s = (t - t0) / (tf - t0)`` in
``[0, 1]`` into intervals, each with its own number of Legendre–Gauss points
(its *degree*).  :func:`refine_mesh` turns an error estimate per interval into
the next mesh, in the spirit of the ph method of Patterson, Hager & Rao
(2015, Optimal Control Appl. Methods 36(4)) and Liu, Hager & Rao (2015,
J. Franklin Inst. 352(10)):

* where the error is above tolerance and the solution is *smooth* on the
  interval, raise the degree by the number of points the exponential
  convergence rate predicts;
* where it is *not smooth* (a control that saturates on part of the interval,
  a state bound active on part of it, or a degree that would exceed the
  maximum), split the interval, at the detected switch when there is one;
* where the interpolated solution violates a state/control box or a path
  constraint between the collocation points by more than the verification's
  bound tolerance (the polynomial overshoots a bound it rides), split it at the
  bracket where the bound becomes active, whatever the dynamics error.

With ``keep_density`` a split does not lower the number of points per unit
time: each part of an interval gets its share of the parent's points
(``min_degree`` at least).  Parts at ``min_degree`` whatever their length (a 21 % stretch of the
horizon at 4 points where the parent had 10) let an optimiser under a tight
bound meet it through the discretisation error of the new coarse part: on
TALOS's arm under a 0.5 deg attitude bound the refined mesh's objective fell
24 % with an error estimate of 0.5, and the next mesh undid it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeGuard

import numpy as np

from ..errors import ProblemDefinitionError

__all__ = ["Mesh", "MeshRefinement", "IntervalError", "refine_mesh"]


#: A switch closer than this (fraction of the interval) to its edge is not split at.
_EDGE = 1e-5


def _splittable(position: float | None) -> TypeGuard[float]:
    return position is not None and _EDGE < position < 1.0 - _EDGE


@dataclass(frozen=True)
class Mesh:
    """Interval fractions and Legendre–Gauss points per interval.

    Parameters
    ----------
    fractions
        Positive interval lengths as fractions of the horizon; normalised to sum to one.
    degrees
        Number of LG (collocation) points in each interval (``>= 1``).

    Raises
    ------
    ProblemDefinitionError
        If the lengths do not match, a fraction is not positive or a degree is < 1.
    """

    fractions: tuple[float, ...]
    degrees: tuple[int, ...]

    def __post_init__(self) -> None:
        """Check the lengths, fractions and degrees; normalise the fractions."""
        fr = np.asarray(self.fractions, dtype=float).ravel()
        deg = tuple(int(d) for d in self.degrees)
        if fr.size == 0 or fr.size != len(deg):
            raise ProblemDefinitionError(
                f"mesh: {fr.size} interval fractions but {len(deg)} degrees"
            )
        if not np.all(np.isfinite(fr)) or np.any(fr <= 0):
            raise ProblemDefinitionError(f"mesh: interval fractions must be positive, got {fr.tolist()}")
        if min(deg) < 1:
            raise ProblemDefinitionError(f"mesh: every interval needs >= 1 LG point, got {list(deg)}")
        object.__setattr__(self, "fractions", tuple((fr / fr.sum()).tolist()))
        object.__setattr__(self, "degrees", deg)

    @classmethod
    def uniform(cls, intervals: int = 1, degree: int = 10) -> "Mesh":
        """``intervals`` equal intervals with ``degree`` LG points each.

        Parameters
        ----------
        intervals
            Number of intervals.
        degree
            LG points per interval.

        Returns
        -------
        Mesh
        """
        if int(intervals) < 1:
            raise ProblemDefinitionError(f"mesh: need >= 1 interval, got {intervals}")
        return cls((1.0,) * int(intervals), (int(degree),) * int(intervals))

    @property
    def intervals(self) -> int:
        """Number of intervals."""
        return len(self.degrees)

    @property
    def breaks(self) -> np.ndarray:
        """Interval boundaries in ``[0, 1]`` (``intervals + 1`` values)."""
        # pin the last break at exactly 1 so that no rounding leaks past tf
        return np.concatenate(([0.0], np.cumsum(self.fractions)[:-1], [1.0]))

    @property
    def n_collocation(self) -> int:
        """Total number of LG (collocation) points."""
        return int(sum(self.degrees))

    def __str__(self) -> str:
        """Return ``Mesh(K intervals, degrees [...])``."""
        return f"Mesh({self.intervals} intervals, degrees {list(self.degrees)})"


@dataclass(frozen=True)
class MeshRefinement:
    """Settings of the hp-adaptive mesh refinement.

    Parameters
    ----------
    tol
        Requested relative error of the collocated dynamics (max over intervals).
    max_iterations
        Largest number of meshes solved after the first one.  Refinement also stops,
        saying so, when :data:`ffspace.ocp.solving.STALL_MESHES` meshes in a row have not
        halved the best error estimate (it would go on growing meshes for nothing).
    min_degree, max_degree
        Range of LG points per interval; a degree that would exceed
        ``max_degree`` splits the interval instead.
    max_intervals
        Safety cap on the number of intervals.
    switch_times
        After the first mesh, when a control jumps from one bound to the other
        (bang-bang), make the switch times unknowns of the NLP
        (:mod:`ffspace.ocp.switching`) and refine within the arcs; when that
        solve fails, or does not improve on the first mesh, fall back to plain
        hp refinement.  Needs a fixed ``t0``.
    kinks
        Treat a control with curvature in the Hamiltonian that reaches a bound
        as continuous: split at the junction extrapolated from its free LG
        values, and move a junction that the free neighbour's polynomial puts
        elsewhere than at the break.  On by itself inside the switch-time
        refinement (where the jumps are already mesh breaks); off by default,
        because on controls that only graze their bounds (the paper problem's
        base-CM objective) it splits more than bracketing does.
    keep_density
        Give every part of a split interval its share of the parent's points
        per unit time (at least ``min_degree``; the bracket around a switch
        keeps the parent's degree either way) instead of ``min_degree``.  For
        problems whose optimiser gains from discretisation error, such as
        least effort under a tight attitude bound (``ffspace.space`` sets it
        then): a long part at ``min_degree`` lets it meet the bound through that
        part's error.  Off by default: on bang-bang and saturating controls the
        short low-degree parts are what resolves the arcs, and the existing
        meshes of those problems (the paper's, the torque-rate cases) stay as they are.
    mode_penalty
        Weight of the penalty on the highest Legendre mode of every state polynomial
        (:class:`~ffspace.ocp.transcription.Transcription`, relative to the cost at each
        mesh's guess; 0: none).  On a coarse mesh an NLP can find motion that meets the
        dynamics at the LG points only, oscillating between them, far cheaper than any
        resolved motion (docs/robustness.md, classes 1 and 2: a 5-link arm's least effort at
        10 % of its true value on 40 points); the refinement then chases it mesh after mesh.
        The penalty makes such motion pay and vanishes as the mesh resolves the motion; once a
        mesh's error estimate is below :data:`ffspace.ocp.solving.PENALTY_RESOLVED` the next
        meshes are solved without it, so the result is the optimum of the problem as posed.
        Off by default here; ``ffspace.space`` sets it (``[solver] mode_penalty``).
    good_enough
        End the refinement at the first converged mesh whose error estimate is at most this,
        before ``tol`` is met (bounds overshot between nodes or not); ``None``: refine to ``tol``.  For a solve
        whose result is only a guess or a scale (``ffspace.space``'s least-effort reference of a
        disturbance objective): ``tol`` still sizes each refinement, so the meshes up to that one
        are those of the full refinement (a looser ``tol`` adds fewer points per refinement and
        can miss the motion altogether), and the result says the tolerance was not reached.
    give_up_above
        Stop after the first mesh, unverified, when its error estimate is above this (it has not
        resolved its motion at all); ``None``: refine on.  For a caller that then changes the
        problem (``ffspace.space``'s regularisation continuation) and otherwise wants the
        refinement to go on from that mesh without solving it twice.
    """

    tol: float = 1e-6
    max_iterations: int = 20
    min_degree: int = 4
    max_degree: int = 14
    max_intervals: int = 200
    switch_times: bool = False
    kinks: bool = False
    keep_density: bool = False
    mode_penalty: float = 0.0
    good_enough: float | None = None
    give_up_above: float | None = None

    def __post_init__(self) -> None:
        """Check the tolerance, the degree range, the penalty weight and the early stop."""
        if self.good_enough is not None and not (self.good_enough >= self.tol and math.isfinite(self.good_enough)):
            raise ProblemDefinitionError(
                f"MeshRefinement.good_enough must be None or a finite error >= tol ({self.tol:g}), "
                f"got {self.good_enough}")
        if not (self.mode_penalty >= 0.0 and math.isfinite(self.mode_penalty)):
            raise ProblemDefinitionError(f"MeshRefinement.mode_penalty must be >= 0, got {self.mode_penalty}")
        if not (self.tol > 0):
            raise ProblemDefinitionError(f"MeshRefinement.tol must be positive, got {self.tol}")
        if self.min_degree < 2 or self.max_degree < self.min_degree:
            raise ProblemDefinitionError(
                f"MeshRefinement: need 2 <= min_degree <= max_degree, got "
                f"{self.min_degree}, {self.max_degree}"
            )


@dataclass(frozen=True)
class IntervalError:
    """Error estimate of one interval, used to choose the next mesh.

    Attributes
    ----------
    error
        Max relative mismatch between the state polynomial and the integral of
        the dynamics along it, at points between the collocation points.
    smooth
        False when a control bound or a state bound is active on part of the interval.
    switch
        Normalised position in ``(0, 1)`` within the interval of the first
        change of activity (where to split), or None.
    bracket
        The two neighbouring LG points (normalised) between which the activity
        changes; the interval is split at both, so that the switch ends up in a
        short interval of its own.
    violation
        Max relative violation of the state and control boxes and of the path
        constraints by the interpolated solution on the fine points of ``error``
        and on the verification's uniform samples (measured like
        :func:`ffspace.ocp.verify_solution`: relative to ``max(1, |bound|)``);
        0 when every bound holds there.
    junction
        Normalised position in ``(0, 1)`` of a kink junction that the mesh
        misplaces (a continuous control reaches its bound there, not at the
        neighbouring break); the interval is split there whatever its error.
    """

    error: float
    smooth: bool = True
    switch: float | None = None
    bracket: tuple[float, float] | None = None
    violation: float = 0.0
    junction: float | None = None


def _share(degree: int, part: float, settings: MeshRefinement) -> int:
    """LG points of a part (a fraction ``part``) of a split interval of ``degree`` points.

    With :attr:`MeshRefinement.keep_density` its share of the parent's points (at least
    ``min_degree``; the 1e-9 keeps a part of exactly ``k / degree`` at ``k`` points), else
    ``min_degree``.
    """
    if not settings.keep_density:
        return settings.min_degree
    return max(settings.min_degree, min(degree, math.ceil(degree * part - 1e-9)))


def refine_mesh(mesh: Mesh, errors: Sequence[IntervalError], settings: MeshRefinement,
                bound_tol: float = math.inf) -> Mesh:
    """Choose the next mesh from the error estimate of each interval.

    Parameters
    ----------
    mesh
        The current mesh.
    errors
        One :class:`IntervalError` per interval.
    settings
        Tolerance and degree limits.
    bound_tol
        Largest accepted :attr:`IntervalError.violation`; :func:`ffspace.ocp.solve`
        passes the verification's ``VerifyOptions.path_tol`` so that the mesh is
        refined until the re-simulation's bound check can pass.  An interval above
        it is treated as not smooth (an active bound is a kink) and split at its
        bracket.  The default ignores violations.

    Returns
    -------
    Mesh
        The refined mesh (equal to ``mesh`` when every interval meets both tolerances).
    """
    if len(errors) != mesh.intervals:
        raise ValueError(f"{len(errors)} error estimates for {mesh.intervals} intervals")
    fractions: list[float] = []
    degrees: list[int] = []
    for frac, deg, est in zip(mesh.fractions, mesh.degrees, errors):
        e = est.error
        if not np.isfinite(e):
            e = 1.0
        violated = not (est.violation <= bound_tol)  # NaN counts as violated
        keep = max(deg, settings.min_degree)
        if _splittable(est.junction):  # a misplaced kink junction, whatever the error
            fractions.extend((frac * est.junction, frac * (1.0 - est.junction)))
            degrees.extend((keep, keep))
            continue
        if e <= settings.tol and not violated:
            fractions.append(frac)
            degrees.append(deg)
            continue
        # Exponential convergence, error ~ N^(-P): the number of extra points
        # that should bring the error under tolerance (Patterson et al. 2015).
        extra = max(1, math.ceil(math.log(max(e, settings.tol) / settings.tol) / math.log(max(deg, 2))))
        # a bound that the polynomial overshoots is active there: a kink in the
        # solution, which more points on the same interval resolve only slowly
        if est.smooth and not violated and deg + extra <= settings.max_degree:
            fractions.append(frac)
            degrees.append(deg + extra)
            continue
        if est.bracket is not None:
            lo, hi = est.bracket
            parts = [p for p in (lo, hi - lo, 1.0 - hi) if p > 1e-9]
            for part in parts:
                fractions.append(frac * part)
                # the switching interval keeps the degree: a finer bracket next time
                degrees.append(keep if part == hi - lo else _share(keep, part, settings))
            continue
        if _splittable(est.switch):
            # a kink at an estimated junction: both sides are smooth, keep the degree
            fractions.extend((frac * est.switch, frac * (1.0 - est.switch)))
            degrees.extend((keep, keep))
            continue
        n_parts = max(2, math.ceil((deg + extra) / settings.min_degree)) if est.smooth else 2
        n_parts = min(n_parts, 4)
        parts = [1.0 / n_parts] * n_parts
        for part in parts:
            fractions.append(frac * part)
            degrees.append(_share(keep, part, settings))
    if len(degrees) > settings.max_intervals:
        return mesh
    return Mesh(tuple(fractions), tuple(degrees))
