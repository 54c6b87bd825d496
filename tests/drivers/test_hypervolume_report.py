"""One hypervolume per run: progress line = driver history = summary.json, in model units.

A cheap two-objective ZDT1 on the DAIMYO design variables (so that ``summarize`` reads
the recorded cases as it reads a real run's), its second objective scaled by the
driver (so that driver-scaled and model units differ): no AVL, no flight.
"""

import contextlib
import io
import json

import numpy as np
import openmdao.api as om
import pytest

from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, DESIGN_VARIABLES
from daimyo_mdao.drivers import DaimyoBODriver
from daimyo_mdao.pareto import hypervolume, reference_point
from daimyo_mdao.problems.run import summarize
from daimyo_mdao.runfolder import CASES_FILE

SCALER = 4.0  # driver scaling of thrust_variance


class ZDT1OnDesignVariables(om.ExplicitComponent):
    """ZDT1 of the design variables mapped to [0, 1], as ``thrust_mean/_variance``."""

    def setup(self):
        for name in DESIGN_VARIABLE_NAMES:
            spec = DESIGN_VARIABLES[name]
            self.add_input(name, spec.lower, units=spec.units)
        self.add_output("thrust_mean", 0.0)
        self.add_output("thrust_variance", 0.0)

    def compute(self, inputs, outputs):
        u = np.array([(inputs[n][0] - DESIGN_VARIABLES[n].lower)
                      / (DESIGN_VARIABLES[n].upper - DESIGN_VARIABLES[n].lower)
                      for n in DESIGN_VARIABLE_NAMES])
        g = 1.0 + 9.0 * np.mean(u[1:])
        outputs["thrust_mean"] = 50.0 + 10.0 * u[0]  # N s-like magnitudes
        outputs["thrust_variance"] = 2.0 * g * (1.0 - np.sqrt(u[0] / g))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hv") / "run"
    folder.mkdir()
    (folder / "run.json").write_text(json.dumps({"problem": "zdt1", "budget": {}, "seed": 0}))
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("zdt1", ZDT1OnDesignVariables(), promotes=["*"])
    for name in DESIGN_VARIABLE_NAMES:
        spec = DESIGN_VARIABLES[name]
        prob.model.add_design_var(name, lower=spec.lower, upper=spec.upper)
    prob.model.add_objective("thrust_mean")
    prob.model.add_objective("thrust_variance", scaler=SCALER)
    prob.driver = DaimyoBODriver(n_initial=6, max_iterations=3, seed=0, verbose=True)
    prob.driver.add_recorder(om.SqliteRecorder(str(folder / CASES_FILE)))
    prob.setup()
    return prob, folder


@pytest.fixture(scope="module")
def lines_and_summary(run):
    prob, folder = run
    err = io.StringIO()
    with contextlib.redirect_stderr(err):  # the driver's progress lines
        prob.run_driver()
    prob.cleanup()
    lines = [ln for ln in err.getvalue().splitlines() if " | " in ln]
    return lines, summarize(folder)


def _printed(line):
    return float(line.split("hypervolume ")[1].split(",")[0])


def test_progress_line_history_and_summary_agree(run, lines_and_summary):
    prob, _ = run
    lines, summary = lines_and_summary
    driver, hist = prob.driver, prob.driver.hypervolume_history
    ev = driver.evaluated
    assert len(lines) == len(ev) == 9 and len(hist) == 4
    summary_hist = summary["hypervolume_history"]
    assert len(summary_hist) == summary["n_evaluations"] == 9
    # the last value, three ways
    assert _printed(lines[-1]) == pytest.approx(hist[-1], rel=1e-3)
    assert summary_hist[-1] == pytest.approx(hist[-1], rel=1e-12)
    # at the end of each iteration summary.json holds the driver's history
    ends = [int(np.flatnonzero(ev.iteration == t)[-1]) for t in range(4)]
    assert [summary_hist[k] for k in ends] == pytest.approx(hist, rel=1e-12)
    # and each progress line after the initial design prints summary.json's value
    for k in range(6, 9):
        assert _printed(lines[k]) == pytest.approx(summary_hist[k], rel=1e-3)
    assert np.all(np.diff(hist) >= 0) and hist[-1] > 0


def test_hypervolume_is_in_model_units(run, lines_and_summary):
    prob, _ = run
    ev = prob.driver.evaluated
    hist = prob.driver.hypervolume_history
    # model units: (N s) x (N s)^2 of the recorded objectives, reference from the DoE
    ref_model = reference_point(ev.Y[ev.iteration == 0])
    assert hist[-1] == pytest.approx(hypervolume(ev.Y[ev.feasible], ref_model), rel=1e-12)
    # the driver-scaled hypervolume is SCALER times larger, its reference scaled too
    y_scaled = ev.Y * [1.0, SCALER]
    np.testing.assert_allclose(prob.driver.hypervolume_ref_point, ref_model * [1.0, SCALER])
    scaled = hypervolume(y_scaled[ev.feasible], prob.driver.hypervolume_ref_point)
    assert scaled == pytest.approx(SCALER * hist[-1], rel=1e-12)


def test_progress_lines_print_no_hypervolume_before_the_reference_point_is_fixed(
        lines_and_summary):
    """The reference point is fixed when the initial design (6 evaluations) is done: from
    then on every line prints summary.json's value, before it none (no moving number)."""
    lines, summary = lines_and_summary
    hist = summary["hypervolume_history"]
    for line in lines[:5]:
        assert "hypervolume after the initial design" in line
    for k in range(5, 9):
        assert _printed(lines[k]) == pytest.approx(hist[k], rel=1e-3)
