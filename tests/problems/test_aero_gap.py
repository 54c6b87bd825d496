"""The diagnostic plants and force comparisons of problems/aero_gap.py."""

import numpy as np
import pytest

from daimyo_mdao.components.flight.plant import LFAeroModel
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
from daimyo_mdao.problems.aero_gap import PLANTS, ModelForceAero, StalledAero, diagnostic_aero

COEFFS = LFCoefficients(m=2.0, K_L=0.3, K_D=0.02, K_phi=0.01, K_theta=0.005, K_psi=0.002,
                        I_xx=0.1, I_yy=0.05, I_zz=0.12, lT_y=0.2)


class Suction:
    """A potential-flow stand-in: lift ``0.5 V^2 sin(alpha)`` perpendicular to the air velocity.

    Its chordwise part ``0.5 v_z^2`` is the leading-edge suction, forward at either sign
    of the angle of attack.
    """

    def force_torque(self, v, w, d):
        speed = np.linalg.norm(v, axis=1)
        f = np.stack([0.5 * v[:, 2] ** 2, 0.1 * v[:, 1] * speed, -0.5 * v[:, 0] * v[:, 2]],
                     axis=1)
        tau = np.stack([d[:, 0], d[:, 1], speed], axis=1)
        return f, tau


def test_diagnostic_aero_builds_the_named_plant():
    hf, lf = Suction(), LFAeroModel(COEFFS)
    assert isinstance(diagnostic_aero("hf-model-force", hf, lf), ModelForceAero)
    stalled = diagnostic_aero("hf-stall", hf, lf)
    assert isinstance(stalled, StalledAero) and stalled.k_d == COEFFS.K_D
    assert set(PLANTS) == {"hf", "lf", "hf-model-force", "hf-model-chord", "hf-stall"}
    chord = diagnostic_aero("hf-model-chord", hf, lf)
    v = np.array([[10.0, 0.5, 4.0], [3.0, -1.0, 9.0]])
    w, d = np.zeros_like(v), np.zeros((2, 2))
    f, tau = chord.force_torque(v, w, d)
    f_hf, tau_hf = hf.force_torque(v, w, d)
    f_lf, _ = lf.force_torque(v, w, d)
    np.testing.assert_array_equal(f[:, 0], f_lf[:, 0])
    np.testing.assert_array_equal(f[:, 1:], f_hf[:, 1:])
    np.testing.assert_array_equal(tau, tau_hf)
    with pytest.raises(ValueError, match="no diagnostic plant"):
        diagnostic_aero("hf", hf, lf)
    with pytest.raises(ValueError, match="k_d"):
        StalledAero(hf, -1.0)


@pytest.mark.slow
def test_force_sweep_of_the_baseline_shows_avl_suction_up_to_90_deg():
    # AVL's attached flow keeps the leading-edge suction at every angle of attack: its
    # chordwise force pulls forward beyond 10 deg and most at 90 deg, where a stalled
    # wing (and the phi-theory model) has none; at zero angle both have only drag
    from daimyo_mdao.components.design import preset_design
    from daimyo_mdao.problems.aero_gap import force_sweep
    from daimyo_mdao.problems.budget import Budget
    from daimyo_mdao.problems.emulator_check import design_models

    models = design_models(preset_design("baseline"), Budget.quick(), 0, missions=["landing"])
    sw = force_sweep(models, speed=10.0)
    c = models.coefficients
    np.testing.assert_allclose(sw.fx_lf, -c.K_D * 100.0 * np.cos(sw.alpha), rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(sw.fz_lf, -c.K_L * 100.0 * np.sin(sw.alpha), rtol=1e-12,
                               atol=1e-12)
    assert sw.fx_hf[0] < 0.0
    deg = np.degrees(sw.alpha)
    assert np.all(sw.fx_hf[deg >= 10.0] > 0.5)
    assert sw.fx_hf[-1] > 20.0 * abs(sw.fx_hf[0])
    # the stall model's pair: the same chordwise force in attached flow (the fit), the
    # same drag beyond the stall, where neither has suction left
    a = models.aero
    beyond = deg >= 15.01
    np.testing.assert_allclose(sw.fx_stalled[beyond], sw.fx_lf_stall[beyond], rtol=1e-12)
    np.testing.assert_allclose(sw.fx_stalled[beyond],
                               -a.K_D_attached * 100.0 * np.cos(sw.alpha[beyond]), rtol=1e-12)
    assert np.all(sw.fx_stalled[deg <= 8.99] == sw.fx_hf[deg <= 8.99])
    attached = deg <= 8.99
    assert np.max(np.abs(sw.fx_lf_stall[attached] - sw.fx_hf[attached])) < 0.3
    assert np.max(np.abs(sw.fx_lf[attached] - sw.fx_hf[attached])) > 0.3
    assert a.K_S > 0.2 and 0.0 < a.K_D_attached < a.K_D
