"""Random joint-space starts: within the bounds, at rest at both ends, reproducible."""

from __future__ import annotations

import numpy as np

from ffspace.sweep.starts import random_joint_path, start_seed


def test_random_paths_stay_in_bounds_and_start_and_end_at_rest():
    t = np.linspace(0.0, 4.0, 201)
    q0, qf = np.array([0.53, 0.778]), np.array([0.615, -0.326])
    lo, hi = np.full(2, -np.pi / 2), np.full(2, np.pi / 2)
    vias = []
    for seed in range(20):
        q, v = random_joint_path(t, q0, qf, lo, hi, np.random.default_rng(seed))
        assert q.shape == (201, 2) and v.shape == (201, 2)
        assert np.all(q >= lo - 1e-15) and np.all(q <= hi + 1e-15)
        np.testing.assert_allclose(q[0], q0, atol=1e-12)
        np.testing.assert_allclose(q[-1], qf, atol=1e-12)
        np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-12)
        vias.append(q[100])
        # where the path is not clipped the rates are its time derivative
        free = np.all((q > lo) & (q < hi), axis=1)
        inside = free[:-2] & free[1:-1] & free[2:]  # a sample and both neighbours unclipped
        dq = np.gradient(q, t, axis=0)
        np.testing.assert_allclose(v[1:-1][inside], dq[1:-1][inside], atol=0.02)
    spread = np.ptp(np.array(vias), axis=0)
    assert np.all(spread > 1.0)  # the via points cover the box, not one corner


def test_unbounded_joints_get_a_finite_via_point():
    t = np.linspace(0.0, 1.0, 11)
    q, _ = random_joint_path(t, np.zeros(1), np.ones(1), np.array([-np.inf]), np.array([np.inf]),
                             np.random.default_rng(0))
    assert np.all(np.isfinite(q)) and abs(q[5, 0] - 0.5) <= np.pi


def test_start_seeds_are_reproducible_and_distinct():
    assert start_seed(0, "abc", 1) == start_seed(0, "abc", 1)
    seeds = {start_seed(s, p, k) for s in (0, 1) for p in ("a", "b") for k in range(3)}
    assert len(seeds) == 12
