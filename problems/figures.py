"""Figures of the tail-sitter's flights (the paper's results figures)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from daimyo_mdao.components.constants import PAPER_LIMITS, ActuatorLimits


def _label_column(ax, j: int, ncol: int) -> None:
    """Axis labels (first column), grid, and legends (last column) of one mission column."""
    ax[4].set_xlabel("t [s]")
    if j == 0:
        for a, lab in zip(ax, ("position [m]", "attitude [deg]", "body rates [deg/s]",
                               "thrust [N]", "elevons [deg]")):
            a.set_ylabel(lab)
    for a in ax:
        a.grid(True, lw=0.3)
    if j == ncol - 1:
        for a in ax:
            a.legend(fontsize=7, loc="best")


def plot_flights(refs: list, result, path: Path, title: str = "", also_pdf: bool = False,
                 limits: ActuatorLimits = PAPER_LIMITS) -> Path:
    """Draw the paper's results figure: reference (dashed) against flown (solid) per mission.

    Rows: position, attitude, body rates, thrust, elevons; one column per
    mission; first, second and third components in blue, red and yellow as the
    paper's. The flown line is sample 0; with several samples the band is the
    Monte Carlo spread (minimum to maximum over the samples that flew).

    Parameters
    ----------
    refs : list of ReferenceTrajectory
        One per mission.
    result : FlightResult
        Flights with ``record=True``.
    path : Path
        Output file (``.png`` appended when it has no suffix).
    title : str
        Figure title.
    also_pdf : bool
        Also write the figure as PDF beside it.
    limits : ActuatorLimits
        Input limits drawn as dotted lines.

    Returns
    -------
    Path
        The written file.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure


    if not path.suffix:
        path = path.with_suffix(".png")
    deg = 180.0 / math.pi
    colors = ("tab:blue", "tab:red", "gold")
    ncol = len(refs)
    fig = Figure(figsize=(3.6 * ncol + 0.6, 11.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(5, ncol, squeeze=False, sharex="col")
    rows = [  # (columns of xi or u, scale, labels, from inputs)
        ((0, 1, 2), 1.0, ("x", "y", "z"), False),
        ((3, 4, 5), deg, ("psi", "phi", "theta"), False),
        ((9, 10, 11), deg, ("omega_x", "omega_y", "omega_z"), False),
        ((0, 1), 1.0, ("T1", "T2"), True),
        ((2, 3), deg, ("delta1", "delta2"), True),
    ]
    for j, ref in enumerate(refs):
        ax = axes[:, j]
        t = result.t[j]
        ok = result.success[j, :, 0]
        xi, u = result.xi[j][:, 0], result.u[j][:, 0]
        for r, (cols, scale, labels, is_input) in enumerate(rows):
            data = u if is_input else xi
            ref_data = ref.u if is_input else ref.xi
            for i, (col, lab) in enumerate(zip(cols, labels)):
                if np.sum(ok) > 1:
                    lo = np.nanmin(data[ok, :, col], axis=0) * scale
                    hi = np.nanmax(data[ok, :, col], axis=0) * scale
                    ax[r].fill_between(t, lo, hi, color=colors[i], alpha=0.2, lw=0)
                ax[r].plot(t, data[0, :, col] * scale, color=colors[i], lw=1.2, label=lab)
                if not ok[0]:  # a crashed flight's record ends at the crash: mark it there
                    last = np.nonzero(np.isfinite(data[0, :, col]))[0]
                    if last.size:
                        ax[r].plot(t[last[-1]], data[0, last[-1], col] * scale, "x",
                                   color=colors[i], ms=7, mew=2)
                # flown Euler angles are reported on the reference's (continuous) branch
                ref_col = ref_data[:, col]
                if not is_input and col in (3, 4, 5):
                    ref_col = np.unwrap(ref_col)
                ax[r].plot(ref.t, ref_col * scale, color=colors[i], lw=1.0, ls="--")
        for lim in (limits.thrust_min, limits.thrust_max):
            ax[3].axhline(lim, color="k", lw=0.6, ls=":")
        for lim in (-limits.elevon, limits.elevon):
            ax[4].axhline(lim * deg, color="k", lw=0.6, ls=":")
        n_ok = int(np.sum(ok))
        crash = "" if ok[0] else f", sample 0 crashed at {result.crash_time[j, 0, 0]:.2f} s"
        ax[0].set_title(f"{ref.mission} ({n_ok}/{ok.size} flew{crash})", fontsize=10)
        _label_column(ax, j, ncol)
    if title:
        fig.suptitle(title + "   (dashed: reference, solid: flown, band: Monte Carlo spread)",
                     fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    if also_pdf:
        fig.savefig(path.with_suffix(".pdf"))
    return path


def plot_references(refs: list, path: Path, limits: ActuatorLimits | None = None) -> Path:
    """Figure of position, attitude, body rates and inputs per mission with the limits.

    Parameters
    ----------
    refs : list of ReferenceTrajectory
        One column per mission.
    path : Path
        Output file; the suffix selects the format (``.png`` when none).
    limits : ActuatorLimits, optional
        Input limits drawn as dotted lines (default: the paper's).

    Returns
    -------
    Path
        The written file.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    limits = PAPER_LIMITS if limits is None else limits

    if not path.suffix:
        path = path.with_suffix(".png")
    ncol = len(refs)
    fig = Figure(figsize=(3.6 * ncol + 0.6, 11.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(5, ncol, squeeze=False, sharex="col")
    deg = 180.0 / math.pi
    for j, ref in enumerate(refs):
        t = ref.t
        ax = axes[:, j]
        for k, lab in enumerate(("x", "y", "z")):
            ax[0].plot(t, ref.xi[:, k], label=lab)
        for k, lab in enumerate(("psi", "phi", "theta")):
            ax[1].plot(t, ref.xi[:, 3 + k] * deg, label=lab)
        for k, lab in enumerate(("omega_x", "omega_y", "omega_z")):
            ax[2].plot(t, ref.xi[:, 9 + k] * deg, label=lab)
        ax[3].plot(t, ref.u[:, 0], label="T1 (left)")
        ax[3].plot(t, ref.u[:, 1], "--", label="T2 (right)")
        for lim in (limits.thrust_min, limits.thrust_max):
            ax[3].axhline(lim, color="k", lw=0.8, ls=":")
        ax[4].plot(t, ref.u[:, 2] * deg, label="delta1 (right)")
        ax[4].plot(t, ref.u[:, 3] * deg, "--", label="delta2 (left)")
        for lim in (-limits.elevon, limits.elevon):
            ax[4].axhline(lim * deg, color="k", lw=0.8, ls=":")
        ax[0].set_title(f"{ref.mission}  (T = {ref.T:.2f} s, "
                        f"{ref.thrust_integral:.1f} N s)", fontsize=10)
        _label_column(ax, j, ncol)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    return path
