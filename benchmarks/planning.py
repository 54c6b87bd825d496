"""Time of the outer BO's planning of a recorded iteration, by part.

Under MPI rank 0 plans each iteration (fits the objective surrogates and the failure
classifier, maximises the safe acquisition) while the other ranks wait, so the planning
is part of a run's wall time (``benchmarks/run_report.py --log`` sums it). This script
replans one iteration of a run folder from its recorder file, with the proposal strategy
the driver builds by default (:class:`~daimyo_mdao.drivers.proposals.SurrogateProposal`),
the records of the earlier iterations, the warm start the run recorded and the
iteration's random stream, and prints the time of each part and whether the proposals'
log acquisition equals the recorded one (a replan of the same code reproduces the run).

    python benchmarks/planning.py /work/runs/paper3 --iteration 200
    .venv/bin/mpiexec -n 2 python benchmarks/planning.py /work/runs/paper3 --iteration 200

Under ``mpiexec -n 2`` the other rank fits the failure classifier while rank 0 fits the
objective surrogates, as in a run (:mod:`daimyo_mdao.mpi_pool`).

For a run of the paper's tail-sitter (no constraints); set ``OMP_NUM_THREADS=1`` as the
run did.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


def recorded_records(folder: Path) -> list[Any]:
    """Return the driver :class:`~daimyo_mdao.drivers.records.Record` of each complete case."""
    import openmdao.api as om

    from daimyo_mdao.drivers.records import Record

    reader = om.CaseReader(str(folder / "cases.sql"))
    out = []
    for cid in reader.list_cases("driver", recurse=False, out_stream=None):
        case = reader.get_case(cid)
        rec = Record.from_msg(case.msg, bool(case.success))
        if rec is not None:
            out.append(rec)
    return out


def _timed(owner: Any, name: str, totals: dict[str, float], key: str) -> Callable[[], None]:
    """Wrap ``owner.name`` so that its time adds to ``totals[key]``; return the undo."""
    original = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[key] += time.perf_counter() - t0

    setattr(owner, name, wrapper)
    return lambda: setattr(owner, name, original)


def replan(folder: Path, iteration: int, seed: int | None = None,
           repeat: int = 2) -> dict[str, Any]:
    """Replan ``iteration`` of the run in ``folder``; return the times and the comparison.

    The planning runs ``repeat`` times and the last one is timed (the first call of a
    process also pays for lazy imports and caches).

    Returns
    -------
    dict
        ``n_records`` (the evaluations before the iteration), ``seconds`` (the whole
        planning), ``parts`` (seconds in the surrogate fits, the classifier fit and the
        acquisition's maximisation), ``log_acq`` and ``recorded_log_acq`` (the
        proposals' log acquisition, replanned and as recorded), ``same`` (whether they
        agree to 1e-9).
    """
    from daimyo_mdao.drivers.acquisition_optimizer import DifferentialEvolutionMaximizer
    from daimyo_mdao.drivers.proposals import ProposalContext, SurrogateProposal
    from daimyo_mdao.drivers.settings import BOSettings
    from daimyo_mdao.mpi import world_comm
    from daimyo_mdao.mpi_pool import call_on_root_with_helpers
    from daimyo_mdao.surrogates.classifier import FailureClassifier
    from daimyo_mdao.surrogates.gp import KrigingSurrogate
    from daimyo_mdao.threads import blas_limit

    if iteration < 1:
        raise ValueError("iteration must be 1 or more (0 is the initial design)")
    records = recorded_records(folder)
    if seed is None:
        run = json.loads((folder / "run.json").read_text(encoding="utf-8"))
        seed = int(run.get("seed", 0))
    mine = sorted((r for r in records if r.iteration == iteration), key=lambda r: r.index)
    if not mine:
        raise ValueError(f"{folder} holds no case of iteration {iteration}")
    before = [r for r in records if r.iteration < iteration]
    earlier = [r for r in records if r.iteration == iteration - 1]
    warm = earlier[0].hyper if iteration > 1 and earlier else None
    dim = before[0].u.size
    context = ProposalContext(dim=dim, con_lower=np.zeros(0), con_upper=np.zeros(0),
                              iteration=iteration, warm=warm,
                              space_filling=lambda count: np.full((count, dim), 0.5))
    totals: dict[str, float] = {"surrogate fits": 0.0, "classifier fit": 0.0,
                                "acquisition": 0.0}
    undo = [_timed(KrigingSurrogate, "fit", totals, "surrogate fits"),
            _timed(FailureClassifier, "fit", totals, "classifier fit"),
            _timed(DifferentialEvolutionMaximizer, "maximize", totals, "acquisition")]
    def plan_once(pool: Any = None) -> tuple[Any, float]:
        """One planning; under MPI the other ranks take fits, as in a run (mpi_pool)."""
        totals.update({"surrogate fits": 0.0, "classifier fit": 0.0, "acquisition": 0.0})
        ctx = dataclasses.replace(context, map=None if pool is None else pool.map)
        t0 = time.perf_counter()
        plan = SurrogateProposal().propose(
            before, len(mine), np.random.default_rng([seed, iteration]), ctx)
        return plan, time.perf_counter() - t0

    try:
        with blas_limit(BOSettings().blas_threads):
            for _ in range(max(1, repeat)):
                plan, seconds = call_on_root_with_helpers(world_comm(), plan_once)
    finally:
        for u in undo:
            u()
    recorded = [r.log_acq for r in mine]
    return {"n_records": len(before), "seconds": seconds, "parts": totals,
            "log_acq": [float(v) for v in plan.log_acq], "recorded_log_acq": recorded,
            "same": all(r is not None and abs(float(v) - r) <= 1e-9
                        for v, r in zip(plan.log_acq, recorded))}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", type=Path, help="run folder (holds cases.sql and run.json)")
    p.add_argument("--iteration", type=int, required=True, help="the iteration to replan")
    p.add_argument("--repeat", type=int, default=2, help="plannings, the last one timed")
    p.add_argument("--seed", type=int, default=None, help="the run's seed (default: run.json's)")
    args = p.parse_args(argv)
    res = replan(args.folder, args.iteration, seed=args.seed, repeat=args.repeat)
    from daimyo_mdao.mpi import is_root, world_size

    if not is_root():
        return 0
    if world_size() > 1:
        print(f"{world_size()} MPI processes: the other ranks fit some of the surrogates "
              "(their fits are not in the parts below)")
    print(f"iteration {args.iteration} replanned from {res['n_records']} evaluations in "
          f"{res['seconds']:.2f} s: " + ", ".join(f"{k} {v:.2f} s"
                                                  for k, v in res["parts"].items()))
    print(f"log acquisition {res['log_acq']} (recorded {res['recorded_log_acq']}): "
          + ("the same" if res["same"] else "DIFFERENT"))
    return 0 if res["same"] else 1


if __name__ == "__main__":
    sys.exit(main())
