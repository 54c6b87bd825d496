"""Regenerate the DAIMYO XDSM of the tail-sitter in this folder.

Writes ``daimyo_xdsm.tex`` / ``daimyo_xdsm.tikz`` / ``diagram_styles.tex`` (always)
and ``daimyo_xdsm.pdf`` (when ``pdflatex`` is on ``PATH``) from
:data:`daimyo_mdao.problems.tailsitter_architecture.TAILSITTER_ARCHITECTURE`, the
description the outer model is built from. Run ``python xdsm/make_xdsm.py``
(or ``daimyo xdsm --out DIR`` for another folder).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from daimyo_mdao.problems.tailsitter_architecture import TAILSITTER_ARCHITECTURE
from daimyo_mdao.xdsm import write_xdsm

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE, help="output folder (default: xdsm/)")
    parser.add_argument("--no-pdf", action="store_true", help="write only the LaTeX sources")
    args = parser.parse_args(argv)
    files = write_xdsm(TAILSITTER_ARCHITECTURE, args.out, name="daimyo_xdsm",
                       build=False if args.no_pdf else None)
    for path in files.paths():
        print(path)
    if files.pdf is None and not args.no_pdf:
        sys.stderr.write("pdflatex not found: wrote the LaTeX sources only\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
