"""``daimyo fly``: closed-loop flights of a design's four missions in the reality emulator.

Pipeline: geometry and mass block, AVL aero block (phi-theory coefficients,
trim and the HF kriging surrogates), the reference trajectory of each mission
(pre-problem and flat OCP), optionally the FCP tuning of the gains, then the
Monte Carlo flights of every mission in the emulator with the cascaded
controller. Prints per mission the tracking errors and thrust integrals and,
overall, the mean and variance (Eq. UP) of the thrust integral summed over the
missions and the gains flown.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from daimyo_mdao.cli.common import (
    BUDGET_METAVAR,
    PROP_WASH_HELP,
    STALL_HELP,
    add_design_option,
    add_json_option,
    add_problem_option,
    add_subcommand,
    budget_of,
    print_json,
    problem_of,
    progress,
    writable_dir,
)
from daimyo_mdao.cli.trajectory import CSV_COLUMNS as REFERENCE_CSV_COLUMNS
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.figures import design_trims, plot_flights

#: Columns of the flown ``DIR/<mission>.csv``: the trajectory files' plus ``sample`` first
#: (DESIGN.md "Trajectory files").
CSV_COLUMNS = ("sample", *REFERENCE_CSV_COLUMNS)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    from daimyo_mdao.uncertainty import DEFAULT_SAMPLES

    p = add_subcommand(
        sub, "fly",
        summary="closed-loop flights of the missions in the reality emulator",
        description="Fly the design's reference trajectories closed loop in the reality "
                    "emulator (HF aerodynamics, 100 Hz control with delay and first-order "
                    "hold, disturbances) over Monte Carlo samples, and print per mission the "
                    "tracking errors and thrust integrals and overall the mean and variance "
                    "of the summed thrust integral (the two objectives of the outer loop).",
        examples=("daimyo fly --design baseline --samples 16 --explain",
                  "daimyo fly --design design1 --gains paper --no-disturbances --plot d1.png",
                  "daimyo fly --design my_design.json --tune --json"),
        failure="a flight (or the tuning, or an analysis of the design) failed",
        ok="every flight flew")
    add_design_option(p)
    add_json_option(p)
    p.add_argument("--gains", default="tuned", metavar="tuned|paper|FILE",
                   help="'tuned' (default): the project's gain set tuned for the baseline in "
                        "this reality emulator; 'paper': the paper's printed gains of the "
                        "preset (the baseline's for a design file); or a JSON file with "
                        "kq_p kq_d kq_i kp_p kp_d kp_i")
    p.add_argument("--tune", action="store_true",
                   help="tune the gains first (FCP, Bayesian optimisation); --gains is unused")
    add_problem_option(p)
    p.add_argument("--prop-wash", choices=("on", "off"), default=None, help=PROP_WASH_HELP)
    p.add_argument("--stall", choices=("on", "off"), default=None, help=STALL_HELP)
    p.add_argument("--budget", default="paper", metavar=BUDGET_METAVAR,
                   help="settings of the design evaluation (aero DoE, trajectory nodes, "
                        "samples, tuning budget): a named budget, 'problem' (the problem "
                        "file's) or a TOML file (default: paper; a run's reality gap is "
                        "this command at the run's budget and seed)")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help=f"Monte Carlo samples per mission (default: the budget's; the paper "
                        f"budget's is {DEFAULT_SAMPLES})")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="common-random-number seed of the disturbances (default 0)")
    p.add_argument("--no-disturbances", action="store_true",
                   help="deterministic emulator (one flight per mission, as the paper's figures)")
    p.add_argument("--aero", choices=("hf", "lf"), default="hf",
                   help="emulator aerodynamics: hf (AVL surrogates, the default) or lf "
                        "(the phi-theory model)")
    p.add_argument("--tune-initial", type=int, default=None, metavar="N",
                   help="initial Sobol points of the tuning BO (default: TuningSettings)")
    p.add_argument("--tune-iterations", type=int, default=None, metavar="N",
                   help="BO iterations of the tuning (default: TuningSettings)")
    p.add_argument("--save", metavar="DIR", default=None,
                   help="write DIR/<mission>.csv of the flown runs (sample column first)")
    p.add_argument("--explain", action="store_true",
                   help="describe every failed flight: criterion, time, airspeed, angle of "
                        "attack and sideslip, elevon and thrust saturation, DoE box (the "
                        "failure taxonomy; JSON key 'failures' with --json)")
    p.add_argument("--plot", metavar="FILE", default=None,
                   help="write the results figure: reference (dashed) against flown (solid), "
                        "with the Monte Carlo spread")
    p.set_defaults(run=run)


def _load_gains(spec: str, design_spec: str) -> dict[str, float]:
    from daimyo_mdao.components.design import PRESETS, load_gains, preset_gains

    if spec == "paper":
        return preset_gains(design_spec if design_spec in PRESETS else "baseline")
    if spec not in ("tuned", *PRESETS) and not Path(spec).exists() \
            and Path(spec).suffix.lower() != ".json":
        raise BadInputError(f"unknown gain set {spec!r}; choose tuned, paper, a preset's "
                            f"({', '.join(PRESETS)}) or a JSON file with kq_p kq_d kq_i "
                            "kp_p kp_d kp_i")
    # "tuned" or a file
    return load_gains(spec)


def _check_plot_path(path: str) -> Path:
    p = Path(path)
    if p.exists() and p.is_dir():
        raise BadInputError(f"--plot {path!r} is a folder; give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise BadInputError(f"--plot folder {str(parent)!r} is not a folder")
    return p


def mission_records(names, result) -> dict[str, dict[str, Any]]:
    """Per-mission JSON records (DESIGN.md ``fly`` keys) of a :class:`FlightResult`."""
    out = {}
    for m, name in enumerate(names):
        ok = result.success[m, :, 0]
        thrust = result.thrust_integral[m, :, 0]
        with np.errstate(all="ignore"):
            rec = {
                "success": bool(np.all(ok)),
                "n_failed": int(np.sum(~ok)),
                "rms_position_error": float(np.nanmean(result.rms_position_error[m, :, 0]))
                if np.any(ok) else None,
                "max_position_error": float(np.nanmax(result.max_position_error[m, :, 0]))
                if np.any(ok) else None,
                "rms_attitude_error": float(np.nanmean(result.rms_attitude_error[m, :, 0]))
                if np.any(ok) else None,
                "thrust_integral_mean": float(np.mean(thrust)) if np.all(ok) else None,
                "thrust_integral_std": float(np.std(thrust)) if np.all(ok) else None,
            }
        out[name] = rec
    return out


def write_csv(result, m: int, path: Path) -> None:
    """Write the flown runs of mission ``m`` (all samples) as :data:`CSV_COLUMNS`.

    A crashed flight's rows end at its crash (the emulator records nothing after it).
    """
    t = result.t[m]
    blocks = []
    xi, u = result.xi[m], result.u[m]
    for s in range(xi.shape[0]):
        flown = np.all(np.isfinite(xi[s, 0]), axis=1)
        blocks.append(np.column_stack([np.full(t.size, s), t, xi[s, 0], u[s, 0]])[flown])
    np.savetxt(path, np.vstack(blocks), delimiter=",", header=",".join(CSV_COLUMNS),
               comments="", fmt="%.10g")


def _first_samples(res: Any, k: int) -> Any:
    """Return the flights of the first ``k`` samples of a flight result (recordings too)."""
    arrays = {f.name: getattr(res, f.name)[:, :k] for f in dataclasses.fields(res)
              if isinstance(getattr(res, f.name), np.ndarray)}
    lists = {n: [a[:k] for a in getattr(res, n)] for n in ("xi", "u", "v_air")}
    return dataclasses.replace(res, **arrays, **lists)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    from daimyo_mdao.components.design import GAIN_NAMES, load_design
    from daimyo_mdao.components.flight.disturbances import Disturbances
    from daimyo_mdao.problems.evaluation import Evaluator
    from daimyo_mdao.uncertainty import monte_carlo_moments

    # validate everything before any work or any file is written
    problem = problem_of(args)
    budget = budget_of(args.budget, problem)
    design = load_design(args.design, variables=problem.variable_map)
    gains = None if args.tune else _load_gains(args.gains, args.design)
    if args.samples is not None and args.samples < 1:
        raise BadInputError(f"--samples must be at least 1, got {args.samples}")
    for name in ("tune_initial", "tune_iterations"):
        val = getattr(args, name)
        if val is not None and val < 0:
            raise BadInputError(f"--{name.replace('_', '-')} must be >= 0, got {val}")
    plot_path = _check_plot_path(args.plot) if args.plot is not None else None
    out_dir = writable_dir(args.save) if args.save is not None else None  # last: creates it

    n_samples = 1 if args.no_disturbances else (args.samples or budget.n_samples)
    changes: dict[str, Any] = {"n_samples": max(n_samples, 2),
                               "tuning_samples": max(n_samples, 1)}
    if args.tune_initial is not None:
        changes["tuning_initial"] = max(args.tune_initial, 2)
    if args.tune_iterations is not None:
        changes["tuning_iterations"] = args.tune_iterations
    budget = dataclasses.replace(budget, **changes)
    dist = Disturbances.none() if args.no_disturbances else None
    what = "tuning the gains, then flying" if args.tune else "flying"
    progress(f"fly: {args.design}: geometry, AVL aero, {len(problem.missions)} reference "
             f"trajectories, {what} {n_samples} sample(s) per mission (budget {budget.name}, "
             f"seed {args.seed}) ...")
    ev = Evaluator(problem, budget, args.seed, gains=gains, aero=args.aero, disturbances=dist,
                   record_flights=True).evaluate(design)
    if ev.flights is None:
        progress(f"fly: {ev.stage} failed: {ev.error}")
        if args.json:
            print_json({"missions": {}, "mean": None, "variance": None, "gains": ev.gains,
                        "success": False, "stage": ev.stage, "error": ev.error})
        return 1
    res = _first_samples(ev.flights, n_samples)
    gains = ev.gains
    names = list(problem.mission_names)
    refs = ev.references
    missions = mission_records(names, res)
    totals = res.thrust_integral[:, :, 0].sum(axis=0)
    if res.all_success:
        if n_samples > 1:
            mean, var = (float(v) for v in monte_carlo_moments(totals))
        else:
            mean, var = float(totals[0]), 0.0
    else:
        mean = var = None
        progress(f"fly: {res.crash_summary()}")
    if out_dir is not None:
        for m, name in enumerate(names):
            write_csv(res, m, out_dir / f"{name}.csv")
        progress(f"fly: wrote {len(names)} CSV file(s) to {out_dir}")
    if plot_path is not None:
        # the reference elevons drawn as absolute deflections (trim plus deviation)
        trims = (design_trims(refs, ev.coefficients, ev.aero, problem.limits)
                 if ev.aero is not None else None)
        written = plot_flights(refs, res, plot_path, title=f"{args.design}",
                               limits=problem.limits, trims=trims)
        progress(f"fly: wrote {written}")
    failures = None
    if args.explain:
        from daimyo_mdao.components.flight.failures import explain_failures

        surr = ev.aero.surrogates
        failures = explain_failures(res, names, surr.b, surr.c, limits=problem.limits)
    record = {"missions": missions, "mean": mean, "variance": var,
              "gains": {n: float(gains[n]) for n in GAIN_NAMES}, "success": res.all_success,
              "samples": n_samples, "seed": args.seed, "budget": budget.name,
              "disturbances": not args.no_disturbances, "aero": args.aero}
    if ev.tuning is not None:
        record["tuning"] = {"fcp_mean": ev.tuning.get("fcp_mean"),
                            "n_evaluations": ev.tuning["n_candidates"],
                            "n_failed": ev.tuning["n_failed_candidates"]}
    if failures is not None:
        record["static_margin"] = float(ev.aero.details["static_margin"])
        record["failures"] = [f.to_dict() for f in failures]
    if args.json:
        print_json(record)
    else:
        _print_report(args, names, res, record, ev, failures, n_samples)
    return 0 if res.all_success else 1


def _print_report(args: argparse.Namespace, names: list[str], res: Any, record: dict,
                  ev: Any, failures: list | None, n_samples: int) -> None:
    from daimyo_mdao.components.design import GAIN_NAMES

    gains, missions, mean, var = record["gains"], record["missions"], record["mean"], \
        record["variance"]
    print(f"closed-loop flights of {args.design} ({n_samples} sample(s) per mission, "
          f"{'no disturbances' if args.no_disturbances else 'default disturbances'})")
    print(f"  {'mission':<8} {'flew':>6} {'rms pos [m]':>11} {'max pos [m]':>11} "
          f"{'rms att [deg]':>13} {'thrust int. [N s]':>17} {'std':>7}")
    for name, rec in missions.items():
        def fmt(v, w, p=3, scale=1.0):
            return f"{v * scale:>{w}.{p}f}" if v is not None else f"{'-':>{w}}"
        flew = f"{res.success[names.index(name), :, 0].sum()}/{n_samples}"
        print(f"  {name:<8} {flew:>6} {fmt(rec['rms_position_error'], 11)} "
              f"{fmt(rec['max_position_error'], 11)} "
              f"{fmt(rec['rms_attitude_error'], 13, 2, 180 / math.pi)} "
              f"{fmt(rec['thrust_integral_mean'], 17)} {fmt(rec['thrust_integral_std'], 7)}")
    print(f"  thrust integral over the missions: mean "
          f"{'-' if mean is None else f'{mean:.3f}'} N s, variance "
          f"{'-' if var is None else f'{var:.4f}'} (N s)^2")
    print("  gains: " + ", ".join(f"{n}={gains[n]:.4g}" for n in GAIN_NAMES))
    if failures is not None:
        from daimyo_mdao.components.flight.failures import format_failures

        d = ev.aero.details
        print(f"  static margin {100 * d['static_margin']:.1f} % of c (neutral point "
              f"{d['neutral_point']:.3f} m, cog {float(ev.geometry_values['x_cog']):.3f} m), "
              f"trim elevon {math.degrees(ev.aero.delta_star):.1f} deg")
        if failures:
            print(f"failed flights ({len(failures)}):")
            print(format_failures(failures))
