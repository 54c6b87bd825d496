"""Figures of the tail-sitter's flights (the paper's results figures).

The flights figure is drawn from a :class:`FlightFigureData`, a small record of
what it shows, so that ``daimyo report DIR`` redraws it from the run folder
(``flights_<label>.npz``, :meth:`FlightFigureData.save`) without flying again.
Per mission it holds

* the reference: the low-fidelity trajectory of the OCP, its elevons as the
  *absolute* deflections the controller commands on it in still air -- the
  low-fidelity deviation plus the trim schedule of the aero block
  (:meth:`~daimyo_mdao.components.flight.controller.CascadedController.trim_deflection`
  along the reference, :func:`reference_trims`), comparable with the flown
  deflections;
* the median sample: of the Monte Carlo samples that flew, the one whose thrust
  integral (the objective's per-sample value) is the median (the lower one of an
  even count), drawn solid -- a flown trajectory, never a point-wise mix of
  samples; when no sample flew, the failed sample that flew longest;
* the band: the point-wise minimum to maximum of the samples that flew;
* the crash point (time and the last recorded state and input) of every failed
  sample, marked with a cross.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from daimyo_mdao import plot_style
from daimyo_mdao.components.attitude import euler_to_rotation
from daimyo_mdao.components.constants import PAPER_LIMITS, ActuatorLimits
from daimyo_mdao.design_labels import COMPONENT_COLORS, FAILED_COLOR

__all__ = ["MissionFlights", "FlightFigureData", "reference_trims", "design_trims",
           "flight_figure_data", "draw_flights", "plot_flights", "plot_references"]

_DEG = 180.0 / math.pi

#: Rows of the flight figures: (label, state or input columns, factor, from the inputs,
#: component names).
ROWS: tuple[tuple[str, tuple[int, ...], float, bool, tuple[str, ...]], ...] = (
    ("position [m]", (0, 1, 2), 1.0, False, ("x", "y", "z")),
    ("attitude [deg]", (3, 4, 5), _DEG, False,
     (r"$\psi$ (yaw)", r"$\phi$ (roll)", r"$\theta$ (pitch)")),
    ("body rates [deg/s]", (9, 10, 11), _DEG, False,
     (r"$\omega_x$", r"$\omega_y$", r"$\omega_z$")),
    ("thrust [N]", (0, 1), 1.0, True, (r"$T_1$ (left)", r"$T_2$ (right)")),
    ("elevons [deg]", (2, 3), _DEG, True, (r"$\delta_1$ (right)", r"$\delta_2$ (left)")),
)

#: Arrays of :class:`MissionFlights` stored in the ``.npz`` record.
_ARRAYS = ("t", "median_xi", "median_u", "low_xi", "high_xi", "low_u", "high_u", "ref_t",
           "ref_xi", "ref_u", "crash_t", "crash_xi", "crash_u")


@dataclass(frozen=True)
class MissionFlights:
    """What the flights figure shows of one mission (SI units, radians).

    Attributes
    ----------
    mission : str
        Mission name.
    t : ndarray, shape (K,)
        Sample times of the flights [s].
    median_xi, median_u : ndarray, shape (K, 12) and (K, 4)
        The solid line: the median sample (module docstring); NaN after a crash.
    low_xi, high_xi, low_u, high_u : ndarray
        The band, point-wise over the samples that flew (NaN when fewer than two flew).
    ref_t, ref_xi, ref_u : ndarray, shapes (N,), (N, 12), (N, 4)
        The reference; Euler angles unwrapped, elevons absolute when
        :attr:`FlightFigureData.elevons_absolute`.
    crash_t, crash_xi, crash_u : ndarray, shapes (F,), (F, 12), (F, 4)
        Time and last recorded state and input of each of the F failed samples.
    n_samples, n_flown : int
        Monte Carlo samples flown, of which flew without crash.
    solid : str
        ``"median"`` or ``"longest failed"`` (what the solid line is).
    """

    mission: str
    t: np.ndarray
    median_xi: np.ndarray
    median_u: np.ndarray
    low_xi: np.ndarray
    high_xi: np.ndarray
    low_u: np.ndarray
    high_u: np.ndarray
    ref_t: np.ndarray
    ref_xi: np.ndarray
    ref_u: np.ndarray
    crash_t: np.ndarray
    crash_xi: np.ndarray
    crash_u: np.ndarray
    n_samples: int
    n_flown: int
    solid: str = "median"


@dataclass(frozen=True)
class FlightFigureData:
    """The record the flights figure of one design is drawn from.

    Attributes
    ----------
    label : str
        The design's label (``baseline``, ``D1``, ...).
    missions : list of MissionFlights
        One per mission, in the problem's order.
    limits : ActuatorLimits
        Input limits drawn as dotted lines.
    elevons_absolute : bool
        The reference elevons include the trim (False: low-fidelity deviations).
    """

    label: str
    missions: list[MissionFlights] = field(default_factory=list)
    limits: ActuatorLimits = PAPER_LIMITS
    elevons_absolute: bool = True

    def save(self, path: str | Path) -> Path:
        """Write the record as a compressed ``.npz`` (float32 arrays); return its path."""
        path = Path(path).with_suffix(".npz")
        out: dict[str, Any] = {
            "label": np.array(self.label), "elevons_absolute": np.array(self.elevons_absolute),
            "missions": np.array([m.mission for m in self.missions]),
            "solid": np.array([m.solid for m in self.missions]),
            "counts": np.array([[m.n_samples, m.n_flown] for m in self.missions], dtype=int),
            "limits": np.array([self.limits.thrust_min, self.limits.thrust_max,
                                self.limits.elevon]),
        }
        for j, m in enumerate(self.missions):
            for key in _ARRAYS:
                out[f"m{j}_{key}"] = np.asarray(getattr(m, key), dtype=np.float32)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **out)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "FlightFigureData":
        """Read a record written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as d:
            thrust_min, thrust_max, elevon = (float(v) for v in d["limits"])
            missions = []
            for j, name in enumerate(d["missions"]):
                arrays = {key: np.asarray(d[f"m{j}_{key}"], dtype=float) for key in _ARRAYS}
                n_samples, n_flown = (int(v) for v in d["counts"][j])
                missions.append(MissionFlights(mission=str(name), n_samples=n_samples,
                                               n_flown=n_flown, solid=str(d["solid"][j]),
                                               **arrays))
            return cls(label=str(d["label"]), missions=missions,
                       limits=ActuatorLimits(thrust_min=thrust_min, thrust_max=thrust_max,
                                             elevon=elevon),
                       elevons_absolute=bool(d["elevons_absolute"]))


def reference_trims(refs: Sequence[Any], controller: Any) -> list[np.ndarray]:
    """Elevon trim the controller adds along each reference in still air [rad].

    Parameters
    ----------
    refs : sequence of ReferenceTrajectory
        One per mission.
    controller : CascadedController
        The design's controller (its trim schedule: ``delta_star``, ``trim_slope``).

    Returns
    -------
    list of ndarray
        Per mission, the trim ``(N,)`` at the reference nodes: the schedule at the
        reference's body-frame velocity (no wind: air velocity = ground velocity).
    """
    out = []
    for ref in refs:
        xi = np.asarray(ref.xi, dtype=float)
        rot = euler_to_rotation(xi[:, 3], xi[:, 4], xi[:, 5])  # local -> global, (3, 3, N)
        v_loc = np.einsum("jin,nj->in", rot, xi[:, 6:9])        # R^T v_global
        out.append(np.asarray(controller.trim_deflection(v_loc), dtype=float))
    return out


def design_trims(refs: Sequence[Any], coefficients: Any, aero: Any,
                 limits: ActuatorLimits = PAPER_LIMITS) -> list[np.ndarray]:
    """Elevon trim along each reference of a design, from its aero block's trim schedule.

    Parameters
    ----------
    refs : sequence of ReferenceTrajectory
        One per mission.
    coefficients : LFCoefficients
        The design's low-fidelity model (the controller's).
    aero : AeroResult or mapping
        The aero block's results (``delta_star alpha_star incidence trim_slope``).
    limits : ActuatorLimits
        The vehicle's input limits (the trim is limited to the elevon range).

    Returns
    -------
    list of ndarray
        As :func:`reference_trims`, with the controller the emulator flies.
    """
    from daimyo_mdao.components.flight.controller import CascadedController, trim_kwargs

    controller = CascadedController(coefficients, limits=limits, **trim_kwargs(aero))
    return reference_trims(refs, controller)


def _last_finite(a: np.ndarray) -> tuple[int, np.ndarray]:
    """Index and row of the last row of ``a`` (K, n) with a finite first column."""
    rows = np.flatnonzero(np.isfinite(a[:, 0]))
    k = int(rows[-1]) if rows.size else 0
    return k, a[k]


def flight_figure_data(refs: Sequence[Any], result: Any, label: str = "",
                       trims: Sequence[np.ndarray] | None = None,
                       limits: ActuatorLimits = PAPER_LIMITS) -> FlightFigureData:
    """Reduce recorded flights to what the flights figure shows (module docstring).

    Parameters
    ----------
    refs : sequence of ReferenceTrajectory
        One per mission.
    result : FlightResult
        Flights with ``record=True`` (the first gain set is drawn).
    label : str
        The design's label.
    trims : sequence of ndarray, optional
        Per mission the elevon trim at the reference nodes (:func:`reference_trims`);
        None: the reference elevons stay low-fidelity deviations from the trim.
    limits : ActuatorLimits
        Input limits.

    Returns
    -------
    FlightFigureData
    """
    missions = []
    for j, ref in enumerate(refs):
        ok = np.asarray(result.success[j, :, 0], dtype=bool)
        xi = np.asarray(result.xi[j][:, 0], dtype=float)      # (S, K, 12)
        u = np.asarray(result.u[j][:, 0], dtype=float)        # (S, K, 4)
        flown = np.flatnonzero(ok)
        if flown.size:
            thrust = np.asarray(result.thrust_integral[j, flown, 0], dtype=float)
            solid = "median"
            pick = int(flown[np.argsort(thrust, kind="stable")[(flown.size - 1) // 2]])
        else:
            solid = "longest failed"
            pick = int(np.nanargmax(np.nan_to_num(result.crash_time[j, :, 0], nan=-1.0)))
        nan_band = np.full(xi.shape[1:], np.nan), np.full(u.shape[1:], np.nan)
        if flown.size > 1:
            band = (np.nanmin(xi[flown], axis=0), np.nanmax(xi[flown], axis=0),
                    np.nanmin(u[flown], axis=0), np.nanmax(u[flown], axis=0))
        else:
            band = (nan_band[0], nan_band[0], nan_band[1], nan_band[1])
        failed = np.flatnonzero(~ok)
        crash_t, crash_xi, crash_u = [], [], []
        for s in failed:
            k, row = _last_finite(xi[s])
            crash_t.append(float(result.t[j][k]))
            crash_xi.append(row)
            crash_u.append(_last_finite(u[s])[1])
        ref_xi = np.array(ref.xi, dtype=float)
        ref_xi[:, 3:6] = np.unwrap(ref_xi[:, 3:6], axis=0)  # flown angles: reference branch
        ref_u = np.array(ref.u, dtype=float)
        if trims is not None:
            ref_u[:, 2:4] += np.asarray(trims[j], dtype=float)[:, None]
        missions.append(MissionFlights(
            mission=str(ref.mission), t=np.asarray(result.t[j], dtype=float),
            median_xi=xi[pick], median_u=u[pick], low_xi=band[0], high_xi=band[1],
            low_u=band[2], high_u=band[3], ref_t=np.asarray(ref.t, dtype=float),
            ref_xi=ref_xi, ref_u=ref_u, crash_t=np.array(crash_t, dtype=float),
            crash_xi=np.array(crash_xi, dtype=float).reshape(-1, 12),
            crash_u=np.array(crash_u, dtype=float).reshape(-1, 4),
            n_samples=int(ok.size), n_flown=int(flown.size), solid=solid))
    return FlightFigureData(label=label, missions=missions, limits=limits,
                            elevons_absolute=trims is not None)


def _label_column(ax: Sequence[Any], j: int, ncol: int) -> None:
    """Axis labels (first column), grid, and legends (last column) of one mission column."""
    ax[-1].set_xlabel("t [s]")
    for a, row in zip(ax, ROWS):
        if j == 0:
            a.set_ylabel(row[0])
        a.grid(True, lw=0.3)
        if j == ncol - 1:
            a.legend(fontsize=7, loc="best")


def draw_flights(data: FlightFigureData, path: str | Path, title: str | None = None,
                 also_pdf: bool = True) -> list[Path]:
    """Draw the paper's results figure from a :class:`FlightFigureData`.

    Rows: position, attitude, body rates, thrust, elevons; one column per
    mission; components in the colours of
    :data:`daimyo_mdao.design_labels.COMPONENT_COLORS`. Dashed: the reference;
    solid: the median sample; band: the samples that flew; crosses: where failed
    samples crashed; dotted: the input limits (one legend under the figure).

    Parameters
    ----------
    data : FlightFigureData
        What to draw.
    path : str or Path
        Output file (``.png``; the PDF beside it when ``also_pdf``).
    title : str, optional
        Figure title (default: ``"<label>: flights in the reality emulator"``).
    also_pdf : bool
        Also write the PDF.

    Returns
    -------
    list of Path
        The files written.
    """
    ncol = len(data.missions)
    width, height = 3.6 * ncol + 0.6, 11.6
    legend_cols = 5 if width > 11.0 else (2 if width > 7.5 else 1)
    legend_rows = math.ceil(5 / legend_cols)
    # margins by hand (in inches): the constrained layout of 5 x M panels costs seconds
    fig = plot_style.new_figure(width, height, layout=None)
    fig.subplots_adjust(left=0.8 / width, right=1.0 - 0.12 / width,
                        bottom=(0.6 + 0.22 * legend_rows) / height, top=1.0 - 0.6 / height,
                        wspace=0.2, hspace=0.14)
    axes = fig.subplots(len(ROWS), ncol, squeeze=False, sharex="col")
    lim = data.limits
    for j, m in enumerate(data.missions):
        ax = axes[:, j]
        for r, (_, cols, scale, is_input, names) in enumerate(ROWS):
            flown = m.median_u if is_input else m.median_xi
            low, high = (m.low_u, m.high_u) if is_input else (m.low_xi, m.high_xi)
            ref = m.ref_u if is_input else m.ref_xi
            crash = m.crash_u if is_input else m.crash_xi
            for i, (col, name) in enumerate(zip(cols, names)):
                color = COMPONENT_COLORS[i]
                if np.isfinite(low[:, col]).any():
                    ax[r].fill_between(m.t, low[:, col] * scale, high[:, col] * scale,
                                       color=color, alpha=0.2, lw=0)
                ax[r].plot(m.t, flown[:, col] * scale, color=color, lw=1.1, label=name)
                ax[r].plot(m.ref_t, ref[:, col] * scale, color=color, lw=1.0, ls="--")
                if m.crash_t.size:
                    ax[r].plot(m.crash_t, crash[:, col] * scale, ls="none", marker="x",
                               ms=7, mew=2, color=color)
        for value in (lim.thrust_min, lim.thrust_max):
            ax[3].axhline(value, color="k", lw=0.6, ls=":")
        for value in (-lim.elevon, lim.elevon):
            ax[4].axhline(value * _DEG, color="k", lw=0.6, ls=":")
        note = "" if m.solid == "median" else "; solid: the longest failed sample"
        ax[0].set_title(f"{m.mission}: {m.n_flown}/{m.n_samples} samples flew{note}",
                        fontsize=10)
        _label_column(ax, j, ncol)
    ref_name = ("reference (low fidelity; elevons: trim + deviation)" if data.elevons_absolute
                else "reference (low fidelity; elevons: deviation from trim)")
    handles = [Line2D([], [], color="0.3", ls="--", lw=1.0, label=ref_name),
               Line2D([], [], color="0.3", lw=1.1, label="flown: median sample (thrust integral)"),
               Patch(color="0.3", alpha=0.2, lw=0, label="flown: range of the samples"),
               Line2D([], [], color=FAILED_COLOR, ls="none", marker="x", ms=7, mew=2,
                      label="crash of a failed sample"),
               Line2D([], [], color="k", ls=":", lw=0.6, label="input limits")]
    fig.legend(handles=handles, loc="lower center", ncols=legend_cols, fontsize=8,
               frameon=False, bbox_to_anchor=(0.5, 0.08 / height))
    if title is None:
        title = (f"{data.label}: " if data.label else "") + "flights in the reality emulator"
    fig.suptitle(title, fontsize=11, y=1.0 - 0.12 / height, va="top")
    formats = ("png", "pdf") if also_pdf else ("png",)
    return plot_style.save_figure(fig, path, formats=formats, tight=False)


def plot_flights(refs: list, result: Any, path: Path, title: str = "", also_pdf: bool = False,
                 limits: ActuatorLimits = PAPER_LIMITS,
                 trims: Sequence[np.ndarray] | None = None, label: str = "") -> Path:
    """Draw the flights figure of recorded flights (:func:`flight_figure_data`, then draw).

    Parameters
    ----------
    refs : list of ReferenceTrajectory
        One per mission.
    result : FlightResult
        Flights with ``record=True``.
    path : Path
        Output file (``.png`` appended when it has no suffix).
    title : str
        Figure title (default: see :func:`draw_flights`).
    also_pdf : bool
        Also write the figure as PDF beside it.
    limits : ActuatorLimits
        Input limits drawn as dotted lines.
    trims : sequence of ndarray, optional
        Elevon trim along each reference (:func:`reference_trims`); without it the
        reference elevons are drawn as deviations from the trim (and say so).
    label : str
        The design's label.

    Returns
    -------
    Path
        The PNG.
    """
    path = Path(path)
    if not path.suffix:
        path = path.with_suffix(".png")
    data = flight_figure_data(refs, result, label=label, trims=trims, limits=limits)
    return draw_flights(data, path, title=title or None, also_pdf=also_pdf)[0]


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
    limits = PAPER_LIMITS if limits is None else limits
    path = Path(path)
    if not path.suffix:
        path = path.with_suffix(".png")
    ncol = len(refs)
    fig = plot_style.new_figure(3.6 * ncol + 0.6, 11.0)
    axes = fig.subplots(len(ROWS), ncol, squeeze=False, sharex="col")
    for j, ref in enumerate(refs):
        ax = axes[:, j]
        for r, (_, cols, scale, is_input, names) in enumerate(ROWS):
            data = np.asarray(ref.u if is_input else ref.xi, dtype=float)
            for i, (col, name) in enumerate(zip(cols, names)):
                ax[r].plot(ref.t, data[:, col] * scale, color=COMPONENT_COLORS[i],
                           ls="-" if i == 0 or not is_input else "--", label=name)
        for value in (limits.thrust_min, limits.thrust_max):
            ax[3].axhline(value, color="k", lw=0.8, ls=":")
        for value in (-limits.elevon, limits.elevon):
            ax[4].axhline(value * _DEG, color="k", lw=0.8, ls=":")
        ax[0].set_title(f"{ref.mission}  (T = {ref.T:.2f} s, "
                        f"{ref.thrust_integral:.1f} N s)", fontsize=10)
        _label_column(ax, j, ncol)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    return path
