"""Monte Carlo uncertainty propagation (the paper's Eq. UP) with common random numbers.

The paper estimates the expectation and the variance of a per-flight integral
``L`` over the irreducible stochasticity ``eps`` by flying ``N`` samples:

    E[L] ~ 1/N sum_i L_i,        V[L] ~ 1/N sum_i (L_i - E[L])^2.

The printed variance divides by ``N`` (the plug-in estimate); ``ddof=1`` gives
the unbiased ``1/(N - 1)`` form. Both are options, the paper's is the default.

Common random numbers (beyond the paper): the samples are drawn from streams
that depend only on ``(seed, key..., sample)``, so every design and every gain
candidate sees the same ``eps_1 .. eps_N``. Differences between designs are
then not swamped by sampling noise: with a positive correlation ``rho``
between the integrals of two designs under the same ``eps``, the variance of
their estimated difference shrinks by the factor ``1 - rho``.

A failed sample fails the evaluation (the paper: "the uncertainty propagation
routine fails"): :class:`MonteCarloUPComp` raises :class:`om.AnalysisError`,
which the Bayesian optimisation records as a failed design.

Choice of ``N`` (:data:`DEFAULT_SAMPLES` = 16), from measurements on the
baseline with tuned gains and the default disturbances (64 samples): the
thrust integral summed over the four missions scatters with a coefficient of
variation of 8 % (96 N s mean, 8 N s standard deviation). With ``N = 16`` the
mean has a standard error of 2 N s (2 %) and the variance a relative standard
error of about ``sqrt(2 / (N - 1)) = 37 %``. What the optimisations compare,
though, are differences between gain sets and designs under common random
numbers: neighbouring gain sets gave per-sample totals correlated at 0.99, a
paired difference scattering by 0.6 N s instead of 11 N s, so ``N = 16``
resolves differences of about 0.15 N s (0.15 %) in the mean. Doubling ``N``
would cut that by sqrt(2) at twice the cost of every design evaluation (4 x 16 = 64
flights per gain candidate, about a second of the vectorised emulator), and
the regressive kriging of the outer Bayesian optimisation absorbs the rest
as noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import openmdao.api as om

__all__ = [
    "DEFAULT_SAMPLES",
    "MonteCarloUP",
    "MonteCarloUPComp",
    "UPResult",
    "UncertaintyPropagationError",
    "monte_carlo_moments",
]

#: Default number of Monte Carlo samples (see the module notes).
DEFAULT_SAMPLES = 16


class UncertaintyPropagationError(om.AnalysisError):
    """A Monte Carlo sample failed, so the propagation (and the design) fails."""


def monte_carlo_moments(values: np.ndarray, ddof: int = 0,
                        axis: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Return the mean and sample variance of Monte Carlo samples (Eq. UP).

    Parameters
    ----------
    values : array_like
        Samples along ``axis``.
    ddof : int
        0: the paper's ``1/N`` variance; 1: the unbiased ``1/(N - 1)``.
    axis : int
        Sample axis.

    Returns
    -------
    mean, variance : ndarray
        Reduced over ``axis``.
    """
    v = np.asarray(values)
    if not np.iscomplexobj(v):                  # complex step passes through
        v = v.astype(float)
    n = v.shape[axis]
    if n <= ddof:
        raise ValueError(f"need more than {ddof} samples for ddof={ddof}, got {n}")
    mean = np.mean(v, axis=axis)
    var = np.sum((v - np.expand_dims(mean, axis)) ** 2, axis=axis) / (n - ddof)
    return mean, var


@dataclass(frozen=True)
class UPResult:
    """Outcome of one propagation.

    Attributes
    ----------
    mean, variance : ndarray
        Moments per quantity (NaN when any sample failed).
    values : ndarray
        ``(..., N)`` samples.
    success : ndarray of bool
        ``(..., N)`` per-sample success.
    """

    mean: np.ndarray
    variance: np.ndarray
    values: np.ndarray
    success: np.ndarray

    @property
    def ok(self) -> bool:
        """True when every sample succeeded."""
        return bool(np.all(self.success))

    @property
    def n_failed(self) -> int:
        """Failed samples."""
        return int(np.sum(~np.asarray(self.success, dtype=bool)))


class MonteCarloUP:
    """Monte Carlo propagation with common random numbers.

    Parameters
    ----------
    n_samples : int
        ``N`` (default :data:`DEFAULT_SAMPLES`).
    seed : int
        Seed of every stream.
    ddof : int
        Variance normalisation (0: the paper's ``1/N``).
    """

    def __init__(self, n_samples: int = DEFAULT_SAMPLES, seed: int = 0, ddof: int = 0):
        if int(n_samples) != n_samples or n_samples < 1:
            raise ValueError(f"n_samples must be a positive integer, got {n_samples}")
        if n_samples <= ddof:
            raise ValueError(f"n_samples must exceed ddof={ddof}")
        self.n_samples = int(n_samples)
        self.seed = int(seed)
        self.ddof = int(ddof)

    def generator(self, sample: int, *key: int) -> np.random.Generator:
        """Random stream of one sample: a pure function of ``(seed, *key, sample)``."""
        if not 0 <= sample < self.n_samples:
            raise IndexError(f"sample {sample} outside 0 .. {self.n_samples - 1}")
        ss = np.random.SeedSequence([self.seed, *map(int, key), int(sample)])
        return np.random.default_rng(ss)

    def draw(self, sampler: Callable[[np.random.Generator], np.ndarray | float],
             *key: int) -> np.ndarray:
        """Draw ``eps_i = sampler(generator(i, *key))`` for every sample, stacked on axis 0."""
        return np.stack([np.asarray(sampler(self.generator(i, *key)), dtype=float)
                         for i in range(self.n_samples)])

    def moments(self, values: np.ndarray, success: np.ndarray | None = None) -> UPResult:
        """Mean and variance of per-sample values ``(..., N)``; NaN where a sample failed."""
        v = np.asarray(values, dtype=float)
        if v.shape[-1] != self.n_samples:
            raise ValueError(f"expected {self.n_samples} samples on the last axis, "
                             f"got shape {v.shape}")
        ok = np.isfinite(v) if success is None else (np.asarray(success, bool) & np.isfinite(v))
        mean, var = monte_carlo_moments(np.where(ok, v, 0.0), self.ddof)
        bad = ~np.all(ok, axis=-1)
        return UPResult(mean=np.where(bad, np.nan, mean), variance=np.where(bad, np.nan, var),
                        values=v, success=ok)

    def propagate(self, model: Callable[[Sequence], tuple[np.ndarray, np.ndarray] | np.ndarray],
                  eps: Sequence) -> UPResult:
        """Evaluate ``model(eps)`` (vectorised over samples) and reduce.

        Parameters
        ----------
        model : callable
            Takes the ``N`` samples and returns the values ``(..., N)`` or a tuple
            ``(values, success)``.
        eps : sequence
            The samples (e.g. from :meth:`draw`).

        Returns
        -------
        UPResult

        Raises
        ------
        UncertaintyPropagationError
            A sample failed.
        """
        out = model(eps)
        values, success = out if isinstance(out, tuple) else (out, None)
        res = self.moments(values, success)
        if not res.ok:
            raise UncertaintyPropagationError(
                f"uncertainty propagation failed: {res.n_failed} of {res.success.size} samples")
        return res


class MonteCarloUPComp(om.ExplicitComponent):
    """Mean and sample variance (Eq. UP) of per-sample integrals; fails on a failed sample.

    Inputs ``values`` ``(n_quantities, N)`` and ``success`` (1 = flew); outputs
    ``mean`` and ``variance`` ``(n_quantities,)``. Analytic partials with respect
    to ``values``.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("n_samples", default=DEFAULT_SAMPLES, types=int, lower=1,
                             desc="Monte Carlo samples N")
        self.options.declare("n_quantities", default=1, types=int, lower=1,
                             desc="Quantities propagated side by side")
        self.options.declare("ddof", default=0, values=(0, 1),
                             desc="Variance normalisation: 0 = 1/N (paper), 1 = 1/(N-1)")
        self.options.declare("units", default=None, allow_none=True, types=str,
                             desc="Units of the values (variance in units squared)")

    def setup(self):
        """Declare inputs and outputs."""
        n, k = self.options["n_samples"], self.options["n_quantities"]
        if n <= self.options["ddof"]:
            raise ValueError(f"{self.msginfo}: n_samples must exceed ddof")
        units = self.options["units"]
        sq = None if units is None else f"({units})**2"
        self.add_input("values", val=np.zeros((k, n)), units=units,
                       desc="Per-sample integrals, one row per quantity")
        self.add_input("success", val=np.ones((k, n)),
                       desc="Per-sample success flag (1 flew, 0 failed)")
        self.add_output("mean", val=np.zeros(k), units=units, desc="Monte Carlo mean")
        self.add_output("variance", val=np.zeros(k), units=sq, desc="Monte Carlo variance")

    def setup_partials(self):
        """Dense rows: each moment depends on its quantity's samples."""
        n, k = self.options["n_samples"], self.options["n_quantities"]
        rows = np.repeat(np.arange(k), n)
        cols = np.arange(k * n)
        self.declare_partials("mean", "values", rows=rows, cols=cols, val=1.0 / n)
        self.declare_partials("variance", "values", rows=rows, cols=cols)

    def compute(self, inputs, outputs):
        """Moments; raise when a sample failed or is not finite."""
        v = inputs["values"]
        ok = (inputs["success"] > 0.5) & np.isfinite(v)
        if not np.all(ok):
            raise UncertaintyPropagationError(
                f"{self.pathname}: uncertainty propagation failed: "
                f"{int(np.sum(~ok))} of {ok.size} samples failed")
        outputs["mean"], outputs["variance"] = monte_carlo_moments(v, self.options["ddof"])

    def compute_partials(self, inputs, partials):
        """``d var / d v_i = 2 (v_i - mean) / (N - ddof)``."""
        v = inputs["values"]
        n = v.shape[1]
        mean = np.mean(v, axis=1, keepdims=True)
        partials["variance", "values"] = (2.0 * (v - mean) / (n - self.options["ddof"])).ravel()
