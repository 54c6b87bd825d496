"""Helpers shared by the subcommands: common options, JSON output, tables."""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
from pathlib import Path
from typing import Any, Iterable, Sequence

from daimyo_mdao.errors import BadInputError
from daimyo_mdao.jsonio import to_jsonable

#: Names a ``--budget`` takes besides a TOML file (``problem``: the problem file's own).
BUDGET_CHOICES: tuple[str, ...] = ("tiny", "quick", "paper", "problem")
#: ``--budget`` metavar, every choice listed.
BUDGET_METAVAR = "|".join(BUDGET_CHOICES) + "|FILE"
#: Help width of descriptions and epilogs (argparse's own text wraps to the terminal).
_WIDTH = 88


def _fill(text: str) -> str:
    return "\n\n".join(textwrap.fill(" ".join(par.split()), _WIDTH, break_on_hyphens=False,
                                      break_long_words=False)
                        for par in text.strip().split("\n\n"))


def exit_status_text(failure: str | None, ok: str = "ok") -> str:
    """Return the ``exit status:`` paragraph of a subcommand's help.

    Parameters
    ----------
    failure : str or None
        What exit status 1 means for the subcommand (e.g. ``"a flight failed"``);
        ``None`` where the subcommand has no such outcome.
    ok : str
        What exit status 0 means.
    """
    bad = "2 bad input (one 'error: ...' line on stderr, nothing written)"
    if failure is None:
        return (f"exit status: 0 {ok}, {bad}; 1 (a run, flight or analysis failed) does "
                "not occur here")
    return f"exit status: 0 {ok}, 1 {failure}, {bad}"


def add_subcommand(sub: argparse._SubParsersAction, name: str, *, summary: str,
                   description: str, examples: Sequence[str],
                   failure: str | None, ok: str = "ok") -> argparse.ArgumentParser:
    """Add a subcommand parser with the help every subcommand carries.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``daimyo`` subparsers.
    name : str
        Subcommand name.
    summary : str
        One line for ``daimyo --help``.
    description : str
        What the subcommand does (paragraphs separated by blank lines).
    examples : sequence of str
        Command lines shown under ``Examples:`` in the epilog (at least one).
    failure : str or None
        What exit status 1 means (see :func:`exit_status_text`).
    ok : str
        What exit status 0 means (default ``"ok"``).

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser.
    """
    if not examples:
        raise ValueError(f"subcommand {name!r} needs an example")
    head = "Example:" if len(examples) == 1 else "Examples:"
    epilog = "\n".join([head, *(f"  {e}" for e in examples), "",
                        _fill(exit_status_text(failure, ok))])
    return sub.add_parser(name, help=summary, description=_fill(description),
                          epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter)


def add_design_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--design NAME|FILE`` (default ``baseline``)."""
    parser.add_argument(
        "--design", default="baseline", metavar="NAME|FILE",
        help="design preset (baseline, design1) or JSON file of the 12 design variables",
    )


def add_json_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--json``: exactly one JSON object on stdout and nothing else there."""
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def print_json(obj: Any) -> None:
    """Print one JSON object on stdout."""
    sys.stdout.write(json.dumps(to_jsonable(obj), indent=1) + "\n")
    sys.stdout.flush()


def print_table(rows: Iterable[tuple[str, Any, str]], title: str | None = None) -> None:
    """Print ``name value unit`` rows as an aligned table on stdout."""
    rows = list(rows)
    if title:
        print(title)
    width = max((len(r[0]) for r in rows), default=4)
    for name, value, unit in rows:
        if isinstance(value, float):
            text = f"{value: .6g}"
        else:
            text = str(value)
        print(f"  {name:<{width}}  {text:>14}  {unit}")


def writable_dir(path: str | Path) -> Path:
    """Create ``path`` if needed and check that it is a writable folder."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise BadInputError(f"{str(p)!r} exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / ".daimyo_write_probe"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise BadInputError(f"cannot write to folder {str(p)!r}: {exc.strerror}") from None
    return p


def progress(message: str) -> None:
    """Write one progress line on stderr."""
    sys.stderr.write(message + "\n")
    sys.stderr.flush()


def add_problem_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--problem FILE``: a problem file (``daimyo problem --write FILE``)."""
    parser.add_argument("--problem", default=None, metavar="FILE",
                        help="problem file of your own vehicle and missions (TOML; "
                             "'daimyo problem --write FILE' writes the paper's to start "
                             "from); default: the paper's tail-sitter")


#: Help of ``--prop-wash on|off`` (``daimyo fly``, ``daimyo run``).
PROP_WASH_HELP = ("model the propellers' slipstream over the elevons (on) or not (off, the "
                  "paper's model); default: the problem file's [vehicle] prop_wash (off)")


#: Help of ``--stall on|off`` (``daimyo fly``, ``daimyo run``).
STALL_HELP = ("the stall model (on): leading-edge suction below the stall in the "
              "low-fidelity model, none beyond it in the emulator, and a landing that may "
              "climb to 40 m; off: the paper's models; default: the problem file's "
              "[vehicle] stall (off)")


def problem_of(args: argparse.Namespace) -> Any:
    """Return the problem of ``--problem`` (the paper's without it); bad files are bad input.

    A ``--prop-wash on|off`` of the command sets the problem's prop-wash switch, a
    ``--stall on|off`` its stall model (:meth:`ProblemSpec.with_stall`).
    """
    from daimyo_mdao.problems.problem_file import load_problem
    from daimyo_mdao.problems.problem_spec import ProblemSpec

    path = getattr(args, "problem", None)
    problem = ProblemSpec.paper() if path is None else load_problem(path)
    switch = getattr(args, "prop_wash", None)
    problem = problem if switch is None else problem.with_prop_wash(switch == "on")
    stall = getattr(args, "stall", None)
    return problem if stall is None else problem.with_stall(stall == "on")


def budget_of(spec: str, problem: Any) -> Any:
    """Return the budget ``spec`` names (``problem`` for the problem file's own)."""
    from daimyo_mdao.problems.budget import BUDGET_NAMES, Budget

    if spec == "problem":
        return problem.budget
    if spec not in BUDGET_NAMES and Path(spec).suffix.lower() != ".toml" \
            and not Path(spec).exists():
        raise BadInputError(f"unknown budget {spec!r}; choose {', '.join(BUDGET_NAMES)}, "
                            "problem (the problem file's [budget]) or a TOML file of "
                            "Budget fields")
    return Budget.named(spec)
