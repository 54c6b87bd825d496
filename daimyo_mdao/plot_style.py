"""Figure output and the axis conventions shared by every result figure.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas,
never through ``pyplot``: nothing here changes the caller's backend or leaves
figures open, so the plots are safe in long runs, in threads and without a display.

:func:`save_figure` is the one place a figure is written (PNG and PDF); the plot
modules call it as ``plot_style.save_figure`` so that a test can replace it in one
place and inspect what was drawn.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

__all__ = [
    "PNG_DPI",
    "OBJECTIVE_AXIS_LABELS",
    "OBJECTIVE_SHORT_LABELS",
    "HYPERVOLUME_AXIS_LABEL",
    "new_figure",
    "save_figure",
    "integer_axis",
    "light_grid",
]

#: Resolution of the PNG files [dots per inch].
PNG_DPI = 150

#: Axis labels of the two objectives of a DAIMYO run (``thrust_mean`` [N s] and
#: ``thrust_variance`` [(N s)^2] of the thrust integral summed over the missions).
OBJECTIVE_AXIS_LABELS: tuple[str, str] = (
    r"mean $\mathbb{E}_\epsilon[L]$ of the summed thrust integral [N s]",
    r"variance $\mathbb{V}_\epsilon[L]$ [N$^2$ s$^2$]",
)

#: The same, short (two lines), for the stacked panels of the convergence figure.
OBJECTIVE_SHORT_LABELS: tuple[str, str] = (
    "mean $\\mathbb{E}_\\epsilon[L]$\n[N s]",
    "variance $\\mathbb{V}_\\epsilon[L]$\n[N$^2$ s$^2$]",
)

#: Axis label of the hypervolume of the two objectives (their units multiplied).
HYPERVOLUME_AXIS_LABEL = "hypervolume\n[N$^3$ s$^3$]"


def new_figure(width: float, height: float, layout: str | None = "constrained") -> Figure:
    """Return a matplotlib figure on the Agg canvas (never pyplot: no backend change).

    Parameters
    ----------
    width, height : float
        Size [in].
    layout : str or None
        Layout engine; None for margins set by hand (a figure of many panels, where
        the constrained layout costs seconds).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig = Figure(figsize=(width, height), layout=layout)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | Path, formats: tuple[str, ...] = ("png", "pdf"),
                tight: bool = True) -> list[Path]:
    """Write ``fig`` as PNG and PDF next to ``path``; return the paths.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or Path
        May end in ``.png`` or ``.pdf`` (the other file gets the other suffix) or
        have no such suffix (both are appended).
    formats : tuple of str
        Which of ``png`` and ``pdf`` to write.
    tight : bool
        Crop to the drawn content (``bbox_inches="tight"``: what equal-aspect panels
        leave empty, never a label). False saves a third of the time of a figure of
        many panels whose constrained layout already fills the canvas.

    Returns
    -------
    list of Path
        The files, in the order of ``formats``.
    """
    base = Path(path)
    if base.suffix.lower() in (".png", ".pdf"):
        base = base.with_suffix("")
    base.parent.mkdir(parents=True, exist_ok=True)
    crop = {"bbox_inches": "tight", "pad_inches": 0.05} if tight else {}
    out = []
    for fmt in formats:
        target = base.parent / f"{base.name}.{fmt}"
        fig.savefig(target, dpi=PNG_DPI, **crop)
        out.append(target)
    return out


def integer_axis(ax: Axes, axis: str = "x") -> None:
    """Put ticks on integers only (counts: evaluations, samples) on one axis of ``ax``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    axis : {"x", "y"}
        Which axis.
    """
    target = ax.xaxis if axis == "x" else ax.yaxis
    target.set_major_locator(MaxNLocator(integer=True))


def light_grid(ax: Axes, axis: str = "both") -> None:
    """Draw the thin grid every result figure uses."""
    ax.grid(True, axis=axis, lw=0.4, alpha=0.5)
