import sys
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

from daimyo_mdao.components.flight.controller import (
    GAIN_LOWER,
    GAIN_UPPER,
    CascadedController,
    trim_kwargs,
)
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.flight.emulator import Emulator
from daimyo_mdao.components.flight.emulator_types import Airframe
from daimyo_mdao.components.flight.plant import LFAeroModel
from daimyo_mdao.components.flight.tuning import (
    FlightEvaluationGroup,
    TuningSettings,
    set_flight_inputs,
    tune_gains,
    tuning_subproblem,
)
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.uncertainty import monte_carlo_moments

sys.path.insert(0, str(Path(__file__).parent))
from emulator_refs import accelerating_turn, climbing_weave  # noqa: E402

C = LFCoefficients.from_paper("baseline")
AIR = Airframe.from_lf(C)
STIFF = np.array([2000.0, 40.0, 2000.0, 0.8, 4.0, 0.8])


def _refs(T=1.5):
    return [climbing_weave(C, T=T), accelerating_turn(C, T=T)]


def _flight_problem(refs, settings):
    p = om.Problem(reports=False)
    p.model.add_subsystem("fcp", FlightEvaluationGroup(
        missions=tuple(r.mission for r in refs), n_nodes=refs[0].t.size, settings=settings),
        promotes=["*"])
    p.setup()
    set_flight_inputs(p, refs, C, AIR)
    return p


def test_flight_evaluation_matches_the_emulator_and_eq_up():
    refs = _refs()
    s = TuningSettings(aero="lf", n_samples=3, seed=2)
    p = _flight_problem(refs, s)
    p.set_val("gains", STIFF)
    p.run_model()
    em = Emulator(LFAeroModel(C), AIR, CascadedController(C), s.disturbances)
    res = em.fly(refs, STIFF, n_samples=3, seed=2, mission_ids=[0, 1])
    fcp = 0.1 * res.state_error_integral[:, :, 0] + 1.0 * res.input_rate_integral[:, :, 0]
    np.testing.assert_allclose(p.get_val("flights.fcp_integral"), fcp, rtol=1e-10)
    mean, var = monte_carlo_moments(res.thrust_integral[:, :, 0].sum(axis=0))
    assert p.get_val("thrust_mean")[0] == pytest.approx(mean, rel=1e-10)
    assert p.get_val("thrust_variance")[0] == pytest.approx(var, rel=1e-10)
    assert p.get_val("fcp_mean")[0] == pytest.approx(fcp.sum(axis=0).mean(), rel=1e-10)
    # common random numbers: the same inputs give the same result, bit for bit
    first = p.get_val("thrust_mean").copy()
    p.run_model()
    np.testing.assert_array_equal(p.get_val("thrust_mean"), first)


def test_crash_fails_the_evaluation():
    refs = _refs()
    p = _flight_problem(refs, TuningSettings(aero="lf", n_samples=2))
    p.set_val("gains", np.zeros(6))
    with pytest.raises(om.AnalysisError, match="uncertainty propagation failed"):
        p.run_model()


def test_tuning_improves_on_the_initial_design_and_respects_bounds():
    refs = _refs(T=1.2)
    s = TuningSettings(aero="lf", n_samples=2, n_initial=8, max_iterations=3, seed=1)
    res = tune_gains(refs, C, AIR, settings=s)
    g = np.array(list(res.gains.values()))
    assert np.all(g >= GAIN_LOWER) and np.all(g <= GAIN_UPPER)
    ok = np.isfinite(res.evaluated_fcp)
    assert ok.any()
    assert res.fcp_mean == pytest.approx(np.nanmin(res.evaluated_fcp), rel=1e-12)
    assert res.n_evaluations == 8 + 3
    assert np.isfinite(res.thrust_mean) and res.thrust_variance >= 0.0


@pytest.mark.parametrize("give_up", [True, False])
def test_unflyable_design_is_an_analysis_error(give_up):
    # the example: (practically) all gains zero -- no candidate flies the disturbed
    # missions, the inner BO finds nothing feasible and the subproblem fails the design;
    # by default it gives up after the initial design, none of which flew
    refs = _refs(T=1.5)
    s = TuningSettings(aero="lf", n_samples=2, n_initial=4, max_iterations=2,
                       gain_upper=tuple(1e-6 * GAIN_UPPER), give_up_after_initial=give_up)
    comp = tuning_subproblem(refs[0].t.size, s, tuple(r.mission for r in refs))
    outer = om.Problem(reports=False)
    outer.model.add_subsystem("tuning", comp, promotes=["*"])
    outer.setup()
    set_flight_inputs(outer, refs, C, AIR)
    with pytest.raises(om.AnalysisError) as err:
        outer.run_model()
    assert comp.n_failures == 1
    drv = comp.inner_problem.driver
    assert not np.any(drv.evaluated.success)
    assert len(drv.evaluated) == (4 if give_up else 4 + 2)
    assert ("stopped after the initial design" in str(err.value)) == give_up


@pytest.mark.slow
def test_tuned_baseline_flies_every_sample_of_every_mission():
    # the acceptance case: baseline design, HF emulator, default disturbances
    from daimyo_mdao.components.aero.analysis import aero_analysis
    from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel
    from daimyo_mdao.components.design import preset_design
    from daimyo_mdao.components.geometry.mass import geometry_and_mass
    from daimyo_mdao.components.trajectory.missions import MISSION_NAMES as MISSIONS
    from daimyo_mdao.components.trajectory.solve import solve_mission

    design = preset_design("baseline")
    geo = geometry_and_mass(design)
    aero = aero_analysis(design)
    coeffs = LFCoefficients.from_mapping(
        {**{n: float(geo[n]) for n in ("m", "I_xx", "I_yy", "I_zz", "lT_y")},
         **aero.lf_coefficients_mapping()})
    refs = [solve_mission(m, coeffs) for m in MISSIONS]
    air = Airframe.from_geometry(geo)
    res = tune_gains(refs, coeffs, air, aero.surrogates, TuningSettings(), trim=aero)
    gains = np.array(list(res.gains.values()))
    em = Emulator(KrigingAeroModel(aero.surrogates), air,
                  CascadedController(coeffs, **trim_kwargs(aero)), Disturbances())
    flown = em.fly(refs, gains, n_samples=16, seed=0, mission_ids=[0, 1, 2, 3])
    assert flown.all_success
    assert np.sum(flown.thrust_integral[:, :, 0], axis=0).mean() == pytest.approx(
        res.thrust_mean, rel=1e-9)


# ------------------------------------------------------------------ batched gain sets
def _outputs(p):
    return {k: p.get_val(f"flights.{k}").copy() for k in (
        "thrust_integral", "state_error_integral", "input_rate_integral", "success",
        "thrust_samples", "fcp_samples", "sample_success")}


def test_prefetched_gain_sets_fly_in_one_call_with_identical_results():
    refs = _refs(T=1.0)
    s = TuningSettings(aero="lf", n_samples=2, seed=5)
    sets = [STIFF, STIFF * 0.9, np.array([1500.0, 30.0, 1000.0, 0.5, 2.0, 0.2])]
    one = _flight_problem(refs, s)
    expected = []
    for g in sets:
        one.set_val("gains", g)
        one.run_model()
        expected.append(_outputs(one))
    comp_one = one.model.fcp.flights
    assert comp_one.n_fly_calls == 3

    batch = _flight_problem(refs, s)
    comp = batch.model.fcp.flights
    batch.model.fcp.prefetch_design_batch([{"gains": g} for g in sets])
    for g, exp in zip(sets, expected):
        batch.set_val("gains", g)
        batch.run_model()
        got = _outputs(batch)
        for k in exp:
            np.testing.assert_array_equal(got[k], exp[k])
    assert comp.n_fly_calls == 1 and comp.n_gain_sets_flown == 3
    # another design (here: another reference) drops the cache: flown again
    set_flight_inputs(batch, _refs(T=1.1), C, AIR)
    batch.set_val("gains", sets[0])
    batch.run_model()
    assert comp.n_fly_calls == 2


def _tuned_subproblem(settings):
    """Run the tuning subproblem of 1 s references with ``settings``; return it."""
    refs = _refs(T=1.0)
    comp = tuning_subproblem(refs[0].t.size, settings, tuple(r.mission for r in refs))
    outer = om.Problem(reports=False)
    outer.model.add_subsystem("tuning", comp, promotes=["*"])
    outer.setup()
    set_flight_inputs(outer, refs, C, AIR)
    outer.run_model()
    return comp


def test_tuning_driver_prefetches_its_initial_design():
    comp = _tuned_subproblem(TuningSettings(aero="lf", n_samples=1, n_initial=4,
                                            max_iterations=1))
    flights = comp.inner_problem.model.fcp.flights
    n_eval = len(comp.inner_problem.driver.evaluated)
    # the initial design (the two warm starts + Sobol points) in one call, then one per
    # iteration
    assert n_eval == 4 + 1
    assert flights.n_gain_sets_flown == n_eval
    assert flights.n_fly_calls == 2


def test_tuning_proposes_and_flies_its_candidates_in_batches():
    comp = _tuned_subproblem(TuningSettings(aero="lf", n_samples=1, n_initial=4,
                                            max_iterations=6, batch_size=4))
    flights = comp.inner_problem.model.fcp.flights
    ev = comp.inner_problem.driver.evaluated
    # max_iterations counts candidates: 4 initial + 6 proposed, as batches of 4 and 2,
    # each batch flown in one call
    assert len(ev) == 4 + 6
    assert list(np.bincount(ev.iteration)) == [4, 4, 2]
    assert flights.n_gain_sets_flown == len(ev)
    assert flights.n_fly_calls == 3
    with pytest.raises(BadInputError, match="batch_size"):
        TuningSettings(batch_size=0)
