"""Every figure of a recorded tiny run, redrawn by ``report``: names, colours, units, ticks.

The figures are captured instead of written (``plot_style.save_figure`` replaced), so
the run folder is only read and the checks cost the drawing, not the rendering.
"""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_hex

from daimyo_mdao import plot_style
from daimyo_mdao.design_labels import design_color
from daimyo_mdao.problems.run import report

FIXED = {"pareto", "planforms", "convergence", "reality_gap"}


@pytest.fixture(scope="module")
def drawn(tiny_run):
    figs = {}

    def capture(fig, path, **kwargs):
        figs[Path(path).with_suffix("").name] = fig
        return [Path(path)]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plot_style, "save_figure", capture)
        paths = report(tiny_run)
    summary = json.loads((tiny_run / "summary.json").read_text())
    return figs, paths, summary


def _gap_labels(summary):
    return [lab for lab, t in summary["reality_gap"].items() if "cruise" in t]


def _visible(fig):
    return [ax for ax in fig.axes if ax.get_visible()]


def _texts(fig):
    out = [t.get_text() for t in fig.texts]
    if fig._suptitle is not None:
        out.append(fig._suptitle.get_text())
    for ax in fig.axes:
        out += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()]
        out += [t.get_text() for t in ax.texts]
        out += [t.get_text() for t in ax.get_xticklabels()]
    for leg in fig.legends:
        out += [t.get_text() for t in leg.texts] + [leg.get_title().get_text()]
    return out


def _gid_colors(fig):
    """Label -> set of colours of the artists that stand for that design."""
    out = {}
    for ax in fig.axes:
        for artist in [*ax.lines, *ax.patches, *ax.collections]:
            gid = artist.get_gid()
            if gid and gid.startswith("design:"):
                color = (artist.get_facecolor() if hasattr(artist, "get_height")
                         else artist.get_color())
                out.setdefault(gid.split(":", 1)[1], set()).add(to_hex(color).upper())
    return out


def test_report_redraws_every_figure_of_the_run(drawn, tiny_run):
    figs, paths, summary = drawn
    flights = {f"flights_{lab}" for lab in _gap_labels(summary)}
    assert flights, "no design of the tiny run flew: no flights figure to check"
    assert set(figs) == FIXED | flights
    assert {p.stem for p in paths} == set(figs)
    for name in flights:
        assert (tiny_run / f"{name}.npz").is_file()


def test_one_label_and_one_colour_per_design(drawn):
    figs, _, summary = drawn
    pareto = summary["pareto"]
    labels = [p["label"] for p in pareto]
    assert labels == [f"D{k + 1}" for k in range(len(pareto))]
    assert [p["mean"] for p in pareto] == sorted(p["mean"] for p in pareto)
    gap = _gap_labels(summary)
    assert set(gap) <= {"baseline", *labels}
    # Pareto: each design named by its label, at its objectives
    ax = figs["pareto"].axes[0]
    assert sorted(t.get_text() for t in ax.texts) == sorted(labels)
    # Planforms: the baseline and every design of the reality gap, titled by label
    titles = [a.get_title() for a in _visible(figs["planforms"])]
    assert {"baseline", *gap} <= set(titles)
    for a in _visible(figs["planforms"]):
        if a.get_title() in ("baseline", *labels):
            assert to_hex(a.lines[0].get_color()).upper() == design_color(a.get_title())
    # Reality gap: legend = the designs that flew
    legend = [t.get_text() for t in figs["reality_gap"].legends[0].texts]
    assert legend == gap
    # the same design has the same, single colour in every figure that draws it
    seen = {}
    for name, fig in figs.items():
        for label, colors in _gid_colors(fig).items():
            assert len(colors) == 1, (name, label, colors)
            seen.setdefault(label, set()).update(colors)
    for label, colors in seen.items():
        assert colors == {design_color(label)}, label
    assert set(gap) <= set(seen) and set(labels) <= set(seen)
    # flights: one figure per design, titled by its label
    for label in gap:
        assert figs[f"flights_{label}"]._suptitle.get_text().startswith(f"{label}: ")
    # no other naming anywhere (the old "Pareto 1" / "pareto1")
    for name, fig in figs.items():
        assert not [t for t in _texts(fig) if re.search(r"pareto ?\d", t, re.I)], name


def test_axes_have_units_integer_counts_and_data(drawn):
    figs, _, summary = drawn
    for name, fig in figs.items():
        for ax in _visible(fig):
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                if label and label != "evaluation":
                    assert re.search(r"\[[^\]]+\]$", label), (name, label)
            # no empty panel: something finite and non-zero drawn
            ys = [np.asarray(ln.get_ydata(), float) for ln in ax.lines]
            ys += [np.array([p.get_height()]) for p in ax.patches if hasattr(p, "get_height")]
            values = np.concatenate([y[np.isfinite(y)] for y in ys]) if ys else np.array([])
            assert values.size and np.any(values != 0.0), (name, ax.get_ylabel())
    conv = _visible(figs["convergence"])
    assert conv[-1].get_xlabel() == "evaluation"
    n = summary["n_evaluations"]
    ticks = [t for t in conv[-1].get_xticks() if 0.5 <= t <= n + 0.5]
    assert ticks and all(float(t).is_integer() for t in ticks)
    assert "[N$^3$ s$^3$]" in conv[0].get_ylabel()
    assert "[N s]" in conv[1].get_ylabel() and "[N$^2$ s$^2$]" in conv[2].get_ylabel()
    assert not any("best best" in ax.get_ylabel() for ax in conv)
    legend = [t.get_text() for t in figs["convergence"].legends[0].texts]
    assert f"failed ({summary['n_failed']})" in legend
    np.testing.assert_allclose(conv[0].lines[0].get_ydata(), summary["hypervolume_history"])
    assert len(summary["hypervolume_reference_point"]) == 2
    pareto_ax = figs["pareto"].axes[0]
    assert "[N s]" in pareto_ax.get_xlabel() and "[N$^2$ s$^2$]" in pareto_ax.get_ylabel()


def test_flights_draw_absolute_reference_elevons(drawn, tiny_run):
    figs, _, summary = drawn
    for label in _gap_labels(summary):
        fig = figs[f"flights_{label}"]
        legend = [t.get_text() for t in fig.legends[0].texts]
        assert "reference (low fidelity; elevons: trim + deviation)" in legend
        n_missions = len(summary["missions"])
        titles = [ax.get_title() for ax in fig.axes[:n_missions]]
        j = [k for k, t in enumerate(titles) if t.startswith("cruise:")][0]
        ax = fig.axes[-n_missions + j]                  # elevons of the cruise, steady flight
        assert fig.axes[-n_missions].get_ylabel() == "elevons [deg]"
        solid = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
        dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
        flown = np.nanmean(np.concatenate([ln.get_ydata() for ln in solid]))
        ref = np.nanmean(np.concatenate([ln.get_ydata() for ln in dashed]))
        # trimmed cruise: the reference is near what is flown, not near 0 beside it
        assert abs(ref - flown) < max(0.5 * abs(flown), 1.0), (label, flown, ref)
