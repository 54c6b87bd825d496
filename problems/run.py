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
    ``pareto`` (designs with variables, gains, mean, variance), ``baseline``,
    ``n_evaluations``, ``n_failed``, ``wall_time_s`` (DESIGN.md contract) plus
    ``hypervolume_history``, ``reality_gap``, ``budget``, ``seed``;
plots
    ``pareto``, ``planforms``, ``convergence``, ``reality_gap`` and
    ``flights_<design>`` (PNG and PDF).
"""

from __future__ import annotations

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
    preset_design,
)
from daimyo_mdao.drivers.resume import recorded_iterations
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.jsonio import write_json
from daimyo_mdao.pareto import hypervolume_history, pareto_indices, run_reference_point
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.problem_file import problem_to_dict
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
    if ok.any():
        # after each evaluation, with the driver's reference point (daimyo_mdao.pareto):
        # the same numbers as its progress lines and hypervolume_history (no constraints:
        # successful is feasible)
        initial = recorded_iterations(folder / CASES_FILE) == 0
        hv_hist = hypervolume_history(objs, ok, run_reference_point(objs, ok, initial))
    pareto = []
    for i in par:
        r = rows[i]
        entry = {"counter": r["counter"], "variables": r["design"], "gains": r["gains"],
                 "mean": r["mean"], "variance": r["variance"]}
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
        "evaluations": [{"counter": r["counter"], "success": r["success"], "mean": r["mean"],
                         "variance": r["variance"]} for r in rows],
    }
    return summary


def write_plots(folder: Path, summary: dict[str, Any]) -> list[Path]:
    """Pareto front, planforms and convergence plots of a run folder."""
    from daimyo_mdao.plots import plot_convergence, plot_pareto, plot_planforms

    folder = Path(folder)
    ev = summary["evaluations"]
    means = [e["mean"] if e["mean"] is not None else np.nan for e in ev]
    variances = [e["variance"] if e["variance"] is not None else np.nan for e in ev]
    success = [bool(e["success"]) for e in ev]
    counters = [e["counter"] for e in ev]
    pidx = [counters.index(p["counter"]) for p in summary["pareto"]]
    base = summary.get("baseline") or {}
    bl = (base["mean"], base["variance"]) if base.get("success") else None
    paths = []
    paths += plot_pareto(means, variances, success, pidx, bl, folder / "pareto.png")
    designs = {"baseline": preset_design("baseline")}
    for k, p in enumerate(summary["pareto"][:6]):
        designs[f"Pareto {k + 1}"] = p["variables"]
    lower = {n: DESIGN_VARIABLES[n].lower for n in DESIGN_VARIABLE_NAMES}
    upper = {n: DESIGN_VARIABLES[n].upper for n in DESIGN_VARIABLE_NAMES}
    paths += plot_planforms(designs, (lower, upper), folder / "planforms.png")
    hv = summary.get("hypervolume_history") or []
    if hv:
        best_mean = np.fmin.accumulate(np.where(np.isfinite(means), means, np.inf))
        best_var = np.fmin.accumulate(np.where(np.isfinite(variances), variances, np.inf))
        best = {"best mean": np.where(np.isfinite(best_mean), best_mean, np.nan),
                "best variance": np.where(np.isfinite(best_var), best_var, np.nan)}
        paths += plot_convergence(hv, best, folder / "convergence.png")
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
    baseline = evaluate_baseline(prob, folder, spec)
    _progress(f"outer BO: {budget.n_initial} initial designs + up to {budget.max_iterations} "
              f"iterations (budget {budget.name}, seed {seed})")
    prob.run_driver()  # every rank: the driver shares out the evaluations
    prob.cleanup()
    if mpi.is_root():  # rank 0 recorded every case; it alone writes and prints
        _finish_run(folder, prob, baseline, budget, seed, post, t0, spec.mission_names)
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
                missions: tuple[str, ...] = ()) -> None:
    """Write summary.json and the plots of a finished run (rank 0 only under MPI)."""
    summary = summarize(folder, wall_time_s=time.perf_counter() - t0)
    summary["missions"] = list(missions)
    summary["baseline"] = baseline
    summary["stop_reason"] = getattr(prob.driver, "stop_reason", "")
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
    """Rewrite ``summary.json``'s plots from a recorded run folder."""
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
