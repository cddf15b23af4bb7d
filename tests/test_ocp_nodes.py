"""Legendre–Gauss nodes and Lagrange matrices against exact polynomial calculus."""

import numpy as np
import pytest

from ffspace.ocp.nodes import differentiation_matrix, gauss_matrices, interpolation_matrix, legendre_gauss


@pytest.mark.parametrize("n", [1, 2, 5, 12, 25])
def test_gauss_quadrature_exact_to_degree_2n_minus_1(n):
    tau, w = legendre_gauss(n)
    assert np.all(np.diff(tau) > 0) and np.all(np.abs(tau) < 1)
    for k in range(2 * n):
        exact = (1 - (-1) ** (k + 1)) / (k + 1)  # integral of t^k over [-1, 1]
        assert w @ tau**k == pytest.approx(exact, abs=1e-13)
    # and not exact at degree 2n (so the test could fail)
    exact = 2 / (2 * n + 1)
    assert abs(w @ tau ** (2 * n) - exact) > 1e-15


@pytest.mark.parametrize("n", [3, 8, 20])
def test_differentiation_matrix_is_exact_for_polynomials(n):
    g = gauss_matrices(n)
    rng = np.random.default_rng(n)
    coef = rng.normal(size=n + 1)  # degree n: the state polynomial's degree
    p = np.polynomial.Polynomial(coef)
    assert g.D.shape == (n, n + 1)
    assert np.allclose(g.D @ p(g.support), p.deriv()(g.tau), atol=1e-10 * max(1, n**2))
    D = differentiation_matrix(g.support)
    assert np.allclose(D.sum(axis=1), 0, atol=1e-12)


@pytest.mark.parametrize("n", [4, 10])
def test_integration_matrix_inverts_collocation(n):
    g = gauss_matrices(n)
    p = np.polynomial.Polynomial(np.arange(1.0, n + 1))  # degree n-1 derivative
    integral = p.integ(lbnd=-1)
    assert np.allclose(g.integration @ p(g.tau), integral(g.tau), atol=1e-12)
    # the end value by quadrature equals the integral over the whole interval
    assert g.w @ p(g.tau) == pytest.approx(integral(1.0), abs=1e-12)


def test_interpolation_matrix_reproduces_polynomials_and_nodes():
    x = np.cos(np.linspace(0, np.pi, 9))
    t = np.linspace(-1, 1, 33)
    p = np.polynomial.Polynomial([0.3, -1, 2, 0.5, 0, 1, -0.2, 0.1, 0.05])
    L = interpolation_matrix(x, t)
    assert np.allclose(L @ p(x), p(t), atol=1e-12)
    assert np.allclose(interpolation_matrix(x, x), np.eye(x.size))


def test_legendre_gauss_rejects_zero_points():
    with pytest.raises(ValueError):
        legendre_gauss(0)
