"""Running, summarising and reporting a recorded DAIMYO run (``daimyo run`` / ``report``).

A run folder (see :mod:`daimyo_mdao.runfolder`) ends up holding

``run.json``
    problem, budget and seed (compared on ``--resume``);
``cases.sql``
    the OpenMDAO ``SqliteRecorder`` file: one driver case per design
    evaluation with the design variables, both objectives, the tuned gains and
    the success flag;
``baseline.json``
    the baseline design's evaluation (always done, so every result shows what
    the optimisation gained over it);
``summary.json``
    ``pareto`` (designs with label, variables, gains, mean, variance; sorted by
    increasing mean, labelled ``D1 .. Dn``), ``baseline``, ``n_evaluations``,
    ``n_failed``, ``wall_time_s`` (DESIGN.md contract) plus ``hypervolume_history``
    and ``hypervolume_reference_point``, ``reality_gap`` (by label), ``budget``,
    ``seed``, ``environment`` (interpreter, processor, library versions and the code's
    commit: :func:`daimyo_mdao.environment.environment`);
``flights_<label>.npz``
    what the flights figure of each design of the reality gap shows
    (:class:`~daimyo_mdao.problems.figures.FlightFigureData`);
plots
    ``pareto``, ``planforms``, ``convergence``, ``reality_gap`` and
    ``flights_<label>`` (PNG and PDF), all drawn by :func:`write_plots` from the
    files above, so that :func:`report` redraws every one. A design has one label
    and one colour in all of them (:mod:`daimyo_mdao.design_labels`).
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np
import openmdao.api as om

from daimyo_mdao import mpi
from daimyo_mdao.components.design import (
    DESIGN_VARIABLE_NAMES,
    DESIGN_VARIABLES,
    GAIN_NAMES,
)
from daimyo_mdao.design_labels import (
    BASELINE_LABEL,
    pareto_label,
    pareto_number,
    pareto_order,
    spread_selection,
)
from daimyo_mdao.drivers.resume import recorded_iterations
from daimyo_mdao.environment import environment
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.jsonio import write_json
from daimyo_mdao.pareto import hypervolume_history, pareto_indices, run_reference_point
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.problem_file import problem_from_dict, problem_to_dict
from daimyo_mdao.problems.problem_spec import ProblemSpec
from daimyo_mdao.runfolder import (
    CASES_FILE,
    check_case_file,
    check_run_folder,
    prepare_run_folder,
)

BASELINE_FILE = "baseline.json"
SUMMARY_FILE = "summary.json"
OBJECTIVE_NAMES = ("thrust_mean", "thrust_variance")


def _progress(msg: str) -> None:
    if not mpi.is_root():  # under MPI only rank 0 prints
        return
    sys.stderr.write(f"[daimyo] {msg}\n")
    sys.stderr.flush()


def _atomic_json(path: Path, obj: Any) -> None:
    write_json(path, obj)


def design_of_case(case: Any) -> dict[str, float]:
    """Return the 12 design variables (m, deg, -) of a recorded case."""
    out = {}
    for n in DESIGN_VARIABLE_NAMES:
        units = DESIGN_VARIABLES[n].units
        out[n] = float(np.asarray(case.get_val(n, units=units)).ravel()[0])
    return out


def read_cases(path: Path) -> list[dict[str, Any]]:
    """Read every driver case of a recorder file as plain dictionaries.

    Each entry holds ``design`` (12 variables), ``gains`` (six, or None),
    ``mean``, ``variance`` (NaN when failed), ``success`` and ``counter``.
    """
    check_case_file(path)
    reader = om.CaseReader(str(path))
    rows = []
    for cid in reader.list_cases("driver", recurse=False, out_stream=None):
        case = reader.get_case(cid)
        row: dict[str, Any] = {"counter": int(case.counter), "success": bool(case.success)}
        row["design"] = design_of_case(case)
        try:
            gains = np.asarray(case.get_val("tuning.gains")).ravel()
            row["gains"] = {n: float(v) for n, v in zip(GAIN_NAMES, gains)}
        except KeyError:
            row["gains"] = None
        for key, name in zip(("mean", "variance"), OBJECTIVE_NAMES):
            try:
                val = float(np.asarray(case.get_val(name)).ravel()[0])
            except KeyError:
                val = float("nan")
            row[key] = val if row["success"] else float("nan")
        rows.append(row)
    return rows


def summarize(folder: Path, wall_time_s: float | None = None) -> dict[str, Any]:
    """Build the ``summary.json`` content of a run folder from its recorder file."""
    folder = Path(folder)
    meta = json.loads((folder / "run.json").read_text(encoding="utf-8"))
    rows = read_cases(folder / CASES_FILE)
    objs = np.array([[r["mean"], r["variance"]] for r in rows]) if rows else np.zeros((0, 2))
    par = pareto_indices(objs) if rows else np.zeros(0, int)
    baseline = None
    if (folder / BASELINE_FILE).exists():
        baseline = json.loads((folder / BASELINE_FILE).read_text(encoding="utf-8"))
    ok = np.isfinite(objs).all(axis=1) if rows else np.zeros(0, bool)
    hv_hist: list[float] = []
    ref = None
    if ok.any():
        # after each evaluation, with the driver's reference point (daimyo_mdao.pareto):
        # the same numbers as its progress lines and hypervolume_history (no constraints:
        # successful is feasible)
        initial = recorded_iterations(folder / CASES_FILE) == 0
        ref = run_reference_point(objs, ok, initial)
        hv_hist = hypervolume_history(objs, ok, ref)
    pareto = []
    par = par[pareto_order(objs[par, 0], objs[par, 1])] if len(par) else par
    for k, i in enumerate(par):
        r = rows[i]
        entry = {"label": pareto_label(k), "counter": r["counter"], "variables": r["design"],
                 "gains": r["gains"], "mean": r["mean"], "variance": r["variance"]}
        if baseline and baseline.get("success"):
            entry["dominates_baseline"] = bool(
                r["mean"] < baseline["mean"] and r["variance"] < baseline["variance"])
        pareto.append(entry)
    summary = {
        "problem": meta.get("problem"),
        "budget": meta.get("budget"),
        "seed": meta.get("seed"),
        "pareto": pareto,
        "baseline": baseline,
        "n_evaluations": len(rows),
        "n_failed": int(sum(not r["success"] for r in rows)),
        "wall_time_s": wall_time_s,
        "hypervolume_history": hv_hist,
        "hypervolume_reference_point": None if ref is None else [float(v) for v in ref],
        "evaluations": [{"counter": r["counter"], "success": r["success"], "mean": r["mean"],
                         "variance": r["variance"]} for r in rows],
    }
    return summary


def _problem_of(folder: Path) -> ProblemSpec:
    """Return the problem of a run folder (``run.json``'s problem file, else the paper's)."""
    meta = _read_json(folder / "run.json") or {}
    if meta.get("problem_file"):
        try:
            return problem_from_dict(meta["problem_file"])
        except BadInputError:
            pass  # an unreadable record: the paper's bounds still draw
    return ProblemSpec.paper()


def write_plots(folder: Path, summary: dict[str, Any],
                max_planforms: int = 6) -> list[Path]:
    """Draw every figure of a run folder from ``summary`` and the folder's records.

    ``pareto``, ``planforms`` (the bounds, the baseline, the designs of the reality
    gap and up to ``max_planforms`` Pareto designs spread along the front),
    ``convergence`` (per evaluation), ``reality_gap`` (from ``summary["reality_gap"]``)
    and ``flights_<label>`` (from ``flights_<label>.npz``). Names and colours follow
    ``summary["pareto"]``'s labels.

    Parameters
    ----------
    folder : Path
        The run folder.
    summary : dict
        Its ``summary.json`` content (:func:`summarize`, plus ``reality_gap``).
    max_planforms : int
        Pareto designs drawn in the planform figure beside those of the reality gap.

    Returns
    -------
    list of Path
        The files written.
    """
    from daimyo_mdao.plot_style import HYPERVOLUME_AXIS_LABEL, OBJECTIVE_SHORT_LABELS
    from daimyo_mdao.plots import plot_convergence, plot_pareto, plot_planforms, plot_reality_gap

    folder = Path(folder)
    problem = _problem_of(folder)
    ev = summary["evaluations"]
    means = np.array([np.nan if e["mean"] is None else e["mean"] for e in ev], dtype=float)
    variances = np.array([np.nan if e["variance"] is None else e["variance"] for e in ev],
                         dtype=float)
    success = [bool(e["success"]) for e in ev]
    counters = [e["counter"] for e in ev]
    pareto = summary["pareto"]
    labels = [p.get("label") or pareto_label(k) for k, p in enumerate(pareto)]
    pidx = [counters.index(p["counter"]) for p in pareto]
    base = summary.get("baseline") or {}
    bl = (base["mean"], base["variance"]) if base.get("success") else None
    paths = plot_pareto(means, variances, success, pidx, bl, folder / "pareto.png",
                        labels=labels)

    gap = summary.get("reality_gap") or {}
    shown = set(spread_selection(len(pareto), max_planforms))
    shown |= {k for k, lab in enumerate(labels) if lab in gap}
    designs = {BASELINE_LABEL: base.get("variables") or problem.baseline_design}
    designs.update({labels[k]: pareto[k]["variables"] for k in sorted(shown)})
    spec = problem.variable_map
    lower = {n: spec[n].lower for n in DESIGN_VARIABLE_NAMES}
    upper = {n: spec[n].upper for n in DESIGN_VARIABLE_NAMES}
    paths += plot_planforms(designs, (lower, upper), folder / "planforms.png")

    hv = summary.get("hypervolume_history") or []
    if len(hv) == len(ev) and ev:
        n_initial = (summary.get("budget") or {}).get("n_initial")
        paths += plot_convergence(
            hv, {"mean": means, "variance": variances}, success, folder / "convergence.png",
            n_initial=n_initial, objective_labels=dict(zip(("mean", "variance"),
                                                           OBJECTIVE_SHORT_LABELS)),
            named=dict(zip(pidx, labels)), baseline=bl,
            reference_point=summary.get("hypervolume_reference_point"),
            hypervolume_label=HYPERVOLUME_AXIS_LABEL)

    missions = summary.get("missions") or list(problem.mission_names)
    rows = {lab: {m: v for m, v in t.items() if m in missions}
            for lab, t in gap.items() if isinstance(t, dict) and any(m in t for m in missions)}
    if rows:
        paths += plot_reality_gap(rows, folder / "reality_gap.png")
    paths += _draw_flight_records(folder, gap)
    return paths


def _draw_flight_records(folder: Path, gap: dict[str, Any]) -> list[Path]:
    """Draw ``flights_<label>`` from each ``flights_<label>.npz`` of the reality gap's designs."""
    from daimyo_mdao.problems.figures import FlightFigureData, draw_flights

    def order(label: str) -> tuple[int, int]:
        k = pareto_number(label)
        return (0, 0) if label == BASELINE_LABEL else (1, k if k is not None else 10**9)

    paths: list[Path] = []
    for label in sorted(gap, key=order):
        record = folder / f"flights_{label}.npz"
        if record.is_file():
            data = FlightFigureData.load(record)
            paths += draw_flights(data, folder / f"flights_{label}.png")
    return paths


def evaluate_baseline(prob: om.Problem, folder: Path,
                      problem: ProblemSpec | None = None) -> dict[str, Any]:
    """Evaluate (or, on resume, reload) the problem's baseline design through the whole model."""
    from daimyo_mdao.problems.daimyo_tailsitter import gains_of, set_design

    path = folder / BASELINE_FILE
    cached = mpi.on_root(_read_json, path)  # rank 0 decides, every rank gets the same
    if cached is not None:
        return cached
    problem = ProblemSpec.paper() if problem is None else problem
    design = problem.baseline_design
    set_design(prob, design, problem)
    t0 = time.perf_counter()
    _progress("evaluating the baseline design")
    res: dict[str, Any] = {"variables": design}
    try:
        prob.run_model()
        res.update(success=True, mean=float(prob.get_val(OBJECTIVE_NAMES[0])[0]),
                   variance=float(prob.get_val(OBJECTIVE_NAMES[1])[0]), gains=gains_of(prob))
    except om.AnalysisError as exc:
        res.update(success=False, mean=None, variance=None, gains=None, error=str(exc))
    res["time_s"] = time.perf_counter() - t0
    _progress(f"baseline: {'ok' if res['success'] else 'FAILED'} in {res['time_s']:.1f} s"
              + (f", mean {res['mean']:.4g} N s, variance {res['variance']:.4g}"
                 if res["success"] else f" ({res.get('error')})"))
    if mpi.is_root():  # every rank evaluated the baseline (same model, same result)
        _atomic_json(path, res)
    return res


def _read_json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8")) if path.exists() else None


def run_daimyo(
    budget_spec: str | Path | Budget,
    out: str | Path,
    seed: int = 0,
    resume: bool = False,
    problem_name: str = "daimyo_tailsitter",
    builder: Callable[..., om.Problem] | None = None,
    post: Callable[[Path, dict[str, Any], Budget, int], None] | None = None,
    problem: ProblemSpec | None = None,
) -> int:
    """Run a DAIMYO problem into an output folder; return the exit status.

    Parameters
    ----------
    budget_spec : str, Path or Budget
        ``quick``, ``paper``, ``tiny``, a TOML file or a budget.
    out : str or Path
        Output folder (created; refused when it holds another run unless ``resume``).
    seed : int
        Seed of every random stream.
    resume : bool
        Continue the run recorded in ``out`` without re-evaluating its cases.
    problem_name : str
        Stored in ``run.json`` (the problem's own name when ``problem`` is given and
        no builder).
    builder : callable, optional
        ``builder(budget, seed) -> om.Problem`` (default: the DAIMYO problem of
        ``problem``).
    post : callable, optional
        Extra work after the summary (``post(folder, summary, budget, seed)``),
        e.g. the reality gap of the Pareto designs (the default with the DAIMYO
        problem).
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's tail-sitter); a resumed run must
        be of the same problem.

    Returns
    -------
    int
        0 on success.
    """
    budget = budget_spec if isinstance(budget_spec, Budget) else Budget.named(budget_spec)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise BadInputError(f"seed must be a non-negative integer, got {seed!r}")
    folder = Path(out)
    spec = ProblemSpec.paper() if problem is None else problem
    if builder is None and problem is not None:
        problem_name = problem.name
    meta: dict[str, Any] = {"problem": problem_name, "budget": budget.to_dict(), "seed": seed}
    if problem is not None and problem != ProblemSpec.paper():
        meta["problem_file"] = problem_to_dict(problem)
    check_run_folder(folder, meta, resume)  # bad folders refused before the setup; no write
    daimyo = builder is None
    if builder is None:
        from daimyo_mdao.problems.daimyo_tailsitter import build_problem
        from daimyo_mdao.problems.reality_gap import run_gap_post

        def builder(b: Budget, s: int) -> om.Problem:
            return build_problem(b, s, problem=spec)

        if post is None:
            post = functools.partial(run_gap_post, problem=spec)
    t0 = time.perf_counter()
    # what runs, taken before a file may change (rank 0 writes it; git runs once)
    env = environment(processes=mpi.world_size()) if mpi.is_root() else None
    # Set the problem up before anything is written: ``openmdao n2`` stops a script
    # after final_setup, and must not leave a half-made run folder behind.
    prob = builder(budget, seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", om.OpenMDAOWarning)
        prob.setup(**mpi.setup_options())
        prob.final_setup()
    source = mpi.on_root(prepare_run_folder, folder, meta, resume)  # once, result to all
    if daimyo:  # the problem's XDSM beside its results (a fifth mission: a fifth pair)
        mpi.on_root(_write_run_xdsm, folder, spec.mission_names)
    if resume:
        prob.driver.options["resume"] = True
        prob.driver.options["resume_file"] = str(source)
    prob.driver.add_recorder(om.SqliteRecorder(str(folder / CASES_FILE)))
    with warnings.catch_warnings():
        # The recorder stores the model's values for the N2 at every final_setup, and
        # OpenMDAO warns for each all-NaN variable; the surrogates' validation errors are
        # NaN (not measured) when the budget holds no validation states.
        warnings.filterwarnings("ignore", message="All-NaN slice encountered",
                                category=om.OpenMDAOWarning)
        baseline = evaluate_baseline(prob, folder, spec)
        _progress(f"outer BO: {budget.n_initial} initial designs + up to "
                  f"{budget.max_iterations} iterations (budget {budget.name}, seed {seed})")
        prob.run_driver()  # every rank: the driver shares out the evaluations
    prob.cleanup()
    if mpi.is_root():  # rank 0 recorded every case; it alone writes and prints
        _finish_run(folder, prob, baseline, budget, seed, post, t0, spec.mission_names, env)
    mpi.barrier()
    return 0


def _write_run_xdsm(folder: Path, missions: tuple[str, ...]) -> None:
    """Write ``xdsm.tex``/``xdsm.tikz`` (and ``xdsm.pdf`` where LaTeX is) of the problem."""
    from daimyo_mdao.problems.tailsitter_architecture import architecture_for
    from daimyo_mdao.xdsm import write_xdsm

    try:
        write_xdsm(architecture_for(missions), folder, name="xdsm", build=None)
    except Exception as exc:  # noqa: BLE001 -- a broken LaTeX install must not stop the run
        _progress(f"XDSM not written ({exc})")


def _finish_run(folder: Path, prob: om.Problem, baseline: dict[str, Any], budget: Budget,
                seed: int, post: Callable | None, t0: float,
                missions: tuple[str, ...] = (), env: dict[str, Any] | None = None) -> None:
    """Write summary.json and the plots of a finished run (rank 0 only under MPI).

    ``env`` is :func:`~daimyo_mdao.environment.environment` as the run (or its resumed
    part) started; None: taken now.
    """
    summary = summarize(folder, wall_time_s=time.perf_counter() - t0)
    summary["missions"] = list(missions)
    summary["baseline"] = baseline
    summary["stop_reason"] = getattr(prob.driver, "stop_reason", "")
    summary["environment"] = (environment(processes=int(prob.comm.size)) if env is None
                              else env)
    if post is not None:
        _progress("post-processing (reality gap of the baseline and the Pareto designs)")
        post(folder, summary, budget, seed)
    _atomic_json(folder / SUMMARY_FILE, summary)
    write_plots(folder, summary)
    n_dom = sum(bool(p.get("dominates_baseline")) for p in summary["pareto"])
    _progress(f"done: {summary['n_evaluations']} evaluations ({summary['n_failed']} failed), "
              f"{len(summary['pareto'])} Pareto designs, {n_dom} dominate the baseline; "
              f"{summary['wall_time_s']:.0f} s; results in {folder}/")


def report(folder: str | Path) -> list[Path]:
    """Redraw every figure of a recorded run folder (:func:`write_plots`); return the files.

    From ``summary.json`` when the run finished (the reality gap and the
    ``flights_<label>.npz`` records included), else from ``cases.sql`` alone (a killed
    run: Pareto, planforms and convergence).
    """
    folder = Path(folder)
    if not (folder / "run.json").exists():
        raise BadInputError(f"{str(folder)!r} holds no recorded run (run.json missing)")
    check_case_file(folder / CASES_FILE)
    summary_path = folder / SUMMARY_FILE
    if summary_path.exists():
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    else:
        summary = summarize(folder)
    return write_plots(folder, summary)


def script_main(problem: ProblemSpec, default_out: str | Path, description: str,
                argv: list[str] | None = None) -> int:
    """Parse ``--budget``, ``--out``, ``--seed`` and run: the ``main`` of an ``examples/`` script.

    Parameters
    ----------
    problem : ProblemSpec
        The co-design problem the script defines.
    default_out : str or Path
        Run folder when ``--out`` is not given.
    description : str
        The script's one-line description (its ``--help``).
    argv : list of str, optional
        Arguments (default: the command line).

    Returns
    -------
    int
        Exit status of :func:`run_daimyo`.
    """
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--budget", default="tiny", help="tiny (default), quick, paper or TOML")
    p.add_argument("--out", type=Path, default=Path(default_out))
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    return run_daimyo(args.budget, args.out, seed=args.seed, problem=problem)
