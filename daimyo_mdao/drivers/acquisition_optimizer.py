"""Maximisation of an acquisition function over the unit cube.

The paper maximises the acquisition with a genetic algorithm; here it is SciPy's
differential evolution (vectorised, seeded from the driver's per-iteration
generator, population partly seeded around the incumbents) followed by an L-BFGS-B
polish of the best members. The driver takes any object with the same
``maximize`` method as its ``acquisition_optimizer`` option.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import optimize
from scipy.stats import qmc

__all__ = ["AcquisitionOptimum", "DifferentialEvolutionMaximizer"]


@dataclass(frozen=True)
class AcquisitionOptimum:
    """Result of an acquisition maximisation.

    Attributes
    ----------
    x : numpy.ndarray
        Best point, shape (d,).
    value : float
        Acquisition (log) value at ``x``.
    candidates : numpy.ndarray
        Other good points, best first, shape (k, d) (fallbacks for duplicates).
    values : numpy.ndarray
        Their values, shape (k,).
    """

    x: np.ndarray
    value: float
    candidates: np.ndarray
    values: np.ndarray


def _value_and_gradient(energy: Callable[[np.ndarray], np.ndarray], z: np.ndarray,
                        step: float = 1e-7) -> tuple[float, np.ndarray]:
    """Value and one-sided finite-difference gradient in one vectorised call."""
    dim = z.size
    h = np.where(z + step <= 1.0, step, -step)
    pts = np.repeat(z[None, :], dim + 1, axis=0)
    pts[1 + np.arange(dim), np.arange(dim)] += h
    vals = energy(pts.T)
    return float(vals[0]), (vals[1:] - vals[0]) / h


class DifferentialEvolutionMaximizer:
    """Differential evolution then a local polish, deterministic given the generator.

    Parameters
    ----------
    popsize : int
        Population per dimension (SciPy's meaning); at least 20 members in total.
    maxiter : int
        Generations.
    tol : float
        SciPy's relative convergence tolerance on the population's energies.
    mutation : tuple of float
        Dithered mutation constant.
    recombination : float
        Crossover probability.
    n_polish : int
        Number of best distinct members polished by L-BFGS-B (0 disables the polish).
    polish_maxiter : int
        L-BFGS-B iterations per polish.
    """

    def __init__(
        self,
        popsize: int = 15,
        maxiter: int = 100,
        tol: float = 1e-6,
        mutation: tuple[float, float] = (0.5, 1.0),
        recombination: float = 0.7,
        n_polish: int = 2,
        polish_maxiter: int = 50,
    ) -> None:
        self.popsize = popsize
        self.maxiter = maxiter
        self.tol = tol
        self.mutation = mutation
        self.recombination = recombination
        self.n_polish = n_polish
        self.polish_maxiter = polish_maxiter

    def maximize(
        self,
        func: Callable[[np.ndarray], np.ndarray],
        dim: int,
        rng: np.random.Generator,
        seeds: np.ndarray | None = None,
    ) -> AcquisitionOptimum:
        """Maximise ``func`` over ``[0, 1]^dim``.

        Parameters
        ----------
        func : callable
            Vectorised acquisition: (N, dim) -> (N,), finite values.
        dim : int
            Dimension.
        rng : numpy.random.Generator
            The only source of randomness.
        seeds : numpy.ndarray, optional
            Points (k, dim) placed in the initial population (incumbents); as many
            again are drawn around them.

        Returns
        -------
        AcquisitionOptimum
            Best point and fallbacks.
        """
        n_pop = max(20, self.popsize * dim)
        init = qmc.LatinHypercube(dim, rng=rng).random(n_pop)
        if seeds is not None and len(seeds):
            seeds = np.clip(np.atleast_2d(seeds), 0.0, 1.0)
            k = min(len(seeds), n_pop // 4)
            pick = seeds[rng.permutation(len(seeds))[:k]]
            around = np.clip(pick + 0.05 * rng.standard_normal(pick.shape), 0.0, 1.0)
            init[:k] = pick
            init[k:2 * k] = around

        def energy(x_t: np.ndarray) -> np.ndarray:
            return -np.asarray(func(np.atleast_2d(x_t.T)), dtype=float)

        res = optimize.differential_evolution(
            energy, bounds=[(0.0, 1.0)] * dim, maxiter=self.maxiter, tol=self.tol,
            mutation=self.mutation, recombination=self.recombination, rng=rng, init=init,
            polish=False, vectorized=True, updating="deferred",
        )
        pop = np.asarray(res.population)
        vals = -np.asarray(res.population_energies)
        order = np.argsort(-vals, kind="stable")
        pop, vals = pop[order], vals[order]
        xs = [pop[0]]
        fs = [vals[0]]
        # polish the best few distinct members
        starts: list[np.ndarray] = []
        for x0 in pop:
            if len(starts) >= self.n_polish:
                break
            if starts and np.min(np.linalg.norm(np.array(starts) - x0, axis=1)) < 1e-3:
                continue
            starts.append(x0)
            sol = optimize.minimize(
                lambda z: _value_and_gradient(energy, z), x0, jac=True, method="L-BFGS-B",
                bounds=[(0.0, 1.0)] * dim, options={"maxiter": self.polish_maxiter},
            )
            xs.append(np.clip(sol.x, 0.0, 1.0))
            fs.append(-float(sol.fun))
        xs_arr = np.vstack([np.array(xs), pop])
        fs_arr = np.concatenate([np.array(fs), vals])
        order = np.argsort(-fs_arr, kind="stable")
        return AcquisitionOptimum(
            x=xs_arr[order[0]].copy(), value=float(fs_arr[order[0]]),
            candidates=xs_arr[order], values=fs_arr[order],
        )
