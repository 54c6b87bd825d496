"""``daimyo geometry``: geometry and mass of one design."""

from __future__ import annotations

import argparse

from daimyo_mdao.cli.common import (
    add_design_option,
    add_json_option,
    add_problem_option,
    add_subcommand,
    print_json,
    print_table,
    problem_of,
)
from daimyo_mdao.components.design import load_design
from daimyo_mdao.components.geometry.mass import _SCALAR_META, SCALAR_OUTPUTS, geometry_and_mass


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = add_subcommand(
        sub, "geometry", summary="geometry, mass and inertia of one design",
        description="Planform, mass, centre of gravity, inertia and lever arms of one design "
                    "(the XDSM's geometry and mass block). Instant; nothing is written.",
        examples=("daimyo geometry --design baseline",
                  "daimyo geometry --design design1 --json --mass-model paper",
                  "daimyo geometry --design my_design.json --problem my_drone.toml"),
        failure=None)
    add_design_option(p)
    add_problem_option(p)
    add_json_option(p)
    p.add_argument("--mass-model", choices=("paper", "physical"), default=None,
                   help="inertia convention: physical (the default of the paper's problem; "
                        "what the architecture flies) or paper (the inertias printed in the "
                        "paper's table); default: the problem's")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    problem = problem_of(args)
    design = load_design(args.design, variables=problem.variable_map)
    model = args.mass_model or problem.mass_model
    res = geometry_and_mass(design, mass_model=model, params=problem.mass,
                            variables=problem.variable_map)
    if args.json:
        print_json({n: res[n] for n in SCALAR_OUTPUTS})
        return 0
    print_table(
        [(n, res[n], _SCALAR_META[n][0] or "-") for n in SCALAR_OUTPUTS],
        title=f"geometry and mass of {args.design} (mass model: {model})",
    )
    return 0
