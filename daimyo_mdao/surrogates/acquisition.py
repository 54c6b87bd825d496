"""Acquisition functions and hypervolume tools of the Bayesian-optimisation driver.

Everything here is for *minimisation* and vectorised over candidate points:

* :func:`expected_improvement` and its stable logarithm (paper Eq. EI);
* :func:`probability_of_feasibility` of a Gaussian output within two-sided bounds;
* :func:`~daimyo_mdao.pareto.non_dominated`, :func:`~daimyo_mdao.pareto.hypervolume`
  and :func:`~daimyo_mdao.pareto.box_decomposition` of the region a front does not
  dominate into disjoint axis-aligned cells (Couckuyt, Deschrijver and Dhaene 2014,
  "Fast calculation of multiobjective probability of improvement and expected
  improvement criteria for Pareto optimization", J. Glob. Optim. 60) are defined in
  :mod:`daimyo_mdao.pareto` and re-exported here;
* :func:`expected_hypervolume_improvement`: the exact HEI over those cells. For a cell
  ``[l, u]`` and independent Gaussian objectives the improvement inside it is
  ``prod_j (u_j - max(Y_j, l_j))^+`` whose expectation factorises into
  ``prod_j (psi_j(u_j) - psi_j(l_j))`` with ``psi_j(b) = E[(b - Y_j)^+]``; the HEI is
  the sum over cells. It is exact for any number of objectives; the number of cells
  grows as ``(n + 1)^(m - 1)``;
* :func:`monte_carlo_hypervolume_improvement`: the Monte Carlo estimate (mean and
  standard error) from given standard-normal base samples (common random numbers keep
  it deterministic within one acquisition optimisation); the driver uses it on request
  (``BOSettings(hei="mc")``), the closed form being exact and cheaper on the same cells.
"""

from __future__ import annotations

import numpy as np
from scipy.special import erfcx, log_ndtr, ndtr

# the basic Pareto pieces live in daimyo_mdao.pareto; imported here for the HEI (and
# re-exported, so that ``from daimyo_mdao.surrogates.acquisition import hypervolume``
# keeps working)
from daimyo_mdao.pareto import box_decomposition, clean_front, hypervolume, non_dominated

__all__ = [
    "expected_improvement",
    "log_expected_improvement",
    "probability_of_feasibility",
    "log_probability_of_feasibility",
    "non_dominated",
    "hypervolume",
    "box_decomposition",
    "expected_hypervolume_improvement",
    "log_expected_hypervolume_improvement",
    "hypervolume_improvement",
    "monte_carlo_hypervolume_improvement",
    "HypervolumeImprovement",
]

_LOG_SQRT_2PI = 0.5 * np.log(2.0 * np.pi)
_SQRT_HALF_PI = np.sqrt(0.5 * np.pi)
_TINY_STD = 1e-12


def _normal_pdf(z: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * z * z - _LOG_SQRT_2PI)


def _psi(bound: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``E[(bound - Y)^+]`` for ``Y ~ N(mean, std^2)``; 0 where ``bound = -inf``."""
    bound, mean, std = np.broadcast_arrays(bound, mean, std)
    out = np.zeros(bound.shape)
    finite = np.isfinite(bound)
    sd = np.maximum(std, _TINY_STD)
    diff = np.where(finite, bound - mean, 0.0)
    z = diff / sd
    val = diff * ndtr(z) + sd * _normal_pdf(z)
    out[finite] = np.maximum(val[finite], 0.0)
    return out


def _log_h(z: np.ndarray) -> np.ndarray:
    """``log(phi(z) + z Phi(z))``, accurate for very negative ``z`` (no underflow)."""
    z = np.asarray(z, dtype=float)
    out = np.empty(z.shape)
    hi = z >= -1.0
    zh = z[hi]
    out[hi] = np.log(zh * ndtr(zh) + _normal_pdf(zh))
    mid = (~hi) & (z > -1e6)
    az = -z[mid]
    bracket = 1.0 - az * _SQRT_HALF_PI * erfcx(az / np.sqrt(2.0))
    out[mid] = (-0.5 * az * az - _LOG_SQRT_2PI) + np.log(np.maximum(bracket, 1e-300))
    far = (~hi) & ~mid
    az = -z[far]
    out[far] = -0.5 * az * az - _LOG_SQRT_2PI - 2.0 * np.log(az)
    return out


def _log_psi(bound: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``log E[(bound - Y)^+]``; ``-inf`` where ``bound = -inf``."""
    bound, mean, std = np.broadcast_arrays(bound, mean, std)
    sd = np.maximum(std, _TINY_STD)
    finite = np.isfinite(bound)
    z = np.where(finite, (np.where(finite, bound, 0.0) - mean) / sd, 0.0)
    return np.where(finite, _log_h(z) + np.log(sd), -np.inf)


def _log1mexp(x: np.ndarray) -> np.ndarray:
    """``log(1 - exp(x))`` for ``x <= 0``, accurate near 0 and for large ``-x``."""
    x = np.minimum(x, 0.0)
    with np.errstate(divide="ignore"):
        return np.where(x < -np.log(2.0), np.log1p(-np.exp(x)), np.log(-np.expm1(x)))


def expected_improvement(mean: np.ndarray, std: np.ndarray, best: float) -> np.ndarray:
    """Return the expected improvement below ``best`` of ``N(mean, std^2)`` (paper Eq. EI).

    Parameters
    ----------
    mean, std : numpy.ndarray
        Posterior mean and standard deviation at the candidates.
    best : float
        Incumbent (smallest feasible value).

    Returns
    -------
    numpy.ndarray
        ``(best - mean) Phi(z) + std phi(z)``, ``z = (best - mean) / std``.
    """
    return _psi(np.asarray(best, dtype=float), np.asarray(mean, float), np.asarray(std, float))


def log_expected_improvement(mean: np.ndarray, std: np.ndarray, best: float) -> np.ndarray:
    """Logarithm of :func:`expected_improvement`, accurate far below the incumbent.

    Uses ``EI = std h(z)``, ``h(z) = phi(z) + z Phi(z)``; for ``z < -1``
    ``h(z) = phi(z) (1 - |z| sqrt(pi/2) erfcx(|z| / sqrt2))`` (Ament et al. 2023,
    "Unexpected improvements to expected improvement"), and the asymptote
    ``phi(z) / z^2`` beyond ``|z| = 1e6``. Never returns NaN; ``-inf`` only for
    ``std = 0`` and ``mean >= best``.

    Parameters
    ----------
    mean, std : numpy.ndarray
        Posterior mean and standard deviation at the candidates.
    best : float
        Incumbent.

    Returns
    -------
    numpy.ndarray
        ``log EI``.
    """
    mean = np.asarray(mean, dtype=float)
    std = np.asarray(std, dtype=float)
    sd = np.maximum(std, _TINY_STD)
    z = (np.asarray(best, dtype=float) - mean) / sd
    return _log_h(z) + np.log(sd)


def probability_of_feasibility(
    mean: np.ndarray, std: np.ndarray, lower: np.ndarray | float, upper: np.ndarray | float
) -> np.ndarray:
    """Probability that ``N(mean, std^2)`` lies within ``[lower, upper]``.

    Parameters
    ----------
    mean, std : numpy.ndarray
        Posterior mean and standard deviation of the constraint.
    lower, upper : float or numpy.ndarray
        Bounds; ``-inf`` / ``inf`` for one-sided constraints.

    Returns
    -------
    numpy.ndarray
        ``Phi((upper - mean) / std) - Phi((lower - mean) / std)``.
    """
    return np.exp(log_probability_of_feasibility(mean, std, lower, upper))


def log_probability_of_feasibility(
    mean: np.ndarray, std: np.ndarray, lower: np.ndarray | float, upper: np.ndarray | float
) -> np.ndarray:
    """Logarithm of :func:`probability_of_feasibility`, stable in the tails.

    Parameters
    ----------
    mean, std : numpy.ndarray
        Posterior mean and standard deviation of the constraint.
    lower, upper : float or numpy.ndarray
        Bounds; ``-inf`` / ``inf`` for one-sided constraints.

    Returns
    -------
    numpy.ndarray
        ``log P(lower <= Y <= upper)``.
    """
    mean = np.asarray(mean, dtype=float)
    sd = np.maximum(np.asarray(std, dtype=float), _TINY_STD)
    zu = (np.asarray(upper, dtype=float) - mean) / sd
    zl = (np.asarray(lower, dtype=float) - mean) / sd
    # P = Phi(zu) - Phi(zl): use the upper tail where that is more accurate
    log_pu = log_ndtr(zu)
    log_pl = log_ndtr(zl)
    upper_tail = zl > 0.0
    log_a = np.where(upper_tail, log_ndtr(-zl), log_pu)
    log_b = np.where(upper_tail, log_ndtr(-zu), log_pl)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        gap = np.where(log_b < log_a, log_b - log_a, 0.0)
        two_sided = log_a + np.log1p(-np.exp(gap))
    out = np.where(log_b < log_a, two_sided, -np.inf)
    out = np.where(np.isneginf(log_b), log_a, out)
    return out


def expected_hypervolume_improvement(
    mean: np.ndarray,
    std: np.ndarray,
    front: np.ndarray | None = None,
    ref: np.ndarray | None = None,
    cells: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Exact expected hypervolume improvement of independent Gaussian objectives.

    Parameters
    ----------
    mean, std : numpy.ndarray
        Posterior means and standard deviations, shape (N, m).
    front : numpy.ndarray, optional
        Current front, shape (n, m) (ignored when ``cells`` is given).
    ref : numpy.ndarray, optional
        Reference point, shape (m,) (ignored when ``cells`` is given).
    cells : tuple of numpy.ndarray, optional
        Output of :func:`box_decomposition`, to reuse across calls.

    Returns
    -------
    numpy.ndarray
        HEI, shape (N,).
    """
    mean = np.atleast_2d(np.asarray(mean, dtype=float))
    std = np.atleast_2d(np.asarray(std, dtype=float))
    if cells is None:
        cells = box_decomposition(front, ref)
    lower, upper = cells
    psi_u = _psi(upper[None, :, :], mean[:, None, :], std[:, None, :])
    psi_l = _psi(lower[None, :, :], mean[:, None, :], std[:, None, :])
    return np.sum(np.prod(np.maximum(psi_u - psi_l, 0.0), axis=2), axis=1)


def log_expected_hypervolume_improvement(
    mean: np.ndarray,
    std: np.ndarray,
    front: np.ndarray | None = None,
    ref: np.ndarray | None = None,
    cells: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Logarithm of :func:`expected_hypervolume_improvement`, computed in log space.

    Each cell term ``prod_j (psi_j(u_j) - psi_j(l_j))`` is summed in logs (``log psi``
    from the stable ``log h(z)`` of :func:`log_expected_improvement`, differences by
    ``log1mexp``) and the cells are combined by log-sum-exp, so the value stays finite
    and informative where the HEI itself underflows to zero (the motivation of
    BoTorch's LogEI family, Ament et al. 2023). This is what the driver maximises.

    Parameters
    ----------
    mean, std : numpy.ndarray
        Posterior means and standard deviations, shape (N, m).
    front, ref : numpy.ndarray, optional
        Current front and reference point (ignored when ``cells`` is given).
    cells : tuple of numpy.ndarray, optional
        Output of :func:`box_decomposition`.

    Returns
    -------
    numpy.ndarray
        ``log HEI``, shape (N,); ``-inf`` only where the HEI is exactly zero.
    """
    mean = np.atleast_2d(np.asarray(mean, dtype=float))
    std = np.atleast_2d(np.asarray(std, dtype=float))
    if cells is None:
        cells = box_decomposition(front, ref)
    lower, upper = cells
    lu = _log_psi(upper[None, :, :], mean[:, None, :], std[:, None, :])
    ll = _log_psi(lower[None, :, :], mean[:, None, :], std[:, None, :])
    with np.errstate(invalid="ignore"):
        gap = np.where(np.isneginf(ll), -np.inf, ll - lu)
    terms = np.sum(lu + _log1mexp(gap), axis=2)  # (N, cells)
    top = np.max(terms, axis=1)
    safe = np.where(np.isfinite(top), top, 0.0)
    with np.errstate(divide="ignore"):
        return safe + np.log(np.sum(np.exp(terms - safe[:, None]), axis=1))


def hypervolume_improvement(
    samples: np.ndarray, cells: tuple[np.ndarray, np.ndarray]
) -> np.ndarray:
    """Hypervolume improvement of each sample point over the front the cells describe.

    Parameters
    ----------
    samples : numpy.ndarray
        Objective vectors, shape (..., m).
    cells : tuple of numpy.ndarray
        Output of :func:`box_decomposition`.

    Returns
    -------
    numpy.ndarray
        Improvements, shape (...).
    """
    lower, upper = cells
    s = np.asarray(samples, dtype=float)[..., None, :]
    sides = np.clip(upper - np.maximum(s, lower), 0.0, None)
    return np.sum(np.prod(sides, axis=-1), axis=-1)


def monte_carlo_hypervolume_improvement(
    mean: np.ndarray,
    std: np.ndarray,
    normals: np.ndarray,
    front: np.ndarray | None = None,
    ref: np.ndarray | None = None,
    cells: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Monte Carlo HEI from standard-normal base samples (common random numbers).

    Parameters
    ----------
    mean, std : numpy.ndarray
        Posterior means and standard deviations, shape (N, m).
    normals : numpy.ndarray
        Standard-normal base samples, shape (S, m).
    front, ref : numpy.ndarray, optional
        Current front and reference point (ignored when ``cells`` is given).
    cells : tuple of numpy.ndarray, optional
        Output of :func:`box_decomposition`.

    Returns
    -------
    estimate, stderr : numpy.ndarray
        Sample mean of the improvement and its standard error, shape (N,).
    """
    mean = np.atleast_2d(np.asarray(mean, dtype=float))
    std = np.atleast_2d(np.asarray(std, dtype=float))
    if cells is None:
        cells = box_decomposition(front, ref)
    normals = np.atleast_2d(normals)
    n_s = normals.shape[0]
    est = np.empty(mean.shape[0])
    err = np.empty(mean.shape[0])
    n_cells = cells[0].shape[0]
    chunk = max(1, int(4e6 // max(1, n_s * n_cells * mean.shape[1])))
    for start in range(0, mean.shape[0], chunk):
        sl = slice(start, start + chunk)
        samples = mean[sl, None, :] + std[sl, None, :] * normals[None, :, :]
        hvi = hypervolume_improvement(samples, cells)  # (chunk, S)
        est[sl] = hvi.mean(axis=1)
        err[sl] = hvi.std(axis=1, ddof=1) / np.sqrt(n_s) if n_s > 1 else np.inf
    return est, err


class HypervolumeImprovement:
    """Expected hypervolume improvement over a fixed front, cells computed once.

    Parameters
    ----------
    front : numpy.ndarray
        Current front (minimisation), shape (n, m).
    ref : numpy.ndarray
        Reference point, shape (m,).
    method : {"exact", "mc"}
        Closed form over the cells, or Monte Carlo with ``normals``.
    normals : numpy.ndarray, optional
        Standard-normal base samples (S, m), required for ``"mc"``.
    """

    def __init__(
        self,
        front: np.ndarray,
        ref: np.ndarray,
        method: str = "exact",
        normals: np.ndarray | None = None,
    ) -> None:
        if method not in ("exact", "mc"):
            raise ValueError(f"method must be 'exact' or 'mc', not {method!r}")
        if method == "mc" and normals is None:
            raise ValueError("method 'mc' needs base samples `normals`")
        self.ref = np.asarray(ref, dtype=float).ravel()
        self.front = clean_front(front, self.ref)
        self.method = method
        self.normals = normals
        self.cells = box_decomposition(self.front, self.ref)

    def __call__(self, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
        """HEI at candidates with posterior ``mean`` and ``std`` of shape (N, m)."""
        if self.method == "exact":
            return expected_hypervolume_improvement(mean, std, cells=self.cells)
        return monte_carlo_hypervolume_improvement(mean, std, self.normals, cells=self.cells)[0]

    def log(self, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
        """``log HEI`` (log-space closed form for ``"exact"``, log of the estimate for MC)."""
        if self.method == "exact":
            return log_expected_hypervolume_improvement(mean, std, cells=self.cells)
        with np.errstate(divide="ignore"):
            return np.log(self(mean, std))
