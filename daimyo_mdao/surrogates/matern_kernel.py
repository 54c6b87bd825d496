"""Compiled loops of the Matérn 5/2 kriging's fit and prediction, bit for bit its NumPy form.

Late in a paper-budget run the outer loop's planning fits two kriging surrogates on a
few hundred designs in 12 dimensions, and each likelihood evaluation of
:class:`~daimyo_mdao.surrogates.gp.KrigingSurrogate` builds, in NumPy passes, the
``n x n x d`` arrays of scaled distances, the Matérn polynomial factors and the
derivative of the log-correlation before contracting them: some fifteen passes through
arrays of tens of megabytes, most of the fit's time. These loops do the same
operations pair by pair, compiled by Numba, without the big arrays:

* :func:`correlation_matrix` is ``matern52_correlation(theta, |x_i - x_j|)`` of all
  pairs, computing each unordered pair once (``|a - b|`` equals ``|b - a|`` exactly);
* :func:`log_correlation_gradient` is the likelihood gradient's contraction
  ``sum_ij w_ij d corr_ij / d ln theta_k`` (``np.einsum("ij,ijk->k", w * corr, dlog)``);
* :func:`cross_correlation` is the prediction's correlation of two point sets.

Each keeps the NumPy form's operations and their order: the product over the
dimensions left to right, the sum over the dimensions in NumPy's pairwise order (eight
partial sums, then the rest), the contraction accumulated over the pairs in row-major
order, no fused multiply-adds or reassociation (Numba's default floating-point
semantics) and the C library's ``exp``, which NumPy calls too on processors without
AVX-512. So a fit, and a run's proposals, are bit for bit those of the NumPy form
(``tests/framework/test_matern_kernel.py`` compares bit patterns against it;
``benchmarks/planning.py`` replans a recorded iteration and checks its proposals).
"""

from __future__ import annotations

import math

import numpy as np

from daimyo_mdao.jit import AVAILABLE, cached_njit

__all__ = ["AVAILABLE", "correlation_matrix", "cross_correlation", "log_correlation_gradient",
           "supports"]

_SQRT5 = math.sqrt(5.0)
_NEG_SQRT5 = -_SQRT5
_FIVE_THIRDS = 5.0 / 3.0
_NEG_FIVE_THIRDS = -(5.0 / 3.0)
#: Largest dimension whose pairwise sum NumPy takes in one block (``PW_BLOCKSIZE``).
_PAIRWISE_BLOCK = 128


def supports(d: int) -> bool:
    """Whether the compiled loops reproduce NumPy for inputs of ``d`` dimensions.

    From 2 dimensions up to one block of NumPy's pairwise sum; for one dimension
    ``np.einsum`` contracts in a dot product's order (partial sums), which the loops do
    not reproduce, so the NumPy form serves there.
    """
    return AVAILABLE and 2 <= d <= _PAIRWISE_BLOCK


@cached_njit(inline="always")
def _pairwise_sum(u, d):  # pragma: no cover - compiled
    # NumPy's pairwise sum of one block: in order below 8 terms, else eight partial sums
    # over strides of 8 combined as a tree, then the remaining terms in order
    if d < 8:
        s = 0.0
        for k in range(d):
            s = s + u[k]
        return s
    r0, r1, r2, r3 = u[0], u[1], u[2], u[3]
    r4, r5, r6, r7 = u[4], u[5], u[6], u[7]
    i = 8
    while i < d - d % 8:
        r0 = r0 + u[i]
        r1 = r1 + u[i + 1]
        r2 = r2 + u[i + 2]
        r3 = r3 + u[i + 3]
        r4 = r4 + u[i + 4]
        r5 = r5 + u[i + 5]
        r6 = r6 + u[i + 6]
        r7 = r7 + u[i + 7]
        i += 8
    s = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < d:
        s = s + u[i]
        i += 1
    return s


@cached_njit(error_model="numpy")
def _correlation_matrix(xn, theta, out):  # pragma: no cover - compiled
    # each unordered pair once; per pair the product over the dimensions left to right
    # (1 * x is x, so it may start from 1) and NumPy's pairwise sum of the u_k
    n, d = xn.shape
    u = np.empty(d)
    for i in range(n):
        for j in range(i, n):
            p = 1.0
            for k in range(d):
                uk = abs(xn[i, k] - xn[j, k]) * theta[k]
                u[k] = uk
                p = p * ((1.0 + _SQRT5 * uk) + (_FIVE_THIRDS * uk) * uk)
            c = p * math.exp(_NEG_SQRT5 * _pairwise_sum(u, d))
            out[i, j] = c
            out[j, i] = c


@cached_njit(error_model="numpy")
def _log_correlation_gradient(xn, theta, wc, grad):  # pragma: no cover - compiled
    n, d = xn.shape
    for k in range(d):
        grad[k] = 0.0
    for i in range(n):
        for j in range(n):
            w = wc[i, j]
            for k in range(d):
                uk = abs(xn[i, k] - xn[j, k]) * theta[k]
                pk = (1.0 + _SQRT5 * uk) + (_FIVE_THIRDS * uk) * uk
                dlog = (((_NEG_FIVE_THIRDS * uk) * uk) * (1.0 + _SQRT5 * uk)) / pk
                grad[k] = grad[k] + w * dlog


@cached_njit(error_model="numpy")
def _cross_correlation(xa, xbt, theta, out):  # pragma: no cover - compiled
    # one row of out at a time, the dimensions in the outer loop so that the loop over
    # the points of xb (columns of xbt) vectorises; each element sees the same
    # operations in the same order as in a loop over the dimensions per element
    ma, d = xa.shape
    nb = xbt.shape[1]
    p = np.empty(nb)
    t = np.empty(nb)
    for i in range(ma):
        for j in range(nb):
            p[j] = 1.0
            t[j] = 0.0
        for k in range(d):
            a = xa[i, k]
            th = theta[k]
            row = xbt[k]
            for j in range(nb):
                uk = abs(a - row[j]) * th
                p[j] = p[j] * ((1.0 + _SQRT5 * uk) + (_FIVE_THIRDS * uk) * uk)
                t[j] = t[j] + uk
        for j in range(nb):
            out[i, j] = p[j] * math.exp(_NEG_SQRT5 * t[j])


def _rows(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float)


def correlation_matrix(theta: np.ndarray, xn: np.ndarray) -> np.ndarray:
    """Matérn 5/2 correlations of all pairs of points, ``(n, n)``.

    Bit for bit ``gp.matern52_correlation(theta, np.abs(xn[:, None] - xn[None]))``.

    Parameters
    ----------
    theta : numpy.ndarray
        Inverse length scales, shape (d,).
    xn : numpy.ndarray
        Points, shape (n, d).

    Returns
    -------
    numpy.ndarray
        Shape (n, n).
    """
    xn = _rows(xn)
    out = np.empty((xn.shape[0], xn.shape[0]))
    _correlation_matrix(xn, _rows(theta), out)
    return out


def log_correlation_gradient(theta: np.ndarray, xn: np.ndarray, wc: np.ndarray) -> np.ndarray:
    """Contraction ``sum_ij wc_ij dlog_ijk`` over all pairs, ``(d,)``.

    ``dlog_ijk = d ln corr_ij / d ln theta_k = -(5/3) u^2 (1 + sqrt5 u) / poly`` with
    ``u = theta_k |x_ik - x_jk|``; with ``wc = w * corr`` this is the likelihood gradient's
    ``np.einsum("ij,ijk->k", wc, dlog)``, accumulated in the same order (bit for bit).

    Parameters
    ----------
    theta : numpy.ndarray
        Inverse length scales, shape (d,).
    xn : numpy.ndarray
        Points, shape (n, d).
    wc : numpy.ndarray
        Weights of the pairs, shape (n, n).

    Returns
    -------
    numpy.ndarray
        Shape (d,).
    """
    xn = _rows(xn)
    grad = np.empty(xn.shape[1])
    _log_correlation_gradient(xn, _rows(theta), _rows(wc), grad)
    return grad


def cross_correlation(theta: np.ndarray, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
    """Matérn 5/2 correlations between two point sets, ``(ma, nb)``.

    Bit for bit the NumPy form of ``gp._cross_correlation`` (one dimension at a time:
    the product and the sum over the dimensions taken in order).

    Parameters
    ----------
    theta : numpy.ndarray
        Inverse length scales, shape (d,).
    xa, xb : numpy.ndarray
        Points, shapes (ma, d) and (nb, d).

    Returns
    -------
    numpy.ndarray
        Shape (ma, nb).
    """
    xa, xbt = _rows(xa), _rows(np.asarray(xb, dtype=float).T)
    out = np.empty((xa.shape[0], xbt.shape[1]))
    _cross_correlation(xa, xbt, _rows(theta), out)
    return out
