"""The Pareto module: filter, exact hypervolume, the reference-point rule, histories."""

import numpy as np
import pytest

from daimyo_mdao import pareto
from daimyo_mdao.pareto import (
    hypervolume,
    hypervolume_history,
    non_dominated,
    pareto_indices,
    reference_point,
    run_reference_point,
)
from daimyo_mdao.surrogates import acquisition


def test_known_two_objective_front():
    pts = np.array([[1.0, 5.0], [2.0, 2.0], [3.0, 3.0], [4.0, 1.0], [5.0, 0.5], [4.5, 1.0]])
    # (3, 3) is dominated by (2, 2), (4.5, 1) by (4, 1)
    assert pareto_indices(pts).tolist() == [0, 1, 3, 4]
    assert non_dominated(pts).tolist() == [True, True, False, True, True, False]


def test_duplicates_are_kept_once_the_first_copy():
    pts = np.array([[2.0, 2.0], [1.0, 3.0], [2.0, 2.0], [1.0, 3.0]])
    assert pareto_indices(pts).tolist() == [0, 1]
    three = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0], [3.0, 2.0, 1.0]])
    assert pareto_indices(three).tolist() == [0, 2]


def test_rows_with_nan_or_inf_are_never_kept_and_dominate_nothing():
    pts = np.array([[np.nan, 0.0], [1.0, 1.0], [0.0, np.inf], [-np.inf, 5.0], [2.0, 0.5]])
    assert pareto_indices(pts).tolist() == [1, 4]
    # a NaN row would otherwise win the 2-D sweep (its f2 = 0 is the smallest)
    assert not non_dominated(pts)[0]
    three = np.array([[np.nan, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])
    assert pareto_indices(three).tolist() == [1]
    assert pareto_indices(np.full((3, 2), np.nan)).tolist() == []


def test_one_objective_front_is_the_first_minimum():
    assert pareto_indices(np.array([[3.0], [1.0], [np.nan], [1.0]])).tolist() == [1]
    assert hypervolume(np.array([[3.0], [1.0]]), [4.0]) == 3.0


def test_known_three_objective_front():
    pts = np.array([[1.0, 2.0, 3.0], [2.0, 1.0, 3.0], [2.0, 2.0, 3.0], [3.0, 3.0, 0.5]])
    assert pareto_indices(pts).tolist() == [0, 1, 3]  # (2, 2, 3) is dominated


def test_two_objective_staircase_area_by_hand():
    pts = np.array([[1.0, 5.0], [2.0, 2.0], [4.0, 1.0], [3.0, 3.0], [np.nan, 0.0]])
    # up to (5, 6): (5-1)(6-5) + (5-2)(5-2) + (5-4)(2-1); the dominated and NaN rows add 0
    assert hypervolume(pts, [5.0, 6.0]) == pytest.approx(4 + 9 + 1)
    # points not strictly below the reference add nothing
    assert hypervolume(np.array([[5.0, 1.0], [1.0, 6.0]]), [5.0, 6.0]) == 0.0
    assert hypervolume(np.zeros((0, 2)), [1.0, 1.0]) == 0.0


def test_three_objective_hypervolume_by_inclusion_exclusion():
    ref = np.array([4.0, 4.0, 4.0])
    a, b = np.array([1.0, 2.0, 3.0]), np.array([2.0, 1.0, 2.0])
    va, vb = np.prod(ref - a), np.prod(ref - b)
    both = np.prod(ref - np.maximum(a, b))
    assert hypervolume(a[None, :], ref) == pytest.approx(va)
    assert hypervolume(np.vstack([a, b, a]), ref) == pytest.approx(va + vb - both)


def test_the_reference_point_rule():
    pts = np.array([[1.0, 10.0], [3.0, 10.0], [2.0, 10.0], [np.nan, 0.0]])
    # maxima + 10 % of the range; a zero range counts as 1; NaN rows ignored
    np.testing.assert_allclose(reference_point(pts), [3.2, 10.1])
    np.testing.assert_allclose(reference_point(pts, margin=0.5), [4.0, 10.5])
    assert reference_point(np.zeros((0, 2))) is None
    assert reference_point(np.full((2, 2), np.nan)) is None


def test_run_reference_point_uses_the_successful_initial_design():
    y = np.array([[1.0, 4.0], [3.0, 2.0], [9.0, 9.0], [0.0, 0.0]])
    success = np.array([True, True, False, True])
    initial = np.array([True, True, True, False])
    np.testing.assert_allclose(run_reference_point(y, success, initial), [3.2, 4.2])
    # no successful initial evaluation: all successful ones
    np.testing.assert_allclose(run_reference_point(y, success, np.zeros(4, bool)), [3.3, 4.4])
    assert run_reference_point(y, np.zeros(4, bool), initial) is None
    np.testing.assert_array_equal(run_reference_point(y, success, initial, fixed=[[5, 6]]),
                                  [5.0, 6.0])


def test_hypervolume_history_per_evaluation_and_per_step():
    y = np.array([[2.0, 2.0], [np.nan, np.nan], [1.0, 3.0], [3.0, 1.0], [0.5, 0.5]])
    feasible = np.array([True, False, True, True, True])
    ref = np.array([4.0, 4.0])
    per_eval = hypervolume_history(y, feasible, ref)
    assert per_eval == pytest.approx([4.0, 4.0, 5.0, 6.0, 12.25])
    steps = np.array([0, 0, 0, 1, 2])
    assert hypervolume_history(y, feasible, ref, steps) == pytest.approx([5.0, 6.0, 12.25])
    assert hypervolume_history(y, feasible, None, steps) == [0.0, 0.0, 0.0]
    assert hypervolume_history(np.zeros((0, 2)), np.zeros(0, bool), ref) == [0.0]


def test_acquisition_re_exports_the_same_functions():
    for name in ("non_dominated", "hypervolume", "box_decomposition"):
        assert getattr(acquisition, name) is getattr(pareto, name)


def test_plot_pareto_draws_the_modules_front_when_none_is_given(tmp_path, monkeypatch):
    from daimyo_mdao import plot_style, plots

    figs = []
    monkeypatch.setattr(plot_style, "save_figure", lambda fig, path, **kw: figs.append(fig) or [])
    mean = np.array([1.0, 2.0, 3.0, 0.5, np.nan])
    var = np.array([3.0, 1.0, 2.0, 0.1, 0.0])
    ok = np.array([True, True, True, False, False])  # the failed (0.5, 0.1) is no Pareto design
    plots.plot_pareto(mean, var, ok, None, None, tmp_path / "p")
    stair = figs[0].axes[0].lines[0].get_xydata()
    assert sorted(set(stair[:, 0])) == [1.0, 2.0]
    assert "Pareto set (2)" in figs[0].axes[0].get_legend_handles_labels()[1]
