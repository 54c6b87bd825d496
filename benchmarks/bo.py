"""Hypervolume per evaluation budget: DaimyoBODriver vs NSGA-II vs Sobol (vs BoTorch).

The issue's comparison, one run, same budgets side by side, on ZDT1, ZDT2, ZDT3 and
DTLZ2 with two objectives and six variables, reference point (1.1, 1.1), 20 scrambled
Sobol points first:

* ``daimyo``: this driver with its defaults (HEI reference point from the data, the
  paper's ``y_max + epsilon``);
* ``daimyo ref``: the same with the reference point (1.1, 1.1) given, the information
  BoTorch's qLogNEHVI needs anyway;
* ``nsga2``: pymoo's NSGA-II, population 40 (it also reports the evaluations it needs
  for 95 % of the true hypervolume);
* ``sobol``: plain scrambled Sobol sampling;
* ``botorch``: qLogNEHVI with one SingleTaskGP per objective, only when torch and
  botorch are importable (an optional benchmark extra, never a package dependency);
  otherwise the issue's figures for ZDT1 are printed for reference, labelled as such.

Printed: hypervolume of the evaluated set as % of the true front's, at 30, 40, 60 and
100 evaluations, and the wall time per BO iteration (mean over the run and over the
last ten iterations, near 100 points). The machine is shared, so times are noisy.

``--stop-rule``: instead, each problem is run at the driver's default stop settings
(``stop_rule = "front"``: the acquisition below ``stop_fraction = 1e-3`` of the
current front's hypervolume for ``stop_patience = 5`` iterations, and the front grown
by no more over them) and with the paper's rule (1e-3 of the first iteration's
acquisition, once), the driver's ``11 d - 5`` Sobol points first, up to 200
evaluations (``--n-var``: the dimension, default 6); printed: where each stopped and the
hypervolume reached there, in % of the true front's (the goal: no run of the default
rule below 90 %).

Run: ``python benchmarks/bo.py [--problems zdt1 zdt2 zdt3 dtlz2] [--seed S]
[--no-ref-variant] [--stop-rule [--n-var N]]``.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import openmdao.api as om  # noqa: E402
from scipy.stats import qmc  # noqa: E402

from daimyo_mdao.drivers import DaimyoBODriver  # noqa: E402
from daimyo_mdao.surrogates.acquisition import hypervolume, non_dominated  # noqa: E402

N_VAR = 6
N_INITIAL = 20
BUDGETS = (30, 40, 60, 100)
REF = np.array([1.1, 1.1])
#: the issue's BoTorch qLogNEHVI figures on ZDT1 (measured by the issue's author)
BOTORCH_ISSUE_ZDT1 = {30: 93.1, 40: 96.5, 60: 98.5, 100: 99.3}


def evaluate(name: str, x: np.ndarray) -> np.ndarray:
    """Objectives (n, 2) of the test problem ``name`` at points x (n, 6) in [0, 1]^6."""
    x = np.atleast_2d(x)
    if name.startswith("zdt"):
        f1 = x[:, 0]
        g = 1.0 + 9.0 * np.mean(x[:, 1:], axis=1)
        h = f1 / g
        if name == "zdt1":
            f2 = g * (1.0 - np.sqrt(h))
        elif name == "zdt2":
            f2 = g * (1.0 - h**2)
        else:
            f2 = g * (1.0 - np.sqrt(h) - h * np.sin(10.0 * np.pi * f1))
        return np.column_stack([f1, f2])
    g = np.sum((x[:, 1:] - 0.5) ** 2, axis=1)  # DTLZ2, M = 2
    return np.column_stack([(1 + g) * np.cos(0.5 * np.pi * x[:, 0]),
                            (1 + g) * np.sin(0.5 * np.pi * x[:, 0])])


def true_hypervolume(name: str) -> float:
    """Hypervolume of the true front with reference (1.1, 1.1)."""
    if name == "zdt1":
        return 0.1 + 2.0 / 3.0 + 0.11
    if name == "zdt2":
        return 0.1 + 1.0 / 3.0 + 0.11
    if name == "dtlz2":
        return 1.21 - np.pi / 4.0
    f1 = np.linspace(0.0, 1.0, 400_001)  # ZDT3: dense front, then its non-dominated part
    pts = np.column_stack([f1, 1.0 - np.sqrt(f1) - f1 * np.sin(10 * np.pi * f1)])
    return hypervolume(pts[non_dominated(pts)], REF)


class BenchmarkFunctionComp(om.ExplicitComponent):
    """One of the benchmark functions as an OpenMDAO component."""

    def initialize(self):
        """Declare the function name and dimension."""
        self.options.declare("name", types=str)
        self.options.declare("n_var", default=N_VAR, types=int, desc="number of variables")

    def setup(self):
        """Six inputs, two objectives."""
        self.add_input("x", np.full(self.options["n_var"], 0.5),
                       desc="design vector in the unit cube")
        self.add_output("f1", 0.0, desc="first objective")
        self.add_output("f2", 0.0, desc="second objective")

    def compute(self, inputs, outputs):
        """Evaluate the function."""
        f = evaluate(self.options["name"], inputs["x"])[0]
        outputs["f1"], outputs["f2"] = f


def ratios(y: np.ndarray, true_hv: float) -> dict[int, float]:
    return {n: 100.0 * hypervolume(y[:n], REF) / true_hv for n in BUDGETS if n <= len(y)}


def benchmark_problem(name: str, n_var: int = N_VAR) -> om.Problem:
    """Return the test function ``name`` as a two-objective OpenMDAO problem (no driver)."""
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("f", BenchmarkFunctionComp(name=name, n_var=n_var),
                             promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.model.add_objective("f1")
    prob.model.add_objective("f2")
    return prob


def run_stop_rule(name: str, seed: int, paper: bool, n_var: int = N_VAR,
                  max_evaluations: int = 200) -> tuple[int, str, float]:
    """Run to the stop rule at the driver's defaults (``11 d - 5`` Sobol points first).

    Returns evaluations, stop reason and % of the true hypervolume.
    """
    prob = benchmark_problem(name, n_var)
    extra = {"stop_rule": "first", "stop_patience": 1} if paper else {}
    prob.driver = DaimyoBODriver(max_evaluations=max_evaluations, seed=seed, verbose=False,
                                 **extra)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.setup()
        prob.run_driver()
    y = prob.driver.evaluated.Y
    pct = 100.0 * hypervolume(y, REF) / true_hypervolume(name)
    return len(y), prob.driver.stop_reason, pct


def run_daimyo(name: str, seed: int, ref_point) -> tuple[np.ndarray, float, float]:
    prob = benchmark_problem(name)
    prob.driver = DaimyoBODriver(n_initial=N_INITIAL, max_evaluations=max(BUDGETS), seed=seed,
                                 stop_fraction=0.0, ref_point=ref_point)
    stamps = []
    original = prob.driver._plan

    def timed_plan(*args, **kwargs):
        t0 = time.perf_counter()
        out = original(*args, **kwargs)
        stamps.append(time.perf_counter() - t0)
        return out

    prob.driver._plan = timed_plan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.setup()
        t0 = time.perf_counter()
        prob.run_driver()
        total = time.perf_counter() - t0
    n_it = max(1, len(stamps))
    return prob.driver.evaluated.Y, total / n_it, float(np.mean(stamps[-10:]))


def run_nsga2(name: str, seed: int, max_evals: int = 4000) -> tuple[np.ndarray, int | None]:
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    history = []

    class Wrapped(Problem):
        def __init__(self):
            super().__init__(n_var=N_VAR, n_obj=2, xl=0.0, xu=1.0)

        def _evaluate(self, x, out, *args, **kwargs):
            out["F"] = evaluate(name, x)
            history.append(out["F"])

    minimize(Wrapped(), NSGA2(pop_size=40), ("n_eval", max_evals), seed=seed, verbose=False)
    y = np.vstack(history)
    true_hv = true_hypervolume(name)
    reached = None
    for n in range(40, len(y) + 1, 40):
        if hypervolume(y[:n], REF) >= 0.95 * true_hv:
            reached = n
            break
    return y, reached


def run_sobol(name: str, seed: int) -> np.ndarray:
    u = qmc.Sobol(N_VAR, scramble=True, rng=np.random.default_rng(seed)).random(128)
    return evaluate(name, u[: max(BUDGETS)])


def run_botorch(name: str, seed: int):
    """qLogNEHVI, one SingleTaskGP per objective; None when botorch is not installed."""
    try:
        import torch
        from botorch.acquisition.multi_objective.logei import (
            qLogNoisyExpectedHypervolumeImprovement,
        )
        from botorch.fit import fit_gpytorch_mll
        from botorch.models import ModelListGP, SingleTaskGP
        from botorch.optim import optimize_acqf
        from gpytorch.mlls import SumMarginalLogLikelihood
    except ImportError:
        return None
    torch.manual_seed(seed)
    dtype = torch.double
    x = torch.tensor(qmc.Sobol(N_VAR, scramble=True, rng=np.random.default_rng(seed)).random(
        N_INITIAL), dtype=dtype)
    y = -torch.tensor(evaluate(name, x.numpy()), dtype=dtype)  # botorch maximises
    bounds = torch.stack([torch.zeros(N_VAR, dtype=dtype), torch.ones(N_VAR, dtype=dtype)])
    times = []
    while len(x) < max(BUDGETS):
        t0 = time.perf_counter()
        models = [SingleTaskGP(x, y[:, i:i + 1]) for i in range(2)]
        model = ModelListGP(*models)
        fit_gpytorch_mll(SumMarginalLogLikelihood(model.likelihood, model))
        acq = qLogNoisyExpectedHypervolumeImprovement(
            model=model, ref_point=(-torch.tensor(REF, dtype=dtype)).tolist(), X_baseline=x,
            prune_baseline=True)
        cand, _ = optimize_acqf(acq, bounds=bounds, q=1, num_restarts=10, raw_samples=512)
        times.append(time.perf_counter() - t0)
        x = torch.cat([x, cand])
        y = torch.cat([y, -torch.tensor(evaluate(name, cand.numpy()), dtype=dtype)])
    return -y.numpy(), float(np.mean(times)), float(np.mean(times[-10:]))


def fmt(r: dict[int, float]) -> str:
    return "  ".join(f"{r.get(n, float('nan')):6.2f}" for n in BUDGETS)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", nargs="+", default=["zdt1", "zdt2", "zdt3", "dtlz2"],
                        choices=["zdt1", "zdt2", "zdt3", "dtlz2"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-ref-variant", action="store_true",
                        help="skip the run with the reference point given")
    parser.add_argument("--stop-rule", action="store_true",
                        help="where the default and the paper's stop rules end a run")
    parser.add_argument("--n-var", type=int, default=N_VAR,
                        help="variables of the test problems with --stop-rule")
    args = parser.parse_args(argv)
    if args.stop_rule:
        print(f"stop rules, {args.n_var} variables, {11 * args.n_var - 5} Sobol points first, "
              f"at most 200 evaluations, seed {args.seed}; hypervolume in % of the true front's")
        print(f"{'problem':8s} {'rule':28s} {'evaluations':>11s} {'hypervolume %':>14s}  reason")
        for name in args.problems:
            for paper, label in ((False, "default (front, 5 iterations)"),
                                 (True, "paper (0.1 % of first acq)")):
                n, reason, pct = run_stop_rule(name, args.seed, paper, args.n_var)
                print(f"{name:8s} {label:28s} {n:11d} {pct:14.1f}  {reason}", flush=True)
        return

    header = "  ".join(f"{n:>6d}" for n in BUDGETS)
    print(f"hypervolume in % of the true front's (reference (1.1, 1.1)), "
          f"{N_INITIAL} Sobol points first, seed {args.seed}")
    print(f"{'problem':8s} {'method':14s} {header}   s/iter (mean, last 10)")
    for name in args.problems:
        true_hv = true_hypervolume(name)
        y, per_it, last = run_daimyo(name, args.seed, None)
        print(f"{name:8s} {'daimyo':14s} {fmt(ratios(y, true_hv))}   {per_it:.3f}, {last:.3f}",
              flush=True)
        if not args.no_ref_variant:
            y, per_it, last = run_daimyo(name, args.seed, REF.tolist())
            print(f"{name:8s} {'daimyo ref':14s} {fmt(ratios(y, true_hv))}   "
                  f"{per_it:.3f}, {last:.3f}", flush=True)
        y, reached = run_nsga2(name, args.seed)
        note = f"95 % after {reached} evaluations" if reached else "95 % not reached in 4000"
        print(f"{name:8s} {'nsga2 (pop 40)':14s} {fmt(ratios(y, true_hv))}   {note}", flush=True)
        print(f"{name:8s} {'sobol':14s} {fmt(ratios(run_sobol(name, args.seed), true_hv))}",
              flush=True)
        bt = run_botorch(name, args.seed)
        if bt is not None:
            y, per_it, last = bt
            print(f"{name:8s} {'botorch':14s} {fmt(ratios(y, true_hv))}   "
                  f"{per_it:.3f}, {last:.3f}", flush=True)
        elif name == "zdt1":
            print(f"{name:8s} {'botorch*':14s} {fmt(BOTORCH_ISSUE_ZDT1)}   2-4 s near 100 "
                  "points (*issue's figures; torch/botorch not installed here)", flush=True)


if __name__ == "__main__":
    main()
