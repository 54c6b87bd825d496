"""``daimyo trajectory``: boundary-condition pre-problem and flat B-spline OCP per mission."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from daimyo_mdao.cli.common import (
    BUDGET_METAVAR,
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
from daimyo_mdao.errors import BadInputError

#: Choices of ``--mission``.

#: Columns of ``DIR/<mission>.csv`` (DESIGN.md "Trajectory files").
CSV_COLUMNS = (
    "t", "x", "y", "z", "psi", "phi", "theta", "vx", "vy", "vz",
    "omega_x", "omega_y", "omega_z", "T1", "T2", "delta1", "delta2",
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = add_subcommand(
        sub, "trajectory",
        summary="optimal reference trajectories (pre-problem + flat B-spline OCP) per mission",
        description="Solve the boundary-condition pre-problem and the flatness-based B-spline "
                    "trajectory optimisation of each mission with the low-fidelity model: "
                    "the geometry and aero blocks give its coefficients, or "
                    "--lf-coefficients replaces them (e.g. the paper's own).",
        examples=("daimyo trajectory --design baseline --mission all --save refs/ "
                  "--plot refs.png",
                  "daimyo trajectory --lf-coefficients lf.json --mission cruise --json"),
        failure="a mission's trajectory is infeasible")
    add_design_option(p)
    add_problem_option(p)
    add_json_option(p)
    p.add_argument("--mission", default="all", metavar="NAME|all",
                   help="mission to solve: one of the problem's (the paper's: cruise, turn, "
                        "takeoff, landing) or all (default)")
    p.add_argument("--budget", default="paper", metavar=BUDGET_METAVAR,
                   help="settings of the aero block and the reference grid (default paper)")
    p.add_argument("--seed", type=int, default=0, help="seed of the aero DoE (default 0)")
    p.add_argument("--save", metavar="DIR", default=None,
                   help="write DIR/<mission>.csv (t, state, inputs; SI, rad)")
    p.add_argument("--plot", metavar="FILE", default=None,
                   help="write a figure (position, attitude, rates, inputs with limits)")
    p.add_argument("--lf-coefficients", metavar="FILE", default=None,
                   help="JSON object with m I_xx I_yy I_zz lT_y K_L K_D K_phi K_theta K_psi "
                        "(SI) replacing the geometry and aero blocks")
    p.set_defaults(run=run)


def load_lf_coefficients(path: str | Path):
    """Read and validate a ``--lf-coefficients`` file.

    Parameters
    ----------
    path : str or Path
        JSON object with the ten coefficients (SI).

    Returns
    -------
    LFCoefficients
        The coefficients.

    Raises
    ------
    BadInputError
        Unreadable, not JSON, not an object, missing, unknown or non-physical values.
    """
    from daimyo_mdao.components.trajectory.lf_model import LFCoefficients

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise BadInputError(
            f"cannot read low-fidelity coefficient file {str(p)!r}: {exc.strerror}"
        ) from None
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BadInputError(
            f"low-fidelity coefficient file {str(p)!r} is not valid JSON: {exc.msg}"
        ) from None
    if not isinstance(obj, dict):
        raise BadInputError(f"low-fidelity coefficient file {str(p)!r} must hold a JSON object")
    return LFCoefficients.from_mapping(obj)


def _check_plot_path(path: str) -> Path:
    p = Path(path)
    if p.exists() and p.is_dir():
        raise BadInputError(f"--plot {path!r} is a folder; give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise BadInputError(f"--plot folder {str(parent)!r} is not a folder")
    return p


def mission_record(ref) -> dict[str, Any]:
    """JSON record of one reference trajectory (DESIGN.md ``trajectory`` keys)."""
    xi0, xi1 = ref.xi[0], ref.xi[-1]
    return {
        "T": ref.T,
        "p_in": xi0[0:3], "p_out": xi1[0:3],
        "q_in": xi0[3:6], "q_out": xi1[3:6],
        "v_in": xi0[6:9], "v_out": xi1[6:9],
        "omega_in": xi0[9:12], "omega_out": xi1[9:12],
        "thrust_integral": ref.thrust_integral,
        "objective": ref.objective,
        "feasible": bool(ref.feasible),
        "solve_time_s": ref.solve_time_s,
    }


def write_csv(ref, path: Path) -> None:
    """Write one reference trajectory as ``CSV_COLUMNS`` (one row per node)."""
    data = np.column_stack([ref.t, ref.xi, ref.u])
    np.savetxt(path, data, delimiter=",", header=",".join(CSV_COLUMNS), comments="",
               fmt="%.10g")


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    from daimyo_mdao.components.design import load_design
    from daimyo_mdao.components.trajectory.solve import solve_mission_full
    from daimyo_mdao.problems.evaluation import Evaluator

    # validate everything before any work or any file is written
    problem = problem_of(args)
    if args.mission != "all" and args.mission not in problem.mission_names:
        sys.stderr.write(f"error: argument --mission: invalid choice: {args.mission!r} "
                         f"(choose from {', '.join(problem.mission_names)}, all)\n")
        raise SystemExit(2)
    names = problem.mission_names if args.mission == "all" else (args.mission,)
    problem = problem.with_missions(names)
    if args.lf_coefficients is not None:
        coeffs = load_lf_coefficients(args.lf_coefficients)
        source = f"file {args.lf_coefficients}"
    else:
        design = load_design(args.design, variables=problem.variable_map)
        budget = budget_of(args.budget, problem)
        source = f"design {args.design} (geometry and AVL aero blocks, budget {budget.name})"
    plot_path = _check_plot_path(args.plot) if args.plot is not None else None
    out_dir = writable_dir(args.save) if args.save is not None else None  # last: creates it

    progress(f"trajectory: {', '.join(names)} of {source} ...")
    if args.lf_coefficients is not None:
        refs = [solve_mission_full(m, coeffs, raise_on_failure=False,
                                   limits=problem.limits).reference for m in problem.missions]
    else:
        ev = Evaluator(problem, budget, args.seed, through="trajectory").evaluate(design)
        if not ev.success:
            progress(f"trajectory: {ev.stage} failed: {ev.error}")
            if args.json:
                print_json({"missions": {}, "stage": ev.stage, "error": ev.error})
            return 1
        refs, coeffs = ev.references, ev.coefficients
    for r in refs:
        progress(f"trajectory: {r.mission}: T = {r.T:.3f} s, thrust integral "
                 f"{r.thrust_integral:.3f} N s, {'feasible' if r.feasible else 'INFEASIBLE'}, "
                 f"{r.solve_time_s:.2f} s")
    if out_dir is not None:
        for r in refs:
            write_csv(r, out_dir / f"{r.mission}.csv")
        progress(f"trajectory: wrote {len(refs)} CSV file(s) to {out_dir}")
    if plot_path is not None:
        from daimyo_mdao.problems.figures import plot_references

        written = plot_references(refs, plot_path, problem.limits)
        progress(f"trajectory: wrote {written}")
    record = {"missions": {r.mission: mission_record(r) for r in refs},
              "lf_coefficients": coeffs.to_dict()}
    if args.json:
        print_json(record)
    else:
        print(f"reference trajectories ({source})")
        hdr = f"  {'mission':<8} {'T [s]':>7} {'speed in/out [m/s]':>19} " \
              f"{'thrust int. [N s]':>17} {'objective':>10} {'feasible':>8} {'time [s]':>8}"
        print(hdr)
        for r in refs:
            sp = f"{np.linalg.norm(r.xi[0, 6:9]):.2f}/{np.linalg.norm(r.xi[-1, 6:9]):.2f}"
            print(f"  {r.mission:<8} {r.T:>7.3f} {sp:>19} {r.thrust_integral:>17.3f} "
                  f"{r.objective:>10.3e} {str(bool(r.feasible)):>8} {r.solve_time_s:>8.2f}")
    return 0 if all(r.feasible for r in refs) else 1
