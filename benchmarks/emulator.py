"""Speed of the vectorised reality emulator against a per-flight ``solve_ivp`` loop.

Question: how many flight-steps per second (one flight advanced by one 10 ms
control period, controller and integration included) does the vectorised
emulator reach on one core, and how does that compare with the obvious
implementation of the same model -- every flight on its own, the same
controller called once per period and ``scipy.integrate.solve_ivp`` (RK45)
across each period? Goals of the issue: >= 2e5 flight-steps/s and >= 100x the
``solve_ivp`` loop.

Both run the same closed loop (the same controller, the same disturbance
samples, the same aerodynamic model; the baseline is the test suite's
``SolveIVPEmulator``, ``tests/components/emulator_baselines.py``: the emulator
with ``integrate_period`` overridden by a per-flight ``solve_ivp`` with
``rtol = 1e-6``). The references are
the baseline design's four optimised missions with the paper's low-fidelity
coefficients (``flat_ocp``), so the low-fidelity runs need no AVL; ``--hf``
adds the AVL surrogates of the baseline (a few seconds of AVL first).

Times are CPU seconds of this process (``time.process_time``, all its threads),
which a loaded machine distorts less than wall time; wall times are printed as
well.

``--hf`` also measures the HF emulator the way a design evaluation flies it,
side by side with the previous path in the same run: the reference path sums the
kriging surrogates with NumPy's passes (``EmulatorSettings(kriging_kernel="numpy")``, what
every evaluation flew before the compiled kernel) and runs the controller's NumPy form
(``CascadedController(kernel="numpy")``), the new path the default compiled kernel
(:mod:`~daimyo_mdao.components.aero.kriging_kernel`) and the compiled controller loop
(:mod:`~daimyo_mdao.components.flight.controller_kernel`, the same commands bit for bit).
Both fly the same flights; the physics check flies 128 flights (4 missions x 8 samples x 4
gain sets) of the baseline and of the paper run's first Sobol design on both
paths and compares the thrust integral of every flight and the set of crashed
flights. ``--json`` prints one JSON object (``hf_steps_per_s``,
``reference_hf_steps_per_s``, ...) instead of the text.

Run: ``python benchmarks/emulator.py [--samples 16] [--gain-sets 16] [--hf] [--json]``
"""

from __future__ import annotations

import argparse
import json  # noqa: E402
import sys
import time
from pathlib import Path

import numpy as np  # noqa: E402

from daimyo_mdao.components.design import preset_gains  # noqa: E402
from daimyo_mdao.components.flight.controller import CascadedController, trim_kwargs  # noqa: E402
from daimyo_mdao.components.flight.disturbances import Disturbances  # noqa: E402
from daimyo_mdao.components.flight.emulator import Emulator  # noqa: E402
from daimyo_mdao.components.flight.emulator_types import Airframe, EmulatorSettings  # noqa: E402
from daimyo_mdao.components.flight.plant import LFAeroModel  # noqa: E402
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients  # noqa: E402
from daimyo_mdao.components.trajectory.missions import MISSION_NAMES as MISSIONS  # noqa: E402
from daimyo_mdao.components.trajectory.solve import solve_mission  # noqa: E402

# the solve_ivp baseline is the test suite's reference integrator (not library code)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "components"))
from emulator_baselines import SolveIVPEmulator  # noqa: E402

GAINS = np.array([2000.0, 40.0, 2000.0, 0.2, 1.0, 0.1])


def timed(fn):
    t0, w0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - t0, time.perf_counter() - w0


def measure(label, aero, airframe, coeffs, refs, n_samples, n_gains, n_baseline, trim=None):
    gains = np.repeat(GAINS[None], n_gains, axis=0) * np.linspace(0.8, 1.0, n_gains)[:, None]
    ctrl = CascadedController(coeffs, **(trim or {}))
    em = Emulator(aero, airframe, ctrl, Disturbances())
    em.fly(refs, gains[:1], 1)                                  # warm-up (imports, caches)
    res, cpu, wall = timed(lambda: em.fly(refs, gains, n_samples))
    n_flights = res.success.size
    rate = res.n_flight_steps / cpu
    print(f"[{label}] vectorised RK4: {n_flights} flights, {res.n_flight_steps} flight-steps "
          f"in {cpu:.2f} s CPU ({wall:.2f} s wall): {rate:,.0f} flight-steps/s, "
          f"{res.success.mean():.0%} flew")
    # per-flight loops of the same model on a few flights (one per mission, sample 0)
    one = Emulator(aero, airframe, ctrl, Disturbances())
    loop_steps, loop_cpu = 0, 0.0
    ivp = SolveIVPEmulator(aero, airframe, ctrl, Disturbances(), rtol=1e-6)
    ivp_steps, ivp_cpu = 0, 0.0
    for m in range(min(n_baseline, len(refs))):
        r, c, _ = timed(lambda: one.fly([refs[m]], gains[0], 1, mission_ids=[m]))
        loop_steps, loop_cpu = loop_steps + r.n_flight_steps, loop_cpu + c
        r2, c2, _ = timed(lambda: ivp.fly([refs[m]], gains[0], 1, mission_ids=[m]))
        ivp_steps, ivp_cpu = ivp_steps + r2.n_flight_steps, ivp_cpu + c2
        rel = abs(r2.thrust_integral[0, 0, 0] / r.thrust_integral[0, 0, 0] - 1.0)
        print(f"[{label}]   {refs[m].mission}: thrust integral RK4 vs solve_ivp differs by "
              f"{rel:.1e} (relative)")
    loop_rate = loop_steps / loop_cpu
    ivp_rate = ivp_steps / ivp_cpu
    print(f"[{label}] same emulator, one flight at a time: {loop_rate:,.0f} flight-steps/s")
    print(f"[{label}] per-flight solve_ivp loop: {ivp_rate:,.0f} flight-steps/s")
    print(f"[{label}] RATIO vectorised / solve_ivp loop = {rate / ivp_rate:,.0f}x "
          f"(goal >= 100x); vectorised / one-at-a-time = {rate / loop_rate:,.0f}x; "
          f"flight-steps/s goal 2e5: {'met' if rate >= 2e5 else 'not met'}")
    return rate, ivp_rate


def _hf_design(name):
    """AVL aero, geometry, AVL-based LF coefficients and references of a design."""
    from daimyo_mdao.components.aero.analysis import aero_analysis
    from daimyo_mdao.components.design import preset_design, sobol_designs
    from daimyo_mdao.components.geometry.mass import geometry_and_mass

    design = preset_design(name) if name == "baseline" else sobol_designs(1)[0]
    aero = aero_analysis(design)
    geo = geometry_and_mass(design)
    coeffs = LFCoefficients.from_mapping(
        {**{n: float(geo[n]) for n in ("m", "I_xx", "I_yy", "I_zz", "lT_y")},
         **aero.lf_coefficients_mapping()})
    refs = [solve_mission(m, coeffs) for m in MISSIONS]
    return aero, geo, coeffs, refs


def hf_comparison(n_samples, n_gain_sets):
    """HF emulator: the NumPy reference path against the compiled kernel (module notes)."""
    from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel

    paths = {"reference": EmulatorSettings(kriging_kernel="numpy"), "new": EmulatorSettings()}
    out = {"reference_path": "kriging sums and controller in NumPy passes",
           "new_path": "kriging sums and controller in compiled loops"}
    checks = []
    for name in ("baseline", "sobol0"):
        print(f"[HF] {name}: AVL surrogates and references ...")
        aero, geo, coeffs, refs = _hf_design(name)
        ctrls = {k: CascadedController(coeffs, kernel="numpy" if k == "reference" else "auto",
                                       **trim_kwargs(aero)) for k in paths}
        ems = {k: Emulator(KrigingAeroModel(aero.surrogates, kernel=v.kriging_kernel),
                           Airframe.from_geometry(geo), ctrls[k], Disturbances(), settings=v)
               for k, v in paths.items()}
        out["kernel_new"] = ems["new"].aero.kernel
        if name == "baseline":
            gains = (np.repeat(GAINS[None], n_gain_sets, axis=0)
                     * np.linspace(0.8, 1.0, n_gain_sets)[:, None])
            for key, em in ems.items():
                em.fly(refs, gains[:1], 1)                       # warm-up
                res, cpu, wall = timed(lambda em=em: em.fly(refs, gains, n_samples))
                rate = res.n_flight_steps / cpu
                out[f"{'reference_' if key == 'reference' else ''}hf_steps_per_s"] = rate
                print(f"[HF] {key} path: {res.success.size} flights, {res.n_flight_steps} "
                      f"flight-steps in {cpu:.2f} s CPU ({wall:.2f} s wall): "
                      f"{rate:,.0f} flight-steps per CPU second")
        gains4 = np.repeat(GAINS[None], 4, axis=0) * np.linspace(0.8, 1.0, 4)[:, None]
        ra, rb = (ems[k].fly(refs, gains4, 8) for k in ("reference", "new"))
        rel = np.abs(rb.thrust_integral / ra.thrust_integral - 1.0)
        same = bool(np.array_equal(ra.success, rb.success))
        checks.append({"design": name, "flights": int(ra.success.size),
                       "flew": int(ra.success.sum()),
                       "max_thrust_rel_diff": float(np.nanmax(rel)) if np.any(ra.success)
                       else 0.0, "same_crash_set": same})
        print(f"[HF] {name}: {ra.success.size} flights, {int(ra.success.sum())} flew; thrust "
              f"integral differs by at most {checks[-1]['max_thrust_rel_diff']:.1e} "
              f"(relative); same crashed flights: {same}")
    out["ratio"] = out["hf_steps_per_s"] / out["reference_hf_steps_per_s"]
    out["goal_hf_steps_per_s"] = 2e5
    out["physics"] = checks
    print(f"[HF] RATIO new / reference = {out['ratio']:.2f}x; flight-steps/s goal 2e5: "
          f"{'met' if out['hf_steps_per_s'] >= 2e5 else 'not met'}")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=16, help="samples per mission")
    ap.add_argument("--gain-sets", type=int, default=16, help="gain candidates flown at once")
    ap.add_argument("--baseline-flights", type=int, default=4,
                    help="flights of the per-flight loops (one per mission)")
    ap.add_argument("--hf", action="store_true", help="also the AVL surrogates (runs AVL)")
    ap.add_argument("--json", action="store_true",
                    help="print the HF comparison as one JSON object (with --hf)")
    args = ap.parse_args(argv)
    real_stdout = sys.stdout
    if args.json:
        sys.stdout = sys.stderr

    coeffs = LFCoefficients.from_paper("baseline")
    print("references: optimising the four missions with the paper's baseline coefficients ...")
    refs = [solve_mission(m, coeffs) for m in MISSIONS]
    airframe = Airframe.from_lf(coeffs)
    print(f"flights: {len(refs)} missions x {args.samples} samples x {args.gain_sets} gain sets, "
          f"default disturbances, 100 Hz, RK4 with {EmulatorSettings().substeps} substeps")
    measure("LF", LFAeroModel(coeffs), airframe, coeffs, refs, args.samples, args.gain_sets,
            args.baseline_flights)
    if args.hf:
        hf = hf_comparison(args.samples, args.gain_sets)
        if args.json:
            print(json.dumps(hf), file=real_stdout)
    print(f"(paper gains for reference: {preset_gains('baseline')})")


if __name__ == "__main__":
    main()
