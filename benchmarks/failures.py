"""The failure taxonomy: why designs fail, over a set of designs, at a budget's settings.

Each design goes through the assembled DAIMYO problem's model exactly as the outer BO
evaluates it (``run_model``: geometry, AVL aero, trajectories, tuning, flights, UP). A
design fails in one stage: ``aero`` (e.g. it cannot be trimmed within the elevon
range), ``trajectory``, ``tuning`` (no gain candidate flew every sample of every
mission) or ``flight`` (the tuned gains crash in the run's own samples). For the last
two the script flies the failing gains again with the trajectories recorded and
describes every failed flight (:func:`~daimyo_mdao.components.flight.failures.explain_failures`):
mission, criterion, time, airspeed, angle of attack, saturation, DoE box. For a tuning
failure that is the gain candidate with the fewest failed flights.

    python benchmarks/failures.py --set presets              # baseline and design 1
    python benchmarks/failures.py --set doe --count 127      # the paper run's Sobol DoE
    python benchmarks/failures.py --from-run out/            # the failed designs of a run
    python benchmarks/failures.py --from-run out/ --first-success [--every 4]
    [--budget paper|quick|FILE] [--jobs 2] [--json FILE]

``--first-success`` takes the run's *successful* designs instead (every ``--every``-th)
and tunes each with the whole tuning budget (``TuningSettings.give_up_after_initial``
off), printing the index of the first gain candidate that flew every sample of every
mission: the evidence for ending a tuning whose initial design all failed.

It prints one line per design, the static-margin split of failures and successes, and
the taxonomy table (counts by stage, mission and criterion, with the share of crashes
outside the surrogates' DoE box and with saturated elevons or propellers).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
import warnings
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

STAGES = ("aero", "trajectory", "tuning", "flight", "up")


def _designs(args: argparse.Namespace) -> list[tuple[str, dict[str, float]]]:
    from daimyo_mdao.components.design import preset_design, sobol_designs

    if args.from_run is None and args.set == "presets":
        return [(n, preset_design(n)) for n in ("baseline", "design1")]
    if args.from_run is None and args.set == "doe":
        # the outer DaimyoBODriver's scrambled Sobol sequence for this seed
        return [(f"sobol{k}", d) for k, d in enumerate(sobol_designs(args.count, args.seed))]
    from daimyo_mdao.problems.run import read_cases

    rows = read_cases(Path(args.from_run) / "cases.sql")
    if getattr(args, "first_success", False):
        ok = [r for r in rows if r["success"]][::max(1, int(args.every))]
        return [(f"case{r['counter']}", r["design"]) for r in ok]
    return [(f"case{r['counter']}", r["design"]) for r in rows if not r["success"]]


def _whole_tuning_budget() -> None:
    """Tune with the whole budget in this process (no giving up after the initial design)."""
    import dataclasses

    from daimyo_mdao.problems import evaluation

    if getattr(evaluation.tuning_settings, "_whole_budget", False):
        return
    original = evaluation.tuning_settings

    def whole(*args: Any, **kwargs: Any) -> Any:
        return dataclasses.replace(original(*args, **kwargs), give_up_after_initial=False)

    whole._whole_budget = True  # type: ignore[attr-defined]
    evaluation.tuning_settings = whole


def _stage(message: str) -> str:
    for stage, keys in (("aero", ("aero",)), ("trajectory", ("bc_", "ocp_")),
                        ("tuning", ("tuning",)), ("flight", ("flight",)), ("up", ("up",))):
        if any(message.startswith(k) or f"'{k}" in message or f" {k}" in message[:40]
               for k in keys):
            return stage
    return "other"


def _component_inputs(comp) -> dict[str, np.ndarray]:
    return {n: np.array(comp._inputs[n], copy=True) for n in comp._inputs.keys()}


def _explain(comp, gains: np.ndarray, n_samples: int) -> tuple[list[dict], int]:
    """Fly gain sets ``(G, 6)`` of an EmulatorComp again, recorded; explain the best one."""
    from daimyo_mdao.components.flight.failures import explain_failures

    inputs = _component_inputs(comp)
    em = comp.emulator(inputs)
    refs = comp._references(inputs)
    res = em.fly(refs, np.atleast_2d(gains), n_samples, comp.options["seed"], record=True,
                 mission_ids=comp.options["mission_ids"])
    n_fail = (~res.success).sum(axis=(0, 1))
    best = int(np.argmin(n_fail))
    surr = em.aero.surrogates if hasattr(em.aero, "surrogates") else None
    b, c = (surr.b, surr.c) if surr is not None else (1.0, 0.3)
    fails = [f for f in explain_failures(res, comp.options["missions"], b, c)
             if f.gain_set == best]
    return [f.to_dict() for f in fails], int(n_fail[best])


def evaluate(item: tuple[str, dict[str, float]], budget_spec: str, seed: int,
             first_success: bool = False) -> dict[str, Any]:
    """Evaluate one design; return its outcome and failure taxonomy.

    With ``first_success`` the tuning spends its whole budget and the result holds
    ``first_success`` (index of the first candidate that flew everything, None if none),
    ``n_candidates`` and ``n_initial`` (the tuning's initial design).
    """
    import openmdao.api as om

    from daimyo_mdao.problems.budget import Budget
    from daimyo_mdao.problems.daimyo_tailsitter import build_problem, set_design

    name, design = item
    warnings.simplefilter("ignore")
    if first_success:
        _whole_tuning_budget()
    budget = Budget.named(budget_spec)
    key = (budget_spec, first_success)
    prob = _PROBLEMS.get(key)
    if prob is None:
        prob = _PROBLEMS[key] = build_problem(budget, seed=seed, verbose=False)
        prob.setup()
        prob.final_setup()
    set_design(prob, design)
    t0 = time.perf_counter()
    out: dict[str, Any] = {"name": name, "design": design}
    try:
        prob.run_model()
        out.update(stage="ok", message="")
    except om.AnalysisError as exc:
        msg = str(exc)
        out.update(stage=_stage(msg), message=msg[:300])
    out["seconds"] = time.perf_counter() - t0
    model = prob.model
    try:
        if out["stage"] == "aero":  # the AVL result there is an earlier design's
            raise AttributeError
        out["static_margin"] = float(model.aero.avl.last_result.details["static_margin"])
        out["delta_star"] = float(np.degrees(model.aero.avl.last_result.delta_star))
    except AttributeError:
        out["static_margin"] = out["delta_star"] = None
    out["failures"], out["failed_flights"] = [], 0
    if first_success:
        ev = model.tuning.inner_problem.driver.evaluated
        ok = np.flatnonzero(np.asarray(ev.success, bool)) if ev is not None else []
        out["first_success"] = int(ok[0]) if len(ok) else None
        out["n_candidates"] = 0 if ev is None else len(ev)
        out["n_initial"] = int(budget.tuning_initial)
        return out
    if out["stage"] == "tuning":
        inner = model.tuning.inner_problem
        ev = inner.driver.evaluated
        comp = inner.model.fcp.flights
        out["failures"], out["failed_flights"] = _explain(
            comp, np.asarray(ev.X), budget.tuning_samples)
    elif out["stage"] in ("flight", "up"):
        comp = model.flight
        out["failures"], out["failed_flights"] = _explain(
            comp, np.asarray(prob.get_val("tuning.gains"))[None], budget.n_samples)
    return out


_PROBLEMS: dict[tuple[str, bool], Any] = {}


def _worker(args):
    return evaluate(*args)


def first_success_report(results: list[dict[str, Any]]) -> str:
    """Where the tuning of each successful design found its first flyable gain set."""
    firsts = [r["first_success"] for r in results if r.get("first_success") is not None]
    n0 = max((r["n_initial"] for r in results), default=0)
    counts = Counter(firsts)
    lines = [f"{len(results)} successful designs of the run; first candidate that flew "
             f"everything (index, 0-based; initial design: 0-{n0 - 1}):"]
    lines += [f"  {k:>3}: {counts[k]} designs" for k in sorted(counts)]
    never = sum(1 for r in results if r.get("first_success") is None)
    late = sum(1 for f in firsts if f >= n0)
    lines.append(f"  after the initial design: {late}; never (failed here): {never}")
    return "\n".join(lines)


def report(results: list[dict[str, Any]]) -> str:
    """Return the taxonomy table of a list of :func:`evaluate` results."""
    lines = []
    n = len(results)
    by_stage = Counter(r["stage"] for r in results)
    lines.append(f"{n} designs: " + ", ".join(f"{by_stage.get(s, 0)} {s}"
                                              for s in ("ok", *STAGES, "other")
                                              if by_stage.get(s, 0)))
    sm = [(r["static_margin"], r["stage"] == "ok") for r in results
          if r.get("static_margin") is not None]
    if sm:
        arr = np.array(sm, dtype=float)
        for label, sel in (("static margin < 0 (unstable)", arr[:, 0] < 0),
                           ("static margin >= 0", arr[:, 0] >= 0)):
            k = int(sel.sum())
            if k:
                lines.append(f"  {label}: {k} designs, {int(arr[sel, 1].sum())} flew")
    fl = [f for r in results for f in r["failures"]]
    if fl:
        lines.append(f"failed flights of the failing gains ({len(fl)} flights, "
                     f"{sum(1 for r in results if r['failures'])} designs):")
        lines.append(f"  {'mission':<8} {'criterion':<28} {'n':>4} {'t med [s]':>9} "
                     f"{'V med':>6} {'alpha med':>9} {'elev sat':>8} {'thr sat':>7} "
                     f"{'out of box':>10}")
        groups: dict[tuple[str, str], list[dict]] = {}
        for f in fl:
            groups.setdefault((f["mission"], f["criterion"]), []).append(f)
        for (m, c), fs in sorted(groups.items(), key=lambda kv: -len(kv[1])):
            def med(key, fs=fs):
                return float(np.nanmedian([x[key] for x in fs]))

            lines.append(
                f"  {m:<8} {c:<28} {len(fs):>4} {med('time'):>9.2f} {med('airspeed'):>6.1f} "
                f"{med('alpha'):>9.1f} {np.mean([x['elevon_limited'] > 0.5 for x in fs]):>8.0%} "
                f"{np.mean([x['thrust_limited'] > 0.5 for x in fs]):>7.0%} "
                f"{np.mean([not x['in_doe_box'] for x in fs]):>10.0%}")
    aero = Counter(r["message"].split(":")[1].strip()[:60] for r in results
                   if r["stage"] == "aero" and ":" in r["message"])
    for msg, k in aero.most_common(3):
        lines.append(f"  aero failures: {k} x {msg} ...")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = p.add_mutually_exclusive_group()
    src.add_argument("--set", choices=("presets", "doe"), default="presets")
    src.add_argument("--from-run", metavar="DIR", help="the failed designs of a recorded run")
    p.add_argument("--count", type=int, default=127, help="Sobol designs with --set doe")
    p.add_argument("--budget", default="paper", help="budget whose settings are used")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=1, help="processes (one AVL worker each)")
    p.add_argument("--json", metavar="FILE", help="write every design's result as JSON")
    p.add_argument("--first-success", action="store_true",
                   help="with --from-run: the successful designs, tuned with the whole "
                        "budget; print where the first flyable gain set was found")
    p.add_argument("--every", type=int, default=1,
                   help="with --first-success: every N-th successful design")
    args = p.parse_args(argv)
    if args.first_success and args.from_run is None:
        p.error("--first-success needs --from-run")
    items = _designs(args)
    t0 = time.perf_counter()
    work = [(it, args.budget, args.seed, args.first_success) for it in items]
    results = []
    if args.jobs > 1:
        with mp.get_context("spawn").Pool(args.jobs) as pool:
            for r in pool.imap(_worker, work):
                results.append(r)
                _line(r)
    else:
        for w in work:
            results.append(evaluate(*w))
            _line(results[-1])
    table = first_success_report(results) if args.first_success else report(results)
    print(f"\n{table}\n({time.perf_counter() - t0:.0f} s, budget {args.budget}, "
          f"{args.jobs} process(es))")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    return 0


def _line(r: dict[str, Any]) -> None:
    sm = r.get("static_margin")
    sm_txt = "   -  " if sm is None else f"{100 * sm:6.1f}"
    ds = r.get("delta_star")
    ds_txt = "   -  " if ds is None else f"{ds:6.1f}"
    if "first_success" in r:
        print(f"{r['name']:<10} {r['stage']:<10} {r['seconds']:6.1f} s  first flyable "
              f"candidate {r['first_success']} of {r['n_candidates']}", flush=True)
        return
    crit = Counter(f["criterion"] for f in r["failures"]).most_common(2)
    print(f"{r['name']:<10} {r['stage']:<10} SM {sm_txt} % trim {ds_txt} deg "
          f"{r['seconds']:6.1f} s  {r['failed_flights']:3d} failed flights "
          f"{', '.join(f'{k} {c}' for c, k in crit)}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
