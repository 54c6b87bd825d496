"""``daimyo run`` and ``daimyo report``: the whole architecture, and plots of a recorded run."""

from __future__ import annotations

import argparse
from pathlib import Path

from daimyo_mdao.cli.common import (
    BUDGET_METAVAR,
    PROP_WASH_HELP,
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
                        "--problem: about four minutes on 2 cores), paper (the paper's "
                        "settings: hours), problem (the problem file's [budget], the default "
                        "with --problem) or a TOML file of Budget fields")
    add_problem_option(p)
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default out/)")
    p.add_argument("--resume", action="store_true",
                   help="continue the killed run recorded in --out without repeating cases")
    p.add_argument("--seed", type=_seed, default=0, help="seed of every random stream")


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
                  ".venv/bin/mpiexec -n 2 -x OMP_NUM_THREADS=1 .venv/bin/daimyo run "
                  "--budget quick --out out/"),
        failure="the run failed")
    add_run_options(p)
    p.add_argument("--prop-wash", choices=("on", "off"), default=None, help=PROP_WASH_HELP)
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
