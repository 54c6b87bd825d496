import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from daimyo_mdao.components.attitude import (
    euler_from_rotation,
    euler_to_quaternion,
    euler_to_rotation,
    quaternion_to_rotation,
    rotation_angle,
    rotation_error,
)
from daimyo_mdao.components.constants import G
from daimyo_mdao.components.design import preset_gains
from daimyo_mdao.components.flight.controller import CascadedController, gains_array
from daimyo_mdao.components.flight.disturbances import Disturbances, DisturbanceSamples
from daimyo_mdao.components.flight.emulator import Emulator
from daimyo_mdao.components.flight.emulator_types import (
    Airframe,
    CrashBounds,
    EmulatorSettings,
)
from daimyo_mdao.components.flight.plant import LFAeroModel
from daimyo_mdao.components.trajectory.analytic import hermite_reference
from daimyo_mdao.components.trajectory.lf_model import (
    LFCoefficients,
    lf_force_torque,
    rotation_matrix,
)
from daimyo_mdao.components.trajectory.reference import ReferenceTrajectory
from daimyo_mdao.errors import BadInputError

sys.path.insert(0, str(Path(__file__).parent))
from emulator_baselines import OpenLoopController, SolveIVPEmulator  # noqa: E402
from emulator_refs import accelerating_turn, climbing_weave  # noqa: E402

C = LFCoefficients.from_paper("baseline")
PAPER_GAINS = gains_array(preset_gains("baseline"))
STIFF_GAINS = np.array([2000.0, 40.0, 2000.0, 0.8, 4.0, 0.8])


# ------------------------------------------------------------------------- helpers
class ZeroAero:
    """No aerodynamics at all: thrust and gravity only (known closed-form motion)."""

    def force_torque(self, v_local, omega_local, delta):
        return np.zeros_like(v_local), np.zeros_like(v_local)


class NaNAero(ZeroAero):
    def force_torque(self, v_local, omega_local, delta):
        f, t = super().force_torque(v_local, omega_local, delta)
        return f * np.nan, t


class ConstantCommand:
    """Controller that commands a fixed input from the first sample on."""

    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)

    def reset(self, gains, ref):
        return {}

    def command(self, meas, ref, ref_next, gains, state):
        return np.repeat(self.u[:, None], meas.p.shape[1], axis=1)


def hover_reference(T=1.0, z=10.0, thrust=0.0, n=51):
    """Constant vertical (nose-up) attitude at rest: body x along +z."""
    t = np.linspace(0.0, T, n)
    xi = np.zeros((n, 12))
    xi[:, 2] = z
    xi[:, 5] = -np.pi / 2
    u = np.zeros((n, 4))
    u[:, :2] = 0.5 * thrust
    zeros = np.zeros((n, 3))
    return ReferenceTrajectory("hover", t, xi, u, zeros, zeros, float(T), float(thrust * T))


def trim_cruise(V=27.0, T=2.0, n=101):
    """Steady level flight of the LF model: tan(theta) = -m g / (K_L V^2), K_D = 0 thrust."""
    theta = math.atan(-C.m * G / (C.K_L * V * V))
    vx, vz = math.cos(theta) * V, math.sin(theta) * V
    # force balance along global x: cos(th) (T - K_D vx V) + sin(th) (-K_L vz V) = 0
    thrust = C.K_D * vx * V + C.K_L * vz * V * math.tan(theta)
    t = np.linspace(0.0, T, n)
    xi = np.zeros((n, 12))
    xi[:, 0] = V * t
    xi[:, 2] = 100.0
    xi[:, 5] = theta
    xi[:, 6] = V
    u = np.zeros((n, 4))
    u[:, :2] = 0.5 * thrust
    zeros = np.zeros((n, 3))
    return ReferenceTrajectory("cruise", t, xi, u, zeros, zeros, float(T), float(thrust * T))


def lf_emulator(disturbances=None, controller=None, emulator=Emulator, **kw):
    return emulator(LFAeroModel(C), Airframe.from_lf(C), controller or CascadedController(C),
                    Disturbances.none() if disturbances is None else disturbances, **kw)


# ------------------------------------------------------------------------- attitude
def test_attitude_representations_agree():
    rng = np.random.default_rng(1)
    q = rng.uniform(-3, 3, size=(3, 50))
    r_e = euler_to_rotation(*q)
    r_q = quaternion_to_rotation(euler_to_quaternion(*q))
    np.testing.assert_allclose(r_e, r_q, atol=1e-12)
    # same convention as the trajectory helper's rotation_matrix
    np.testing.assert_allclose(np.moveaxis(r_e, 2, 0), rotation_matrix(q.T), atol=1e-12)
    # Euler angles back, on the branch closest to a shifted copy of themselves
    back = euler_from_rotation(r_e, near=q + 0.1)
    np.testing.assert_allclose(euler_to_rotation(*back), r_e, atol=1e-10)
    np.testing.assert_allclose(back, q, atol=1e-9)
    # the other branch (psi + pi, pi - phi, theta + pi) is the same rotation
    other = np.array([q[0] + np.pi, np.pi - q[1], q[2] + np.pi])
    np.testing.assert_allclose(euler_to_rotation(*other), r_e, atol=1e-12)
    np.testing.assert_allclose(euler_from_rotation(r_e, near=other), other, atol=1e-9)


def test_rotation_error_small_angle_is_rotation_vector():
    r0 = euler_to_rotation(np.array([0.3]), np.array([0.2]), np.array([-0.4]))
    rv = np.array([1e-3, -2e-3, 0.5e-3])
    # R = R0 exp(hat(rv)) with exp ~ I + hat(rv) for small rv
    hat = np.array([[0, -rv[2], rv[1]], [rv[2], 0, -rv[0]], [-rv[1], rv[0], 0]])
    from scipy.linalg import expm
    r1 = (r0[:, :, 0] @ expm(hat))[:, :, None]
    np.testing.assert_allclose(rotation_error(r0, r1)[:, 0], rv, rtol=1e-5)
    assert rotation_angle(r0, r1)[0] == pytest.approx(np.linalg.norm(rv), rel=1e-6)


# ------------------------------------------------------------------------- models
def test_lf_aero_model_matches_flatness_forces():
    rng = np.random.default_rng(2)
    n = 20
    xi = np.zeros((n, 12))
    xi[:, 3:6] = rng.uniform(-1, 1, (n, 3))
    xi[:, 6:9] = rng.uniform(-20, 20, (n, 3))
    xi[:, 9:12] = rng.uniform(-1, 1, (n, 3))
    u = np.column_stack([rng.uniform(0, 10, (n, 2)), rng.uniform(-0.2, 0.2, (n, 2))])
    f_glob, tau = lf_force_torque(xi, u, C)
    r = rotation_matrix(xi[:, 3:6])
    v_loc = np.einsum("nji,nj->ni", r, xi[:, 6:9])
    f_a, t_a = LFAeroModel(C).force_torque(v_loc, xi[:, 9:12], u[:, 2:4])
    f_loc = f_a.copy()
    f_loc[:, 0] += u[:, 0] + u[:, 1]
    t_a[:, 2] += C.lT_y * (u[:, 1] - u[:, 0])
    np.testing.assert_allclose(np.einsum("nij,nj->ni", r, f_loc), f_glob, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(t_a, tau, rtol=1e-12, atol=1e-12)
    rows_f, rows_t = LFAeroModel(C).force_torque_rows(v_loc.T, xi[:, 9:12].T, u[:, 2:4].T)
    np.testing.assert_allclose(rows_f.T, f_a, atol=1e-12)


def test_airframe_validation():
    with pytest.raises(BadInputError):
        Airframe(m=1.0, inertia=np.diag([1.0, -1.0, 1.0]), lT_y=0.3)
    with pytest.raises(BadInputError):
        Airframe(m=0.0, inertia=np.eye(3), lT_y=0.3)
    a = Airframe.from_geometry({"m": 2.0, "I_xx": 0.1, "I_yy": 0.2, "I_zz": 0.3, "lT_y": 0.3})
    np.testing.assert_allclose(np.diag(a.inertia), [0.1, 0.2, 0.3])


# ------------------------------------------------------------------------- dynamics
def test_open_loop_trimmed_cruise_stays_on_the_line():
    # closed-form solution: steady level flight at the phi-theory trim
    ref = trim_cruise()
    res = lf_emulator(controller=OpenLoopController()).fly([ref], PAPER_GAINS, record=True)
    assert res.all_success
    xi = res.xi[0][0, 0]
    t = res.t[0]
    np.testing.assert_allclose(xi[:, 0], 27.0 * t, atol=1e-9)
    np.testing.assert_allclose(xi[:, 2], 100.0, atol=1e-9)
    np.testing.assert_allclose(xi[:, 5], ref.xi[0, 5], atol=1e-10)
    assert res.thrust_integral[0, 0, 0] == pytest.approx(ref.thrust_integral, rel=1e-12)


@pytest.mark.parametrize("hold", ["foh", "zoh"])
def test_first_order_hold_with_one_sample_delay(hold):
    # Vertical vehicle without aerodynamics: v_z(t) is the integral of T(t)/m - g.
    m, dt, T = 2.0, 0.01, 0.5
    t0, t1 = 10.0, 30.0                       # total thrust before / commanded
    ref = hover_reference(T=T, thrust=t0)
    em = Emulator(ZeroAero(), Airframe(m=m, inertia=np.diag([0.1, 0.1, 0.1]), lT_y=0.3),
                  ConstantCommand([0.5 * t1, 0.5 * t1, 0.0, 0.0]), Disturbances.none(),
                  EmulatorSettings(hold=hold), CrashBounds(max_position_error=100.0))
    res = em.fly([ref], PAPER_GAINS, record=True)
    xi = res.xi[0][0, 0]
    a1 = t1 / m - G
    if hold == "foh":
        # the command reaches the actuators one period later, linearly ramped
        v1 = (t0 + t1) * dt / (2 * m) - G * dt
        z1 = t0 * dt**2 / (2 * m) + (t1 - t0) * dt**2 / (6 * m) - G * dt**2 / 2
        v_end = v1 + a1 * (T - dt)
        z_end = z1 + v1 * (T - dt) + 0.5 * a1 * (T - dt) ** 2
        thrust = 0.5 * (t0 + t1) * dt + t1 * (T - dt)
        rate = 2 * (0.5 * (t1 - t0)) ** 2 / dt
        np.testing.assert_allclose(res.u[0][0, 0][:3, 0], [0.5 * t0, 0.5 * t1, 0.5 * t1])
    else:
        v_end, z_end = a1 * T, 0.5 * a1 * T**2
        thrust = t1 * T
        rate = 0.0
    assert xi[-1, 8] == pytest.approx(v_end, rel=1e-10)
    assert xi[-1, 2] - 10.0 == pytest.approx(z_end, rel=1e-9)
    assert res.thrust_integral[0, 0, 0] == pytest.approx(thrust, rel=1e-12)
    if hold == "foh":
        assert res.input_rate_integral[0, 0, 0] == pytest.approx(rate, rel=1e-12)


def test_mission_ending_between_samples_ends_at_T():
    # T = 0.505 s is not a multiple of the 10 ms period: the last period is shortened
    ref = hover_reference(T=0.505, thrust=0.0)
    em = Emulator(ZeroAero(), Airframe(m=2.0, inertia=np.eye(3) * 0.1, lT_y=0.3),
                  ConstantCommand([0.0, 0.0, 0.0, 0.0]), Disturbances.none())
    res = em.fly([ref], PAPER_GAINS, record=True)
    assert res.t[0][-1] == pytest.approx(0.505)
    assert res.xi[0][0, 0][-1, 8] == pytest.approx(-G * 0.505, rel=1e-12)


def test_halving_the_step_changes_the_thrust_integral_by_less_than_0p1_percent():
    refs = [accelerating_turn(C), climbing_weave(C)]
    out = {}
    default = EmulatorSettings().substeps
    for sub in (default, 2 * default):          # the default step and its half
        em = lf_emulator(Disturbances(), settings=EmulatorSettings(substeps=sub))
        out[sub] = em.fly(refs, STIFF_GAINS, n_samples=4, seed=3)
        assert out[sub].all_success
    rel = np.abs(out[default].thrust_integral / out[2 * default].thrust_integral - 1.0)
    assert np.max(rel) < 1e-3


# ------------------------------------------------------------------------- crashes
def test_crash_detection_reasons():
    air = Airframe(m=2.0, inertia=np.diag([0.02, 0.02, 0.03]), lT_y=0.35)
    hover = 2.0 * G

    def fly(ref, u, aero=ZeroAero(), bounds=None, record=False):
        em = Emulator(aero, air, ConstantCommand(u), Disturbances.none(), bounds=bounds)
        return em.fly([ref], PAPER_GAINS, record=record)

    low = hover_reference(T=2.0, z=1.0, thrust=hover)
    high = hover_reference(T=2.0, z=100.0, thrust=hover)
    r = fly(low, [0.0, 0.0, 0.0, 0.0], bounds=CrashBounds(ground_z=-0.5))
    assert r.crash_reason[0, 0, 0] == 2 and not r.all_success
    # the paper's missions have no ground (their z = 0 is a mission frame's origin): the
    # same fall is lost only by the position bound
    assert CrashBounds().ground_z == -math.inf
    r = fly(hover_reference(T=3.0, z=1.0, thrust=hover), [0.0, 0.0, 0.0, 0.0], record=True)
    assert r.crash_reason[0, 0, 0] == 5
    # the record ends at the crash: the crash sample is the true state, NaN after it
    k = int(round(r.crash_time[0, 0, 0] / 0.01))
    z = r.xi[0][0, 0, :, 2]
    assert np.all(np.isfinite(z[: k + 1])) and np.all(np.isnan(z[k + 1:]))
    # free fall, less the hover thrust that the first-order hold ramps out over 10 ms
    assert z[k] == pytest.approx(1.0 - 0.5 * G * (k * 0.01) ** 2, abs=0.15)
    assert np.all(np.isnan(r.u[0][0, 0, k + 1:])) and np.all(np.isnan(r.v_air[0][0, 0, k + 1:]))
    # free fall to the position bound takes sqrt(2 * bound / g) (2.02 s for 20 m)
    high = hover_reference(T=3.0, z=100.0, thrust=hover)
    r = fly(high, [0.0, 0.0, 0.0, 0.0])
    assert r.crash_reason[0, 0, 0] == 5
    bound = CrashBounds().max_position_error
    assert r.crash_time[0, 0, 0] == pytest.approx(math.sqrt(2 * bound / G), abs=0.02)
    r = fly(high, [0.5 * hover, 0.5 * hover, 0.0, 0.0], aero=NaNAero())
    assert r.crash_reason[0, 0, 0] == 1
    # differential thrust spins the vertical vehicle about its thrust (x) axis ... about z
    r = fly(high, [25.0, 0.0, 0.0, 0.0])
    assert r.crash_reason[0, 0, 0] == 4
    r = fly(high, [0.5 * hover + 2.4, 0.5 * hover - 2.4, 0.0, 0.0])
    assert r.crash_reason[0, 0, 0] == 3
    assert "attitude departure" in r.crash_summary()
    assert np.isnan(r.thrust_integral[0, 0, 0])


# ------------------------------------------------------------------------- stochasticity
def test_disturbances_validation_and_none():
    assert Disturbances.none().is_deterministic
    assert not Disturbances().is_deterministic
    with pytest.raises(BadInputError):
        Disturbances(wind=-1.0)
    with pytest.raises(BadInputError):
        Disturbances(turbulence_time=0.0)
    with pytest.raises(BadInputError):
        Disturbances(cog_offset=(0.0, 0.0))


def test_disturbance_samples_are_common_random_numbers():
    d = Disturbances()
    a = DisturbanceSamples.draw(d, 2, 3, 100, seed=7, dt=0.01)
    b = DisturbanceSamples.draw(d, 2, 3, 100, seed=7, dt=0.01)
    longer = DisturbanceSamples.draw(d, 2, 3, 250, seed=7, dt=0.01)
    more = DisturbanceSamples.draw(d, 2, 5, 100, seed=7, dt=0.01)
    other = DisturbanceSamples.draw(d, 2, 3, 100, seed=8, dt=0.01)
    for f in dataclasses.fields(DisturbanceSamples):
        x, y = getattr(a, f.name), getattr(b, f.name)
        np.testing.assert_array_equal(x, y)
        assert not np.array_equal(x, getattr(other, f.name)) or not np.any(x)
        # a longer mission extends the time series without changing their start
        z = getattr(longer, f.name)
        np.testing.assert_array_equal(x, z[: x.shape[0]] if z.ndim == 3 else z)
        # more samples leave the first ones unchanged (pair m * S + s)
        w = getattr(more, f.name)
        idx = [0, 1, 2, 5, 6, 7]
        np.testing.assert_array_equal(x, w[..., idx])


def test_disturbance_statistics():
    d = Disturbances()
    s = DisturbanceSamples.draw(d, 1, 4000, 200, seed=0, dt=0.01)
    assert np.std(s.wind[0]) == pytest.approx(d.wind, rel=0.05)
    assert np.std(s.thrust_scale) == pytest.approx(d.thrust_scale, rel=0.05)
    assert np.std(s.gust[150]) == pytest.approx(d.turbulence, rel=0.05)
    # first-order Gauss-Markov: correlation exp(-dt / tau) per step
    g = s.gust[:, 0, :]
    lag = 50
    corr = np.mean(g[100] * g[100 + lag]) / np.mean(g[100] ** 2)
    assert corr == pytest.approx(math.exp(-lag * 0.01 / d.turbulence_time), abs=0.05)
    assert np.std(s.noise[:, 3, :]) == pytest.approx(d.noise_attitude, rel=0.05)
    none = DisturbanceSamples.draw(Disturbances.none(), 1, 3, 10, seed=0, dt=0.01)
    assert not np.any(none.gust) and not np.any(none.noise) and np.all(none.mass_scale == 1.0)


# ------------------------------------------------------------------------- bookkeeping
def test_flight_layout_matches_individual_flights():
    refs = [climbing_weave(C, T=1.5), accelerating_turn(C, T=2.3)]   # different lengths
    gains = np.array([STIFF_GAINS, [1500.0, 30.0, 500.0, 0.5, 2.0, 0.2]])
    em = lf_emulator(Disturbances())
    res = em.fly(refs, gains, n_samples=3, seed=11)
    assert res.success.shape == (2, 3, 2) and res.all_success
    assert res.n_flight_steps == 3 * 2 * (150 + 230)
    for m in range(2):
        for g in range(2):
            one = em.fly([refs[m]], gains[g], n_samples=3, seed=11, mission_ids=[m])
            np.testing.assert_allclose(one.thrust_integral[0, :, 0],
                                       res.thrust_integral[m, :, g], rtol=1e-9)
            np.testing.assert_allclose(one.rms_position_error[0, :, 0],
                                       res.rms_position_error[m, :, g], rtol=1e-6)
    again = em.fly(refs, gains, n_samples=3, seed=11)
    np.testing.assert_array_equal(again.thrust_integral, res.thrust_integral)


def test_record_and_reference_branch():
    ref = accelerating_turn(C, T=2.0)
    res = lf_emulator().fly([ref], PAPER_GAINS, record=True)
    xi, u, t = res.xi[0], res.u[0], res.t[0]
    assert xi.shape == (1, 1, t.size, 12) and u.shape == (1, 1, t.size, 4)
    # flown Euler angles on the reference's branch: close to the reference everywhere
    ref_q = np.column_stack([np.interp(t, ref.t, ref.xi[:, j]) for j in range(3, 6)])
    assert np.max(np.abs(xi[0, 0, :, 3:6] - ref_q)) < 1e-3
    assert np.all(u >= [0, 0, -0.27, -0.27]) and np.all(u <= [25, 25, 0.27, 0.27])


def test_bad_inputs():
    em = lf_emulator()
    ref = hermite_reference([0, 0, 100], [27, 0, 0], [50, 0, 100], [27, 0, 0], 1.85, C)
    with pytest.raises(BadInputError):
        em.fly([ref], np.zeros(5))
    with pytest.raises(BadInputError):
        em.fly([ref], PAPER_GAINS, n_samples=0)
    with pytest.raises(BadInputError):
        em.fly([], PAPER_GAINS)
    with pytest.raises(BadInputError):
        EmulatorSettings(substeps=0)


# ------------------------------------------------------------------------- HF plug-in
def _synthetic_surrogates(seed=0, n_train=40):
    """AeroSurrogates of random smooth coefficient fields (no AVL run needed)."""
    from daimyo_mdao.components.aero.surrogates import AeroSurrogates
    from daimyo_mdao.surrogates.kriging import KrigingArrays

    rng = np.random.default_rng(seed)
    d = 8
    xt = rng.uniform(-1.0, 1.0, (n_train, d))
    off, scale = rng.normal(0, 0.1, d), rng.uniform(0.5, 2.0, d)
    base = [(-0.03, 0.0), (0.0, 0.0), (0.3, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)]
    models = []
    for k in range(6):
        models.append(KrigingArrays(
            x_train=xt, x_offset=off, x_scale=scale, theta=rng.uniform(0.1, 2.0, d),
            beta=np.concatenate([[base[k][0]], rng.normal(0, 0.01, d)]),
            gamma=rng.normal(0, 0.01, n_train), y_offset=0.0, y_scale=1.0, trend="linear"))
    return AeroSurrogates(models=tuple(models), lower=-np.ones(d), upper=np.ones(d),
                          S=0.3, b=1.0, c=0.3)


def test_fast_surrogate_model_equals_hf_force_torque():
    from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel
    from daimyo_mdao.components.aero.surrogates import hf_force_torque

    surr = _synthetic_surrogates()
    fast = KrigingAeroModel(surr)
    rng = np.random.default_rng(3)
    v = rng.normal(0, 1, (200, 3)) * [5, 2, 4] + [20, 0, -2]
    v[0] = 0.0                                       # |v| = 0 must not give NaN
    w = rng.normal(0, 0.5, (200, 3))
    dl = rng.uniform(-0.26, 0.26, (200, 2))
    f_ref, t_ref = hf_force_torque(surr, v, w, dl)
    f, t = fast.force_torque(v, w, dl)
    assert np.all(np.isfinite(f)) and np.all(f[0] == 0.0)
    np.testing.assert_allclose(f, f_ref, rtol=1e-8, atol=1e-9 * np.abs(f_ref).max())
    np.testing.assert_allclose(t, t_ref, rtol=1e-8, atol=1e-9 * np.abs(t_ref).max())


def test_hf_surrogates_plug_into_the_emulator():
    from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel

    surr = _synthetic_surrogates()
    ref = hermite_reference([0, 0, 100], [20, 0, 0], [40, 0, 100], [20, 0, 0], 2.0, C)
    res = {}
    for name, aero in (("plain", surr), ("fast", KrigingAeroModel(surr))):
        em = Emulator(aero, Airframe.from_lf(C), OpenLoopController(), Disturbances.none())
        res[name] = em.fly([ref], PAPER_GAINS, record=True)
    np.testing.assert_allclose(res["fast"].xi[0], res["plain"].xi[0], rtol=1e-7, atol=1e-7)


def test_rk4_agrees_with_an_adaptive_reference_integrator():
    ref = climbing_weave(C, T=1.0)
    out = {}
    for integ, em in (("rk4", lf_emulator(Disturbances())),
                      ("scipy", lf_emulator(Disturbances(), emulator=SolveIVPEmulator,
                                            rtol=1e-9))):
        out[integ] = em.fly([ref], STIFF_GAINS, n_samples=1, seed=2, record=True)
    assert out["rk4"].thrust_integral[0, 0, 0] == pytest.approx(
        out["scipy"].thrust_integral[0, 0, 0], rel=1e-5)
    np.testing.assert_allclose(out["rk4"].xi[0][..., :3], out["scipy"].xi[0][..., :3], atol=1e-4)


#: A 3 m position bound: of the gain sets below, some fly and some crash on the weave
TIGHT = CrashBounds(max_position_error=3.0)


def _mixed_gain_sets(n=12, seed=3):
    """Gain sets across the paper's box (log-uniform): some fly, some crash."""
    rng = np.random.default_rng(seed)
    lo, hi = np.log([100, 1, 10, 0.005, 0.05, 0.001]), np.log([3000, 50, 3000, 0.8, 4, 0.8])
    gains = np.exp(rng.uniform(lo, hi, size=(n, 6)))
    gains[0] = STIFF_GAINS
    return gains


def test_dropping_crashed_flights_from_the_batch_changes_no_result():
    # record=True keeps every flight in the arrays to the end (no compaction): the
    # flights that fly, the crash times and reasons must be the same to the bit
    refs = [climbing_weave(C, T=1.5), accelerating_turn(C, T=2.3)]
    gains = _mixed_gain_sets()
    em = lf_emulator(Disturbances(), bounds=TIGHT)
    kept = em.fly(refs, gains, n_samples=4, seed=5, record=True)
    dropped = em.fly(refs, gains, n_samples=4, seed=5)
    assert 0.3 < kept.success.mean() < 0.9          # crashes enough to compact, flights left
    assert dropped.n_flight_steps < kept.n_flight_steps == 4 * 12 * (150 + 230)
    for key in ("success", "crash_reason", "crash_time", "thrust_integral",
                "state_error_integral", "input_rate_integral", "rms_position_error",
                "max_attitude_error", "final_position_error"):
        np.testing.assert_array_equal(getattr(kept, key), getattr(dropped, key), err_msg=key)


def test_stop_failed_gain_sets_at_their_first_crash():
    refs = [climbing_weave(C, T=1.5), accelerating_turn(C, T=2.3)]
    gains = _mixed_gain_sets()
    em = lf_emulator(Disturbances(), bounds=TIGHT)
    full = em.fly(refs, gains, n_samples=4, seed=5)
    stop = em.fly(refs, gains, n_samples=4, seed=5, stop_failed_gain_sets=True)
    ok = full.success.all(axis=(0, 1))
    assert 0 < ok.sum() < ok.size
    # the same gain sets fly, with the same flights
    np.testing.assert_array_equal(stop.success.all(axis=(0, 1)), ok)
    np.testing.assert_array_equal(stop.thrust_integral[:, :, ok], full.thrust_integral[:, :, ok])
    assert stop.n_flight_steps < full.n_flight_steps
    for g in np.flatnonzero(~ok):
        first = np.nanmin(full.crash_time[:, :, g])
        reasons, times = stop.crash_reason[:, :, g], stop.crash_time[:, :, g]
        # the crashes of the first crash time are the same; every flight still in the
        # air then is stopped there (reason 6); flights that had landed keep their result
        crashed = (full.crash_time[:, :, g] == first)
        np.testing.assert_array_equal(reasons[crashed], full.crash_reason[:, :, g][crashed])
        assert np.all(times[~stop.success[:, :, g]] == first)
        assert np.all(np.isin(reasons[~crashed & ~stop.success[:, :, g]], [6]))
    assert "not flown: its gain set crashed" in stop.crash_summary()


def test_blas_threads_setting_changes_no_result():
    refs = [climbing_weave(C, T=1.0)]
    a = lf_emulator(Disturbances()).fly(refs, STIFF_GAINS, n_samples=3, seed=2)
    b = lf_emulator(Disturbances(), settings=EmulatorSettings(blas_threads=None)).fly(
        refs, STIFF_GAINS, n_samples=3, seed=2)
    np.testing.assert_array_equal(a.thrust_integral, b.thrust_integral)
    with pytest.raises(BadInputError, match="blas_threads"):
        EmulatorSettings(blas_threads=0)
