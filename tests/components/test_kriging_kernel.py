"""The compiled kriging kernel: its exponential, its sums, and the flights it gives."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from daimyo_mdao.components.aero import kriging_kernel
from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel
from daimyo_mdao.components.aero.surrogates import AeroSurrogates, hf_force_torque
from daimyo_mdao.surrogates.kriging import KrigingArrays

sys.path.insert(0, str(Path(__file__).resolve().parent))


def test_numba_is_installed():
    # a declared dependency: the kernel must exist on every supported installation
    assert kriging_kernel.AVAILABLE


def test_exponential_within_a_few_ulp_of_numpy():
    rng = np.random.default_rng(0)
    x = np.concatenate([[0.0, -0.0, -1e-300, -5e-324, -0.5 * np.log(2.0), -700.0],
                        -rng.exponential(3.0, 20000), -rng.uniform(0, 700, 20000),
                        -np.arange(0, 700) * np.log(2.0)])          # the reduction's edges
    got, ref = kriging_kernel.exp_nonpositive(x), np.exp(x)
    ulp = np.abs(got - ref) / np.spacing(ref)
    assert ulp.max() <= 4.0
    assert got[0] == 1.0
    # below -700 the argument is clamped: the term is negligible, not NaN or negative
    low = kriging_kernel.exp_nonpositive(np.array([-700.0, -745.2, -1e6, -np.inf]))
    assert np.all(low == np.exp(-700.0))


def _surrogates(shared: bool = True, seed: int = 0, n_train: int = 60, big: bool = False,
                theta: tuple[float, float] = (0.5, 8.0)):
    """Six random smooth kriging models over the 8 features (no AVL run).

    ``theta`` of the order of 1 sends every state through the kernel's general
    exponential; the AVL surrogates' long correlation lengths (``theta`` of 1e-3 to
    1e-2, weights of 1e5 to 1e6 that cancel) through its short series.
    """
    rng = np.random.default_rng(seed)
    d = 8
    xt = rng.uniform(-1.0, 1.0, (n_train, d))
    off, scale = rng.normal(0, 0.1, d), rng.uniform(0.5, 2.0, d)
    models = []
    for k in range(6):
        o, s = (off, scale) if shared else (off + 0.1 * k, scale * (1 + 0.1 * k))
        # big: weights of alternating sign and large size, as an ill-conditioned
        # kriging with a small nugget has them (the cancellation the kernel must keep)
        g = rng.normal(0, 1e5 if big else 0.01, n_train)
        models.append(KrigingArrays(
            x_train=xt, x_offset=o, x_scale=s, theta=rng.uniform(*theta, d),
            beta=np.concatenate([[0.1 * k], rng.normal(0, 0.01, d)]), gamma=g,
            # forces of a wing's size, moments small enough that the open-loop flight
            # below stays in the air for a while
            y_offset=0.01 * k if k < 3 else 0.0, y_scale=1.0 + k if k < 3 else 1e-4,
            trend="linear"))
    return AeroSurrogates(models=tuple(models), lower=-np.ones(d), upper=np.ones(d),
                          S=0.3, b=1.0, c=0.3)


def _states(n=300, seed=3):
    rng = np.random.default_rng(seed)
    v = rng.normal(0, 1, (n, 3)) * [5, 2, 4] + [20, 0, -2]
    w = rng.normal(0, 0.5, (n, 3))
    dl = rng.uniform(-0.26, 0.26, (n, 2))
    return v, w, dl


@pytest.mark.parametrize("theta", [(0.5, 8.0), (1e-3, 2e-2)], ids=["general", "series"])
@pytest.mark.parametrize("big", [False, True], ids=["small-weights", "cancelling-weights"])
def test_compiled_kernel_gives_the_numpy_path_and_hf_force_torque(big, theta):
    surr = _surrogates(big=big, theta=theta)
    compiled, numpy_path = KrigingAeroModel(surr), KrigingAeroModel(surr, kernel="numpy")
    assert (compiled.kernel, numpy_path.kernel) == ("compiled", "numpy")
    v, w, dl = _states()
    if theta[0] < 0.1:
        # a few states far outside the data (near-zero airspeed: huge rate features) mixed
        # in: they take the general exponential, the rest the series, in one call
        v[:5] = [1e-3, 0.0, 1e-3]
        bound = compiled._w_max @ np.abs(
            (compiled.features_rows(v.T, w.T, dl.T)[0] - compiled._off[0][:, None])
            / compiled._scale[0][:, None])
        assert np.all(bound[:, :5] > kriging_kernel._SMALL)
        assert np.all(bound[:, 5:] <= kriging_kernel._SMALL)
    f_c, t_c = compiled.force_torque(v, w, dl)
    f_n, t_n = numpy_path.force_torque(v, w, dl)
    f_r, t_r = hf_force_torque(surr, v, w, dl)
    # with small weights the paths agree to rounding; with large alternating weights the
    # kriging's own cancellation sets the floor (about eps * sum |gamma_i E_i|), the
    # same for every path (the NumPy path against the direct differences shows it too)
    tol = 1e-6 if big else 1e-11
    for got, ref in ((f_c, f_n), (t_c, t_n), (f_c, f_r), (t_c, t_r)):
        np.testing.assert_allclose(got, ref, rtol=tol, atol=tol * np.abs(ref).max())
    if big:
        floor = np.abs(f_n - f_r).max()
        assert np.abs(f_c - f_r).max() <= 10.0 * floor + 1e-300


@pytest.mark.parametrize("n_train", [1, 2, 3, 6, 61, 62])
def test_series_loop_with_any_number_of_training_points(n_train):
    # the series loop takes four training points per pass, then two; an odd count leaves
    # one over
    surr = _surrogates(theta=(1e-3, 2e-2), n_train=n_train)
    v, w, dl = _states(40)
    f_c, t_c = KrigingAeroModel(surr).force_torque(v, w, dl)
    f_n, t_n = KrigingAeroModel(surr, kernel="numpy").force_torque(v, w, dl)
    np.testing.assert_allclose(f_c, f_n, rtol=1e-11, atol=1e-11 * np.abs(f_n).max())
    np.testing.assert_allclose(t_c, t_n, rtol=1e-11, atol=1e-11 * np.abs(t_n).max())


@pytest.mark.parametrize("theta", [(0.5, 8.0), (1e-3, 2e-2)], ids=["general", "series"])
def test_each_flight_sum_is_independent_of_the_batch(theta):
    # the emulator drops crashed and landed flights from its arrays and promises that this
    # changes no result: a flight's coefficients must not depend on its place in the batch
    # (vectorised loop bodies against scalar remainders) or on the other flights (the far
    # flights are gathered before their general exponential)
    surr = _surrogates(theta=theta, big=True)
    model = KrigingAeroModel(surr)
    v, w, dl = _states(203, seed=5)
    v[:40] = [1e-3, 0.0, 1e-3]                      # far flights among near ones
    feat = model.features_rows(v.T, w.T, dl.T)[0]
    full = model.coefficients_rows(feat)
    rng = np.random.default_rng(1)
    for idx in (rng.permutation(203), np.arange(1, 203), np.arange(37, 45), np.array([2])):
        part = model.coefficients_rows(np.ascontiguousarray(feat[:, idx]))
        np.testing.assert_array_equal(part, full[:, idx])


def test_kernel_choice_and_its_errors():
    surr = _surrogates(shared=False)
    # six models with their own normalisations: "auto" keeps the NumPy path
    assert KrigingAeroModel(surr).kernel == "numpy"
    with pytest.raises(ValueError, match="8 shared features"):
        KrigingAeroModel(surr, kernel="compiled")
    with pytest.raises(ValueError, match="kernel must be"):
        KrigingAeroModel(surr, kernel="fortran")
    with pytest.raises(ValueError, match="8 features"):
        kriging_kernel.kriging_sums(np.zeros((7, 3)), np.zeros((6, 5, 7)), np.zeros((6, 5)),
                                    np.zeros((6, 7)), np.zeros((6, 5)))
    v, w, dl = _states(50)
    a = KrigingAeroModel(surr).force_torque(v, w, dl)
    b = hf_force_torque(surr, v, w, dl)
    np.testing.assert_allclose(a[0], b[0], rtol=1e-8, atol=1e-9 * np.abs(b[0]).max())


def test_emulator_flies_the_same_flights_with_either_kernel():
    from emulator_baselines import OpenLoopController

    from daimyo_mdao.components.flight.disturbances import Disturbances
    from daimyo_mdao.components.flight.emulator import Emulator
    from daimyo_mdao.components.flight.emulator_types import Airframe
    from daimyo_mdao.components.trajectory.analytic import hermite_reference
    from daimyo_mdao.components.trajectory.lf_model import LFCoefficients

    c = LFCoefficients.from_paper("baseline")
    surr = _surrogates()
    ref = hermite_reference([0, 0, 100], [20, 0, 0], [40, 0, 100], [20, 0, 0], 2.0, c)
    res = {}
    for kernel in ("numpy", "compiled"):
        em = Emulator(KrigingAeroModel(surr, kernel=kernel), Airframe.from_lf(c),
                      OpenLoopController(), Disturbances.none())
        res[kernel] = em.fly([ref], np.ones(6), record=True)
    # the uncontrolled vehicle departs (the crash ends its record): the same flight, the
    # same crash time, the same states until then
    assert np.isfinite(res["numpy"].xi[0][..., :100, :]).all()
    np.testing.assert_array_equal(res["compiled"].crash_time, res["numpy"].crash_time)
    np.testing.assert_allclose(res["compiled"].xi[0], res["numpy"].xi[0], rtol=1e-9,
                               atol=1e-9)


def test_non_finite_states_give_non_finite_sums():
    # a diverged flight must stay visibly diverged (the emulator's non-finite crash test)
    surr = _surrogates(theta=(1e-3, 2e-2))
    model = KrigingAeroModel(surr)
    feat = np.zeros((8, 6))
    feat[2, 1], feat[5, 3], feat[0, 5] = np.nan, np.inf, np.nan
    y = model.coefficients_rows(feat)
    assert np.all(np.isfinite(y[:, [0, 2, 4]]))
    assert np.all(np.isnan(y[:, [1, 5]]))
    assert not np.any(np.isfinite(y[:, 3]))


def test_emulator_settings_choose_the_kernel():
    from daimyo_mdao.components.flight.disturbances import Disturbances
    from daimyo_mdao.components.flight.emulator import build_emulator
    from daimyo_mdao.components.flight.emulator_types import Airframe, EmulatorSettings
    from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
    from daimyo_mdao.errors import BadInputError

    c = LFCoefficients.from_paper("baseline")
    surr = _surrogates(theta=(1e-3, 2e-2))
    for choice, expect in (("auto", "compiled"), ("numpy", "numpy"), ("compiled", "compiled")):
        em = build_emulator(c, Airframe.from_lf(c), surr, None, Disturbances.none(),
                            EmulatorSettings(kriging_kernel=choice))
        assert em.aero.kernel == expect
    with pytest.raises(BadInputError, match="kriging_kernel"):
        EmulatorSettings(kriging_kernel="gpu")
