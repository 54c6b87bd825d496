"""Help texts and messages of the command line: descriptions, examples, exit codes, choices.

Issue 15: every subcommand has a one-line description and an epilog with an example;
every list of choices in help and in error messages is complete; the exit codes (0 ok,
1 a run or flight failed, 2 bad input) are in each ``--help``; no placeholder text.
"""
import argparse
import re
import shlex

import pytest

from daimyo_mdao.cli import build_parser, main
from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.budget import BUDGET_NAMES, Budget

PARSER = build_parser()
SUBPARSERS = next(a for a in PARSER._actions if isinstance(a, argparse._SubParsersAction))
COMMANDS = sorted(SUBPARSERS.choices)
#: The one-line summaries ``daimyo --help`` lists, by command.
SUMMARIES = {a.dest: a.help for a in SUBPARSERS._choices_actions}
#: Subcommands that take ``--budget``.
BUDGETED = ("run", "ablation", "study", "fly", "trajectory")
PLACEHOLDERS = ("NAME.tex", "NAME.pdf", "TODO", "FIXME", "XXX", "<placeholder>", "lorem")


def _help(command: str) -> str:
    return SUBPARSERS.choices[command].format_help()


def test_every_documented_subcommand_is_there():
    for name in ("geometry", "aero", "xdsm", "n2", "trajectory", "run", "report", "fly",
                 "ablation", "study", "problem"):
        assert name in COMMANDS


@pytest.mark.parametrize("command", COMMANDS)
def test_subcommand_has_a_one_line_summary_and_a_description(command):
    summary = SUMMARIES.get(command)
    assert summary and "\n" not in summary and len(summary) <= 90, summary
    description = SUBPARSERS.choices[command].description
    assert description and len(description.split()) >= 8, description


@pytest.mark.parametrize("command", COMMANDS)
def test_epilog_has_examples_and_every_exit_code(command):
    epilog = SUBPARSERS.choices[command].epilog or ""
    assert "Example" in epilog
    flat = " ".join(epilog.split())
    assert "exit status: 0 " in flat
    assert "2 bad input" in flat
    assert " 1 " in flat  # what status 1 means, or that it does not occur
    assert epilog.strip() in _help(command).strip()


@pytest.mark.parametrize("command", COMMANDS)
def test_examples_are_valid_command_lines(command):
    epilog = SUBPARSERS.choices[command].epilog or ""
    lines = [ln.strip() for ln in epilog.splitlines() if ln.startswith("  ")]
    examples = [ln for ln in lines if "daimyo " in ln]
    assert examples
    for line in examples:
        words = shlex.split(line)
        start = next(i for i, w in enumerate(words) if w.endswith("daimyo"))
        args = PARSER.parse_args(words[start + 1:])  # SystemExit(2) on a bad example
        assert args.command in COMMANDS


@pytest.mark.parametrize("command", COMMANDS)
def test_no_placeholder_text(command):
    text = _help(command)
    for word in PLACEHOLDERS:
        assert word not in text, (command, word)


def test_top_level_help_lists_every_command_and_the_exit_codes():
    text = PARSER.format_help()
    for command in COMMANDS:
        assert command in text
    flat = " ".join(text.split())
    assert "0 ok, 1 a run, a flight or an analysis failed, 2 bad input" in flat
    assert "Example" in flat


@pytest.mark.parametrize("command", BUDGETED)
def test_budget_help_lists_every_named_budget(command):
    text = _help(command)
    assert "tiny|quick|paper|problem|FILE" in text
    for name in BUDGET_NAMES:
        assert name in text


@pytest.mark.parametrize("command", ["run", "ablation", "study", "fly", "trajectory"])
def test_unknown_budget_message_lists_every_choice(command, capsys, tmp_path):
    argv = {"run": ["run", "--out", str(tmp_path / "o")],
            "ablation": ["ablation", "--study", "static", "--out", str(tmp_path / "o")],
            "study": ["study", "--var", "y_tip", "--levels", "3", "--out", str(tmp_path / "o")],
            "fly": ["fly"], "trajectory": ["trajectory"]}[command]
    assert main([*argv, "--budget", "tinyy"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: unknown budget 'tinyy'")
    for name in (*BUDGET_NAMES, "problem", "TOML file"):
        assert name in err
    assert not (tmp_path / "o").exists()


def test_budget_named_lists_the_named_budgets():
    with pytest.raises(BadInputError) as exc:
        Budget.named("tinyy")
    for name in BUDGET_NAMES:
        assert name in str(exc.value)
    assert BUDGET_NAMES == ("tiny", "quick", "paper")


def test_budget_docstring_and_readme_agree_on_the_quick_budget():
    import pathlib

    import daimyo_mdao.problems.budget as budget_module

    readme = (pathlib.Path(__file__).resolve().parents[2] / "README.md").read_text()
    doc = " ".join(budget_module.__doc__.split())
    flat = " ".join(readme.split())
    assert "about 5 to 7 minutes on a 2-core machine with two MPI processes" in doc
    assert "about 13 minutes serially (measured before the controller's compiled loop)" in doc
    assert "20 BO iterations of 4 proposals: 90 evaluations" in doc
    assert ("`quick` (default of `make run`: about 5 to 7 minutes on 2 cores with "
            "`--ranks 2`; about 13 minutes serially, measured before the controller's "
            "compiled loop; 90 evaluations)") in flat
    assert "a few minutes on 2 cores" not in " ".join(readme.split())


def test_study_help_lists_the_design_variables():
    text = " ".join(_help("study").split())
    for name in DESIGN_VARIABLE_NAMES:
        assert name in text


def test_study_unknown_variable_lists_the_design_variables(capsys):
    assert main(["study", "--var", "y_tipp", "--levels", "3"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and all(n in err for n in DESIGN_VARIABLE_NAMES)


def test_fly_unknown_gain_set_lists_the_choices(capsys):
    assert main(["fly", "--gains", "tunned"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'tunned'" in err
    for word in ("tuned", "paper", "baseline", "design1", "JSON file"):
        assert word in err


def test_choices_are_spelled_out_in_the_help():
    assert "no-emulator or static" in " ".join(_help("ablation").split())
    assert "fullfact or lhs" in " ".join(_help("study").split())
    assert "gpx or krg" in " ".join(_help("aero").split())
    text = " ".join(_help("trajectory").split())
    assert all(m in text for m in ("cruise", "turn", "takeoff", "landing", "all"))


def test_xdsm_names_the_files_it_writes(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("shutil.which", lambda name, *a, **k: None)  # as without LaTeX
    assert main(["xdsm", "--out", str(tmp_path / "x")]) == 0
    cap = capsys.readouterr()
    assert not re.search(r"\bNAME\b", cap.err + _help("xdsm"))
    assert "compile daimyo_xdsm.tex in" in cap.err
    assert (tmp_path / "x" / "daimyo_xdsm.tex").is_file()


def test_xdsm_bad_base_name_is_bad_input(tmp_path, capsys):
    assert main(["xdsm", "--out", str(tmp_path / "x"), "--name", "a b"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: --name 'a b'")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("argv, known", [
    (["geometry", "--design", "design_misspelt_variable.json"], DESIGN_VARIABLE_NAMES),
    (["fly", "--gains", "gains_unknown.json"], ("kq_p", "kq_d", "kq_i", "kp_p", "kp_d", "kp_i")),
    (["run", "--budget", "budget_unknown_key.toml"], ("n_initial", "max_iterations",
                                                      "trajectory_nodes")),
])
def test_unknown_names_in_files_are_listed_with_the_known_ones(argv, known, capsys, tmp_path):
    from pathlib import Path

    corpus = Path(__file__).resolve().parents[1] / "bad_inputs"
    argv = [a if not a.endswith((".json", ".toml")) else str(corpus / a) for a in argv]
    if argv[0] == "run":
        argv += ["--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: unknown")
    assert all(name in err for name in known)
