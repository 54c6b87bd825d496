"""Fault isolation at the outer level: a recorded run survives a hang and a crash inside AVL.

The run goes through :func:`run_daimyo` (run folder, baseline, outer
``DaimyoBODriver``, recorder, summary) with a small stand-in problem: the real
geometry and AVL aero blocks, and two cheap objectives taken from the aero
results (so that a design evaluation costs about a second, not a minute). The
aero block is the tests' ``FaultyAVLAeroComp`` (``tests/components/faulty_aero.py``):
its ``fault_injection`` spec makes the third design it sees hang inside the worker
and the fourth one abort it (through ``AeroOptions.avl_entry_point``).
"""

import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.aero.analysis import aero_analysis, default_worker
from daimyo_mdao.components.aero.options import AeroOptions
from daimyo_mdao.components.design import (
    DESIGN_VARIABLE_NAMES,
    DESIGN_VARIABLES,
    GAIN_NAMES,
    preset_design,
    preset_gains,
)
from daimyo_mdao.components.geometry.comp import GeometryMassComp
from daimyo_mdao.drivers import DaimyoBODriver
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.run import read_cases, run_daimyo

sys.path.insert(0, str(Path(__file__).parents[1] / "components"))
from faulty_aero import FaultyAVLAeroComp  # noqa: E402

TIMEOUT = 8.0  # a warm AVL call with 20 DoE states takes under 1 s
GEOMETRY_TO_AERO = ("x_le", "y_le", "z_le", "chord", "twist", "S", "b", "c", "x_cog", "z_cog",
                    "ldelta_x", "ldelta_y")


def _builder(faults):
    def build(budget, seed):
        prob = om.Problem(reports=False)
        model = prob.model
        model.add_subsystem("geometry", GeometryMassComp(),
                            promotes_inputs=list(DESIGN_VARIABLE_NAMES))
        opts = AeroOptions(n_doe=20, timeout=TIMEOUT, seed=seed)
        model.add_subsystem("aero", FaultyAVLAeroComp(aero_options=opts, fault_injection=faults))
        for n in GEOMETRY_TO_AERO:
            model.connect(f"geometry.{n}", f"aero.{n}")
        model.connect("f_con", "aero.f_con")
        # stand-ins for the two objectives (names as the real problem's, so that the
        # run's summary reads them): drag area at the operating point, and -K_L
        model.add_subsystem("objectives", om.ExecComp(
            ["thrust_mean = 1000.0 * K_D", "thrust_variance = -K_L"],
            K_D={"units": "kg/m"}, K_L={"units": "kg/m"}), promotes_outputs=["*"])
        model.connect("aero.K_D", "objectives.K_D")
        model.connect("aero.K_L", "objectives.K_L")
        # stand-in for the tuned gains the run records with every design
        model.add_subsystem("tuning", om.IndepVarComp(
            "gains", val=np.array([preset_gains("baseline")[n] for n in GAIN_NAMES])))
        for n in DESIGN_VARIABLE_NAMES:
            spec = DESIGN_VARIABLES[n]
            model.add_design_var(n, lower=spec.lower, upper=spec.upper, units=spec.units)
        model.add_objective("thrust_mean")
        model.add_objective("thrust_variance")
        prob.driver = DaimyoBODriver(n_initial=budget.n_initial,
                                     max_iterations=budget.max_iterations, seed=seed)
        return prob

    return build


def test_run_survives_a_hang_and_a_crash_in_avl(tmp_path):
    budget = Budget(name="faults", n_initial=5, max_iterations=0)
    out = tmp_path / "run"
    # build the AVL solver in the run's worker first (a fresh worker's first call is slower)
    aero_analysis(preset_design("baseline"), AeroOptions(n_doe=20, timeout=120.0),
                  worker=default_worker(TIMEOUT))
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # aero calls: 1 baseline, 2-6 the five initial designs; 3 hangs, 4 aborts
        assert run_daimyo(budget, out, seed=3, problem_name="faults",
                          builder=_builder("hang:3,crash:4")) == 0
    elapsed = time.perf_counter() - t0
    rows = read_cases(out / "cases.sql")
    assert [r["success"] for r in rows] == [True, False, False, True, True]
    reader = om.CaseReader(str(out / "cases.sql"))
    cases = [reader.get_case(c) for c in reader.list_cases("driver", out_stream=None)]
    errors = [json.loads(c.msg)["daimyo_bo"]["error"] for c in cases]
    assert "did not answer within" in errors[1] and "worker killed" in errors[1]
    assert "worker died" in errors[2]
    # read the OpenMDAO way, a failed case holds NaN, never the previous design's numbers
    for case, flew in zip(cases, [True, False, False, True, True]):
        objs = np.concatenate([np.ravel(v) for v in case.get_objectives().values()])
        assert bool(case.success) is flew
        assert np.all(np.isfinite(objs)) if flew else np.all(np.isnan(objs)), (case.name, objs)
    assert cases[1].timestamp - cases[0].timestamp >= 0.95 * TIMEOUT
    assert cases[2].timestamp - cases[1].timestamp < TIMEOUT
    for r in rows[3:]:
        assert np.isfinite(r["mean"]) and r["variance"] < 0.0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_evaluations"] == 5 and summary["n_failed"] == 2
    assert summary["baseline"]["success"] is True
    assert elapsed < TIMEOUT + 120.0
