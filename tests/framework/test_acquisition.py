"""Acquisition functions and hypervolume tools against independent references."""

import numpy as np
import pytest
from scipy import integrate, stats

from daimyo_mdao.surrogates.acquisition import (
    HypervolumeImprovement,
    box_decomposition,
    expected_hypervolume_improvement,
    expected_improvement,
    hypervolume,
    hypervolume_improvement,
    log_expected_hypervolume_improvement,
    log_expected_improvement,
    log_probability_of_feasibility,
    monte_carlo_hypervolume_improvement,
    non_dominated,
    probability_of_feasibility,
)


def random_front(rng, n, m):
    """A random non-dominated set of n points in [0, 1]^m."""
    pts = rng.random((4 * n, m))
    pts = pts[non_dominated(pts)]
    return pts[:n]


def brute_hypervolume(points, ref, n=400_000, seed=0):
    """Monte Carlo hypervolume, independent of the module's algorithms."""
    rng = np.random.default_rng(seed)
    low = points.min(axis=0)
    s = low + rng.random((n, len(ref))) * (ref - low)
    dominated = np.zeros(n, dtype=bool)
    for p in points:
        dominated |= np.all(p <= s, axis=1)
    vol = np.prod(ref - low)
    frac = dominated.mean()
    return vol * frac, vol * np.sqrt(frac * (1 - frac) / n)


def test_expected_improvement_matches_numerical_integral():
    mean, std, best = 0.3, 0.7, 0.1
    y = np.linspace(mean - 12 * std, best, 200_001)
    integrand = (best - y) * stats.norm.pdf(y, mean, std)
    reference = np.trapezoid(integrand, y)
    assert expected_improvement(np.array([mean]), np.array([std]), best)[0] == pytest.approx(
        reference, rel=1e-8)


def test_log_expected_improvement_is_accurate_and_finite_far_away():
    mean = np.linspace(-3.0, 60.0, 400)
    std = np.full_like(mean, 1.3)
    ei = expected_improvement(mean, std, 0.0)
    log_ei = log_expected_improvement(mean, std, 0.0)
    ok = ei > 1e-300
    np.testing.assert_allclose(log_ei[ok], np.log(ei[ok]), rtol=0, atol=1e-9)
    assert np.all(np.isfinite(log_ei))
    assert np.all(np.diff(log_ei) < 0)  # monotone in the mean, also where EI underflows
    # asymptote phi(z) / z^2 for z -> -inf
    z = -50.0
    expected = -0.5 * z * z - 0.5 * np.log(2 * np.pi) - 2 * np.log(-z) + np.log1p(-3 / z**2)
    assert log_expected_improvement(np.array([50.0]), np.array([1.0]), 0.0)[0] == pytest.approx(
        expected, abs=1e-5)


def test_probability_of_feasibility_against_scipy():
    mean = np.array([0.0, 5.0, -5.0, 0.0, 40.0])
    std = np.array([1.0, 1.0, 2.0, 0.5, 1.0])
    lower = np.array([-1.0, -np.inf, -np.inf, 2.0, 30.0])
    upper = np.array([1.0, 0.0, np.inf, np.inf, 31.0])
    expected = stats.norm.cdf(upper, mean, std) - stats.norm.cdf(lower, mean, std)
    np.testing.assert_allclose(probability_of_feasibility(mean, std, lower, upper), expected,
                               rtol=1e-10)
    # deep tails stay finite in log form: P(30 <= N(40, 1) <= 31) ~ exp(-40.5 - ...)
    log_p = log_probability_of_feasibility(mean, std, lower, upper)
    assert np.isfinite(log_p[-1])
    assert log_p[-1] == pytest.approx(np.log(stats.norm.sf(9.0) - stats.norm.sf(10.0)), rel=1e-8)


def test_non_dominated_keeps_one_of_duplicates():
    pts = np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 0.5], [0.5, 0.5], [0.6, 0.6], [1.0, 1.0]])
    assert non_dominated(pts).tolist() == [True, True, True, False, False, False]


def test_hypervolume_known_values():
    ref = np.array([1.1, 1.1])
    assert hypervolume(np.array([[0.0, 0.0]]), ref) == pytest.approx(1.21)
    # two points: union of [0.5, 1.1] x [0.1, 1.1] and [0.1, 1.1] x [0.5, 1.1]
    pts = np.array([[0.5, 0.1], [0.1, 0.5]])
    by_hand = 0.6 * 1.0 + 1.0 * 0.6 - 0.6 * 0.6  # two rectangles minus their overlap
    assert hypervolume(pts, ref) == pytest.approx(by_hand)
    # points that do not dominate the reference contribute nothing
    assert hypervolume(np.array([[1.2, 0.0], [0.0, 1.1]]), ref) == 0.0
    # ZDT1 true front, dense: 1/10 + 2/3 + 0.11
    f1 = np.linspace(0, 1, 200_001)
    front = np.column_stack([f1, 1 - np.sqrt(f1)])
    assert hypervolume(front, ref) == pytest.approx(0.1 + 2 / 3 + 0.11, abs=1e-4)


@pytest.mark.parametrize("m", [2, 3])
def test_hypervolume_against_monte_carlo(m):
    rng = np.random.default_rng(m)
    pts = random_front(rng, 12, m)
    ref = np.full(m, 1.1)
    est, se = brute_hypervolume(pts, ref)
    assert abs(hypervolume(pts, ref) - est) < 4 * se


@pytest.mark.parametrize("m", [2, 3])
def test_box_decomposition_covers_the_non_dominated_region(m):
    rng = np.random.default_rng(10 + m)
    pts = random_front(rng, 9, m)
    ref = np.full(m, 1.2)
    lower, upper = box_decomposition(pts, ref)
    # cells are disjoint: sample points belong to exactly one cell iff not dominated
    s = rng.random((20_000, m)) * 1.2
    inside = np.all((s[:, None, :] > lower[None]) & (s[:, None, :] <= upper[None]), axis=2)
    dominated = np.zeros(len(s), dtype=bool)
    for p in pts:
        dominated |= np.all(p <= s, axis=1)
    counts = inside.sum(axis=1)
    assert np.all(counts <= 1)
    np.testing.assert_array_equal(counts == 1, ~dominated)
    if m == 2:
        assert len(lower) == len(pts) + 1  # the strips of Couckuyt et al. / Emmerich


@pytest.mark.parametrize("m", [2, 3])
def test_hypervolume_improvement_equals_difference_of_hypervolumes(m):
    rng = np.random.default_rng(20 + m)
    pts = random_front(rng, 10, m)
    ref = np.full(m, 1.1)
    cells = box_decomposition(pts, ref)
    y = rng.random((25, m)) * 1.1
    hv0 = hypervolume(pts, ref)
    expected = [hypervolume(np.vstack([pts, yi]), ref) - hv0 for yi in y]
    np.testing.assert_allclose(hypervolume_improvement(y, cells), expected, atol=1e-12)


def quadrature_hei(mean, std, front, ref):
    """HEI = int over the non-dominated region A of P(Y1 <= z1) P(Y2 <= z2) dz, by quadrature.

    For each z1 the free part of A is z2 < t(z1) = min{p2 : p1 <= z1} (or r2); the z2
    integral of the normal CDF is done in closed form with scipy.stats, the z1 integral
    by adaptive quadrature between the front's breakpoints. No cells are used.
    """
    def t_of(z1):
        below = front[front[:, 0] <= z1]
        return min(ref[1], below[:, 1].min()) if len(below) else ref[1]

    def g2(t):  # int_{-inf}^t Phi((z - m) / s) dz
        a = (t - mean[1]) / std[1]
        return (t - mean[1]) * stats.norm.cdf(a) + std[1] * stats.norm.pdf(a)

    def integrand(z1):
        return stats.norm.cdf(z1, mean[0], std[0]) * g2(t_of(z1))

    breaks = np.unique(np.concatenate([[mean[0] - 12 * std[0]], front[:, 0], [ref[0]]]))
    breaks = breaks[breaks <= ref[0]]
    return sum(integrate.quad(integrand, a, b, epsabs=1e-13, epsrel=1e-10)[0]
               for a, b in zip(breaks[:-1], breaks[1:]))


@pytest.mark.parametrize("seed", range(5))
def test_two_objective_hei_closed_form_agrees_with_monte_carlo(seed):
    """The issue's check: closed-form 2-D HEI vs Monte Carlo within three standard errors.

    The Monte Carlo improvement of each sample is the cell sum, which the test above
    checks against differences of hypervolumes; a grid quadrature of
    ``int_A P(Y <= z) dz`` over the non-dominated region ``A`` is a third, cell-free
    reference.
    """
    rng = np.random.default_rng(100 + seed)
    front = random_front(rng, int(rng.integers(1, 15)), 2)
    ref = np.array([1.1, 1.1])
    # candidates around the front (a Monte Carlo estimate of a rare event is no check)
    mean = front[rng.integers(len(front), size=4)] + rng.uniform(-0.15, 0.1, (4, 2))
    std = 0.05 + 0.35 * rng.random((4, 2))
    closed = expected_hypervolume_improvement(mean, std, front, ref)
    est, se = monte_carlo_hypervolume_improvement(mean, std, rng.standard_normal((200_000, 2)),
                                                  front, ref)
    assert np.all(np.abs(closed - est) <= 3 * se)
    for k in range(len(mean)):
        assert closed[k] == pytest.approx(quadrature_hei(mean[k], std[k], front, ref),
                                          rel=1e-6, abs=1e-12)


def test_three_objective_hei_closed_form_agrees_with_monte_carlo():
    rng = np.random.default_rng(7)
    front = random_front(rng, 8, 3)
    ref = np.full(3, 1.1)
    mean = rng.random((5, 3))
    std = 0.05 + 0.3 * rng.random((5, 3))
    closed = expected_hypervolume_improvement(mean, std, front, ref)
    est, se = monte_carlo_hypervolume_improvement(mean, std, rng.standard_normal((40_000, 3)),
                                                  front, ref)
    assert np.all(np.abs(closed - est) <= 3 * se + 1e-12)


def test_log_hei_matches_and_stays_finite():
    rng = np.random.default_rng(3)
    front = random_front(rng, 12, 2)
    ref = np.array([1.1, 1.1])
    mean = rng.random((200, 2)) * 4.0
    std = 0.01 + 0.3 * rng.random((200, 2))
    hei = expected_hypervolume_improvement(mean, std, front, ref)
    log_hei = log_expected_hypervolume_improvement(mean, std, front, ref)
    ok = hei > 1e-250
    np.testing.assert_allclose(log_hei[ok], np.log(hei[ok]), atol=1e-8)
    assert np.all(np.isfinite(log_hei))
    assert np.sum(~ok) > 0  # the test does exercise the underflow region
    # farther from the front -> smaller log HEI, even where HEI is 0.0 in floating point
    far = np.array([[3.0, 3.0], [6.0, 6.0], [12.0, 12.0]])
    vals = log_expected_hypervolume_improvement(far, np.full_like(far, 0.05), front, ref)
    assert vals[0] > vals[1] > vals[2] > -np.inf


def test_hypervolume_improvement_class_methods():
    rng = np.random.default_rng(4)
    front = random_front(rng, 6, 2)
    ref = np.array([1.1, 1.1])
    mean = rng.random((3, 2))
    std = 0.1 + 0.1 * rng.random((3, 2))
    exact = HypervolumeImprovement(front, ref)
    np.testing.assert_allclose(exact(mean, std), expected_hypervolume_improvement(mean, std,
                                                                                   front, ref))
    normals = rng.standard_normal((50_000, 2))
    mc = HypervolumeImprovement(front, ref, "mc", normals)
    _, se = monte_carlo_hypervolume_improvement(mean, std, normals, front, ref)
    assert np.all(np.abs(mc(mean, std) - exact(mean, std)) <= 3 * se)
    with pytest.raises(ValueError, match="normals"):
        HypervolumeImprovement(front, ref, "mc")
