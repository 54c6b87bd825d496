"""The landing with and without prop wash in the reality emulator (issue 16; slow: AVL + OCP)."""

import math

import numpy as np
import pytest

from daimyo_mdao.components.constants import PAPER_LIMITS
from daimyo_mdao.components.design import load_gains, preset_design
from daimyo_mdao.problems.emulator_check import StageFailure
from daimyo_mdao.problems.problem_spec import ProblemSpec
from daimyo_mdao.problems.prop_wash_study import fly_landing, hover_landing, landing_figures

GAINS = load_gains("tuned")


@pytest.mark.slow
def test_hover_end_landing_needs_prop_wash():
    # ending near hover (0.2..1 m/s per axis): the paper's model has no elevon authority
    # left there, so no reference exists; with the slipstream the baseline plans the
    # landing within the elevon limits and flies it to the end
    problem = ProblemSpec.paper().replace(missions=(hover_landing(),))
    with pytest.raises(StageFailure) as err:
        fly_landing(preset_design("baseline"), GAINS, False, problem)
    assert err.value.stage == "trajectory"
    models, res = fly_landing(preset_design("baseline"), GAINS, True, problem)
    ref = models.references[0]
    assert np.linalg.norm(ref.xi[-1, 6:9]) < 1.5
    assert np.abs(ref.u[:, 2:4]).max() <= PAPER_LIMITS.elevon * (1 + 1e-5)  # SLSQP tolerance
    fig = landing_figures(models, res, PAPER_LIMITS.elevon)
    assert fig.success


@pytest.mark.slow
def test_standard_landing_prop_wash_does_not_degrade_tracking():
    # the paper's landing (ends at 5 m/s per axis, v_x |v| ~ 36 m^2/s^2): the baseline's
    # elevons never reach their limit there, so the slipstream changes little
    figs = {}
    for on in (False, True):
        models, res = fly_landing(preset_design("baseline"), GAINS, on)
        figs[on] = landing_figures(models, res, PAPER_LIMITS.elevon)
    assert figs[False].success and figs[True].success
    assert figs[True].rms_attitude_error_last <= figs[False].rms_attitude_error_last * 1.02
    assert figs[True].elevon_limit_time <= figs[False].elevon_limit_time
    assert math.degrees(figs[True].rms_attitude_error_last) < 10.0


def test_fly_landing_rejects_a_slipstream_without_its_model():
    # checked before any block runs: the flown slipstream needs the model's kappa
    with pytest.raises(ValueError, match="needs prop_wash=True"):
        fly_landing(preset_design("baseline"), GAINS, False, vehicle_prop_wash=True)
    with pytest.raises(ValueError, match="aero must be"):
        fly_landing(preset_design("baseline"), GAINS, True, aero="vlm")


@pytest.fixture(scope="module")
def hover_models():
    problem = ProblemSpec.paper().replace(missions=(hover_landing(),))
    models, _ = fly_landing(preset_design("baseline"), GAINS, True, problem, aero="lf")
    return problem, models


@pytest.mark.slow
def test_paper_vehicle_saturates_on_the_hover_end_landing(hover_models):
    # The same prop-wash reference flown on the low-fidelity plant (no reality gap):
    # with the slipstream the plant is the controller's model and tracks it exactly;
    # the paper's vehicle and controller (kappa = K_muT = 0) run their elevons onto the
    # limit near hover, and a slipstream at half the model's kappa lies in between.
    problem, models = hover_models
    figs = {}
    for key, kw in (("on", {}), ("paper", {"vehicle_prop_wash": False}),
                    ("half", {"kappa_scale": 0.5})):
        m, res = fly_landing(preset_design("baseline"), GAINS, True, problem, models=models,
                             aero="lf", **kw)
        figs[key] = landing_figures(m, res, PAPER_LIMITS.elevon)
    assert all(f.success for f in figs.values())
    assert figs["on"].elevon_limit_time == 0.0
    assert math.degrees(figs["on"].rms_attitude_error_last) < 0.05
    assert figs["paper"].elevon_limit_time > 0.2
    assert figs["paper"].rms_attitude_error_last > 2.0 * figs["half"].rms_attitude_error_last
    assert figs["half"].rms_attitude_error_last > figs["on"].rms_attitude_error_last
    assert figs["half"].elevon_limit_time < figs["paper"].elevon_limit_time


@pytest.mark.slow
def test_landing_force_gap_is_the_attached_flow_chordwise_force(hover_models):
    # Along the hover-end landing the reality emulator's AVL aerodynamics push the
    # vehicle forward along the chord (attached flow keeps the leading-edge suction at
    # high angle of attack) where the phi-theory model has drag: the low-fidelity
    # model decelerates the vehicle by several m/s more than the emulator does.
    from daimyo_mdao.problems.aero_gap import force_gap

    _, models = hover_models
    gap = force_gap(models)
    assert gap.delta_v[0] < -3.0
    np.testing.assert_allclose(gap.delta_v, gap.impulse / models.coefficients.m)
    everywhere = np.ones(gap.t.size, dtype=bool)
    np.testing.assert_allclose(gap.impulse_where(everywhere), gap.impulse, rtol=1e-12)
    low = np.abs(gap.alpha) < np.radians(20.0)
    split = gap.impulse_where(low) + gap.impulse_where(~low)
    # the intervals that cross 20 deg belong to neither side: a small remainder
    assert np.all(np.abs(split - gap.impulse) < 0.1 * np.abs(gap.impulse) + 1e-9)
    # between 20 and 60 deg (the pitch-up at 4 to 11 m/s; beyond it the speed fades)
    high = (np.abs(gap.alpha) > np.radians(20.0)) & (np.abs(gap.alpha) < np.radians(60.0))
    assert np.count_nonzero(high) >= 5
    assert np.all(gap.fx_lf[high] <= 0.0)
    assert np.all(gap.fx_hf[high] > gap.fx_lf[high] + 1.0)


def test_model_force_aero_takes_the_force_of_one_and_the_moment_of_the_other():
    from daimyo_mdao.components.flight.plant import LFAeroModel
    from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
    from daimyo_mdao.problems.aero_gap import ModelForceAero

    class Fixed:
        def force_torque(self, v, w, d):
            return np.full((len(v), 3), 7.0), np.arange(3.0 * len(v)).reshape(-1, 3)

    c = LFCoefficients(m=2.0, K_L=0.3, K_D=0.02, K_phi=0.01, K_theta=0.005, K_psi=0.002,
                       I_xx=0.1, I_yy=0.05, I_zz=0.12, lT_y=0.2)
    rng = np.random.default_rng(3)
    v, w, d = rng.normal(size=(5, 3)) * 10, rng.normal(size=(5, 3)), rng.normal(size=(5, 2))
    force, tau = ModelForceAero(Fixed(), LFAeroModel(c)).force_torque(v, w, d)
    speed = np.linalg.norm(v, axis=1)
    np.testing.assert_allclose(force[:, 0], -c.K_D * v[:, 0] * speed, rtol=1e-14)
    np.testing.assert_allclose(force[:, 1], 0.0)
    np.testing.assert_allclose(force[:, 2], -c.K_L * v[:, 2] * speed, rtol=1e-14)
    np.testing.assert_array_equal(tau, np.arange(15.0).reshape(5, 3))


@pytest.mark.slow
def test_hover_end_landing_halved_once_the_force_gap_is_removed(hover_models):
    # The reality emulator with the model's aerodynamic force (AVL's moments and
    # control derivatives, the momentum-theory slipstream): without the force gap the
    # slipstream more than halves the attitude error over the last second of the
    # hover-end landing and takes the elevons off their limit.
    problem, models = hover_models
    figs = {}
    for key, kw in (("on", {}), ("paper", {"vehicle_prop_wash": False})):
        m, res = fly_landing(preset_design("baseline"), GAINS, True, problem, models=models,
                             aero="hf-model-force", **kw)
        figs[key] = landing_figures(m, res, PAPER_LIMITS.elevon)
    assert figs["on"].success and figs["paper"].success
    assert figs["on"].rms_attitude_error_last < 0.5 * figs["paper"].rms_attitude_error_last
    assert figs["on"].elevon_limit_time < 0.5 * figs["paper"].elevon_limit_time
    assert figs["on"].end_speed < 2.0                     # near the reference's 1.41 m/s


#: D1 of the earlier reference run (``git show 4794d9f:results/paper/summary.json``), a
#: Pareto design whose elevons run short in the landing, and its tuned gains.
D1 = {"c_sym": 0.46122547747786724, "c_fus": 0.212273332237162, "c_tip": 0.1,
      "x_fus": 0.11805334718070133, "x_tip": 0.4210795704846742, "y_fus": 0.1,
      "y_tip": 0.4573058977690058, "z_fus": 0.01, "z_tip": 0.01,
      "gamma_fus": -2.573126725183798, "gamma_tip": -3.5428324368953277, "f_con": 0.75}
D1_GAINS = {"kq_p": 119.58235267444884, "kq_d": 17.715019775063542,
            "kq_i": 1368.4225386297373, "kp_p": 0.7751403284736867,
            "kp_d": 1.6250168957199709, "kp_i": 0.298025936306931}


@pytest.mark.slow
@pytest.mark.parametrize("which", ["baseline", "D1"])
def test_stall_model_hover_end_landing_halved_by_the_slipstream(which):
    # With the stall model in both models (suction below the stall in the low-fidelity
    # model, none beyond it in the emulator) the two agree on the chordwise force, the
    # vehicle arrives where its reference does, and the slipstream more than halves the
    # attitude error over the last second of the landing that ends near hover, with the
    # elevons less on their limit, in the reality emulator itself.
    design, gains = (preset_design("baseline"), GAINS) if which == "baseline" else (D1, D1_GAINS)
    problem = ProblemSpec.paper().replace(missions=(hover_landing(),)).with_stall(True)
    models, res = fly_landing(design, gains, True, problem)
    assert models.coefficients.K_S > 0.2 and models.coefficients.K_D < 0.004
    on = landing_figures(models, res, PAPER_LIMITS.elevon)
    _, res_paper = fly_landing(design, gains, True, problem, models=models,
                               vehicle_prop_wash=False)
    paper = landing_figures(models, res_paper, PAPER_LIMITS.elevon)
    assert on.success and paper.success
    assert on.rms_attitude_error_last < 0.5 * paper.rms_attitude_error_last
    assert on.elevon_limit_time < paper.elevon_limit_time
    assert on.final_position_error < 2.5 and on.end_speed < 2.5   # on its reference
