"""Variable and constraint scaling of the transcribed NLP.

Each NLP variable ``z`` is replaced by ``z = scale * z_scaled + shift`` so that
the solver sees quantities of order one, and each constraint row is divided by
a positive factor.  With a 1100 kg base beside 25 kg links the raw dynamics
defects differ by orders of magnitude; dividing the defect of each state by the
scale of that state (Betts, *Practical Methods for Optimal Control*, 2nd ed.,
§4.8) puts them on one footing.

Automatic choices, per component:

* bounded on both sides: ``scale = (ub - lb) / 2``, ``shift = (ub + lb) / 2``
  (the box maps to ``[-1, 1]``);
* otherwise: ``scale = max(1, max |guess|)`` and no shift.

Defects and end-point (quadrature) constraints take the scale of their state;
path and boundary constraints are divided by ``max(1, |finite bound|, |value at
the guess|)``.  Any of these can be given explicitly in :class:`Scaling`.
Multipliers are returned unscaled, so costates do not depend on the scaling.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ProblemDefinitionError

__all__ = ["Scaling", "auto_scale", "constraint_scale"]


@dataclass(frozen=True)
class Scaling:
    """Scale factors; ``None`` entries are chosen automatically.

    Parameters
    ----------
    states, controls, parameters
        Positive scale per component (a scalar broadcasts).
    time
        Scale of ``t0`` and ``tf``.
    path, boundary
        Divisors of the path and boundary constraint rows.
    objective
        Divisor of the objective.
    shift
        Whether bounded variables are also centred (``z = scale * z_s + shift``).
    """

    states: Any = None
    controls: Any = None
    parameters: Any = None
    time: float | None = None
    path: Any = None
    boundary: Any = None
    objective: float = 1.0
    shift: bool = True

    @classmethod
    def none(cls) -> "Scaling":
        """Identity scaling (every factor one, no shift).

        Returns
        -------
        Scaling
        """
        return cls(states=1.0, controls=1.0, parameters=1.0, time=1.0, path=1.0, boundary=1.0,
                   objective=1.0, shift=False)


def _positive(value: Any, n: int, item: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).ravel()
    if arr.size == 1:
        arr = np.full(n, float(arr[0]))
    if arr.size != n:
        raise ProblemDefinitionError(f"scaling.{item}: expected {n} values, got {arr.size}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ProblemDefinitionError(f"scaling.{item}: factors must be positive and finite, got {arr}")
    return arr


def _auto(lb: np.ndarray, ub: np.ndarray, guess_mag: np.ndarray, shift: bool) -> tuple[np.ndarray, np.ndarray]:
    scale = np.maximum(1.0, guess_mag)
    offset = np.zeros_like(scale)
    both = np.isfinite(lb) & np.isfinite(ub) & (ub > lb)
    if shift:
        scale[both] = 0.5 * (ub[both] - lb[both])
        offset[both] = 0.5 * (ub[both] + lb[both])
    else:
        scale[both] = np.maximum(np.abs(lb[both]), np.abs(ub[both]))
    scale[scale <= 0] = 1.0
    return scale, offset


def auto_scale(spec: "Scaling | str | None", lb: np.ndarray, ub: np.ndarray, guess_mag: np.ndarray,
               given: Any, item: str) -> tuple[np.ndarray, np.ndarray]:
    """Scale and shift of one block of variables.

    Parameters
    ----------
    spec
        The :class:`Scaling` (or ``"auto"``/``"none"``).
    lb, ub
        Bounds of the block.
    guess_mag
        Magnitude of the guess per component.
    given
        Explicit factors from the spec, or None.
    item
        Name for messages.

    Returns
    -------
    scale, shift
    """
    n = lb.size
    if spec == "none":
        return np.ones(n), np.zeros(n)
    shift = True if not isinstance(spec, Scaling) else spec.shift
    if given is not None:
        scale = _positive(given, n, item)
        offset = np.zeros(n)
        if shift:
            both = np.isfinite(lb) & np.isfinite(ub)
            offset[both] = 0.5 * (ub[both] + lb[both])
        return scale, offset
    return _auto(lb, ub, guess_mag, shift)


def constraint_scale(given: Any, lb: np.ndarray, ub: np.ndarray, value: np.ndarray, item: str,
                     spec: Scaling | str | None) -> np.ndarray:
    """Row divisors of a block of constraints (see module docstring).

    Parameters
    ----------
    given
        Explicit divisors or None.
    lb, ub
        Bounds of the rows.
    value
        Value of the rows at the initial guess.
    item
        Name for messages.
    spec
        The scaling spec (``"none"`` gives ones).

    Returns
    -------
    numpy.ndarray
    """
    n = lb.size
    if spec == "none" or n == 0:
        return np.ones(n)
    if given is not None:
        return _positive(given, n, item)
    mags = [np.ones(n), np.abs(np.nan_to_num(value, nan=1.0, posinf=1.0, neginf=1.0))]
    for b in (lb, ub):
        mags.append(np.where(np.isfinite(b), np.abs(b), 0.0))
    divisors: np.ndarray = np.max(mags, axis=0)
    return divisors
