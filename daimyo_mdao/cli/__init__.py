"""The ``daimyo`` command line: one subcommand module per block or job.

Each module in :data:`SUBCOMMANDS` exposes ``add_parser(subparsers)`` and
``run(args) -> int``. Bad input raises :class:`~daimyo_mdao.errors.BadInputError`,
which :func:`main` turns into one line ``error: ...`` on stderr and exit 2
(DESIGN.md contract); nothing is written in that case.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from daimyo_mdao import __version__
from daimyo_mdao.errors import BadInputError

#: Subcommand modules of this package, in the order ``--help`` lists them.
SUBCOMMANDS: tuple[str, ...] = (
    "geometry",
    "aero",
    "xdsm",
    "n2",
    "trajectory",
    "run",
    "fly",
    "ablation",
    "study",
    "problem",
)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors follow the one-line ``error:`` contract."""

    def error(self, message: str):  # noqa: D102
        sys.stderr.write(f"error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every available subcommand."""
    parser = _Parser(
        prog="daimyo",
        description="DAIMYO first-time-right dynamic design of a tail-sitter on OpenMDAO.",
        epilog="Run 'daimyo COMMAND --help' for a command's options and examples; "
               "'make docs' builds the documentation (docs/). Example: daimyo aero --design "
               "baseline. Exit status of every command: 0 ok, 1 a run, a flight or an "
               "analysis failed, 2 bad input (one 'error: ...' line on stderr, nothing "
               "written).",
    )
    parser.add_argument("--version", action="version", version=f"daimyo-mdao {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in SUBCOMMANDS:
        mod = importlib.import_module(f"daimyo_mdao.cli.{name}")
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 on bad input, 1 on a failed analysis.
    """
    # OpenMDAO loads its report plugins at the first Problem; dymos' plugin touches the
    # deprecated om.INF_BOUND, which would print a warning line on every command's stderr
    # (after build_parser: importing OpenMDAO installs its own warning filters in front)
    parser = build_parser()
    warnings.filterwarnings("ignore", message="The INF_BOUND sentinel")
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        status = args.run(args)
    except BadInputError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted\n")
        return 130
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
