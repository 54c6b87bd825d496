"""The bad-input contract of every command, over the corpus in ``tests/bad_inputs/``.

Each bad input must give exit status 2, exactly one line ``error: ...`` on
stderr, nothing on stdout, and write nothing: the tree under the test's
folder (the working directory, the output folders, an existing run folder) is
compared, file by file and byte by byte, before and after. Bad input must also
be refused before any expensive work: while a case runs, setting up or running
an OpenMDAO problem and calling the AVL worker raise :class:`ExpensiveWork`.

Most cases call :func:`daimyo_mdao.cli.main` in-process (fast); a few run the
real ``python -m daimyo_mdao.cli`` in a subprocess, where warnings or progress
printed on stderr would show.
"""

import hashlib
import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import openmdao.api as om
import pytest

from daimyo_mdao.cli import SUBCOMMANDS, main
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
from daimyo_mdao.drivers import DaimyoBODriver
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.workers import PersistentWorker

CORPUS = Path(__file__).resolve().parents[1] / "bad_inputs"


class ExpensiveWork(BaseException):
    """Raised when a command starts real work on bad input (BaseException: nobody catches it)."""


def _corpus(prefix):
    files = sorted(p.name for p in CORPUS.glob(f"{prefix}_*"))
    assert files, f"no {prefix}_* files in {CORPUS}"
    return files



#: Commands that write a run folder, with the options that make them start.
RUN_COMMANDS = {
    "run": ["run"],
    "ablation-no-emulator": ["ablation", "--study", "no-emulator"],
    "ablation-static": ["ablation", "--study", "static"],
    "study": ["study", "--var", "c_tip", "--levels", "2"],
}
def _run_command(key):
    """``pytest.param`` of a run-folder command, marked where the folder check comes late.

    ``run`` gets a cheap stand-in problem (see :func:`allow_cheap_run_setup`), so that its
    run-folder checks are tested now; the others are xfail until the fix.
    """
    return pytest.param(RUN_COMMANDS[key], id=key)


_REAL_SETUP, _REAL_FINAL_SETUP = om.Problem.setup, om.Problem.final_setup


def _stand_in_problem(budget, seed, **_kwargs):
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("c", om.ExecComp("y = x**2"), promotes=["*"])
    prob.model.add_design_var("x", lower=-1.0, upper=1.0)
    prob.model.add_objective("y")
    prob.driver = DaimyoBODriver(n_initial=2, max_iterations=0, seed=seed)
    return prob


def allow_cheap_run_setup(monkeypatch):
    """Let ``daimyo run`` set up a trivial stand-in problem (it sets up before it checks
    the folder); running it, or any AVL call, is still forbidden."""
    from daimyo_mdao.problems import daimyo_tailsitter

    monkeypatch.setattr(daimyo_tailsitter, "build_problem", _stand_in_problem)
    monkeypatch.setattr(om.Problem, "setup", _REAL_SETUP)
    monkeypatch.setattr(om.Problem, "final_setup", _REAL_FINAL_SETUP)


def tree(root: Path) -> dict[str, str]:
    """Every folder and file under ``root`` with a digest of its bytes."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        rel = os.path.relpath(dirpath, root)
        out[rel + "/"] = "dir"
        for f in filenames:
            p = Path(dirpath) / f
            out[os.path.join(rel, f)] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@pytest.fixture()
def run_guard(guard, monkeypatch):
    """:func:`guard` for ``daimyo run`` run-folder cases (cheap stand-in problem)."""
    allow_cheap_run_setup(monkeypatch)
    return guard


@pytest.fixture()
def guard(monkeypatch, tmp_path):
    """Work in ``tmp_path``, forbid expensive work, return a checker of the contract."""
    monkeypatch.chdir(tmp_path)

    def expensive(*_args, **_kwargs):
        raise ExpensiveWork("a command started expensive work before refusing bad input")

    for name in ("setup", "final_setup", "run_model", "run_driver"):
        monkeypatch.setattr(om.Problem, name, expensive)
    monkeypatch.setattr(PersistentWorker, "call", expensive)
    monkeypatch.setattr(PersistentWorker, "_start", expensive)
    return tmp_path


def _invoke(argv):
    try:
        return main(argv)
    except SystemExit as exc:  # argparse usage errors
        return exc.code


def check_refused(argv, root, capfd, match=None):
    """Run ``daimyo argv`` in-process and assert the bad-input contract."""
    capfd.readouterr()
    before = tree(root)
    status = _invoke([str(a) for a in argv])
    out, err = capfd.readouterr()
    assert status == 2, (argv, status, err)
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    if match is not None:
        assert match in lines[0], lines[0]
    assert tree(root) == before, "bad input wrote or changed files"
    return lines[0]


def _recorded_cases(path, n=3):
    p = om.Problem(reports=False)
    p.model.add_subsystem("c", om.ExecComp("y = x**2"), promotes=["*"])
    p.model.add_design_var("x", lower=-1, upper=1)
    p.model.add_objective("y")
    p.driver = om.DOEDriver(om.FullFactorialGenerator(levels=n))
    p.driver.add_recorder(om.SqliteRecorder(str(path)))
    p.setup()
    p.run_driver()
    p.cleanup()


@pytest.fixture(scope="module")
def case_file(tmp_path_factory):
    """A valid recorder file (three cases), made once."""
    path = tmp_path_factory.mktemp("cases") / "cases.sql"
    _recorded_cases(path)
    return path.read_bytes()


def make_run_folder(folder: Path, case_bytes: bytes, budget="tiny", seed=0) -> Path:
    """An existing run folder as ``daimyo run --budget tiny --seed 0`` leaves it."""
    folder.mkdir(parents=True, exist_ok=True)
    meta = {"problem": "daimyo_tailsitter", "budget": Budget.named(budget).to_dict(),
            "seed": seed}
    (folder / "run.json").write_text(json.dumps(meta, indent=1, sort_keys=True))
    (folder / "cases.sql").write_bytes(case_bytes)
    (folder / "summary.json").write_text('{"n_evaluations": 3}')
    return folder


# ----------------------------------------------------------------------- budgets
@pytest.mark.parametrize("name", _corpus("budget"))
@pytest.mark.parametrize("command", list(RUN_COMMANDS.values()), ids=list(RUN_COMMANDS))
def test_bad_budget_file(name, command, guard, capfd):
    out = guard / "out"
    check_refused(command + ["--budget", CORPUS / name, "--out", out], guard, capfd,
                  match="budget")
    assert not out.exists()


#: Every command that reads ``--problem FILE``, with the options that make it start.
PROBLEM_COMMANDS = {
    **RUN_COMMANDS,
    "fly": ["fly"], "trajectory": ["trajectory"], "aero": ["aero"], "geometry": ["geometry"],
    "xdsm": ["xdsm"], "n2": ["n2"],
}


# ----------------------------------------------------------------------- problem files
@pytest.mark.parametrize("name", _corpus("problem"))
@pytest.mark.parametrize("command", list(PROBLEM_COMMANDS.values()), ids=list(PROBLEM_COMMANDS))
def test_bad_problem_file(name, command, guard, capfd):
    out = guard / "out"
    argv = command + ["--problem", CORPUS / name]
    if command[0] in ("run", "ablation", "study"):
        argv += ["--out", out]
    check_refused(argv, guard, capfd, match="problem file")
    assert not out.exists()


@pytest.mark.parametrize("name", _corpus("problem"))
def test_problem_check_refuses(name, guard, capfd):
    check_refused(["problem", "--check", CORPUS / name], guard, capfd, match="problem file")


def test_problem_write_refuses_existing_file(guard, capfd):
    (guard / "mine.toml").write_text("# mine\n")
    check_refused(["problem", "--write", guard / "mine.toml"], guard, capfd, match="exists")
    check_refused(["problem", "--write", guard / "nofolder" / "p.toml"], guard, capfd,
                  match="does not exist")


@pytest.mark.parametrize("argv, match", [
    (["run", "--budget", "quik"], "unknown budget"),
    (["run", "--budget", "missing.toml"], "cannot read budget file"),
    (["run", "--seed", "-1"], "seed"),
    (["run", "--seed", "x1"], "seed"),
    (["run", "--bogus"], "unrecognized arguments"),
    (["nonsense-command"], "invalid choice"),
])
def test_bad_run_options(argv, match, guard, capfd):
    check_refused(argv + ["--out", guard / "out"] if argv[0] == "run" else argv, guard, capfd,
                  match=match)


@pytest.mark.parametrize("argv, match", [
    (["ablation", "--study", "dynamic"], "invalid choice"),
    (["ablation", "--study", "static", "--mass-budget", "-1"], "--mass-budget"),
    (["ablation", "--study", "static", "--mass-budget", "nan"], "--mass-budget"),
    (["ablation", "--study", "static", "--mass-budget", "heavy"], "invalid float"),
    (["ablation", "--study", "no-emulator", "--mass-budget", "2"], "--study static only"),
    (["ablation", "--study", "static", "--seed", "-4"], "seed"),
    (["study", "--var", "wingspan", "--levels", "3"], "unknown design variable"),
    (["study", "--var", "c_tip", "--var2", "c_tip", "--levels", "3"], "must differ"),
    (["study", "--var", "c_tip", "--levels", "1"], "levels"),
    (["study", "--var", "c_tip", "--levels", "3", "--range", "0.2", "0.1"], "lower < upper"),
    (["study", "--var", "c_tip", "--levels", "3", "--range", "0.15", "0.15"], "lower < upper"),
    (["study", "--var", "c_tip", "--levels", "3", "--range", "nan", "0.2"], "finite"),
    (["study", "--var", "c_tip", "--levels", "3", "--range", "0.05", "0.2"], "leaves the bounds"),
    (["study", "--var", "c_tip", "--levels", "3", "--range2", "0.1", "0.2"], "needs --var2"),
    (["study", "--var", "c_tip", "--levels", "3", "--method", "sobol"], "invalid choice"),
    (["study", "--var", "c_tip", "--levels", "3", "--seed", "-1"], "seed"),
])
def test_bad_ablation_and_study_options(argv, match, guard, capfd):
    check_refused(argv + ["--budget", "tiny", "--out", guard / "out"], guard, capfd,
                  match=match)
    assert not (guard / "out").exists()


# ----------------------------------------------------------------------- designs
DESIGN_COMMANDS = [
    ["geometry"],
    ["aero"],
    ["trajectory", "--save", "traj"],
    ["fly", "--save", "flown", "--plot", "fig.png"],
]


@pytest.mark.parametrize("name", _corpus("design"))
@pytest.mark.parametrize("command", DESIGN_COMMANDS, ids=lambda c: c[0])
def test_bad_design_file(name, command, guard, capfd):
    check_refused(command + ["--design", CORPUS / name], guard, capfd, match="design")


@pytest.mark.parametrize("command", DESIGN_COMMANDS, ids=lambda c: c[0])
def test_unknown_design_preset(command, guard, capfd):
    check_refused(command + ["--design", "baseline2"], guard, capfd,
                  match="unknown design preset")


def test_nan_design_message_names_the_variable(guard, capfd):
    line = check_refused(["geometry", "--design", CORPUS / "design_nan.json"], guard, capfd)
    assert "c_tip" in line


# ------------------------------------------------------- gains, LF coefficients, airfoil
@pytest.mark.parametrize("name", _corpus("gains"))
def test_bad_gains_file(name, guard, capfd):
    check_refused(["fly", "--gains", CORPUS / name, "--save", "flown"], guard, capfd,
                  match="gain")


@pytest.mark.parametrize("name", _corpus("lf"))
def test_bad_lf_coefficient_file(name, guard, capfd):
    check_refused(["trajectory", "--lf-coefficients", CORPUS / name, "--save", "traj"], guard,
                  capfd, match="coefficient")


@pytest.mark.parametrize("name", _corpus("airfoil"))
def test_bad_airfoil_file(name, guard, capfd):
    check_refused(["aero", "--airfoil", CORPUS / name], guard, capfd, match="airfoil")


@pytest.mark.parametrize("argv, match", [
    (["aero", "--n-doe", "5"], "--n-doe"),
    (["aero", "--validation", "-1"], "--validation"),
    (["aero", "--surrogate", "rbf"], "invalid choice"),
    (["geometry", "--mass-model", "exact"], "invalid choice"),
    (["fly", "--samples", "0", "--save", "flown"], "--samples"),
    (["fly", "--tune", "--tune-initial", "-2"], "--tune-initial"),
    (["trajectory", "--mission", "hover"], "invalid choice"),
])
def test_bad_numeric_and_choice_options(argv, match, guard, capfd):
    check_refused(argv, guard, capfd, match=match)


# ------------------------------------------------------------ output folders and runs
@pytest.fixture()
def a_file(guard):
    f = guard / "a_file"
    f.write_text("not a folder\n")
    return f


@pytest.mark.parametrize("where", ["file", "below_file", "proc"])
@pytest.mark.parametrize("command", [
    *(pytest.param(c.values[0] + ["--budget", "tiny", "--out"], id=c.id, marks=c.marks)
      for c in map(_run_command, RUN_COMMANDS)),
    ["trajectory", "--lf-coefficients", "LF", "--save"],
    ["fly", "--save"],
    ["xdsm", "--no-pdf", "--out"],
    ["n2", "--out"],
], ids=lambda c: c[0])
def test_output_folder_not_writable(command, where, guard, a_file, capfd, monkeypatch):
    if command[0] == "run":
        allow_cheap_run_setup(monkeypatch)
    # root ignores permission bits: use a file, a path below a file and /proc instead
    target = {"file": a_file, "below_file": a_file / "sub" / "dir",
              "proc": Path("/proc/daimyo-bad-input-test")}[where]
    if command[0] == "n2":
        target = target / "n2.html" if where != "file" else a_file / "n2.html"
    lf = guard / "lf.json"
    lf.write_text(json.dumps(LFCoefficients.from_paper("baseline").to_dict()))
    argv = [lf if a == "LF" else a for a in command] + [target]
    check_refused(argv, guard, capfd)
    assert not Path("/proc/daimyo-bad-input-test").exists()


@pytest.mark.parametrize("command", [["trajectory"], ["fly"]], ids=lambda c: c[0])
def test_save_folder_not_created_when_plot_path_is_bad(command, guard, a_file, capfd):
    check_refused(command + ["--save", guard / "new_folder", "--plot", a_file / "fig.png"],
                  guard, capfd, match="--plot")


@pytest.mark.parametrize("command", [_run_command(k) for k in RUN_COMMANDS])
def test_folder_holding_another_run_is_untouched(command, guard, case_file, capfd, monkeypatch):
    if command[0] == "run":
        allow_cheap_run_setup(monkeypatch)
    run = make_run_folder(guard / "run", case_file)
    check_refused(command + ["--budget", "tiny", "--out", run], guard, capfd,
                  match="holds another run")
    # a folder with only the recorder file of another run counts as well
    (run / "run.json").unlink()
    check_refused(command + ["--budget", "tiny", "--out", run], guard, capfd,
                  match="holds another run")


@pytest.mark.parametrize("argv, match", [
    (["--budget", "tiny", "--seed", "1"], "different seed"),
    (["--budget", "quick"], "different budget"),
    (["--budget", "tiny", "--seed", "1", "--budget", "paper"], "different budget, seed"),
])
def test_mismatched_resume_is_refused(argv, match, run_guard, case_file, capfd):
    run = make_run_folder(run_guard / "run", case_file)
    check_refused(["run", "--out", run, "--resume"] + argv, run_guard, capfd, match=match)


@pytest.mark.parametrize("command", [_run_command(k) for k in RUN_COMMANDS
                                     if k.startswith("ablation")])
def test_resume_of_another_problem_is_refused(command, guard, case_file, capfd):
    run = make_run_folder(guard / "run", case_file)        # a `daimyo run` folder
    line = check_refused(command + ["--budget", "tiny", "--out", run, "--resume"], guard,
                         capfd, match="was started with different")
    assert "problem" in line


def test_resume_of_a_changed_budget_file_is_refused(run_guard, case_file, capfd):
    guard = run_guard
    budget = guard / "small.toml"
    budget.write_text("n_initial = 3\nmax_iterations = 1\n")
    run = guard / "run"
    make_run_folder(run, case_file)
    meta = json.loads((run / "run.json").read_text())
    meta["budget"] = Budget.from_toml(budget).to_dict()
    (run / "run.json").write_text(json.dumps(meta))
    budget.write_text("n_initial = 3\nmax_iterations = 2\n")     # edited after the kill
    check_refused(["run", "--budget", budget, "--out", run, "--resume"], guard, capfd,
                  match="different budget")


def test_resume_without_a_run_is_refused(run_guard, capfd):
    guard = run_guard
    (guard / "empty").mkdir()
    check_refused(["run", "--budget", "tiny", "--out", guard / "empty", "--resume"], guard,
                  capfd, match="holds no run")
    check_refused(["run", "--budget", "tiny", "--out", guard / "missing", "--resume"], guard,
                  capfd, match="holds no run")


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty", "not_a_recorder",
                                    "bad_run_json"])
def test_resume_of_a_corrupt_run_is_refused_and_untouched(damage, run_guard, case_file,
                                                           capfd):
    guard = run_guard
    run = make_run_folder(guard / "run", case_file)
    cases = run / "cases.sql"
    if damage == "truncated":                      # half written
        cases.write_bytes(case_file[: len(case_file) // 2])
    elif damage == "garbage":
        cases.write_bytes(b"\x00garbage" * 512)
    elif damage == "empty":
        cases.write_bytes(b"")
    elif damage == "not_a_recorder":
        cases.unlink()
        con = sqlite3.connect(cases)
        con.execute("CREATE TABLE other(a)")
        con.commit()
        con.close()
    else:
        (run / "run.json").write_text('{"problem": "daimyo_tailsitter", ')
    match = "unreadable" if damage == "bad_run_json" else "cannot resume"
    line = check_refused(["run", "--budget", "tiny", "--out", run, "--resume"], guard, capfd,
                         match=match)
    if damage != "bad_run_json":
        assert "untouched" in line


@pytest.mark.parametrize("command", [pytest.param(c, id=k) for k, c in RUN_COMMANDS.items()])
def test_run_folder_is_checked_before_any_setup(command, guard, case_file, capfd):
    # the real problems: a folder holding another run is refused before building them
    run = make_run_folder(guard / "run", case_file)
    check_refused(command + ["--budget", "tiny", "--out", run], guard, capfd,
                  match="holds another run")


def test_report_of_a_folder_without_a_run(guard, case_file, capfd):
    (guard / "empty").mkdir()
    check_refused(["report", guard / "empty"], guard, capfd, match="no recorded run")
    check_refused(["report", guard / "missing"], guard, capfd, match="no recorded run")
    run = make_run_folder(guard / "run", case_file)
    (run / "cases.sql").write_bytes(case_file[:1000])
    check_refused(["report", run], guard, capfd, match="corrupt")


def test_every_subcommand_is_covered():
    covered = {"run", "geometry", "aero", "trajectory", "fly", "xdsm", "n2", "ablation",
               "study", "problem"}  # the run module also holds report
    missing = set(SUBCOMMANDS) - covered
    assert not missing, f"add bad-input cases for {sorted(missing)} to this file"


# ------------------------------------------------------------- the real entry point
@pytest.mark.parametrize("argv, match", [
    (["run", "--budget", str(CORPUS / "budget_unknown_key.toml"), "--out", "out"],
     "unknown budget field"),
    (["run", "--budget", "tiny", "--out", "RUN"], "holds another run"),
    (["run", "--budget", "tiny", "--out", "HALF", "--resume"], "cannot resume"),
    (["geometry", "--design", str(CORPUS / "design_nan.json"), "--json"], "not finite"),
    (["fly", "--gains", str(CORPUS / "gains_out_of_bounds.json"), "--json"], "kq_p"),
])
def test_entry_point_subprocess(argv, match, tmp_path, case_file):
    make_run_folder(tmp_path / "RUN", case_file)
    make_run_folder(tmp_path / "HALF", case_file[: len(case_file) // 2])   # half written
    before = tree(tmp_path)
    proc = subprocess.run([sys.executable, "-m", "daimyo_mdao.cli", *argv], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and match in lines[0], proc.stderr
    assert tree(tmp_path) == before
