"""DaimyoBODriver on functions with known optima and fronts (fixed seeds and budgets)."""

import json
import re

import numpy as np
import openmdao.api as om
import pytest

from daimyo_mdao.drivers import BOSettings, DaimyoBODriver
from daimyo_mdao.pareto import hypervolume

BRANIN_MIN = 0.397887357729738  # Branin's global minimum (three minimisers)
ZDT1_HV = 0.1 + 2.0 / 3.0 + 0.11  # true front, reference point (1.1, 1.1)


def branin(x1, x2):
    b, c, t = 5.1 / (4 * np.pi**2), 5 / np.pi, 1 / (8 * np.pi)
    return (x2 - b * x1**2 + c * x1 - 6) ** 2 + 10 * (1 - t) * np.cos(x1) + 10


class BraninComp(om.ExplicitComponent):
    """Branin on [-5, 10] x [0, 15], or on the unit square with ``unit=True``.

    ``fail_disk=True`` raises AnalysisError inside the disk of centre (0.5, 0.4) and
    radius 0.3 of the unit square (Trieste's failure example); ``stop_after`` raises a
    non-failure exception (a killed run) after that many evaluations.
    """

    def initialize(self):
        self.options.declare("unit", default=False, types=bool)
        self.options.declare("fail_disk", default=False, types=bool)
        self.options.declare("stop_after", default=None, allow_none=True)
        self.options.declare("nan_region", default=False, types=bool)

    def setup(self):
        self.add_input("x1", 0.0)
        self.add_input("x2", 0.0)
        self.add_output("f", 0.0)
        self.add_output("g", 0.0)
        self.n_calls = 0

    def compute(self, inputs, outputs):
        self.n_calls += 1
        stop = self.options["stop_after"]
        if stop is not None and self.n_calls > stop:
            raise KeyboardInterrupt("killed")
        x1, x2 = float(inputs["x1"][0]), float(inputs["x2"][0])
        if self.options["unit"]:
            u1, u2 = x1, x2
            x1, x2 = -5 + 15 * u1, 15 * u2
        else:
            u1, u2 = (x1 + 5) / 15, x2 / 15
        if self.options["fail_disk"] and np.hypot(u1 - 0.5, u2 - 0.4) < 0.3:
            raise om.AnalysisError("inside the failure disk")
        outputs["f"] = branin(x1, x2)
        outputs["g"] = u1 + u2
        if self.options["nan_region"] and u1 > 0.8:
            outputs["f"] = np.nan


def branin_problem(recorder=None, unit=False, **driver_options):
    comp_opts = {k: driver_options.pop(k) for k in ("fail_disk", "stop_after", "nan_region")
                 if k in driver_options}
    prob = om.Problem()
    comp = prob.model.add_subsystem("branin", BraninComp(unit=unit, **comp_opts),
                                    promotes=["*"])
    lo, hi = ((0, 1), (0, 1)) if unit else ((-5, 10), (0, 15))
    prob.model.add_design_var("x1", lower=lo[0], upper=lo[1])
    prob.model.add_design_var("x2", lower=hi[0], upper=hi[1])
    prob.model.add_objective("f")
    prob.driver = DaimyoBODriver(**driver_options)
    if recorder is not None:
        prob.driver.add_recorder(om.SqliteRecorder(str(recorder)))
    prob.setup()
    return prob, comp


class ZDT1Comp(om.ExplicitComponent):
    def setup(self):
        self.add_input("x", np.zeros(6))
        self.add_output("f1", 0.0)
        self.add_output("f2", 0.0)

    def compute(self, inputs, outputs):
        x = inputs["x"]
        g = 1 + 9 * np.mean(x[1:])
        outputs["f1"] = x[0]
        outputs["f2"] = g * (1 - np.sqrt(x[0] / g))


def test_branin_within_1e_2_of_the_optimum_in_40_evaluations():
    prob, _ = branin_problem(max_evaluations=40, seed=0)
    result = prob.run_driver()
    driver = prob.driver
    assert result.success
    assert len(driver.evaluated) <= 40
    assert driver.evaluated.iteration[:17].tolist() == [0] * 17  # 11 d - 5 Sobol points
    best = driver.best()
    assert best["objectives"]["f"][0] - BRANIN_MIN < 1e-2
    # the model is left at the best point (outputs restored, not recomputed)
    assert prob.get_val("f")[0] == pytest.approx(best["objectives"]["f"][0], abs=0, rel=0)
    assert prob.get_val("x1")[0] == best["design_vars"]["x1"][0]
    # single objective: the hypervolume history is ref - best, monotone
    hist = np.array(driver.hypervolume_history)
    assert np.all(np.diff(hist) >= 0) and hist[-1] > hist[0]


def test_zdt1_reaches_97_percent_of_the_true_hypervolume_in_60_evaluations():
    prob = om.Problem()
    prob.model.add_subsystem("zdt1", ZDT1Comp(), promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.model.add_objective("f1")
    prob.model.add_objective("f2")
    prob.driver = DaimyoBODriver(n_initial=20, max_evaluations=60, seed=0, stop_fraction=0.0)
    prob.setup()
    prob.run_driver()
    ev = prob.driver.evaluated
    assert len(ev) == 60 and np.all(ev.success)
    ratio = hypervolume(ev.Y, [1.1, 1.1]) / ZDT1_HV
    assert ratio >= 0.97
    front = prob.driver.pareto_set()
    assert len(front) >= 20
    # the Pareto set is mutually non-dominated
    y = front.Y
    dominated = [np.any(np.all(y <= yi, axis=1) & np.any(y < yi, axis=1)) for yi in y]
    assert not any(dominated)
    assert len(prob.driver.hypervolume_history) == 41  # DoE + 40 iterations


def test_failure_disk_feasible_optimum_and_fewer_failed_proposals():
    prob, comp = branin_problem(unit=True, fail_disk=True, max_evaluations=45, seed=1,
                                stop_fraction=0.0)
    result = prob.run_driver()
    ev = prob.driver.evaluated
    assert result.success
    assert comp.n_calls == len(ev) == 45
    doe, bo = ev.iteration == 0, ev.iteration > 0
    inside = np.hypot(ev.U[:, 0] - 0.5, ev.U[:, 1] - 0.4) < 0.3
    np.testing.assert_array_equal(~ev.success, inside)  # failures flagged, nothing else
    assert np.all(np.isnan(ev.Y[~ev.success]))
    # the feasible optima (two of Branin's three minimisers lie outside the disk)
    assert np.nanmin(ev.Y[:, 0]) - BRANIN_MIN < 1e-2
    best = prob.driver.best()["design_vars"]
    assert np.hypot((best["x1"][0] - 0.5), best["x2"][0] - 0.4) > 0.3
    # the share of proposals inside the disk falls after the initial design
    assert inside[bo].mean() < inside[doe].mean()
    late = np.flatnonzero(bo)[len(np.flatnonzero(bo)) // 2:]
    assert inside[late].mean() <= 0.25


def test_recorded_cases_carry_success_flags_and_state(tmp_path):
    path = tmp_path / "cases.sql"
    prob, _ = branin_problem(recorder=path, unit=True, fail_disk=True, max_evaluations=22,
                             seed=2)
    prob.run_driver()
    prob.cleanup()
    ev = prob.driver.evaluated
    reader = om.CaseReader(str(path))
    cases = [reader.get_case(c) for c in reader.list_cases("driver", out_stream=None)]
    assert len(cases) == len(ev) == 22
    for k, case in enumerate(cases):
        assert bool(case.success) == bool(ev.success[k])
        info = json.loads(case.msg)["daimyo_bo"]
        assert info["iteration"] == ev.iteration[k]
        np.testing.assert_array_equal(info["u"], ev.U[k])
        np.testing.assert_allclose(case.get_design_vars()["x1"], ev.X[k, :1])
        if case.success:
            assert case.get_objectives()["f"][0] == ev.Y[k, 0]
        else:
            assert "AnalysisError" in info["error"]
        if info["iteration"] > 0:
            assert info["hyper"]["obj"][0]["theta"]  # the warm start a resume needs


def test_failed_cases_record_nan_never_the_previous_designs_values(tmp_path):
    path = tmp_path / "cases.sql"
    prob, _ = branin_problem(recorder=path, unit=True, fail_disk=True, max_evaluations=16,
                             seed=2)
    prob.model.add_constraint("g", upper=1.8)
    prob.driver.recording_options["includes"] = ["g"]
    prob.setup()
    prob.run_driver()
    prob.cleanup()
    reader = om.CaseReader(str(path))
    cases = [reader.get_case(c) for c in reader.list_cases("driver", out_stream=None)]
    ok = [bool(c.success) for c in cases]
    assert any(ok) and not all(ok)
    # a failed case right after a successful one: its values must not be the successful one's
    assert any(not b and a for a, b in zip(ok, ok[1:]))
    for case in cases:
        f = case.get_objectives()["f"][0]
        g = case.get_constraints()["g"][0]
        info = json.loads(case.msg)["daimyo_bo"]
        if case.success:
            assert np.isfinite(f) and np.isfinite(g) and not info["error"]
        else:
            assert np.isnan(f) and np.isnan(g), (case.counter, f, g)
            assert np.isnan(case.get_val("g")[0])
            assert "inside the failure disk" in info["error"]
    # the driver's own data (what a resume reads) is unaffected
    ev = prob.driver.evaluated
    assert np.all(np.isfinite(ev.Y[ev.success]))


@pytest.mark.parametrize("q", [1, 2])
def test_resumed_run_equals_uninterrupted_run(tmp_path, q):
    opts = dict(unit=True, fail_disk=True, max_evaluations=28, seed=4, q=q, stop_fraction=0.0)
    full, _ = branin_problem(recorder=tmp_path / "full.sql", **opts)
    full.run_driver()
    full.cleanup()
    a = full.driver.evaluated

    path = tmp_path / "cases.sql"
    killed, _ = branin_problem(recorder=path, stop_after=21, **opts)
    with pytest.raises(KeyboardInterrupt):
        killed.run_driver()
    killed.cleanup()

    resumed, comp = branin_problem(recorder=path, resume=True, **opts)
    resumed.run_driver()
    resumed.cleanup()
    b = resumed.driver.evaluated
    assert comp.n_calls == 28 - 21  # no recorded case evaluated again
    np.testing.assert_array_equal(a.U, b.U)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.Y, b.Y)
    np.testing.assert_array_equal(a.success, b.success)
    np.testing.assert_array_equal(a.iteration, b.iteration)
    assert full.driver.hypervolume_history == resumed.driver.hypervolume_history
    # the file holds the whole history again
    reader = om.CaseReader(str(path))
    assert len(reader.list_cases("driver", out_stream=None)) == 28


def test_resume_without_a_file_starts_a_new_run(tmp_path):
    prob, comp = branin_problem(recorder=tmp_path / "new.sql", resume=True, max_evaluations=18)
    prob.run_driver()
    assert comp.n_calls == 18


def test_unbounded_design_variable_is_refused():
    prob = om.Problem()
    prob.model.add_subsystem("c", om.ExecComp("f = x**2"), promotes=["*"])
    prob.model.add_design_var("x", lower=-1.0)
    prob.model.add_objective("f")
    prob.driver = DaimyoBODriver()
    prob.setup()
    with pytest.raises(ValueError, match="'x' is unbounded.*upper="):
        prob.run_driver()


def test_constrained_problem_finds_the_constrained_optimum():
    # min (x - 0.7)^2 + (y - 0.2)^2  s.t.  x + y >= 1.2: optimum (0.85, 0.35), f = 0.045
    prob = om.Problem()
    prob.model.add_subsystem("c", om.ExecComp(["f = (x - 0.7)**2 + (y - 0.2)**2", "s = x + y"]),
                             promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.model.add_design_var("y", lower=0.0, upper=1.0)
    prob.model.add_objective("f")
    prob.model.add_constraint("s", lower=1.2)
    prob.driver = DaimyoBODriver(max_evaluations=35, seed=0, stop_fraction=0.0)
    prob.setup()
    assert prob.run_driver().success
    best = prob.driver.best()
    assert best["constraints"]["s"][0] >= 1.2
    assert best["objectives"]["f"][0] == pytest.approx(0.045, abs=3e-3)
    ev = prob.driver.evaluated
    np.testing.assert_array_equal(ev.feasible, ev.success & (ev.G[:, 0] >= 1.2))


def test_maximisation_through_a_negative_scaler():
    prob = om.Problem()
    prob.model.add_subsystem("c", om.ExecComp("f = -(x - 0.3)**2 + 2"), promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.model.add_objective("f", scaler=-1.0)
    prob.driver = DaimyoBODriver(max_evaluations=14, seed=0)
    prob.setup()
    prob.run_driver()
    assert prob.driver.best()["objectives"]["f"][0] == pytest.approx(2.0, abs=1e-3)


def test_batch_proposals_are_distinct_and_budget_is_respected():
    prob, comp = branin_problem(max_evaluations=29, seed=5, q=4, stop_fraction=0.0)
    prob.run_driver()
    ev = prob.driver.evaluated
    assert len(ev) == comp.n_calls == 29
    counts = np.bincount(ev.iteration)
    assert counts[0] == 17 and np.all(counts[1:-1] == 4) and counts[-1] == 29 - 17 - 8
    for t in range(1, ev.iteration.max() + 1):
        u = ev.U[ev.iteration == t]
        dist = np.linalg.norm(u[:, None] - u[None], axis=2) + np.eye(len(u))
        assert dist.min() > BOSettings().min_distance
    assert prob.driver.best()["objectives"]["f"][0] - BRANIN_MIN < 5e-2


def test_constant_liar_batch_runs():
    prob, _ = branin_problem(max_evaluations=25, seed=6, q=4, batch_strategy="constant_liar",
                             stop_fraction=0.0)
    prob.run_driver()
    assert prob.driver.best()["objectives"]["f"][0] < 2.0


def test_non_finite_outputs_are_failures():
    prob, _ = branin_problem(nan_region=True, max_evaluations=24, seed=0)
    prob.run_driver()
    ev = prob.driver.evaluated
    u1 = ev.U[:, 0]
    np.testing.assert_array_equal(ev.success, u1 <= 0.8)


def test_stop_fraction_stops_early():
    prob, _ = branin_problem(max_evaluations=200, seed=0, stop_fraction=0.5)
    prob.run_driver()
    assert prob.driver.stop_reason == "acquisition below stop_fraction"
    assert len(prob.driver.evaluated) < 200


def test_failed_run_reports_failure_and_writes_nothing_to_stdout(capfd):
    prob = om.Problem()

    class AlwaysFails(om.ExplicitComponent):
        def setup(self):
            self.add_input("x", 0.0)
            self.add_output("f", 0.0)

        def compute(self, inputs, outputs):
            raise om.AnalysisError("never works")

    prob.model.add_subsystem("c", AlwaysFails(), promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.model.add_objective("f")
    prob.driver = DaimyoBODriver(max_evaluations=10, seed=0)
    prob.setup()
    capfd.readouterr()
    result = prob.run_driver()
    assert not result.success
    assert not np.any(prob.driver.evaluated.success)
    assert prob.driver.best() is None
    assert capfd.readouterr().out == ""


class _FailsBelow(om.ExplicitComponent):
    """f = (x - 0.95)^2, failing (AnalysisError) for x < ``threshold``."""

    def initialize(self):
        self.options.declare("threshold", types=float)

    def setup(self):
        self.add_input("x", 0.0)
        self.add_output("f", 0.0)

    def compute(self, inputs, outputs):
        if inputs["x"][0] < self.options["threshold"]:
            raise om.AnalysisError("fails here")
        outputs["f"] = (inputs["x"][0] - 0.95) ** 2


def _fails_below(threshold, **driver_options):
    prob = om.Problem()
    prob.model.add_subsystem("c", _FailsBelow(threshold=threshold), promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.model.add_objective("f")
    prob.driver = DaimyoBODriver(seed=0, **driver_options)
    prob.setup()
    return prob


def test_give_up_after_an_initial_design_that_all_failed():
    # everything fails: the run ends after its 5 initial evaluations, not its 12
    prob = _fails_below(2.0, n_initial=5, max_evaluations=12, give_up_after_initial=True)
    assert not prob.run_driver().success
    assert len(prob.driver.evaluated) == 5
    assert prob.driver.stop_reason == "no success in the initial design"
    # without the option the same problem spends its whole budget
    prob = _fails_below(2.0, n_initial=5, max_evaluations=12)
    prob.run_driver()
    assert len(prob.driver.evaluated) == 12


def test_give_up_does_not_fire_when_the_initial_design_has_a_success():
    prob = _fails_below(0.5, n_initial=5, max_evaluations=10, give_up_after_initial=True)
    assert prob.run_driver().success
    ev = prob.driver.evaluated
    assert np.any(ev.success[:5]) and len(ev) == 10
    assert prob.driver.stop_reason != "no success in the initial design"


def test_inner_tuner_in_a_nested_subproblem(capfd):
    from daimyo_mdao import nesting

    def inner_factory():
        inner = om.Problem()
        inner.model.add_subsystem(
            "c", om.ExecComp("f = (k - a)**2 + 0.1", a=0.0), promotes=["*"])
        inner.model.add_design_var("k", lower=-2.0, upper=2.0)
        inner.model.add_objective("f")
        inner.driver = DaimyoBODriver(max_evaluations=12, seed=0)
        return inner

    outer = om.Problem()
    outer.model.add_subsystem("tune", nesting.SubproblemComp(
        problem_factory=inner_factory, inputs={"a": "a"}, outputs={"f_best": "f", "k_best": "k"}),
        promotes=["*"])
    outer.setup()
    capfd.readouterr()
    for a in (-1.0, 0.7):
        outer.set_val("a", a)
        outer.run_model()
        assert outer.get_val("k_best")[0] == pytest.approx(a, abs=0.05)
        assert outer.get_val("f_best")[0] == pytest.approx(0.1, abs=3e-3)
    assert capfd.readouterr().out == ""


def dtlz2_three_objectives(**driver_options):
    # DTLZ2 with three objectives: front on the unit sphere's positive octant
    prob = om.Problem()
    prob.model.add_subsystem("c", om.ExecComp(
        ["f1 = (1 + (x3 - 0.5)**2) * cos(x1 * pi / 2) * cos(x2 * pi / 2)",
         "f2 = (1 + (x3 - 0.5)**2) * cos(x1 * pi / 2) * sin(x2 * pi / 2)",
         "f3 = (1 + (x3 - 0.5)**2) * sin(x1 * pi / 2)"]), promotes=["*"])
    for name in ("x1", "x2", "x3"):
        prob.model.add_design_var(name, lower=0.0, upper=1.0)
    for name in ("f1", "f2", "f3"):
        prob.model.add_objective(name)
    prob.driver = DaimyoBODriver(seed=0, stop_fraction=0.0, **driver_options)
    prob.setup()
    prob.run_driver()
    return prob


def test_three_objectives_closed_form_hei():
    prob = dtlz2_three_objectives(max_evaluations=40)
    records = prob.driver._records
    assert {r.mode for r in records[28:]} == {"hei"}
    hist = prob.driver.hypervolume_history
    assert len(hist) == 40 - 28 + 1 and hist[-1] > hist[0]
    # the BO proposals sit close to the front (radius 1), closer than the Sobol points
    r = np.linalg.norm(prob.driver.evaluated.Y, axis=1)
    assert np.median(r[28:]) < np.median(r[:28])
    assert np.median(r[28:]) < 1.05


def test_three_objectives_monte_carlo_hei():
    prob = dtlz2_three_objectives(n_initial=10, max_evaluations=13,
                                  settings=BOSettings(hei="mc", n_mc_samples=32))
    assert {r.mode for r in prob.driver._records[10:]} == {"hei"}
    assert np.all(np.isfinite([r.log_acq for r in prob.driver._records[10:]]))


def test_noisy_objective_noise_is_estimated_and_optimum_found():
    class Noisy(om.ExplicitComponent):
        def setup(self):
            self.add_input("x", 0.0)
            self.add_input("y", 0.0)
            self.add_output("f", 0.0)
            self.rng = np.random.default_rng(123)

        def compute(self, inputs, outputs):
            x, y = float(inputs["x"][0]), float(inputs["y"][0])
            outputs["f"] = (x - 0.3) ** 2 + (y - 0.6) ** 2 + 0.02 * self.rng.standard_normal()

    prob = om.Problem()
    prob.model.add_subsystem("c", Noisy(), promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.model.add_design_var("y", lower=0.0, upper=1.0)
    prob.model.add_objective("f")
    prob.driver = DaimyoBODriver(max_evaluations=40, seed=0, stop_fraction=0.0)
    prob.setup()
    prob.run_driver()
    ev = prob.driver.evaluated
    records = prob.driver._records
    noise = records[-1].hyper["obj"][0]["noise"]
    assert noise > 1e-4  # the regressive kriging found the Monte-Carlo-like noise
    # the last proposals cluster around the true minimiser (0.3, 0.6)
    late = ev.X[-10:]
    assert np.median(np.linalg.norm(late - [0.3, 0.6], axis=1)) < 0.1


def test_settings_are_validated():
    with pytest.raises(ValueError, match="hei"):
        BOSettings(hei="approximate")
    with pytest.raises(ValueError, match="noise_bounds"):
        BOSettings(noise_bounds=(1.0, 0.1))


def test_initial_points_are_evaluated_first_and_validated():
    # a known optimum of Branin given as a warm start is the first case and the best
    pts = [{"x1": np.pi, "x2": 2.275}, [9.42478, 2.475]]
    prob, _ = branin_problem(n_initial=5, max_iterations=0, seed=3, initial_points=pts)
    prob.run_driver()
    ev = prob.driver.evaluated
    assert len(ev) == 5
    assert np.allclose(ev.X[0], [np.pi, 2.275]) and np.allclose(ev.X[1], [9.42478, 2.475])
    assert prob.driver.best()["objectives"]["f"][0] == pytest.approx(BRANIN_MIN, abs=1e-4)
    # the remaining initial points are still the Sobol ones of the same seed
    ref, _ = branin_problem(n_initial=5, max_iterations=0, seed=3)
    ref.run_driver()
    assert np.allclose(ev.X[2:], ref.driver.evaluated.X[2:])
    bad, _ = branin_problem(n_initial=5, max_iterations=0, initial_points=[[50.0, 1.0]])
    with pytest.raises(ValueError, match="outside the design variable bounds"):
        bad.run_driver()


def test_progress_lines_count_designs_failures_hypervolume_and_time_left(capfd):
    prob = om.Problem()
    prob.model.add_subsystem("zdt1", ZDT1Comp(), promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.model.add_objective("f1")
    prob.model.add_objective("f2")
    prob.driver = DaimyoBODriver(n_initial=6, max_iterations=3, seed=0, verbose=True,
                                 ref_point=[1.1, 11.0])
    prob.setup()
    capfd.readouterr()
    prob.run_driver()
    lines = [ln for ln in capfd.readouterr().err.splitlines() if " | " in ln]
    assert len(lines) == 9
    # the initial design's own time left, then (from the second iteration, once one
    # iteration is timed) the budget's
    assert "1/9 designs, 0 failed" in lines[0]
    assert re.search(r"initial design about \d+:\d\d:\d\d left", lines[0])
    assert "left" not in lines[6]
    assert re.search(r", about \d+:\d\d:\d\d left", lines[7]) and "initial" not in lines[7]
    last = lines[-1]
    assert "9/9 designs, 0 failed" in last and "left" not in last
    hv = float(last.split("hypervolume ")[1].split(",")[0])
    assert hv == pytest.approx(prob.driver.hypervolume_history[-1], rel=1e-3)
    assert re.search(r"elapsed \d+:\d\d:\d\d", last)
