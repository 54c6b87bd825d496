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

Times are CPU seconds of this process (``time.process_time``), which a loaded
machine distorts less than wall time; wall times are printed as well. numpy is
limited to one thread.

Run: ``python benchmarks/emulator.py [--flights-per-mission 256] [--hf]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=16, help="samples per mission")
    ap.add_argument("--gain-sets", type=int, default=16, help="gain candidates flown at once")
    ap.add_argument("--baseline-flights", type=int, default=4,
                    help="flights of the per-flight loops (one per mission)")
    ap.add_argument("--hf", action="store_true", help="also the AVL surrogates (runs AVL)")
    args = ap.parse_args(argv)

    coeffs = LFCoefficients.from_paper("baseline")
    print("references: optimising the four missions with the paper's baseline coefficients ...")
    refs = [solve_mission(m, coeffs) for m in MISSIONS]
    airframe = Airframe.from_lf(coeffs)
    print(f"flights: {len(refs)} missions x {args.samples} samples x {args.gain_sets} gain sets, "
          f"default disturbances, 100 Hz, RK4 with {EmulatorSettings().substeps} substeps")
    measure("LF", LFAeroModel(coeffs), airframe, coeffs, refs, args.samples, args.gain_sets,
            args.baseline_flights)
    if args.hf:
        from daimyo_mdao.components.aero.analysis import aero_analysis
        from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel
        from daimyo_mdao.components.design import preset_design
        from daimyo_mdao.components.geometry.mass import geometry_and_mass

        design = preset_design("baseline")
        aero = aero_analysis(design)
        geo = geometry_and_mass(design)
        hf_coeffs = LFCoefficients.from_mapping(
            {**{n: float(geo[n]) for n in ("m", "I_xx", "I_yy", "I_zz", "lT_y")},
             **aero.lf_coefficients_mapping()})
        print("references of the AVL-based coefficients ...")
        hf_refs = [solve_mission(m, hf_coeffs) for m in MISSIONS]
        measure("HF", KrigingAeroModel(aero.surrogates), Airframe.from_geometry(geo), hf_coeffs,
                hf_refs, args.samples, args.gain_sets, args.baseline_flights,
                trim=trim_kwargs(aero))
    print(f"(paper gains for reference: {preset_gains('baseline')})")


if __name__ == "__main__":
    main()
