"""The BO run's time left: the initial design and the iterations timed apart."""

import numpy as np
import pytest

from daimyo_mdao.drivers.progress import TREND_FROM, RunClock


def test_nothing_timed_gives_no_estimate():
    clock = RunClock()
    assert clock.initial_design_left(0, 3.0, 5) is None
    assert clock.iterations_left(1, 3) is None
    assert clock.initial_design_left(0, 3.0, 0) == 0.0 and clock.iterations_left(1, 0) == 0.0


def test_initial_design_at_its_own_wall_time_per_design():
    # e.g. two groups: 4 designs in 40 s of wall time, 6 to go
    assert RunClock.initial_design_left(4, 40.0, 6) == pytest.approx(60.0)
    assert RunClock().iterations_left(1, 3) is None   # the iterations are not timed by it


def test_iterations_at_their_mean_then_their_rising_trend():
    clock = RunClock()
    for t in range(1, 6):
        clock.iteration(t, 10.0 + t)
    assert clock.iterations_left(6, 4) == pytest.approx(4 * 13.0)
    for t in range(6, TREND_FROM + 11):
        clock.iteration(t, 10.0 + t)
    nxt = TREND_FROM + 11
    expect = sum(10.0 + t for t in range(nxt, nxt + 7))
    assert clock.iterations_left(nxt, 7) == pytest.approx(expect)


def test_a_falling_trend_counts_as_the_recent_level():
    clock = RunClock()
    for t in range(1, 41):
        clock.iteration(t, 100.0 - 2.0 * t)   # would reach zero at t = 50
    recent = np.mean([100.0 - 2.0 * t for t in range(41 - TREND_FROM, 41)])
    assert clock.iterations_left(41, 100) == pytest.approx(100 * recent)


def test_growing_planning_is_extrapolated_not_averaged():
    # the paper run's shape: evaluation about 31.5 s per iteration plus a planning that
    # grows from 2 to 20 s over 200 iterations; after 50 of them, the rest
    rng = np.random.default_rng(0)
    dur = {t: 31.5 + rng.uniform(-8, 8) + 2.0 + 18.0 * (t - 1) / 199 for t in range(1, 201)}
    clock = RunClock()
    for t in range(1, 51):
        clock.iteration(t, dur[t])
    truth = sum(dur[t] for t in range(51, 201))
    mean_only = 150 * np.mean([dur[t] for t in range(1, 51)])
    left = clock.iterations_left(51, 150)
    assert abs(left / truth - 1.0) < 0.05
    assert mean_only < 0.9 * truth
