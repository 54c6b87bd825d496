"""The problem file: round trips, partial files, and the problem reaching every block.

A problem file is the user's way to point the framework at their own drone; these
tests check that what the file says is what the model computes (masses, limits,
fixed variables, missions), and that the examples' problems build and show in
OpenMDAO's own tools.
"""

import base64
import json
import math
import re
import subprocess
import sys
import zlib
from pathlib import Path

import openmdao.api as om
import pytest

from daimyo_mdao.cli import main
from daimyo_mdao.components.geometry.mass import geometry_and_mass
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.problem_file import load_problem, problem_to_dict, write_problem
from daimyo_mdao.problems.problem_spec import ProblemSpec
from daimyo_mdao.problems.tailsitter_architecture import (
    architecture_for,
    outer_subsystem_names,
)

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
sys.path.insert(0, str(EXAMPLES))
import big_drone  # noqa: E402
import tailsitter_fifth_mission  # noqa: E402

OPENMDAO = str(Path(sys.executable).with_name("openmdao"))


def assert_same_problem(a: ProblemSpec, b: ProblemSpec) -> None:
    """Equal problems; angles pass through degrees in the file, so floats to 1e-12."""

    def same(x, y, where):
        if isinstance(x, dict):
            assert isinstance(y, dict) and sorted(x) == sorted(y), where
            for k in x:
                same(x[k], y[k], f"{where}.{k}")
        elif isinstance(x, (list, tuple)):
            assert len(x) == len(y), where
            for i, (u, v) in enumerate(zip(x, y)):
                same(u, v, f"{where}[{i}]")
        elif isinstance(x, float):
            assert y == pytest.approx(x, rel=1e-12, abs=1e-12), where
        else:
            assert x == y, where

    same(problem_to_dict(a), problem_to_dict(b), "problem")


def _baseline_mass(spec: ProblemSpec) -> float:
    return float(geometry_and_mass(spec.baseline_design, spec.mass_model, params=spec.mass,
                                   variables=spec.variable_map)["m"])


def test_paper_problem_file_round_trip(tmp_path, capsys):
    path = tmp_path / "paper.toml"
    assert main(["problem", "--write", str(path)]) == 0
    text = path.read_text()
    # angles are written in degrees: the paper's 15 deg elevon limit reads as 15
    assert re.search(r"^elevon_limit = 15(\.0)?$", text, re.M), text[:2000]
    assert_same_problem(load_problem(path), ProblemSpec.paper())
    capsys.readouterr()
    assert main(["problem", "--check", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["missions"] == ["cruise", "turn", "takeoff", "landing"]
    assert len(info["free_variables"]) == 12 and info["fixed_variables"] == {}


@pytest.mark.parametrize("spec", [big_drone.problem(), tailsitter_fifth_mission.problem()],
                         ids=["big_drone", "fifth_mission"])
def test_example_problems_round_trip(spec, tmp_path):
    path = write_problem(spec, tmp_path / f"{spec.name}.toml")
    back = load_problem(path)
    assert_same_problem(back, spec)
    # a second round trip is exact: the file is a fixed point
    again = load_problem(write_problem(back, tmp_path / "again.toml"))
    assert (tmp_path / "again.toml").read_text() == path.read_text()
    assert again == back


def test_a_partial_file_changes_only_what_it_names(tmp_path):
    path = tmp_path / "heavier.toml"
    path.write_text('[problem]\nname = "heavier"\n\n[vehicle]\navionics_mass = 1.0\n'
                    'elevon_limit = 20.0\n\n[design_variables.c_tip]\nfixed = 0.15\n')
    spec = load_problem(path)
    paper = ProblemSpec.paper()
    assert spec.name == "heavier"
    assert spec.limits.elevon == pytest.approx(math.radians(20.0))
    assert spec.limits.thrust_max == paper.limits.thrust_max
    assert spec.fixed_values == {"c_tip": 0.15}
    assert [v.name for v in spec.free_variables] == [
        v.name for v in paper.variables if v.name != "c_tip"]
    assert spec.missions == paper.missions and spec.gains == paper.gains
    # the avionics are a point mass: 0.5 kg more avionics is 0.5 kg more vehicle
    same_planform = spec.replace(fixed=())
    assert _baseline_mass(same_planform) - _baseline_mass(paper) == pytest.approx(0.5,
                                                                                  abs=1e-12)


def test_geometry_command_reads_the_problem_file(tmp_path, capsys):
    path = tmp_path / "heavier.toml"
    path.write_text("[vehicle]\navionics_mass = 1.0\n")
    capsys.readouterr()
    assert main(["geometry", "--json"]) == 0
    paper = json.loads(capsys.readouterr().out)
    assert main(["geometry", "--json", "--problem", str(path)]) == 0
    heavier = json.loads(capsys.readouterr().out)
    assert heavier["m"] - paper["m"] == pytest.approx(0.5, abs=1e-9)
    # the avionics are a point mass at the cog: the inertia about the cog is unchanged
    assert heavier["I_yy"] == pytest.approx(paper["I_yy"], rel=1e-12)
    assert heavier["x_cog"] == pytest.approx(paper["x_cog"], rel=1e-12)


def test_fixed_variable_leaves_the_design_space(tmp_path):
    from daimyo_mdao.problems.daimyo_tailsitter import build_problem

    spec = ProblemSpec.paper().replace(fixed=(("c_tip", 0.15), ("gamma_tip", -4.0)))
    prob = build_problem(Budget.tiny(), 0, problem=spec, verbose=False)
    prob.setup()
    prob.final_setup()
    desvars = prob.model.get_design_vars()
    names = {meta["name"] for meta in desvars.values()}
    assert "c_tip" not in names and "gamma_tip" not in names and len(names) == 10
    assert float(prob.get_val("c_tip", units="m")[0]) == pytest.approx(0.15)
    assert float(prob.get_val("gamma_tip", units="deg")[0]) == pytest.approx(-4.0)


def test_a_new_mission_gets_its_own_blocks():
    spec = tailsitter_fifth_mission.problem()
    assert spec.mission_names[-1] == "cruise200"
    names = outer_subsystem_names(spec.mission_names)
    assert "bc_cruise200" in names and "ocp_cruise200" in names
    arch = architecture_for(spec.mission_names)
    assert any("cruise200" in str(getattr(b, "name", b)) for b in arch.blocks)


def _n2_model(html: str) -> dict:
    found = re.search(r'var compressedModel = "([^"]+)"', html)
    assert found, "no model data in the N2 page"
    return json.loads(zlib.decompress(base64.b64decode(found.group(1))))


@pytest.mark.parametrize("script, expect", [
    ("tailsitter_fifth_mission.py", "ocp_cruise200"),
    ("big_drone.py", "ocp_landing"),
])
def test_openmdao_n2_of_the_examples(script, expect, tmp_path):
    proc = subprocess.run([OPENMDAO, "n2", "--no_browser", "-o", str(tmp_path / "n2.html"),
                           str(EXAMPLES / script)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    model = _n2_model((tmp_path / "n2.html").read_text())
    assert model["driver"]["name"] == "DaimyoBODriver"
    names = [c["name"] for c in model["tree"]["children"]]
    assert expect in names, names
    # the script stopped after the setup: no run folder was made
    assert sorted(p.name for p in tmp_path.iterdir()) == ["n2.html"]


def test_big_drone_bounds_reach_the_driver():
    prob = big_drone.build_problem()
    prob.setup()
    prob.final_setup()
    dv = {meta["name"]: meta for meta in prob.model.get_design_vars().values()}
    lo, hi = dv["y_tip"]["lower"], dv["y_tip"]["upper"]
    scaled = {k: dv["y_tip"].get(k) for k in ("scaler", "adder")}
    # driver bounds are scaled; undo the scaling to compare with the file's metres
    scaler = scaled["scaler"] or 1.0
    adder = scaled["adder"] or 0.0
    assert lo / scaler - adder == pytest.approx(0.65)
    assert hi / scaler - adder == pytest.approx(0.80)


CRUISE200 = """
[missions.cruise200]
description = "200 m level flight at 100 m altitude"
path = "hermite"
p_in = [0.0, 0.0, 100.0]
v_in = [20.0, 0.0, 0.0]
p_out = [200.0, 0.0, 100.0]
v_out = [20.0, 0.0, 0.0]

[missions.cruise200.free.V]
lower = 10.0
upper = 45.0
initial = 20.0
units = "m/s"

[missions.cruise200.free.T]
lower = 2.0
upper = 40.0
initial = 10.0
"""


#: The smallest budget a run accepts: 2 Sobol designs and the baseline, no BO iteration,
#: two tuning candidates of one sample each (a smoke test of the wiring, in seconds).
SMOKE_BUDGET = """name = "smoke"
n_initial = 2
max_iterations = 0
n_samples = 2
tuning_initial = 2
tuning_iterations = 0
tuning_samples = 1
aero_doe = 40
trajectory_nodes = 31
"""


def _smoke_budget(folder: Path) -> Path:
    path = folder / "smoke.toml"
    path.write_text(SMOKE_BUDGET)
    return path


def test_run_of_an_edited_problem_file(tmp_path):
    """The issue's user path: write the paper's file, widen y_tip, add a mission, run."""
    path = tmp_path / "p.toml"
    assert main(["problem", "--write", str(path)]) == 0
    text = path.read_text()
    block = re.search(r"\[design_variables\.y_tip\]\n(?:.*\n)*?upper = [0-9.]+\n", text)
    assert block, "no [design_variables.y_tip] table with an upper bound"
    text = text.replace(block.group(0), re.sub(r"upper = [0-9.]+", "upper = 0.7",
                                               block.group(0)))
    path.write_text(text + CRUISE200)
    spec = load_problem(path)
    assert spec.variable_map["y_tip"].upper == 0.7
    assert spec.mission_names == ("cruise", "turn", "takeoff", "landing", "cruise200")
    out = tmp_path / "out"
    assert main(["run", "--problem", str(path), "--budget", str(_smoke_budget(tmp_path)),
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["missions"] == list(spec.mission_names)
    meta = json.loads((out / "run.json").read_text())
    assert meta["problem_file"]["design_variables"]["y_tip"]["upper"] == 0.7
    assert (out / "xdsm.tex").is_file()
    tikz = (out / "xdsm.tikz").read_text()
    assert "ocp_cruise200" in tikz.replace(r"\_", "_") and "bc_cruise200" in tikz.replace(
        r"\_", "_")
    gap = summary["reality_gap"]
    if summary["baseline"]["success"]:
        assert "cruise200" in gap["baseline"]
        assert gap["baseline"]["cruise200"]["thrust_integral_reference"] > 0


@pytest.mark.parametrize("script", ["tailsitter_fifth_mission.py", "big_drone.py"])
def test_examples_run_on_a_smoke_budget(script, tmp_path):
    out = tmp_path / "out"
    budget_file = _smoke_budget(tmp_path)
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), "--budget", str(budget_file),
                           "--out", str(out)], capture_output=True, text=True, cwd=tmp_path,
                          timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    budget = Budget.named(budget_file)
    assert summary["n_evaluations"] == budget.n_initial + budget.max_iterations
    spec = (tailsitter_fifth_mission if script.startswith("tailsitter") else big_drone).problem()
    assert summary["missions"] == list(spec.mission_names)
    assert summary["problem"] == spec.name
    # every evaluated design lies in the example's own bounds
    cr = om.CaseReader(str(out / "cases.sql"))
    var = spec.variable_map
    for case in cr.get_cases("driver"):
        for n in ("y_tip", "c_tip"):
            v = float(case.get_val(n, units="m")[0])
            assert var[n].lower - 1e-9 <= v <= var[n].upper + 1e-9, (n, v)
