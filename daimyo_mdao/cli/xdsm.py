"""``daimyo xdsm``: the DAIMYO XDSM of the tail-sitter (LaTeX always, PDF with pdflatex)."""

from __future__ import annotations

import argparse

from daimyo_mdao.cli.common import (
    add_json_option,
    add_problem_option,
    print_json,
    problem_of,
    progress,
    writable_dir,
)
from daimyo_mdao.problems.tailsitter_architecture import architecture_for
from daimyo_mdao.xdsm import write_xdsm


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "xdsm", help="write the XDSM diagram of the architecture (.tex, and .pdf with LaTeX)",
        description="Write the DAIMYO XDSM (the blocks and data flows the model is built "
                    "from) as NAME.tex/NAME.tikz with its styles, and NAME.pdf when pdflatex "
                    "is on PATH.",
    )
    p.add_argument("--out", default="xdsm", metavar="DIR", help="output folder (default: xdsm)")
    p.add_argument("--name", default="daimyo_xdsm", help="base file name (default: daimyo_xdsm)")
    p.add_argument("--no-pdf", action="store_true", help="do not compile the PDF")
    add_problem_option(p)
    add_json_option(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    arch = architecture_for(problem_of(args).mission_names)
    out = writable_dir(args.out)
    files = write_xdsm(arch, out, name=args.name,
                       build=False if args.no_pdf else None)
    if files.pdf is None and not args.no_pdf:
        progress("pdflatex not found on PATH: wrote the LaTeX sources only "
                 f"(compile {files.tex.name} in {files.tex.parent} once LaTeX is installed)")
    paths = [str(p) for p in files.paths()]
    if args.json:
        print_json({"files": paths, "tex": str(files.tex),
                    "pdf": None if files.pdf is None else str(files.pdf),
                    "blocks": list(arch.block_names)})
        return 0
    for path in paths:
        print(path)
    return 0
