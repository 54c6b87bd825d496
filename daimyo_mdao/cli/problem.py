"""``daimyo problem``: write the paper's problem file to start from, or check one."""

from __future__ import annotations

import argparse
from pathlib import Path

from daimyo_mdao.cli.common import add_json_option, add_subcommand, print_json
from daimyo_mdao.errors import BadInputError


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = add_subcommand(
        sub, "problem", summary="write or check a problem file (your own drone and missions)",
        description="A problem file (TOML) describes a whole co-design problem: the design "
                    "variables with their bounds (or fixed), the fixed masses and foam "
                    "density, the thrust and elevon limits, the airfoil, the missions, the "
                    "disturbances, the gain bounds and a default budget. Every command but "
                    "report takes it with --problem FILE.",
        examples=("daimyo problem --write my_drone.toml",
                  "daimyo problem --check my_drone.toml",
                  "daimyo run --problem my_drone.toml --budget tiny --out out/mine"),
        failure=None)
    grp = p.add_mutually_exclusive_group(required=True)
    grp.add_argument("--write", metavar="FILE",
                     help="write the paper's tail-sitter as a problem file (refuses to "
                          "overwrite an existing file)")
    grp.add_argument("--check", metavar="FILE", help="read a problem file and summarise it")
    add_json_option(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    from daimyo_mdao.problems.problem_file import load_problem, write_problem
    from daimyo_mdao.problems.problem_spec import ProblemSpec

    if args.write is not None:
        path = Path(args.write)
        if path.exists():
            raise BadInputError(f"{str(path)!r} exists; give a new file name")
        if not path.parent.is_dir():
            raise BadInputError(f"folder {str(path.parent)!r} does not exist")
        spec = ProblemSpec.paper()
        write_problem(spec, path)
    else:
        spec = load_problem(args.check)
        path = Path(args.check)
    info = {"file": str(path), "name": spec.name, "missions": list(spec.mission_names),
            "free_variables": [v.name for v in spec.free_variables],
            "fixed_variables": spec.fixed_values, "mass_model": spec.mass_model,
            "budget": spec.budget.name}
    if args.json:
        print_json(info)
    else:
        print(f"{path}: problem {spec.name}, missions {', '.join(spec.mission_names)}; "
              f"{len(spec.free_variables)} free design variables"
              + (f", fixed {spec.fixed_values}" if spec.fixed else ""))
    return 0
