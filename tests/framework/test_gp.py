"""Kriging surrogate: equivalence with SMT, likelihood optimum, noise, conditioning."""

import warnings

import numpy as np
import pytest
from smt.surrogate_models import KRG

from daimyo_mdao.surrogates.classifier import FailureClassifier
from daimyo_mdao.surrogates.gp import GPHyperparameters, KrigingSurrogate


def zdt1_f2(x):
    g = 1 + 9 * x[:, 1:].mean(axis=1)
    return g * (1 - np.sqrt(x[:, 0] / g))


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    x = rng.random((40, 4))
    return x, zdt1_f2(x), rng.random((300, 4))


@pytest.mark.parametrize("poly", ["constant", "linear"])
def test_predictions_equal_smt_with_the_same_hyperparameters(data, poly):
    x, y, xt = data
    gp = KrigingSurrogate(poly=poly).fit(x, y)
    sm = gp.to_smt()
    mean, var = gp.predict(xt)
    np.testing.assert_allclose(mean, sm.predict_values(xt).ravel(), rtol=1e-7, atol=1e-8)
    if poly == "constant":
        np.testing.assert_allclose(var, sm.predict_variances(xt).ravel(), rtol=1e-5,
                                   atol=1e-9 * var.max())
    # SMT's reduced likelihood (log10 form) at the same point is ours / ln 10
    smt_ll = sm._reduced_likelihood_function(np.r_[sm.optimal_theta, sm.optimal_noise])[0]
    assert smt_ll * np.log(10) == pytest.approx(gp.log_likelihood_, rel=1e-8)
    # SMT 2.15 solves with G^T as an upper triangle in _predict_variances (scipy's default
    # lower=False), which is wrong for a trend with more than one term; check the
    # universal-kriging variance against the textbook formula instead, for both trends.
    # a well-conditioned model (fixed nugget 1e-4) so that explicit inverses are accurate
    gp = KrigingSurrogate(poly=poly, noise=1e-4).fit(x, y)
    var = gp.predict(xt)[1]
    xn = (x - gp.x_offset_) / gp.x_scale_
    xs = (xt - gp.x_offset_) / gp.x_scale_
    corr = lambda a, b: np.prod(  # noqa: E731
        (1 + np.sqrt(5) * (u := np.abs(a[:, None] - b[None]) * gp.theta_) + 5 / 3 * u**2)
        * np.exp(-np.sqrt(5) * u), axis=2)
    k = corr(xn, xn) + gp._diag * np.eye(len(x))
    r = corr(xs, xn)
    big_f = np.ones((len(x), 1)) if poly == "constant" else np.hstack([np.ones((len(x), 1)), xn])
    small_f = np.ones((len(xt), 1)) if poly == "constant" else np.hstack(
        [np.ones((len(xt), 1)), xs])
    kinv = np.linalg.inv(k)
    a = small_f - r @ kinv @ big_f
    b = 1 - np.einsum("ij,jk,ik->i", r, kinv, r) + np.einsum(
        "ij,jk,ik->i", a, np.linalg.inv(big_f.T @ kinv @ big_f), a)
    np.testing.assert_allclose(var, gp._fac.sigma2 * gp.y_std_**2 * b, rtol=1e-6,
                               atol=1e-10 * var.max())


def test_fit_is_at_least_as_likely_as_smt_own_optimisation(data):
    x, y, _ = data
    gp = KrigingSurrogate().fit(x, y)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sm = KRG(corr="matern52", eval_noise=True, print_global=False, n_start=5)
        sm.set_training_values(x, y)
        sm.train()
    smt_ll = sm._reduced_likelihood_function(np.r_[sm.optimal_theta, sm.optimal_noise])[0]
    assert gp.log_likelihood_ >= smt_ll * np.log(10) - 1e-6


def test_analytic_gradient_matches_finite_differences(data):
    x, y, _ = data
    gp = KrigingSurrogate()
    gp._set_data(x, y)
    xn = gp.x_norm_
    dabs = np.abs(xn[:, None, :] - xn[None, :, :])
    f = np.ones((len(x), 1))
    p = np.array([-0.3, 0.2, -1.0, 0.1, -5.0])
    val, grad = gp._neg_log_likelihood(p, dabs, f, True, 0.0)
    fd = np.empty_like(p)
    for k in range(len(p)):
        e = np.zeros_like(p)
        e[k] = 1e-6
        fd[k] = (gp._neg_log_likelihood(p + e, dabs, f, True, 0.0)[0]
                 - gp._neg_log_likelihood(p - e, dabs, f, True, 0.0)[0]) / 2e-6
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-5)


def test_interpolates_noise_free_data_and_predicts_well(data):
    x, y, xt = data
    gp = KrigingSurrogate(noise=0.0).fit(x, y)
    mean, var = gp.predict(x)
    np.testing.assert_allclose(mean, y, atol=1e-6 * np.ptp(y))
    assert np.all(var < 1e-8 * np.var(y))
    # smooth deterministic data: the ML nugget goes to (nearly) nothing
    rng = np.random.default_rng(5)
    xs = rng.random((30, 2))
    smooth = KrigingSurrogate().fit(xs, np.sin(3 * xs[:, 0]) + xs[:, 1] ** 2)
    assert smooth.noise_ < 1e-6
    err = gp.predict(xt, return_variance=False) - zdt1_f2(xt)
    assert np.sqrt(np.mean(err**2)) < 0.05 * np.std(zdt1_f2(xt))


def test_noise_estimated_by_maximum_likelihood():
    rng = np.random.default_rng(1)
    x = rng.random((120, 2))
    clean = np.sin(6 * x[:, 0]) + np.cos(4 * x[:, 1])
    sigma = 0.1
    gp = KrigingSurrogate().fit(x, clean + sigma * rng.standard_normal(len(x)))
    # nugget is relative to the process variance: absolute noise std recovered to ~25 %
    noise_std = np.sqrt(gp.noise_ * gp._fac.sigma2) * gp.y_std_
    assert 0.75 * sigma < noise_std < 1.3 * sigma
    # the regressive mean is closer to the clean function than the data are
    mean = gp.predict(x, return_variance=False)
    assert np.sqrt(np.mean((mean - clean) ** 2)) < 0.7 * sigma


def test_warm_start_reproduces_the_optimum(data):
    x, y, _ = data
    cold = KrigingSurrogate().fit(x, y)
    warm = KrigingSurrogate().fit(x, y, warm_start=cold.hyperparameters_)
    assert warm.log_likelihood_ >= cold.log_likelihood_ - 1e-6
    round_trip = GPHyperparameters.from_dict(cold.hyperparameters_.to_dict())
    np.testing.assert_array_equal(round_trip.theta, cold.hyperparameters_.theta)
    again = KrigingSurrogate().fit(x, y, warm_start=round_trip)
    np.testing.assert_array_equal(again.theta_, warm.theta_)  # a fit is a pure function


def test_condition_matches_fixed_hyperparameter_model(data):
    x, y, xt = data
    gp = KrigingSurrogate(noise=0.0).fit(x[:30], y[:30])
    cond = gp.condition(x[30:], y[30:])
    mean, var = cond.predict(x[30:])
    np.testing.assert_allclose(mean, y[30:], atol=1e-4 * np.ptp(y))
    assert np.all(var <= gp.predict(x[30:])[1] + 1e-12)
    # same hyperparameters, same data -> same predictions as a fit without search
    np.testing.assert_array_equal(cond.theta_, gp.theta_)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="at least 2"):
        KrigingSurrogate().fit(np.zeros((1, 2)), np.zeros(1))
    with pytest.raises(ValueError, match="finite"):
        KrigingSurrogate().fit(np.array([[0.0], [1.0]]), np.array([0.0, np.nan]))
    with pytest.raises(ValueError, match="poly"):
        KrigingSurrogate(poly="quadratic")


def test_classifier_learns_a_failure_disk():
    rng = np.random.default_rng(2)
    x = rng.random((80, 2))
    ok = np.hypot(x[:, 0] - 0.5, x[:, 1] - 0.4) > 0.3
    clf = FailureClassifier().fit(x, ok)
    grid = rng.random((2000, 2))
    truth = np.hypot(grid[:, 0] - 0.5, grid[:, 1] - 0.4) > 0.3
    p = clf.predict(grid)
    assert np.all((p >= 0) & (p <= 1))
    assert np.mean((p > 0.5) == truth) > 0.9
    assert clf.predict(np.array([[0.5, 0.4]]))[0] < 0.2  # centre of the disk
    assert clf.predict(np.array([[0.05, 0.95]]))[0] > 0.6


def test_classifier_prediction_is_scikit_learns_bit_for_bit():
    # predict skips the wrapper's input validation; the numbers must not change
    rng = np.random.default_rng(4)
    x = rng.random((60, 3))
    clf = FailureClassifier().fit(x, x[:, 0] + 0.3 * x[:, 1] > 0.6)
    grid = rng.random((500, 3))
    p = clf.predict(grid)
    ref = clf.model_.predict_proba(grid)[:, clf._success_column]
    np.testing.assert_array_equal(p.view(np.int64), ref.view(np.int64))
    assert 0.0 < p.min() < 0.5 < p.max() < 1.0
    with pytest.raises(ValueError, match="NaN"):      # scikit-learn's own message
        clf.predict(np.array([[0.1, np.nan, 0.3]]))
    with pytest.raises(ValueError, match="features"):
        clf.predict(rng.random((4, 2)))


def test_classifier_with_one_class_is_constant():
    x = np.random.default_rng(3).random((10, 3))
    assert np.all(FailureClassifier().fit(x, np.ones(10, bool)).predict(x) == 1.0)
    assert np.all(FailureClassifier().fit(x, np.zeros(10, bool)).predict(x) == 0.0)
