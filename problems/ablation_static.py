"""Ablation 2: a conventional static design (no dynamics), then flown in the reality emulator.

The paper's second ablation (Section "Ablation study"): design the tail-sitter
the conventional way, from steady aerodynamics alone, and only then ask
whether it can fly the four missions.

The static design problem (stated)
----------------------------------
Maximise the trimmed lift-to-drag ratio at the best operating point,
``L/D = C_L_star / C_D_star`` (the AVL aero block: trimmed polar with profile
drag, ``Cm = 0`` about the cog, maximum ``C_L/C_D`` point), over the 12 design
variables within the paper's bounds, subject to

* a fixed mass budget: ``m <= m_budget`` with ``m_budget`` the baseline
  design's mass (2.378 kg with the geometry block's mass model) unless given;
* trimmability within the elevon limits: ``|delta_star| <= 15 deg``.

No trajectory, controller, emulator or disturbance enters: this is the
cruise-efficiency design a designer without dynamic models would do. The
optimiser is the framework's gradient-free, failure-aware Bayesian
optimisation (:class:`~daimyo_mdao.drivers.DaimyoBODriver`, one objective,
constraints modelled by kriging) with the same evaluation budget as the
DAIMYO outer loop (``n_initial`` Sobol designs plus ``max_iterations``), so
the ablation changes the objective and nothing else. A design AVL cannot
analyse or trim is a failed evaluation. The aero block runs with a small
surrogate DoE (``STATIC_AERO_DOE`` states): the trimmed polar, which the
objective uses, does not depend on it.

Then flown
----------
The best feasible static design and the baseline go through
:func:`~daimyo_mdao.problems.emulator_check.emulator_check` with the run's
budget and seed: trajectories on the low-fidelity model, the gains tuned in
the reality emulator (the FCP with the DAIMYO tuning budget), the tuned gains
flown over ``n_samples`` Monte Carlo samples. The static design is also flown
with the gains tuned for the baseline (``given_gains``: what a designer would
try first), which gives per-mission crash reasons even when no gains can be
tuned for it. ``summary.json`` reports whether
the static design flies, its mean and variance of the summed thrust integral
against the baseline's, and per mission the failed flights and tracking errors.

Run folder: ``run.json``, ``cases.sql`` (one driver case per static
evaluation: design variables, ``L_over_D``, ``geometry.m``,
``aero.delta_star``, success), ``emulator_checks.json``, ``summary.json``
(``pareto`` holds the static design, ``baseline``, ``n_evaluations``,
``n_failed``, ``wall_time_s``, ``evaluations``, ``static``, ``ablation``), and
the plots ``static_convergence``, ``planforms`` and ``pareto`` (PNG and PDF).

Run: ``python problems/ablation_static.py [--budget quick] [--out DIR]`` or
``daimyo ablation --study static``; ``openmdao n2 problems/ablation_static.py``
shows the model.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.design import (
    DESIGN_VARIABLE_NAMES,
)
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.geometry.mass import geometry_and_mass
from daimyo_mdao.drivers import DaimyoBODriver
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.plots import new_figure, save_figure
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.daimyo_tailsitter import add_design_variables
from daimyo_mdao.problems.emulator_check import emulator_check
from daimyo_mdao.problems.evaluation import add_geometry_and_aero, aero_options
from daimyo_mdao.problems.problem_file import problem_to_dict
from daimyo_mdao.problems.problem_spec import ProblemSpec, problem_for
from daimyo_mdao.problems.study_tools import (
    design_key,
    progress,
    read_json,
    write_json,
)

#: Name stored in ``run.json``.
PROBLEM_NAME = "ablation_static"
#: Default output folder of the script.
DEFAULT_OUT = Path("out") / "ablation-static"
#: Surrogate DoE of the aero block during the static optimisation (unused by the objective).
STATIC_AERO_DOE = 10
#: Elevon limit of the trim constraint [deg] (DESIGN.md).
DELTA_LIMIT_DEG = 15.0
#: Cache of the emulator checks in the run folder.
CHECKS_FILE = "emulator_checks.json"
SUMMARY_FILE = "summary.json"


def baseline_mass(problem: ProblemSpec | None = None) -> float:
    """Mass of the problem's baseline design [kg] (the default mass budget)."""
    problem = ProblemSpec.paper() if problem is None else problem
    return float(geometry_and_mass(problem.baseline_design, problem.mass_model,
                                   params=problem.mass, variables=problem.variable_map)["m"])


def add_static_blocks(model: om.Group, seed: int = 0, aero_doe: int = STATIC_AERO_DOE,
                      problem: ProblemSpec | None = None) -> None:
    """Add geometry and mass, the AVL aero block and ``L_over_D = C_L_star / C_D_star``."""
    problem = ProblemSpec.paper() if problem is None else problem
    add_geometry_and_aero(model, problem, aero_options(problem, aero_doe, seed),
                          lf_coefficients=False)
    model.add_subsystem("efficiency", om.ExecComp(
        "L_over_D = C_L_star / C_D_star", L_over_D={"val": 1.0, "desc": "Trimmed C_L/C_D"},
        C_L_star={"val": 0.3}, C_D_star={"val": 0.02}), promotes_outputs=["L_over_D"])
    model.connect("aero.C_L_star", "efficiency.C_L_star")
    model.connect("aero.C_D_star", "efficiency.C_D_star")


def build_problem(
    budget: Budget | None = None,
    seed: int = 0,
    *,
    mass_budget: float | None = None,
    verbose: bool = True,
    problem: ProblemSpec | None = None,
) -> om.Problem:
    """Assemble the static design problem (maximum trimmed L/D at a mass budget).

    Parameters
    ----------
    budget : Budget, optional
        ``n_initial``, ``max_iterations``, ``stop_fraction`` and ``batch_size``
        of the optimisation (default :meth:`Budget.quick`).
    seed : int
        Seed of the BO and of the aero DoE.
    mass_budget : float, optional
        Upper bound on the mass [kg] (default: the baseline's, :func:`baseline_mass`).
    verbose : bool
        Progress of the BO on stderr.
    problem : ProblemSpec, optional
        The co-design problem whose design space, vehicle and airfoil are used
        (default: the paper's tail-sitter).

    Returns
    -------
    om.Problem
        Not set up; single-objective :class:`DaimyoBODriver` maximising
        ``L_over_D`` subject to ``geometry.m <= mass_budget`` and
        ``|aero.delta_star| <= 15 deg``.
    """
    budget = Budget.quick() if budget is None else budget
    problem = ProblemSpec.paper() if problem is None else problem
    m_max = baseline_mass(problem) if mass_budget is None else float(mass_budget)
    if not (math.isfinite(m_max) and m_max > 0.0):
        raise BadInputError(f"mass budget must be a positive number of kg, got {mass_budget!r}")
    prob = om.Problem(reports=False, name=PROBLEM_NAME)
    add_static_blocks(prob.model, seed, problem=problem)
    add_design_variables(prob.model, problem)
    prob.model.add_objective("L_over_D", scaler=-1.0)
    prob.model.add_constraint("geometry.m", upper=m_max, units="kg")
    prob.model.add_constraint("aero.delta_star", lower=-DELTA_LIMIT_DEG, upper=DELTA_LIMIT_DEG,
                              units="deg")
    prob.driver = DaimyoBODriver(
        n_initial=budget.n_initial, max_iterations=budget.max_iterations,
        stop_fraction=budget.stop_fraction, q=budget.batch_size, seed=seed, verbose=verbose,
    )
    prob.driver.recording_options["includes"] = ["L_over_D", "aero.C_L_star", "aero.C_D_star"]
    prob.driver.recording_options["record_desvars"] = True
    prob.driver.recording_options["record_objectives"] = True
    prob.driver.recording_options["record_constraints"] = True
    return prob


def read_static_cases(path: Path, mass_budget: float) -> list[dict[str, Any]]:
    """Every recorded static evaluation: design, ``L_over_D``, ``m``, ``delta_star``, feasibility.

    Parameters
    ----------
    path : Path
        The ``cases.sql`` of a static run.
    mass_budget : float
        Mass bound [kg] of the run.

    Returns
    -------
    list of dict
        ``counter``, ``success``, ``feasible`` (success and both constraints
        met), ``design`` (12 variables, m/deg/-), ``L_over_D``, ``m`` [kg],
        ``delta_star`` [deg] (NaN where failed).
    """
    from daimyo_mdao.problems.run import design_of_case

    reader = om.CaseReader(str(path))
    rows = []
    for cid in reader.list_cases("driver", recurse=False, out_stream=None):
        case = reader.get_case(cid)
        ok = bool(case.success)
        row: dict[str, Any] = {"counter": int(case.counter), "success": ok,
                               "design": design_of_case(case)}
        for key, name, units in (("L_over_D", "L_over_D", None), ("m", "geometry.m", "kg"),
                                 ("delta_star", "aero.delta_star", "deg")):
            try:
                val = float(np.asarray(case.get_val(name, units=units)).ravel()[0])
            except KeyError:
                val = float("nan")
            row[key] = val if ok else float("nan")
        row["feasible"] = bool(ok and math.isfinite(row["L_over_D"])
                               and row["m"] <= mass_budget * (1.0 + 1e-9)
                               and abs(row["delta_star"]) <= DELTA_LIMIT_DEG + 1e-9)
        rows.append(row)
    return rows


def best_static(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Return the feasible evaluation of highest L/D (None when there is none)."""
    feas = [r for r in rows if r["feasible"]]
    return max(feas, key=lambda r: r["L_over_D"]) if feas else None


def plot_static_convergence(rows: list[dict[str, Any]], baseline_ld: float | None,
                            path: Path) -> list[Path]:
    """L/D of every static evaluation and the best feasible so far, with the baseline's."""
    fig = new_figure(6.4, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    k = np.arange(1, len(rows) + 1)
    ld = np.array([r["L_over_D"] for r in rows], dtype=float)
    feas = np.array([r["feasible"] for r in rows], dtype=bool)
    ok = np.array([r["success"] for r in rows], dtype=bool)
    best = np.fmax.accumulate(np.where(feas, ld, -np.inf)) if rows else np.zeros(0)
    ax.plot(k[feas], ld[feas], "o", color="tab:blue", ms=4, label="feasible")
    ax.plot(k[ok & ~feas], ld[ok & ~feas], "s", mfc="none", color="tab:orange", ms=4,
            label="violates mass or trim")
    if np.any(~ok):
        y0 = np.nanmin(ld) if np.any(np.isfinite(ld)) else 0.0
        ax.plot(k[~ok], np.full(int(np.sum(~ok)), y0), "x", color="tab:red",
                label="failed (AVL)")
    ax.step(k, np.where(np.isfinite(best), best, np.nan), where="post", color="k",
            label="best feasible")
    if baseline_ld is not None:
        ax.axhline(baseline_ld, color="tab:green", ls="--", label="baseline")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("trimmed $C_L/C_D$")
    ax.set_title("Static design: maximum trimmed L/D at the mass budget", fontsize=10)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, loc="best")
    return save_figure(fig, path)


def _write_plots(folder: Path, summary: dict[str, Any], rows: list[dict[str, Any]],
                 problem: ProblemSpec) -> None:
    from daimyo_mdao.plots import plot_pareto, plot_planforms

    base = summary["baseline"] or {}
    plot_static_convergence(rows, base.get("L_over_D"), folder / "static_convergence")
    designs = {"baseline": problem.baseline_design}
    if summary["pareto"]:
        designs["static design"] = summary["pareto"][0]["variables"]
    spec = problem.variable_map
    lower = {n: spec[n].lower for n in DESIGN_VARIABLE_NAMES}
    upper = {n: spec[n].upper for n in DESIGN_VARIABLE_NAMES}
    plot_planforms(designs, (lower, upper), folder / "planforms")
    static = summary["pareto"][0] if summary["pareto"] else None
    flies = bool(static and static.get("flies"))
    bl = (base["mean"], base["variance"]) if base.get("flies") else None
    plot_pareto([static["mean"] if flies else np.nan], [static["variance"] if flies else np.nan],
                [flies], [0] if flies else [], bl, folder / "pareto",
                labels=["static"] if flies else None,
                title="Static design flown in the reality emulator vs the baseline")


def run(budget: str | Path | Budget = "quick", out: str | Path = DEFAULT_OUT, seed: int = 0,
        resume: bool = False, *, missions: Sequence[str] | None = None,
        mass_budget: float | None = None, disturbances: Disturbances | None = None,
        problem: ProblemSpec | None = None) -> int:
    """Run the static ablation into a run folder; return the exit status.

    Parameters
    ----------
    budget : str, Path or Budget
        ``quick``, ``paper``, ``tiny``, a TOML file or a budget.
    out : str or Path
        Run folder (refused when it holds another run, unless ``resume``).
    seed : int
        Seed of every random stream.
    resume : bool
        Continue the killed run in ``out`` without re-evaluating its cases.
    missions : sequence of str, optional
        Missions flown in the emulator check (default: the problem's).
    mass_budget : float, optional
        Mass bound [kg] (default: the baseline's mass).
    disturbances : Disturbances, optional
        Emulator stochasticity of the check.
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's tail-sitter).

    Returns
    -------
    int
        0 on success.
    """
    from daimyo_mdao.runfolder import (
        CASES_FILE,
        RESUME_SOURCE,
        check_run_folder,
        prepare_run_folder,
    )

    budget = budget if isinstance(budget, Budget) else Budget.named(budget)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise BadInputError(f"seed must be a non-negative integer, got {seed!r}")
    spec = problem_for(problem, missions)
    missions = spec.mission_names
    m_max = baseline_mass(spec) if mass_budget is None else float(mass_budget)
    folder = Path(out)
    meta = {"problem": PROBLEM_NAME, "budget": budget.to_dict(), "seed": seed,
            "mass_budget": m_max, "missions": list(missions)}
    if problem is not None and problem != ProblemSpec.paper():
        meta["problem_file"] = problem_to_dict(problem)
    check_run_folder(folder, meta, resume)  # bad folders refused before the setup; no write
    t0 = time.perf_counter()
    prob = build_problem(budget, seed, mass_budget=m_max, problem=spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", om.OpenMDAOWarning)
        prob.setup()
        prob.final_setup()  # `openmdao n2` stops here, before anything is written
    source = prepare_run_folder(folder, meta, resume)
    if resume:
        prob.driver.options["resume"] = True
        prob.driver.options["resume_file"] = str(source or folder / RESUME_SOURCE)
    prob.driver.add_recorder(om.SqliteRecorder(str(folder / CASES_FILE)))
    progress("static", f"maximum trimmed L/D at m <= {m_max:.4g} kg: {budget.n_initial} "
                       f"initial designs + up to {budget.max_iterations} iterations "
                       f"(budget {budget.name}, seed {seed})")
    prob.run_driver()
    prob.cleanup()
    rows = read_static_cases(folder / CASES_FILE, m_max)
    best = best_static(rows)

    cache_path = folder / CHECKS_FILE
    cache: dict[str, Any] = read_json(cache_path, {}) or {}

    def check(design: dict[str, float], label: str,
              gains: dict[str, float] | None = None) -> dict[str, Any]:
        key = (f"seed={seed};missions={','.join(missions)};"
               f"gains={'' if gains is None else design_key(gains)};" + design_key(design))
        if key not in cache:
            progress("static", f"flying the {label} in the reality emulator (tuning the gains)")
            cache[key] = emulator_check(design, budget, seed, missions=missions,
                                        disturbances=disturbances, given_gains=gains,
                                        problem=spec)
            write_json(cache_path, cache)
        res = cache[key]
        progress("static", f"{label}: " + (
            f"flies, mean {res['mean']:.4g} N s, variance {res['variance']:.4g}" if res["flies"]
            else f"does NOT fly ({res['stage']}: {res['error']})"))
        return res

    base_check = check(spec.baseline_design, "baseline")
    baseline = {"variables": spec.baseline_design, "success": bool(base_check["flies"]),
                "gains": (base_check.get("tuning") or {}).get("gains"), **base_check}
    pareto: list[dict[str, Any]] = []
    ablation: dict[str, Any] = {
        "study": "static",
        "problem": "maximise trimmed C_L_star/C_D_star subject to m <= mass_budget and "
                   f"|delta_star| <= {DELTA_LIMIT_DEG:g} deg",
        "mass_budget": m_max, "found": best is not None, "design": None, "baseline": base_check,
    }
    if best is None:
        progress("static", "no feasible static design was found within the budget")
    else:
        progress("static", f"static design: L/D {best['L_over_D']:.4g} at m = {best['m']:.4g} "
                           f"kg (baseline L/D {base_check.get('L_over_D') or float('nan'):.4g})")
        # first with the gains that fly the baseline, then tuned for the design itself
        res = check(best["design"], "static design", baseline["gains"])
        entry = {"counter": best["counter"], "variables": best["design"],
                 "gains": (res.get("tuning") or {}).get("gains"), "mean": res["mean"],
                 "variance": res["variance"], "flies": res["flies"],
                 "L_over_D_static": best["L_over_D"], "m": best["m"],
                 "delta_star_deg": best["delta_star"]}
        if res["flies"] and base_check["flies"]:
            entry["dominates_baseline"] = bool(res["mean"] < base_check["mean"]
                                               and res["variance"] < base_check["variance"])
        pareto.append(entry)
        ablation["design"] = {"counter": best["counter"], "L_over_D_static": best["L_over_D"],
                              **res}
    summary = {
        "problem": PROBLEM_NAME, "budget": budget.to_dict(), "seed": seed,
        "pareto": pareto, "baseline": baseline,
        "n_evaluations": len(rows), "n_failed": int(sum(not r["success"] for r in rows)),
        "n_feasible": int(sum(r["feasible"] for r in rows)),
        "wall_time_s": time.perf_counter() - t0,
        "stop_reason": getattr(prob.driver, "stop_reason", ""),
        "static": {"objective": "L_over_D = C_L_star / C_D_star (maximised)",
                   "mass_budget": m_max, "delta_limit_deg": DELTA_LIMIT_DEG,
                   "best": None if best is None else {
                       k: best[k] for k in ("counter", "design", "L_over_D", "m",
                                            "delta_star")}},
        "evaluations": [{k: r[k] for k in ("counter", "success", "feasible", "L_over_D", "m",
                                           "delta_star")} for r in rows],
        "ablation": ablation,
    }
    write_json(folder / SUMMARY_FILE, summary)
    _write_plots(folder, summary, rows, spec)
    progress("static", f"done: {len(rows)} static evaluations ({summary['n_failed']} failed, "
                       f"{summary['n_feasible']} feasible); {summary['wall_time_s']:.0f} s; "
                       f"results in {folder}/")
    return 0


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line arguments of the script (as ``daimyo ablation --study static``)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--budget", default="quick", help="quick, paper, tiny or a TOML file")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    p.add_argument("--seed", type=int, default=0, help="seed")
    p.add_argument("--resume", action="store_true", help="continue a killed run in --out")
    p.add_argument("--mass-budget", type=float, default=None,
                   help="mass bound [kg] (default: the baseline's mass)")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the static ablation (``python problems/ablation_static.py``)."""
    args = parse_args(argv)
    return run(args.budget, args.out, seed=args.seed, resume=args.resume,
               mass_budget=args.mass_budget)


if __name__ == "__main__":
    sys.exit(main())
