"""The stop rule: the paper's fires on one low acquisition; the default waits for a still front."""

import math

import pytest

from daimyo_mdao.drivers.stop_rule import StopRule

LOW, HIGH = math.log(1e-5), math.log(1.0)  # acquisitions far below / above 1e-3 of scale 1


def test_paper_rule_stops_at_the_first_iteration_below_its_first_value():
    rule = StopRule(1e-3, patience=1, rule="first")
    assert not rule.update(math.log(10.0), None, 0.0)      # the first iteration is the scale
    assert not rule.update(math.log(0.02), None, 0.0)      # 0.2 % of it
    assert rule.update(math.log(0.009), None, 0.0)         # 0.09 %: stop


def test_front_rule_needs_patience_consecutive_low_iterations():
    rule = StopRule(1e-3, patience=3)
    pattern = [LOW, LOW, HIGH, LOW, LOW]
    assert not any(rule.update(a, 1.0, 0.5) for a in pattern)
    assert rule.update(LOW, 1.0, 0.5)                      # third low in a row, front still


def test_front_rule_does_not_stop_while_the_front_grows():
    # the surrogates expect nothing (acquisition tiny) but the observed front keeps growing
    rule = StopRule(1e-3, patience=3)
    fronts = [0.50, 0.51, 0.52, 0.53, 0.54, 0.55]
    assert not any(rule.update(LOW, 1.0, f) for f in fronts)
    # the front stops: growth over the last 3 iterations falls to 1e-3 x scale
    for f in (0.5505, 0.5508):
        assert not rule.update(LOW, 1.0, f)
    assert rule.update(LOW, 1.0, 0.5509)                   # 0.5509 - 0.55 = 9e-4 <= 1e-3


def test_front_rule_without_a_scale_measures_against_the_first_acquisition():
    # one objective (EI): scale None; 1e-3 of the first acquisition, for 3 iterations,
    # and the best value improved by at most 1e-3 of it
    rule = StopRule(1e-3, patience=3)
    first = math.log(2.0)
    below = first + math.log(5e-4)
    assert not rule.update(first, None, -10.0)
    assert not rule.update(below, None, -10.0)
    assert not rule.update(below, None, -10.0)
    for best in (-9.0, -9.0, -9.0):                        # improved by 1 within 3 iterations
        assert not rule.update(below, None, best)
    assert rule.update(below, None, -9.0 + 1e-3)           # improved 1e-3 <= 2e-3: stop


def test_zero_fraction_never_stops_and_no_feasible_front_is_growth():
    rule = StopRule(0.0, patience=1)
    assert not any(rule.update(LOW, 1.0, 0.0) for _ in range(10))
    rule = StopRule(1e-3, patience=2)
    assert not rule.update(LOW, 1.0, None)
    assert not rule.update(LOW, 1.0, None)
    assert not rule.update(LOW, 1.0, 0.1)                  # first feasible: the front grew


def test_unknown_rule_is_refused():
    with pytest.raises(ValueError, match="stop_rule"):
        StopRule(1e-3, rule="last")
