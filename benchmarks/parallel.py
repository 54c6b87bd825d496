"""Speed-up of the outer BO's initial design at 2 MPI ranks (goal: at least 1.8 times).

One run, side by side, of the real DAIMYO problem (``build_problem`` of
``problems/daimyo_tailsitter.py``, imported, never copied) with the ``quick`` budget
cut to its initial design (``max_iterations=0``, ``--n-initial`` Sobol designs, 4 by
default to keep it a few minutes):

* serially: ``python benchmarks/parallel.py --child ...``;
* on 2 ranks: ``mpirun -n 2 python benchmarks/parallel.py --child ...``, the driver
  evaluating one design per rank (each rank has its own AVL worker process).

Each child times ``run_driver()`` only (the setup, identical on every rank, is timed
apart), writes its recorder file and a JSON line; the parent prints both times, the
ratio and whether the two runs recorded the same designs, success flags and objective
values. Both runs use one BLAS / Rayon thread per process (see ``_clean_env``). The
machine may be shared with other jobs, so timings are noisy: compare the
ratio of one run, and give the machine at least 2 free cores.

Run: ``python benchmarks/parallel.py [--n-initial N] [--ranks P] [--seed S]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from daimyo_mdao.mpi_runtime import MPIRuntimeMissing, launcher_command

GOAL = 1.8
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "RAYON_NUM_THREADS")


def _child(args: argparse.Namespace) -> int:
    import warnings

    import openmdao.api as om

    from daimyo_mdao.mpi import is_root, setup_options, world_size
    from daimyo_mdao.problems.budget import Budget
    from daimyo_mdao.problems.daimyo_tailsitter import build_problem

    budget = dataclasses.replace(Budget.quick(), n_initial=args.n_initial, max_iterations=0)
    t0 = time.perf_counter()
    prob = build_problem(budget, args.seed)
    prob.driver.add_recorder(om.SqliteRecorder(str(args.out)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.setup(**setup_options())
        prob.final_setup()
    setup_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    prob.run_driver()
    run_s = time.perf_counter() - t0
    prob.cleanup()
    if is_root():
        ev = prob.driver.evaluated
        Path(args.result).write_text(json.dumps({
            "ranks": world_size(), "n_groups": prob.driver.n_groups, "setup_s": setup_s,
            "run_driver_s": run_s, "n_evaluations": len(ev), "n_failed": int((~ev.success).sum()),
        }))
    return 0


def _clean_env() -> dict[str, str]:
    """Environment of the children: no MPI variables of ours, one thread per process.

    One BLAS / Rayon thread per process for both runs: the ranks would otherwise
    compete for the cores, and the model's values depend on the thread count
    (multi-threaded reductions; measured 7e-6 relative on the objectives), which would
    hide the comparison of the two runs' values.
    """
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("OMPI_", "PMIX_", "PMI_", "ORTE_", "OPAL_", "HYDRA_"))}
    env.pop("OPENMDAO_USE_MPI", None)
    for var in THREAD_VARS:
        env.setdefault(var, "1")
    return env


def _launch(cmd: list[str], what: str) -> None:
    print(f"{what}: {' '.join(cmd)}", file=sys.stderr, flush=True)
    proc = subprocess.run(cmd, env=_clean_env(), stdout=subprocess.DEVNULL)
    if proc.returncode:
        raise SystemExit(f"{what} failed with exit status {proc.returncode}")


def _cases(path: Path) -> list[tuple]:
    import numpy as np
    import openmdao.api as om

    reader = om.CaseReader(str(path))
    rows = []
    for cid in reader.list_cases("driver", recurse=False, out_stream=None):
        case = reader.get_case(cid)
        dvs = tuple(float(v) for val in case.get_design_vars(scaled=False).values()
                    for v in np.ravel(val))
        objs = tuple(float(v) for val in case.get_objectives(scaled=False).values()
                     for v in np.ravel(val)) if case.success else None
        rows.append((bool(case.success), dvs, objs))
    return rows


def main(argv: list[str] | None = None) -> int:
    """Measure and print the speed-up."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n-initial", type=int, default=4, help="initial designs (default 4)")
    p.add_argument("--ranks", type=int, default=2, help="MPI ranks (default 2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=1,
                   help="serial / parallel pairs, run alternately (default 1); the median "
                        "ratio is reported")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    p.add_argument("--result", type=Path, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        return _child(args)

    try:
        launcher = launcher_command(args.ranks)
    except MPIRuntimeMissing as exc:
        raise SystemExit(str(exc)) from None
    tmp = Path(tempfile.mkdtemp(prefix="daimyo-parallel-"))
    base = [sys.executable, str(Path(__file__).resolve()), "--child", "--n-initial",
            str(args.n_initial), "--seed", str(args.seed)]
    pairs, same = [], True
    try:
        for rep in range(args.repeats):
            s_out, s_res = tmp / f"serial{rep}.sql", tmp / f"serial{rep}.json"
            m_out, m_res = tmp / f"mpi{rep}.sql", tmp / f"mpi{rep}.json"
            _launch(base + ["--out", str(s_out), "--result", str(s_res)], "serial")
            _launch(launcher + base
                    + ["--out", str(m_out), "--result", str(m_res)], f"{args.ranks} ranks")
            pairs.append((json.loads(s_res.read_text()), json.loads(m_res.read_text())))
            same = same and _cases(s_out) == _cases(m_out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    serial, par = pairs[0]
    print(f"initial design of the quick budget: {serial['n_evaluations']} designs "
          f"({serial['n_failed']} failed), seed {args.seed}, {os.cpu_count()} CPUs, "
          "one thread per process")
    ratios = []
    for serial, par in pairs:
        ratio = serial["run_driver_s"] / par["run_driver_s"]
        ratios.append(ratio)
        print(f"  serial run_driver {serial['run_driver_s']:7.1f} s (setup "
              f"{serial['setup_s']:.1f} s) | {args.ranks} ranks run_driver "
              f"{par['run_driver_s']:7.1f} s (setup {par['setup_s']:.1f} s, "
              f"{par['n_groups']} model groups) | speed-up {ratio:.2f}x")
    ratio = statistics.median(ratios)
    print(f"  speed-up {ratio:.2f}x{' (median)' if len(ratios) > 1 else ''} "
          f"(goal >= {GOAL}x at 2 ranks): {'met' if ratio >= GOAL else 'NOT met'}")
    print(f"  same designs, success flags and objective values: {'yes' if same else 'NO'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
