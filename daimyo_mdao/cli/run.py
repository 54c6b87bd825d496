"""``daimyo run`` and ``daimyo report``: the whole architecture, and plots of a recorded run."""

from __future__ import annotations

import argparse
from pathlib import Path

from daimyo_mdao.cli.common import PROP_WASH_HELP, add_problem_option, budget_of, problem_of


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
    p.add_argument("--budget", default=None, metavar="quick|paper|tiny|FILE",
                   help="budget: quick (the default without --problem; minutes), paper "
                        "(the paper's: hours), tiny (smoke test) or a TOML file of Budget "
                        "fields; default with --problem: the problem file's [budget]")
    add_problem_option(p)
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default out/)")
    p.add_argument("--resume", action="store_true",
                   help="continue the killed run recorded in --out without repeating cases")
    p.add_argument("--seed", type=_seed, default=0, help="seed of every random stream")


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommands."""
    p = sub.add_parser(
        "run", help="the whole DAIMYO architecture (outer BO around the loops)",
        description="Run the nested co-design: the outer multi-objective Bayesian optimisation "
                    "of the design variables, each design evaluated through its trajectories, "
                    "gain tuning and Monte Carlo flights in the reality emulator. Writes "
                    "DIR/cases.sql, summary.json, run.json, baseline.json and the plots.",
        epilog="exit status: 0 ok, 2 bad input (nothing written). Example: daimyo run "
               "--budget quick --out out/ (under MPI: .venv/bin/mpiexec -n 2 .venv/bin/daimyo "
               "run ...)")
    add_run_options(p)
    p.add_argument("--prop-wash", choices=("on", "off"), default=None, help=PROP_WASH_HELP)
    p.set_defaults(run=run)
    r = sub.add_parser(
        "report", help="plots and summary from a recorded run folder",
        description="Redraw the figures of a recorded run folder (also of a run that was "
                    "killed before it finished).",
        epilog="exit status: 0 ok, 2 bad input. Example: daimyo report out/")
    r.add_argument("folder", metavar="DIR", help="run folder (holds run.json, cases.sql)")
    r.set_defaults(run=run_report)


def run(args: argparse.Namespace) -> int:
    """Execute ``daimyo run``."""
    from daimyo_mdao.problems.run import run_daimyo

    problem = problem_of(args)
    budget = budget_of(args.budget or ("problem" if args.problem else "quick"), problem)
    return run_daimyo(budget, Path(args.out), seed=args.seed, resume=args.resume,
                      problem=problem if args.problem or args.prop_wash else None)


def run_report(args: argparse.Namespace) -> int:
    """Execute ``daimyo report``."""
    from daimyo_mdao.problems.run import report

    for path in report(Path(args.folder)):
        print(path)
    return 0
