"""``daimyo ablation``: the paper's two ablation studies (no emulator; static design).

``--study no-emulator``
    The nested co-design with the low-fidelity model in place of the reality
    emulator (``problems/ablation_no_emulator.py``), then each Pareto design
    (and the baseline) tuned and flown in the reality emulator: does it fly?
``--study static``
    A conventional static design, maximum trimmed L/D at the baseline's mass
    (``problems/ablation_static.py``), then flown in the reality emulator.

Both write a run folder like ``daimyo run`` (``run.json``, ``cases.sql``,
``summary.json`` with an ``ablation`` entry, plots) and take its options.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from daimyo_mdao.cli.common import add_subcommand
from daimyo_mdao.cli.run import add_run_options

#: Studies and their default output folders.
STUDIES: dict[str, Path] = {
    "no-emulator": Path("out") / "ablation-no-emulator",
    "static": Path("out") / "ablation-static",
}


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = add_subcommand(
        sub, "ablation", summary="the paper's ablations: no reality emulator, or a static design",
        description="Run an ablation study of the paper and fly its designs in the reality "
                    "emulator. no-emulator: the nested co-design on the low-fidelity plant, "
                    "then each Pareto design tuned and flown in the emulator; static: maximum "
                    "trimmed L/D at the baseline's mass, then flown. Writes a run folder as "
                    "'daimyo run' does, with an 'ablation' entry in summary.json.",
        examples=("daimyo ablation --study no-emulator --budget quick",
                  "daimyo ablation --study static --budget tiny --out out/static"),
        failure="the run failed")
    p.add_argument("--study", required=True, choices=tuple(STUDIES),
                   help="which ablation: " + " or ".join(STUDIES))
    add_run_options(p)
    for action in p._actions:
        if action.dest == "out":
            action.default = None
            action.help = ("output folder (default out/ablation-no-emulator or "
                           "out/ablation-static)")
    p.add_argument("--mass-budget", type=float, default=None, metavar="KG",
                   help="static study: mass bound in kg (default: the baseline's mass)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    from daimyo_mdao.cli.common import budget_of, problem_of
    from daimyo_mdao.errors import BadInputError

    # bad budget or problem file: error before anything is written
    problem = problem_of(args)
    budget = budget_of(args.budget or ("problem" if args.problem else "quick"), problem)
    problem = problem if args.problem else None
    out = Path(args.out) if args.out is not None else STUDIES[args.study]
    if args.study == "no-emulator":
        if args.mass_budget is not None:
            raise BadInputError("--mass-budget applies to --study static only")
        from daimyo_mdao.problems.ablation_no_emulator import run as run_study

        return run_study(budget, out, seed=args.seed, resume=args.resume, problem=problem)
    import math

    if args.mass_budget is not None and not (math.isfinite(args.mass_budget)
                                             and args.mass_budget > 0.0):
        raise BadInputError(f"--mass-budget must be a positive number of kg, got "
                            f"{args.mass_budget}")
    from daimyo_mdao.problems.ablation_static import run as run_static

    return run_static(budget, out, seed=args.seed, resume=args.resume,
                      mass_budget=args.mass_budget, problem=problem)
