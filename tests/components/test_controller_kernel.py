"""The compiled controller loop gives the NumPy form's commands and state bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from emulator_refs import accelerating_turn, climbing_weave
from libm import assert_same, numpy_matches_libm

from daimyo_mdao.components.attitude import euler_to_rotation
from daimyo_mdao.components.constants import G
from daimyo_mdao.components.flight import controller_kernel
from daimyo_mdao.components.flight.controller import CascadedController, ControllerSettings
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.flight.emulator import Emulator
from daimyo_mdao.components.flight.emulator_types import Airframe, Measurement
from daimyo_mdao.components.flight.plant import LFAeroModel
from daimyo_mdao.components.flight.reference_grid import ReferenceSample
from daimyo_mdao.components.trajectory.flat_maps import attitude_thrust_from_force
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
from daimyo_mdao.errors import BadInputError

C0 = LFCoefficients.from_paper("baseline")
#: The same vehicle with a slipstream (prop wash in the prediction and the allocation).
C_WASH = dataclasses.replace(C0, kappa=0.004, K_muT=0.003)
#: The same vehicle with the stall model's suction (the chordwise force and the thrust map).
C_STALL = dataclasses.replace(C0, K_D=0.0026, K_S=0.38)
GAINS = np.array([1294.0, 12.5, 2000.0, 0.51, 0.13, 0.0])

pytestmark = pytest.mark.skipif(not controller_kernel.AVAILABLE, reason="numba not installed")

#: The loop calls the C library's sin, cos and atan2: bit for bit where NumPy does too.
EXACT = numpy_matches_libm("sin", "cos", "atan2")


def _same(a, b, err_msg=""):
    """Bit patterns equal on processors where NumPy calls the C library, else close."""
    assert_same(a, b, EXACT, err_msg=err_msg)


def _bits(a: np.ndarray) -> np.ndarray:
    """The float64 bit patterns (so that -0.0 differs from 0.0 and NaNs compare equal)."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def _random_case(rng: np.random.Generator, n: int):
    """Measurements, references, gains and controller state of ``n`` varied flights."""
    def vec(scale):
        return rng.normal(size=(3, n)) * scale

    v = vec(6.0) + np.array([[12.0], [0.0], [0.0]])
    v[:, :5] = 0.0                                   # hover: zero airspeed
    v_air = v + vec(0.5)
    v_air[:, 5:8] = 0.0
    acc = vec(2.0)
    psi = rng.uniform(-np.pi, np.pi, n)
    # the attitude that produces the reference's force (flat map), so that the commands
    # mostly stay inside the limits, then small tracking errors
    f = C0.m * (acc + np.array([[0.0], [0.0], [G]]))
    phi, theta, _ = attitude_thrust_from_force(f.T, psi, v_air.T, C0)
    q = np.stack([psi, phi, theta])
    p, omega = vec(3.0), vec(0.3)
    qm = q + vec(0.002)
    meas = Measurement(p=p, R=euler_to_rotation(*qm), v=v, omega=omega, v_air=v_air)
    qr = q.copy()
    p_ref = p + vec(0.3)
    p_ref[:, 20:40] += 15.0                          # far off: the feedback limit acts
    qr[1, 8:12] = np.nan                             # ill-defined references: NaN fallbacks
    ref = ReferenceSample(p=p_ref, q=qr, v=v + vec(0.2), omega=omega + vec(0.01),
                          u=np.zeros((4, n)), acc=acc, omega_dot=vec(0.3),
                          R=euler_to_rotation(*qr))
    gains = (np.array([1294.0, 12.5, 2000.0, 0.51, 0.13, 0.3])[:, None]
             * rng.uniform(0.0, 1.5, (6, n)))
    gains[5, :10] = 0.0                              # kp_i = 0: the integral clamp's floor
    state = {
        "gamma_p": vec(0.5), "gamma_q": vec(2e-4), "phi": q[1] + rng.normal(size=n) * 0.01,
        "theta": q[2] + rng.normal(size=n) * 0.01,
        "u_applied": np.stack([rng.uniform(0, 25, n), rng.uniform(0, 25, n),
                               rng.uniform(-0.26, 0.26, n), rng.uniform(-0.26, 0.26, n)]),
        "trim": rng.uniform(-0.1, 0.1, n), "sat_thrust": (rng.random(n) < 0.2) * 1.0,
        "sat_elevon": (rng.random(n) < 0.2) * 1.0, "acc_limited": (rng.random(n) < 0.2) * 1.0,
    }
    return meas, ref, gains, state


@pytest.mark.parametrize("coeffs", [C0, C_WASH, C_STALL], ids=["paper", "prop_wash", "stall"])
@pytest.mark.parametrize("settings", [
    ControllerSettings(), ControllerSettings(delay_compensation=False),
    ControllerSettings(use_air_data=False)], ids=["default", "no_delay", "ground_speed"])
@pytest.mark.parametrize("trim_slope", [0.0, 0.8])
def test_commands_and_state_equal_the_numpy_form(coeffs, settings, trim_slope):
    rng = np.random.default_rng(7)
    n = 400
    meas, ref, gains, state = _random_case(rng, n)
    ref_next = ref._replace(p=ref.p + 0.1, acc=ref.acc * 1.01)
    kw = dict(settings=settings, elevon_trim=0.03, trim_alpha=0.05, trim_slope=trim_slope)
    fast = CascadedController(coeffs, **kw)
    slow = CascadedController(coeffs, kernel="numpy", **kw)
    assert (fast.kernel, slow.kernel) == ("compiled", "numpy")
    s_fast = {k: v.copy() for k, v in state.items()}
    s_slow = {k: v.copy() for k, v in state.items()}
    for _ in range(3):              # repeated periods: the integrators and flags feed back
        u_fast = fast.command(meas, ref, ref_next, gains, s_fast)
        u_slow = slow.command(meas, ref, ref_next, gains, s_slow)
        _same(u_fast, u_slow)
        for key in state:
            _same(s_fast[key], s_slow[key], err_msg=key)
    # the case exercises what it should: saturation, limits and the NaN fallbacks
    assert 0 < s_fast["sat_elevon"].sum() < n and s_fast["acc_limited"].sum() > 0
    assert np.all(np.isfinite(u_fast))


def test_strided_views_of_the_emulator_batch():
    # the emulator hands the controller views [..., :nk] of larger arrays
    rng = np.random.default_rng(3)
    meas, ref, gains, state = _random_case(rng, 50)
    fast, slow = CascadedController(C0), CascadedController(C0, kernel="numpy")
    cut = lambda a: a[..., :30]                                       # noqa: E731
    m30 = Measurement(*(cut(a) for a in meas))
    r30 = ReferenceSample(*(cut(a) for a in ref))
    s_fast = {k: v.copy() for k, v in state.items()}
    s_slow = {k: v.copy() for k, v in state.items()}
    u_fast = fast.command(m30, r30, r30, cut(gains), {k: cut(v) for k, v in s_fast.items()})
    u_slow = slow.command(m30, r30, r30, cut(gains), {k: cut(v) for k, v in s_slow.items()})
    _same(u_fast, u_slow)
    for key in state:              # written in place through the views, the rest untouched
        _same(s_fast[key], s_slow[key], err_msg=key)
        np.testing.assert_array_equal(_bits(s_fast[key][..., 30:]), _bits(state[key][..., 30:]))


@pytest.mark.parametrize("coeffs", [C0, C_WASH, C_STALL], ids=["paper", "prop_wash", "stall"])
def test_whole_flights_equal_bit_for_bit(coeffs):
    refs = [accelerating_turn(C0, T=2.0), climbing_weave(C0, T=2.0)]
    gains = np.array([GAINS, GAINS * 0.7, [2000.0, 40.0, 2000.0, 0.8, 1.0, 0.3]])
    results = []
    for kernel in ("auto", "numpy"):
        ctrl = CascadedController(coeffs, kernel=kernel, elevon_trim=0.02, trim_slope=0.5)
        em = Emulator(LFAeroModel(C0), Airframe.from_lf(C0), ctrl, Disturbances())
        results.append(em.fly(refs, gains, n_samples=4, seed=1, record=True))
    a, b = results
    assert a.success.sum() > 0
    for name in ("success", "crash_reason", "crash_time", "thrust_integral",
                 "state_error_integral", "input_rate_integral", "rms_attitude_error"):
        _same(getattr(a, name), getattr(b, name), err_msg=name)
    for ua, ub in zip(a.u, b.u):
        _same(ua, ub)


def test_unknown_kernel_is_bad_input():
    with pytest.raises(BadInputError, match="kernel"):
        CascadedController(C0, kernel="fast")
