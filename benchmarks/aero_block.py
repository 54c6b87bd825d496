"""Speed of the aero block of one design (goal: at most 5 s on one core).

One run, side by side, for the paper's baseline:

* the aero block as the outer loop runs it (``aero_analysis`` with validation
  off: geometry into AVL, trimmed polar and operating point, the 100-state
  DoE, six GPX surrogates and their export), median over repeats on a warm
  worker, with the breakdown (AVL geometry update, trims, DoE, surrogates);
* the first call, which also starts the AVL worker process and its solver;
* SMT's default ``KRG`` (the paper-era choice) trained on the same DoE for the
  same six coefficients, and its validation error next to GPX's on 50 fresh
  AVL states;

printing the time ratio of KRG training against the whole block. The process
(and the AVL worker it starts) is pinned to one core. The machine is shared
with other jobs, so timings are noisy: compare ratios of one run.

Run: ``python benchmarks/aero_block.py [--repeats N] [--no-krg]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "RAYON_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import warnings  # noqa: E402

import numpy as np  # noqa: E402

from daimyo_mdao.components.aero.analysis import aero_analysis  # noqa: E402
from daimyo_mdao.components.aero.frames import AVL_COEFFICIENTS  # noqa: E402
from daimyo_mdao.components.aero.options import AeroOptions  # noqa: E402
from daimyo_mdao.components.aero.surrogates import validation_errors  # noqa: E402
from daimyo_mdao.components.design import preset_design  # noqa: E402

GOAL_S = 5.0


def _pin_one_core() -> str:
    try:
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})  # inherited by the AVL worker started later
        return f"pinned to CPU {cpu}"
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return "not pinned (no sched_setaffinity)"


def _train_krg(x, y):
    from smt.surrogate_models import KRG

    models = []
    for j in range(y.shape[1]):
        m = KRG(print_global=False)  # SMT defaults
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m.set_training_values(x, y[:, j])
            m.train()
        models.append(m)
    return models


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-krg", action="store_true", help="skip SMT default KRG (~30 s)")
    args = parser.parse_args(argv)
    print(f"aero block benchmark, {_pin_one_core()}; shared machine: timings are noisy")

    design = preset_design("baseline")
    opts = AeroOptions()
    t0 = time.perf_counter()
    first = aero_analysis(design, opts)
    t_first = time.perf_counter() - t0
    runs = []
    for _ in range(max(1, args.repeats)):
        t0 = time.perf_counter()
        res = aero_analysis(design, opts)
        runs.append((time.perf_counter() - t0, res.details["timings"]))
    total = statistics.median(r[0] for r in runs)
    keys = ("geometry", "trim_polar", "doe", "surrogates")
    parts = {k: statistics.median(r[1][k] for r in runs) for k in keys}
    other = total - sum(parts.values())

    print(f"\nbaseline, {first.details['n_vortices']} vortices, {opts.n_doe} DoE states, "
          f"{len(opts.cl_grid) + 1} trims, surrogate {opts.surrogate} ({opts.trend} trend)")
    print(f"  {'first call (starts the worker)':<34} {t_first:8.2f} s")
    print(f"  {'aero block, warm (median of ' + str(len(runs)) + ')':<34} {total:8.2f} s"
          f"   goal <= {GOAL_S:.0f} s: {'met' if total <= GOAL_S else 'NOT met'}")
    labels = {"geometry": "  AVL geometry update", "trim_polar": "  trims: polar + operating pt",
              "doe": "  DoE (AVL runs)", "surrogates": "  six GPX surrogates + export"}
    for k in keys:
        print(f"  {labels[k]:<34} {parts[k]:8.2f} s  ({100 * parts[k] / total:4.1f} %)")
    print(f"  {'  other (sampling, IPC, assembly)':<34} {other:8.2f} s  "
          f"({100 * other / total:4.1f} %)")

    if args.no_krg:
        return
    val = aero_analysis(design, AeroOptions(n_validation=50))
    x, y = val.doe["features"], val.doe["coefficients"]
    t0 = time.perf_counter()
    krg = _train_krg(x, y)
    t_krg = time.perf_counter() - t0
    xv, yv = val.doe["validation_features"], val.doe["validation_coefficients"]
    pred = np.column_stack([m.predict_values(xv).ravel() for m in krg])
    err_krg = validation_errors(yv, pred)
    err_gpx = val.surrogates.validation_error
    print(f"\nSMT default KRG on the same DoE (six models): {t_krg:8.2f} s")
    print(f"  ratio KRG training / whole aero block       {t_krg / total:8.2f}")
    print(f"  ratio KRG training / GPX training            {t_krg / parts['surrogates']:8.2f}")
    print("\nvalidation error on 50 fresh AVL states (rms error / std of the truth)")
    print("  " + " ".join(f"{n:>8}" for n in AVL_COEFFICIENTS))
    print("  " + " ".join(f"{e:8.4f}" for e in err_gpx) + "   GPX (used)")
    print("  " + " ".join(f"{e:8.4f}" for e in err_krg) + "   KRG default")


if __name__ == "__main__":
    main()
