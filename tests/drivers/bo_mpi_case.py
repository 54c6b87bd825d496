"""A cheap DaimyoBODriver run for the MPI tests: serial, or under ``mpirun -n P``.

Branin on the unit square with Trieste's failure disk (centre (0.5, 0.4), radius 0.3:
``om.AnalysisError`` inside), a small sleep per evaluation so that the parallelism shows
in the wall time, and an output ``rank`` holding the MPI rank that evaluated the case.
``--crash-rank R --crash-after N`` raises a non-failure exception (a killed run) at the
N-th evaluation of rank R. Rank 0 writes ``--result`` (JSON): the world size, whether
mpi4py.MPI was imported (MPI initialised), the number of model groups, the run's wall
time and, when the run crashed, the error.
"""

import argparse
import json
import shutil
import sys
import time

import numpy as np
import openmdao.api as om

from daimyo_mdao.drivers import DaimyoBODriver
from daimyo_mdao.mpi import (
    barrier,
    default_comm,
    is_root,
    setup_options,
    world_rank,
    world_size,
)


def branin(x1, x2):
    b, c, t = 5.1 / (4 * np.pi**2), 5 / np.pi, 1 / (8 * np.pi)
    return (x2 - b * x1**2 + c * x1 - 6) ** 2 + 10 * (1 - t) * np.cos(x1) + 10


class SlowBraninComp(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("sleep", default=0.0)
        self.options.declare("crash_rank", default=None, allow_none=True)
        self.options.declare("crash_after", default=None, allow_none=True)

    def setup(self):
        self.add_input("u1", 0.5)
        self.add_input("u2", 0.5)
        self.add_output("f", 0.0)
        self.add_output("rank", -1.0)
        self.n_calls = 0

    def compute(self, inputs, outputs):
        self.n_calls += 1
        if (self.options["crash_after"] is not None and world_rank() == self.options["crash_rank"]
                and self.n_calls >= self.options["crash_after"]):
            raise RuntimeError("simulated crash")
        time.sleep(self.options["sleep"])
        u1, u2 = float(inputs["u1"][0]), float(inputs["u2"][0])
        outputs["rank"] = world_rank()
        if np.hypot(u1 - 0.5, u2 - 0.4) < 0.3:
            raise om.AnalysisError("inside the failure disk")
        outputs["f"] = branin(-5 + 15 * u1, 15 * u2)


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--out", required=True)
    p.add_argument("--result", required=True)
    p.add_argument("--n-initial", type=int, default=6)
    p.add_argument("--iterations", type=int, default=4)
    p.add_argument("--q", default="1")
    p.add_argument("--seed", type=int, default=3)
    p.add_argument("--sleep", type=float, default=0.1)
    p.add_argument("--resume-from", default=None, help="partial case file (copied first)")
    p.add_argument("--crash-rank", type=int, default=None)
    p.add_argument("--crash-after", type=int, default=None)
    p.add_argument("--procs-per-model", type=int, default=1)
    args = p.parse_args(argv)

    prob = om.Problem(comm=default_comm(), reports=False)
    prob.model.add_subsystem(
        "branin", SlowBraninComp(sleep=args.sleep, crash_rank=args.crash_rank,
                                 crash_after=args.crash_after), promotes=["*"])
    prob.model.add_design_var("u1", lower=0.0, upper=1.0)
    prob.model.add_design_var("u2", lower=0.0, upper=1.0)
    prob.model.add_objective("f")
    q = args.q if args.q == "auto" else int(args.q)
    prob.driver = DaimyoBODriver(n_initial=args.n_initial, max_iterations=args.iterations,
                                 q=q, seed=args.seed, stop_fraction=0.0,
                                 procs_per_model=args.procs_per_model)
    prob.driver.recording_options["includes"] = ["rank"]
    if args.resume_from:
        source = args.out + ".resume-source"
        if is_root():
            shutil.copyfile(args.resume_from, source)
        barrier()
        prob.driver.options["resume"] = True
        prob.driver.options["resume_file"] = source
    prob.driver.add_recorder(om.SqliteRecorder(args.out))
    prob.setup(**setup_options())
    t0 = time.perf_counter()
    error = None
    try:
        prob.run_driver()
    except RuntimeError as exc:
        error = str(exc).splitlines()[0]
    wall = time.perf_counter() - t0
    prob.cleanup()
    if is_root():
        with open(args.result, "w") as fh:
            json.dump({"world_size": world_size(),
                       "mpi4py_imported": "mpi4py.MPI" in sys.modules,
                       "n_groups": prob.driver.n_groups, "wall_time_s": wall, "error": error,
                       "n_evaluated": None if error else len(prob.driver.evaluated)}, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
