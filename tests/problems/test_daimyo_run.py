"""The end-to-end problem at tiny size: structure, a recorded run, its summary and plots."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, DESIGN_VARIABLES
from daimyo_mdao.drivers import DaimyoBODriver
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.pareto import hypervolume as hypervolume_2d
from daimyo_mdao.pareto import pareto_indices
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.daimyo_tailsitter import build_problem
from daimyo_mdao.problems.run import report, run_daimyo
from daimyo_mdao.problems.tailsitter_architecture import outer_subsystem_names

REPO = Path(__file__).resolve().parents[2]


def test_build_problem_structure_and_bounds():
    prob = build_problem(Budget.tiny(), seed=3, verbose=False)
    assert isinstance(prob.driver, DaimyoBODriver)
    assert prob.driver.options["n_initial"] == 3 and prob.driver.options["seed"] == 3
    prob.setup()
    prob.final_setup()
    names = [s.name for s in prob.model.system_iter(recurse=False)]
    assert [n for n in names if not n.startswith("_")] == list(outer_subsystem_names())
    dvs = prob.model.get_design_vars(use_prom_ivc=True)
    assert set(dvs) == set(DESIGN_VARIABLE_NAMES)
    for n in DESIGN_VARIABLE_NAMES:
        spec = DESIGN_VARIABLES[n]
        assert dvs[n]["units"] == spec.units
        # stored scaled; no scaler given, so the bounds are the paper's (deg for twists)
        assert dvs[n]["lower"] == pytest.approx(spec.lower)
        assert dvs[n]["upper"] == pytest.approx(spec.upper)
    assert set(prob.model.get_objectives(use_prom_ivc=True)) == {"thrust_mean",
                                                                  "thrust_variance"}


def test_pareto_and_hypervolume_known_values():
    pts = np.array([[1.0, 5.0], [2.0, 2.0], [3.0, 3.0], [4.0, 1.0], [np.nan, 0.0], [2.0, 2.0]])
    assert pareto_indices(pts).tolist() == [0, 1, 3]
    # staircase area up to (5, 6): (5-1)(6-5) + (5-2)(5-2) + (5-4)(2-1)
    assert hypervolume_2d(pts[[0, 1, 3]], np.array([5.0, 6.0])) == pytest.approx(4 + 9 + 1)


def test_tiny_run_writes_the_contract_files(tiny_run):
    out = tiny_run
    for name in ("run.json", "cases.sql", "summary.json", "baseline.json", "pareto.png",
                 "pareto.pdf", "planforms.png", "planforms.pdf"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    for key in ("pareto", "baseline", "n_evaluations", "n_failed", "wall_time_s"):
        assert key in summary
    budget = Budget.tiny()
    assert summary["n_evaluations"] == budget.n_initial + budget.max_iterations
    assert 0 <= summary["n_failed"] <= summary["n_evaluations"]
    assert summary["wall_time_s"] > 0
    env = summary["environment"]
    assert env["packages"]["numpy"] == np.__version__
    assert env["processes"] == 1 and env["cpu_count"] >= 1
    base = summary["baseline"]
    assert set(base["variables"]) == set(DESIGN_VARIABLE_NAMES)
    if base["success"]:
        assert base["mean"] > 0 and base["variance"] >= 0
        assert set(base["gains"]) == {"kq_p", "kq_d", "kq_i", "kp_p", "kp_d", "kp_i"}
    gap = summary["reality_gap"]
    if base["success"]:
        table = gap["baseline"]
        for m in ("cruise", "turn", "takeoff", "landing"):
            rec = table[m]
            assert rec["thrust_integral_reference"] > 0
            if rec["success"]:
                assert 0 <= rec["rms_position_error"] <= rec["max_position_error"]
                assert rec["thrust_integral_difference"] == pytest.approx(
                    rec["thrust_integral_mean"] - rec["thrust_integral_reference"])
        assert (out / "flights_baseline.png").is_file()
        assert (out / "flights_baseline.pdf").is_file()
    ok = [e for e in summary["evaluations"] if e["success"]]
    assert len(summary["pareto"]) <= len(ok)
    for p in summary["pareto"]:
        assert set(p) >= {"variables", "gains", "mean", "variance"}
        assert set(p["variables"]) == set(DESIGN_VARIABLE_NAMES)
        # no successful evaluation dominates a Pareto design
        assert not any(e["mean"] <= p["mean"] and e["variance"] <= p["variance"]
                       and (e["mean"] < p["mean"] or e["variance"] < p["variance"]) for e in ok)


def test_reality_gap_equals_a_fly_at_the_run_settings(tiny_run, tmp_path, capsys):
    """The gap in summary.json is measured on the optimised model: ``daimyo fly`` of the
    same design and gains at the run's budget and seed flies the same flights."""
    from daimyo_mdao.cli import main

    summary = json.loads((tiny_run / "summary.json").read_text())
    gap = summary["reality_gap"]
    labelled = [("baseline", summary["baseline"])] + [
        (p["label"], p) for p in summary["pareto"]]
    checked = 0
    for label, entry in labelled:
        if label not in gap or not gap[label].get("success"):
            continue
        (tmp_path / "d.json").write_text(json.dumps(entry["variables"]))
        (tmp_path / "g.json").write_text(json.dumps(entry["gains"]))
        capsys.readouterr()
        assert main(["fly", "--design", str(tmp_path / "d.json"), "--gains",
                     str(tmp_path / "g.json"), "--budget", "tiny", "--seed", "0",
                     "--json"]) == 0
        flown = json.loads(capsys.readouterr().out)
        for m in ("cruise", "turn", "takeoff", "landing"):
            assert flown["missions"][m]["thrust_integral_mean"] == pytest.approx(
                gap[label][m]["thrust_integral_mean"], rel=1e-12), (label, m)
        # and the objective the optimiser recorded for this design is the fly's
        assert flown["mean"] == pytest.approx(entry["mean"], rel=1e-9), label
        assert flown["variance"] == pytest.approx(entry["variance"], rel=1e-9, abs=1e-12)
        checked += 1
    assert checked >= 1, "no design of the tiny run flew: nothing to compare"


def test_tiny_run_refuses_a_second_run_and_report_rewrites_plots(tiny_run):
    before = sorted(p.name for p in tiny_run.iterdir())
    with pytest.raises(BadInputError, match="holds another run"):
        run_daimyo("tiny", tiny_run, seed=0)
    with pytest.raises(BadInputError, match="different seed"):
        run_daimyo("tiny", tiny_run, seed=1, resume=True)
    assert sorted(p.name for p in tiny_run.iterdir()) == before
    # report redraws every figure of the run, flights and reality gap included
    summary = json.loads((tiny_run / "summary.json").read_text())
    figures = {"pareto", "planforms", "convergence", "reality_gap"} | {
        f"flights_{label}" for label, t in summary["reality_gap"].items() if "cruise" in t}
    plots = [p for p in tiny_run.glob("*.p[dn][fg]") if not p.name.startswith("xdsm")]
    drawn = {p.name for p in plots}
    assert drawn == {f"{n}.{ext}" for n in figures for ext in ("png", "pdf")}
    for p in plots:
        p.unlink()
    paths = report(tiny_run)
    assert sorted(p.name for p in paths) == sorted(drawn)
    for p in paths:
        assert p.is_file() and p.stat().st_size > 2_000, p.name


def test_tiny_run_prints_no_warning_of_all_nan_values(tiny_run):
    # OpenMDAO's N2 data warn for every all-NaN variable at each final_setup (the
    # surrogates' validation errors are NaN when not measured): a user must not see it
    caught = (tiny_run.parent / "warnings.txt").read_text(encoding="utf-8")
    assert "All-NaN slice" not in caught


def test_readme_commands_and_ci():
    readme = (REPO / "README.md").read_text()
    first_block = re.search(r"```bash\n(.*?)```", readme, re.S).group(1)
    assert first_block.splitlines()[0].startswith("make run")
    assert first_block.splitlines()[1].startswith("make test")
    assert "make test" in (REPO / ".ci" / "run").read_text()
    dry = subprocess.run(["make", "-n", "run"], cwd=REPO, capture_output=True, text=True)
    assert dry.returncode == 0
    ranks = min(2, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                else os.cpu_count() or 1)
    assert f"daimyo run --budget quick --ranks {ranks} --out out/" in dry.stdout
    dry = subprocess.run(["make", "-n", "run", "RANKS=1"], cwd=REPO, capture_output=True,
                         text=True)
    assert "daimyo run --budget quick --ranks 1 --out out/" in dry.stdout
    dry = subprocess.run(["make", "-n", "test"], cwd=REPO, capture_output=True, text=True)
    assert "pytest" in dry.stdout and "ruff check" in dry.stdout


def test_run_help_lists_the_contract_options():
    r = subprocess.run([sys.executable, "-m", "daimyo_mdao.cli", "run", "--help"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0
    for opt in ("--budget", "--out", "--resume", "--seed", "--ranks"):
        assert opt in r.stdout
