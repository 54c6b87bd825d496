"""Result plots: every figure is written as PNG and PDF and draws what it is given."""

import numpy as np
import pytest
from matplotlib.container import BarContainer
from matplotlib.figure import Figure

from daimyo_mdao import design_labels, plot_style, plots
from daimyo_mdao.components.design import DESIGN_VARIABLES, preset_design
from daimyo_mdao.components.geometry.mass import geometry_and_mass

MISSIONS = ("cruise", "turn", "takeoff", "landing")


@pytest.fixture
def captured(monkeypatch):
    """Keep every figure the plot functions save, to inspect what was drawn."""
    figs = []
    original = plot_style.save_figure

    def save(fig, path, **kwargs):
        figs.append(fig)
        return original(fig, path, **kwargs)

    monkeypatch.setattr(plot_style, "save_figure", save)
    return figs


def _assert_written(paths, base):
    assert [p.name for p in paths] == [base + ".png", base + ".pdf"]
    png, pdf = paths
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5_000
    assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 2_000


def _front(mean, var, ok):
    idx = []
    for i in range(mean.size):
        if not ok[i]:
            continue
        dominated = ok & (mean <= mean[i]) & (var <= var[i]) & ((mean < mean[i]) | (var < var[i]))
        if not dominated.any():
            idx.append(i)
    return idx


# ---------------------------------------------------------------- Pareto

def test_pareto_writes_png_and_pdf_and_draws_the_staircase(tmp_path, captured):
    rng = np.random.default_rng(3)
    mean = rng.uniform(80.0, 120.0, 30)
    var = rng.uniform(1.0, 30.0, 30)
    ok = rng.random(30) > 0.2
    mean[np.flatnonzero(~ok)[:2]] = np.nan          # failed without objective values
    idx = _front(mean, var, ok)
    paths = plots.plot_pareto(mean, var, ok, idx, (100.0, 15.0), tmp_path / "pareto.png")
    _assert_written(paths, "pareto")
    ax = captured[0].axes[0]
    stair = ax.lines[0].get_xydata()
    # Staircase through the front, sorted by mean: x non-decreasing, y non-increasing.
    assert np.all(np.diff(stair[:, 0]) >= 0) and np.all(np.diff(stair[:, 1]) <= 0)
    pm = np.sort(mean[idx])
    assert stair[0, 0] == pytest.approx(pm[0]) and stair[-1, 0] == pytest.approx(pm[-1])
    labels = ax.get_legend_handles_labels()[1]
    n_failed = int((~ok).sum())
    assert f"failed ({n_failed}, 2 without values)" in labels
    assert "baseline" in labels and f"Pareto set ({len(idx)})" in labels
    # D1 .. Dn by increasing mean, each in its label's colour
    names = [t.get_text() for t in ax.texts]
    assert names == [f"D{k + 1}" for k in range(len(idx))]
    for k, name in enumerate(names):
        (marker,) = [a for a in ax.lines if a.get_gid() == plots.design_gid(name)]
        assert marker.get_xdata()[0] == pytest.approx(pm[k])
        assert marker.get_color() == design_labels.design_color(name)
    assert "[N s]" in ax.get_xlabel() and "[N$^2$ s$^2$]" in ax.get_ylabel()


def test_pareto_checks_its_inputs(tmp_path):
    with pytest.raises(ValueError, match="same length"):
        plots.plot_pareto([1, 2], [1], [True, True], [], None, tmp_path / "p")
    with pytest.raises(ValueError, match="outside"):
        plots.plot_pareto([1, 2], [1, 2], [True, True], [5], None, tmp_path / "p")


def test_pareto_without_front_or_baseline(tmp_path):
    paths = plots.plot_pareto([1.0, 2.0], [2.0, 1.0], [False, False], [], None,
                              tmp_path / "sub" / "empty", log_variance=True)
    _assert_written(paths, "empty")


# ---------------------------------------------------------------- planforms

def test_planform_outline_matches_the_geometry():
    for name in ("baseline", "design1"):
        d = preset_design(name)
        geo = geometry_and_mass(d)
        o = plots.planform_outline(d)
        # Tip: leading edge at (y_tip, x_tip), chord c_tip (hand values from the design).
        assert o.leading_edge[2] == pytest.approx([d["y_tip"], d["x_tip"]])
        assert o.trailing_edge[2, 1] - o.leading_edge[2, 1] == pytest.approx(d["c_tip"])
        assert o.leading_edge[1] == pytest.approx([d["y_fus"], d["x_fus"]])
        assert o.trailing_edge[0] == pytest.approx([0.0, d["c_sym"]])
        np.testing.assert_allclose(o.trailing_edge[:, 1] - o.leading_edge[:, 1], geo["chord"])
        # Hinge line at f_con of the chord over the outer panel.
        np.testing.assert_allclose(
            o.hinge_line[:, 1],
            [d["x_fus"] + d["f_con"] * d["c_fus"], d["x_tip"] + d["f_con"] * d["c_tip"]])
        # Propeller: leading edge of the middle of the outer panel.
        assert o.propeller == pytest.approx(
            [0.5 * (d["y_fus"] + d["y_tip"]), 0.5 * (d["x_fus"] + d["x_tip"])])
        assert o.propeller[0] == pytest.approx(geo["lT_y"])
        assert o.cog == pytest.approx([0.0, geo["x_cog"]])
        # Area of the drawn half outline (shoelace) = S / 2.
        poly = o.polygon()
        area = 0.5 * abs(np.sum(poly[:-1, 0] * poly[1:, 1] - poly[1:, 0] * poly[:-1, 1]))
        assert area == pytest.approx(0.5 * geo["S"], rel=1e-12)


def test_plot_planforms_draws_the_designs_and_bounds(tmp_path, captured):
    lower = {n: s.lower for n, s in DESIGN_VARIABLES.items()}
    upper = {n: s.upper for n, s in DESIGN_VARIABLES.items()}
    designs = {"baseline": preset_design("baseline"), "design 1": preset_design("design1")}
    paths = plots.plot_planforms(designs, (lower, upper), tmp_path / "planforms")
    _assert_written(paths, "planforms")
    fig = captured[0]
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in visible] == [
        "lower bound design", "upper bound design", "baseline", "design 1"]
    for ax, d in zip(visible, [lower, upper, *designs.values()]):
        outline = ax.lines[0].get_xydata()           # (y, x): LE out, TE back, closed
        geo = geometry_and_mass(d, check_bounds=False)
        assert outline[2] == pytest.approx([geo["y_le"][2], geo["x_le"][2]])
        tip_chord = outline[3, 1] - outline[2, 1]
        assert tip_chord == pytest.approx(geo["chord"][2])
        assert outline[3, 0] == pytest.approx(d["y_tip"])
        hinge = ax.lines[1].get_xydata()
        assert hinge[1, 1] == pytest.approx(d["x_tip"] + d["f_con"] * d["c_tip"])
        assert ax.get_ylim()[0] > ax.get_ylim()[1]    # x (aft) grows downwards
    # The baseline is overlaid on the other panels (last line), not on its own.
    assert visible[3].lines[-1].get_linestyle() == ":"
    assert visible[2].lines[-1].get_linestyle() != ":"


def test_draw_planform_on_own_axes():
    fig = Figure()
    ax = fig.add_subplot()
    o = plots.planform_outline(preset_design("baseline"))
    plots.draw_planform(ax, o)
    np.testing.assert_allclose(ax.lines[0].get_xydata(), o.polygon())


# ---------------------------------------------------------------- convergence

def test_convergence_per_evaluation_with_failures(tmp_path, captured):
    rng = np.random.default_rng(1)
    n = 25
    ok = rng.random(n) > 0.25
    objs = rng.uniform(50, 150, (n, 2))
    objs[~ok] = np.nan
    hv = np.maximum.accumulate(rng.random(n))
    p1 = plots.plot_convergence(hv, {"mean": objs[:, 0], "variance": objs[:, 1]}, ok,
                                tmp_path / "conv", n_initial=8,
                                objective_labels={"mean": "mean [N s]"},
                                named={int(np.flatnonzero(ok)[0]): "D1"}, baseline=(100.0, 90.0))
    _assert_written(p1, "conv")
    p2 = plots.plot_convergence(hv, objs, None, tmp_path / "conv2.pdf")
    _assert_written(p2, "conv2")
    f1, f2 = captured
    axes = [ax for ax in f1.axes]
    assert len(axes) == len(f2.axes) == 3
    np.testing.assert_allclose(axes[0].lines[0].get_ydata(), hv)
    # every successful evaluation as a dot at its evaluation number, best so far as steps
    dots = axes[2].lines[0]
    np.testing.assert_array_equal(dots.get_xdata(), np.flatnonzero(ok) + 1)
    np.testing.assert_allclose(dots.get_ydata(), objs[ok, 1])
    best = axes[2].lines[1].get_ydata()
    assert np.all(np.diff(best[np.isfinite(best)]) <= 0)
    assert axes[1].get_ylabel() == "mean [N s]" and axes[2].get_ylabel() == "variance"
    assert f2.axes[1].get_ylabel() == "objective 1"
    assert axes[-1].get_xlabel() == "evaluation"
    ticks = [t for t in axes[-1].get_xticks() if 0.5 <= t <= n + 0.5]
    assert ticks and all(float(t).is_integer() for t in ticks)
    # failed evaluations marked in every panel, counted in the legend
    for ax in axes:
        crosses = [ln for ln in ax.lines if ln.get_marker() == "x"]
        assert len(crosses) == 1
        np.testing.assert_array_equal(crosses[0].get_xdata(), np.flatnonzero(~ok) + 1)
    assert f"failed ({int((~ok).sum())})" in [t.get_text() for t in f1.legends[0].texts]
    assert any(ln.get_gid() == plots.design_gid("D1") for ln in axes[1].lines)
    assert not any("best best" in ax.get_ylabel() for ax in axes)


def test_convergence_checks_lengths(tmp_path):
    with pytest.raises(ValueError, match="one value per evaluation"):
        plots.plot_convergence([1.0, 2.0], {"mean": [1.0]}, None, tmp_path / "c")
    with pytest.raises(ValueError, match="success"):
        plots.plot_convergence([1.0, 2.0], {"mean": [1.0, 2.0]}, [True], tmp_path / "c")


# ---------------------------------------------------------------- reality gap

def _gap_table(rng):
    return {
        design: {
            m: {"rms_position_error": rng.random(), "rms_position_error_std": 0.1 * rng.random(),
                "max_position_error": 2 * rng.random(), "rms_attitude_error": 0.1 * rng.random(),
                "thrust_integral_difference": rng.normal()}
            for m in MISSIONS
        }
        for design in ("baseline", "D1", "D2")
    }


def test_reality_gap_nested_and_rows_agree(tmp_path, captured):
    table = _gap_table(np.random.default_rng(2))
    paths = plots.plot_reality_gap(table, tmp_path / "gap")
    _assert_written(paths, "gap")
    rows = [{"design": d, "mission": m, **v} for d, per in table.items() for m, v in per.items()]
    plots.plot_reality_gap(rows, tmp_path / "gap_rows")
    f1, f2 = captured
    panels = [ax for ax in f1.axes if ax.get_visible()]
    assert len(panels) == 4                         # four metrics present
    assert panels[0].get_ylabel().startswith("RMS position")
    assert all(ax.get_ylabel().endswith("]") for ax in panels)  # every one with its unit
    heights = [[p.get_height() for p in ax.patches] for ax in panels]
    heights2 = [[p.get_height() for p in ax.patches] for ax in f2.axes if ax.get_visible()]
    np.testing.assert_allclose(heights, heights2)
    # Bars grouped by design, in mission order; attitude shown in degrees.
    expected = [table["D1"][m]["rms_attitude_error"] * 180 / np.pi for m in MISSIONS]
    np.testing.assert_allclose(heights[2][4:8], expected)
    expected_pos = [table["baseline"][m]["rms_position_error"] for m in MISSIONS]
    np.testing.assert_allclose(heights[0][:4], expected_pos)


def test_reality_gap_rejects_empty(tmp_path):
    with pytest.raises(ValueError, match="empty"):
        plots.plot_reality_gap({}, tmp_path / "g")
    with pytest.raises(ValueError, match="no numeric metric"):
        plots.plot_reality_gap([{"design": "a", "mission": "cruise", "note": "x"}],
                               tmp_path / "g")


def test_reality_gap_drops_all_zero_metrics_and_counts_on_integers(tmp_path, captured):
    rng = np.random.default_rng(4)
    table = _gap_table(rng)
    for per in table.values():
        for m in MISSIONS:
            per[m]["n_failed"] = 0
            per[m]["thrust_integral_mean"] = 10 + rng.random()
            per[m]["thrust_integral_std"] = 0.5
    plots.plot_reality_gap(table, tmp_path / "gap")
    fig = captured[-1]
    panels = [ax for ax in fig.axes if ax.get_visible()]
    labels = [ax.get_ylabel() for ax in panels]
    assert not any("failed" in lab for lab in labels)             # all zero: no panel
    assert "failed Monte Carlo samples" in fig.legends[0].get_title().get_text()
    flown = panels[labels.index("thrust integral, flown [N s]")]
    bars = [c for c in flown.containers if isinstance(c, BarContainer)]
    assert bars and all(c.errorbar is not None for c in bars)   # the std as whiskers
    table["D1"]["turn"]["n_failed"] = 2
    plots.plot_reality_gap(table, tmp_path / "gap2")
    panels = [ax for ax in captured[-1].axes if ax.get_visible()]
    (count,) = [ax for ax in panels if ax.get_ylabel().startswith("failed")]
    ticks = [t for t in count.get_yticks() if count.get_ylim()[0] <= t <= count.get_ylim()[1]]
    assert all(float(t).is_integer() for t in ticks)
    # one colour per design, the label's
    for design in ("baseline", "D1", "D2"):
        bars = [p for p in count.patches if p.get_gid() == plots.design_gid(design)]
        assert len(bars) == len(MISSIONS)
        assert {p.get_facecolor()[:3] for p in bars} == {
            tuple(plot_style_rgb(design_labels.design_color(design)))}


def plot_style_rgb(color):
    from matplotlib.colors import to_rgb

    return to_rgb(color)
