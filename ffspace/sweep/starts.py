"""Initial guesses for multi-start: the straight line and random joint-space paths.

Start 0 of every point is the solver's own guess (a rest-to-rest blend along
the straight line in joint space).  Start ``k >= 1`` is a random path through
one via point drawn uniformly inside the joint position bounds at mid-time, so
that IPOPT begins in other basins of the (non-convex) problem.  The paths are
pure numpy: the adapter in :mod:`ffspace.sweep._solve` turns them into the
OCP's state guess.
"""

from __future__ import annotations

import numpy as np

__all__ = ["start_seed", "random_joint_path"]


def start_seed(sweep_seed: int, point_id: str, start: int) -> int:
    """A reproducible seed for one (point, start) pair.

    Parameters
    ----------
    sweep_seed
        The sweep's ``seed``.
    point_id
        The point's identifier (see :func:`ffspace.sweep.points.point_id`).
    start
        The start index (0 = straight line).

    Returns
    -------
    int
        A seed in ``[0, 2**63)``, the same on every machine and rerun.
    """
    import hashlib

    digest = hashlib.sha256(f"{sweep_seed}|{point_id}|{start}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def random_joint_path(t_s: np.ndarray, q0: np.ndarray, qf: np.ndarray, lower: np.ndarray,
                      upper: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A smooth random rest-to-rest joint path within the position bounds.

    ``q(s) = (1 - b(s)) q0 + b(s) qf + sin²(π s) d`` with ``b`` the smoothstep
    ``3s² - 2s³`` and ``d`` chosen so that ``q(1/2)`` is a via point drawn
    uniformly inside the bounds (infinite bounds: within ``±π`` of the
    straight line's midpoint); clipped to the bounds.  Both terms have zero
    slope at the ends, so the path starts and ends at rest like the problem.

    Parameters
    ----------
    t_s
        Sample times, s, increasing (first = t0, last = tf).
    q0, qf
        Joint angles at t0 and tf, rad (shape ``(n,)``).
    lower, upper
        Joint position bounds, rad (``±inf`` allowed).
    rng
        The random generator (one per start, see :func:`start_seed`).

    Returns
    -------
    q, v
        Joint angles (rad) and rates (rad/s), each ``(len(t_s), n)``.
    """
    t_s = np.asarray(t_s, dtype=float).reshape(-1)
    q0 = np.asarray(q0, dtype=float)
    qf = np.asarray(qf, dtype=float)
    duration = float(t_s[-1] - t_s[0])
    s = (t_s - t_s[0]) / duration
    mid = 0.5 * (q0 + qf)
    lo = np.where(np.isfinite(lower), lower, mid - np.pi)
    hi = np.where(np.isfinite(upper), upper, mid + np.pi)
    via = lo + rng.random(q0.size) * (hi - lo)
    d = via - mid
    blend = 3 * s**2 - 2 * s**3
    blend_ds = 6 * s - 6 * s**2
    bump = np.sin(np.pi * s) ** 2
    bump_ds = np.pi * np.sin(2 * np.pi * s)
    q = (1 - blend)[:, None] * q0 + blend[:, None] * qf + bump[:, None] * d
    v = (blend_ds[:, None] * (qf - q0) + bump_ds[:, None] * d) / duration
    inside = (q >= lower) & (q <= upper)
    q = np.clip(q, lower, upper)
    v = np.where(inside, v, 0.0)  # on a clipped stretch the path does not move
    return q, v
