"""Legendre–Gauss nodes, quadrature weights and Lagrange-polynomial matrices.

The Gauss pseudospectral method (Benson et al. 2006, JGCD 29(6); Garg et al.
2010, Automatica 46(11)) approximates the state on ``[-1, 1]`` by the Lagrange
polynomial through the *support points* ``tau_0 = -1`` and the ``N``
Legendre–Gauss (LG) points, and collocates the dynamics at the LG points only.
Everything here is plain numpy and independent of CasADi.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = [
    "legendre_gauss",
    "barycentric_weights",
    "interpolation_matrix",
    "differentiation_matrix",
    "GaussMatrices",
    "gauss_matrices",
]


def legendre_gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Legendre–Gauss points and weights on ``[-1, 1]``.

    Parameters
    ----------
    n
        Number of points, ``n >= 1``.

    Returns
    -------
    tau, w
        Increasing points (roots of the Legendre polynomial ``P_n``) and the
        quadrature weights; the rule is exact for polynomials of degree
        ``2 n - 1``.

    Raises
    ------
    ValueError
        If ``n < 1``.
    """
    if int(n) < 1:
        raise ValueError(f"number of Legendre-Gauss points must be >= 1, got {n}")
    tau, w = np.polynomial.legendre.leggauss(int(n))
    return tau, w


def barycentric_weights(points: np.ndarray) -> np.ndarray:
    """Barycentric weights ``1 / prod_{j != i}(x_i - x_j)`` of distinct points.

    Parameters
    ----------
    points
        Distinct interpolation points.

    Returns
    -------
    numpy.ndarray
        One weight per point.
    """
    x = np.asarray(points, dtype=float)
    diff = x[:, None] - x[None, :]
    np.fill_diagonal(diff, 1.0)
    weights: np.ndarray = 1.0 / np.prod(diff, axis=1)
    return weights


def interpolation_matrix(points: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Matrix ``L`` with ``L[k, i] = l_i(targets[k])`` for the Lagrange basis on ``points``.

    The barycentric formula keeps this stable for the degrees used here; a
    target that coincides with a point gets the exact unit row.

    Parameters
    ----------
    points
        Distinct interpolation points (``n`` of them).
    targets
        Where to evaluate the basis (``m`` of them).

    Returns
    -------
    numpy.ndarray
        ``(m, n)`` matrix, so that ``L @ values`` interpolates.
    """
    x = np.asarray(points, dtype=float)
    t = np.atleast_1d(np.asarray(targets, dtype=float))
    bw = barycentric_weights(x)
    diff = t[:, None] - x[None, :]
    # (|diff| <= atol is np.isclose(diff, 0, rtol=0, atol) without its generic overhead,
    # which was a quarter of this function's time in the error estimates)
    exact = np.abs(diff) <= 1e-14
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = bw[None, :] / diff
        mat = terms / terms.sum(axis=1, keepdims=True)
    rows = exact.any(axis=1)
    if rows.any():
        mat[rows] = exact[rows].astype(float)
    out: np.ndarray = mat
    return out


def differentiation_matrix(points: np.ndarray) -> np.ndarray:
    """Square differentiation matrix of the Lagrange basis on ``points``.

    ``D[k, i] = l_i'(points[k])``; so ``D @ values`` is the derivative of the
    interpolating polynomial at the points.

    Parameters
    ----------
    points
        Distinct points.

    Returns
    -------
    numpy.ndarray
        ``(n, n)`` matrix.
    """
    x = np.asarray(points, dtype=float)
    bw = barycentric_weights(x)
    diff = x[:, None] - x[None, :]
    np.fill_diagonal(diff, 1.0)
    mat = (bw[None, :] / bw[:, None]) / diff
    np.fill_diagonal(mat, 0.0)
    # Rows of a differentiation matrix sum to zero (constants have zero slope);
    # setting the diagonal this way is more accurate than the explicit formula.
    np.fill_diagonal(mat, -mat.sum(axis=1))
    out: np.ndarray = mat
    return out


class GaussMatrices:
    """The constant matrices of one Gauss pseudospectral interval with ``n`` LG points.

    Attributes
    ----------
    n : int
        Number of LG (collocation) points.
    tau : numpy.ndarray
        The LG points, shape ``(n,)``.
    w : numpy.ndarray
        The LG weights, shape ``(n,)``.
    support : numpy.ndarray
        ``[-1, tau...]``, shape ``(n + 1,)``: the points the state polynomial passes through.
    D : numpy.ndarray
        ``(n, n + 1)`` Gauss pseudospectral differentiation matrix: derivative
        at the LG points of the state polynomial through the support points.
    integration : numpy.ndarray
        ``(n, n)`` matrix ``A = D[:, 1:]^{-1}``; ``x(tau_i) = x(-1) + A @ xdot``.
    """

    def __init__(self, n: int) -> None:
        self.n = int(n)
        self.tau, self.w = legendre_gauss(self.n)
        self.support = np.concatenate(([-1.0], self.tau))
        self.D = differentiation_matrix(self.support)[1:, :]
        self.integration = np.linalg.inv(self.D[:, 1:])


@lru_cache(maxsize=128)
def gauss_matrices(n: int) -> GaussMatrices:
    """Return the cached :class:`GaussMatrices` for ``n`` LG points (pure constants, safe to share).

    Parameters
    ----------
    n
        Number of LG points.

    Returns
    -------
    GaussMatrices
    """
    return GaussMatrices(n)
