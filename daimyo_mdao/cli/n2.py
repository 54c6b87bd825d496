"""``daimyo n2``: OpenMDAO's N2 diagram (HTML) of the assembled DAIMYO model."""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

from daimyo_mdao.cli.common import (
    add_json_option,
    add_problem_option,
    add_subcommand,
    print_json,
    problem_of,
    progress,
    writable_dir,
)

#: Module whose ``build_problem()`` assembles the outer model.
PROBLEM_MODULE = "daimyo_mdao.problems.daimyo_tailsitter"


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = add_subcommand(
        sub, "n2", summary="write OpenMDAO's N2 diagram of the assembled model (HTML)",
        description="Assemble the DAIMYO problem (build_problem, then setup; nothing is run) "
                    "and write OpenMDAO's N2 viewer of the outer model as one HTML file. "
                    "The same as 'openmdao n2 problems/daimyo_tailsitter.py'.",
        examples=("daimyo n2 --out n2.html",
                  "daimyo n2 --out my_drone_n2.html --problem my_drone.toml"),
        failure="the assembled problem is missing from this installation")
    p.add_argument("--out", default="n2.html", metavar="FILE",
                   help="output HTML file (default: n2.html)")
    add_problem_option(p)
    add_json_option(p)
    p.set_defaults(run=run)


def _build_problem():
    """Import ``build_problem`` lazily; ``None`` if the problem module is not there."""
    try:
        module = importlib.import_module(PROBLEM_MODULE)
    except ModuleNotFoundError as exc:
        if exc.name in (PROBLEM_MODULE, PROBLEM_MODULE.rsplit(".", 1)[0]):
            return None
        raise
    return getattr(module, "build_problem", None)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    import openmdao.api as om

    problem = problem_of(args)
    out = Path(args.out)
    if out.suffix.lower() not in (".html", ".htm"):
        out = out.with_name(out.name + ".html")
    writable_dir(out.parent if str(out.parent) else ".")
    build_problem = _build_problem()
    if build_problem is None:
        progress(f"error: the assembled problem is not available: {PROBLEM_MODULE} with "
                 "build_problem() is missing from this installation")
        return 1
    progress("assembling the problem (setup only, nothing is run) ...")
    prob = build_problem(problem=problem)
    prob.setup()
    om.n2(prob, outfile=str(out), show_browser=False, display_in_notebook=False)
    if args.json:
        print_json({"file": str(out)})
    else:
        print(out)
    return 0
