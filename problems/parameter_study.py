"""Parameter study: a DOE sweep of one or two design variables through the whole inner loop.

An ``om.DOEDriver`` runs the complete design evaluation of
``problems/daimyo_tailsitter.py``
(:func:`~daimyo_mdao.problems.daimyo_tailsitter.add_design_blocks`: geometry,
AVL aero, the four missions' pre-problems and flat OCPs, the gain tuning in
the reality emulator, the Monte Carlo flights and the uncertainty
propagation) at the cases of a design of experiments over one or two design
variables, the other ten held at the baseline design's values (or another
design's). Each case is recorded with the swept variables, the two CDP
objectives ``thrust_mean`` and ``thrust_variance``, the tuned gains and the
success flag: a case whose trajectory, tuning or propagation fails is
recorded as failed (``success = 0``) with the error in its message.

Designs of experiments
----------------------
``fullfact``
    Full factorial: ``levels`` evenly spaced values from the lower to the
    upper end of each variable's range (both ends included),
    ``levels ** n_vars`` cases (OpenMDAO's ``FullFactorialGenerator``).
``lhs``
    Latin hypercube: ``levels`` cases; each variable's range is cut into
    ``levels`` equal strata and every stratum holds exactly one case, at a
    random position within it (SciPy's ``qmc.LatinHypercube`` seeded with
    ``seed``, passed to the DOE driver as a case list; no global random
    state is touched).

The range of a variable is the paper's bounds unless narrowed (``ranges``).

Outputs of :func:`run`: ``run.json``, ``cases.sql`` (the recorder),
``study.json`` (the variables, their ranges and levels, and per case the
swept values, success, objectives, gains and error) and the plot
``parameter_study`` (PNG and PDF): mean and variance of the summed thrust
integral against the swept variable (one variable) or as coloured maps over
the two variables, failed cases marked with red crosses and the baseline
value(s) with dashed lines.

Run: ``python problems/parameter_study.py --var y_tip --levels 5`` or
``daimyo study --var y_tip --levels 5``; ``openmdao n2
problems/parameter_study.py`` shows the model.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import openmdao.api as om
from scipy.stats import qmc

from daimyo_mdao.components.design import (
    DESIGN_VARIABLE_NAMES,
    DESIGN_VARIABLES,
    GAIN_NAMES,
)
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.plots import new_figure, save_figure
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.evaluation import OBJECTIVES, DesignEvaluationGroup
from daimyo_mdao.problems.problem_file import problem_to_dict
from daimyo_mdao.problems.problem_spec import ProblemSpec, problem_for
from daimyo_mdao.problems.study_tools import progress, write_json

#: Name stored in ``run.json``.
PROBLEM_NAME = "parameter_study"
#: Designs of experiments.
METHODS: tuple[str, ...] = ("fullfact", "lhs")
#: Summary file of a study.
STUDY_FILE = "study.json"
#: Plot of a study.
PLOT_NAME = "parameter_study"


class ProgressDOEDriver(om.DOEDriver):
    """``om.DOEDriver`` that records failed cases as failed and reports progress on stderr.

    OpenMDAO 3.45's ``DOEDriver`` catches a case's ``AnalysisError`` and keeps
    ``success = 0`` and the traceback in its own metadata, but the base
    driver's recorder metadata no longer reads it, so every case would be
    recorded with ``success = 1``; this driver passes the case's success and
    message to the recorder. After each case it writes one line: cases done of
    planned, failures, elapsed time and an estimate of what remains.

    Parameters
    ----------
    generator : DOEGenerator, optional
        The case generator.
    n_cases : int or None
        Number of cases the generator yields (for the progress line).
    **kwargs : dict
        Options of ``om.DOEDriver``.
    """

    def __init__(self, generator: om.DOEGenerator | None = None, n_cases: int | None = None,
                 **kwargs: Any) -> None:
        super().__init__(generator, **kwargs)
        self.n_cases = n_cases
        self.n_failed = 0
        self._t0: float | None = None

    def run(self) -> bool:
        """Run every case (see ``om.DOEDriver.run``)."""
        self.n_failed = 0
        self._t0 = time.perf_counter()
        return super().run()

    def _get_recorder_metadata(self, case_name: str) -> dict[str, Any]:
        meta = super()._get_recorder_metadata(case_name)
        case_meta = getattr(self, "_metadata", None) or {}
        meta["success"] = int(case_meta.get("success", 1))
        meta["msg"] = str(case_meta.get("msg", ""))
        return meta

    def _run_case(self, case):
        t_case = time.perf_counter()
        super()._run_case(case)
        ok = bool(getattr(self, "_metadata", {}).get("success", 0))
        self.n_failed += not ok
        done = self.iter_count + 1
        elapsed = time.perf_counter() - (self._t0 or t_case)
        values = ", ".join(f"{name}={float(np.asarray(v).ravel()[0]):.4g}" for name, v in case)
        line = (f"case {done}/{self.n_cases or '?'} ({values}): "
                f"{'ok' if ok else 'FAILED'} in {time.perf_counter() - t_case:.1f} s; "
                f"{self.n_failed} failed; elapsed {elapsed:.0f} s")
        if self.n_cases:
            line += f", about {elapsed / done * (self.n_cases - done):.0f} s left"
        progress("study", line)


def check_study(var: str, levels: int, var2: str | None = None, method: str = "fullfact",
                ranges: Mapping[str, tuple[float, float]] | None = None,
                problem: ProblemSpec | None = None) -> dict[str, tuple[float, float]]:
    """Validate a study's arguments; return the range of each swept variable.

    Parameters
    ----------
    var, var2 : str
        Design variable names (``var2`` optional, different from ``var``).
    levels : int
        Levels per variable (at least 2).
    method : {"fullfact", "lhs"}
        Design of experiments.
    ranges : mapping, optional
        Name -> ``(lower, upper)`` within the problem's bounds (m, deg, -).
    problem : ProblemSpec, optional
        Whose bounds (default: the paper's); a fixed variable cannot be swept.

    Returns
    -------
    dict
        Name -> ``(lower, upper)`` for the swept variables, in sweep order.

    Raises
    ------
    BadInputError
        Unknown or repeated variable, fewer than two levels, unknown method, a
        range outside the bounds or with lower >= upper, a range for a
        variable that is not swept.
    """
    problem = ProblemSpec.paper() if problem is None else problem
    variables = problem.variable_map
    names = [var] if var2 is None else [var, var2]
    for n in names:
        if not isinstance(n, str) or n not in variables:
            raise BadInputError(f"unknown design variable {n!r}; choose one of "
                                f"{', '.join(DESIGN_VARIABLE_NAMES)}")
        if n in problem.fixed_values:
            raise BadInputError(f"{n} is fixed by the problem file; it cannot be swept")
    if var2 is not None and var2 == var:
        raise BadInputError(f"--var2 must differ from --var (both are {var!r})")
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 2:
        raise BadInputError(f"levels must be an integer >= 2, got {levels!r}")
    if method not in METHODS:
        raise BadInputError(f"unknown method {method!r}; choose {' or '.join(METHODS)}")
    ranges = dict(ranges or {})
    extra = sorted(set(ranges) - set(names))
    if extra:
        raise BadInputError(f"a range is given for {', '.join(extra)}, which is not swept")
    out = {}
    for n in names:
        spec = variables[n]
        lo, hi = ranges.get(n, (spec.lower, spec.upper))
        lo, hi = float(lo), float(hi)
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
            raise BadInputError(f"range of {n} must be finite with lower < upper, got "
                                f"[{lo:g}, {hi:g}]")
        tol = 1e-12 * max(1.0, abs(spec.lower), abs(spec.upper))
        if lo < spec.lower - tol or hi > spec.upper + tol:
            raise BadInputError(f"range of {n} [{lo:g}, {hi:g}] leaves the bounds "
                                f"[{spec.lower:g}, {spec.upper:g}] {spec.units or ''}".rstrip())
        out[n] = (lo, hi)
    return out


def study_cases(ranges: Mapping[str, tuple[float, float]], levels: int,
                method: str = "fullfact", seed: int = 0) -> np.ndarray:
    """Return the cases a study runs, ``(n_cases, n_vars)`` in model units (m, deg, -).

    ``fullfact``: the first variable varies fastest (OpenMDAO's order).
    ``lhs``: one case per stratum of every variable, seeded.
    """
    names = list(ranges)
    lo = np.array([ranges[n][0] for n in names])
    hi = np.array([ranges[n][1] for n in names])
    if method == "fullfact":
        grids = [np.linspace(a, b, levels) for a, b in zip(lo, hi)]
        mesh = np.meshgrid(*grids, indexing="ij")
        return np.stack([m.ravel(order="F") for m in mesh], axis=1)
    sampler = qmc.LatinHypercube(d=len(names), rng=np.random.default_rng(seed))
    return lo + sampler.random(levels) * (hi - lo)


def build_problem(
    var: str = "y_tip",
    levels: int = 3,
    budget: Budget | None = None,
    seed: int = 0,
    *,
    var2: str | None = None,
    method: str = "fullfact",
    ranges: Mapping[str, tuple[float, float]] | None = None,
    base_design: Mapping[str, float] | None = None,
    missions: Sequence[str] | None = None,
    disturbances: Disturbances | None = None,
    problem: ProblemSpec | None = None,
) -> om.Problem:
    """Assemble the parameter study: the whole inner loop under an ``om.DOEDriver``.

    Parameters
    ----------
    var : str
        Swept design variable.
    levels : int
        Levels per variable (``fullfact``) or cases (``lhs``), at least 2.
    budget : Budget, optional
        Inner-loop budget (samples, tuning, aero DoE, nodes; default
        :meth:`Budget.quick`); the outer-BO fields are unused.
    seed : int
        Seed of the inner BO, the common random numbers and the LHS.
    var2 : str, optional
        Second swept variable.
    method : {"fullfact", "lhs"}
        Design of experiments.
    ranges : mapping, optional
        Name -> ``(lower, upper)`` of a swept variable (default: the paper's bounds).
    base_design : mapping, optional
        Values of the other variables (default: the baseline design).
    missions : sequence of str, optional
        Missions flown (default: the problem's).
    disturbances : Disturbances, optional
        Emulator stochasticity (default: the problem's).
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's tail-sitter).

    Returns
    -------
    om.Problem
        Not set up; its driver is a :class:`ProgressDOEDriver` recording the
        swept variables, ``thrust_mean``, ``thrust_variance``,
        ``tuning.gains`` and ``tuning.fcp_mean``.
    """
    problem = problem_for(problem, missions)
    budget = problem.budget if budget is None else budget
    rng = check_study(var, levels, var2, method, ranges, problem)
    base = problem.with_design(problem.baseline_design if base_design is None
                               else base_design)
    problem.validate_design(base)
    cases = study_cases(rng, int(levels), method, seed)
    spec = problem.variable_map
    model = DesignEvaluationGroup(problem=problem, budget=budget, seed=seed, aero="hf",
                                  disturbances=disturbances)
    prob = om.Problem(model, reports=False, name=PROBLEM_NAME)
    for n in DESIGN_VARIABLE_NAMES:
        model.set_input_defaults(n, val=float(base[n]), units=spec[n].units)
    for n, (lo, hi) in rng.items():
        model.add_design_var(n, lower=lo, upper=hi, units=spec[n].units)
    if method == "fullfact":
        generator: om.DOEGenerator = om.FullFactorialGenerator(levels=int(levels))
    else:
        generator = om.ListGenerator([[(n, np.array([c[i]])) for i, n in enumerate(rng)]
                                      for c in cases])
    prob.driver = ProgressDOEDriver(generator, n_cases=len(cases))
    opts = prob.driver.recording_options
    opts["includes"] = list(OBJECTIVES) + ["tuning.gains", "tuning.fcp_mean"]
    opts["record_desvars"] = True
    return prob


def read_study_cases(path: Path, names: Sequence[str]) -> list[dict[str, Any]]:
    """Every recorded case of a study: swept values, success, objectives, gains, error.

    Parameters
    ----------
    path : Path
        The study's ``cases.sql``.
    names : sequence of str
        Swept variables.

    Returns
    -------
    list of dict
        ``counter``, ``values`` (name -> value, m/deg/-), ``success``,
        ``mean``, ``variance`` (NaN where failed), ``gains`` (None where
        failed) and ``error`` (last line of the failure message, None on success).
    """
    reader = om.CaseReader(str(path))
    rows = []
    for cid in reader.list_cases("driver", recurse=False, out_stream=None):
        case = reader.get_case(cid)
        ok = bool(case.success)
        row: dict[str, Any] = {"counter": int(case.counter), "success": ok}
        row["values"] = {n: float(np.asarray(case.get_val(n, units=DESIGN_VARIABLES[n].units))
                                  .ravel()[0]) for n in names}
        for key, name in zip(("mean", "variance"), OBJECTIVES):
            row[key] = float(np.asarray(case.get_val(name)).ravel()[0]) if ok else float("nan")
        row["gains"] = ({n: float(v) for n, v in zip(GAIN_NAMES, np.asarray(
            case.get_val("tuning.gains")).ravel())} if ok else None)
        msg = (case.msg or "").strip()
        row["error"] = None if ok else (msg.splitlines()[-1] if msg else "failed")
        rows.append(row)
    return rows


def plot_study(rows: list[dict[str, Any]], names: Sequence[str], path: Path,
               baseline: Mapping[str, float] | None = None,
               ranges: Mapping[str, tuple[float, float]] | None = None) -> list[Path]:
    """Mean and variance of the summed thrust integral over the swept variable(s).

    One variable: two panels, objective against the variable, the successful
    cases joined, failed cases as red crosses along the bottom of the panel. Two
    variables: two coloured maps (scatter), failed cases as red crosses.
    The baseline value of each variable is a dashed line.
    """
    names = list(names)
    fig = new_figure(10.0, 4.2)
    axes = fig.subplots(1, 2)
    ok = np.array([r["success"] for r in rows], dtype=bool)
    x = np.array([[r["values"][n] for n in names] for r in rows], dtype=float).reshape(-1,
                                                                                     len(names))
    units = {n: DESIGN_VARIABLES[n].units or "-" for n in names}
    for ax, key, label in ((axes[0], "mean", "mean [N s]"),
                           (axes[1], "variance", "variance [(N s)$^2$]")):
        y = np.array([r[key] for r in rows], dtype=float)
        if len(names) == 1:
            order = np.argsort(x[:, 0])
            xs, ys, oks = x[order, 0], y[order], ok[order]
            if np.any(oks):
                ax.plot(xs[oks], ys[oks], "o-", color="tab:blue", label="flies")
            if np.any(~oks):  # on a strip along the bottom of the axes: no value exists
                ax.plot(xs[~oks], np.full(int(np.sum(~oks)), 0.03), "x", color="tab:red",
                        ms=9, mew=2, ls="none", label="failed",
                        transform=ax.get_xaxis_transform())
            if not np.any(oks):
                ax.set_yticks([])
                ax.text(0.5, 0.5, "no case flew", transform=ax.transAxes, ha="center")
            ax.set_xlabel(f"{names[0]} [{units[names[0]]}]")
            ax.set_ylabel(label)
            if baseline is not None:
                ax.axvline(baseline[names[0]], color="tab:green", ls="--", label="baseline")
        else:
            if np.any(ok):
                sc = ax.scatter(x[ok, 0], x[ok, 1], c=np.array(
                    [r[key] for r in rows], dtype=float)[ok], cmap="viridis", s=60)
                fig.colorbar(sc, ax=ax, label=label)
            if np.any(~ok):
                ax.plot(x[~ok, 0], x[~ok, 1], "x", color="tab:red", ms=9, mew=2, ls="none",
                        label="failed")
            if baseline is not None:
                ax.axvline(baseline[names[0]], color="tab:green", ls="--", label="baseline")
                ax.axhline(baseline[names[1]], color="tab:green", ls="--")
            ax.set_xlabel(f"{names[0]} [{units[names[0]]}]")
            ax.set_ylabel(f"{names[1]} [{units[names[1]]}]")
            ax.set_title(label, fontsize=10)
            if ranges is not None:
                ax.set_xlim(*_padded(ranges[names[0]]))
                ax.set_ylim(*_padded(ranges[names[1]]))
        ax.grid(True, lw=0.3)
        handles, _ = ax.get_legend_handles_labels()
        if handles:
            ax.legend(fontsize=8, loc="best")
    fig.suptitle(f"Parameter study of {' and '.join(names)}: {int(ok.sum())} of {len(rows)} "
                 "cases fly", fontsize=11)
    return save_figure(fig, path)


def _padded(r: tuple[float, float]) -> tuple[float, float]:
    pad = 0.05 * (r[1] - r[0])
    return r[0] - pad, r[1] + pad


def run(
    var: str,
    levels: int,
    budget: str | Path | Budget = "quick",
    out: str | Path | None = None,
    seed: int = 0,
    *,
    var2: str | None = None,
    method: str = "fullfact",
    ranges: Mapping[str, tuple[float, float]] | None = None,
    missions: Sequence[str] | None = None,
    problem: ProblemSpec | None = None,
) -> int:
    """Run a parameter study into a folder (``cases.sql``, ``study.json``, the plot).

    Parameters
    ----------
    var, levels, var2, method, ranges, missions, problem
        See :func:`build_problem`.
    budget : str, Path or Budget
        ``quick``, ``paper``, ``tiny``, a TOML file or a budget.
    out : str or Path, optional
        Output folder (default ``out/study-<var>[-<var2>]``); refused when it
        already holds a run.
    seed : int
        Seed.

    Returns
    -------
    int
        0 on success (failed cases are results, not errors).
    """
    from daimyo_mdao.runfolder import CASES_FILE, check_run_folder, prepare_run_folder

    budget = budget if isinstance(budget, Budget) else Budget.named(budget)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise BadInputError(f"seed must be a non-negative integer, got {seed!r}")
    spec = problem_for(problem, missions)
    rng = check_study(var, levels, var2, method, ranges, spec)
    missions = spec.mission_names
    folder = Path(out) if out is not None else default_out(var, var2)
    meta = {"problem": PROBLEM_NAME, "budget": budget.to_dict(), "seed": seed,
            "variables": list(rng), "levels": int(levels), "method": method,
            "ranges": {n: list(r) for n, r in rng.items()}, "missions": list(missions)}
    if problem is not None and problem != ProblemSpec.paper():
        meta["problem_file"] = problem_to_dict(problem)
    check_run_folder(folder, meta, resume=False)  # refused before the setup; no write
    t0 = time.perf_counter()
    prob = build_problem(var, levels, budget, seed, var2=var2, method=method, ranges=rng,
                         problem=spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", om.OpenMDAOWarning)
        prob.setup()
        prob.final_setup()  # `openmdao n2` stops here, before anything is written
    prepare_run_folder(folder, meta, resume=False)
    prob.driver.add_recorder(om.SqliteRecorder(str(folder / CASES_FILE)))
    progress("study", f"{method} sweep of {' x '.join(rng)}: {prob.driver.n_cases} cases "
                      f"(budget {budget.name}, seed {seed})")
    prob.run_driver()
    prob.cleanup()
    rows = read_study_cases(folder / CASES_FILE, list(rng))
    base = spec.baseline_design
    summary = {
        **meta, "baseline": {n: base[n] for n in rng},
        "levels_of": {n: sorted({r["values"][n] for r in rows}) for n in rng},
        "n_cases": len(rows), "n_failed": int(sum(not r["success"] for r in rows)),
        "wall_time_s": time.perf_counter() - t0, "cases": rows,
    }
    write_json(folder / STUDY_FILE, summary)
    plot_study(rows, list(rng), folder / PLOT_NAME, base, rng)
    progress("study", f"done: {len(rows)} cases ({summary['n_failed']} failed) in "
                      f"{summary['wall_time_s']:.0f} s; results in {folder}/")
    return 0


def default_out(var: str, var2: str | None = None) -> Path:
    """Default output folder of a study: ``out/study-<var>[-<var2>]``."""
    return Path("out") / ("study-" + var + ("" if var2 is None else f"-{var2}"))


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line arguments of the script (as ``daimyo study``)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--var", default="y_tip", help="swept design variable (default y_tip)")
    p.add_argument("--var2", default=None, help="second swept design variable")
    p.add_argument("--levels", type=int, default=3, help="levels per variable (default 3)")
    p.add_argument("--method", choices=METHODS, default="fullfact", help="design of experiments")
    p.add_argument("--budget", default="quick", help="quick, paper, tiny or a TOML file")
    p.add_argument("--out", type=Path, default=None, help="output folder")
    p.add_argument("--seed", type=int, default=0, help="seed")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run a study (``python problems/parameter_study.py --var y_tip --levels 5``)."""
    args = parse_args(argv)
    return run(args.var, args.levels, args.budget, args.out, args.seed, var2=args.var2,
               method=args.method)


if __name__ == "__main__":
    sys.exit(main())
