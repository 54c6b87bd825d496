"""Causes of failed designs that were not physics, each fixed and tested (issue 17).

Designs are the paper budget's own Sobol DoE (seed 0), the sequence the outer BO
evaluates first; the taxonomy of ``benchmarks/failures.py`` found these causes.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

from daimyo_mdao.components.aero.analysis import aero_analysis
from daimyo_mdao.components.aero.options import AeroOptions
from daimyo_mdao.components.constants import DELTA_MAX
from daimyo_mdao.components.design import sobol_designs
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.flight.emulator import Emulator
from daimyo_mdao.components.flight.emulator_types import CRASH_REASONS, Airframe
from daimyo_mdao.components.flight.failures import (
    explain_failures,
    failure_counts,
    format_failures,
)
from daimyo_mdao.components.geometry.comp import GeometryMassComp

FAST = AeroOptions(n_doe=20, cl_grid=(0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8))


def sobol_design(k: int) -> dict[str, float]:
    """Design ``k`` of the outer BO's scrambled Sobol DoE, seed 0 (DaimyoBODriver._sobol)."""
    return sobol_designs(k + 1)[k]


def test_a_wing_that_cannot_trim_within_the_elevon_range_fails_in_the_aero_block():
    # Sobol design 9: statically unstable (static margin -27 %), its trim needs 7 deg of
    # elevon at C_L = 0 and 4.5 deg more per 0.1 of C_L; its maximum C_L / C_D point needed
    # 21 deg, beyond the 15 deg the elevons have. It used to go through trajectories and a
    # 36-candidate tuning before failing there; now it fails in seconds, and says why.
    design = sobol_design(9)
    with pytest.raises(om.AnalysisError, match="cannot be trimmed within"):
        aero_analysis(design, FAST)
    # the limit is the cause: with (unphysical) 60 deg elevons it has an operating point
    res = aero_analysis(design, AeroOptions(n_doe=20, max_trim_deflection=math.radians(60)))
    assert abs(res.delta_star) > math.radians(15.0)


def test_polar_points_avl_cannot_trim_are_left_out_not_the_design():
    # Sobol design 19: AVL's trim does not converge at C_L = 0.7 (it did fail the design:
    # "AVL trim at CL=0.7 did not converge"); its operating point lies well below
    design = sobol_design(19)
    res = aero_analysis(design, FAST)
    assert res.polar["cl"].max() < 0.7 - 1e-6
    assert 0.0 < res.C_L_star < res.polar["cl"].max()
    assert abs(res.delta_star) <= math.radians(15.0)


def test_the_architecture_flies_the_physical_mass_model():
    # the paper's inertias are one foam half wing without chordwise extent and without the
    # 1 kg of avionics and propulsion; the reality emulator flies the real vehicle
    assert GeometryMassComp().options["mass_model"] == "physical"
    from daimyo_mdao.problems.budget import Budget
    from daimyo_mdao.problems.daimyo_tailsitter import build_problem

    prob = build_problem(Budget.tiny(), verbose=False)
    prob.setup()
    assert prob.model.geometry.options["mass_model"] == "physical"


class _TumbleController:
    """Full nose-up elevon and no thrust: an (intentionally) lost vehicle."""

    def reset(self, gains, ref):
        return {}

    def command(self, meas, ref, ref_next, gains, state):
        n = meas.p.shape[1]
        return np.tile(np.array([[0.0], [0.0], [-DELTA_MAX], [-DELTA_MAX]]), (1, n))


def test_the_taxonomy_describes_each_failed_flight(baseline_aero_lf):
    aero, refs = baseline_aero_lf
    air = Airframe(m=2.4, inertia=np.diag([0.11, 0.028, 0.14]), lT_y=0.35)
    em = Emulator(aero, air, _TumbleController(), Disturbances.none())
    res = em.fly(refs, np.ones(6), record=True)
    fails = explain_failures(res, [r.mission for r in refs], b=1.0, c=0.315)
    assert len(fails) == int((~res.success).sum()) > 0
    for f in fails:
        m = [r.mission for r in refs].index(f.mission)
        assert f.criterion == CRASH_REASONS[int(res.crash_reason[m, f.sample, f.gain_set])]
        assert f.time == pytest.approx(res.crash_time[m, f.sample, f.gain_set])
        # on the limits from the first command on (sample 0 holds the reference's input)
        assert f.thrust_limited >= 1.0 - 1.5 / (f.time / 0.01 + 1)
        assert f.elevon_limited >= 1.0 - 1.5 / (f.time / 0.01 + 1)
        assert math.isfinite(f.airspeed) and math.isfinite(f.alpha)
    table = format_failures(fails)
    assert table.count("\n") == len(fails)
    assert sum(sum(v.values()) for v in failure_counts(fails).values()) == len(fails)


@pytest.fixture(scope="module")
def baseline_aero_lf():
    from daimyo_mdao.components.design import preset_design
    from daimyo_mdao.components.flight.plant import LFAeroModel
    from daimyo_mdao.components.geometry.mass import geometry_and_mass
    from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
    from daimyo_mdao.components.trajectory.solve import solve_mission_full

    design = preset_design("baseline")
    geom = geometry_and_mass(design)
    res = aero_analysis(design, FAST)
    coeffs = LFCoefficients.from_mapping(
        {**{n: float(geom[n]) for n in ("m", "I_xx", "I_yy", "I_zz", "lT_y")},
         **res.lf_coefficients_mapping()})
    refs = [solve_mission_full(m, coeffs, ref_nodes=101).reference for m in ("cruise", "turn")]
    return LFAeroModel(coeffs), refs


def test_fly_explain_lists_the_failed_flights(tmp_path):
    design = tmp_path / "d.json"
    design.write_text(json.dumps(sobol_design(1)))  # static margin -7.5 %: departs
    daimyo = str(Path(sys.executable).with_name("daimyo"))
    r = subprocess.run([daimyo, "fly", "--design", str(design), "--gains", "paper",
                        "--samples", "2", "--explain", "--json"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode in (0, 1), r.stderr
    out = json.loads(r.stdout)
    n_failed = sum(m["n_failed"] for m in out["missions"].values())
    assert len(out["failures"]) == n_failed
    assert out["static_margin"] == pytest.approx(-0.075, abs=0.01)
    for f in out["failures"]:
        assert {"mission", "criterion", "time", "airspeed", "alpha", "in_doe_box"} <= set(f)
