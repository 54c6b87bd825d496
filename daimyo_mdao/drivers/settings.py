"""Grouped settings of :class:`~daimyo_mdao.drivers.bo_driver.DaimyoBODriver`.

The driver's top-level options (``n_initial``, ``max_iterations``, ``seed``, ``q``,
``stop_fraction``, ``resume`` ...) say *what* the run does; :class:`BOSettings` holds
the knobs of *how* the surrogates and the acquisition are built, which most users
never touch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from daimyo_mdao.pareto import DEFAULT_REF_MARGIN

__all__ = ["BOSettings"]


@dataclass(frozen=True)
class BOSettings:
    """Surrogate and acquisition settings of the BO driver.

    Attributes
    ----------
    hei : {"auto", "exact", "mc"}
        Hypervolume expected improvement for several objectives: ``"exact"`` sums the
        closed form over the cells of the non-dominated region (Couckuyt et al. 2014),
        ``"mc"`` estimates it from ``n_mc_samples`` quasi-random normal samples over
        the same cells. ``"auto"`` (default) is the closed form for any number of
        objectives: it is exact for three or more as well (the cell expectation
        factorises over independent objectives), and with the same cells the Monte
        Carlo estimate costs ``n_mc_samples`` times more (measured: about 5 s per
        iteration at 30 points with three objectives and 64 samples). The number of
        cells grows as ``(n + 1)^(m - 1)``, for both.
    n_mc_samples : int
        Base samples of the Monte Carlo HEI (scrambled Sobol, fixed per iteration).
    ref_margin : float
        Margin of the reference point (unless the driver's ``ref_point`` is given):
        the maxima plus this fraction of their range in each objective (the paper's
        ``y_max + epsilon``, :func:`daimyo_mdao.pareto.reference_point`), of the
        kriging means at the feasible points for the HEI, of the initial design's
        successful evaluations for the reported hypervolume.
    trend : {"constant", "linear"}
        Kriging trend (the paper's GLS polynomial ``m(x)``).
    noise : "ml" or float
        ``"ml"``: regressive kriging, nugget estimated by maximum likelihood (the
        paper's choice for Monte Carlo objectives); a float fixes the relative nugget.
    noise_bounds : tuple of float
        Bounds on the estimated relative nugget.
    equality_tolerance : float
        Half-width (driver-scaled units) of the band that stands for an equality
        constraint in the probability of feasibility.
    min_distance : float
        Smallest distance (unit cube) between a proposal and any evaluated or pending
        point: the acquisition is zero within it. Closer than 0.1 % of the ranges is
        the same design for design purposes, and without it the optimiser spends
        evaluations where the kriging variance is only rounding error (a corner of
        the front, say).
    min_success_probability : float
        Candidates whose predicted probability of success is below this value get no
        acquisition (a probabilistic constraint in the manner of Gelbart et al. 2014, on
        top of the paper's product ``EI x P(success)``; 0 gives the plain product). The
        plain product was measured to send 86-100 % of the late proposals into Trieste's
        failure disk on Branin: once the feasible optima are found the EI outside is
        ~exp(-10) while the objective model, which never sees the failures, still
        predicts the basin inside the disk, and a probability of success of 0.1-0.3
        cannot outweigh that. With 0.5 the share inside fell to 0-20 %. If no
        candidate reaches the threshold the plain product is used.
    blas_threads : int or None
        BLAS threads while the surrogates are fitted and the acquisition maximised
        (``threadpoolctl``); the matrices are small, and multi-threaded OpenBLAS was
        measured 100x slower per small triangular solve on a loaded 2-core machine.
        None leaves the BLAS setting alone. Model evaluations are never limited.
    """

    hei: Literal["auto", "exact", "mc"] = "auto"
    n_mc_samples: int = 256
    ref_margin: float = DEFAULT_REF_MARGIN
    trend: Literal["constant", "linear"] = "constant"
    noise: Literal["ml"] | float = "ml"
    noise_bounds: tuple[float, float] = (1e-10, 1.0)
    equality_tolerance: float = 1e-6
    min_distance: float = 1e-3
    blas_threads: int | None = 1
    min_success_probability: float = 0.5

    def __post_init__(self) -> None:
        """Check values, with messages that name the fix."""
        if self.hei not in ("auto", "exact", "mc"):
            raise ValueError(f"BOSettings.hei must be 'auto', 'exact' or 'mc', not {self.hei!r}")
        if self.n_mc_samples < 2:
            raise ValueError("BOSettings.n_mc_samples must be at least 2")
        if not self.ref_margin >= 0.0:
            raise ValueError("BOSettings.ref_margin must be >= 0")
        if self.trend not in ("constant", "linear"):
            raise ValueError("BOSettings.trend must be 'constant' or 'linear'")
        if self.noise != "ml" and not (isinstance(self.noise, (int, float)) and self.noise >= 0):
            raise ValueError("BOSettings.noise must be 'ml' or a non-negative float")
        if not (0.0 < self.noise_bounds[0] < self.noise_bounds[1]):
            raise ValueError("BOSettings.noise_bounds must satisfy 0 < lower < upper")
        if not self.equality_tolerance > 0.0:
            raise ValueError("BOSettings.equality_tolerance must be > 0")
        if not 0.0 <= self.min_success_probability < 1.0:
            raise ValueError("BOSettings.min_success_probability must be in [0, 1)")
        if self.blas_threads is not None and self.blas_threads < 1:
            raise ValueError("BOSettings.blas_threads must be None or >= 1")
        if not self.min_distance >= 0.0:
            raise ValueError("BOSettings.min_distance must be >= 0")
