"""The diagnostic plants and force comparisons of problems/aero_gap.py."""

import math

import numpy as np
import pytest

from daimyo_mdao.components.flight.plant import LFAeroModel
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
from daimyo_mdao.problems.aero_gap import (
    PLANTS,
    STALL_ANGLE,
    STALL_WIDTH,
    ModelForceAero,
    StalledAero,
    diagnostic_aero,
)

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


def _velocity(alpha_deg, speed=12.0):
    a = np.radians(np.asarray(alpha_deg, dtype=float))
    return np.stack([speed * np.cos(a), 0.3 * np.ones_like(a), speed * np.sin(a)], axis=1)


def test_stalled_aero_is_avl_below_the_blend_and_the_model_chordwise_force_beyond():
    plant = StalledAero(Suction(), LFAeroModel(COEFFS))
    lo, hi = math.degrees(STALL_ANGLE - STALL_WIDTH), math.degrees(STALL_ANGLE + STALL_WIDTH)
    alpha = np.array([0.0, 3.0, lo - 0.01, -(lo - 0.5), hi + 0.01, 40.0, 90.0, -60.0, 150.0])
    v = _velocity(alpha)
    w = np.zeros_like(v)
    d = np.tile([0.05, -0.02], (alpha.size, 1))
    f, tau = plant.force_torque(v, w, d)
    f_avl, tau_avl = Suction().force_torque(v, w, d)
    f_lf, _ = LFAeroModel(COEFFS).force_torque(v, w, d)
    below = np.abs(alpha) < lo
    np.testing.assert_array_equal(f[below], f_avl[below])               # the same bits
    np.testing.assert_array_equal(f[~below, 0], f_lf[~below, 0])        # no suction left
    np.testing.assert_array_equal(f[:, 1:], f_avl[:, 1:])               # normal, side: AVL's
    np.testing.assert_array_equal(tau, tau_avl)
    # beyond stall the chordwise force is a drag (no forward suction), AVL's pulls forward
    beyond = (np.abs(alpha) > hi) & (np.abs(alpha) <= 90.0)
    assert np.all(f[beyond, 0] <= 0.0) and np.all(f_avl[beyond, 0] > 1.0)


def test_stalled_aero_blend_is_monotone_continuous_and_symmetric():
    plant = StalledAero(Suction(), LFAeroModel(COEFFS))
    alpha = np.linspace(0.0, 30.0, 3001)
    keep = plant.attached(_velocity(alpha))
    assert keep[0] == 1.0 and keep[-1] == 0.0
    assert np.all(np.diff(keep) <= 0.0)
    assert np.max(np.abs(np.diff(keep))) < 3e-3                          # no jump
    mid = np.argmin(np.abs(alpha - math.degrees(STALL_ANGLE)))
    assert keep[mid] == pytest.approx(0.5, abs=1e-3)
    np.testing.assert_array_equal(keep, plant.attached(_velocity(-alpha)))


def test_diagnostic_aero_builds_the_named_plant():
    hf, lf = Suction(), LFAeroModel(COEFFS)
    assert isinstance(diagnostic_aero("hf-model-force", hf, lf), ModelForceAero)
    assert isinstance(diagnostic_aero("hf-stall", hf, lf), StalledAero)
    assert set(PLANTS) == {"hf", "lf", "hf-model-force", "hf-stall"}
    with pytest.raises(ValueError, match="no diagnostic plant"):
        diagnostic_aero("hf", hf, lf)
    with pytest.raises(ValueError, match="stall_width"):
        StalledAero(hf, lf, stall_angle=0.01, stall_width=0.02)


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
    assert np.all(sw.fx_stalled[deg >= 15.01] == sw.fx_lf[deg >= 15.01])
    assert np.all(sw.fx_stalled[deg <= 8.99] == sw.fx_hf[deg <= 8.99])
