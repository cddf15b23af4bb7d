"""The one measure of bound violation that refinement and verification share.

Mesh refinement and verification must agree on what violates a bound, or a
mesh can be declared converged that then fails verification; so both call
this function.
"""

from __future__ import annotations

import numpy as np

__all__ = ["relative_violation"]


def relative_violation(value: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Relative violation of ``lb <= value <= ub``.

    Parameters
    ----------
    value, lb, ub
        Broadcastable arrays; infinite bounds are absent bounds.

    Returns
    -------
    numpy.ndarray
        ``0`` where satisfied, the excess over ``max(1, |bound|)`` where not,
        ``inf`` where ``value`` is NaN.
    """
    with np.errstate(invalid="ignore"):
        lo = np.where(np.isfinite(lb), (lb - value) / np.maximum(1.0, np.abs(lb)), 0.0)
        hi = np.where(np.isfinite(ub), (value - ub) / np.maximum(1.0, np.abs(ub)), 0.0)
    v = np.maximum(np.maximum(lo, hi), 0.0)
    return np.where(np.isnan(v), np.inf, v)
