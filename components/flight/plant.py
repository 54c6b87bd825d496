"""The emulated vehicle's equations of motion, and the phi-theory aerodynamics as a plant model.

The rigid body (Eq. rbd) with the aerodynamic model's force and moment, the
propellers' slipstream over the elevons when the airframe has one
(:class:`~daimyo_mdao.components.flight.emulator_types.Slipstream`, prop wash), the
thrust along body x and the differential-thrust yaw moment; the state is integrated
as position, unit quaternion, global velocity and body rates (13 rows, flights along
the columns).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from daimyo_mdao.components.attitude import (
    euler_to_quaternion,
)
from daimyo_mdao.components.constants import G
from daimyo_mdao.components.flight.disturbances import (
    DisturbanceSamples,
)
from daimyo_mdao.components.flight.emulator_types import (
    AeroModel,
    Airframe,
)


class LFAeroModel:
    """The paper's low-fidelity phi-theory aerodynamics (Eq. forces), thrust excluded.

    ``f = (-K_D vx |v|, 0, -K_L vz |v|)``,
    ``tau = (K_phi vx |v| (d2 - d1), K_theta vx |v| (d1 + d2), K_psi vx |v| (d2 - d1))``
    with ``v`` the air-relative body-frame velocity. It is the aerodynamic part
    of :func:`~daimyo_mdao.components.trajectory.lf_model.lf_force_torque` (a test checks
    the two agree), written on body-frame inputs so that it plugs into the
    emulator like the high-fidelity surrogates.

    Parameters
    ----------
    coefficients : LFCoefficients
        Any object with attributes ``K_L K_D K_phi K_theta K_psi``.
    """

    def __init__(self, coefficients: Any):
        self.coefficients = coefficients
        self._k = tuple(float(getattr(coefficients, n))
                        for n in ("K_L", "K_D", "K_phi", "K_theta", "K_psi"))

    def force_torque(
        self, v_local: np.ndarray, omega_local: np.ndarray, delta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Aerodynamic force and moment (see :class:`AeroModel`)."""
        k_l, k_d, k_phi, k_theta, k_psi = self._k
        vx, vz = v_local[:, 0], v_local[:, 2]
        speed = np.sqrt(np.sum(v_local * v_local, axis=1))
        vxs = vx * speed
        d1, d2 = delta[:, 0], delta[:, 1]
        diff = d2 - d1
        zero = np.zeros_like(vx)
        f = np.stack([-k_d * vxs, zero, -k_l * vz * speed], axis=1)
        tau = np.stack([k_phi * vxs * diff, k_theta * vxs * (d1 + d2), k_psi * vxs * diff], axis=1)
        return f, tau

    def force_torque_rows(
        self, v_local: np.ndarray, omega_local: np.ndarray, delta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Compute :meth:`force_torque` in component-first layout ``(3, n)``, ``(2, n)``.

        The emulator uses this fast path when an aerodynamic model offers it.
        """
        k_l, k_d, k_phi, k_theta, k_psi = self._k
        vx, vy, vz = v_local[0], v_local[1], v_local[2]
        speed = np.sqrt(vx * vx + vy * vy + vz * vz)
        vxs = vx * speed
        d1, d2 = delta[0], delta[1]
        diff = d2 - d1
        f = np.empty((3, vx.size))
        tau = np.empty((3, vx.size))
        f[0] = -k_d * vxs
        f[1] = 0.0
        f[2] = -k_l * vz * speed
        tau[0] = k_phi * vxs * diff
        tau[1] = k_theta * vxs * (d1 + d2)
        tau[2] = k_psi * vxs * diff
        return f, tau


class _Plant:
    """Per-flight plant parameters in component-first layout (internal)."""

    def __init__(self, airframe: Airframe, ds: DisturbanceSamples, pair: np.ndarray):
        n = pair.size
        self.mass = airframe.m * ds.mass_scale[pair]
        s = np.sqrt(ds.inertia_scale[:, pair])                     # (3, n)
        inertia = airframe.inertia[:, :, None] * s[:, None, :] * s[None, :, :]  # (3, 3, n)
        self.inertia = inertia
        self.inertia_inv = np.moveaxis(np.linalg.inv(np.moveaxis(inertia, 2, 0)), 0, 2)
        off = inertia[[0, 0, 1], [1, 2, 2]]
        self.diagonal = bool(np.all(off == 0.0))
        self.inertia_diag = np.ascontiguousarray(inertia[[0, 1, 2], [0, 1, 2]])
        self.inertia_diag_inv = 1.0 / self.inertia_diag
        self.inv_mass = 1.0 / self.mass
        self.lT_y = float(airframe.lT_y)
        self.thrust_scale = ds.thrust_scale[:, pair]
        self.force_scale = ds.force_scale[:, pair]
        self.moment_scale = ds.moment_scale[:, pair]
        self.elevon_bias = ds.elevon_bias[:, pair]
        self.cog = ds.cog_offset[:, pair]
        self.wind = ds.wind[:, pair]
        self.has_cog = bool(np.any(self.cog != 0.0))
        self.slipstream = airframe.prop_wash
        scale = ds.prop_wash_scale
        self.prop_wash_scale = np.ones(n) if scale is None else scale[pair]
        self.n = n

    def view(self, n: int) -> _Plant:
        """Parameters of the first n flights (views)."""
        return self.select(slice(0, n))

    def select(self, idx: slice | np.ndarray) -> _Plant:
        """Parameters of some flights (``idx`` indexes the flight axis)."""
        new = object.__new__(_Plant)
        for k, v in self.__dict__.items():
            setattr(new, k, v[..., idx] if isinstance(v, np.ndarray) else v)
        new.n = new.mass.size
        return new


def _derivative(x: np.ndarray, u: np.ndarray, gust: np.ndarray, aero: AeroModel,
                P: _Plant) -> np.ndarray:
    """Time derivative of the internal state ``(13, n)``: p, quaternion, v, Omega.

    Written row by row (each row a contiguous ``(n,)`` array) to keep the number
    of numpy calls and temporaries small; this function is most of the run time.
    """
    q0, q1, q2, q3 = x[3], x[4], x[5], x[6]
    # rotation matrix (local -> global) of the unit quaternion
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
    w0, w1, w2 = x[10], x[11], x[12]
    va = x[7:10] - P.wind - gust
    a0, a1, a2 = va[0], va[1], va[2]
    v_loc = np.empty((3, x.shape[1]))
    v_loc[0] = r00 * a0 + r10 * a1 + r20 * a2
    v_loc[1] = r01 * a0 + r11 * a1 + r21 * a2
    v_loc[2] = r02 * a0 + r12 * a1 + r22 * a2
    delta = u[2:4] + P.elevon_bias
    rows = getattr(aero, "force_torque_rows", None)
    if rows is not None:
        f, tau = rows(v_loc, x[10:13], delta)
    else:
        f_a, t_a = aero.force_torque(v_loc.T, x[10:13].T, delta.T)
        f, tau = np.array(f_a.T), np.array(t_a.T)
    f *= P.force_scale
    tau *= P.moment_scale
    t1 = u[0] * P.thrust_scale[0]
    t2 = u[1] * P.thrust_scale[1]
    if P.slipstream is not None:
        f_s, tau_s = P.slipstream.force_torque_rows(v_loc[0], t1, t2, delta, P.prop_wash_scale)
        f += f_s
        tau += tau_s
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
    inv_m = P.inv_mass
    out[7] = (r00 * f0 + r01 * f1 + r02 * f2) * inv_m
    out[8] = (r10 * f0 + r11 * f1 + r12 * f2) * inv_m
    out[9] = (r20 * f0 + r21 * f1 + r22 * f2) * inv_m - G
    if P.diagonal:
        jx, jy, jz = P.inertia_diag
        hx, hy, hz = jx * w0, jy * w1, jz * w2
        out[10] = (tau[0] - (w1 * hz - w2 * hy)) * P.inertia_diag_inv[0]
        out[11] = (tau[1] - (w2 * hx - w0 * hz)) * P.inertia_diag_inv[1]
        out[12] = (tau[2] - (w0 * hy - w1 * hx)) * P.inertia_diag_inv[2]
    else:
        J = P.inertia
        hx = J[0, 0] * w0 + J[0, 1] * w1 + J[0, 2] * w2
        hy = J[1, 0] * w0 + J[1, 1] * w1 + J[1, 2] * w2
        hz = J[2, 0] * w0 + J[2, 1] * w1 + J[2, 2] * w2
        b0 = tau[0] - (w1 * hz - w2 * hy)
        b1 = tau[1] - (w2 * hx - w0 * hz)
        b2 = tau[2] - (w0 * hy - w1 * hx)
        Ji = P.inertia_inv
        out[10] = Ji[0, 0] * b0 + Ji[0, 1] * b1 + Ji[0, 2] * b2
        out[11] = Ji[1, 0] * b0 + Ji[1, 1] * b1 + Ji[1, 2] * b2
        out[12] = Ji[2, 0] * b0 + Ji[2, 1] * b1 + Ji[2, 2] * b2
    out[3] = -0.5 * (q1 * w0 + q2 * w1 + q3 * w2)
    out[4] = 0.5 * (q0 * w0 + q2 * w2 - q3 * w1)
    out[5] = 0.5 * (q0 * w1 - q1 * w2 + q3 * w0)
    out[6] = 0.5 * (q0 * w2 + q1 * w1 - q2 * w0)
    return out


def _state_from_xi(xi: np.ndarray) -> np.ndarray:
    """Convert paper states (12, n) to the internal state (13, n)."""
    return np.concatenate([xi[0:3], euler_to_quaternion(xi[3], xi[4], xi[5]), xi[6:12]], axis=0)
