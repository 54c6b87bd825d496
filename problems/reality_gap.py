"""The reality gap, quantified: low-fidelity references against emulator flights.

The paper shows the gap between the flatness-based reference (low-fidelity
phi-theory model) and the flight in the reality emulator only as figures. For
each selected design (the baseline and the Pareto designs of a run) this
module re-builds the design's blocks (geometry, AVL aero, the four reference
trajectories), flies them in the emulator with the design's tuned gains, once
without disturbances and over ``n_samples`` Monte Carlo samples (common random
numbers, the run's seed), and reports per mission

* ``rms_position_error`` / ``max_position_error`` [m] and
  ``rms_attitude_error`` / ``max_attitude_error`` [rad] of the flown against the
  reference trajectory, mean over the samples, with ``*_std`` their spread;
* ``thrust_integral_reference`` (the OCP's low-fidelity thrust integral), the
  flown ``thrust_integral_mean`` / ``thrust_integral_std`` and their
  ``thrust_integral_difference`` (flown minus reference) [N s];
* the deterministic (no disturbance) values under ``deterministic``.

It also writes the paper's results figure of each design (``flights_<label>``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.aero.analysis import aero_analysis
from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel
from daimyo_mdao.components.aero.options import AeroOptions
from daimyo_mdao.components.flight.controller import CascadedController, gains_array, trim_kwargs
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.flight.emulator import Emulator
from daimyo_mdao.components.flight.emulator_types import Airframe
from daimyo_mdao.components.geometry.mass import geometry_and_mass
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
from daimyo_mdao.components.trajectory.solve import solve_mission_full
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.tailsitter_architecture import MISSION_NAMES


def _stats(values: np.ndarray, ok: np.ndarray) -> tuple[float | None, float | None]:
    if not np.any(ok):
        return None, None
    v = values[ok]
    return float(np.mean(v)), float(np.std(v))


def design_gap(
    design: Mapping[str, float],
    gains: Mapping[str, float],
    budget: Budget,
    seed: int = 0,
    plot_path: str | Path | None = None,
    title: str = "",
) -> dict[str, Any]:
    """Fly one design's references in the emulator and measure the reality gap.

    Parameters
    ----------
    design : mapping
        The 12 design variables (m, deg, -).
    gains : mapping
        The six controller gains.
    budget : Budget
        ``aero_doe`` and ``n_samples`` are used.
    seed : int
        Seed of the aero DoE and of the common random numbers.
    plot_path : str or Path, optional
        Write the reference-vs-flown figure there (PNG; PDF beside it).
    title : str
        Figure title.

    Returns
    -------
    dict
        ``{mission: {...}}`` as in the module docstring, plus ``success``.
    """
    from daimyo_mdao.problems.figures import plot_flights  # the paper's results figure

    geom = geometry_and_mass(design)
    aero = aero_analysis(design, AeroOptions(n_doe=budget.aero_doe, seed=seed))
    coeffs = LFCoefficients.from_mapping(
        {**{n: float(geom[n]) for n in ("m", "I_xx", "I_yy", "I_zz", "lT_y")},
         **aero.lf_coefficients_mapping()})
    refs, ref_thrust = [], []
    for name in MISSION_NAMES:
        sol = solve_mission_full(name, coeffs, raise_on_failure=False)
        if not sol.success:
            raise om.AnalysisError(f"trajectory of {name} failed: {sol.message}")
        refs.append(sol.reference)
        ref_thrust.append(float(sol.reference.thrust_integral))
    airframe = Airframe.from_geometry(geom)
    controller = CascadedController(coeffs, **trim_kwargs(aero))
    k = gains_array(dict(gains))
    ids = list(range(len(refs)))
    out: dict[str, Any] = {}
    results = {}
    for label, dist, n in (("deterministic", Disturbances.none(), 1),
                           ("stochastic", Disturbances(), budget.n_samples)):
        em = Emulator(KrigingAeroModel(aero.surrogates), airframe, controller, dist)
        results[label] = em.fly(refs, k, n, seed, record=label == "stochastic",
                                mission_ids=ids)
    stoch, det = results["stochastic"], results["deterministic"]
    for m, name in enumerate(MISSION_NAMES):
        ok = stoch.success[m, :, 0]
        rec: dict[str, Any] = {"success": bool(np.all(ok)), "n_failed": int(np.sum(~ok)),
                               "thrust_integral_reference": ref_thrust[m]}
        for key in ("rms_position_error", "max_position_error", "rms_attitude_error",
                    "max_attitude_error"):
            mean, std = _stats(getattr(stoch, key)[m, :, 0], ok)
            rec[key], rec[f"{key}_std"] = mean, std
        mean, std = _stats(stoch.thrust_integral[m, :, 0], ok)
        rec["thrust_integral_mean"], rec["thrust_integral_std"] = mean, std
        rec["thrust_integral_difference"] = None if mean is None else mean - ref_thrust[m]
        rec["thrust_integral_difference_std"] = std
        dok = bool(det.success[m, 0, 0])
        rec["deterministic"] = {
            "success": dok,
            **{key: float(getattr(det, key)[m, 0, 0]) if dok else None
               for key in ("rms_position_error", "max_position_error", "rms_attitude_error",
                           "max_attitude_error", "thrust_integral")},
        }
        out[name] = rec
    out["success"] = bool(stoch.all_success)
    if plot_path is not None:
        plot_flights(refs, stoch, Path(plot_path), title=title, also_pdf=True)
    return out


def run_gap_post(folder: Path, summary: dict[str, Any], budget: Budget, seed: int,
                 max_designs: int = 3) -> None:
    """``run_daimyo`` post step: the reality gap of the baseline and the first Pareto designs.

    Adds ``summary["reality_gap"]`` (label -> per-mission table) and writes
    ``flights_<label>.png/.pdf`` and ``reality_gap.png/.pdf``.
    """
    from daimyo_mdao.plots import plot_reality_gap

    selected: list[tuple[str, Mapping[str, float], Mapping[str, float]]] = []
    base = summary.get("baseline") or {}
    if base.get("success"):
        selected.append(("baseline", base["variables"], base["gains"]))
    for k, p in enumerate(summary.get("pareto", [])[:max_designs]):
        if p.get("gains"):
            selected.append((f"pareto{k + 1}", p["variables"], p["gains"]))
    table: dict[str, Any] = {}
    for label, design, gains in selected:
        try:
            table[label] = design_gap(design, gains, budget, seed,
                                      plot_path=Path(folder) / f"flights_{label}.png",
                                      title=f"{label}: reference (dashed) vs emulator (solid)")
        except om.AnalysisError as exc:
            table[label] = {"success": False, "error": str(exc)}
    summary["reality_gap"] = table
    rows = {lab: {m: v for m, v in t.items() if m in MISSION_NAMES}
            for lab, t in table.items() if t.get("success")}
    if rows:
        plot_reality_gap(rows, Path(folder) / "reality_gap.png")
