"""Result plots of a DAIMYO run: Pareto front, planforms, convergence and the reality gap.

Every function takes plain arrays or dicts, writes one figure as PNG *and* PDF
and returns the two paths. ``path`` may end in ``.png`` or ``.pdf`` (the other
file gets the other suffix) or have no such suffix (both are appended).

The figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg
canvas, never through ``pyplot``: nothing here changes the caller's backend or
leaves figures open, so the functions are safe in long runs, in threads and
without a display.

The planform figure is the one place that knows the tail-sitter's geometry: it
takes the 12 design variables and asks
:func:`daimyo_mdao.components.geometry.mass.geometry_and_mass` (imported when
called, so this module stays importable on its own) for the section leading
edges and chords.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from daimyo_mdao.pareto import pareto_indices

#: Resolution of the PNG files [dots per inch].
PNG_DPI = 150

#: Metrics of :func:`plot_reality_gap`: key -> (axis label, factor from SI to the shown unit).
REALITY_GAP_METRICS: dict[str, tuple[str, float]] = {
    "rms_position_error": ("RMS position difference [m]", 1.0),
    "max_position_error": ("max position difference [m]", 1.0),
    "rms_attitude_error": ("RMS attitude difference [deg]", 180.0 / math.pi),
    "max_attitude_error": ("max attitude difference [deg]", 180.0 / math.pi),
    "thrust_integral_difference": ("thrust integral, flown - reference [N s]", 1.0),
}


# --------------------------------------------------------------------------- output


def new_figure(width: float, height: float) -> Figure:
    """Return a matplotlib figure on the Agg canvas (never pyplot: no backend change)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | Path) -> list[Path]:
    """Write ``fig`` as PNG and PDF next to ``path``; return the two paths."""
    base = Path(path)
    if base.suffix.lower() in (".png", ".pdf"):
        base = base.with_suffix("")
    base.parent.mkdir(parents=True, exist_ok=True)
    png = base.parent / (base.name + ".png")
    pdf = base.parent / (base.name + ".pdf")
    # "tight" crops what equal-aspect panels leave empty and never clips a label.
    fig.savefig(png, dpi=PNG_DPI, bbox_inches="tight", pad_inches=0.05)
    fig.savefig(pdf, bbox_inches="tight", pad_inches=0.05)
    return [png, pdf]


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

    Successful designs are dots, the Pareto designs are highlighted and joined
    by the attainment staircase (both objectives minimised), the baseline is
    a star. Failed designs are crosses where they have finite objective
    values; the legend counts all failed designs (those without values too).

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
        Names written next to the Pareto designs, in the order of
        ``pareto_idx`` (default: ``D1, D2, ...`` by increasing mean).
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

    fig = new_figure(6.4, 4.8)
    ax = fig.add_subplot()
    finite = np.isfinite(mean) & np.isfinite(var)
    good = ok & finite
    ax.scatter(mean[good], var[good], s=18, color="0.55", label=f"evaluated ({good.sum()})",
               zorder=2)
    failed = ~ok
    failed_drawn = failed & finite
    n_failed, n_hidden = int(failed.sum()), int((failed & ~finite).sum())
    failed_label = f"failed ({n_failed}" + (f", {n_hidden} without values)" if n_hidden else ")")
    # Drawn even when empty, so the legend always counts the failures.
    ax.scatter(mean[failed_drawn], var[failed_drawn], marker="x", s=24, color="tab:red",
               label=failed_label, zorder=2)

    if idx.size:
        order = np.argsort(mean[idx], kind="stable")
        pm, pv = mean[idx][order], var[idx][order]
        stair_x = np.repeat(pm, 2)[1:]
        stair_y = np.repeat(pv, 2)[:-1]
        ax.plot(stair_x, stair_y, color="tab:blue", lw=1.2, zorder=3)
        ax.scatter(pm, pv, s=42, color="tab:blue", edgecolor="k", zorder=4,
                   label=f"Pareto set ({idx.size})")
        names = (list(np.asarray(labels, dtype=object)[order]) if labels is not None
                 else [f"D{k + 1}" for k in range(idx.size)])
        for x, y, name in zip(pm, pv, names):
            ax.annotate(str(name), (x, y), textcoords="offset points", xytext=(5, 5),
                        fontsize=8, color="tab:blue")
    if baseline is not None:
        bm, bv = float(baseline[0]), float(baseline[1])
        ax.scatter([bm], [bv], marker="*", s=160, color="tab:orange", edgecolor="k",
                   zorder=5, label="baseline")
        ax.axvline(bm, color="tab:orange", lw=0.6, ls=":", zorder=1)
        ax.axhline(bv, color="tab:orange", lw=0.6, ls=":", zorder=1)
    if log_variance:
        ax.set_yscale("log")
    ax.set_xlabel(r"mean $\mathbb{E}_\epsilon[L]$ of the summed thrust integral [N s]")
    ax.set_ylabel(r"variance $\mathbb{V}_\epsilon[L]$ [N$^2$ s$^2$]")
    ax.set_title(title, fontsize=10)
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(fontsize=8, loc="best")
    return save_figure(fig, path)


# --------------------------------------------------------------------------- planforms


@dataclass(frozen=True)
class PlanformOutline:
    """Coordinates of a half planform as drawn (y spanwise, x aft of the symmetry LE) [m].

    Attributes
    ----------
    leading_edge, trailing_edge : ndarray, shape (3, 2)
        ``(y, x)`` of the symmetry, fuselage and tip sections.
    hinge_line : ndarray, shape (2, 2)
        ``(y, x)`` of the elevon hinge at the fuselage section and at the tip:
        ``x_le + f_con c`` (the elevon spans the outer panel's trailing edge).
    propeller : ndarray, shape (2,)
        ``(y, x)`` of the propeller: leading edge at the middle of the outer panel.
    cog : ndarray, shape (2,)
        ``(y, x)`` of the centre of gravity.
    """

    leading_edge: np.ndarray
    trailing_edge: np.ndarray
    hinge_line: np.ndarray
    propeller: np.ndarray
    cog: np.ndarray

    def polygon(self) -> np.ndarray:
        """Return the closed outline ``(y, x)``: leading edge out, trailing edge back."""
        return np.vstack([self.leading_edge, self.trailing_edge[::-1], self.leading_edge[:1]])

    def elevon(self) -> np.ndarray:
        """Return the closed outline ``(y, x)`` of the elevon (hinge line to trailing edge)."""
        return np.vstack([self.hinge_line, self.trailing_edge[2:0:-1], self.hinge_line[:1]])


def planform_outline(
    design: Mapping[str, float],
    geometry: Callable[[Mapping[str, float]], Mapping[str, Any]] | None = None,
) -> PlanformOutline:
    """Compute the drawn outline of a design's half planform.

    Parameters
    ----------
    design : mapping
        The 12 design variables (m, deg, -).
    geometry : callable, optional
        ``design -> dict`` with ``x_le y_le chord`` per section (3,), ``x_cog``,
        ``lT_x`` and ``lT_y``; default
        :func:`daimyo_mdao.components.geometry.mass.geometry_and_mass` (bounds not
        enforced, so any geometrically valid design can be drawn).

    Returns
    -------
    PlanformOutline
        The coordinates.

    Notes
    -----
    The hinge line sits at the fraction ``f_con`` of the local chord from the
    leading edge at both ends of the outer panel (the paper: "the fraction of
    the chord at the tip where the control surface starts"; a smaller
    ``f_con`` is a larger elevon, as the paper's optimal designs show). The
    propeller is drawn at the leading edge of the middle of the outer panel,
    ``(lT_y, x_cog - lT_x)``, the station the lever arms are computed from.
    """
    if geometry is None:
        from daimyo_mdao.components.geometry.mass import geometry_and_mass

        def geometry(d):
            return geometry_and_mass(d, check_bounds=False)

    geo = geometry(design)
    y = np.asarray(geo["y_le"], dtype=float)
    x = np.asarray(geo["x_le"], dtype=float)
    c = np.asarray(geo["chord"], dtype=float)
    f_con = float(design["f_con"])
    le = np.column_stack([y, x])
    te = np.column_stack([y, x + c])
    hinge = np.column_stack([y[1:], x[1:] + f_con * c[1:]])
    prop = np.array([float(geo["lT_y"]), float(geo["x_cog"]) - float(geo["lT_x"])])
    cog = np.array([0.0, float(geo["x_cog"])])
    return PlanformOutline(le, te, hinge, prop, cog)


def draw_planform(ax, outline: PlanformOutline, color: str = "tab:blue",
                  reference: PlanformOutline | None = None) -> None:
    """Draw one half planform on a matplotlib axes (y to the right, x downwards).

    The outline is the axes' first line (``ax.lines[0]``, ``(y, x)`` data in
    the order of :meth:`PlanformOutline.polygon`), the hinge line the second,
    the fuselage section the third; the elevon is filled, the propeller and
    the cog are marked. ``reference`` adds a dashed grey outline behind it.
    """
    poly = outline.polygon()
    ax.plot(poly[:, 0], poly[:, 1], color=color, lw=1.6, zorder=3)
    ax.plot(outline.hinge_line[:, 0], outline.hinge_line[:, 1], color="k", lw=1.0, ls="--",
            zorder=4)
    fus = np.vstack([outline.leading_edge[1], outline.trailing_edge[1]])
    ax.plot(fus[:, 0], fus[:, 1], color=color, lw=0.6, alpha=0.7, zorder=3)
    ax.fill(poly[:, 0], poly[:, 1], color=color, alpha=0.15, lw=0, zorder=2)
    elev = outline.elevon()
    ax.fill(elev[:, 0], elev[:, 1], color=color, alpha=0.45, lw=0, zorder=2)
    ax.plot(*outline.propeller, marker="o", ms=6, mfc="w", mec="k", ls="none", zorder=5)
    ax.plot(*outline.cog, marker="P", ms=7, color="k", ls="none", zorder=5)
    if reference is not None:
        ref = reference.polygon()
        ax.plot(ref[:, 0], ref[:, 1], color="0.5", lw=0.9, ls=":", zorder=1)


def plot_planforms(
    designs: Mapping[str, Mapping[str, float]],
    bounds: tuple[Mapping[str, float], Mapping[str, float]] | None,
    path: str | Path,
    reference: str | None = "baseline",
    ncols: int = 4,
    geometry: Callable[[Mapping[str, float]], Mapping[str, Any]] | None = None,
) -> list[Path]:
    """Draw the half planforms of several designs side by side (the paper's planform figure).

    Parameters
    ----------
    designs : mapping
        Label -> the 12 design variables (m, deg, -), e.g. ``baseline``,
        ``D1`` ... in the order to draw.
    bounds : (mapping, mapping) or None
        Lower and upper bounds of the design variables; drawn first as the
        "lower bound design" and "upper bound design".
    path : str or Path
        Output file, see the module docstring.
    reference : str or None
        Label of a design in ``designs`` whose outline is overlaid (dotted
        grey) on every other panel for comparison; ignored if absent.
    ncols : int
        Panels per row.
    geometry : callable, optional
        See :func:`planform_outline`.

    Returns
    -------
    list of Path
        The PNG and the PDF.
    """
    panels: list[tuple[str, Mapping[str, float]]] = []
    if bounds is not None:
        panels += [("lower bound design", bounds[0]), ("upper bound design", bounds[1])]
    panels += list(designs.items())
    if not panels:
        raise ValueError("no design to draw")
    outlines = [(label, planform_outline(d, geometry)) for label, d in panels]
    ref = None
    if reference is not None and reference in designs:
        ref = dict(outlines)[reference]

    all_pts = np.vstack([np.vstack([o.polygon(), o.propeller, o.cog]) for _, o in outlines])
    ymax = all_pts[:, 0].max() * 1.06
    xmin, xmax = all_pts[:, 1].min(), all_pts[:, 1].max()
    pad = 0.05 * (xmax - xmin)
    ncols = max(1, min(ncols, len(outlines)))
    nrows = math.ceil(len(outlines) / ncols)
    width = 3.0 * ncols
    panel_height = 0.85 * width / ncols * (xmax - xmin + 2 * pad) / (ymax + 0.02)
    height = nrows * (panel_height + 0.55) + 0.35
    fig = new_figure(width, max(height, 2.5))
    colors = ["tab:gray", "tab:gray"] if bounds is not None else []
    palette = ["tab:orange", "tab:blue", "tab:green", "tab:purple", "tab:red", "tab:brown",
               "tab:pink", "tab:olive", "tab:cyan"]
    colors += [("tab:orange" if label == reference else palette[1 + k % (len(palette) - 1)])
               for k, label in enumerate(designs)]
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True, sharey=True)
    for k, (label, outline) in enumerate(outlines):
        ax = axes.flat[k]
        draw_planform(ax, outline, color=colors[k],
                      reference=ref if (ref is not None and label != reference) else None)
        ax.set_title(label, fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(-0.02, ymax)
        ax.set_ylim(xmax + pad, xmin - pad)  # x (aft) grows downwards, nose up
        ax.grid(True, lw=0.3, alpha=0.5)
    for ax in axes.flat[len(outlines):]:
        ax.set_visible(False)
    for col in range(ncols):
        # The lowest drawn panel of each column carries the span axis.
        bottom = axes[(len(outlines) - 1 - col) // ncols, col]
        bottom.xaxis.set_tick_params(labelbottom=True)
        bottom.set_xlabel("y (span) [m]", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("x (aft) [m]", fontsize=8)
    fig.suptitle("Half planforms (dashed: elevon hinge line, o: propeller, +: cog)",
                 fontsize=9)
    return save_figure(fig, path)


# --------------------------------------------------------------------------- convergence


def plot_convergence(
    hypervolume_per_iteration: Sequence[float],
    best_values: Mapping[str, Sequence[float]] | Sequence[Sequence[float]] | np.ndarray,
    path: str | Path,
    n_initial: int | None = None,
) -> list[Path]:
    """Plot the hypervolume and the best objective values per iteration of a BO run.

    Parameters
    ----------
    hypervolume_per_iteration : sequence of float
        Dominated hypervolume after each iteration (NaN before the first success), as
        :func:`daimyo_mdao.pareto.hypervolume_history` gives it: ``summary.json``'s
        ``hypervolume_history`` (one value per evaluation, in the objectives' units)
        or the driver's ``hypervolume_history`` (one per BO iteration).
    best_values : mapping or array
        Best value of each objective so far, per iteration: a mapping
        name -> sequence, or an array of shape (n_iterations, n_objectives).
    path : str or Path
        Output file, see the module docstring.
    n_initial : int, optional
        Number of DoE iterations; a vertical line marks where the BO starts.

    Returns
    -------
    list of Path
        The PNG and the PDF.
    """
    hv = np.asarray(hypervolume_per_iteration, dtype=float).ravel()
    if isinstance(best_values, Mapping):
        names = [str(k) for k in best_values]
        cols = [np.asarray(v, dtype=float).ravel() for v in best_values.values()]
    else:
        arr = np.asarray(best_values, dtype=float)
        if arr.ndim == 1:
            arr = arr[:, None]
        names = [f"objective {k + 1}" for k in range(arr.shape[1])]
        cols = [arr[:, k] for k in range(arr.shape[1])]
    fig = new_figure(6.4, 2.0 + 1.6 * len(cols))
    axes = fig.subplots(1 + len(cols), 1, sharex=True, squeeze=False)[:, 0]
    axes[0].plot(np.arange(1, hv.size + 1), hv, color="tab:blue", marker=".", ms=3, lw=1.2)
    axes[0].set_ylabel("hypervolume")
    for ax, name, col in zip(axes[1:], names, cols):
        ax.plot(np.arange(1, col.size + 1), col, color="tab:green", drawstyle="steps-post",
                lw=1.2)
        finite = col[np.isfinite(col)]
        if finite.size and finite.min() > 0 and finite.max() / finite.min() > 100:
            ax.set_yscale("log")
        ax.set_ylabel(f"best {name}")
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.5)
        if n_initial is not None:
            ax.axvline(n_initial + 0.5, color="k", lw=0.7, ls="--")
    if n_initial is not None:
        axes[0].text(n_initial + 0.5, 0.04, " BO starts", transform=axes[0].get_xaxis_transform(),
                     va="bottom", fontsize=8)
    axes[-1].set_xlabel("iteration")
    fig.suptitle("Convergence of the outer optimisation", fontsize=10)
    return save_figure(fig, path)


# --------------------------------------------------------------------------- reality gap


def _gap_rows(table) -> list[dict[str, Any]]:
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


def plot_reality_gap(
    table: Mapping[str, Mapping[str, Mapping[str, float]]] | Sequence[Mapping[str, Any]],
    path: str | Path,
    metrics: Sequence[str] | None = None,
) -> list[Path]:
    """Bar chart of the reality gap per design and mission.

    One panel per metric, missions along the axis, one bar per design; a
    metric with a ``<metric>_std`` entry gets that spread (over the Monte Carlo
    samples) as error bars.

    Parameters
    ----------
    table : mapping or sequence of mappings
        Either ``{design: {mission: {metric: value, ...}}}`` or rows
        ``{"design": ..., "mission": ..., metric: value, ...}``. Metrics are
        the keys of :data:`REALITY_GAP_METRICS` (SI: m, rad, N s); any other
        numeric key is plotted as it is.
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
        present = {k for r in rows for k, v in r.items()
                   if k not in ("design", "mission") and not k.endswith("_std")
                   and isinstance(v, (int, float, np.floating, np.integer))
                   and not isinstance(v, bool)}
        metrics = [m for m in REALITY_GAP_METRICS if m in present]
        metrics += sorted(present - set(metrics))
    if not metrics:
        raise ValueError("the reality-gap table holds no numeric metric")
    lookup = {(r["design"], r["mission"]): r for r in rows}

    ncols = 2 if len(metrics) > 1 else 1
    nrows = math.ceil(len(metrics) / ncols)
    fig = new_figure(5.2 * ncols, 2.9 * nrows + 0.6)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    width = 0.8 / len(designs)
    xs = np.arange(len(missions))
    palette = ["tab:orange", "tab:blue", "tab:green", "tab:purple", "tab:red", "tab:brown",
               "tab:pink", "tab:olive", "tab:cyan", "tab:gray"]
    for k, metric in enumerate(metrics):
        ax = axes.flat[k]
        label, factor = REALITY_GAP_METRICS.get(metric, (metric, 1.0))
        for j, design in enumerate(designs):
            vals = np.array([float(lookup.get((design, m), {}).get(metric, np.nan))
                             for m in missions]) * factor
            std = np.array([float(lookup.get((design, m), {}).get(f"{metric}_std", np.nan))
                            for m in missions]) * factor
            yerr = std if np.isfinite(std).any() else None
            ax.bar(xs + (j - (len(designs) - 1) / 2) * width, vals, width * 0.92,
                   yerr=None if yerr is None else np.nan_to_num(yerr), capsize=2,
                   color=palette[j % len(palette)], label=design)
        ax.set_xticks(xs, missions)
        ax.set_ylabel(label, fontsize=8)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.grid(True, axis="y", lw=0.4, alpha=0.5)
    for ax in axes.flat[len(metrics):]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(designs), 6),
               fontsize=8)
    fig.suptitle("Reality gap: low-fidelity reference vs emulator flight", fontsize=10)
    return save_figure(fig, path)
