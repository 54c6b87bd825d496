"""Fault isolation of the aero block: a hang or crash inside AVL costs one design, not the run.

The faults are injected inside the AVL worker process through the aero block's
``AeroOptions.avl_entry_point``, pointed at the failing entry points of
``avl_faults.py`` (the n-th design of a ``faulty_aero.FaultyAVLAeroComp`` hangs in
the worker, or the worker aborts, exits as a Fortran STOP does, or segfaults).
"""

import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

from daimyo_mdao.components.aero.analysis import aero_analysis, default_worker
from daimyo_mdao.components.aero.options import DEFAULT_AVL_ENTRY_POINT, AeroOptions
from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, DESIGN_VARIABLES, preset_design
from daimyo_mdao.components.geometry.comp import GeometryMassComp
from daimyo_mdao.errors import BadInputError

sys.path.insert(0, str(Path(__file__).parent))
from avl_faults import fault_entry_point, fault_for_call, parse_faults  # noqa: E402
from faulty_aero import FaultyAVLAeroComp  # noqa: E402

# A unique timeout gives these tests their own AVL worker (default_worker is keyed by it).
# A normal call with 20 DoE states takes under 1 s on a warm worker (about 2 s for a fresh
# worker's first call, which builds the AVL solver); the margin covers a loaded machine.
TIMEOUT = 8.0
GEOMETRY_TO_AERO = ("x_le", "y_le", "z_le", "chord", "twist", "S", "b", "c", "x_cog", "z_cog",
                    "ldelta_x", "ldelta_y")


class _DOEDriver(om.DOEDriver):
    """DOEDriver whose recorded cases carry the success flag and message.

    OpenMDAO 3.45's DOEDriver computes them per case but records the default
    metadata (always success = 1); pass its own on.
    """

    def _get_recorder_metadata(self, case_name):
        meta = super()._get_recorder_metadata(case_name)
        meta.update(getattr(self, "_metadata", {}))
        return meta


def _designs():
    base, d1 = preset_design("baseline"), preset_design("design1")
    mid = {n: 0.5 * (base[n] + d1[n]) for n in DESIGN_VARIABLE_NAMES}
    return [base, d1, mid, {**base, "c_tip": 0.9 * base["c_tip"]}]


def _warm_worker():
    """The tests' AVL worker with its solver built (a fresh worker's first call is slower)."""
    worker = default_worker(TIMEOUT)
    aero_analysis(preset_design("baseline"), AeroOptions(n_doe=20, timeout=120.0), worker=worker)
    return worker


def _doe_problem(options, faults, designs, rec_path):
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("geometry", GeometryMassComp(),
                             promotes_inputs=list(DESIGN_VARIABLE_NAMES))
    prob.model.add_subsystem("aero", FaultyAVLAeroComp(aero_options=options,
                                                       fault_injection=faults))
    for n in GEOMETRY_TO_AERO:
        prob.model.connect(f"geometry.{n}", f"aero.{n}")
    prob.model.connect("f_con", "aero.f_con")
    for n in DESIGN_VARIABLE_NAMES:
        spec = DESIGN_VARIABLES[n]
        prob.model.add_design_var(n, lower=spec.lower, upper=spec.upper, units=spec.units)
    prob.model.add_objective("aero.C_D_star")
    cases = [[(n, d[n]) for n in DESIGN_VARIABLE_NAMES] for d in designs]
    prob.driver = _DOEDriver(om.ListGenerator(cases))
    prob.driver.recording_options["includes"] = ["aero.K_L", "aero.K_D", "aero.alpha_star"]
    prob.driver.add_recorder(om.SqliteRecorder(str(rec_path)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.setup()
    return prob


def test_hang_and_crash_cost_one_design_each(tmp_path):
    opts = AeroOptions(n_doe=20, timeout=TIMEOUT)
    designs = _designs()
    worker = _warm_worker()
    restarts0 = worker.n_restarts
    prob = _doe_problem(opts, "hang:2,crash:3", designs, tmp_path / "cases.sql")
    t0 = time.perf_counter()
    prob.run_driver()
    elapsed = time.perf_counter() - t0
    prob.cleanup()
    assert prob.model.aero.n_calls == 4

    reader = om.CaseReader(str(tmp_path / "cases.sql"))
    cases = [reader.get_case(c) for c in reader.list_cases("driver", out_stream=None)]
    assert [bool(c.success) for c in cases] == [True, False, False, True]
    assert "did not answer within" in cases[1].msg      # hang: killed after the timeout
    assert "worker died" in cases[2].msg                # crash: the worker aborted
    stamps = [c.timestamp for c in cases]
    assert stamps[1] - stamps[0] >= 0.95 * TIMEOUT       # the hang waited for the timeout ...
    assert stamps[1] - stamps[0] < TIMEOUT + 20.0        # ... and no longer
    assert stamps[2] - stamps[1] < TIMEOUT               # a crash is noticed at once
    assert elapsed < TIMEOUT + 60.0
    # both faulty workers were replaced, and the replacement is alive
    assert worker.n_restarts - restarts0 == 2
    assert worker.pid is not None

    # the designs after the faults are evaluated exactly as without faults (the
    # component's options are the clean ones again: only its faulty designs swap them)
    clean = prob.model.aero.options["aero_options"]
    assert clean == opts and clean.avl_entry_point == DEFAULT_AVL_ENTRY_POINT
    for case, design in ((cases[0], designs[0]), (cases[3], designs[3])):
        ref = aero_analysis(design, clean, worker=worker)
        assert case.get_val("aero.K_L")[0] == pytest.approx(ref.K_L, rel=1e-10)
        assert case.get_val("aero.K_D")[0] == pytest.approx(ref.K_D, rel=1e-10)
        assert case.get_val("aero.alpha_star")[0] == pytest.approx(ref.alpha_star, rel=1e-10)
    assert np.isfinite(cases[3].get_val("aero.C_D_star")[0])


@pytest.mark.parametrize("kind", ["exit", "segfault"])
def test_other_native_failures_become_analysis_errors(kind):
    opts = AeroOptions(n_doe=20, timeout=TIMEOUT, avl_entry_point=fault_entry_point(kind))
    worker = _warm_worker()
    pid = worker.pid
    design = preset_design("baseline")
    t0 = time.perf_counter()
    with pytest.raises(om.AnalysisError, match="worker died"):
        aero_analysis(design, opts, worker=worker)
    assert time.perf_counter() - t0 < TIMEOUT
    assert worker.pid is None or worker.pid != pid
    res = aero_analysis(design, replace(opts, avl_entry_point=DEFAULT_AVL_ENTRY_POINT),
                        worker=worker)
    assert res.K_L > 0 and worker.pid is not None


@pytest.mark.parametrize("spec", ["hang", "hang:0", "melt:2", "crash:x", "", "hang:1,,"])
def test_malformed_fault_spec_is_refused(spec):
    with pytest.raises(BadInputError, match="fault_injection"):
        parse_faults(spec)
    with pytest.raises(BadInputError, match="fault_injection"):
        FaultyAVLAeroComp(fault_injection=spec)


def test_fault_spec_parsing():
    spec = "hang:2, crash:5,segfault:7"
    assert [fault_for_call(spec, i) for i in range(1, 9)] == [
        None, "hang", None, None, "crash", None, "segfault", None]
    assert fault_for_call(None, 1) is None


def test_the_default_entry_point_is_the_librarys():
    from daimyo_mdao.components.aero.avl_worker import analyse_avl
    from daimyo_mdao.workers import function_path

    assert AeroOptions().avl_entry_point == DEFAULT_AVL_ENTRY_POINT == function_path(analyse_avl)
    assert fault_entry_point("hang") == "avl_faults:analyse_avl_hang"


@pytest.mark.parametrize("entry", ["analyse_avl", "pkg.mod:", ":func", "pkg mod:f", "a:b:c", 3])
def test_malformed_entry_point_is_refused(entry):
    with pytest.raises(BadInputError, match="avl_entry_point"):
        AeroOptions(avl_entry_point=entry)
