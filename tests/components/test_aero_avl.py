"""AVL aero block: lifting-line check, paper K's, trim, surrogates, failures, OpenMDAO, CLI."""

import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

from daimyo_mdao.cli import main
from daimyo_mdao.components.aero.airfoil import ProfileDrag, load_airfoil
from daimyo_mdao.components.aero.analysis import (
    SCALAR_OUTPUTS,
    aero_analysis,
    analyse_wing,
    call_avl,
)
from daimyo_mdao.components.aero.avl_wing import AVLWing
from daimyo_mdao.components.aero.avl_worker import (
    operating_points_avl,
    run_states_avl,
)
from daimyo_mdao.components.aero.comp import AVLAeroComp, surrogates_from_outputs
from daimyo_mdao.components.aero.frames import (
    AVL_COEFFICIENTS,
    MIRROR_COEFFICIENTS,
    MIRROR_FEATURES,
    avl_to_body,
    mirror_coefficients,
    mirror_states,
    state_to_avl,
    states_to_features,
)
from daimyo_mdao.components.aero.options import AeroOptions
from daimyo_mdao.components.aero.surrogates import hf_force_torque, sample_states, train_surrogates
from daimyo_mdao.components.aero.wing import Paneling, WingGeometry
from daimyo_mdao.components.constants import RHO
from daimyo_mdao.components.design import preset_design
from daimyo_mdao.components.geometry.comp import GeometryMassComp
from daimyo_mdao.components.geometry.mass import geometry_and_mass
from daimyo_mdao.resources import paper_tables
from daimyo_mdao.surrogates.kriging import predict
from daimyo_mdao.workers import PersistentWorker

sys.path.insert(0, str(Path(__file__).parent))
from avl_faults import unchecked_run_avl  # noqa: E402

PAPER = paper_tables()["variables"]
FAST = AeroOptions(n_doe=20, cl_grid=(0.0, 0.2, 0.4, 0.6))


@pytest.fixture(scope="module")
def worker():
    w = PersistentWorker(timeout=60.0, name="test-avl")
    yield w
    w.close()


@pytest.fixture(scope="module")
def baseline(worker):
    return aero_analysis(preset_design("baseline"), AeroOptions(n_validation=50), worker=worker)


@pytest.fixture(scope="module")
def baseline_wing():
    d = preset_design("baseline")
    return WingGeometry.from_geometry(geometry_and_mass(d), d["f_con"])


# ------------------------------------------------------------------ AVL physics
def _lifting_line_rectangular(ar: float, n: int = 200) -> float:
    """Prandtl lifting-line lift slope of an untwisted rectangular wing (Glauert series).

    ``sum_k A_k sin(k t) (4 AR / a0 + k / sin t) = alpha`` on ``n`` collocation
    points of the half span, odd ``k``, ``a0 = 2 pi``; ``CL_alpha = pi AR A_1``.
    """
    a0 = 2.0 * math.pi
    t = np.linspace(0.0, 0.5 * math.pi, n + 1)[1:]
    k = np.arange(1, 2 * n, 2)
    mat = np.sin(np.outer(t, k)) * (4.0 * ar / a0 + k[None, :] / np.sin(t)[:, None])
    return math.pi * ar * np.linalg.solve(mat, np.ones(n))[0]


def _avl_slope(worker, ar, paneling):
    wing = WingGeometry.rectangular(span=0.2 * ar, chord=0.2)
    ops = worker.call(operating_points_avl, wing, paneling, load_airfoil(),
                      ProfileDrag(enabled=False), [math.radians(-1.0), math.radians(1.0)])
    return (ops[1]["CL"] - ops[0]["CL"]) / math.radians(2.0), ops[0]["CL_alpha"]


def test_rectangular_wing_against_lifting_line_and_helmbold(worker):
    # References, both from lifting-line theory with a 2 pi section slope:
    # Helmbold's formula a = 2 pi AR / (2 + sqrt(AR^2 + 4)) (Helmbold 1942; Anderson,
    # Fundamentals of Aerodynamics, eq. 5.82): 4.906 /rad at AR 8; the exact
    # Glauert solution for the rectangular planform: 4.838 /rad.
    # AVL is a lifting-surface method; its converged slope at AR 8 is 4.585 /rad
    # (384 and 1536 vortices agree to 0.01 %; an independent horseshoe lattice
    # written for this check converges to the same 4.6). Lifting-line theory ignores
    # the chordwise loading of a moderate-aspect-ratio wing and is 5 % (Glauert) to
    # 6.5 % (Helmbold) higher; the gap closes with aspect ratio (2 % at AR 20). The
    # issue's 3 % at AR 8 is therefore not reachable with AVL; we check AR 8 against
    # both references at the measured gap and AR 20 at 3 %.
    ar = 8.0
    helmbold = 2.0 * math.pi * ar / (2.0 + math.sqrt(ar**2 + 4.0))
    lifting_line = _lifting_line_rectangular(ar)
    assert lifting_line == pytest.approx(4.838, abs=2e-3)
    secant, avl_deriv = _avl_slope(worker, ar, Paneling())
    assert avl_deriv == pytest.approx(secant, rel=1e-3)
    assert secant == pytest.approx(lifting_line, rel=0.06)
    assert secant == pytest.approx(helmbold, rel=0.07)
    assert secant < lifting_line < helmbold
    slope20, _ = _avl_slope(worker, 20.0, Paneling(12, 8, 24))
    assert slope20 == pytest.approx(_lifting_line_rectangular(20.0), rel=0.03)


def test_baseline_K_L_within_5_percent_of_paper(baseline):
    # paper table: K_L = 0.6014 kg/m; AVL with MH45 camber gives 0.58-0.59
    assert baseline.K_L == pytest.approx(PAPER["baseline"]["K_L"], rel=0.05)
    assert baseline.K_L == pytest.approx(0.5 * RHO * 0.315 * baseline.CL_alpha, rel=1e-12)


@pytest.mark.parametrize("column", ["lower", "upper"])
def test_corner_designs_K_L_within_5_percent_of_paper(column, worker):
    # The table's "lower/upper bound" columns below the line are two more designs
    # (the all-lower and all-upper corners: their masses, areas and inertias are
    # what the geometry block gives for those variables); their K_L are 0.3135
    # and 0.9627 kg/m.
    from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES

    design = {n: float(PAPER[column][n]) for n in DESIGN_VARIABLE_NAMES}
    assert geometry_and_mass(design)["m"] == pytest.approx(PAPER[column]["m"], rel=1e-3)
    res = aero_analysis(design, FAST, worker=worker)
    assert res.K_L == pytest.approx(PAPER[column]["K_L"], rel=0.05)


def test_trimmed_operating_point_has_zero_pitching_moment(baseline, baseline_wing, worker):
    state = np.array([[baseline.alpha_star, 0.0, baseline.delta_star, baseline.delta_star,
                       0.0, 0.0, 0.0]])
    coeff = worker.call(run_states_avl, baseline_wing, Paneling(), load_airfoil(),
                        ProfileDrag(), state)[0]
    assert abs(coeff[4]) < 1e-4  # AVL Cm about the cog
    cl = -coeff[2] * math.cos(baseline.alpha_star) + coeff[0] * math.sin(baseline.alpha_star)
    assert cl == pytest.approx(baseline.C_L_star, rel=1e-6)


def test_operating_point_maximises_trimmed_lift_to_drag(baseline):
    pol = baseline.polar
    ld_star = baseline.C_L_star / baseline.C_D_star
    assert np.all(pol["cl"][1:] / pol["cd"][1:] <= ld_star + 1e-9)
    # the fit C_D = C_D0 + k C_L^2 describes the trimmed polar and is physical:
    # e = 1 / (pi AR k) between 0.6 and 1 once profile drag grows with lift
    fit = baseline.C_D0 + baseline.k * pol["cl"] ** 2
    assert np.max(np.abs(fit - pol["cd"])) < 0.1 * baseline.C_D0
    e = 1.0 / (math.pi * 1.0**2 / 0.315 * baseline.k)
    assert 0.6 < e < 1.0
    assert baseline.C_D0 > 0.005 and baseline.K_D > 0  # profile drag present
    assert baseline.K_D == pytest.approx(0.5 * RHO * 0.315 * baseline.C_D_star, rel=1e-12)


def test_minimum_thrust_cruise_speed_near_paper(baseline):
    # V^4 = 3 (m g)^2 / (K_L K_D) gives the paper's 27.5 m/s from its own K's;
    # our K's (profile-drag estimate) should land in the same place within 10 %
    m = geometry_and_mass(preset_design("baseline"))["m"]
    v = (3.0 * (m * 9.81) ** 2 / (baseline.K_L * baseline.K_D)) ** 0.25
    assert v == pytest.approx(27.5, rel=0.10)


def test_control_moments_follow_design_md_signs(baseline, baseline_wing, worker):
    a = baseline.alpha_star
    d0 = baseline.delta_star
    states = np.array([
        [a, 0.0, d0, d0, 0.0, 0.0, 0.0],
        [a, 0.0, d0 - 0.05, d0 + 0.05, 0.0, 0.0, 0.0],   # left elevon (delta2) down
        [a, 0.0, d0 + 0.05, d0 + 0.05, 0.0, 0.0, 0.0],   # both down
    ])
    c = avl_to_body(worker.call(run_states_avl, baseline_wing, Paneling(), load_airfoil(),
                                ProfileDrag(), states))
    dc_roll = c[1] - c[0]
    dc_pitch = c[2] - c[0]
    assert dc_roll[3] > 0      # positive roll about +x: the left wing rises
    # yaw about the stability z axis (sin a, 0, cos a): adverse, towards the left
    # (drag of the left wing); K_psi is taken there, see the module docstring
    yaw_stab = dc_roll[3] * math.sin(a) + dc_roll[5] * math.cos(a)
    assert yaw_stab > 0
    qs = 0.5 * RHO * baseline_wing.S
    assert qs * baseline_wing.b * yaw_stab / 0.1 == pytest.approx(baseline.K_psi, rel=0.05)
    # about the body z axis the roll moment's projection dominates at alpha_star
    assert np.sign(dc_roll[5]) == np.sign(baseline.details["K_psi_body"])
    assert dc_pitch[4] > 0     # trailing edge down: nose down = +y moment
    assert dc_pitch[2] > 0     # ... and more lift
    # the phi-theory K's reproduce AVL's moments (v_x |v| ~ V^2)
    k_phi = qs * baseline_wing.b * dc_roll[3] / 0.1
    k_theta = qs * baseline_wing.c * dc_pitch[4] / 0.1
    assert k_phi == pytest.approx(baseline.K_phi, rel=0.03)
    assert k_theta == pytest.approx(baseline.K_theta, rel=0.03)
    # the paper's approximation (Tal: f_con CL_alpha) is 2 to 10 times larger
    assert baseline.details["K_phi_tal"] > 2.0 * baseline.K_phi
    assert baseline.details["K_theta_tal"] > 2.0 * baseline.K_theta


def test_body_rates_are_given_to_avl_in_stability_axes(baseline_wing):
    a = math.radians(30.0)
    cases = state_to_avl(np.array([[a, 0.0, 0.0, 0.0, 0.05, 0.0, 0.0]]))
    # body roll (x thrust) seen in AVL's stability axes: p' = p cos a, r' = -p sin a
    assert cases[0, 4] == pytest.approx(0.05 * math.cos(a))
    assert cases[0, 6] == pytest.approx(-0.05 * math.sin(a))
    wing = AVLWing(Paneling(4, 2, 3), load_airfoil())
    wing.set_geometry(baseline_wing)
    wing.run_avl(*cases[0])
    wrot = wing._solver.get_avl_fort_arr("CASE_R", "WROT")  # geometry axes: x aft, z up
    # body rotation about +x (forward) is -x in AVL's geometry axes; |W| = p/V = 2 p_hat / b
    np.testing.assert_allclose(wrot, [-2 * 0.05 / baseline_wing.b, 0.0, 0.0], atol=1e-12)


# ------------------------------------------------------------------- surrogates
def test_surrogates_validate_and_interpolate(baseline):
    surr = baseline.surrogates
    assert surr.n_train == 200  # the 100 DoE states and their mirror images
    assert np.all(surr.validation_error < 0.10)  # measured 0.5-2.9 % on 50 fresh states
    coeffs = baseline.doe["coefficients"]
    pred = surr.coefficients(baseline.doe["features"])
    # the symmetric part of an interpolator interpolates a symmetric truth up to the
    # fit's own asymmetry (measured: below 1 % of each coefficient's range)
    np.testing.assert_array_less(np.abs(pred - coeffs).max(axis=0), 0.02 * np.ptp(coeffs, axis=0))
    raw = train_surrogates(baseline.doe["features"], coeffs,
                           AeroOptions(symmetric=False), (0.315, 1.0, 0.315))
    assert raw.n_train == 100
    np.testing.assert_allclose(raw.coefficients(baseline.doe["features"]), coeffs, atol=1e-6)


def test_surrogates_are_exactly_mirror_symmetric(baseline):
    surr = baseline.surrogates
    states = baseline.doe["validation_states"]
    x, xm = states_to_features(states), states_to_features(mirror_states(states))
    np.testing.assert_allclose(features_mirror := MIRROR_FEATURES * x, xm, atol=1e-15)
    c, cm = surr.coefficients(x), surr.coefficients(features_mirror)
    np.testing.assert_allclose(cm, mirror_coefficients(c), atol=1e-8)
    # symmetric flight (no sideslip, roll or yaw rate, equal elevons): no side force,
    # roll or yaw moment; AVL agrees (its own mirror symmetry, to round-off)
    sym = states.copy()
    sym[:, [1, 4, 6]] = 0.0
    sym[:, 3] = sym[:, 2]
    lateral = surr.coefficients(states_to_features(sym))[:, [1, 3, 5]]
    assert np.max(np.abs(lateral)) < 1e-8  # round-off of the kriging sums


def test_avl_itself_is_mirror_symmetric(baseline_wing):
    # the premise of the symmetric export: AVL's answer at the mirror image of a state is
    # the mirror image of its answer (side force, roll and yaw flip sign)
    states = sample_states(6, AeroOptions().ranges, seed=5)
    run = lambda s: avl_to_body(run_states_avl(baseline_wing, Paneling(), load_airfoil(),  # noqa: E731
                                               ProfileDrag(), s))
    c, cm = run(states), run(mirror_states(states))
    np.testing.assert_allclose(cm, mirror_coefficients(c), atol=1e-9 * np.abs(c).max())


def test_exported_surrogates_equal_smt(baseline):
    x = baseline.doe["validation_features"]
    x = np.vstack([x, 2.0 * x])  # inside and far outside the DoE
    for opts in (AeroOptions(symmetric=False), AeroOptions()):
        surr, smt_models = train_surrogates(baseline.doe["features"],
                                            baseline.doe["coefficients"], opts,
                                            (0.315, 1.0, 0.315), return_smt=True)
        got_all = surr.coefficients(x)
        for j, sm in enumerate(smt_models):
            ref = sm.predict_values(x).ravel()
            if opts.symmetric:  # the exported model is the exact even or odd part
                ref = 0.5 * (ref + MIRROR_COEFFICIENTS[j]
                             * sm.predict_values(MIRROR_FEATURES * x).ravel())
            got = predict(surr.models[j], x)
            scale = np.maximum(np.abs(ref), np.ptp(ref))
            assert np.max(np.abs(got - ref) / scale) < 1e-8, AVL_COEFFICIENTS[j]
            assert np.max(np.abs(got_all[:, j] - ref)) < 1e-8 * np.ptp(ref)


def test_hf_force_torque_at_the_operating_point(baseline):
    v = 25.0
    a = baseline.alpha_star - baseline.incidence   # the surrogates are about the thrust axis
    vel = np.array([[v * math.cos(a), 0.0, -v * math.sin(a)]])
    f, tau = hf_force_torque(baseline.surrogates, vel, np.zeros((1, 3)),
                             np.full((1, 2), baseline.delta_star))
    qs = 0.5 * RHO * 0.315 * v**2
    lift = f[0, 2] * math.cos(a) + f[0, 0] * math.sin(a)
    drag = -f[0, 0] * math.cos(a) + f[0, 2] * math.sin(a)
    assert lift == pytest.approx(qs * baseline.C_L_star, rel=0.03)
    assert drag == pytest.approx(qs * baseline.C_D_star, rel=0.15)
    assert abs(f[0, 1]) < 0.01 * lift
    assert np.all(np.abs(tau) < 0.01 * qs * 0.315)  # trimmed, symmetric


def test_hf_force_torque_vectorised_and_safe_at_rest(baseline):
    rng = np.random.default_rng(0)
    n = 64
    vel = rng.normal(size=(n, 3)) * 10.0
    vel[:4] = 0.0
    omega = rng.normal(size=(n, 3))
    delta = rng.uniform(-0.2, 0.2, (n, 2))
    f, tau = baseline.surrogates.force_torque(vel, omega, delta)
    assert f.shape == tau.shape == (n, 3)
    assert np.all(np.isfinite(f)) and np.all(np.isfinite(tau))
    np.testing.assert_array_equal(f[:4], 0.0)
    np.testing.assert_array_equal(tau[:4], 0.0)
    f1, t1 = hf_force_torque(baseline.surrogates, vel[10:11], omega[10:11], delta[10:11])
    np.testing.assert_allclose(f1[0], f[10], rtol=1e-10)
    np.testing.assert_allclose(t1[0], tau[10], rtol=1e-10)
    # forces scale with V^2 at a fixed state (rates scaled with V)
    f2, _ = hf_force_torque(baseline.surrogates, 2 * vel[10:11], 2 * omega[10:11],
                            delta[10:11])
    np.testing.assert_allclose(f2[0], 4 * f[10], rtol=1e-9)


def test_surrogate_arrays_round_trip(baseline):
    arrays = baseline.surrogates.to_arrays()
    back = type(baseline.surrogates).from_arrays(arrays)
    x = baseline.doe["validation_features"]
    np.testing.assert_array_equal(back.coefficients(x), baseline.surrogates.coefficients(x))
    np.testing.assert_array_equal(back.validation_error, baseline.surrogates.validation_error)


# ------------------------------------------------------------------- failures
def test_degenerate_geometry_fails_fast_and_next_design_runs(baseline_wing, worker):
    bad = dataclasses.replace(baseline_wing, y_le=np.array([0.0, 0.5, 0.5]))
    t0 = time.monotonic()
    with pytest.raises(om.AnalysisError, match="zero-width panel"):
        analyse_wing(bad, FAST, worker=worker)
    assert time.monotonic() - t0 < 1.0
    res = analyse_wing(baseline_wing, FAST, worker=worker)
    assert res.K_L == pytest.approx(PAPER["baseline"]["K_L"], rel=0.05)


def test_injected_avl_hang_times_out_and_next_design_runs(baseline_wing):
    w = PersistentWorker(timeout=2.0, name="hang-avl")
    try:
        nan_chord = dataclasses.replace(baseline_wing, chord=np.array([0.6, np.nan, 0.15]))
        w.call(run_states_avl, baseline_wing, Paneling(), load_airfoil(), ProfileDrag(),
               np.zeros((1, 7)), timeout=60.0)  # start the worker and its solver first
        t0 = time.monotonic()
        with pytest.raises(om.AnalysisError, match="did not answer within 2 s"):
            call_avl(w, unchecked_run_avl, nan_chord, Paneling(), load_airfoil(), timeout=2.0)
        assert time.monotonic() - t0 < 4.0
        res = analyse_wing(baseline_wing, dataclasses.replace(FAST, timeout=30.0), worker=w)
        assert math.isfinite(res.K_L) and w.n_restarts == 1
    finally:
        w.close()


# ------------------------------------------------------------------- OpenMDAO
def _aero_subproblem():
    """Geometry block feeding the aero block (not set up)."""
    prob = om.Problem()
    prob.model.add_subsystem("geom", GeometryMassComp(), promotes=["*"])
    prob.model.add_subsystem("aero", AVLAeroComp(aero_options=FAST), promotes_outputs=["*"])
    for n in ("x_le", "y_le", "z_le", "chord", "twist", "S", "b", "c", "x_cog", "z_cog",
              "ldelta_x", "ldelta_y", "f_con"):
        prob.model.connect(n, f"aero.{n}")
    return prob


def _problem(design):
    prob = _aero_subproblem()
    prob.setup()
    for n, v in design.items():
        prob.set_val(n, v, units="deg" if n.startswith("gamma") else None)
    return prob


def test_avl_aero_comp_matches_the_function():
    design = preset_design("design1")
    prob = _problem(design)
    prob.run_model()
    ref = aero_analysis(design, FAST)
    for n in SCALAR_OUTPUTS:
        assert prob.get_val(n)[0] == pytest.approx(getattr(ref, n), rel=1e-9), n
    surr = surrogates_from_outputs({k: prob.get_val(k) for k in
                                    [f"surr_{m}" for m in ref.surrogates.to_arrays()]})
    x = ref.doe["features"]
    np.testing.assert_allclose(surr.coefficients(x), ref.surrogates.coefficients(x), rtol=1e-12)


def test_avl_aero_comp_runs_as_a_subproblem():
    from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES
    from daimyo_mdao.nesting import SubproblemComp

    outer = om.Problem()
    outer.model.add_subsystem(
        "sub", SubproblemComp(problem_factory=_aero_subproblem,
                              inputs={n: n for n in DESIGN_VARIABLE_NAMES},
                              outputs={"K_L": "K_L", "K_theta": "K_theta",
                                       "gamma_surr": "surr_gamma"}),
        promotes=["*"])
    outer.setup()
    design = preset_design("baseline")
    for n, v in design.items():
        outer.set_val(n, v, units="deg" if n.startswith("gamma_") else None)
    outer.run_model()
    ref = aero_analysis(design, FAST)
    assert outer.get_val("K_L")[0] == pytest.approx(ref.K_L, rel=1e-9)
    assert outer.get_val("gamma_surr").shape == (6, FAST.n_train)
    outer.set_val("y_fus", 0.5)  # zero-width outer panel: the design fails, loudly
    with pytest.raises(om.AnalysisError):
        outer.run_model()


def test_avl_aero_comp_refuses_degenerate_wing(baseline_wing):
    prob = om.Problem()
    prob.model.add_subsystem("aero", AVLAeroComp(aero_options=FAST), promotes=["*"])
    prob.setup()
    for n in ("x_le", "z_le", "chord", "twist"):
        prob.set_val(n, getattr(baseline_wing, n))
    prob.set_val("y_le", np.array([0.0, 0.5, 0.5]))  # zero-width outer panel
    with pytest.raises(om.AnalysisError, match="aero"):
        prob.run_model()


# ------------------------------------------------------------------------ CLI
def test_cli_json_keys_and_design1_K_L(capsys):
    status = main(["aero", "--design", "design1", "--json", "--validation", "5"])
    out = capsys.readouterr().out
    assert status == 0
    data = json.loads(out)
    assert set(data) == set(SCALAR_OUTPUTS) | {"surrogates"}
    assert set(data["surrogates"]) == set(AVL_COEFFICIENTS)
    assert all(v["n_train"] == 200 for v in data["surrogates"].values())
    assert data["K_L"] == pytest.approx(PAPER["design1"]["K_L"], rel=0.05)
    # angles in degrees, as the paper's table
    assert 1.0 < data["alpha_star"] < 15.0


def test_cli_bad_input_exits_2(tmp_path, capsys):
    assert main(["aero", "--design", "nosuch", "--json"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1
    bad = tmp_path / "foil.dat"
    bad.write_text("not an airfoil\n")
    assert main(["aero", "--airfoil", str(bad)]) == 2


def test_features_of_sampled_states_are_unit_velocities():
    rng = np.random.default_rng(1)
    s = rng.uniform(-1, 1, (10, 7))
    f = states_to_features(s)
    np.testing.assert_allclose(np.linalg.norm(f[:, :3], axis=1), 1.0)
    np.testing.assert_allclose(np.arctan2(-f[:, 2], f[:, 0]), s[:, 0])
    np.testing.assert_allclose(np.arcsin(-f[:, 1]), s[:, 1])
