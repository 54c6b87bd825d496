"""Report of a recorded run: the numbers ``results/paper/README.md`` quotes, from the run itself.

Reads a run folder (``run.json``, ``cases.sql``, ``summary.json``) and, optionally,
the progress log the run wrote to stderr, and prints Markdown (of a run that has not
finished, without ``summary.json``: the evaluations, failures, calibration and times its
recorder and log hold so far):

* evaluations, failures of the initial design and of the proposals after it, the
  stop reason and the wall time;
* the hypervolume history (every ``--every`` evaluations);
* the Pareto designs beside the run's baseline and the paper's baseline and design 1
  (``daimyo_mdao/data/paper_tables.json``): the 12 variables, span, area, aspect
  ratio, mass, the six tuned gains, mean and variance of the thrust integral;
* the calibration of the failure classifier on the run's own proposals: the
  probability of success it predicted when each design was proposed (recorded by the
  driver in the case's ``hyper.p_success``) against the outcome, by bins, and the
  Brier score;
* with ``--log``: the mean time of a successful and of a failed design evaluation
  (the driver's ``ok in X s`` / ``FAILED (...) in X s`` progress lines), the last
  elapsed time it printed, and where the wall time went: the initial design, the
  BO's planning (``planned in X s``: rank 0 plans while the other ranks wait), the
  iterations' evaluations (an iteration lasts as long as its slowest design) and the
  rank time spent waiting for the slowest design of an iteration.

    python benchmarks/run_report.py /work/runs/paper --log /work/runs/paper.log
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

# "... in 25.21 s on rank 0 | ..." under MPI, "... in 25.21 s | ..." serially
_LINE = re.compile(r"it (\d+) #(\d+): (ok|FAILED).* in ([\d.]+) s(?: on rank (\d+))? \|")
_PLANNED = re.compile(r"it (\d+): .*planned in ([\d.]+) s")
_ELAPSED = re.compile(r"elapsed (\d+):(\d\d):(\d\d)")


def proposals(folder: Path) -> list[dict[str, Any]]:
    """Driver records of a run: iteration, index, success and the recorded p_success."""
    from daimyo_mdao.drivers.records import recorded_cases

    rows = []
    for case, info in recorded_cases(folder / "cases.sql"):
        p = (info.get("hyper") or {}).get("p_success")
        idx = int(info["index"])
        rows.append({"iteration": int(info["iteration"]), "index": idx,
                     "success": bool(case.success), "mode": info["mode"],
                     "error": str(info.get("error", "")),
                     "p_success": None if p is None or idx >= len(p) else float(p[idx])})
    return rows


def stages(rows: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Failed evaluations by stage (aero, trajectory, tuning, flight, ...), DoE and after."""
    from failures import _stage

    out: dict[str, dict[str, int]] = {"initial design": {}, "proposals": {}}
    for r in rows:
        if r["success"]:
            continue
        part = out["initial design" if r["iteration"] == 0 else "proposals"]
        key = _stage(r["error"].split(": ", 1)[-1]) if r["error"] else "other"
        part[key] = part.get(key, 0) + 1
    return out


def calibration(rows: list[dict[str, Any]],
                edges: tuple[float, ...] = (0.0, 0.5, 0.7, 0.9, 1.0001)) -> dict[str, Any]:
    """Predicted probability of success against the observed rate, and the Brier score."""
    pairs = [(r["p_success"], r["success"]) for r in rows
             if r["iteration"] > 0 and r["p_success"] is not None]
    if not pairs:
        return {"n": 0}
    p = np.array([a for a, _ in pairs])
    y = np.array([b for _, b in pairs], dtype=float)
    bins = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (p >= lo) & (p < hi)
        if sel.any():
            bins.append({"range": [lo, min(hi, 1.0)], "n": int(sel.sum()),
                         "predicted": float(p[sel].mean()), "observed": float(y[sel].mean())})
    return {"n": int(p.size), "brier": float(np.mean((p - y) ** 2)),
            "brier_constant": float(np.mean((y.mean() - y) ** 2)), "bins": bins}


def log_times(log: Path) -> dict[str, Any]:
    """Return the evaluation times of the designs, and where the wall time went.

    Returns
    -------
    dict
        ``n_ok``, ``n_failed``, ``elapsed_s`` (the last elapsed time printed),
        ``mean_ok_s``, ``mean_failed_s``, ``failed_over_ok``, and the breakdown:
        ``n_ranks``, ``initial_elapsed_s`` (elapsed time at the initial design's last
        design), ``planning_s`` (sum of the iterations' planning), ``iterations_s``
        (sum over the iterations of their slowest design) and ``waiting_rank_s``
        (rank seconds of the iterations spent waiting for their slowest design).
    """
    ok, failed, elapsed = [], [], None
    per_iteration: dict[int, list[float]] = {}
    ranks: set[int] = set()
    planning, initial_elapsed = 0.0, None
    for line in log.read_text(encoding="utf-8", errors="replace").splitlines():
        if not line.startswith("[DaimyoBO]"):
            continue
        m = _LINE.search(line)
        e = _ELAPSED.search(line)
        if e:
            elapsed = 3600 * int(e.group(1)) + 60 * int(e.group(2)) + int(e.group(3))
        if m:
            seconds = float(m.group(4))
            (ok if m.group(3) == "ok" else failed).append(seconds)
            ranks.add(int(m.group(5) or 0))
            if int(m.group(1)) == 0:
                initial_elapsed = elapsed
            else:
                per_iteration.setdefault(int(m.group(1)), []).append(seconds)
        p = _PLANNED.search(line)
        if p:
            planning += float(p.group(2))
    n_ranks = max(len(ranks), 1)
    out: dict[str, Any] = {"n_ok": len(ok), "n_failed": len(failed), "elapsed_s": elapsed,
                           "n_ranks": n_ranks, "initial_elapsed_s": initial_elapsed,
                           "planning_s": planning,
                           "iterations_s": sum(max(v) for v in per_iteration.values()),
                           "waiting_rank_s": sum(n_ranks * max(v) - sum(v)
                                                 for v in per_iteration.values()
                                                 if len(v) <= n_ranks)}
    if ok:
        out["mean_ok_s"] = float(np.mean(ok))
    if failed:
        out["mean_failed_s"] = float(np.mean(failed))
    if ok and failed:
        out["failed_over_ok"] = out["mean_failed_s"] / out["mean_ok_s"]
    return out


def _geometry(design: dict[str, float]) -> dict[str, float]:
    from daimyo_mdao.components.geometry.mass import geometry_and_mass

    geo = geometry_and_mass(design)
    return {k: float(np.ravel(geo[k])[0]) for k in ("b", "S", "AR", "m")}


def design_table(summary: dict[str, Any]) -> str:
    """Markdown table of the Pareto designs, the run's baseline and the paper's designs."""
    from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, GAIN_NAMES
    from daimyo_mdao.resources import paper_tables

    paper = paper_tables()["variables"]
    cols = [*DESIGN_VARIABLE_NAMES, "b", "S", "AR", "m", *GAIN_NAMES, "mean", "variance"]
    rows = []
    for name in ("baseline", "design1"):
        d = dict(paper[name])
        if d.get("AR") is None and d.get("b") and d.get("S"):
            d["AR"] = d["b"] ** 2 / d["S"]          # the table prints span and area only
        rows.append([f"paper {name}", *[d.get(c) for c in cols[:-2]], None, None])
    base = summary.get("baseline") or {}
    if base.get("variables"):
        g = _geometry(base["variables"])
        rows.append(["this run: baseline", *[base["variables"][c] for c in DESIGN_VARIABLE_NAMES],
                     g["b"], g["S"], g["AR"], g["m"],
                     *[(base.get("gains") or {}).get(c) for c in GAIN_NAMES],
                     base.get("mean"), base.get("variance")])
    for p in summary.get("pareto", []):
        g = _geometry(p["variables"])
        rows.append([f"this run: {p['label']}", *[p["variables"][c] for c in DESIGN_VARIABLE_NAMES],
                     g["b"], g["S"], g["AR"], g["m"],
                     *[(p.get("gains") or {}).get(c) for c in GAIN_NAMES],
                     p.get("mean"), p.get("variance")])

    def fmt(v: Any) -> str:
        if v is None or (isinstance(v, float) and not np.isfinite(v)):
            return "-"
        return f"{v:.4g}" if isinstance(v, (int, float)) else str(v)

    # transposed: one column per design keeps the 26 quantities readable
    out = ["| quantity | " + " | ".join(r[0] for r in rows) + " |",
           "|---|" + "---|" * len(rows)]
    for k, c in enumerate(cols):
        out.append(f"| {c} | " + " | ".join(fmt(r[k + 1]) for r in rows) + " |")
    return "\n".join(out)


def report(folder: Path, log: Path | None, every: int) -> str:
    """Return the Markdown report of a run folder."""
    rows = proposals(folder)
    path = folder / "summary.json"
    if path.exists():
        summary = json.loads(path.read_text(encoding="utf-8"))
        head = (f"- evaluations: {summary['n_evaluations']} ({summary['n_failed']} failed); "
                f"stop: {summary.get('stop_reason')}; wall time "
                f"{summary.get('wall_time_s', 0):.0f} s")
    else:  # a run still going, or killed: what its recorder holds
        summary = None
        head = (f"- evaluations: {len(rows)} ({sum(1 for r in rows if not r['success'])} "
                f"failed); no summary.json: the run has not finished (recorder only)")
    n_init = sum(1 for r in rows if r["iteration"] == 0)
    after = [r for r in rows if r["iteration"] > 0]
    lines = [head,
             f"- initial design: {n_init} designs, "
             f"{sum(1 for r in rows if r['iteration'] == 0 and not r['success'])} failed",
             f"- proposals after it: {len(after)}, {sum(1 for r in after if not r['success'])} "
             f"failed ({100 * np.mean([not r['success'] for r in after]) if after else 0:.0f} %)"]
    env = (summary or {}).get("environment")
    if env:
        code = env.get("daimyo_mdao") or {}
        lines.append(
            f"- environment: commit {code.get('commit') or 'unknown'}"
            f"{' (modified)' if code.get('modified') else ''}, {env.get('processes')} "
            f"process(es), {env.get('cpu')} ({', '.join(env.get('simd') or []) or 'no AVX'}), "
            f"Python {env.get('python')}, " + ", ".join(
                f"{k} {v}" for k, v in (env.get("packages") or {}).items() if v))
    for part, counts in stages(rows).items():
        if counts:
            lines.append(f"- failed {part} by stage: " + ", ".join(
                f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1])))
    if log is not None and log.exists():
        t = log_times(log)
        lines.append(f"- mean evaluation time: successful {t.get('mean_ok_s', float('nan')):.1f} s "
                     f"({t['n_ok']}), failed {t.get('mean_failed_s', float('nan')):.1f} s "
                     f"({t['n_failed']}); failed / successful = "
                     f"{t.get('failed_over_ok', float('nan')):.2f}; last elapsed "
                     f"{t['elapsed_s']} s")
        lines.append(f"- where the wall time went ({t['n_ranks']} rank(s)): initial design "
                     f"until {t['initial_elapsed_s']} s elapsed; the iterations' planning "
                     f"{t['planning_s']:.0f} s (the other ranks wait); their evaluations "
                     f"{t['iterations_s']:.0f} s (each iteration as long as its slowest "
                     f"design), while the ranks waited {t['waiting_rank_s']:.0f} rank s "
                     "for the slowest design of their iteration")
    cal = calibration(rows)
    lines += ["", "Classifier calibration (proposals after the initial design):", ""]
    if cal["n"]:
        lines += [f"Brier score {cal['brier']:.3f} over {cal['n']} proposals (a constant "
                  f"prediction at the observed rate: {cal['brier_constant']:.3f})", "",
                  "| predicted p(success) | proposals | mean predicted | observed |",
                  "|---|---|---|---|"]
        lines += [f"| {b['range'][0]:.1f}-{b['range'][1]:.1f} | {b['n']} | {b['predicted']:.2f} "
                  f"| {b['observed']:.2f} |" for b in cal["bins"]]
    else:
        lines.append("no proposal with a recorded probability of success")
    if summary is None:
        return "\n".join(lines)
    hv = summary.get("hypervolume_history") or []
    lines += ["", "Hypervolume (reference point "
              f"{summary.get('hypervolume_reference_point')}):", "",
              "| evaluations | hypervolume |", "|---|---|"]
    marks = sorted(set(list(range(every, len(hv) + 1, every)) + ([len(hv)] if hv else [])))
    lines += [f"| {k} | {hv[k - 1]:.4g} |" for k in marks]
    lines += ["", design_table(summary)]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", type=Path, help="run folder")
    p.add_argument("--log", type=Path, default=None, help="the run's progress log (stderr)")
    p.add_argument("--every", type=int, default=25, help="hypervolume rows every N evaluations")
    args = p.parse_args(argv)
    print(report(args.folder, args.log, args.every))
    return 0


if __name__ == "__main__":
    sys.exit(main())
