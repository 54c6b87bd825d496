"""Two DAIMYO runs side by side: the fronts with and without prop wash, and their failures.

Question: does modelling the propellers' slipstream over the elevons (``--prop-wash
on``) change what the outer optimisation finds and how many designs fail? Run the same
budget and seed twice, then compare the two run folders::

    daimyo run --budget quick --out out_pw_off --prop-wash off
    daimyo run --budget quick --out out_pw_on --prop-wash on
    python benchmarks/prop_wash_runs.py out_pw_off out_pw_on \
        [--figure docs/figures/quick_fronts_prop_wash.png]

Printed per run: evaluations, failed evaluations, Pareto designs and how many dominate
that run's baseline, and the wall time (from each ``summary.json``; the two runs'
hypervolumes have their own reference points and are not compared).
The figure draws both runs' successful evaluations, their Pareto fronts as staircases
and their baselines (the baseline differs between the two: its vehicle and references
follow the switch).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

FIGURE = Path(__file__).resolve().parents[1] / "docs" / "figures" / "quick_fronts_prop_wash.png"


def load(folder: Path) -> dict[str, Any]:
    """Return a run folder's ``summary.json`` (refuses a folder without one)."""
    path = folder / "summary.json"
    if not path.is_file():
        raise SystemExit(f"error: {folder} holds no summary.json (a finished run's folder?)")
    return json.loads(path.read_text())


def describe(label: str, s: dict[str, Any]) -> str:
    """One line of counts for a run."""
    n_dom = sum(bool(p.get("dominates_baseline")) for p in s["pareto"])
    return (f"{label:<16} {s['n_evaluations']:>11d} {s['n_failed']:>7d} {len(s['pareto']):>7d} "
            f"{n_dom:>10d} {s['wall_time_s']:>8.0f}")


def plot(runs: list[tuple[str, dict[str, Any]]], path: Path) -> list[Path]:
    """Draw both runs' evaluations, fronts and baselines in one objective plane."""
    from daimyo_mdao.design_labels import DESIGN_PALETTE
    from daimyo_mdao.plot_style import OBJECTIVE_AXIS_LABELS, light_grid, new_figure, save_figure

    fig = new_figure(6.4, 4.6)
    ax = fig.add_subplot(1, 1, 1)
    for k, (label, s) in enumerate(runs):
        color = DESIGN_PALETTE[k % len(DESIGN_PALETTE)]
        ok = [e for e in s["evaluations"] if e["success"]]
        ax.scatter([e["mean"] for e in ok], [e["variance"] for e in ok], s=14, alpha=0.45,
                   color=color, label=f"{label}: {len(ok)} flew, {s['n_failed']} failed")
        front = sorted((p["mean"], p["variance"]) for p in s["pareto"])
        if front:
            xs, ys = np.array(front).T
            ax.step(xs, ys, where="post", color=color, lw=1.6,
                    label=f"{label}: Pareto front ({len(front)})")
            ax.scatter(xs, ys, s=36, color=color, edgecolor="k", zorder=3)
        b = s["baseline"]
        if b.get("success"):
            ax.scatter([b["mean"]], [b["variance"]], marker="*", s=160, color=color,
                       edgecolor="k", zorder=4, label=f"{label}: baseline")
    ax.set_xlabel(OBJECTIVE_AXIS_LABELS[0])
    ax.set_ylabel(OBJECTIVE_AXIS_LABELS[1])
    light_grid(ax)
    ax.legend(fontsize=7, loc="best")
    return save_figure(fig, path, formats=("png",))


def main(argv: list[str] | None = None) -> int:
    """Compare the two run folders (see the module notes)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("off", type=Path, help="run folder without prop wash")
    p.add_argument("on", type=Path, help="run folder with prop wash")
    p.add_argument("--figure", type=Path, default=FIGURE)
    args = p.parse_args(argv)
    runs = [("prop wash off", load(args.off)), ("prop wash on", load(args.on))]
    print(f"{'run':<16} {'evaluations':>11} {'failed':>7} {'Pareto':>7} {'dominate':>10} "
          f"{'wall [s]':>8}")
    for label, s in runs:
        print(describe(label, s))
    for label, s in runs:
        for d in s["pareto"]:
            print(f"  {label}: {d['label']} mean {d['mean']:.2f} N s, variance "
                  f"{d['variance']:.2f} N^2 s^2, dominates its baseline: "
                  f"{d.get('dominates_baseline')}")
        b = s["baseline"]
        print(f"  {label}: baseline mean {b['mean']:.2f}, variance {b['variance']:.2f}")
    if args.figure is not None:
        print("wrote", *plot(runs, args.figure))
    return 0


if __name__ == "__main__":
    sys.exit(main())
