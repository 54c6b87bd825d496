"""``daimyo study``: a parameter study (DOE) of one or two design variables.

An ``om.DOEDriver`` sweeps the variable(s) through the whole inner loop of a
design evaluation (geometry, aero, trajectories, tuning in the reality
emulator, Monte Carlo flights) with the other variables at the baseline's
values (``problems/parameter_study.py``), and writes ``cases.sql``,
``study.json`` and the plot ``parameter_study`` (PNG and PDF) into ``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from daimyo_mdao.cli.common import BUDGET_METAVAR, add_problem_option, add_subcommand
from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, DESIGN_VARIABLES


def _seed(text: str) -> int:
    try:
        val = int(text)
    except ValueError:
        val = -1
    if val < 0:
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer, got {text!r}")
    return val


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    names = ", ".join(f"{n} [{DESIGN_VARIABLES[n].units or '-'}]"
                      for n in DESIGN_VARIABLE_NAMES)
    p = add_subcommand(
        sub, "study", summary="parameter study: DOE sweep of one or two design variables",
        description="Sweep one or two design variables (full factorial or Latin hypercube) "
                    "through the whole inner loop, the others at the baseline; record every "
                    "case (cases.sql, study.json) and plot mean and variance of the thrust "
                    "integral.\n\n"
                    f"Design variables (--var, --var2): {names}.",
        examples=("daimyo study --var y_tip --levels 5",
                  "daimyo study --var y_tip --var2 c_sym --levels 3 --budget tiny",
                  "daimyo study --var f_con --levels 6 --method lhs --range 0.55 0.7"),
        failure="the study failed")
    p.add_argument("--var", required=True, metavar="NAME",
                   help="swept design variable: " + ", ".join(DESIGN_VARIABLE_NAMES))
    p.add_argument("--var2", default=None, metavar="NAME",
                   help="second swept design variable (the same names)")
    p.add_argument("--levels", required=True, type=int, metavar="N",
                   help="levels per variable (fullfact: N or N x N cases; lhs: N cases), >= 2")
    p.add_argument("--method", choices=("fullfact", "lhs"), default="fullfact",
                   help="design of experiments: fullfact or lhs (default fullfact)")
    p.add_argument("--range", nargs=2, type=float, default=None, metavar=("LO", "HI"),
                   dest="range1", help="range of --var within its bounds (m, deg, -)")
    p.add_argument("--range2", nargs=2, type=float, default=None, metavar=("LO", "HI"),
                   help="range of --var2 within its bounds")
    p.add_argument("--budget", default=None, metavar=BUDGET_METAVAR,
                   help="inner-loop budget: tiny, quick (the default without --problem), "
                        "paper, problem (the problem file's [budget], the default with "
                        "--problem) or a TOML file of Budget fields")
    add_problem_option(p)
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default out/study-<var>[-<var2>])")
    p.add_argument("--seed", type=_seed, default=0, help="seed of every random stream")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    from daimyo_mdao.cli.common import budget_of, problem_of
    from daimyo_mdao.errors import BadInputError
    from daimyo_mdao.problems.parameter_study import check_study, default_out
    from daimyo_mdao.problems.parameter_study import run as run_study

    ranges = {}
    if args.range1 is not None:
        ranges[args.var] = tuple(args.range1)
    if args.range2 is not None:
        if args.var2 is None:
            raise BadInputError("--range2 needs --var2")
        ranges[args.var2] = tuple(args.range2)
    # every check before anything is written
    problem = problem_of(args)
    check_study(args.var, args.levels, args.var2, args.method, ranges, problem)
    budget = budget_of(args.budget or ("problem" if args.problem else "quick"), problem)
    out = Path(args.out) if args.out is not None else default_out(args.var, args.var2)
    return run_study(args.var, args.levels, budget, out, args.seed, var2=args.var2,
                     method=args.method, ranges=ranges or None,
                     problem=problem if args.problem else None)
