"""``benchmarks/same_run.py``: whether a repeat of a run is the recorded run, bit for bit."""

import json
import sys
from pathlib import Path

import numpy as np
import openmdao.api as om

from daimyo_mdao.drivers import DaimyoBODriver

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import same_run  # noqa: E402


class _Branin(om.ExplicitComponent):
    """Branin on the unit square; fails (NaN) inside a disk, as a crash would."""

    def setup(self):
        self.add_input("x", np.zeros(2))
        self.add_output("f", 0.0)

    def compute(self, inputs, outputs):
        u = inputs["x"]
        if np.hypot(u[0] - 0.5, u[1] - 0.5) < 0.2:
            raise om.AnalysisError("inside the failure disk")
        x1, x2 = 15.0 * u[0] - 5.0, 15.0 * u[1]
        outputs["f"] = ((x2 - 5.1 / (4 * np.pi**2) * x1**2 + 5 / np.pi * x1 - 6) ** 2
                        + 10 * (1 - 1 / (8 * np.pi)) * np.cos(x1) + 10)


def _run(folder: Path, seed: int, evaluations: int, mean: float = 1.0) -> Path:
    folder.mkdir(parents=True)
    prob = om.Problem(name=f"same_run_{folder.name}")
    prob.model.add_subsystem("b", _Branin(), promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.model.add_objective("f")
    prob.driver = DaimyoBODriver(n_initial=8, max_evaluations=evaluations, seed=seed)
    prob.driver.add_recorder(om.SqliteRecorder(str(folder / "cases.sql")))
    prob.setup()
    prob.run_driver()
    prob.cleanup()
    (folder / "baseline.json").write_text(json.dumps({"mean": mean, "time_s": float(seed)}))
    return folder


def test_a_repeat_stopped_early_is_the_recorded_run(tmp_path):
    recorded = _run(tmp_path / "a", seed=3, evaluations=14)
    repeat = _run(tmp_path / "b", seed=3, evaluations=11)
    res = same_run.compare(recorded, repeat)
    assert res["cases_a"] == 14 and res["cases_b"] == 11
    assert res["common"] == res["equal"] == 11 and res["differences"] == {}
    assert res["baseline_equal"] is True          # the baseline's wall time is left out
    assert res["only_in_b"] == []
    assert same_run.main([str(recorded), str(repeat)]) == 0


def test_another_seed_differs_case_by_case_and_says_what(tmp_path, capsys):
    recorded = _run(tmp_path / "a", seed=3, evaluations=12)
    other = _run(tmp_path / "b", seed=4, evaluations=13, mean=2.0)
    res = same_run.compare(recorded, other)
    assert res["common"] == 12 and res["equal"] < 12
    assert res["first_difference"] == "0/0"       # the Sobol sequence's scramble differs
    assert any(d.startswith("x (largest relative difference") for d in
               res["differences"]["0/0"])
    assert res["baseline_equal"] is False
    assert res["only_in_b"] == ["5/0"]            # 8 + 4 iterations, then the 5th
    assert same_run.main([str(recorded), str(other)]) == 1
    out = capsys.readouterr().out
    assert "DIFFERS" in out and "case 0/0 (iteration/index) differs" in out


def test_a_folder_without_cases_is_refused(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert same_run.main([str(tmp_path / "empty"), str(tmp_path / "empty")]) == 2
    assert "holds no cases.sql" in capsys.readouterr().err
