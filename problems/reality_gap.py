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
        Figure title.
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's tail-sitter).

    Returns
    -------
    dict
        ``{mission: {...}}`` as in the module docstring, plus ``success``.
    """
    from daimyo_mdao.components.flight.controller import gains_array
    from daimyo_mdao.components.flight.disturbances import Disturbances
    from daimyo_mdao.components.flight.emulator import build_emulator
    from daimyo_mdao.problems.figures import plot_flights  # the paper's results figure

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
    if plot_path is not None:
        plot_flights(refs, stoch, Path(plot_path), title=title, also_pdf=True,
                     limits=problem.limits)
    return out


def run_gap_post(folder: Path, summary: dict[str, Any], budget: Budget, seed: int,
                 problem: ProblemSpec | None = None, max_designs: int = 3) -> None:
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
                                      title=f"{label}: reference (dashed) vs emulator (solid)",
                                      problem=problem)
        except om.AnalysisError as exc:
            table[label] = {"success": False, "error": str(exc)}
    summary["reality_gap"] = table
    names = (ProblemSpec.paper() if problem is None else problem).mission_names
    rows = {lab: {m: v for m, v in t.items() if m in names}
            for lab, t in table.items() if t.get("success")}
    if rows:
        plot_reality_gap(rows, Path(folder) / "reality_gap.png")
