"""The two ablations at tiny size, the emulator check they end with, and ``daimyo ablation``."""

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

from daimyo_mdao.cli import main as cli_main
from daimyo_mdao.components.design import (
    DESIGN_VARIABLE_NAMES,
    DESIGN_VARIABLES,
    GAIN_NAMES,
    preset_design,
    preset_gains,
)
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.geometry.mass import geometry_and_mass
from daimyo_mdao.drivers import DaimyoBODriver
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems import ablation_no_emulator, ablation_static, emulator_check, evaluation
from daimyo_mdao.problems.budget import Budget

REPO = Path(__file__).resolve().parents[2]
#: Two designs and no BO iteration: the end-to-end runs stay within seconds of CPU time.
MICRO = dataclasses.replace(Budget.tiny(), name="micro", n_initial=2, max_iterations=0)
STAGES = {"aero", "trajectory", "tuning", "flight"}


def _check_record(res):
    """Invariants of an emulator_check result that hold whether the design flies or not."""
    assert set(res["variables"]) == set(DESIGN_VARIABLE_NAMES)
    assert isinstance(res["flies"], bool)
    if res["flies"]:
        assert res["stage"] is None and res["error"] is None
        assert res["mean"] > 0 and res["variance"] >= 0
        assert res["flight"]["success"] and res["flight"]["n_failed_flights"] == 0
        assert set(res["tuning"]["gains"]) == set(GAIN_NAMES)
        for rec in res["flight"]["missions"].values():
            assert rec["rms_position_error"] >= 0 and rec["rms_attitude_error"] >= 0
            assert rec["max_position_error"] >= rec["rms_position_error"] - 1e-12
    else:
        assert res["stage"] in STAGES and isinstance(res["error"], str) and res["error"]
        assert res["mean"] is None and res["variance"] is None
    tuning = res.get("tuning")
    if tuning is not None:
        assert 0 <= tuning["n_failed_candidates"] <= tuning["n_candidates"]
        if not tuning["success"]:
            assert tuning["gains"] is None and res["stage"] == "tuning"


# --------------------------------------------------------------------------- emulator check
@pytest.fixture(scope="module")
def baseline_models():
    return emulator_check.design_models(preset_design("baseline"), Budget.tiny(), 0,
                                        missions=("cruise", "turn"))


def test_low_fidelity_plant_without_disturbances_tracks_its_own_reference(baseline_models):
    # the references are flat trajectories of the phi-theory model: flown on that model
    # without disturbances the feedforward is exact and the feedback has nothing to do
    rec = emulator_check.flight_record(baseline_models, preset_gains("baseline"), 1, 0, "lf",
                                       Disturbances.none())
    assert rec["success"] and rec["n_failed_flights"] == 0 and rec["n_flights"] == 2
    for name, m in rec["missions"].items():
        assert m["rms_position_error"] < 1e-3, name
        assert m["max_attitude_error"] < 1e-3, name
        assert m["thrust_integral_mean"] == pytest.approx(m["reference_thrust_integral"],
                                                          rel=1e-3)
        assert m["thrust_integral_std"] == 0.0
    assert rec["mean"] == pytest.approx(sum(m["thrust_integral_mean"]
                                            for m in rec["missions"].values()))
    assert rec["variance"] == pytest.approx(0.0, abs=1e-12)


def test_crashing_gains_are_reported_per_mission(baseline_models):
    zero = {n: 0.0 for n in GAIN_NAMES}  # no feedback at all in the reality emulator
    rec = emulator_check.flight_record(baseline_models, zero, 2, 0, "hf")
    assert rec["n_flights"] == 4
    n_failed = sum(m["n_failed"] for m in rec["missions"].values())
    assert rec["n_failed_flights"] == n_failed
    assert rec["success"] == (n_failed == 0)
    for m in rec["missions"].values():
        assert sum(m["crash_reasons"].values()) == m["n_failed"]
        if m["n_failed"]:
            assert 0.0 <= m["first_crash_time"] <= m["duration"] + 0.02
            assert m["thrust_integral_mean"] is None
    if not rec["success"]:
        assert rec["mean"] is None and rec["crash_summary"]


def test_emulator_check_reports_a_failed_aero_stage(monkeypatch):
    def broken(*args, **kwargs):
        raise om.AnalysisError("aero: AVL failed for this design: test")

    monkeypatch.setattr("daimyo_mdao.components.aero.comp.analyse_wing", broken)
    res = emulator_check.emulator_check(preset_design("baseline"), Budget.tiny())
    assert res["stage"] == "aero" and "AVL failed" in res["error"] and not res["flies"]
    _check_record(res)


# --------------------------------------------------------------------------- no emulator
def test_no_emulator_problem_flies_the_low_fidelity_plant():
    prob = ablation_no_emulator.build_problem(Budget.tiny(), seed=2, verbose=False)
    assert isinstance(prob.driver, DaimyoBODriver)
    assert prob.driver.options["n_initial"] == 3 and prob.driver.options["seed"] == 2
    prob.setup()
    prob.final_setup()
    assert prob.model.flight.options["aero"] == "lf"
    # the tuning subproblem flies the low-fidelity plant too
    assert prob.model.tuning.inner_problem.model.fcp.flights.options["aero"] == "lf"
    dvs = prob.model.get_design_vars(use_prom_ivc=True)
    assert set(dvs) == set(DESIGN_VARIABLE_NAMES)
    for n in DESIGN_VARIABLE_NAMES:
        assert dvs[n]["lower"] == pytest.approx(DESIGN_VARIABLES[n].lower)
        assert dvs[n]["upper"] == pytest.approx(DESIGN_VARIABLES[n].upper)
    assert set(prob.model.get_objectives(use_prom_ivc=True)) == {"thrust_mean",
                                                                  "thrust_variance"}
    assert "reference_thrust" in prob.driver.recording_options["includes"]


def test_reference_thrust_sums_the_ocp_thrust_integrals():
    prob = om.Problem(reports=False)
    missions = ("cruise", "turn", "takeoff", "landing")
    for i, m in enumerate(missions):
        ivc = prob.model.add_subsystem(f"ocp_{m}", om.IndepVarComp())
        ivc.add_output("thrust_integral", val=10.0 * (i + 1), units="N*s")
    evaluation.add_reference_thrust(prob.model, missions)
    prob.setup()
    prob.run_model()
    assert prob.get_val("reference_thrust", units="N*s")[0] == pytest.approx(100.0)


def test_check_designs_flies_each_pareto_design_once_and_caches(tmp_path, monkeypatch):
    calls = []

    def fake(design, budget, seed, **kw):
        calls.append((design["c_sym"], kw.get("given_gains") is not None))
        flies = design["c_sym"] < 0.5
        return {"variables": dict(design), "flies": flies, "stage": None if flies else "tuning",
                "error": None if flies else "no gains", "mean": 80.0 if flies else None,
                "variance": 2.0 if flies else None,
                "given_gains": {"success": False, "n_failed_flights": 3, "n_flights": 4}}

    monkeypatch.setattr(ablation_no_emulator, "emulator_check", fake)
    d1 = dict(preset_design("baseline"), c_sym=0.45)
    d2 = dict(preset_design("baseline"), c_sym=0.7)
    gains = preset_gains("baseline")
    summary = {"pareto": [{"counter": 5, "variables": d2, "gains": gains, "mean": 90.0,
                           "variance": 1.0},
                          {"counter": 3, "variables": d1, "gains": gains, "mean": 70.0,
                           "variance": 3.0}],
               "baseline": {"variables": preset_design("baseline"), "success": False,
                            "mean": None, "variance": None, "gains": None}}
    abl = ablation_no_emulator.check_designs(tmp_path, summary, Budget.tiny(), 0)
    assert [d["counter"] for d in abl["designs"]] == [3, 5]  # by increasing mean
    assert abl["n_checked"] == 2 and abl["n_fly"] == 1 and abl["n_fly_with_lf_gains"] == 0
    assert abl["designs"][0]["lf_mean"] == 70.0 and abl["designs"][0]["flies"]
    assert abl["baseline"]["flies"] is False
    assert calls == [(0.45, True), (0.7, True), (0.6, False)]
    # a second call (resume) reads the cache and evaluates nothing
    again = ablation_no_emulator.check_designs(tmp_path, summary, Budget.tiny(), 0)
    assert len(calls) == 3 and again["n_fly"] == 1
    paths = ablation_no_emulator.plot_check(abl, tmp_path / "plot")
    assert all(p.stat().st_size > 0 for p in paths)


@pytest.fixture(scope="module")
def no_emulator_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("abl") / "no_emulator"
    assert ablation_no_emulator.run(MICRO, out, seed=0, missions=("cruise",)) == 0
    return out


def test_no_emulator_run_writes_the_run_folder_and_the_checks(no_emulator_run):
    out = no_emulator_run
    for name in ("run.json", "cases.sql", "summary.json", "baseline.json",
                 "emulator_checks.json", "ablation_no_emulator.png", "ablation_no_emulator.pdf",
                 "pareto.png", "planforms.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    budget = MICRO
    assert summary["n_evaluations"] == budget.n_initial + budget.max_iterations
    abl = summary["ablation"]
    assert abl["study"] == "no-emulator"
    assert abl["n_checked"] == len(summary["pareto"]) == len(abl["designs"])
    assert abl["n_fly"] == sum(d["flies"] for d in abl["designs"])
    for d in abl["designs"]:
        _check_record(d)
        # the Pareto designs flew in the low-fidelity loop, so they have LF gains
        assert set(d["lf_gains"]) == set(GAIN_NAMES) and d["lf_mean"] > 0
        given = d["given_gains"]
        assert given["aero"] == "hf" and given["n_flights"] == budget.n_samples
    _check_record(abl["baseline"])
    assert summary["baseline"]["variables"] == preset_design("baseline")


def test_no_emulator_resume_repeats_nothing(no_emulator_run, monkeypatch):
    def forbidden(*a, **k):
        raise AssertionError("a cached emulator check was repeated")

    monkeypatch.setattr(ablation_no_emulator, "emulator_check", forbidden)
    before = json.loads((no_emulator_run / "summary.json").read_text())
    assert ablation_no_emulator.run(MICRO, no_emulator_run, seed=0, resume=True,
                                    missions=("cruise",)) == 0
    after = json.loads((no_emulator_run / "summary.json").read_text())
    assert after["n_evaluations"] == before["n_evaluations"]
    assert after["ablation"]["n_fly"] == before["ablation"]["n_fly"]


# --------------------------------------------------------------------------- static
def test_static_problem_states_the_mass_budget_and_the_trim_limit():
    prob = ablation_static.build_problem(Budget.tiny(), seed=1, verbose=False)
    assert isinstance(prob.driver, DaimyoBODriver)
    prob.setup()
    prob.final_setup()
    m_base = geometry_and_mass(preset_design("baseline"))["m"]
    assert ablation_static.baseline_mass() == pytest.approx(m_base)
    cons = prob.model.get_constraints(use_prom_ivc=True)
    assert cons["geometry.m"]["upper"] == pytest.approx(m_base)
    assert cons["aero.delta_star"]["upper"] == pytest.approx(15.0)
    assert cons["aero.delta_star"]["lower"] == pytest.approx(-15.0)
    objs = prob.model.get_objectives(use_prom_ivc=True)
    assert list(objs) == ["L_over_D"] and objs["L_over_D"]["scaler"] == -1.0
    assert set(prob.model.get_design_vars(use_prom_ivc=True)) == set(DESIGN_VARIABLE_NAMES)
    # no dynamics in the static problem
    names = {s.name for s in prob.model.system_iter(recurse=False)}
    assert names.isdisjoint({"tuning", "flight", "up"})
    with pytest.raises(BadInputError):
        ablation_static.build_problem(Budget.tiny(), mass_budget=-1.0)


@pytest.fixture(scope="module")
def static_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("abl") / "static"
    assert ablation_static.run(Budget.tiny(), out, seed=0, missions=("cruise",)) == 0
    return out


def test_static_design_respects_its_mass_budget_and_is_the_best_feasible(static_run):
    out = static_run
    for name in ("run.json", "cases.sql", "summary.json", "emulator_checks.json",
                 "static_convergence.png", "static_convergence.pdf", "planforms.png",
                 "pareto.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    m_max = summary["static"]["mass_budget"]
    assert m_max == pytest.approx(ablation_static.baseline_mass())
    rows = ablation_static.read_static_cases(out / "cases.sql", m_max)
    budget = Budget.tiny()
    assert len(rows) == summary["n_evaluations"] == budget.n_initial + budget.max_iterations
    for r in rows:
        if r["success"]:
            # the recorded mass is the geometry block's for the recorded design
            assert r["m"] == pytest.approx(geometry_and_mass(r["design"])["m"], rel=1e-9)
            assert r["feasible"] == (r["m"] <= m_max and abs(r["delta_star"]) <= 15.0)
    best = summary["static"]["best"]
    feasible = [r for r in rows if r["feasible"]]
    if not feasible:
        assert best is None and summary["pareto"] == []
        return
    assert best["m"] <= m_max * (1 + 1e-9)
    assert best["L_over_D"] == pytest.approx(max(r["L_over_D"] for r in feasible))
    entry = summary["pareto"][0]
    assert entry["variables"] == best["design"]
    assert entry["m"] <= m_max * (1 + 1e-9)
    design_check = summary["ablation"]["design"]
    _check_record(design_check)
    _check_record(summary["ablation"]["baseline"])
    # the emulator check recomputed the trimmed L/D of the same design with the full aero DoE
    assert design_check["L_over_D"] == pytest.approx(best["L_over_D"], rel=1e-6)
    assert entry["flies"] == design_check["flies"]
    if summary["ablation"]["baseline"]["flies"]:  # also flown with the baseline's gains
        given = design_check["given_gains"]
        assert given["gains"] == summary["baseline"]["gains"]
        assert given["n_flights"] == budget.n_samples


def test_static_resume_repeats_no_evaluation(static_run, monkeypatch):
    def forbidden(*a, **k):
        raise AssertionError("a recorded evaluation or emulator check was repeated")

    monkeypatch.setattr(ablation_static, "emulator_check", forbidden)
    monkeypatch.setattr("daimyo_mdao.components.aero.comp.AVLAeroComp.compute", forbidden)
    before = json.loads((static_run / "summary.json").read_text())
    assert ablation_static.run(Budget.tiny(), static_run, seed=0, resume=True,
                               missions=("cruise",)) == 0
    after = json.loads((static_run / "summary.json").read_text())
    assert after["n_evaluations"] == before["n_evaluations"]
    assert after["static"]["best"] == before["static"]["best"]
    with pytest.raises(BadInputError, match="different"):  # another seed is another run
        ablation_static.run(Budget.tiny(), static_run, seed=1, resume=True, missions=("cruise",))


# --------------------------------------------------------------------------- command line
@pytest.mark.parametrize("argv, message", [
    (["ablation", "--study", "static", "--budget", "nope"], "unknown budget"),
    (["ablation", "--study", "no-emulator", "--budget", "tiny", "--mass-budget", "2"],
     "static only"),
    (["ablation", "--study", "static", "--budget", "tiny", "--mass-budget", "-1"],
     "positive"),
    (["ablation", "--study", "dynamic"], "invalid choice"),
    (["ablation", "--budget", "tiny"], "required"),
    (["ablation", "--study", "static", "--seed", "-3"], "seed"),
])
def test_ablation_cli_bad_input_writes_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(cli_main(argv + ["--out", str(out)]))
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: ") and message in err[-1]
    assert not out.exists()


def test_ablation_cli_refuses_a_folder_holding_another_run(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "run.json").write_text("{}")
    assert cli_main(["ablation", "--study", "static", "--budget", "tiny", "--out",
                     str(out)]) == 2
    assert "holds another run" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["run.json"]


def test_scripts_run_under_openmdao_n2_without_writing_a_run(tmp_path):
    script = REPO / "problems" / "ablation_static.py"
    res = subprocess.run([sys.executable, "-m", "openmdao", "n2", "--no_browser", "-o",
                          str(tmp_path / "n2.html"), str(script)],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert (tmp_path / "n2.html").stat().st_size > 0
    assert not (tmp_path / "out").exists()  # setup happens before the run folder is made


def test_static_script_help_runs_as_a_script():
    res = subprocess.run([sys.executable, str(REPO / "problems" / "ablation_static.py"),
                          "--help"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "--mass-budget" in res.stdout
    res = subprocess.run([sys.executable, str(REPO / "problems" / "ablation_no_emulator.py"),
                          "--help"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "--resume" in res.stdout


def test_float_helpers_are_json_clean():
    from daimyo_mdao.problems.study_tools import plain

    assert plain({"a": np.float64(math.nan), "b": np.array([1, 2]), "c": np.bool_(True)}) == {
        "a": None, "b": [1, 2], "c": True}
