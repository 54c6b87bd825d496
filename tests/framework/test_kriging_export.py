"""Exported kriging arrays reproduce SMT's predictions (numpy and CasADi)."""

import warnings

import numpy as np
import pytest
from smt.surrogate_models import GPX, KRG

from daimyo_mdao.surrogates.kriging import (
    KrigingArrays,
    casadi_function,
    export_smt,
    predict,
    predict_many,
    stack,
    unstack,
)

RTOL = 1e-8  # the contract: agreement with SMT's predict_values to 1e-8 relative


def _data(n=40, d=4, seed=0):
    rng = np.random.default_rng(seed)
    scale = np.array([1.0, 3.0, 0.2, 10.0])[:d]
    x = rng.uniform(-1.0, 1.0, (n, d)) * scale + 0.5
    y = np.sin(x @ (np.arange(1, d + 1) / scale) / 3.0) + 0.3 * (x[:, 0] / scale[0]) ** 2 + 2.0
    # query points inside the data and far outside it (extrapolation)
    xq = rng.uniform(-2.0, 2.0, (200, d)) * scale + 0.5
    return x, y, xq


def _train(cls, x, y, **kw):
    m = cls(print_global=False, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m.set_training_values(x, y)
        m.train()
    return m


def _rel(a, b):
    """Largest difference relative to the prediction's magnitude, floored at its spread.

    The floor keeps the measure meaningful where a prediction crosses zero:
    kriging weights of smooth data are large (|gamma| up to 1e7 for the AVL
    surrogates) and cancel, so the summation order alone (SMT's, egobox's or
    ours) moves every prediction by about 1e-16 sum |gamma_i r_i|.
    """
    floor = max(np.ptp(b), 1e-12)
    return np.max(np.abs(a - b) / np.maximum(np.abs(b), floor))


CASES = [
    (GPX, {"poly": "constant"}),
    (GPX, {"poly": "linear"}),
    (KRG, {"poly": "constant", "n_start": 1}),
    (KRG, {"poly": "linear", "n_start": 1}),
]


@pytest.mark.parametrize("cls,kw", CASES, ids=lambda c: getattr(c, "__name__", str(c)))
def test_exported_predictor_equals_smt(cls, kw):
    x, y, xq = _data()
    model = _train(cls, x, y, **kw)
    arrays = export_smt(model)
    ref = model.predict_values(xq).ravel()
    assert _rel(predict(arrays, xq), ref) < RTOL
    # the GP interpolates its (noise-free) training data
    np.testing.assert_allclose(predict(arrays, x), y, rtol=1e-6, atol=1e-6)
    # single point in, scalar out
    assert np.isclose(predict(arrays, xq[3]), ref[3], rtol=RTOL)


@pytest.mark.parametrize("cls,kw", CASES[:2] + CASES[3:],
                         ids=lambda c: getattr(c, "__name__", str(c)))
def test_casadi_expression_equals_smt(cls, kw):
    x, y, xq = _data(seed=1)
    model = _train(cls, x, y, **kw)
    fun = casadi_function([export_smt(model)])
    ref = model.predict_values(xq[:25]).ravel()
    got = np.array([float(fun(p)) for p in xq[:25]])
    assert _rel(got, ref) < RTOL


def test_predict_many_shared_and_separate_inputs():
    x, y, xq = _data(seed=2)
    y2 = np.cos(x[:, 1]) - x[:, 3] / 10.0
    m1 = export_smt(_train(GPX, x, y, poly="linear"))
    m2 = export_smt(_train(GPX, x, y2, poly="linear"))
    s = stack([m1, m2])
    assert s.shared  # same inputs and normalisation: fast path
    both = predict_many(s, xq)
    assert both.shape == (len(xq), 2)
    assert _rel(both[:, 0], predict(m1, xq)) < RTOL
    assert _rel(both[:, 1], predict(m2, xq)) < RTOL
    # a model trained on other points: general path, same answers
    xb, yb, _ = _data(seed=3)
    m3 = export_smt(_train(GPX, xb, yb, poly="linear"))
    s2 = stack([m1, m3])
    assert not s2.shared
    got = predict_many(s2, xq)
    assert _rel(got[:, 1], predict(m3, xq)) < RTOL
    assert [u.theta.tolist() for u in unstack(s2)] == [m1.theta.tolist(), m3.theta.tolist()]


def test_array_round_trip_and_shape_checks():
    x, y, xq = _data(seed=4)
    m = export_smt(_train(GPX, x, y, poly="linear"))
    back = KrigingArrays.from_arrays(m.to_arrays())
    assert back.trend == "linear" and back.n_train == 40 and back.dim == 4
    np.testing.assert_array_equal(predict(back, xq), predict(m, xq))
    with pytest.raises(ValueError, match="gamma"):
        KrigingArrays(m.x_train, m.x_offset, m.x_scale, m.theta, m.beta, m.gamma[:-1],
                      m.y_offset, m.y_scale, "linear")
    with pytest.raises(ValueError, match="trend"):
        KrigingArrays(m.x_train, m.x_offset, m.x_scale, m.theta, m.beta, m.gamma,
                      m.y_offset, m.y_scale, "cubic")


def test_unsupported_models_are_refused():
    x, y, _ = _data(n=20, seed=5)
    with pytest.raises(ValueError, match="squared-exponential"):
        export_smt(_train(KRG, x, y, corr="abs_exp", n_start=1))
    with pytest.raises(ValueError, match="cannot export"):
        export_smt(object())
