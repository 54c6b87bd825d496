import numpy as np
import openmdao.api as om
import pytest
from openmdao.utils.assert_utils import assert_check_partials

from daimyo_mdao.uncertainty import (
    DEFAULT_SAMPLES,
    MonteCarloUP,
    MonteCarloUPComp,
    UncertaintyPropagationError,
    monte_carlo_moments,
)


def test_moments_are_eq_up():
    v = np.array([1.0, 2.0, 4.0, 7.0])
    mean, var = monte_carlo_moments(v)
    assert mean == pytest.approx(3.5)
    assert var == pytest.approx(np.mean((v - 3.5) ** 2))       # the paper's 1/N
    _, var1 = monte_carlo_moments(v, ddof=1)
    assert var1 == pytest.approx(np.var(v, ddof=1))
    with pytest.raises(ValueError):
        monte_carlo_moments(np.ones(1), ddof=1)


def test_closed_form_linear_gaussian():
    # L = a + b eps + c eps^2 with eps ~ N(0, 1): E = a + c, V = b^2 + 2 c^2
    a, b, c = 3.0, 0.5, 0.2
    up = MonteCarloUP(n_samples=20000, seed=5)
    eps = up.draw(lambda g: g.standard_normal())
    res = up.propagate(lambda e: a + b * e + c * e**2, eps)
    var_true = b**2 + 2 * c**2
    se_mean = np.sqrt(var_true / up.n_samples)
    assert abs(res.mean - (a + c)) < 4 * se_mean
    # standard error of the variance estimate: sqrt((mu4 - sigma^4) / N), mu4 from the samples
    mu4 = np.mean((res.values - res.mean) ** 4)
    assert abs(res.variance - var_true) < 4 * np.sqrt((mu4 - var_true**2) / up.n_samples)
    assert res.ok and res.n_failed == 0


def test_common_random_numbers():
    up = MonteCarloUP(n_samples=64, seed=9)
    e1 = up.draw(lambda g: g.standard_normal(3), 2)
    e2 = MonteCarloUP(n_samples=64, seed=9).draw(lambda g: g.standard_normal(3), 2)
    np.testing.assert_array_equal(e1, e2)                    # identical inputs, identical eps
    assert not np.array_equal(e1, up.draw(lambda g: g.standard_normal(3), 3))
    assert not np.array_equal(e1, MonteCarloUP(64, seed=10).draw(
        lambda g: g.standard_normal(3), 2))
    # the first samples do not depend on N
    np.testing.assert_array_equal(MonteCarloUP(8, seed=9).draw(
        lambda g: g.standard_normal(3), 2), e1[:8])

    def design(d):
        return lambda e: 10.0 + d + e[:, 0] + 0.1 * d * e[:, 1]

    r1 = up.propagate(design(0.0), e1)
    r2 = up.propagate(design(0.05), e1)
    r1_again = up.propagate(design(0.0), e2)
    assert r1.mean == r1_again.mean and r1.variance == r1_again.variance
    # with common random numbers the estimated difference is (nearly) the true 0.05 ...
    assert r2.mean - r1.mean == pytest.approx(0.05, abs=0.02)
    # ... while independent samples scatter by sqrt(2 / N) ~ 0.18
    indep = MonteCarloUP(64, seed=10).draw(lambda g: g.standard_normal(3), 2)
    r2i = up.propagate(design(0.05), indep)
    assert abs((r2i.mean - r1.mean) - 0.05) > abs((r2.mean - r1.mean) - 0.05)


def test_a_failed_sample_fails_the_propagation():
    up = MonteCarloUP(n_samples=4)
    with pytest.raises(UncertaintyPropagationError):
        up.propagate(lambda e: (np.ones(4), np.array([True, True, False, True])), range(4))
    with pytest.raises(om.AnalysisError):
        up.propagate(lambda e: np.array([1.0, np.nan, 2.0, 3.0]), range(4))
    res = up.moments(np.array([1.0, 2.0, 3.0, 4.0]), np.array([1, 1, 0, 1]))
    assert np.isnan(res.mean) and res.n_failed == 1
    with pytest.raises(ValueError):
        MonteCarloUP(n_samples=0)


def _problem(n=5, k=2, ddof=0):
    p = om.Problem(reports=False)
    p.model.add_subsystem("up", MonteCarloUPComp(n_samples=n, n_quantities=k, ddof=ddof,
                                                 units="N*s"), promotes=["*"])
    p.setup(force_alloc_complex=True)
    return p


def test_up_comp_values_and_partials():
    p = _problem()
    rng = np.random.default_rng(0)
    v = rng.normal(10, 2, (2, 5))
    p.set_val("values", v)
    p.run_model()
    np.testing.assert_allclose(p.get_val("mean"), v.mean(axis=1))
    np.testing.assert_allclose(p.get_val("variance"), v.var(axis=1))
    assert_check_partials(p.check_partials(method="cs", out_stream=None))
    p1 = _problem(ddof=1)
    p1.set_val("values", v)
    p1.run_model()
    np.testing.assert_allclose(p1.get_val("variance"), v.var(axis=1, ddof=1))
    assert_check_partials(p1.check_partials(method="cs", out_stream=None))
    assert DEFAULT_SAMPLES >= 8


def test_up_comp_raises_analysis_error_on_failure():
    p = _problem()
    s = np.ones((2, 5))
    s[1, 3] = 0.0
    p.set_val("success", s)
    with pytest.raises(om.AnalysisError, match="1 of 10 samples failed"):
        p.run_model()
