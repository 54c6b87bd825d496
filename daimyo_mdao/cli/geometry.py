"""``daimyo geometry``: geometry and mass of one design."""

from __future__ import annotations

import argparse

from daimyo_mdao.cli.common import add_design_option, add_json_option, print_json, print_table
from daimyo_mdao.components.design import load_design
from daimyo_mdao.components.geometry.mass import _SCALAR_META, SCALAR_OUTPUTS, geometry_and_mass


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("geometry", help="geometry, mass and inertia of one design")
    add_design_option(p)
    add_json_option(p)
    p.add_argument("--mass-model", choices=("paper", "physical"), default="physical",
                   help="inertia convention: physical (default; what the architecture flies) "
                        "or paper (the inertias printed in the paper's table)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    design = load_design(args.design)
    res = geometry_and_mass(design, mass_model=args.mass_model)
    if args.json:
        print_json({n: res[n] for n in SCALAR_OUTPUTS})
        return 0
    print_table(
        [(n, res[n], _SCALAR_META[n][0] or "-") for n in SCALAR_OUTPUTS],
        title=f"geometry and mass of {args.design} (mass model: {args.mass_model})",
    )
    return 0
