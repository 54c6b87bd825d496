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

It also records what the paper's results figure of each design shows
(``flights_<label>.npz``, :class:`~daimyo_mdao.problems.figures.FlightFigureData`),
from which the run's plots (``flights_<label>.png/.pdf``) are drawn and redrawn by
``daimyo report``. Designs are named as in ``summary.json`` (``baseline``, ``D1``, ...:
:mod:`daimyo_mdao.design_labels`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np
import openmdao.api as om

from daimyo_mdao.design_labels import BASELINE_LABEL, spread_selection
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.evaluation import Evaluator, emulator_settings
from daimyo_mdao.problems.problem_spec import ProblemSpec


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
    problem: ProblemSpec | None = None,
    record_path: str | Path | None = None,
    label: str = "",
) -> dict[str, Any]:
    """Fly one design's references in the emulator and measure the reality gap.

    The design goes through the design evaluation with ``gains`` flown as they are
    (:class:`~daimyo_mdao.problems.evaluation.Evaluator`: the run's own settings, so
    the gap is measured on the model that was optimised; ``daimyo fly --gains FILE
    --budget B --seed S`` flies exactly these flights), and once more without
    disturbances.

    Parameters
    ----------
    design : mapping
        The 12 design variables (m, deg, -).
    gains : mapping
        The six controller gains.
    budget : Budget
        The run's budget (aero DoE, nodes, samples).
    seed : int
        The run's seed (aero DoE and common random numbers).
    plot_path : str or Path, optional
        Write the reference-vs-flown figure there (PNG; PDF beside it).
    title : str
        Figure title (default: ``label``).
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's tail-sitter).
    record_path : str or Path, optional
        Write what the figure shows there (``.npz``,
        :meth:`~daimyo_mdao.problems.figures.FlightFigureData.save`).
    label : str
        The design's label (``baseline``, ``D1``, ...).

    Returns
    -------
    dict
        ``{mission: {...}}`` as in the module docstring, plus ``success``.
    """
    from daimyo_mdao.components.flight.controller import gains_array
    from daimyo_mdao.components.flight.disturbances import Disturbances
    from daimyo_mdao.components.flight.emulator import build_emulator
    from daimyo_mdao.problems.figures import (  # the paper's results figure
        design_trims,
        draw_flights,
        flight_figure_data,
    )

    problem = ProblemSpec.paper() if problem is None else problem
    res = Evaluator(problem, budget, seed, gains=gains, record_flights=True).evaluate(design)
    if res.flights is None:
        raise om.AnalysisError(f"{res.stage} failed: {res.error}")
    refs = res.references
    ref_thrust = [float(r.thrust_integral) for r in refs]
    det_em = build_emulator(res.coefficients, res.airframe,
                            res.aero.surrogates, res.aero, Disturbances.none(),
                            emulator_settings(problem))
    results = {"stochastic": res.flights,
               "deterministic": det_em.fly(refs, gains_array(dict(gains)), 1, seed,
                                           mission_ids=problem.mission_ids)}
    names = problem.mission_names
    out: dict[str, Any] = {}
    stoch, det = results["stochastic"], results["deterministic"]
    for m, name in enumerate(names):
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
    if plot_path is not None or record_path is not None:
        data = flight_figure_data(refs, stoch, label=label,
                                  trims=design_trims(refs, res.coefficients, res.aero,
                                                     problem.limits),
                                  limits=problem.limits)
        if record_path is not None:
            data.save(record_path)
        if plot_path is not None:
            draw_flights(data, plot_path, title=title or None)
    return out


def run_gap_post(folder: Path, summary: dict[str, Any], budget: Budget, seed: int,
                 problem: ProblemSpec | None = None, max_designs: int = 3) -> None:
    """``run_daimyo`` post step: the reality gap of the baseline and some Pareto designs.

    The Pareto designs are ``max_designs`` of ``summary["pareto"]`` spread along the
    front (:func:`daimyo_mdao.design_labels.spread_selection`: ``D1``, the last and
    between). Adds ``summary["reality_gap"]`` (label -> per-mission table) and writes
    ``flights_<label>.npz`` per design that flew (the run's plots are drawn from
    them); records of an earlier finish of the same folder are replaced.
    """
    folder = Path(folder)
    selected: list[tuple[str, Mapping[str, float], Mapping[str, float]]] = []
    base = summary.get("baseline") or {}
    if base.get("success"):
        selected.append((BASELINE_LABEL, base["variables"], base["gains"]))
    pareto = [p for p in summary.get("pareto", []) if p.get("gains")]
    for k in spread_selection(len(pareto), max_designs):
        p = pareto[k]
        selected.append((p.get("label", f"D{k + 1}"), p["variables"], p["gains"]))
    for old in folder.glob("flights_*"):  # redrawn from the new records by the run's plots
        if old.suffix in (".npz", ".png", ".pdf"):
            old.unlink()
    table: dict[str, Any] = {}
    for label, design, gains in selected:
        try:
            table[label] = design_gap(design, gains, budget, seed,
                                      record_path=folder / f"flights_{label}.npz",
                                      problem=problem, label=label)
        except om.AnalysisError as exc:
            table[label] = {"success": False, "error": str(exc)}
    summary["reality_gap"] = table
