"""The outcome of one numeric check, shared by every module of :mod:`ffspace.checks`."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

__all__ = ["CheckResult", "compare"]


@dataclass(frozen=True)
class CheckResult:
    """One numeric check: the worst error over all samples against its tolerance.

    Attributes
    ----------
    name
        What was checked, e.g. ``"crba"`` or ``"momentum_conservation"``.
    max_abs_err
        Largest absolute error over all samples (infinity norm).
    max_rel_err
        Largest relative error ``|a - b|_inf / max(1, |b|_inf)`` over all samples; the
        quantity compared with ``tolerance``.
    tolerance
        The bound on ``max_rel_err``.
    passed
        ``max_rel_err <= tolerance`` (and every value finite).
    """

    name: str
    max_abs_err: float
    max_rel_err: float
    tolerance: float
    passed: bool

    def __str__(self) -> str:
        status = "ok  " if self.passed else "FAIL"
        return (
            f"{status} {self.name:<36s} abs {self.max_abs_err:9.2e}  rel {self.max_rel_err:9.2e}"
            f"  (tol {self.tolerance:.0e})"
        )


def compare(name: str, pairs: Iterable[tuple], tolerance: float) -> CheckResult:
    """Worst error of ``(value, reference)`` pairs, relative as ``|a-b| / max(1, |b|)``.

    Parameters
    ----------
    name
        Name of the check.
    pairs
        ``(value, reference)`` arrays of equal shape, one pair per sample, or
        ``(value, reference, scale)`` to divide by ``max(1, scale)`` instead (for a
        reference that is zero by construction, e.g. a symmetric part that must vanish).
    tolerance
        Bound on the relative error.

    Returns
    -------
    CheckResult
    """
    max_abs = 0.0
    max_rel = 0.0
    finite = True
    for pair in pairs:
        value, reference = pair[0], pair[1]
        a = np.asarray(value, dtype=float)
        b = np.asarray(reference, dtype=float)
        if a.shape != b.shape:
            a = a.reshape(b.shape)
        err = float(np.max(np.abs(a - b))) if a.size else 0.0
        finite = finite and bool(np.isfinite(err))
        if len(pair) > 2:
            scale = max(1.0, float(pair[2]))
        else:
            scale = max(1.0, float(np.max(np.abs(b))) if b.size else 1.0)
        max_abs = max(max_abs, err)
        max_rel = max(max_rel, err / scale)
    if not finite:
        max_abs = max_rel = float("inf")
    return CheckResult(name, max_abs, max_rel, tolerance, finite and max_rel <= tolerance)
