"""Parameter study: DOE cases, failure recording, a tiny sweep, and ``daimyo study``."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

from daimyo_mdao.cli import main as cli_main
from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, DESIGN_VARIABLES, preset_design
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems import parameter_study as ps
from daimyo_mdao.problems.budget import Budget

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("kwargs, message", [
    ({"var": "wingspan", "levels": 3}, "unknown design variable"),
    ({"var": "y_tip", "levels": 3, "var2": "chord"}, "unknown design variable"),
    ({"var": "y_tip", "levels": 3, "var2": "y_tip"}, "must differ"),
    ({"var": "y_tip", "levels": 1}, ">= 2"),
    ({"var": "y_tip", "levels": 2.5}, ">= 2"),
    ({"var": "y_tip", "levels": True}, ">= 2"),
    ({"var": "y_tip", "levels": 3, "method": "sobol"}, "unknown method"),
    ({"var": "y_tip", "levels": 3, "ranges": {"y_tip": (0.3, 0.5)}}, "leaves the bounds"),
    ({"var": "y_tip", "levels": 3, "ranges": {"y_tip": (0.5, 0.5)}}, "lower < upper"),
    ({"var": "y_tip", "levels": 3, "ranges": {"y_tip": (0.45, float("nan"))}}, "finite"),
    ({"var": "y_tip", "levels": 3, "ranges": {"c_sym": (0.5, 0.6)}}, "not swept"),
])
def test_check_study_refuses_bad_input(kwargs, message):
    with pytest.raises(BadInputError, match=message):
        ps.check_study(**kwargs)


def test_check_study_defaults_to_the_paper_bounds_in_sweep_order():
    rng = ps.check_study("gamma_tip", 4, "c_sym", ranges={"c_sym": (0.5, 0.7)})
    assert list(rng) == ["gamma_tip", "c_sym"]
    assert rng["gamma_tip"] == (DESIGN_VARIABLES["gamma_tip"].lower,
                                DESIGN_VARIABLES["gamma_tip"].upper)
    assert rng["c_sym"] == (0.5, 0.7)


def test_full_factorial_cases_are_every_combination_of_the_requested_levels():
    rng = {"y_tip": (0.4, 0.6), "f_con": (0.5, 0.75)}
    cases = ps.study_cases(rng, 3, "fullfact")
    assert cases.shape == (9, 2)
    np.testing.assert_allclose(np.unique(cases[:, 0]), np.linspace(0.4, 0.6, 3))
    np.testing.assert_allclose(np.unique(cases[:, 1]), np.linspace(0.5, 0.75, 3))
    assert len({tuple(c) for c in cases}) == 9
    np.testing.assert_allclose(cases[:3, 0], np.linspace(0.4, 0.6, 3))  # first varies fastest


def test_latin_hypercube_puts_one_case_in_every_stratum_and_is_seeded():
    rng = {"y_tip": (0.4, 0.6), "gamma_fus": (-6.0, 4.0)}
    n = 7
    cases = ps.study_cases(rng, n, "lhs", seed=3)
    assert cases.shape == (n, 2)
    for j, (lo, hi) in enumerate(rng.values()):
        strata = np.floor((cases[:, j] - lo) / (hi - lo) * n).astype(int)
        assert sorted(strata) == list(range(n))
    np.testing.assert_array_equal(cases, ps.study_cases(rng, n, "lhs", seed=3))
    assert not np.allclose(cases, ps.study_cases(rng, n, "lhs", seed=4))


def test_build_problem_sweeps_only_the_requested_variables_around_the_baseline():
    prob = ps.build_problem("y_tip", 3, Budget.tiny(), var2="gamma_tip", method="lhs",
                            ranges={"gamma_tip": (-10.0, -4.0)}, missions=("cruise",))
    assert isinstance(prob.driver, ps.ProgressDOEDriver) and prob.driver.n_cases == 3
    prob.setup()
    prob.final_setup()
    dvs = prob.model.get_design_vars(use_prom_ivc=True)
    assert list(dvs) == ["y_tip", "gamma_tip"]
    assert dvs["y_tip"]["lower"] == pytest.approx(0.4)
    assert dvs["y_tip"]["upper"] == pytest.approx(0.6)
    assert dvs["gamma_tip"]["units"] == "deg" and dvs["gamma_tip"]["lower"] == pytest.approx(-10)
    base = preset_design("baseline")
    for n in DESIGN_VARIABLE_NAMES:  # the model starts at the baseline design
        assert prob.get_val(n, units=DESIGN_VARIABLES[n].units)[0] == pytest.approx(base[n]), n
    # the LHS cases handed to the DOE driver are study_cases' (seeded)
    gen = prob.driver.options["generator"]
    listed = np.array([[float(v[0]) for _, v in case] for case in gen._data])
    np.testing.assert_allclose(listed, ps.study_cases(
        {"y_tip": (0.4, 0.6), "gamma_tip": (-10.0, -4.0)}, 3, "lhs", 0))


def test_failed_cases_are_recorded_as_failed(tmp_path):
    class Picky(om.ExplicitComponent):
        def setup(self):
            self.add_input("x", 0.0)
            self.add_output("y", 0.0)

        def compute(self, inputs, outputs):
            if inputs["x"][0] > 0.6:
                raise om.AnalysisError("x too large")
            outputs["y"] = inputs["x"] ** 2

    prob = om.Problem(reports=False)
    prob.model.add_subsystem("c", Picky(), promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.driver = ps.ProgressDOEDriver(om.FullFactorialGenerator(levels=5), n_cases=5)
    prob.driver.recording_options["includes"] = ["y"]
    prob.driver.add_recorder(om.SqliteRecorder(str(tmp_path / "cases.sql")))
    prob.setup()
    prob.run_driver()
    prob.cleanup()
    reader = om.CaseReader(str(tmp_path / "cases.sql"))
    cases = [reader.get_case(c) for c in reader.list_cases("driver", out_stream=None)]
    xs = [float(c.get_val("x")[0]) for c in cases]
    assert xs == pytest.approx([0.0, 0.25, 0.5, 0.75, 1.0])
    assert [bool(c.success) for c in cases] == [x <= 0.6 for x in xs]
    assert all("x too large" in c.msg for c in cases if not c.success)
    assert prob.driver.n_failed == 2


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "out"
    budget = dataclasses.replace(Budget.tiny(), name="micro")
    assert ps.run("f_con", 2, budget, out, seed=0, missions=("cruise",)) == 0
    return out


def test_tiny_sweep_records_the_requested_levels_and_every_outcome(tiny_study):
    out = tiny_study
    for name in ("run.json", "cases.sql", "study.json", "parameter_study.png",
                 "parameter_study.pdf"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    study = json.loads((out / "study.json").read_text())
    assert study["variables"] == ["f_con"] and study["levels"] == 2
    assert study["n_cases"] == 2 == len(study["cases"])
    assert study["levels_of"]["f_con"] == pytest.approx([0.5, 0.75])
    rows = ps.read_study_cases(out / "cases.sql", ["f_con"])
    assert [r["values"]["f_con"] for r in rows] == pytest.approx([0.5, 0.75])
    assert study["n_failed"] == sum(not r["success"] for r in rows)
    for r in rows:
        if r["success"]:
            assert r["mean"] > 0 and r["variance"] >= 0 and len(r["gains"]) == 6
        else:  # a failed design is a recorded failed case with its reason
            assert np.isnan(r["mean"]) and r["gains"] is None and r["error"]


@pytest.mark.parametrize("argv, message", [
    (["study", "--var", "span", "--levels", "3"], "unknown design variable"),
    (["study", "--var", "y_tip", "--levels", "1"], ">= 2"),
    (["study", "--var", "y_tip", "--var2", "y_tip", "--levels", "3"], "must differ"),
    (["study", "--var", "y_tip", "--levels", "3", "--method", "random"], "invalid choice"),
    (["study", "--var", "y_tip", "--levels", "3", "--range", "0.1", "0.5"], "bounds"),
    (["study", "--var", "y_tip", "--levels", "3", "--range2", "0.4", "0.5"], "--var2"),
    (["study", "--var", "y_tip", "--levels", "3", "--budget", "huge"], "unknown budget"),
    (["study", "--var", "y_tip", "--levels", "x"], "invalid int"),
    (["study", "--levels", "3"], "required"),
])
def test_study_cli_bad_input_writes_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(cli_main(argv + ["--out", str(out)]))
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: ") and message in err[-1]
    assert not out.exists()


def test_parameter_study_runs_under_openmdao_n2_without_writing_a_run(tmp_path):
    res = subprocess.run([sys.executable, "-m", "openmdao", "n2", "--no_browser", "-o",
                          str(tmp_path / "n2.html"), str(REPO / "problems" / "parameter_study.py")],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert (tmp_path / "n2.html").stat().st_size > 0
    assert not (tmp_path / "out").exists()
