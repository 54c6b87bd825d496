"""Prop wash in the landing: the figures with and without it, and a low-kappa sensitivity.

Each design flies its landing deterministically (no disturbances, the given gains) in the
reality emulator, once with the paper's model (``prop_wash = false``) and once with the
prop wash (references, controller model and flown slipstream). Two more flights use the
prop-wash reference: the paper's vehicle and controller (no slipstream, ``kappa = K_muT =
0``) flying it, which is the comparison without prop wash where the paper's model plans
no landing at all, and the flown slipstream weakened to ``--low-kappa`` times the model's
(the low end of the kappa scatter). A second block does the same for the landing that
ends near hover (:func:`~daimyo_mdao.problems.prop_wash_study.hover_landing`), where the
paper's model has no elevon authority left. ``--end-speeds`` adds landings whose end
speed per axis is pinned near each given value (``hover_landing(s - 0.05, s + 0.05)``):
between the standard landing's 5 m/s and the hover-end landing. ``--aero lf`` flies the
low-fidelity model itself as the plant (no reality gap), ``--aero hf-model-force`` the
emulator with the model's aerodynamic force (AVL's moments: the force gap removed;
``--aero hf-model-chord``: only its chordwise component, AVL's normal force kept),
``--aero hf-stall`` the emulator whose chordwise force loses AVL's leading-edge suction
beyond stall (:class:`~daimyo_mdao.components.aero.stall.StalledAero`, the paper's
low-fidelity model unchanged). ``--stall`` switches the stall model on in both models
(:mod:`~daimyo_mdao.components.aero.stall`: suction below the stall in the low-fidelity
model, the emulator's lost beyond it; the landings may climb to 40 m).
Printed per run: RMS attitude error over the last second and over the landing [deg], time
on the elevon limits [s], final position error [m], end speed [m/s]; and per reference
the aerodynamic force gap between the two models
(:func:`~daimyo_mdao.problems.aero_gap.force_gap`). ``--sweep-figure FILE`` draws both
models' chordwise and normal force from 0 to 90 deg of angle of attack at 15 m/s for each
design (:func:`~daimyo_mdao.problems.aero_gap.force_sweep`) and prints them every 15 deg.

    python benchmarks/prop_wash.py [--designs baseline design1] [--gains tuned]
        [--low-kappa 0.5] [--no-hover] [--end-speeds 1 2 3]
        [--aero hf|lf|hf-model-force|hf-model-chord|hf-stall] [--stall]
        [--sweep-figure docs/figures/force_alpha.png]
        [--figure docs/figures/landing_prop_wash.png]
        [--hover-figure docs/figures/landing_hover_prop_wash.png] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

FIGURE = Path(__file__).resolve().parents[1] / "docs" / "figures" / "landing_prop_wash.png"


def _row(label: str, fig: Any, seconds: float) -> str:
    if fig is None:
        return f"  {label:<28} no reference (the trajectory block failed)"
    return (f"  {label:<28} {'yes' if fig.success else 'CRASH':>5} "
            f"{math.degrees(fig.rms_attitude_error_last):>10.2f} "
            f"{math.degrees(fig.rms_attitude_error):>9.2f} {fig.elevon_limit_time:>8.2f} "
            f"{fig.final_position_error:>8.2f} {fig.end_speed:>7.2f} {seconds:>6.1f}")


CASES = (("off", "prop wash off"), ("on", "prop wash on"),
         ("paper_vehicle", "off, prop-wash reference"), ("low_kappa", "on, flown kappa x {k}"))


def _case(design: dict, gains: dict, mission: Any, low_kappa: float, limit: float,
          aero: str, stall: bool = False) -> dict:
    from daimyo_mdao.problems.emulator_check import StageFailure
    from daimyo_mdao.problems.problem_spec import ProblemSpec
    from daimyo_mdao.problems.prop_wash_study import fly_landing, landing_figures

    problem = ProblemSpec.paper().replace(missions=(mission,)).with_stall(stall)
    out: dict[str, Any] = {}
    for key, _ in CASES:
        t0 = time.perf_counter()
        try:
            if key in ("off", "on"):
                models, res = fly_landing(design, gains, key == "on", problem, aero=aero)
            else:
                if out["on"]["models"] is None:
                    raise KeyError("no prop-wash reference")
                models, res = fly_landing(
                    design, gains, True, problem, models=out["on"]["models"], aero=aero,
                    kappa_scale=low_kappa if key == "low_kappa" else 1.0,
                    vehicle_prop_wash=key == "low_kappa")
            fig = landing_figures(models, res, limit)
        except (StageFailure, KeyError) as exc:
            out[key] = {"figures": None, "error": str(exc)[:200], "models": None,
                        "result": None, "seconds": time.perf_counter() - t0}
            continue
        out[key] = {"figures": fig, "models": models, "result": res,
                    "seconds": time.perf_counter() - t0}
    return out


def _gaps(case: dict, stall: bool = False) -> dict:
    """Return the aerodynamic force gap along each reference of a case (off and on)."""
    from daimyo_mdao.problems.aero_gap import force_gap

    out = {}
    for key in ("off", "on"):
        models = case[key]["models"]
        if models is None:
            continue
        gap = force_gap(models, stall=stall)
        out[key] = {"impulse": gap.impulse.tolist(), "delta_v": gap.delta_v.tolist(),
                    "impulse_below_20deg": gap.impulse_where(
                        np.abs(gap.alpha) < np.radians(20.0)).tolist(),
                    "fx_lf_start": float(gap.fx_lf[0]), "fx_hf_start": float(gap.fx_hf[0]),
                    "fx_lf_end": float(gap.fx_lf[-1]), "fx_hf_end": float(gap.fx_hf[-1])}
    return out


def _sweeps(names: list[str], path: Path, record: dict, stall: bool = False) -> None:
    """Print and plot both models' forces over the angle of attack for each design."""
    from daimyo_mdao.components.design import load_design
    from daimyo_mdao.problems.aero_gap import force_sweep, plot_force_sweep
    from daimyo_mdao.problems.budget import Budget
    from daimyo_mdao.problems.emulator_check import design_models
    from daimyo_mdao.problems.problem_spec import ProblemSpec

    sweeps = []
    for name in names:
        problem = ProblemSpec.paper().with_stall(stall)
        sw = force_sweep(design_models(load_design(name), Budget.quick(), 0,
                                       missions=["landing"], problem=problem))
        sweeps.append((name, sw))
        print(f"{name}: force at {sw.speed:g} m/s, chordwise (forward) and normal (-z) [N]: "
              "alpha, emulator x, model x, stall model's emulator x and model x, "
              "emulator -z, model -z")
        every = max(1, int(round(math.radians(15.0) / float(sw.alpha[1] - sw.alpha[0]))))
        for i in range(0, sw.alpha.size, every):
            print(f"  {math.degrees(sw.alpha[i]):5.1f} {sw.fx_hf[i]:8.2f} {sw.fx_lf[i]:8.2f} "
                  f"{sw.fx_stalled[i]:8.2f} {sw.fx_lf_stall[i]:8.2f} {-sw.fz_hf[i]:8.2f} "
                  f"{-sw.fz_lf[i]:8.2f}")
        record[f"{name}/force_sweep"] = {k: np.asarray(getattr(sw, k)).tolist() for k in (
            "alpha", "fx_lf", "fz_lf", "fx_hf", "fz_hf", "fx_stalled", "fx_lf_stall")}
    print(f"wrote {plot_force_sweep(sweeps, path)}")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark (see the module notes)."""
    from daimyo_mdao.problems.aero_gap import PLANTS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--designs", nargs="+", default=["baseline", "design1"])
    p.add_argument("--gains", default="tuned", help="tuned, paper or a JSON file")
    p.add_argument("--low-kappa", type=float, default=0.5,
                   help="flown slipstream over the model's in the sensitivity run")
    p.add_argument("--no-hover", action="store_true", help="skip the hover-end landing")
    p.add_argument("--end-speeds", type=float, nargs="*", default=[],
                   help="landings ending near these speeds per axis [m/s] (> 0.05)")
    p.add_argument("--aero", choices=PLANTS, default="hf",
                   help="flown plant: the reality emulator (hf), the low-fidelity model "
                        "itself (lf: no reality gap, elevon authority alone) or the "
                        "emulator with the model's aerodynamic force (hf-model-force: "
                        "AVL's moments, the force gap removed; hf-model-chord: only its "
                        "chordwise component) or the emulator whose chordwise force loses "
                        "its leading-edge suction beyond stall (hf-stall)")
    p.add_argument("--stall", action="store_true",
                   help="the stall model in both models (ProblemSpec.with_stall: suction "
                        "below the stall in the low-fidelity model, none beyond it in the "
                        "emulator; the landing may climb to 40 m)")
    p.add_argument("--sweep-figure", type=Path, default=None,
                   help="draw both models' forces over the angle of attack here")
    p.add_argument("--figure", type=Path, default=FIGURE)
    p.add_argument("--hover-figure", type=Path,
                   default=FIGURE.with_name("landing_hover_prop_wash.png"))
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    warnings.filterwarnings("ignore")

    from daimyo_mdao.components.constants import PAPER_LIMITS
    from daimyo_mdao.components.design import PRESETS, load_design, load_gains, preset_gains
    from daimyo_mdao.components.trajectory.missions import MISSIONS
    from daimyo_mdao.problems.prop_wash_study import hover_landing, plot_landings

    limit = PAPER_LIMITS.elevon
    missions = [("landing", MISSIONS["landing"])]
    if not args.no_hover:
        missions.append(("hover-end landing", hover_landing()))
    for v in args.end_speeds:
        if not v > 0.05:
            p.error("--end-speeds must be above 0.05 m/s")
        missions.append((f"landing ending at {v:g} m/s per axis",
                         hover_landing(v - 0.05, v + 0.05)))
    record: dict[str, Any] = {}
    if args.sweep_figure is not None:
        _sweeps(args.designs, args.sweep_figure, record, args.stall)
    plant = ("" if args.aero == "hf" else f", plant {args.aero}") + (
        ", stall model" if args.stall else "")
    print(f"landing without disturbances, gains {args.gains}; low kappa: flown slipstream x "
          f"{args.low_kappa}")
    print(f"  {'run':<28} {'flew':>5} {'att last1s':>10} {'att all':>9} {'on lim':>8} "
          f"{'pos err':>8} {'v end':>7} {'[s]':>6}")
    for name in args.designs:
        design = load_design(name)
        gains = (preset_gains(name if name in PRESETS else "baseline") if args.gains == "paper"
                 else load_gains(args.gains))
        for label, mission in missions:
            case = _case(design, gains, mission, args.low_kappa, limit, args.aero, args.stall)
            print(f"{name}, {label}:")
            for key, text in CASES:
                print(_row(text.format(k=args.low_kappa), case[key]["figures"],
                           case[key]["seconds"]))
            record[f"{name}/{label}"] = {
                k: (None if v["figures"] is None else v["figures"].to_dict()) for k, v in
                case.items()}
            gaps = _gaps(case, args.stall or args.aero == "hf-stall")
            record[f"{name}/{label}"]["force_gap"] = gaps
            for key, gap in gaps.items():
                print(f"  aero force gap, {key} reference: LF - emulator impulse "
                      f"x {gap['impulse'][0]:+.2f} z {gap['impulse'][2]:+.2f} N s "
                      f"(x below 20 deg of angle of attack {gap['impulse_below_20deg'][0]:+.2f}) "
                      f"(dv x {gap['delta_v'][0]:+.2f} z {gap['delta_v'][2]:+.2f} m/s); "
                      f"chordwise force LF / emulator at the start "
                      f"{gap['fx_lf_start']:+.2f} / {gap['fx_hf_start']:+.2f} N, at the end "
                      f"{gap['fx_lf_end']:+.2f} / {gap['fx_hf_end']:+.2f} N")
            if (name == args.designs[0] and label == "hover-end landing"
                    and args.hover_figure is not None):
                runs = [(text, case[k]["models"], case[k]["result"])
                        for k, text in (("on", "prop wash"),
                                        ("paper_vehicle", "paper's vehicle, same reference"))
                        if case[k]["result"] is not None]
                path = plot_landings(runs, args.hover_figure, limit,
                                     title=f"{name}: landing ending near hover, with and "
                                           f"without the slipstream (gains {args.gains}"
                                           f"{plant})")
                print(f"  wrote {path}")
            if name == args.designs[0] and label == "landing" and args.figure is not None:
                runs = [(f"prop wash {k}", case[k]["models"], case[k]["result"])
                        for k in ("off", "on") if case[k]["result"] is not None]
                path = plot_landings(runs, args.figure, limit,
                                     title=f"{name}: landing with and without prop wash "
                                           f"(no disturbances, gains {args.gains}{plant})")
                print(f"  wrote {path}")
    if args.json is not None:
        args.json.write_text(json.dumps(record, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
