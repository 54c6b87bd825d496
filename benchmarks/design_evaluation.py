"""Time per design evaluation of the DAIMYO problem and the share of each XDSM block.

Evaluates the baseline and a few Sobol designs of the design space through the
whole inner loop (``run_model`` of the assembled problem, i.e. exactly what
the outer BO does per design) for a budget (default: ``paper``), timing every
top-level block, and extrapolates the whole run: (DoE + iterations) designs,
serial and on two ranks. ``--kernels numpy numpy-controller auto`` times the same designs
once per path of the emulator in the same run and prints the ratios: ``auto`` the default
compiled loops (kriging sums and controller), ``numpy-controller`` the compiled kriging
kernel with the controller's NumPy form (``CascadedController(kernel="numpy")``, the same
commands bit for bit), ``numpy`` both NumPy forms (``EmulatorSettings.kriging_kernel =
"numpy"`` as well: the path before either compiled loop). Each design's line also gives the
time in the emulator's flights and in the tuning BO's acquisition maximisation, and a flown
design's two objectives; ``--tuning-generations N`` runs the tuning's differential
evolution for N generations instead of 100 (what a cheaper inner optimiser saves, and what
it does to the tuned objectives).

    python benchmarks/design_evaluation.py [--budget paper|quick|FILE] [--designs N]
        [--kernels auto] [--tuning-generations N]
"""

from __future__ import annotations

import argparse
import contextlib
import time
import warnings
from collections import defaultdict
from typing import Any

import numpy as np
import openmdao.api as om
from scipy.stats import qmc

from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, DESIGN_VARIABLES, preset_design
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.daimyo_tailsitter import OBJECTIVES, build_problem, set_design


def time_designs(budget: Budget, designs: list[dict], kernel: str) -> list[float]:
    """Evaluate the designs on one emulator path; print the block shares; return times."""
    import dataclasses

    from daimyo_mdao.components.flight.controller import CascadedController
    from daimyo_mdao.problems import evaluation

    kriging = "numpy" if kernel == "numpy" else "auto"
    controller = "auto" if kernel == "auto" else "numpy"
    original = evaluation.emulator_settings
    init = CascadedController.__init__

    def init_with_kernel(self, *args, **kwargs):
        kwargs.setdefault("kernel", controller)
        init(self, *args, **kwargs)

    evaluation.emulator_settings = lambda problem: dataclasses.replace(
        original(problem), kriging_kernel=kriging)
    CascadedController.__init__ = init_with_kernel
    try:
        prob = build_problem(budget, seed=0, verbose=False)
        prob.setup()
        prob.final_setup()
        return _time_designs(prob, designs, budget, kernel)
    finally:
        evaluation.emulator_settings = original
        CascadedController.__init__ = init


@contextlib.contextmanager
def _timed(owner: Any, name: str, acc: dict[str, float], key: str):
    """Within the block, add the wall time of each call of ``owner.name`` to ``acc[key]``."""
    orig = getattr(owner, name)

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return orig(*args, **kwargs)
        finally:
            acc[key] = acc.get(key, 0.0) + time.perf_counter() - t0

    setattr(owner, name, timed)
    try:
        yield
    finally:
        setattr(owner, name, orig)


def _time_designs(prob, designs: list[dict], budget: Budget, kernel: str) -> list[float]:
    """Evaluate the designs on a built problem; print the block shares; return times."""
    from daimyo_mdao.components.flight.emulator import Emulator
    from daimyo_mdao.drivers.acquisition_optimizer import DifferentialEvolutionMaximizer

    current: dict[str, float] = {}        # per top-level block
    inner: dict[str, float] = {}          # the emulator's flights, the tuning's acquisition
    with contextlib.ExitStack() as stack:
        for sub in prob.model.system_iter(recurse=False):
            if not sub.name.startswith("_"):
                stack.enter_context(_timed(sub, "_solve_nonlinear", current, sub.name))
        stack.enter_context(_timed(Emulator, "fly", inner, "fly"))
        stack.enter_context(_timed(DifferentialEvolutionMaximizer, "maximize", inner,
                                   "maximize"))
        return _evaluate(prob, designs, budget, kernel, current, inner)


def _evaluate(prob, designs: list[dict], budget: Budget, kernel: str,
              current: dict[str, float], inner: dict[str, float]) -> list[float]:
    """Evaluate and report, with the running timers filling ``current`` and ``inner``."""
    times: dict[str, list[float]] = defaultdict(list)
    parts: dict[str, list[float]] = defaultdict(list)
    totals, ok = [], []
    print(f"emulator path {kernel}:")
    for k, d in enumerate(designs):
        current.clear()
        inner.clear()
        set_design(prob, d)
        t0 = time.perf_counter()
        try:
            prob.run_model()
            status = "ok"
            ok.append(True)
        except om.AnalysisError as exc:
            status = f"failed ({str(exc)[:70]}...)"
            ok.append(False)
        total = time.perf_counter() - t0
        totals.append(total)
        for name, t in current.items():
            times[name].append(t)
        if ok[-1]:
            for name in ("fly", "maximize"):
                parts[name].append(inner.get(name, 0.0) / total)
        objectives = ""
        if ok[-1]:
            mean_j, var_j = (float(prob.get_val(o)[0]) for o in OBJECTIVES)
            objectives = f", objectives {mean_j:.2f} N s, {var_j:.2f} N^2 s^2"
        print(f"design {k}: {total:7.1f} s  {status}  (emulator flights "
              f"{inner.get('fly', 0.0):.1f} s, the tuning's acquisition maximisation "
              f"{inner.get('maximize', 0.0):.1f} s{objectives})")
    mean = float(np.mean(totals))
    print(f"\nbudget {budget.name}, path {kernel}: mean time per design evaluation "
          f"{mean:.1f} s ({sum(ok)} of {len(ok)} flew)")
    print(f"{'block':<14} {'mean [s]':>9} {'share':>7}")
    grand = sum(sum(v) for v in times.values())
    for name, vals in sorted(times.items(), key=lambda kv: -sum(kv[1])):
        print(f"{name:<14} {np.mean(vals):9.2f} {sum(vals) / grand:7.1%}")
    if parts:
        print(f"in the designs that flew: emulator flights {np.mean(parts['fly']):.0%}, the "
              f"tuning's acquisition maximisation (differential evolution and polish) "
              f"{np.mean(parts['maximize']):.0%} of a design's time")
    # serially an iteration proposes batch_size designs; on two MPI ranks it proposes
    # one per rank, evaluated side by side, and the DoE is shared between the ranks
    n_serial = budget.n_initial + budget.max_iterations * budget.batch_size
    rounds = -(-budget.n_initial // 2) + budget.max_iterations
    print(f"whole run: {n_serial} designs x {mean:.1f} s = {n_serial * mean / 3600:.2f} h "
          f"serial; on two ranks {budget.n_initial + 2 * budget.max_iterations} designs in "
          f"{rounds} rounds = {rounds * mean / 3600:.2f} h (ideal: no waiting for the slower "
          f"rank, no BO planning time)\n")
    return totals


def main() -> None:
    """Run the benchmark (see the module notes)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--budget", default="paper")
    p.add_argument("--designs", type=int, default=4, help="designs timed (baseline + Sobol)")
    p.add_argument("--kernels", nargs="+", default=["auto"],
                   choices=["auto", "numpy-controller", "numpy"],
                   help="emulator paths to time, in this order, on the same designs")
    p.add_argument("--tuning-generations", type=int, default=None,
                   help="generations of the tuning BO's differential evolution (default: "
                        "the optimiser's own, 100); other values change the tuned gains")
    args = p.parse_args()
    if args.tuning_generations is not None:
        from daimyo_mdao.drivers.acquisition_optimizer import DifferentialEvolutionMaximizer

        init = DifferentialEvolutionMaximizer.__init__

        def init_with_generations(self, *a, **kw):
            init(self, *a, **kw)
            self.maxiter = args.tuning_generations

        DifferentialEvolutionMaximizer.__init__ = init_with_generations
    budget = Budget.named(args.budget)
    warnings.simplefilter("ignore")
    lo = np.array([DESIGN_VARIABLES[n].lower for n in DESIGN_VARIABLE_NAMES])
    hi = np.array([DESIGN_VARIABLES[n].upper for n in DESIGN_VARIABLE_NAMES])
    sobol = qmc.Sobol(len(lo), seed=0).random(max(args.designs - 1, 1))
    designs = [preset_design("baseline")] + [
        dict(zip(DESIGN_VARIABLE_NAMES, lo + u * (hi - lo))) for u in sobol]
    designs = designs[: args.designs]
    means = {k: float(np.mean(time_designs(budget, designs, k))) for k in args.kernels}
    if len(means) > 1:
        base = means[args.kernels[0]]
        for k, m in list(means.items())[1:]:
            print(f"RATIO {args.kernels[0]} / {k} = {base / m:.2f}x (mean time per design)")


if __name__ == "__main__":
    main()
