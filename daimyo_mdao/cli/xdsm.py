"""``daimyo xdsm``: the DAIMYO XDSM of the tail-sitter (LaTeX always, PDF with pdflatex)."""

from __future__ import annotations

import argparse
import re
import sys

from daimyo_mdao.cli.common import (
    add_json_option,
    add_problem_option,
    add_subcommand,
    print_json,
    problem_of,
    progress,
    writable_dir,
)
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.tailsitter_architecture import architecture_for
from daimyo_mdao.xdsm import write_xdsm

#: Base names ``write_xdsm`` accepts.
_BASENAME = re.compile(r"[A-Za-z0-9_.-]+")


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = add_subcommand(
        sub, "xdsm",
        summary="write the XDSM diagram of the architecture (.tex, and .pdf with LaTeX)",
        description="Write the DAIMYO XDSM (the blocks and data flows the outer model is "
                    "built from) into the output folder: daimyo_xdsm.tex (a standalone "
                    "LaTeX document), daimyo_xdsm.tikz (the picture) and diagram_styles.tex, "
                    "and daimyo_xdsm.pdf when pdflatex is on PATH (--name changes the base "
                    "name). With --problem, the problem's missions get one pair of BC and "
                    "OCP blocks each.",
        examples=("daimyo xdsm --out xdsm",
                  "daimyo xdsm --out my_xdsm --name my_drone --problem my_drone.toml --no-pdf"),
        failure="pdflatex failed to compile the PDF")
    p.add_argument("--out", default="xdsm", metavar="DIR", help="output folder (default: xdsm)")
    p.add_argument("--name", default="daimyo_xdsm", metavar="BASENAME",
                   help="base name of the files: letters, digits, '_', '.', '-' (default: "
                        "daimyo_xdsm)")
    p.add_argument("--no-pdf", action="store_true", help="do not compile the PDF")
    add_problem_option(p)
    add_json_option(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    if not _BASENAME.fullmatch(args.name):
        raise BadInputError(f"--name {args.name!r} must be letters, digits, '_', '.', '-' "
                            "(e.g. daimyo_xdsm)")
    arch = architecture_for(problem_of(args).mission_names)
    out = writable_dir(args.out)
    try:
        files = write_xdsm(arch, out, name=args.name,
                           build=False if args.no_pdf else None)
    except RuntimeError as exc:  # pdflatex ran and failed; the sources are written
        sys.stderr.write(f"error: {exc}\n")
        return 1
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
