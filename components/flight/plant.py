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
from daimyo_mdao.components.flight.plant_kernel import body_rows, motion_rows
from daimyo_mdao.components.trajectory.lf_model import lf_chordwise_force


class LFAeroModel:
    """The paper's low-fidelity phi-theory aerodynamics (Eq. forces), thrust excluded.

    ``f = (-K_D vx |v| + K_S s vz^2, 0, -K_L vz |v|)`` (``s`` the stall model's share of
    attached flow; ``K_S = 0``, the paper's model, without it),
    ``tau = (K_phi vx |v| (d2 - d1), K_theta vx |v| (d1 + d2), K_psi vx |v| (d2 - d1))``
    with ``v`` the air-relative body-frame velocity. It is the aerodynamic part
    of :func:`~daimyo_mdao.components.trajectory.lf_model.lf_force_torque` (a test checks
    the two agree), written on body-frame inputs so that it plugs into the
    emulator like the high-fidelity surrogates.

    Parameters
    ----------
    coefficients : LFCoefficients
        Any object with attributes ``K_L K_D K_phi K_theta K_psi`` (and optionally ``K_S``).
    """

    def __init__(self, coefficients: Any):
        self.coefficients = coefficients
        self._k = tuple(float(getattr(coefficients, n))
                        for n in ("K_L", "K_D", "K_phi", "K_theta", "K_psi"))
        self._k_s = float(getattr(coefficients, "K_S", 0.0))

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
        f = np.stack([lf_chordwise_force(vx, vz, vxs, k_d, self._k_s), zero,
                      -k_l * vz * speed], axis=1)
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
        f[0] = lf_chordwise_force(vx, vz, vxs, k_d, self._k_s)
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


def _loads(x: np.ndarray, u: np.ndarray, v_loc: np.ndarray, delta: np.ndarray,
           aero: AeroModel, P: _Plant) -> tuple[np.ndarray, ...]:
    """Scaled aerodynamic force and moment ``(3, n)`` (slipstream included) and thrusts."""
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
    return f, tau, t1, t2


def _derivative(x: np.ndarray, u: np.ndarray, gust: np.ndarray, aero: AeroModel,
                P: _Plant) -> np.ndarray:
    """Time derivative of the internal state ``(13, n)``: p, quaternion, v, Omega.

    The elementwise rows before and after the aerodynamic model run in the compiled
    loops of :mod:`~daimyo_mdao.components.flight.plant_kernel` (bit for bit the
    NumPy passes; this function is most of the run time outside the aerodynamic
    model).
    """
    n = x.shape[1]
    rot = np.empty((9, n))
    v_loc = np.empty((3, n))
    delta = np.empty((2, n))
    body_rows(x, P.wind, gust, u, P.elevon_bias, rot, v_loc, delta)
    f, tau, t1, t2 = _loads(x, u, v_loc, delta, aero, P)
    out = np.empty_like(x)
    motion_rows(x, rot, f, tau, t1, t2, P.lT_y, P.cog, P.has_cog, P.inv_mass, G, P.diagonal,
                P.inertia_diag, P.inertia_diag_inv, P.inertia, P.inertia_inv, out)
    return out


def _state_from_xi(xi: np.ndarray) -> np.ndarray:
    """Convert paper states (12, n) to the internal state (13, n)."""
    return np.concatenate([xi[0:3], euler_to_quaternion(xi[3], xi[4], xi[5]), xi[6:12]], axis=0)
