"""``daimyo aero``: AVL analysis of one design (phi-theory coefficients and surrogates)."""

from __future__ import annotations

import argparse
import math
import sys

import openmdao.api as om

from daimyo_mdao.cli.common import (
    add_design_option,
    add_json_option,
    add_problem_option,
    add_subcommand,
    print_json,
    print_table,
    problem_of,
    progress,
)
from daimyo_mdao.components.aero.airfoil import load_airfoil
from daimyo_mdao.components.aero.analysis import (
    SCALAR_META,
    SCALAR_OUTPUTS,
    AVLEnvironmentFailure,
    aero_analysis,
)
from daimyo_mdao.components.aero.errors import AVLEnvironmentError
from daimyo_mdao.components.aero.frames import AVL_COEFFICIENTS
from daimyo_mdao.components.aero.options import AeroOptions
from daimyo_mdao.components.aero.optvl_isolation import optvl_paths
from daimyo_mdao.components.design import load_design
from daimyo_mdao.errors import BadInputError

#: Results printed in degrees (as the paper's table).
_DEGREES = ("alpha_star", "delta_star", "incidence")


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = add_subcommand(
        sub, "aero", summary="AVL aerodynamics of one design: K's, trim, surrogates",
        description="Run the XDSM's VLM block on one design: AVL (through OptVL) trims the "
                    "wing, fits the trimmed polar, finds the operating point of maximum "
                    "trimmed L/D, derives the phi-theory coefficients K_L K_D K_phi K_theta "
                    "K_psi there and fits the kriging surrogates of AVL's six coefficients "
                    "the reality emulator flies. About 25 s on 2 cores; nothing is written. "
                    "Angles are printed in degrees, as the paper's table.",
        examples=("daimyo aero --design baseline",
                  "daimyo aero --design design1 --json --n-doe 60 --validation 0"),
        failure="AVL could not analyse or trim the design")
    add_design_option(p)
    add_problem_option(p)
    add_json_option(p)
    p.add_argument("--validation", type=int, default=50, metavar="N",
                   help="fresh AVL states for the surrogates' validation error (default 50)")
    p.add_argument("--n-doe", type=int, default=100, metavar="N",
                   help="flight states of the surrogate DoE (default 100, the paper's)")
    p.add_argument("--airfoil", default=None, metavar="FILE",
                   help="airfoil coordinate file, Selig format (default: packaged MH45)")
    p.add_argument("--surrogate", choices=("gpx", "krg"), default="gpx",
                   help="SMT kriging model: gpx or krg (default gpx)")
    p.add_argument("--seed", type=int, default=0, help="seed of the DoE (default 0)")
    p.set_defaults(run=run)


def result_json(res) -> dict:
    """Build the ``--json`` object: DESIGN.md keys (angles in deg) plus ``surrogates``."""
    out = {}
    for n in SCALAR_OUTPUTS:
        v = float(getattr(res, n))
        out[n] = math.degrees(v) if n in _DEGREES else v
    surr = res.surrogates
    out["surrogates"] = {
        name: {"n_train": int(surr.n_train),
               "validation_error": float(surr.validation_error[i])}
        for i, name in enumerate(AVL_COEFFICIENTS)
    }
    return out


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    problem = problem_of(args)
    design = load_design(args.design, variables=problem.variable_map)
    if args.validation < 0:
        raise BadInputError(f"--validation must be >= 0, got {args.validation}")
    if args.n_doe < 10:
        raise BadInputError(f"--n-doe must be >= 10, got {args.n_doe}")
    if args.airfoil is not None:
        load_airfoil(args.airfoil)  # BadInputError before any work
    options = AeroOptions(airfoil_file=args.airfoil or problem.airfoil_file, n_doe=args.n_doe,
                          n_validation=args.validation, surrogate=args.surrogate,
                          seed=args.seed, max_trim_deflection=problem.limits.elevon)
    try:
        optvl_paths()  # OptVL and its libraries there, before any work
    except AVLEnvironmentError as exc:
        sys.stderr.write(f"error: aero: AVL cannot run in this environment: {exc}\n")
        return 2
    progress(f"aero: AVL analysis of {args.design} ({options.paneling.n_vortices} vortices, "
             f"{options.n_doe} DoE states, {options.n_validation} validation states)")
    try:
        res = aero_analysis(design, options, mass_model=problem.mass_model, mass=problem.mass,
                            variables=problem.variable_map)
    except AVLEnvironmentFailure as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    except om.AnalysisError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 1
    data = result_json(res)
    if args.json:
        print_json(data)
        return 0
    rows = []
    for n in SCALAR_OUTPUTS:
        units = "deg" if n in _DEGREES else (SCALAR_META[n][0] or "-")
        rows.append((n, data[n], units))
    print_table(rows, title=f"aerodynamics of {args.design} (AVL, {res.details['n_vortices']} "
                            "vortices)")
    d = res.details
    print_table([
        ("K_phi (Tal: f_con CL_alpha)", d.get("K_phi_tal", float("nan")), "kg"),
        ("K_theta (Tal: f_con CL_alpha)", d.get("K_theta_tal", float("nan")), "kg"),
        ("K_psi (body axes at alpha*)", d["K_psi_body"], "kg"),
        ("static margin", d["static_margin"], "-"),
        ("L/D at the operating point", d["L_over_D_star"], "-"),
    ], title="for comparison")
    print_table([(f"{n} validation error", data["surrogates"][n]["validation_error"], "-")
                 for n in AVL_COEFFICIENTS],
                title=f"surrogates ({res.surrogates.n_train} training states each)")
    print_table([(k, v, "s") for k, v in d["timings"].items()], title="timings")
    return 0
