"""Compiled row loops of the rigid-body right-hand side (:func:`plant._derivative`).

The emulator's state derivative is some sixty elementwise operations on ``(n,)``
rows per Runge-Kutta stage: the quaternion's rotation matrix, the air-relative
velocity in the body frame, and after the aerodynamic model the forces, moments
and the rigid body's accelerations. As NumPy passes each costs a call and a
temporary; these two loops do the same operations flight by flight, compiled by
Numba, in the same order and without fused multiply-adds or reassociation
(Numba's default floating-point semantics), so every result is bit for bit the
NumPy passes' (``tests/components/test_plant_kernel.py`` keeps the NumPy form as its
reference). Without Numba the loops run as plain Python (correct, slow).
"""

from __future__ import annotations

from daimyo_mdao.jit import cached_njit

__all__ = ["body_rows", "motion_rows"]


@cached_njit()
def body_rows(x, wind, gust, u, elevon_bias, rot, v_loc, delta):  # pragma: no cover - compiled
    """Fill the rotation matrices, body-frame air velocities and applied elevons.

    Outputs: ``rot (9, n)`` (row-major, local to global), ``v_loc (3, n)`` and
    ``delta (2, n)`` of the states ``x (13, n)``.
    """
    n = x.shape[1]
    for j in range(n):
        q0, q1, q2, q3 = x[3, j], x[4, j], x[5, j], x[6, j]
        xx, yy, zz = q1 * q1, q2 * q2, q3 * q3
        xy, xz, yz = q1 * q2, q1 * q3, q2 * q3
        wx, wy, wz = q0 * q1, q0 * q2, q0 * q3
        r00 = 1.0 - 2.0 * (yy + zz)
        r01 = 2.0 * (xy - wz)
        r02 = 2.0 * (xz + wy)
        r10 = 2.0 * (xy + wz)
        r11 = 1.0 - 2.0 * (xx + zz)
        r12 = 2.0 * (yz - wx)
        r20 = 2.0 * (xz - wy)
        r21 = 2.0 * (yz + wx)
        r22 = 1.0 - 2.0 * (xx + yy)
        rot[0, j], rot[1, j], rot[2, j] = r00, r01, r02
        rot[3, j], rot[4, j], rot[5, j] = r10, r11, r12
        rot[6, j], rot[7, j], rot[8, j] = r20, r21, r22
        a0 = (x[7, j] - wind[0, j]) - gust[0, j]
        a1 = (x[8, j] - wind[1, j]) - gust[1, j]
        a2 = (x[9, j] - wind[2, j]) - gust[2, j]
        v_loc[0, j] = r00 * a0 + r10 * a1 + r20 * a2
        v_loc[1, j] = r01 * a0 + r11 * a1 + r21 * a2
        v_loc[2, j] = r02 * a0 + r12 * a1 + r22 * a2
        delta[0, j] = u[2, j] + elevon_bias[0, j]
        delta[1, j] = u[3, j] + elevon_bias[1, j]


@cached_njit()
def motion_rows(x, rot, f, tau, t1, t2, lT_y, cog, has_cog, inv_mass, g, diagonal,
                inertia_diag, inertia_diag_inv, inertia, inertia_inv,
                out):  # pragma: no cover - compiled
    """Fill the state derivative ``out (13, n)``.

    Inputs: the aerodynamic force and moment ``f, tau (3, n)`` (scaled, slipstream
    added) and the propeller thrusts ``t1, t2 (n,)``.
    """
    n = x.shape[1]
    for j in range(n):
        f0 = f[0, j] + (t1[j] + t2[j])
        f1 = f[1, j]
        f2 = f[2, j]
        m0 = tau[0, j]
        m1 = tau[1, j]
        m2 = tau[2, j] + lT_y * (t2[j] - t1[j])
        if has_cog:
            c0, c1, c2 = cog[0, j], cog[1, j], cog[2, j]
            m0 = m0 - (c1 * f2 - c2 * f1)
            m1 = m1 - (c2 * f0 - c0 * f2)
            m2 = m2 - (c0 * f1 - c1 * f0)
        out[0, j] = x[7, j]
        out[1, j] = x[8, j]
        out[2, j] = x[9, j]
        inv_m = inv_mass[j]
        out[7, j] = (rot[0, j] * f0 + rot[1, j] * f1 + rot[2, j] * f2) * inv_m
        out[8, j] = (rot[3, j] * f0 + rot[4, j] * f1 + rot[5, j] * f2) * inv_m
        out[9, j] = (rot[6, j] * f0 + rot[7, j] * f1 + rot[8, j] * f2) * inv_m - g
        w0, w1, w2 = x[10, j], x[11, j], x[12, j]
        if diagonal:
            hx = inertia_diag[0, j] * w0
            hy = inertia_diag[1, j] * w1
            hz = inertia_diag[2, j] * w2
            out[10, j] = (m0 - (w1 * hz - w2 * hy)) * inertia_diag_inv[0, j]
            out[11, j] = (m1 - (w2 * hx - w0 * hz)) * inertia_diag_inv[1, j]
            out[12, j] = (m2 - (w0 * hy - w1 * hx)) * inertia_diag_inv[2, j]
        else:
            hx = inertia[0, 0, j] * w0 + inertia[0, 1, j] * w1 + inertia[0, 2, j] * w2
            hy = inertia[1, 0, j] * w0 + inertia[1, 1, j] * w1 + inertia[1, 2, j] * w2
            hz = inertia[2, 0, j] * w0 + inertia[2, 1, j] * w1 + inertia[2, 2, j] * w2
            b0 = m0 - (w1 * hz - w2 * hy)
            b1 = m1 - (w2 * hx - w0 * hz)
            b2 = m2 - (w0 * hy - w1 * hx)
            out[10, j] = (inertia_inv[0, 0, j] * b0 + inertia_inv[0, 1, j] * b1
                          + inertia_inv[0, 2, j] * b2)
            out[11, j] = (inertia_inv[1, 0, j] * b0 + inertia_inv[1, 1, j] * b1
                          + inertia_inv[1, 2, j] * b2)
            out[12, j] = (inertia_inv[2, 0, j] * b0 + inertia_inv[2, 1, j] * b1
                          + inertia_inv[2, 2, j] * b2)
        q0, q1, q2, q3 = x[3, j], x[4, j], x[5, j], x[6, j]
        out[3, j] = -0.5 * (q1 * w0 + q2 * w1 + q3 * w2)
        out[4, j] = 0.5 * (q0 * w0 + q2 * w2 - q3 * w1)
        out[5, j] = 0.5 * (q0 * w1 - q1 * w2 + q3 * w0)
        out[6, j] = 0.5 * (q0 * w2 + q1 * w1 - q2 * w0)
