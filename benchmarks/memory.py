"""Memory of the aero block over hundreds of design evaluations (goal: flat).

The aero block (``GeometryMassComp`` into ``AVLAeroComp``, in one
``om.Problem``, one persistent AVL worker reused throughout) evaluates random
designs drawn uniformly within the paper's bounds (designs that
:func:`validate_design` refuses are redrawn; designs AVL cannot analyse are
evaluated all the same and count). After ``--checkpoints`` evaluations
(default 20 and 200) it prints, for the parent process and the AVL worker
child:

* the peak resident set ``VmHWM`` and the current ``VmRSS`` from
  ``/proc/<pid>/status``;

and at the end the ratio of the last checkpoint to the first (goal: about 1,
i.e. no growing AVL solvers, no leaked problems or surrogates). A worker that
was restarted (after a hang or crash) has its peak reset; the restarts are
printed.

Run: ``python benchmarks/memory.py [--n-doe N] [--checkpoints 20,200] [--seed S]``.
The machine may be shared with other jobs; memory, unlike time, is not
affected by that.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "RAYON_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import openmdao.api as om  # noqa: E402

from daimyo_mdao.components.aero.analysis import default_worker  # noqa: E402
from daimyo_mdao.components.aero.comp import AVLAeroComp  # noqa: E402
from daimyo_mdao.components.aero.options import AeroOptions  # noqa: E402
from daimyo_mdao.components.design import (  # noqa: E402
    DESIGN_VARIABLE_NAMES,
    DESIGN_VARIABLES,
    validate_design,
)
from daimyo_mdao.components.geometry.comp import GeometryMassComp  # noqa: E402
from daimyo_mdao.errors import BadInputError  # noqa: E402

_GEOMETRY_TO_AERO = ("x_le", "y_le", "z_le", "chord", "twist", "S", "b", "c", "x_cog", "z_cog",
                     "ldelta_x", "ldelta_y")


def proc_memory(pid: int | str = "self") -> dict[str, int]:
    """Return ``VmHWM`` and ``VmRSS`` of a process in KiB (Linux ``/proc``)."""
    out = {}
    with open(f"/proc/{pid}/status", encoding="ascii") as fh:
        for line in fh:
            key, _, rest = line.partition(":")
            if key in ("VmHWM", "VmRSS"):
                out[key] = int(rest.split()[0])
    return out


def aero_block_problem(options: AeroOptions) -> om.Problem:
    """Return the geometry and aero blocks in one set-up problem, design variables promoted."""
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("geometry", GeometryMassComp(),
                             promotes_inputs=list(DESIGN_VARIABLE_NAMES))
    prob.model.add_subsystem("aero", AVLAeroComp(aero_options=options))
    for n in _GEOMETRY_TO_AERO:
        prob.model.connect(f"geometry.{n}", f"aero.{n}")
    prob.model.connect("f_con", "aero.f_con")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.setup()
        prob.final_setup()
    return prob


def random_design(rng: np.random.Generator) -> dict[str, float]:
    """Draw a design uniformly within the paper's bounds that passes :func:`validate_design`."""
    while True:
        d = {n: float(rng.uniform(DESIGN_VARIABLES[n].lower, DESIGN_VARIABLES[n].upper))
             for n in DESIGN_VARIABLE_NAMES}
        try:
            validate_design(d)
        except BadInputError:
            continue
        return d


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table and the ratio."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n-doe", type=int, default=100, help="AVL DoE states per design (paper 100)")
    p.add_argument("--checkpoints", default="20,200",
                   help="comma-separated evaluation counts at which memory is read")
    p.add_argument("--seed", type=int, default=0, help="seed of the random designs")
    args = p.parse_args(argv)
    checkpoints = sorted({int(c) for c in args.checkpoints.split(",")})
    options = AeroOptions(n_doe=args.n_doe, seed=args.seed)
    prob = aero_block_problem(options)
    worker = default_worker(options.timeout)
    rng = np.random.default_rng(args.seed)
    print(f"aero block memory: {args.n_doe} DoE states per design, random designs "
          f"(seed {args.seed}), one AVL worker")
    print(f"{'evals':>6} {'failed':>6} {'parent HWM':>11} {'parent RSS':>11} "
          f"{'worker HWM':>11} {'worker RSS':>11} {'sum HWM':>9} {'restarts':>8} {'s/eval':>7}"
          "   [MiB]")
    rows = {}
    n_failed = 0
    t0 = time.perf_counter()
    for k in range(1, checkpoints[-1] + 1):
        design = random_design(rng)
        for n, v in design.items():
            prob.set_val(n, v, units=DESIGN_VARIABLES[n].units)
        try:
            prob.run_model()
        except om.AnalysisError:
            n_failed += 1
        if k in checkpoints:
            par = proc_memory()
            child = proc_memory(worker.pid) if worker.pid else {"VmHWM": 0, "VmRSS": 0}
            rows[k] = (par, child)
            mib = 1024.0
            print(f"{k:>6} {n_failed:>6} {par['VmHWM'] / mib:>11.1f} {par['VmRSS'] / mib:>11.1f} "
                  f"{child['VmHWM'] / mib:>11.1f} {child['VmRSS'] / mib:>11.1f} "
                  f"{(par['VmHWM'] + child['VmHWM']) / mib:>9.1f} {worker.n_restarts:>8} "
                  f"{(time.perf_counter() - t0) / k:>7.2f}", flush=True)
    first, last = rows[checkpoints[0]], rows[checkpoints[-1]]
    hwm = [(r[0]["VmHWM"] + r[1]["VmHWM"]) for r in (first, last)]
    rss = [(r[0]["VmRSS"] + r[1]["VmRSS"]) for r in (first, last)]
    print(f"ratio after {checkpoints[-1]} / after {checkpoints[0]} evaluations: peak (parent + "
          f"worker VmHWM) {hwm[1] / hwm[0]:.3f}, resident (VmRSS) {rss[1] / rss[0]:.3f}, "
          f"parent peak {last[0]['VmHWM'] / first[0]['VmHWM']:.3f}, worker peak "
          f"{last[1]['VmHWM'] / max(first[1]['VmHWM'], 1):.3f} (goal: flat, about 1)")
    worker.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
