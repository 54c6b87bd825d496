"""``daimyo run`` and ``daimyo report``: the whole architecture, and plots of a recorded run."""

from __future__ import annotations

import argparse
from pathlib import Path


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
    p.add_argument("--budget", default="quick", metavar="quick|paper|FILE",
                   help="budget preset or TOML file (default quick)")
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default out/)")
    p.add_argument("--resume", action="store_true",
                   help="continue the killed run recorded in --out without repeating cases")
    p.add_argument("--seed", type=_seed, default=0, help="seed of every random stream")


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommands."""
    p = sub.add_parser("run", help="the whole DAIMYO architecture (outer BO around the loops)")
    add_run_options(p)
    p.set_defaults(run=run)
    r = sub.add_parser("report", help="plots and summary from a recorded run folder")
    r.add_argument("folder", metavar="DIR", help="run folder (holds run.json, cases.sql)")
    r.set_defaults(run=run_report)


def run(args: argparse.Namespace) -> int:
    """Execute ``daimyo run``."""
    from daimyo_mdao.problems.run import run_daimyo

    return run_daimyo(args.budget, Path(args.out), seed=args.seed, resume=args.resume)


def run_report(args: argparse.Namespace) -> int:
    """Execute ``daimyo report``."""
    from daimyo_mdao.problems.run import report

    for path in report(Path(args.folder)):
        print(path)
    return 0
