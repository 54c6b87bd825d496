"""``daimyo run`` and ``daimyo report``: the whole architecture, and plots of a recorded run."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from daimyo_mdao.cli.common import (
    BUDGET_METAVAR,
    PROP_WASH_HELP,
    STALL_HELP,
    add_problem_option,
    add_subcommand,
    budget_of,
    problem_of,
)


def _seed(text: str) -> int:
    try:
        val = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer, got {text!r}")
    if val < 0:
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer, got {text!r}")
    return val


def add_run_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``run`` and ``ablation``."""
    p.add_argument("--budget", default=None, metavar=BUDGET_METAVAR,
                   help="tiny (smoke test: a few minutes), quick (the default without "
                        "--problem: 5-7 minutes on 2 MPI processes, as make run flies it), "
                        "paper (the paper's settings: hours), problem (the problem file's "
                        "[budget], the default with --problem) or a TOML file of Budget "
                        "fields")
    add_problem_option(p)
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default out/)")
    p.add_argument("--resume", action="store_true",
                   help="continue the killed run recorded in --out without repeating cases")
    p.add_argument("--seed", type=_seed, default=0, help="seed of every random stream")


def _ranks(text: str) -> int:
    try:
        val = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"ranks must be a positive integer, got {text!r}")
    if not 1 <= val <= 1024:
        raise argparse.ArgumentTypeError(f"ranks must be between 1 and 1024, got {text!r}")
    return val


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommands."""
    p = add_subcommand(
        sub, "run", summary="the whole DAIMYO architecture (outer BO around the inner loops)",
        description="Run the nested co-design: the outer multi-objective Bayesian optimisation "
                    "of the design variables, each design evaluated through its trajectories, "
                    "gain tuning and Monte Carlo flights in the reality emulator. Writes "
                    "DIR/run.json, cases.sql, baseline.json, summary.json, the XDSM and the "
                    "plots; progress goes to stderr. A folder holding another run is refused; "
                    "--resume continues a killed run without repeating a case.",
        examples=("daimyo run --budget quick --out out/",
                  "daimyo run --resume --budget quick --out out/",
                  "daimyo run --problem my_drone.toml --budget tiny --out out/mine",
                  "daimyo run --ranks 2 --budget quick --out out/",
                  ".venv/bin/mpiexec -n 2 -x OMP_NUM_THREADS=1 .venv/bin/daimyo run "
                  "--budget quick --out out/"),
        failure="the run failed")
    add_run_options(p)
    p.add_argument("--prop-wash", choices=("on", "off"), default=None, help=PROP_WASH_HELP)
    p.add_argument("--stall", choices=("on", "off"), default=None, help=STALL_HELP)
    p.add_argument("--ranks", type=_ranks, default=1, metavar="N",
                   help="run on N MPI processes (default 1: serial): starts the MPI launcher "
                        "of the environment (the same as mpiexec -n N with the options Open MPI "
                        "needs as root and in containers, one BLAS thread each); each BO "
                        "iteration then proposes N designs, one per process, or the "
                        "budget's batch_size where it is larger than 1 (quick: 4)")
    p.set_defaults(run=run)
    r = add_subcommand(
        sub, "report", summary="redraw the figures of a recorded run folder",
        description="Redraw the figures of a recorded run folder (also of a run that was "
                    "killed before it finished: the summary is then rebuilt from cases.sql) "
                    "and print the paths written.",
        examples=("daimyo report out/",),
        failure="a figure could not be drawn")
    r.add_argument("folder", metavar="DIR", help="run folder (holds run.json, cases.sql)")
    r.set_defaults(run=run_report)


def relaunch_command(args: argparse.Namespace) -> list[str]:
    """Return the command that runs ``daimyo run`` on ``args.ranks`` MPI processes.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``daimyo run`` options.

    Returns
    -------
    list of str
        The launcher (:func:`~daimyo_mdao.mpi_runtime.launcher_command`), then this
        interpreter running ``daimyo_mdao.cli run`` with the same options but ``--ranks``.
    """
    from daimyo_mdao.mpi_runtime import launcher_command

    cmd = [*launcher_command(args.ranks), sys.executable, "-m", "daimyo_mdao.cli", "run",
           "--out", str(args.out), "--seed", str(args.seed)]
    if args.budget is not None:
        cmd += ["--budget", str(args.budget)]
    if args.problem is not None:
        cmd += ["--problem", str(args.problem)]
    if args.prop_wash is not None:
        cmd += ["--prop-wash", args.prop_wash]
    if getattr(args, "stall", None) is not None:
        cmd += ["--stall", args.stall]
    if args.resume:
        cmd.append("--resume")
    return cmd


def mpi_unavailable() -> str | None:
    """Return why ``--ranks`` cannot start MPI processes here, or None when it can.

    The reasons: mpi4py is not installed, it finds no MPI library
    (:func:`~daimyo_mdao.mpi_runtime.guard_serial_mpi`), or no launcher is found.
    """
    from importlib.util import find_spec

    from daimyo_mdao.mpi_runtime import MPIRuntimeMissing, find_launcher, guard_serial_mpi

    if find_spec("mpi4py") is None:
        return "mpi4py is not installed"
    if guard_serial_mpi() == "serial":
        return "mpi4py finds no MPI library"
    try:
        find_launcher()
    except MPIRuntimeMissing as exc:
        return str(exc)
    return None


def _relaunch(args: argparse.Namespace) -> int:
    """Run ``daimyo run`` again under the MPI launcher; return its exit status."""
    from daimyo_mdao.mpi_runtime import launcher_env

    cmd = relaunch_command(args)
    env = launcher_env()
    env["OMP_NUM_THREADS"] = "1"    # one BLAS thread per rank: the ranks share the cores
    launcher = " ".join(cmd[:cmd.index(sys.executable)])
    print(f"[daimyo] running on {args.ranks} MPI processes ({launcher})", file=sys.stderr,
          flush=True)
    return subprocess.run(cmd, env=env, check=False).returncode


def run(args: argparse.Namespace) -> int:
    """Execute ``daimyo run``."""
    from daimyo_mdao.mpi_runtime import started_by_launcher
    from daimyo_mdao.problems.run import run_daimyo

    problem = problem_of(args)   # bad input is refused before any process starts
    budget = budget_of(args.budget or ("problem" if args.problem else "quick"), problem)
    if args.ranks > 1 and not started_by_launcher():
        reason = mpi_unavailable()
        if reason is None:
            return _relaunch(args)
        print(f"[daimyo] --ranks {args.ranks}: {reason} (install the MPI runtime with "
              "`make install`); running serially", file=sys.stderr, flush=True)
    return run_daimyo(budget, Path(args.out), seed=args.seed, resume=args.resume,
                      problem=problem if args.problem or args.prop_wash else None)


def run_report(args: argparse.Namespace) -> int:
    """Execute ``daimyo report``."""
    from daimyo_mdao.problems.run import report

    for path in report(Path(args.folder)):
        print(path)
    return 0
