"""Bit-for-bit comparison of a repeated run with a recorded one.

Question: does a run repeat a recorded run bit for bit? Of a run folder ``B`` (a
repeat, possibly stopped early) and a recorded run folder ``A`` (e.g.
``results/paper/``), every design evaluation that both hold -- the same iteration
and index of the BO -- is compared: design variables, tuned gains, objectives,
success flag and failure message, bit for bit, and the baseline's evaluation in
``baseline.json`` but for its wall time. The cases of ``B`` that ``A`` does not hold
are counted (the repeat went further, or the two parted earlier).

Bit for bit is the right test: the control tuning's inner BO turns differences in
the last digits of a flight into other gain candidates, so two runs either repeat
each other exactly or part after a few designs. Where they part, the environments
recorded in both ``summary.json`` files (``environment``: library versions,
processor, commit) are compared, since a different NumPy, Numba or processor is the
usual reason (a killed repeat has no ``summary.json``; the script then prints this
machine's).

Run: ``python benchmarks/same_run.py A B [--json]``; exit status 0 when every common
case is equal, 1 when one differs or no case is common.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np


def cases(folder: Path) -> dict[tuple[int, int], dict[str, Any]]:
    """Every driver case of a run folder by ``(iteration, index)``."""
    from daimyo_mdao.drivers.records import recorded_cases

    out = {}
    for case, info in recorded_cases(folder / "cases.sql"):
        if not info.get("complete", True):
            continue                       # the run was stopped inside this evaluation
        out[(int(info["iteration"]), int(info["index"]))] = {
            "success": bool(case.success), "error": str(info.get("error", "")),
            "outputs": {k: np.asarray(case.outputs[k], dtype=float).ravel()
                        for k in case.outputs.keys()},
        }
    return out


def differences(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """Return what differs between two cases (empty: bit for bit the same)."""
    out = []
    if a["success"] != b["success"]:
        out.append(f"success {a['success']} / {b['success']}")
    if a["error"] != b["error"]:
        out.append("failure message")
    for key in sorted(set(a["outputs"]) | set(b["outputs"])):
        va, vb = a["outputs"].get(key), b["outputs"].get(key)
        if va is None or vb is None or va.shape != vb.shape:
            out.append(f"{key} missing or of another shape")
        elif not np.array_equal(va, vb, equal_nan=True):
            with np.errstate(all="ignore"):
                rel = np.abs(vb - va) / np.maximum(np.abs(va), 1e-300)
            rel = rel[np.isfinite(rel)]
            out.append(f"{key} (largest relative difference {rel.max():.1e})" if rel.size
                       else f"{key} (NaN in one of them)")
    return out


def _environment(folder: Path) -> dict[str, Any] | None:
    try:
        return json.loads((folder / "summary.json").read_text()).get("environment")
    except (OSError, ValueError):
        return None


def _baseline(folder: Path) -> dict[str, Any] | None:
    """``baseline.json`` without its wall time (None: not there)."""
    try:
        base = json.loads((folder / "baseline.json").read_text())
    except (OSError, ValueError):
        return None
    base.pop("time_s", None)
    return base


def compare(folder_a: Path, folder_b: Path) -> dict[str, Any]:
    """Case-by-case comparison of two run folders (see the module notes)."""
    from daimyo_mdao.environment import environment

    ca, cb = cases(folder_a), cases(folder_b)
    common = sorted(set(ca) & set(cb))
    diffs = {f"{it}/{ix}": d for it, ix in common if (d := differences(ca[(it, ix)],
                                                                      cb[(it, ix)]))}
    base_a, base_b = _baseline(folder_a), _baseline(folder_b)
    env_a, env_b = _environment(folder_a), _environment(folder_b)
    env_diff = {}
    if env_a and env_b:
        for key in ("python", "cpu", "simd"):
            if env_a.get(key) != env_b.get(key):
                env_diff[key] = [env_a.get(key), env_b.get(key)]
        pa, pb = env_a.get("packages", {}), env_b.get("packages", {})
        for name in sorted(set(pa) | set(pb)):
            if pa.get(name) != pb.get(name):
                env_diff[name] = [pa.get(name), pb.get(name)]
    return {
        "a": str(folder_a), "b": str(folder_b), "cases_a": len(ca), "cases_b": len(cb),
        "common": len(common), "equal": len(common) - len(diffs),
        "baseline_equal": (None if base_a is None or base_b is None else base_a == base_b),
        "first_difference": next(iter(diffs), None), "differences": diffs,
        "only_in_b": [f"{it}/{ix}" for it, ix in sorted(set(cb) - set(ca))],
        "environment_a": env_a, "environment_b": env_b, "environment_differences": env_diff,
        "this_machine": environment(),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path, help="the recorded run folder (e.g. results/paper)")
    ap.add_argument("b", type=Path, help="the repeat's run folder (may be a killed run)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    for folder in (args.a, args.b):
        if not (folder / "cases.sql").is_file():
            print(f"error: {folder} holds no cases.sql", file=sys.stderr)
            return 2
    res = compare(args.a, args.b)
    ok = (res["common"] > 0 and res["equal"] == res["common"]
          and res["baseline_equal"] is not False)
    if args.json:
        print(json.dumps(res))
        return 0 if ok else 1
    print(f"{res['b']}: {res['cases_b']} cases, {res['common']} also in {res['a']} "
          f"({res['cases_a']} cases); {res['equal']} of them bit for bit equal")
    if res["baseline_equal"] is not None:
        print(f"  the baseline's evaluation (baseline.json, but its wall time): "
              f"{'the same' if res['baseline_equal'] else 'DIFFERS'}")
    for key, what in list(res["differences"].items())[:10]:
        print(f"  case {key} (iteration/index) differs: {'; '.join(what)}")
    if len(res["differences"]) > 10:
        print(f"  ... and {len(res['differences']) - 10} more")
    if res["only_in_b"]:
        print(f"  {len(res['only_in_b'])} cases only in {res['b']} "
              f"(from {res['only_in_b'][0]})")
    if res["environment_differences"]:
        print("  environments differ: " + ", ".join(
            f"{k} {v[0]} / {v[1]}" for k, v in res["environment_differences"].items()))
    elif res["environment_a"] is None or res["environment_b"] is None:
        env = res["this_machine"]
        print("  (an environment is not recorded; this machine: "
              + ", ".join(f"{k} {v}" for k, v in env["packages"].items() if v) + ")")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
