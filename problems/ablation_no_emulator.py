"""Ablation 1: the nested co-design without the reality emulator, then flown in it.

The paper's first ablation (Section "Ablation study"): the same nested
co-design as ``problems/daimyo_tailsitter.py`` -- outer multi-objective BO over
the 12 design variables, geometry, AVL aero, per mission the boundary-condition
pre-problem and the flat OCP, the control tuning (FCP), the flights and the
uncertainty propagation -- but with the reality emulator taken out: every
closed-loop flight, in the tuning and in the evaluation, uses the low-fidelity
phi-theory model itself as the plant (``add_design_blocks(..., aero="lf")``).
The design loop therefore never sees the reality gap between the phi-theory
model, on which the trajectories are planned, and the AVL aerodynamics.

Reading of the paper. "Objectives from the low-fidelity trajectories alone":
the two objectives keep their definition (Eq. l_CDP and Eq. UP: mean and
variance over the Monte Carlo samples of the thrust integral summed over the
four missions, flown closed loop with tuned gains), evaluated on the
low-fidelity plant. The disturbances (wind, turbulence, thrust, mass and
sensor scatter, initial errors) are operating conditions, not model fidelity,
so they stay: they give the variance its meaning (a deterministic
low-fidelity objective would have zero variance and no front). The summed
reference thrust integral of the four OCP solutions is recorded as well
(``reference_thrust``, N s): on the low-fidelity plant the tracked flights
stay close to it, which is what "objectives from the trajectories alone"
amounts to.

After the run, each Pareto design (and the baseline, for comparison) is put
into the reality emulator by :func:`~daimyo_mdao.problems.emulator_check.emulator_check`
with the same budget and seeds:

* ``given_gains``: the gains tuned on the low-fidelity plant flown as they
  are in the emulator;
* ``tuning`` / ``flight``: a fresh attempt to tune the gains in the emulator
  (the FCP with the design loop's tuning budget) and the tuned gains flown
  over ``n_samples`` samples.

``summary.json`` gets an ``ablation`` entry with, per design, whether it flies,
the failed flights and crash reasons, and the tracking errors per mission
(RMS and maximum position and attitude error) where it flew; the plot
``ablation_no_emulator`` shows the low-fidelity objectives of the Pareto
designs against their emulator objectives where they fly. The paper reports
that no gains could be found for its ablation designs ("designs obtained
without the reality emulator do not fly"); this script measures it for the
designs it finds.

Run: ``python problems/ablation_no_emulator.py [--budget quick] [--out DIR]``
or ``daimyo ablation --study no-emulator``; ``openmdao n2
problems/ablation_no_emulator.py`` shows the model.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

import openmdao.api as om

from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.plots import new_figure, save_figure
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.daimyo_tailsitter import build_problem as build_daimyo
from daimyo_mdao.problems.emulator_check import emulator_check
from daimyo_mdao.problems.problem_spec import ProblemSpec, problem_for
from daimyo_mdao.problems.study_tools import (
    design_key,
    progress,
    read_json,
    write_json,
)
from daimyo_mdao.problems.tailsitter_architecture import MISSION_NAMES

#: Name stored in ``run.json``.
PROBLEM_NAME = "ablation_no_emulator"
#: Default output folder of the script.
DEFAULT_OUT = Path("out") / "ablation-no-emulator"
#: Cache of the emulator checks in the run folder (reused on ``--resume``).
CHECKS_FILE = "emulator_checks.json"
#: Plot of the low-fidelity against the emulator objectives.
PLOT_NAME = "ablation_no_emulator"


def build_problem(
    budget: Budget | None = None,
    seed: int = 0,
    *,
    missions: Sequence[str] | None = None,
    disturbances: Disturbances | None = None,
    verbose: bool = True,
    problem: ProblemSpec | None = None,
) -> om.Problem:
    """Assemble the nested co-design without the reality emulator.

    Parameters
    ----------
    budget : Budget, optional
        Run budget (default :meth:`Budget.quick`), as for the DAIMYO problem.
    seed : int
        Seed of the outer BO, the inner BO and the common random numbers.
    missions : sequence of str, optional
        Missions flown (default: the problem's).
    disturbances : Disturbances, optional
        Stochasticity of the closed loop (default: the problem's).
    verbose : bool
        Progress of the outer BO on stderr.
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's tail-sitter).

    Returns
    -------
    om.Problem
        Not set up; the driver is a two-objective :class:`DaimyoBODriver`
        over the design variables; the model (the design evaluation) flies the
        low-fidelity plant (``aero="lf"``) and sums the references' thrust
        integrals (``reference_thrust``).
    """
    return build_daimyo(budget, seed, problem=problem_for(problem, missions),
                        disturbances=disturbances, aero="lf", verbose=verbose,
                        reference_thrust=True, name=PROBLEM_NAME)


def check_designs(
    folder: Path,
    summary: dict[str, Any],
    budget: Budget,
    seed: int,
    missions: Sequence[str] = MISSION_NAMES,
    disturbances: Disturbances | None = None,
    max_designs: int | None = None,
    problem: ProblemSpec | None = None,
) -> dict[str, Any]:
    """Fly the Pareto designs of a finished ablation run (and the baseline) in the emulator.

    Checks are cached in ``folder/emulator_checks.json`` (keyed by the design
    variables and the seed), so a resumed run does not repeat them.

    Parameters
    ----------
    folder : Path
        Run folder.
    summary : dict
        The run's summary (``pareto``, ``baseline``), see :func:`run_daimyo`.
    budget : Budget
        The run's budget (the check uses the same tuning budget and samples).
    seed : int
        The run's seed.
    missions : sequence of str
        Missions flown.
    disturbances : Disturbances, optional
        Stochasticity.
    max_designs : int, optional
        Check at most this many Pareto designs (by increasing low-fidelity mean).

    Returns
    -------
    dict
        The ``ablation`` entry of ``summary.json``: ``study``, ``plant``,
        ``designs`` (per Pareto design: ``counter``, ``lf_mean``,
        ``lf_variance``, ``lf_gains`` and the :func:`emulator_check` fields),
        ``baseline`` (its check, with its low-fidelity objectives),
        ``n_checked``, ``n_fly``, ``n_fly_with_lf_gains``.
    """
    cache_path = Path(folder) / CHECKS_FILE
    cache: dict[str, Any] = read_json(cache_path, {}) or {}

    def check(design: dict[str, float], gains: dict[str, float] | None) -> dict[str, Any]:
        key = f"seed={seed};gains={gains is not None};" + design_key(design)
        if key not in cache:
            cache[key] = emulator_check(design, budget, seed, missions=missions,
                                        disturbances=disturbances, given_gains=gains,
                                        problem=problem)
            write_json(cache_path, cache)
        return cache[key]

    pareto = sorted(summary.get("pareto") or [],
                    key=lambda p: p["mean"] if p.get("mean") is not None else math.inf)
    if max_designs is not None:
        pareto = pareto[:max_designs]
    designs = []
    for k, p in enumerate(pareto):
        progress("ablation", f"emulator check of Pareto design {k + 1}/{len(pareto)} "
                             f"(case {p.get('counter')})")
        res = check(p["variables"], p.get("gains"))
        designs.append({"counter": p.get("counter"), "lf_mean": p.get("mean"),
                        "lf_variance": p.get("variance"), "lf_gains": p.get("gains"), **res})
        _log_check(f"design {k + 1}", res)
    base = summary.get("baseline") or {}
    baseline = None
    if base.get("variables"):
        progress("ablation", "emulator check of the baseline")
        res = check(base["variables"], base.get("gains"))
        baseline = {"lf_mean": base.get("mean"), "lf_variance": base.get("variance"),
                    "lf_gains": base.get("gains"), **res}
        _log_check("baseline", res)
    return {
        "study": "no-emulator",
        "plant": "low-fidelity phi-theory model in the design loop; the AVL reality "
                 "emulator only in the check",
        "designs": designs,
        "baseline": baseline,
        "n_checked": len(designs),
        "n_fly": int(sum(bool(d["flies"]) for d in designs)),
        "n_fly_with_lf_gains": int(sum(bool((d.get("given_gains") or {}).get("success"))
                                       for d in designs)),
    }


def _log_check(label: str, res: dict[str, Any]) -> None:
    given = res.get("given_gains")
    lf = (f"; low-fidelity gains: {given['n_failed_flights']} of {given['n_flights']} flights "
          f"failed" if given else "")
    if res["flies"]:
        progress("ablation", f"{label}: flies in the emulator, mean {res['mean']:.4g} N s, "
                             f"variance {res['variance']:.4g}{lf}")
    else:
        progress("ablation", f"{label}: does NOT fly in the emulator ({res['stage']}: "
                             f"{res['error']}){lf}")


def plot_check(ablation: dict[str, Any], path: Path) -> list[Path]:
    """Low-fidelity objectives of the checked designs against their emulator objectives.

    Each design is a circle at its low-fidelity (mean, variance); where it flies
    in the emulator an arrow leads to its emulator (mean, variance); where it
    does not, the circle is crossed out. The baseline is a star.
    """
    fig = new_figure(6.4, 4.6)
    ax = fig.add_subplot(1, 1, 1)
    entries = [(f"D{k + 1}", d) for k, d in enumerate(ablation["designs"])]
    if ablation.get("baseline"):
        entries.append(("baseline", ablation["baseline"]))
    shown = False
    for label, d in entries:
        x, y = d.get("lf_mean"), d.get("lf_variance")
        if x is None or y is None:
            continue
        shown = True
        marker = "*" if label == "baseline" else "o"
        size = 11 if marker == "*" else 6
        ax.plot([x], [y], marker=marker, color="tab:blue", ms=size, ls="none")
        ax.annotate(label, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
        if d.get("flies"):
            ax.annotate("", xy=(d["mean"], d["variance"]), xytext=(x, y),
                        arrowprops={"arrowstyle": "->", "color": "tab:green"})
            ax.plot([d["mean"]], [d["variance"]], marker=marker, color="tab:green", ms=size,
                    ls="none")
        else:
            ax.plot([x], [y], marker="x", color="tab:red", ms=11, mew=2, ls="none")
    n, n_fly = ablation["n_checked"], ablation["n_fly"]
    ax.plot([], [], "o", color="tab:blue", label="low-fidelity design loop")
    ax.plot([], [], "o", color="tab:green", label="reality emulator (re-tuned gains)")
    ax.plot([], [], "x", color="tab:red", mew=2, label="does not fly in the emulator")
    ax.legend(fontsize=8, loc="best")
    ax.set_xlabel("mean of the summed thrust integral [N s]")
    ax.set_ylabel("variance [(N s)$^2$]")
    ax.set_title(f"Ablation without the emulator: {n_fly} of {n} Pareto designs fly",
                 fontsize=10)
    if not shown:
        ax.text(0.5, 0.5, "no successful design in the low-fidelity loop",
                transform=ax.transAxes, ha="center")
    ax.grid(True, lw=0.3)
    return save_figure(fig, path)


def make_post(missions: Sequence[str] = MISSION_NAMES,
              disturbances: Disturbances | None = None,
              max_designs: int | None = None,
              problem: ProblemSpec | None = None) -> Callable[[Path, dict, Budget, int], None]:
    """Return the ``post`` hook of :func:`run_daimyo` that adds the emulator checks.

    The hook writes ``summary["ablation"]`` (see :func:`check_designs`) and the
    plot ``ablation_no_emulator`` (PNG and PDF) into the run folder.
    """

    def post(folder: Path, summary: dict, budget: Budget, seed: int) -> None:
        ablation = check_designs(folder, summary, budget, seed, missions, disturbances,
                                 max_designs, problem)
        summary["ablation"] = ablation
        plot_check(ablation, Path(folder) / PLOT_NAME)
        progress("ablation", f"{ablation['n_fly']} of {ablation['n_checked']} Pareto designs "
                             "of the low-fidelity loop fly in the reality emulator after "
                             f"re-tuning; {ablation['n_fly_with_lf_gains']} with their "
                             "low-fidelity gains")

    return post


def run(budget: str | Path | Budget = "quick", out: str | Path = DEFAULT_OUT, seed: int = 0,
        resume: bool = False, missions: Sequence[str] | None = None,
        max_designs: int | None = None, problem: ProblemSpec | None = None) -> int:
    """Run the ablation into a run folder (``cases.sql``, ``summary.json``, plots).

    Parameters
    ----------
    budget : str, Path or Budget
        ``quick``, ``paper``, ``tiny``, a TOML file or a budget.
    out : str or Path
        Run folder.
    seed : int
        Seed of every random stream.
    resume : bool
        Continue a killed run in ``out``.
    missions : sequence of str, optional
        Missions flown (default: the problem's).
    max_designs : int, optional
        Check at most this many Pareto designs in the emulator.
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's tail-sitter).

    Returns
    -------
    int
        0 on success.
    """
    from daimyo_mdao.problems.run import run_daimyo

    spec = problem_for(problem, missions)
    missions = spec.mission_names

    def builder(b: Budget, s: int) -> om.Problem:
        return build_problem(b, s, problem=spec)

    base = PROBLEM_NAME if problem is None else f"{PROBLEM_NAME}:{spec.name}"
    default = ProblemSpec.paper().mission_names if problem is None else problem.mission_names
    name = base if missions == default else f"{base}[{','.join(missions)}]"
    return run_daimyo(budget, out, seed=seed, resume=resume, problem_name=name,
                      builder=builder, post=make_post(missions, max_designs=max_designs,
                                                      problem=spec))


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line arguments of the script (as ``daimyo ablation --study no-emulator``)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--budget", default="quick", help="quick, paper, tiny or a TOML file")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    p.add_argument("--seed", type=int, default=0, help="seed")
    p.add_argument("--resume", action="store_true", help="continue a killed run in --out")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the ablation (``python problems/ablation_no_emulator.py``)."""
    args = parse_args(argv)
    return run(args.budget, args.out, seed=args.seed, resume=args.resume)


if __name__ == "__main__":
    sys.exit(main())

