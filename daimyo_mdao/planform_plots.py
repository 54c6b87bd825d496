"""The planform figure: half planforms of several designs side by side (the paper's figure).

This is the one place that knows the tail-sitter's geometry: it takes the 12 design
variables and asks :func:`daimyo_mdao.components.geometry.mass.geometry_and_mass`
(imported when called, so this module stays importable on its own) for the section
leading edges and chords. Designs are coloured by their label
(:mod:`daimyo_mdao.design_labels`), as in every other figure of a run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from daimyo_mdao import plot_style
from daimyo_mdao.design_labels import NEUTRAL_COLOR, design_colors

__all__ = ["PlanformOutline", "planform_outline", "draw_planform", "plot_planforms"]

#: Titles of the two bound designs drawn first.
BOUND_LABELS = ("lower bound design", "upper bound design")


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


def draw_planform(ax: Axes, outline: PlanformOutline, color: str = "#0072B2",
                  reference: PlanformOutline | None = None) -> None:
    """Draw one half planform on a matplotlib axes (y to the right, x downwards).

    The outline is the axes' first line (``ax.lines[0]``, ``(y, x)`` data in
    the order of :meth:`PlanformOutline.polygon`), the hinge line the second,
    the fuselage section the third; the elevon is filled, the propeller and
    the cog are marked. ``reference`` adds a dotted grey outline behind it.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    outline : PlanformOutline
        The design's outline.
    color : str
        The design's colour (:func:`daimyo_mdao.design_labels.design_color`).
    reference : PlanformOutline, optional
        An outline to overlay for comparison (the baseline's).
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
        ``D1`` ... in the order to draw, each drawn in its label's colour
        (:func:`daimyo_mdao.design_labels.design_colors`; the bounds in grey).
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
        panels += [(BOUND_LABELS[0], bounds[0]), (BOUND_LABELS[1], bounds[1])]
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
    fig = plot_style.new_figure(width, max(height, 2.5) + 0.3)
    named = design_colors(designs)
    colors = [NEUTRAL_COLOR] * (len(panels) - len(designs)) + [named[k] for k in designs]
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
    handles = [Patch(color="0.35", alpha=0.45, lw=0, label="elevon"),
               Line2D([], [], color="k", lw=1.0, ls="--", label="elevon hinge line"),
               Line2D([], [], marker="o", ms=6, mfc="w", mec="k", ls="none",
                      label="propeller"),
               Line2D([], [], marker="P", ms=7, color="k", ls="none",
                      label="centre of gravity")]
    if ref is not None:
        handles.append(Line2D([], [], color="0.5", lw=0.9, ls=":",
                              label=f"{reference} outline"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8,
               frameon=False)
    return plot_style.save_figure(fig, path)
