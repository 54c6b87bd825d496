import sys
from pathlib import Path

import numpy as np
import pytest

from daimyo_mdao.components.constants import PAPER_LIMITS
from daimyo_mdao.components.design import GAIN_NAMES, preset_gains
from daimyo_mdao.components.flight.controller import (
    GAIN_LOWER,
    GAIN_UPPER,
    CascadedController,
    ControllerSettings,
    gains_array,
)
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.flight.emulator import Emulator
from daimyo_mdao.components.flight.emulator_types import Airframe
from daimyo_mdao.components.flight.plant import LFAeroModel
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
from daimyo_mdao.errors import BadInputError

sys.path.insert(0, str(Path(__file__).parent))
from emulator_refs import accelerating_turn, climbing_weave, transition  # noqa: E402

C = LFCoefficients.from_paper("baseline")
PAPER_GAINS = gains_array(preset_gains("baseline"))
STIFF_GAINS = np.array([2000.0, 40.0, 2000.0, 0.8, 4.0, 0.8])


def lf_emulator(disturbances=None, settings=None):
    return Emulator(LFAeroModel(C), Airframe.from_lf(C), CascadedController(C, settings=settings),
                    Disturbances.none() if disturbances is None else disturbances)


def test_gain_bounds_are_the_papers():
    np.testing.assert_allclose(GAIN_LOWER, 0.0)
    np.testing.assert_allclose(GAIN_UPPER, [2000, 40, 2000, 0.8, 4, 0.8])
    g = gains_array(preset_gains("baseline"))
    np.testing.assert_allclose(g, [1508.0752, 12.0, 467.764, 0.0091, 0.1817, 0.0])
    assert gains_array([preset_gains("baseline")] * 2).shape == (2, 6)
    with pytest.raises(BadInputError):
        gains_array({n: 1.0 for n in GAIN_NAMES[:5]})
    with pytest.raises(BadInputError):
        gains_array(np.zeros(4))


@pytest.mark.parametrize("gains", [PAPER_GAINS, STIFF_GAINS], ids=["paper", "stiff"])
def test_low_fidelity_closed_loop_tracks_the_reference(gains):
    # Plant = the controller's own low-fidelity model, no disturbances: the controller and
    # the flat maps agree, so the closed loop follows the references (issue: below 1 cm).
    refs = [accelerating_turn(C), climbing_weave(C), transition(C)]
    res = lf_emulator().fly(refs, gains)
    assert res.all_success
    assert np.max(res.max_position_error) < 0.01
    assert np.max(res.max_attitude_error) < np.radians(0.1)
    # the thrust integral is the reference's (same inputs up to the hold)
    thrust = res.thrust_integral[:, 0, 0]
    np.testing.assert_allclose(thrust, [r.thrust_integral for r in refs], rtol=2e-4)


def test_without_delay_compensation_the_feedforward_lags():
    refs = [climbing_weave(C)]
    comp = lf_emulator().fly(refs, PAPER_GAINS)
    lag = lf_emulator(settings=ControllerSettings(delay_compensation=False)).fly(refs, PAPER_GAINS)
    assert lag.max_position_error[0, 0, 0] > 10 * comp.max_position_error[0, 0, 0]


def test_initial_error_is_rejected():
    # only an initial-state error: the loops pull the vehicle back onto the reference
    d = Disturbances.none().__class__(**{**Disturbances.none().to_dict(), "initial_position": 0.3,
                                         "initial_velocity": 0.3, "initial_attitude": 0.03})
    res = lf_emulator(d).fly([climbing_weave(C)], STIFF_GAINS, n_samples=4, seed=1)
    assert res.all_success
    assert np.all(res.max_position_error > 0.1)
    assert np.all(res.final_position_error < 0.3 * res.max_position_error)


def test_commands_are_saturated_and_zero_gains_do_not_fly():
    d = Disturbances()
    res = lf_emulator(d).fly([accelerating_turn(C)], np.zeros(6), n_samples=4, seed=0, record=True)
    assert not res.all_success
    ok = lf_emulator(d).fly([accelerating_turn(C)], STIFF_GAINS, n_samples=4, seed=0, record=True)
    assert ok.all_success
    u = ok.u[0]
    assert np.all(u >= PAPER_LIMITS.lower - 1e-12) and np.all(u <= PAPER_LIMITS.upper + 1e-12)


def test_controller_is_vectorised_over_gain_sets():
    refs = [climbing_weave(C, T=2.0)]
    gains = np.array([STIFF_GAINS, PAPER_GAINS, [1000, 20, 100, 0.4, 1.0, 0.1]])
    d = Disturbances()
    batch = lf_emulator(d).fly(refs, gains, n_samples=2, seed=4)
    for g in range(3):
        one = lf_emulator(d).fly(refs, gains[g], n_samples=2, seed=4)
        np.testing.assert_allclose(one.state_error_integral[:, :, 0],
                                   batch.state_error_integral[:, :, g], rtol=1e-8)


@pytest.mark.slow
@pytest.mark.parametrize("gains", [PAPER_GAINS, STIFF_GAINS], ids=["paper", "stiff"])
def test_low_fidelity_closed_loop_tracks_the_optimised_missions(gains):
    from daimyo_mdao.components.trajectory.solve import solve_mission

    refs = [solve_mission(m, C) for m in ("cruise", "turn", "takeoff", "landing")]
    res = lf_emulator().fly(refs, gains)
    assert res.all_success
    assert np.max(res.max_position_error) < 0.01
