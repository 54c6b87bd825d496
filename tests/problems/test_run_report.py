"""``benchmarks/run_report.py``: the numbers a recorded run's README quotes."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import run_report  # noqa: E402


def test_calibration_bins_and_brier_score():
    rows = [{"iteration": 1, "p_success": p, "success": y}
            for p, y in ((0.2, False), (0.6, True), (0.8, False), (0.95, True))]
    rows.append({"iteration": 0, "p_success": None, "success": False})   # initial design
    cal = run_report.calibration(rows)
    assert cal["n"] == 4
    assert cal["brier"] == pytest.approx((0.2**2 + 0.4**2 + 0.8**2 + 0.05**2) / 4)
    assert cal["brier_constant"] == pytest.approx(0.25)
    assert [(b["n"], b["observed"]) for b in cal["bins"]] == [(1, 0.0), (1, 1.0), (1, 0.0),
                                                              (1, 1.0)]


def _log_times(folder, lines):
    """``log_times`` of a progress log made of ``lines``."""
    log = folder / "run.log"
    log.write_text("".join(line + "\n" for line in lines), encoding="utf-8")
    return run_report.log_times(log)


def test_progress_log_times(tmp_path):
    t = _log_times(tmp_path, [
        "[DaimyoBO] it 0 #0: ok in 50.0 s on rank 0 | 1/9 designs, elapsed 0:00:50",
        "[DaimyoBO] it 0 #1: FAILED (AnalysisError: no gain set flew) in 10.0 s on rank 1 | x",
        "[DaimyoBO] it 1 #0: ok in 70.0 s on rank 0 | 3/9 designs, elapsed 0:02:10"])
    assert (t["n_ok"], t["n_failed"], t["elapsed_s"]) == (2, 1, 130)
    assert t["failed_over_ok"] == pytest.approx(10.0 / 60.0)
    # a serial run's lines name no rank; a failure's message may hold "in ... s" itself
    t = _log_times(tmp_path, [
        "[DaimyoBO] it 0 #0: ok in 30.0 s | 1/9 designs, elapsed 0:00:30",
        "[DaimyoBO] it 0 #1: FAILED (AnalysisError: flew in 9.0 s then crashed) in 6.0 s | "
        "2/9 designs, 1 failed, elapsed 0:00:36"])
    assert (t["n_ok"], t["n_failed"], t["elapsed_s"]) == (1, 1, 36)
    assert t["failed_over_ok"] == pytest.approx(6.0 / 30.0)


def test_wall_time_breakdown_of_a_two_rank_log(tmp_path):
    t = _log_times(tmp_path, [
        "[DaimyoBO] it 0 #0: ok in 40.0 s on rank 0 | 1/6 designs, elapsed 0:00:40",
        "[DaimyoBO] it 0 #1: ok in 30.0 s on rank 1 | 2/6 designs, elapsed 0:00:41",
        "[DaimyoBO] it 1: hei, log acquisition 3.1, planned in 2.50 s",
        "[DaimyoBO] it 1 #0: FAILED (AnalysisError: x) in 5.0 s on rank 0 | 3/6, elapsed 0:00:49",
        "[DaimyoBO] it 1 #1: ok in 20.0 s on rank 1 | 4/6 designs, elapsed 0:01:04",
        "[DaimyoBO] it 2: hei, log acquisition 2.9, planned in 3.50 s",
        "[DaimyoBO] it 2 #0: ok in 12.0 s on rank 0 | 5/6 designs, elapsed 0:01:20",
        "[DaimyoBO] it 2 #1: ok in 10.0 s on rank 1 | 6/6 designs, elapsed 0:01:20"])
    assert (t["n_ranks"], t["initial_elapsed_s"], t["elapsed_s"]) == (2, 41, 80)
    assert t["planning_s"] == pytest.approx(6.0)
    assert t["iterations_s"] == pytest.approx(20.0 + 12.0)
    assert t["waiting_rank_s"] == pytest.approx((20.0 - 5.0) + (12.0 - 10.0))
    # serially nothing waits
    t = _log_times(tmp_path, ["[DaimyoBO] it 1 #0: ok in 9.0 s | 1/2 designs, elapsed 0:00:09"])
    assert (t["n_ranks"], t["iterations_s"], t["waiting_rank_s"]) == (1, 9.0, 0.0)


def test_report_of_a_recorded_run(tiny_run):
    text = run_report.report(tiny_run, None, every=2)
    assert "| quantity | paper baseline | paper design1 | this run: baseline | this run: D1" in text
    # the paper's design 1: span 1.1618 m and area 0.3294 m^2, so aspect ratio 4.098
    row = next(line for line in text.splitlines() if line.startswith("| AR |"))
    assert float(row.split("|")[3]) == pytest.approx(1.1618**2 / 0.3294, rel=1e-3)
    assert "initial design: 3 designs" in text
    env = next(line for line in text.splitlines() if line.startswith("- environment:"))
    assert f"numpy {np.__version__}" in env and "1 process(es)" in env
    hv = [line for line in text.splitlines() if line.startswith("| 2 |")]
    assert hv and np.isfinite(float(hv[0].split("|")[2]))


def test_report_of_a_run_that_has_not_finished(tiny_run, tmp_path):
    # a run still going (or killed) has its recorder but no summary.json yet
    import shutil

    folder = tmp_path / "running"
    folder.mkdir()
    for name in ("cases.sql", "run.json"):
        shutil.copy(tiny_run / name, folder / name)
    full = run_report.report(tiny_run, None, every=2).splitlines()
    text = run_report.report(folder, None, every=2)
    assert "no summary.json: the run has not finished" in text
    rows = run_report.proposals(folder)
    assert f"evaluations: {len(rows)} ({sum(not r['success'] for r in rows)} failed)" in text
    # the failures and the calibration are the finished report's, line for line
    assert [line for line in full if line.startswith("- initial design")] == \
        [line for line in text.splitlines() if line.startswith("- initial design")]
    assert "| quantity |" not in text and "Hypervolume" not in text
    assert "- environment:" not in text             # recorded with the summary only


def test_sobol_designs_are_the_runs_initial_design(tiny_run):
    from daimyo_mdao.components.design import sobol_designs
    from daimyo_mdao.problems.run import read_cases

    rows = read_cases(tiny_run / "cases.sql")
    for row, design in zip(rows[:3], sobol_designs(3)):
        assert row["design"] == pytest.approx(design, rel=1e-12)


def test_failure_taxonomy_reads_the_failed_designs_of_a_run(tiny_run):
    import argparse

    import failures

    from daimyo_mdao.problems.run import read_cases

    # the parser's defaults: --set presets stays set beside --from-run
    args = argparse.Namespace(
        set="presets", from_run=str(tiny_run), count=127, seed=0)
    items = failures._designs(args)
    failed = [r for r in read_cases(tiny_run / "cases.sql") if not r["success"]]
    assert [name for name, _ in items] == [f"case{r['counter']}" for r in failed]
    assert len(items) == 2


def test_first_success_takes_the_successful_designs_and_the_whole_tuning_budget(
        tiny_run, monkeypatch):
    import argparse

    import failures

    from daimyo_mdao.problems import evaluation
    from daimyo_mdao.problems.budget import Budget
    from daimyo_mdao.problems.problem_spec import ProblemSpec
    from daimyo_mdao.problems.run import read_cases

    args = argparse.Namespace(set="presets", from_run=str(tiny_run), count=127, seed=0,
                              first_success=True, every=1)
    ok = [r for r in read_cases(tiny_run / "cases.sql") if r["success"]]
    assert [name for name, _ in failures._designs(args)] == [f"case{r['counter']}"
                                                              for r in ok]
    # the budget's settings give up after the initial design; the benchmark's do not
    spec, budget = ProblemSpec.paper(), Budget.named("tiny")
    assert evaluation.tuning_settings(spec, budget, 0).give_up_after_initial
    monkeypatch.setattr(evaluation, "tuning_settings", evaluation.tuning_settings)
    failures._whole_tuning_budget()
    settings = evaluation.tuning_settings(spec, budget, 0)
    assert not settings.give_up_after_initial
    assert settings.n_initial == budget.tuning_initial


def test_first_success_report_counts_late_and_never():
    import failures

    rows = [{"first_success": k, "n_initial": 12} for k in (0, 0, 1, 13)]
    rows.append({"first_success": None, "n_initial": 12})
    text = failures.first_success_report(rows)
    assert "    0: 2 designs" in text and "    1: 1 designs" in text
    assert "after the initial design: 1; never (failed here): 1" in text
