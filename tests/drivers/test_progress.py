"""The BO run's time left: the initial design and the iterations timed apart."""

import numpy as np
import pytest

from daimyo_mdao.drivers.progress import TREND_FROM, RunClock


def test_nothing_timed_gives_no_estimate():
    clock = RunClock()
    assert clock.seconds_left(5, 1, 3) is None
    assert clock.seconds_left(0, 1, 0) == 0.0


def test_initial_design_at_its_own_rate_then_iterations_at_a_successful_design():
    clock = RunClock()
    for ok, sec in [(False, 5.0), (True, 30.0), (False, 5.0), (True, 40.0)]:
        clock.evaluated(ok, sec)
    clock.initial_design(4, 40.0)          # two groups: 4 designs in 40 s of wall time
    # 6 designs left at 10 s each, then 3 iterations at the successful designs' 35 s
    assert clock.seconds_left(6, 1, 3) == pytest.approx(6 * 10.0 + 3 * 35.0)


def test_iterations_at_their_mean_then_their_trend():
    clock = RunClock()
    clock.evaluated(True, 1000.0)          # ignored once iterations are timed
    for t in range(1, 6):
        clock.iteration(t, 10.0 + t)
    assert clock.seconds_left(0, 6, 4) == pytest.approx(4 * 13.0)
    for t in range(6, TREND_FROM + 11):
        clock.iteration(t, 10.0 + t)
    nxt = TREND_FROM + 11
    expect = sum(10.0 + t for t in range(nxt, nxt + 7))
    assert clock.seconds_left(0, nxt, 7) == pytest.approx(expect)


def test_a_falling_trend_counts_as_the_recent_level():
    clock = RunClock()
    for t in range(1, 41):
        clock.iteration(t, 100.0 - 2.0 * t)   # would reach zero at t = 50
    recent = np.mean([100.0 - 2.0 * t for t in range(41 - TREND_FROM, 41)])
    assert clock.seconds_left(0, 41, 100) == pytest.approx(100 * recent)


def test_the_paper_budget_shape_is_not_underestimated_like_a_rate():
    # the shape of the recorded paper run: 127 initial designs on 2 groups, 64 % of them
    # failing at 7 s, successes at 33 s; then 200 iterations of about 40 s
    rng = np.random.default_rng(0)
    clock = RunClock()
    fails = rng.random(90) < 0.64
    secs = np.where(fails, 7.0, 33.0)
    for ok, s in zip(~fails, secs):
        clock.evaluated(bool(ok), float(s))
    wall = secs.sum() / 2
    clock.initial_design(90, wall)
    left = clock.seconds_left(127 - 90, 1, 200)
    truth = (127 - 90) * wall / 90 + 200 * 40.0
    naive = wall / 90 * (527 - 90)          # the designs-per-second extrapolation
    assert naive < 0.5 * truth
    assert 0.75 * truth < left < 1.1 * truth
