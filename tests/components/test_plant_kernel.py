"""The compiled rigid-body rows give the NumPy passes' derivative bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from daimyo_mdao.components.constants import G
from daimyo_mdao.components.flight.disturbances import Disturbances, DisturbanceSamples
from daimyo_mdao.components.flight.emulator_types import Airframe, Slipstream
from daimyo_mdao.components.flight.plant import LFAeroModel, _derivative, _loads, _Plant
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients

C0 = LFCoefficients.from_paper("baseline")


def _numpy_derivative(x, u, gust, aero, P):
    """The right-hand side as NumPy passes (the form the compiled rows replaced)."""
    q0, q1, q2, q3 = x[3], x[4], x[5], x[6]
    xx, yy, zz = q1 * q1, q2 * q2, q3 * q3
    xy, xz, yz = q1 * q2, q1 * q3, q2 * q3
    wx, wy, wz = q0 * q1, q0 * q2, q0 * q3
    r00, r01, r02 = 1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)
    r10, r11, r12 = 2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)
    r20, r21, r22 = 2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)
    w0, w1, w2 = x[10], x[11], x[12]
    va = x[7:10] - P.wind - gust
    a0, a1, a2 = va[0], va[1], va[2]
    v_loc = np.empty((3, x.shape[1]))
    v_loc[0] = r00 * a0 + r10 * a1 + r20 * a2
    v_loc[1] = r01 * a0 + r11 * a1 + r21 * a2
    v_loc[2] = r02 * a0 + r12 * a1 + r22 * a2
    delta = u[2:4] + P.elevon_bias
    f, tau, t1, t2 = _loads(x, u, v_loc, delta, aero, P)    # shared: not NumPy rows
    f[0] += t1 + t2
    tau[2] += P.lT_y * (t2 - t1)
    f0, f1, f2 = f[0], f[1], f[2]
    if P.has_cog:
        c0, c1, c2 = P.cog[0], P.cog[1], P.cog[2]
        tau[0] -= c1 * f2 - c2 * f1
        tau[1] -= c2 * f0 - c0 * f2
        tau[2] -= c0 * f1 - c1 * f0
    out = np.empty_like(x)
    out[0:3] = x[7:10]
    out[7] = (r00 * f0 + r01 * f1 + r02 * f2) * P.inv_mass
    out[8] = (r10 * f0 + r11 * f1 + r12 * f2) * P.inv_mass
    out[9] = (r20 * f0 + r21 * f1 + r22 * f2) * P.inv_mass - G
    if P.diagonal:
        jx, jy, jz = P.inertia_diag
        hx, hy, hz = jx * w0, jy * w1, jz * w2
        out[10] = (tau[0] - (w1 * hz - w2 * hy)) * P.inertia_diag_inv[0]
        out[11] = (tau[1] - (w2 * hx - w0 * hz)) * P.inertia_diag_inv[1]
        out[12] = (tau[2] - (w0 * hy - w1 * hx)) * P.inertia_diag_inv[2]
    else:
        J, Ji = P.inertia, P.inertia_inv
        hx = J[0, 0] * w0 + J[0, 1] * w1 + J[0, 2] * w2
        hy = J[1, 0] * w0 + J[1, 1] * w1 + J[1, 2] * w2
        hz = J[2, 0] * w0 + J[2, 1] * w1 + J[2, 2] * w2
        b0 = tau[0] - (w1 * hz - w2 * hy)
        b1 = tau[1] - (w2 * hx - w0 * hz)
        b2 = tau[2] - (w0 * hy - w1 * hx)
        out[10] = Ji[0, 0] * b0 + Ji[0, 1] * b1 + Ji[0, 2] * b2
        out[11] = Ji[1, 0] * b0 + Ji[1, 1] * b1 + Ji[1, 2] * b2
        out[12] = Ji[2, 0] * b0 + Ji[2, 1] * b1 + Ji[2, 2] * b2
    out[3] = -0.5 * (q1 * w0 + q2 * w1 + q3 * w2)
    out[4] = 0.5 * (q0 * w0 + q2 * w2 - q3 * w1)
    out[5] = 0.5 * (q0 * w1 - q1 * w2 + q3 * w0)
    out[6] = 0.5 * (q0 * w2 + q1 * w1 - q2 * w0)
    return out


class _ColumnsOnly:
    """The phi-theory model offering only the ``(n, 3)`` interface."""

    def __init__(self, c):
        self._m = LFAeroModel(c)

    def force_torque(self, v, w, d):
        return self._m.force_torque(v, w, d)


def _case(seed, n):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(4, n))
    q /= np.linalg.norm(q, axis=0)
    x = np.concatenate([rng.normal(size=(3, n)), q, rng.normal(size=(3, n)) * 5 + [[15], [0], [2]],
                        rng.normal(size=(3, n))])
    u = np.concatenate([rng.uniform(0, 25, (2, n)), rng.uniform(-0.26, 0.26, (2, n))])
    return x, u, rng.normal(size=(3, n))


@pytest.mark.parametrize("inertia", ["diagonal", "full"])
@pytest.mark.parametrize("disturbed", [False, True], ids=["calm", "disturbed"])
@pytest.mark.parametrize("wash", [False, True], ids=["no-wash", "prop-wash"])
@pytest.mark.parametrize("aero", ["rows", "columns"])
def test_compiled_rows_match_the_numpy_passes_bit_for_bit(inertia, disturbed, wash, aero):
    n = 37
    x, u, gust = _case(0, n)
    x[:, 5] = np.nan                                  # a diverged flight stays diverged
    frame = Airframe.from_lf(C0)
    if inertia == "full":
        frame = dataclasses.replace(frame, inertia=frame.inertia + np.array(
            [[0, 0.001, -0.004], [0.001, 0, 0.0005], [-0.004, 0.0005, 0]]))
    if wash:
        frame = dataclasses.replace(frame, prop_wash=Slipstream(
            kappa=0.05, derivatives=Slipstream.phi_derivatives(C0), K_muT=0.001))
    dist = Disturbances() if disturbed else Disturbances.none()
    ds = DisturbanceSamples.draw(dist, 1, 50, 5, 3, 0.01)
    P = _Plant(frame, ds, np.arange(50)).view(n)       # views of longer arrays, as in flight
    assert P.diagonal == (inertia == "diagonal") and P.has_cog == disturbed
    model = LFAeroModel(C0) if aero == "rows" else _ColumnsOnly(C0)
    got = _derivative(x, u, gust, model, P)
    ref = _numpy_derivative(x, u, gust, model, P)
    assert np.isnan(got[7:, 5]).all() and np.isfinite(np.delete(got, 5, axis=1)).all()
    np.testing.assert_array_equal(got, ref)
