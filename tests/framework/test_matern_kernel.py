"""Compiled Matérn 5/2 loops: bit for bit the kriging surrogate's NumPy passes."""

import numpy as np
import pytest
from libm import assert_same, numpy_matches_libm

from daimyo_mdao.surrogates import gp, matern_kernel
from daimyo_mdao.surrogates.gp import KrigingSurrogate

pytestmark = pytest.mark.skipif(not matern_kernel.AVAILABLE, reason="numba is not installed")

#: The loops call the C library's exp; bit for bit where NumPy does too (no AVX-512).
EXACT = numpy_matches_libm("exp")


def same(a, b, rtol=1e-10):
    """Bit for bit where NumPy calls the C library's exp, else to ``rtol``."""
    assert_same(a, b, EXACT, rtol=rtol)


def bits(a):
    """Bit patterns (so that -0.0 differs from 0.0 and every last digit counts)."""
    return np.ascontiguousarray(a, dtype=float).view(np.int64)


def numpy_likelihood_parts(theta, xn, wc):
    """The NumPy form of the likelihood's correlations and gradient contraction."""
    dabs = np.abs(xn[:, None, :] - xn[None, :, :])
    u = dabs * theta
    poly = 1.0 + np.sqrt(5.0) * u + (5.0 / 3.0) * u * u
    corr = np.prod(poly, axis=-1) * np.exp(-np.sqrt(5.0) * np.sum(u, axis=-1))
    dlog = -(5.0 / 3.0) * u * u * (1.0 + np.sqrt(5.0) * u) / poly
    return corr, np.einsum("ij,ijk->k", wc, dlog)


# dimensions on both sides of NumPy's eight partial sums (7, 8, 9, 16, 17) and the paper's 12
@pytest.mark.parametrize("d", [2, 3, 7, 8, 9, 12, 16, 17])
def test_correlations_and_gradient_contraction_are_bit_identical(d):
    rng = np.random.default_rng(d)
    n = 37
    xn = rng.standard_normal((n, d))
    xn[5] = xn[2]                                   # a duplicated point: zero distances
    theta = 10.0 ** rng.uniform(-2.0, 1.0, d)
    wc = rng.standard_normal((n, n))
    corr_ref, grad_ref = numpy_likelihood_parts(theta, xn, wc)
    same(matern_kernel.correlation_matrix(theta, xn), corr_ref)
    same(gp.matern52_correlation(theta, np.abs(
        xn[:, None] - xn[None])), corr_ref)
    same(matern_kernel.log_correlation_gradient(theta, xn, wc), grad_ref)
    xb = rng.standard_normal((23, d))
    same(matern_kernel.cross_correlation(theta, xn, xb), gp._cross_correlation(theta, xn, xb))


def test_the_bit_comparison_sees_a_different_summation_order():
    # the sum of the scaled distances in order (not NumPy's pairwise order) changes last
    # digits: the comparison above would catch a loop that sums that way
    rng = np.random.default_rng(0)
    xn, theta = rng.standard_normal((60, 12)), 10.0 ** rng.uniform(-2.0, 1.0, 12)
    u = np.abs(xn[:, None, :] - xn[None, :, :]) * theta
    poly = 1.0 + np.sqrt(5.0) * u + (5.0 / 3.0) * u * u
    in_order = np.zeros(u.shape[:2])
    for k in range(12):
        in_order = in_order + u[..., k]
    corr_in_order = np.prod(poly, axis=-1) * np.exp(-np.sqrt(5.0) * in_order)
    assert not np.array_equal(bits(corr_in_order),
                              bits(matern_kernel.correlation_matrix(theta, xn)))


@pytest.mark.parametrize("poly", ["constant", "linear"])
def test_a_fit_and_its_predictions_are_bit_identical(poly):
    rng = np.random.default_rng(3)
    x = rng.random((90, 12))
    y = np.sin(3.0 * x).sum(axis=1) + 0.05 * rng.standard_normal(90)
    ref = KrigingSurrogate(poly=poly, kernel="numpy").fit(x, y)
    new = KrigingSurrogate(poly=poly).fit(x, y)
    assert new._compiled(12) and not ref._compiled(12)
    same(new.theta_, ref.theta_, rtol=1e-4)
    same([new.noise_, new.log_likelihood_], [ref.noise_, ref.log_likelihood_], rtol=1e-4)
    xt = rng.random((500, 12))
    for a, b in zip(new.predict(xt), ref.predict(xt)):
        same(a, b, rtol=1e-4)
    xc, yc = xt[:3], np.array([0.1, -0.2, 0.3])
    same(new.condition(xc, yc).predict(xt)[1], ref.condition(xc, yc).predict(xt)[1], rtol=1e-4)


def test_the_numpy_form_stays_for_unsupported_inputs_and_bad_settings():
    assert not matern_kernel.supports(1) and not matern_kernel.supports(129)
    assert matern_kernel.supports(2) and matern_kernel.supports(12)
    rng = np.random.default_rng(1)
    x = rng.random((25, 1))
    y = np.sin(4.0 * x[:, 0])
    one_d = KrigingSurrogate().fit(x, y)              # the NumPy form, the same result
    ref = KrigingSurrogate(kernel="numpy").fit(x, y)
    assert not one_d._compiled(1)
    same(one_d.predict(x)[0], ref.predict(x)[0])
    with pytest.raises(ValueError, match="kernel"):
        KrigingSurrogate(kernel="fortran")
