"""Result plots of a DAIMYO run: Pareto front, planforms, convergence and the reality gap.

Every function takes plain arrays or dicts, writes one figure as PNG *and* PDF
(:func:`daimyo_mdao.plot_style.save_figure`) and returns the two paths. ``path`` may
end in ``.png`` or ``.pdf`` (the other file gets the other suffix) or have no such
suffix (both are appended). Nothing goes through ``pyplot``
(:mod:`daimyo_mdao.plot_style`).

Designs are named and coloured by :mod:`daimyo_mdao.design_labels` (``baseline``,
``D1 .. Dn``), the same in every figure and in ``summary.json``; each artist that
stands for a named design carries the gid ``design:<label>`` (:func:`design_gid`),
so that a test can find it. The planform figure lives in
:mod:`daimyo_mdao.planform_plots` and is re-exported here.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.lines import Line2D

from daimyo_mdao import plot_style
from daimyo_mdao.design_labels import (
    BASELINE_COLOR,
    BASELINE_LABEL,
    FAILED_COLOR,
    NEUTRAL_COLOR,
    design_colors,
    pareto_label,
    pareto_order,
)
from daimyo_mdao.pareto import pareto_indices
from daimyo_mdao.planform_plots import (
    PlanformOutline,
    draw_planform,
    planform_outline,
    plot_planforms,
)
from daimyo_mdao.plot_style import (
    HYPERVOLUME_AXIS_LABEL,
    OBJECTIVE_AXIS_LABELS,
    PNG_DPI,
    integer_axis,
    light_grid,
    new_figure,
    save_figure,
)

__all__ = [
    "PNG_DPI",
    "REALITY_GAP_METRICS",
    "new_figure",
    "save_figure",
    "design_gid",
    "plot_pareto",
    "PlanformOutline",
    "planform_outline",
    "draw_planform",
    "plot_planforms",
    "plot_convergence",
    "plot_reality_gap",
]

#: Metrics of :func:`plot_reality_gap`: key -> (axis label, factor from SI to the shown
#: unit, key of its spread over the Monte Carlo samples or None).
REALITY_GAP_METRICS: dict[str, tuple[str, float, str | None]] = {
    "rms_position_error": ("RMS position difference [m]", 1.0, "rms_position_error_std"),
    "max_position_error": ("max position difference [m]", 1.0, "max_position_error_std"),
    "rms_attitude_error": ("RMS attitude difference [deg]", 180.0 / math.pi,
                           "rms_attitude_error_std"),
    "max_attitude_error": ("max attitude difference [deg]", 180.0 / math.pi,
                           "max_attitude_error_std"),
    "thrust_integral_reference": ("thrust integral, low-fidelity reference [N s]", 1.0, None),
    "thrust_integral_mean": ("thrust integral, flown [N s]", 1.0, "thrust_integral_std"),
    "thrust_integral_difference": ("thrust integral, flown - reference [N s]", 1.0,
                                   "thrust_integral_difference_std"),
    "n_failed": ("failed Monte Carlo samples [count]", 1.0, None),
}

#: Metrics of :data:`REALITY_GAP_METRICS` that are counts (integer ticks).
_COUNT_METRICS = frozenset({"n_failed"})


def design_gid(label: str) -> str:
    """Return the gid of the artists that stand for the design ``label``."""
    return f"design:{label}"


# --------------------------------------------------------------------------- Pareto


def plot_pareto(
    evaluated_means: Sequence[float],
    evaluated_variances: Sequence[float],
    success_mask: Sequence[bool],
    pareto_idx: Sequence[int] | None,
    baseline: tuple[float, float] | None,
    path: str | Path,
    labels: Sequence[str] | None = None,
    log_variance: bool = False,
    title: str = "Pareto front: mean vs variance of the thrust integral",
) -> list[Path]:
    """Plot every evaluated design in the mean-variance plane with the Pareto front.

    Successful designs are grey dots, the Pareto designs are drawn in their
    label's colour, named, and joined by the attainment staircase (both
    objectives minimised), the baseline is a star. Failed designs are crosses
    where they have finite objective values; the legend counts all failed
    designs (those without values too).

    Parameters
    ----------
    evaluated_means, evaluated_variances : sequence of float
        Objectives of every evaluated design (NaN allowed for failed ones).
    success_mask : sequence of bool
        Whether each evaluation succeeded.
    pareto_idx : sequence of int or None
        Indices (into the evaluated arrays) of the Pareto designs; None: the
        non-dominated successful designs (:func:`daimyo_mdao.pareto.pareto_indices`).
    baseline : (float, float) or None
        ``(mean, variance)`` of the baseline design.
    path : str or Path
        Output file, see the module docstring.
    labels : sequence of str, optional
        Names of the Pareto designs, in the order of ``pareto_idx`` (default:
        ``D1, D2, ...`` in :func:`daimyo_mdao.design_labels.pareto_order`, as
        ``summary.json`` names them).
    log_variance : bool
        Logarithmic variance axis.
    title : str
        Figure title.

    Returns
    -------
    list of Path
        The PNG and the PDF.
    """
    mean = np.asarray(evaluated_means, dtype=float).ravel()
    var = np.asarray(evaluated_variances, dtype=float).ravel()
    ok = np.asarray(success_mask, dtype=bool).ravel()
    if not (mean.shape == var.shape == ok.shape):
        raise ValueError(
            f"means ({mean.size}), variances ({var.size}) and success_mask ({ok.size}) "
            "must have the same length"
        )
    if pareto_idx is None:
        objs = np.column_stack([mean, var])
        objs[~ok] = np.nan  # failed designs are never Pareto designs
        pareto_idx = pareto_indices(objs)
    idx = np.asarray(pareto_idx, dtype=int).ravel()
    if idx.size and (idx.min() < 0 or idx.max() >= mean.size):
        raise ValueError("pareto_idx holds an index outside the evaluated designs")
    if labels is not None and len(labels) != idx.size:
        raise ValueError("labels must have one entry per Pareto design")
    if labels is None:
        names = [""] * idx.size
        for k, j in enumerate(pareto_order(mean[idx], var[idx])):
            names[j] = pareto_label(k)
    else:
        names = [str(x) for x in labels]

    fig = new_figure(6.4, 4.8)
    ax = fig.add_subplot()
    finite = np.isfinite(mean) & np.isfinite(var)
    good = ok & finite
    ax.scatter(mean[good], var[good], s=18, color=NEUTRAL_COLOR,
               label=f"evaluated ({good.sum()})", zorder=2)
    failed = ~ok
    failed_drawn = failed & finite
    n_failed, n_hidden = int(failed.sum()), int((failed & ~finite).sum())
    failed_label = f"failed ({n_failed}" + (f", {n_hidden} without values)" if n_hidden else ")")
    # Drawn even when empty, so the legend always counts the failures.
    ax.scatter(mean[failed_drawn], var[failed_drawn], marker="x", s=24, color=FAILED_COLOR,
               label=failed_label, zorder=2)

    if idx.size:
        order = np.argsort(mean[idx], kind="stable")
        pm, pv = mean[idx][order], var[idx][order]
        stair_x = np.repeat(pm, 2)[1:]
        stair_y = np.repeat(pv, 2)[:-1]
        ax.plot(stair_x, stair_y, color="0.25", lw=1.0, zorder=3)
        ax.plot([], [], color="0.25", lw=1.0, marker="o", ms=7, mfc="w", mec="k", mew=0.6,
                label=f"Pareto set ({idx.size})")
        colors = design_colors(names)
        for j in order:
            name = names[j]
            ax.plot(mean[idx[j]], var[idx[j]], marker="o", ms=7, ls="none",
                    color=colors[name], mec="k", mew=0.6, zorder=4, gid=design_gid(name))
            ax.annotate(name, (mean[idx[j]], var[idx[j]]), textcoords="offset points",
                        xytext=(5, 5), fontsize=8, color="k")
    if baseline is not None:
        bm, bv = float(baseline[0]), float(baseline[1])
        ax.plot([bm], [bv], marker="*", ms=14, ls="none", color=BASELINE_COLOR, mec="k",
                mew=0.6, zorder=5, label=BASELINE_LABEL, gid=design_gid(BASELINE_LABEL))
        ax.axvline(bm, color=BASELINE_COLOR, lw=0.6, ls=":", zorder=1)
        ax.axhline(bv, color=BASELINE_COLOR, lw=0.6, ls=":", zorder=1)
    if log_variance:
        ax.set_yscale("log")
    ax.set_xlabel(OBJECTIVE_AXIS_LABELS[0])
    ax.set_ylabel(OBJECTIVE_AXIS_LABELS[1])
    ax.set_title(title, fontsize=10)
    light_grid(ax)
    ax.legend(fontsize=8, loc="best")
    return plot_style.save_figure(fig, path)


# --------------------------------------------------------------------------- convergence


def plot_convergence(
    hypervolume_per_evaluation: Sequence[float],
    objectives: Mapping[str, Sequence[float]] | Sequence[Sequence[float]] | np.ndarray,
    success: Sequence[bool] | None,
    path: str | Path,
    n_initial: int | None = None,
    *,
    objective_labels: Mapping[str, str] | None = None,
    named: Mapping[int, str] | None = None,
    baseline: Sequence[float] | None = None,
    reference_point: Sequence[float] | None = None,
    hypervolume_label: str = HYPERVOLUME_AXIS_LABEL,
    title: str = "Convergence of the outer optimisation "
                 "(L: thrust integral summed over the missions)",
) -> list[Path]:
    """Plot the hypervolume and each objective per evaluation of a BO run.

    Top panel: the dominated hypervolume after each evaluation. One panel per
    objective: the value of every successful evaluation (dots; the named
    designs in their colour), the best value so far (steps), the baseline
    (dotted). Failed evaluations are crosses along the bottom of every panel.
    The x-axis counts evaluations (integer ticks); a dashed line marks where
    the BO follows the initial design.

    Parameters
    ----------
    hypervolume_per_evaluation : sequence of float
        Hypervolume after each evaluation (``summary.json``'s
        ``hypervolume_history``, :func:`daimyo_mdao.pareto.hypervolume_history`).
    objectives : mapping or array
        Objective values per evaluation (NaN where failed): name -> sequence, or an
        array of shape (n_evaluations, n_objectives).
    success : sequence of bool or None
        Whether each evaluation succeeded (None: where every objective is finite).
    path : str or Path
        Output file, see the module docstring.
    n_initial : int, optional
        Number of evaluations of the initial design.
    objective_labels : mapping, optional
        Axis label per objective name (default: the name).
    named : mapping, optional
        Evaluation index (0-based) -> design label, drawn in its colour and named.
    baseline : sequence of float, optional
        The baseline's objective values, in the order of ``objectives``.
    reference_point : sequence of float, optional
        The hypervolume's reference point, written in the top panel.
    hypervolume_label : str
        Axis label of the hypervolume.
    title : str
        Figure title.

    Returns
    -------
    list of Path
        The PNG and the PDF.
    """
    hv = np.asarray(hypervolume_per_evaluation, dtype=float).ravel()
    if isinstance(objectives, Mapping):
        names = [str(k) for k in objectives]
        cols = [np.asarray(v, dtype=float).ravel() for v in objectives.values()]
    else:
        arr = np.asarray(objectives, dtype=float)
        arr = arr[:, None] if arr.ndim == 1 else arr
        names = [f"objective {k + 1}" for k in range(arr.shape[1])]
        cols = [arr[:, k] for k in range(arr.shape[1])]
    n = hv.size
    if any(c.size != n for c in cols):
        raise ValueError(f"every objective needs one value per evaluation ({n})")
    if success is None:
        ok = np.all([np.isfinite(c) for c in cols], axis=0) if cols else np.ones(n, bool)
    else:
        ok = np.asarray(success, dtype=bool).ravel()
    if ok.size != n:
        raise ValueError(f"success needs one entry per evaluation ({n}), got {ok.size}")
    labels = dict(objective_labels or {})
    named = dict(named or {})
    colors = design_colors(named.values())
    x = np.arange(1, n + 1)

    fig = new_figure(6.4, 2.0 + 1.7 * len(cols))
    axes = fig.subplots(1 + len(cols), 1, sharex=True, squeeze=False)[:, 0]
    axes[0].plot(x, hv, color="0.2", marker=".", ms=4, lw=1.2, label="hypervolume")
    axes[0].set_ylabel(hypervolume_label, fontsize=9)
    if reference_point is not None:
        ref = ", ".join(f"{v:.4g}" for v in reference_point)
        # bottom right, above the failure crosses: the curve rises there, and the
        # "BO starts" label sits at the top
        axes[0].text(0.99, 0.12, f"reference point ({ref})", transform=axes[0].transAxes,
                     ha="right", va="bottom", fontsize=7)
    for k, (ax, name, col) in enumerate(zip(axes[1:], names, cols)):
        good = ok & np.isfinite(col)
        ax.plot(x[good], col[good], ls="none", marker="o", ms=3.5, color=NEUTRAL_COLOR,
                label="evaluation")
        best = np.fmin.accumulate(np.where(good, col, np.inf))
        best = np.where(np.isfinite(best), best, np.nan)
        ax.plot(x, best, color="0.2", drawstyle="steps-post", lw=1.2, label="best so far")
        for i, label in sorted(named.items()):
            if 0 <= i < n and good[i]:
                ax.plot(x[i], col[i], ls="none", marker="o", ms=6, mec="k", mew=0.5,
                        color=colors[label], zorder=4, gid=design_gid(label))
                ax.annotate(label, (x[i], col[i]), textcoords="offset points", xytext=(4, 4),
                            fontsize=7)
        if baseline is not None and np.isfinite(baseline[k]):
            ax.axhline(float(baseline[k]), color=BASELINE_COLOR, lw=1.0, ls=":",
                       label=BASELINE_LABEL, gid=design_gid(BASELINE_LABEL))
        finite = col[good]
        if finite.size and finite.min() > 0 and finite.max() / finite.min() > 100:
            ax.set_yscale("log")
        ax.set_ylabel(labels.get(name, name), fontsize=9)
    n_failed = int(np.sum(~ok))
    for ax in axes:
        # failed evaluations: crosses along the bottom (drawn even when none, for the legend)
        ax.plot(x[~ok], np.full(n_failed, 0.04), ls="none", marker="x", ms=6,
                color=FAILED_COLOR, transform=ax.get_xaxis_transform(), clip_on=False,
                label=f"failed ({n_failed})")
        light_grid(ax)
        if n_initial is not None and 0 < n_initial < n:
            ax.axvline(n_initial + 0.5, color="k", lw=0.7, ls="--")
    if n_initial is not None and 0 < n_initial < n:
        axes[0].text(n_initial + 0.5, 0.92, " BO starts", transform=axes[0].get_xaxis_transform(),
                     va="top", fontsize=8)
    axes[-1].set_xlim(0.5, n + 0.5)
    integer_axis(axes[-1], "x")
    axes[-1].set_xlabel("evaluation")
    handles, legend_labels = axes[-1].get_legend_handles_labels()
    fig.legend(handles, legend_labels, loc="outside lower center", ncols=len(handles),
               fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=10)
    return plot_style.save_figure(fig, path)


# --------------------------------------------------------------------------- reality gap


def _gap_rows(table: Any) -> list[dict[str, Any]]:
    """Normalise a reality-gap table to a list of flat rows with design and mission."""
    if isinstance(table, Mapping):
        rows = []
        for design, per_mission in table.items():
            if not isinstance(per_mission, Mapping):
                raise ValueError(f"reality gap of design {design!r} must map missions to metrics")
            for mission, metrics in per_mission.items():
                rows.append({"design": str(design), "mission": str(mission), **metrics})
        return rows
    rows = [dict(r) for r in table]
    for r in rows:
        if "design" not in r or "mission" not in r:
            raise ValueError("every reality-gap row needs 'design' and 'mission'")
    return rows


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)


def _std_keys() -> set[str]:
    return {spec[2] for spec in REALITY_GAP_METRICS.values() if spec[2]}


def plot_reality_gap(
    table: Mapping[str, Mapping[str, Mapping[str, float]]] | Sequence[Mapping[str, Any]],
    path: str | Path,
    metrics: Sequence[str] | None = None,
) -> list[Path]:
    """Bar chart of the reality gap per design and mission.

    One panel per metric, missions along the axis, one bar per design in its
    label's colour; a metric with a spread (:data:`REALITY_GAP_METRICS`, or a
    ``<metric>_std`` entry) gets it as error bars. A metric that is zero (or
    missing) for every design and mission gets no panel; a line under the
    legend says so.

    Parameters
    ----------
    table : mapping or sequence of mappings
        Either ``{design: {mission: {metric: value, ...}}}`` or rows
        ``{"design": ..., "mission": ..., metric: value, ...}``. Metrics are
        the keys of :data:`REALITY_GAP_METRICS` (SI: m, rad, N s, counts); any
        other numeric key is plotted as it is.
    path : str or Path
        Output file, see the module docstring.
    metrics : sequence of str, optional
        Which metrics to plot, in order (default: every known metric present,
        then the other numeric keys).

    Returns
    -------
    list of Path
        The PNG and the PDF.
    """
    rows = _gap_rows(table)
    if not rows:
        raise ValueError("the reality-gap table is empty")
    designs = list(dict.fromkeys(r["design"] for r in rows))
    missions = list(dict.fromkeys(r["mission"] for r in rows))
    if metrics is None:
        skip = _std_keys()
        present = {k for r in rows for k, v in r.items()
                   if k not in ("design", "mission") and not k.endswith("_std")
                   and k not in skip and _is_number(v)}
        metrics = [m for m in REALITY_GAP_METRICS if m in present]
        metrics += sorted(present - set(metrics))
    if not metrics:
        raise ValueError("the reality-gap table holds no numeric metric")
    lookup = {(r["design"], r["mission"]): r for r in rows}

    def values(design: str, key: str | None, factor: float) -> np.ndarray:
        out = [lookup.get((design, m), {}).get(key, np.nan) if key else np.nan
               for m in missions]
        return np.array([float(v) if _is_number(v) else np.nan for v in out]) * factor

    drawn, dropped = [], []
    for metric in metrics:
        data = np.concatenate([values(d, metric, 1.0) for d in designs])
        finite = data[np.isfinite(data)]
        (drawn if finite.size and np.any(finite != 0.0) else dropped).append(metric)
    if not drawn:
        raise ValueError("every metric of the reality-gap table is zero or missing")

    ncols = 2 if len(drawn) > 1 else 1
    nrows = math.ceil(len(drawn) / ncols)
    fig = new_figure(5.2 * ncols, 2.9 * nrows + 0.8)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    width = 0.8 / len(designs)
    xs = np.arange(len(missions))
    colors = design_colors(designs)
    for k, metric in enumerate(drawn):
        ax = axes.flat[k]
        label, factor, std_key = REALITY_GAP_METRICS.get(metric, (metric, 1.0, None))
        std_key = std_key or f"{metric}_std"
        for j, design in enumerate(designs):
            vals, std = values(design, metric, factor), values(design, std_key, factor)
            bars = ax.bar(xs + (j - (len(designs) - 1) / 2) * width, vals, width * 0.92,
                          yerr=np.nan_to_num(std) if np.isfinite(std).any() else None,
                          capsize=2, color=colors[design], label=design,
                          error_kw={"ecolor": "k", "lw": 0.8})
            for patch in bars.patches:
                patch.set_gid(design_gid(design))
        ax.set_xticks(xs, missions)
        ax.set_ylabel(label, fontsize=8)
        if metric in _COUNT_METRICS:
            integer_axis(ax, "y")
        ax.axhline(0.0, color="k", lw=0.5)
        light_grid(ax, axis="y")
    for ax in axes.flat[len(drawn):]:
        ax.set_visible(False)
    handles = [Line2D([], [], color=colors[d], lw=6, label=d) for d in designs]
    notes = ["bars: mean over the Monte Carlo samples that flew; whiskers: their standard "
             "deviation"]
    if dropped:
        names = [REALITY_GAP_METRICS.get(m, (m,))[0].split(" [")[0] for m in dropped]
        notes.append("zero for every design and mission, so not drawn: " + ", ".join(names))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(designs), 6),
               fontsize=8, frameon=False, title="\n".join(notes), title_fontsize=7)
    fig.suptitle("Reality gap: low-fidelity reference vs emulator flight", fontsize=10)
    return plot_style.save_figure(fig, path)
