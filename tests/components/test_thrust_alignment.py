"""Thrust-axis alignment of the AVL airframe and the controller's trim schedule.

The phi-theory model has no lift along its x axis and no pitching moment
away from its operating point; the HF airframe is mounted so that its thrust
axis is the phi-theory zero-lift direction (``incidence``) and the
controller trims the AVL wing's static stability with a schedule in the
angle of attack. These tests check the frame maps, that HF and LF agree at
the operating point and along a cruise reference of a strongly twisted,
reflexed design (30 N apart without the alignment), and that the schedule
makes that design's cruise flyable.
"""

import math

import numpy as np
import pytest

from daimyo_mdao.components.aero.analysis import aero_analysis
from daimyo_mdao.components.aero.frames import (
    body_to_wing_states,
    incidence_matrix,
    states_to_features,
    wing_to_body_coefficients,
)
from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel
from daimyo_mdao.components.aero.options import AeroOptions
from daimyo_mdao.components.constants import DELTA_MAX, RHO
from daimyo_mdao.components.flight.controller import CascadedController, trim_kwargs
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.flight.emulator import Emulator
from daimyo_mdao.components.flight.emulator_types import Airframe
from daimyo_mdao.components.flight.plant import LFAeroModel
from daimyo_mdao.components.geometry.mass import geometry_and_mass
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients, rotation_matrix
from daimyo_mdao.components.trajectory.solve import solve_mission
from daimyo_mdao.errors import BadInputError

#: A point of the paper's design space with 8 deg washout and a 20 % static
#: margin: its trimmed wing lifts little at zero body angle (incidence ~4 deg).
TWISTED = {"c_sym": 0.738, "c_fus": 0.293, "c_tip": 0.190, "x_fus": 0.298, "x_tip": 0.583,
           "y_fus": 0.124, "y_tip": 0.581, "z_fus": 0.001, "z_tip": -0.004,
           "gamma_fus": 0.92, "gamma_tip": -7.92, "f_con": 0.590}
OPTIONS = AeroOptions(n_doe=60)
GAINS = np.array([[2000.0, 40.0, 2000.0, 0.8, 4.0, 0.8]])


@pytest.fixture(scope="module")
def twisted():
    geom = geometry_and_mass(TWISTED)
    aligned = aero_analysis(TWISTED, OPTIONS)
    plain = aero_analysis(TWISTED, AeroOptions(n_doe=60, align_thrust=False))
    c = LFCoefficients.from_mapping({**{n: float(geom[n]) for n in ("m", "I_xx", "I_yy",
                                                                      "I_zz", "lT_y")},
                                     **aligned.lf_coefficients_mapping()})
    return geom, aligned, plain, c, solve_mission("cruise", c)


# ------------------------------------------------------------------ frame maps
def test_body_to_wing_states_rotates_velocity_and_rates():
    rng = np.random.default_rng(3)
    s = np.column_stack([rng.uniform(-0.5, 1.5, 40), rng.uniform(-0.5, 0.5, 40),
                         rng.uniform(-0.2, 0.2, (40, 2)), rng.uniform(-0.2, 0.2, (40, 3))])
    inc = math.radians(4.0)
    w = body_to_wing_states(s, inc)
    m = incidence_matrix(inc)
    np.testing.assert_allclose(states_to_features(w)[:, :3], states_to_features(s)[:, :3] @ m.T,
                               atol=1e-12)
    # rates as vectors (p and r share b / 2V); pitch rate and deflections unchanged
    rb = np.column_stack([s[:, 4], s[:, 5], s[:, 6]])
    rw = np.column_stack([w[:, 4], w[:, 5], w[:, 6]])
    np.testing.assert_allclose(rw[:, [0, 2]], (rb @ m.T)[:, [0, 2]], atol=1e-12)
    np.testing.assert_array_equal(w[:, 2:4], s[:, 2:4])
    np.testing.assert_array_equal(w[:, 5], s[:, 5])
    # in the symmetry plane the wing sees the body angle of attack plus the incidence
    sym = s.copy()
    sym[:, 1] = 0.0
    np.testing.assert_allclose(body_to_wing_states(sym, inc)[:, 0], sym[:, 0] + inc, atol=1e-12)
    np.testing.assert_array_equal(body_to_wing_states(s, 0.0), s)


def test_wing_to_body_coefficients_is_a_rotation():
    rng = np.random.default_rng(4)
    c = rng.normal(size=(25, 6))
    inc = math.radians(-3.0)
    b = wing_to_body_coefficients(c, inc)
    np.testing.assert_allclose(wing_to_body_coefficients(b, -inc), c, atol=1e-12)
    for sl in (slice(0, 3), slice(3, 6)):
        np.testing.assert_allclose(np.linalg.norm(b[:, sl], axis=1),
                                   np.linalg.norm(c[:, sl], axis=1), rtol=1e-12)
    np.testing.assert_array_equal(b[:, [1, 4]], c[:, [1, 4]])   # side force, pitch: about y


# ------------------------------------------------------------------ physics
def test_twisted_design_has_an_incidence_and_a_steep_trim_schedule(twisted):
    _, aligned, plain, _, _ = twisted
    assert 2.0 < math.degrees(aligned.incidence) < 6.0
    assert plain.incidence == 0.0
    # alpha_star is AVL's trim angle, the K's do not depend on the body frame
    assert aligned.alpha_star == pytest.approx(plain.alpha_star, abs=1e-12)
    assert aligned.K_L == pytest.approx(plain.K_L, rel=1e-12)
    # -Cm_alpha / Cm_delta: a stable wing needs trailing edge up as alpha grows
    slope = np.polyfit(aligned.polar["alpha"], aligned.polar["delta"], 1)[0]
    assert aligned.trim_slope < -0.5
    assert aligned.trim_slope == pytest.approx(slope, rel=0.15)


def test_hf_lift_at_the_body_frame_operating_point(twisted):
    _, aero, _, _, _ = twisted
    v = 25.0
    a = aero.alpha_star - aero.incidence
    model = KrigingAeroModel(aero.surrogates)
    f, tau = model.force_torque(np.array([[v * math.cos(a), 0.0, -v * math.sin(a)]]),
                                np.zeros((1, 3)), np.full((1, 2), aero.delta_star))
    qs = 0.5 * RHO * geometry_and_mass(TWISTED)["S"] * v**2
    lift = f[0, 2] * math.cos(a) + f[0, 0] * math.sin(a)
    assert lift == pytest.approx(qs * aero.C_L_star, rel=0.03)
    # the phi-theory lift of the same state is the same (the point of the alignment)
    lf = aero.K_L * v * math.sin(a) * v
    assert lf == pytest.approx(qs * aero.C_L_star, rel=0.03)
    assert abs(tau[0, 1]) < 0.01 * qs * geometry_and_mass(TWISTED)["c"]


def test_hf_and_lf_forces_agree_along_a_cruise_reference_only_when_aligned(twisted):
    _, aligned, plain, c, ref = twisted
    R = rotation_matrix(ref.xi[:, 3:6])
    v_loc = np.einsum("nji,nj->ni", R, ref.xi[:, 6:9])
    w = ref.xi[:, 9:12]
    delta = ref.u[:, 2:4] + aligned.delta_star
    f_lf, _ = LFAeroModel(c).force_torque(v_loc, w, ref.u[:, 2:4])
    gap = {}
    for name, aero in (("aligned", aligned), ("plain", plain)):
        f_hf, _ = KrigingAeroModel(aero.surrogates).force_torque(v_loc, w, delta)
        gap[name] = float(np.max(np.abs(f_hf[:, 2] - f_lf[:, 2])))
    weight = c.m * 9.81
    assert gap["aligned"] < 0.1 * weight
    assert gap["plain"] > 1.0 * weight


# ------------------------------------------------------------------ trim schedule
def _level(alpha, speed):
    n = np.size(alpha)
    return np.array([speed * np.cos(alpha), np.zeros(n), -speed * np.sin(alpha)])


def test_trim_schedule_values_fade_and_limits():
    c = LFCoefficients.from_paper("baseline")
    ctrl = CascadedController(c, elevon_trim=0.05, trim_alpha=0.1, trim_slope=-0.8)
    v = _level(np.array([0.1, 0.15, 0.0, 0.1 + 1.0]), 20.0)
    np.testing.assert_allclose(ctrl.trim_deflection(v)[:3], [0.05, 0.05 - 0.04, 0.05 + 0.08])
    assert ctrl.trim_deflection(v)[3] == pytest.approx(-DELTA_MAX)      # limited
    v = _level(np.array([0.3, 0.3, 0.3]), np.array([1.0, 3.5, 6.0]))
    np.testing.assert_allclose(ctrl.trim_deflection(v),
                               [0.05, 0.05 - 0.5 * 0.16, 0.05 - 0.16])   # faded in 2..5 m/s
    const = CascadedController(c, elevon_trim=0.05)
    np.testing.assert_allclose(const.trim_deflection(v), 0.05)
    with pytest.raises(BadInputError, match="trim_slope"):
        CascadedController(c, trim_slope=float("nan"))


def test_trim_kwargs_from_a_mapping_and_from_the_aero_result(twisted):
    kw = trim_kwargs({"delta_star": 0.1, "alpha_star": 0.2, "incidence": 0.05,
                      "trim_slope": np.array([-0.7])})
    assert kw == {"elevon_trim": 0.1, "trim_alpha": pytest.approx(0.15), "trim_slope": -0.7}
    aero = twisted[1]
    kw = trim_kwargs(aero)
    assert kw["trim_alpha"] == pytest.approx(aero.alpha_star - aero.incidence)
    assert kw["elevon_trim"] == aero.delta_star


def test_trim_schedule_makes_the_stable_twisted_design_fly_its_cruise(twisted):
    geom, aero, _, c, ref = twisted
    res = {}
    for name, kw in (("schedule", trim_kwargs(aero)),
                     ("constant", {"elevon_trim": aero.delta_star})):
        em = Emulator(KrigingAeroModel(aero.surrogates), Airframe.from_geometry(geom),
                      CascadedController(c, **kw), Disturbances.none())
        r = em.fly([ref], GAINS, 1)
        res[name] = float(r.max_position_error[0, 0, 0]) if r.all_success else math.inf
    assert res["schedule"] < 15.0                  # flies (the crash bound is 20 m)
    assert res["constant"] > 1.5 * res["schedule"]   # without the schedule: far off or crashed
