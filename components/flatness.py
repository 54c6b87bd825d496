"""Low-fidelity tail-sitter model (phi-theory) and its differential flatness.

The rigid-body equations (paper Eq. rbd) with the phi-theory forces and torques
(Eq. forces), and the flat maps of Appendix A that send the flat output
``sigma = (x, y, z, psi)`` and its derivatives to the state
``xi = (p_global, q, v_global, omega_local)`` and the input ``u = (T1, T2, delta1, delta2)``.

Conventions (DESIGN.md section 2)
---------------------------------
Global frame x forward, y left, z up, gravity ``-g e_z``. ``q = (psi, phi, theta)``,
``R = Rz(psi) Rx(phi) Ry(theta)`` maps body to global, ``w' = Rz^T w``,
``w'' = Rx^T w'``, ``w''' = Ry^T w'' = w_local``. Body x is the thrust axis, y the
left wing, z up. Positive theta tips the nose down (cruise theta ~ -0.05, hover
theta = -pi/2). With positive K's, Eq. (forces) makes ``delta2`` the left elevon and
``delta1`` the right one (positive = trailing edge down), ``T1`` the left propeller
and ``T2`` the right one.

The roll branch (the paper's "abrupt pi")
-----------------------------------------
The lateral-force-free model fixes the roll only up to a multiple of pi:
``f''_y = cos(phi) f'_y + sin(phi) f'_z = 0``. Both ``(phi, theta)`` and
``(phi + pi, -theta)`` give the same thrust axis; the second is the same airframe
rolled upside down, and the phi-theory forces are symmetric under that flip. The
paper's two-argument arctangent switches between them whenever ``f'_z`` changes
sign, e.g. at the start of take-off where the cubic decelerates a 10 m/s climb
harder than gravity and the required force points down. Here the roll is chosen on
one *continuous* branch: the principal (wings-level, ``|phi| <= pi/2``) value at the
first node or the one closest to ``phi_prev``, then unwrapped with period pi along
the trajectory. The pitch is the four-quadrant ``atan2`` of Eq. (T), unwrapped with
period 2 pi. The branch is a constant sign ``b = +-1`` per node inside the CasADi
expressions (``phi = atan2(-b f'_y, b f'_z)``), so values and exact Jacobians come
from the same expression; the branch is piecewise constant along a trajectory and
each branch is smooth wherever the required force has a component in the roll plane.

All CasADi functions take the coefficient vector ``c`` in the order of
:data:`COEFF_NAMES` (``LFCoefficients.to_array()``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any, Mapping

import casadi as ca
import numpy as np

from daimyo_mdao.components.constants import G
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.resources import paper_tables

#: Order of the coefficient vector used by the CasADi functions.
COEFF_NAMES: tuple[str, ...] = (
    "m", "I_xx", "I_yy", "I_zz", "lT_y", "K_L", "K_D", "K_phi", "K_theta", "K_psi",
)

#: Units of the coefficients (SI).
COEFF_UNITS: dict[str, str] = {
    "m": "kg", "I_xx": "kg*m**2", "I_yy": "kg*m**2", "I_zz": "kg*m**2", "lT_y": "m",
    "K_L": "kg/m", "K_D": "kg/m", "K_phi": "kg", "K_theta": "kg", "K_psi": "kg",
}

_STRICTLY_POSITIVE = ("m", "I_xx", "I_yy", "I_zz", "lT_y", "K_L", "K_phi", "K_theta")
# K_psi (yaw per differential elevon) may take either sign: AVL gives a small adverse
# (negative) value for some planforms, and the allocation only uses K_psi / K_phi.
_NON_NEGATIVE = ("K_D",)

#: Names of the flat-map node inputs ``z`` (15 per node).
FLAT_INPUT_NAMES: tuple[str, ...] = (
    "vx", "vy", "vz", "ax", "ay", "az", "jx", "jy", "jz", "sx", "sy", "sz",
    "psi", "psi_dot", "psi_ddot",
)

#: Names of the outputs of :func:`flat_map_casadi` (stacked in this order, 24 per node).
FLAT_OUTPUT_NAMES: tuple[str, ...] = (
    "psi", "phi", "theta", "omega_x", "omega_y", "omega_z",
    "omega_dot_x", "omega_dot_y", "omega_dot_z", "T1", "T2", "delta1", "delta2",
    "T_total", "tau_x", "tau_y", "tau_z", "v_local_x", "v_local_y", "v_local_z",
    "phi_dot", "theta_dot", "psi_dot", "speed",
)


@dataclass(frozen=True)
class LFCoefficients:
    """Mass, inertia, lever arm and phi-theory coefficients of the low-fidelity model.

    Attributes
    ----------
    m : float
        Mass [kg].
    I_xx, I_yy, I_zz : float
        Principal moments of inertia about the body axes [kg m^2].
    lT_y : float
        Lateral distance of each propeller from the symmetry plane [m].
    K_L, K_D : float
        Lift and drag coefficients of Eq. (forces) [kg/m].
    K_phi, K_theta, K_psi : float
        Roll, pitch and yaw control-moment coefficients of Eq. (forces) [kg].
    """

    m: float
    I_xx: float
    I_yy: float
    I_zz: float
    lT_y: float
    K_L: float
    K_D: float
    K_phi: float
    K_theta: float
    K_psi: float

    @classmethod
    def from_mapping(cls, d: Mapping[str, Any], allow_extra: bool = False) -> "LFCoefficients":
        """Build validated coefficients from a mapping.

        Parameters
        ----------
        d : mapping
            ``m I_xx I_yy I_zz lT_y K_L K_D K_phi K_theta K_psi`` (SI).
        allow_extra : bool
            Ignore other keys instead of refusing them (default False).

        Returns
        -------
        LFCoefficients
            The coefficients.

        Raises
        ------
        BadInputError
            A key is missing or unknown, a value is not a finite number, or breaks
            ``m, I, lT_y, K_L, K_phi, K_theta > 0`` or ``K_D >= 0`` (``K_psi`` may
            take either sign).
        """
        if not isinstance(d, Mapping):
            raise BadInputError("low-fidelity coefficients must be a JSON object / mapping")
        missing = [n for n in COEFF_NAMES if n not in d]
        if missing:
            raise BadInputError(f"missing low-fidelity coefficient(s): {', '.join(missing)}")
        extra = sorted(set(d) - set(COEFF_NAMES))
        if extra and not allow_extra:
            raise BadInputError(
                f"unknown low-fidelity coefficient(s): {', '.join(map(str, extra))} "
                f"(expected {' '.join(COEFF_NAMES)})"
            )
        vals: dict[str, float] = {}
        for n in COEFF_NAMES:
            v = d[n]
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise BadInputError(f"low-fidelity coefficient {n} must be a number, got {v!r}")
            v = float(v)
            if not math.isfinite(v):
                raise BadInputError(f"low-fidelity coefficient {n} is not finite ({v})")
            if n in _STRICTLY_POSITIVE and not v > 0.0:
                raise BadInputError(f"low-fidelity coefficient {n} must be > 0, got {v:g}")
            if n in _NON_NEGATIVE and not v >= 0.0:
                raise BadInputError(f"low-fidelity coefficient {n} must be >= 0, got {v:g}")
            vals[n] = v
        return cls(**vals)

    @classmethod
    def from_paper(cls, name: str = "baseline") -> "LFCoefficients":
        """Return the paper's Table of variables values for ``baseline`` or ``design1``."""
        tab = paper_tables()["variables"]
        if name not in ("baseline", "design1"):
            raise BadInputError(f"no paper coefficients for {name!r}; use baseline or design1")
        return cls.from_mapping({n: tab[name][n] for n in COEFF_NAMES})

    def to_dict(self) -> dict[str, float]:
        """Return the coefficients as a plain dictionary (SI)."""
        return {k: float(v) for k, v in asdict(self).items()}

    def to_array(self) -> np.ndarray:
        """Return the coefficients as a (10,) array in :data:`COEFF_NAMES` order."""
        return np.array([getattr(self, n) for n in COEFF_NAMES], dtype=float)

    @classmethod
    def from_array(cls, arr: np.ndarray) -> "LFCoefficients":
        """Inverse of :meth:`to_array` (validated)."""
        arr = np.asarray(arr, dtype=float).reshape(-1)
        if arr.size != len(COEFF_NAMES):
            raise BadInputError(f"expected {len(COEFF_NAMES)} coefficients, got {arr.size}")
        return cls.from_mapping(dict(zip(COEFF_NAMES, arr.tolist())))


# --------------------------------------------------------------------------------------
# numpy: rotations, forces, dynamics
# --------------------------------------------------------------------------------------

def rotation_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation ``R = Rz(psi) Rx(phi) Ry(theta)`` from body to global.

    Parameters
    ----------
    q : array_like, shape (..., 3)
        ``(psi, phi, theta)`` [rad].

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``R`` such that ``w_global = R @ w_local``.
    """
    q = np.asarray(q, dtype=float)
    cps, sps = np.cos(q[..., 0]), np.sin(q[..., 0])
    cph, sph = np.cos(q[..., 1]), np.sin(q[..., 1])
    cth, sth = np.cos(q[..., 2]), np.sin(q[..., 2])
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = cps * cth - sps * sph * sth
    r[..., 0, 1] = -sps * cph
    r[..., 0, 2] = cps * sth + sps * sph * cth
    r[..., 1, 0] = sps * cth + cps * sph * sth
    r[..., 1, 1] = cps * cph
    r[..., 1, 2] = sps * sth - cps * sph * cth
    r[..., 2, 0] = -cph * sth
    r[..., 2, 1] = sph
    r[..., 2, 2] = cph * cth
    return r


def rates_matrix(q: np.ndarray) -> np.ndarray:
    """Matrix ``M(q)`` with ``omega_local = M(q) @ q_dot`` (yaw-roll-pitch).

    ``omega_local = Ry^T Rx^T (0, 0, psi_dot) + Ry^T (phi_dot, 0, 0) + (0, theta_dot, 0)``.

    Parameters
    ----------
    q : array_like, shape (..., 3)
        ``(psi, phi, theta)`` [rad].

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Columns act on ``(psi_dot, phi_dot, theta_dot)``.
    """
    q = np.asarray(q, dtype=float)
    cph, sph = np.cos(q[..., 1]), np.sin(q[..., 1])
    cth, sth = np.cos(q[..., 2]), np.sin(q[..., 2])
    m = np.zeros(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = -sth * cph
    m[..., 0, 1] = cth
    m[..., 1, 0] = sph
    m[..., 1, 2] = 1.0
    m[..., 2, 0] = cth * cph
    m[..., 2, 1] = sth
    return m


def euler_rates(q: np.ndarray, omega_local: np.ndarray) -> np.ndarray:
    """Return ``q_dot = (psi_dot, phi_dot, theta_dot)`` from the body rates.

    Singular at ``cos(phi) = 0`` (knife-edge flight), as every yaw-roll-pitch set.

    Parameters
    ----------
    q : array_like, shape (..., 3)
        Attitude [rad].
    omega_local : array_like, shape (..., 3)
        Body rates [rad/s].

    Returns
    -------
    ndarray, shape (..., 3)
        ``q_dot`` [rad/s].
    """
    q = np.asarray(q, dtype=float)
    w = np.asarray(omega_local, dtype=float)
    cph, sph = np.cos(q[..., 1]), np.sin(q[..., 1])
    cth, sth = np.cos(q[..., 2]), np.sin(q[..., 2])
    psi_dot = (cth * w[..., 2] - sth * w[..., 0]) / cph
    phi_dot = cth * w[..., 0] + sth * w[..., 2]
    theta_dot = w[..., 1] - sph * psi_dot
    return np.stack([psi_dot, phi_dot, theta_dot], axis=-1)


def _inertia(c: LFCoefficients) -> np.ndarray:
    return np.array([c.I_xx, c.I_yy, c.I_zz])


def lf_force_torque(
    xi: np.ndarray, u: np.ndarray, c: LFCoefficients, wind: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Thrust-plus-aerodynamic force (global) and torque (local) of Eq. (forces).

    Parameters
    ----------
    xi : array_like, shape (..., 12)
        State ``(p, q, v_global, omega_local)``.
    u : array_like, shape (..., 4)
        ``(T1, T2, delta1, delta2)`` [N, N, rad, rad].
    c : LFCoefficients
        Model coefficients.
    wind : array_like, shape (..., 3), optional
        Global wind velocity; the aerodynamics use ``v_local = R^T (v - wind)``.

    Returns
    -------
    f_global : ndarray, shape (..., 3)
        Total force without gravity [N].
    tau_local : ndarray, shape (..., 3)
        Torque about the centre of mass in the body frame [N m].
    """
    xi = np.asarray(xi, dtype=float)
    u = np.asarray(u, dtype=float)
    r = rotation_matrix(xi[..., 3:6])
    v_air = xi[..., 6:9] if wind is None else xi[..., 6:9] - np.asarray(wind, dtype=float)
    v_loc = np.einsum("...ji,...j->...i", r, v_air)
    speed = np.linalg.norm(v_loc, axis=-1)
    vxs = v_loc[..., 0] * speed
    t1, t2, d1, d2 = u[..., 0], u[..., 1], u[..., 2], u[..., 3]
    f_loc = np.stack(
        [t1 + t2 - c.K_D * vxs, np.zeros_like(vxs), -c.K_L * v_loc[..., 2] * speed], axis=-1
    )
    tau = np.stack(
        [
            c.K_phi * vxs * (d2 - d1),
            c.K_theta * vxs * (d1 + d2),
            c.K_psi * vxs * (d2 - d1) + c.lT_y * (t2 - t1),
        ],
        axis=-1,
    )
    f_glob = np.einsum("...ij,...j->...i", r, f_loc)
    return f_glob, tau


def lf_dynamics(
    xi: np.ndarray, u: np.ndarray, c: LFCoefficients, wind: np.ndarray | None = None
) -> np.ndarray:
    """State derivative of Eq. (rbd) with the low-fidelity forces.

    Parameters
    ----------
    xi : array_like, shape (..., 12)
        State ``(p, q, v_global, omega_local)``.
    u : array_like, shape (..., 4)
        Input ``(T1, T2, delta1, delta2)``.
    c : LFCoefficients
        Model coefficients.
    wind : array_like, shape (..., 3), optional
        Global wind velocity.

    Returns
    -------
    ndarray, shape (..., 12)
        ``xi_dot = (v, q_dot, f/m - g e_z, I^-1 (tau - omega x I omega))``.
    """
    xi = np.asarray(xi, dtype=float)
    f, tau = lf_force_torque(xi, u, c, wind)
    w = xi[..., 9:12]
    inertia = _inertia(c)
    acc = f / c.m
    acc[..., 2] -= G
    w_dot = (tau - np.cross(w, inertia * w)) / inertia
    q_dot = euler_rates(xi[..., 3:6], w)
    return np.concatenate([xi[..., 6:9], q_dot, acc, w_dot], axis=-1)


# --------------------------------------------------------------------------------------
# numpy: flat maps (Appendix A)
# --------------------------------------------------------------------------------------

def principal_roll(f_global: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Wings-level roll ``phi in [-pi/2, pi/2]`` that zeroes the lateral force (Eq. phi).

    Parameters
    ----------
    f_global : array_like, shape (..., 3)
        Required force ``m (a + g e_z)`` [N].
    psi : array_like, shape (...)
        Yaw [rad].

    Returns
    -------
    ndarray, shape (...)
        ``-arctan(f'_y / f'_z)`` computed without division by zero.
    """
    f = np.asarray(f_global, dtype=float)
    psi = np.asarray(psi, dtype=float)
    f1y = -np.sin(psi) * f[..., 0] + np.cos(psi) * f[..., 1]
    phi0 = np.arctan2(-f1y, f[..., 2])
    return phi0 - np.pi * np.round(phi0 / np.pi)


def attitude_thrust_from_force(
    f_global: np.ndarray,
    psi: np.ndarray,
    v_global: np.ndarray,
    c: LFCoefficients,
    phi_prev: np.ndarray | float | None = None,
    theta_prev: np.ndarray | float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll, pitch and total thrust that produce a required force (Eqs. phi and T).

    Parameters
    ----------
    f_global : array_like, shape (..., 3)
        Required total force without gravity, ``m (a + g e_z)`` [N].
    psi : array_like, shape (...)
        Yaw [rad] (a flat output).
    v_global : array_like, shape (..., 3)
        Air-relative velocity in the global frame [m/s].
    c : LFCoefficients
        Model coefficients.
    phi_prev : float or array_like, optional
        Roll of the branch to follow: the result is the solution ``phi + k pi``
        closest to it. Default: the wings-level branch ``|phi| <= pi/2``.
    theta_prev : float or array_like, optional
        The pitch is returned as the ``theta + 2 k pi`` closest to it (default:
        ``theta`` in ``(-pi, pi]``).

    Returns
    -------
    phi, theta, T_total : ndarray, shape (...)
        Roll and pitch [rad] and total thrust ``T1 + T2`` [N]. ``T_total`` is
        negative where the required force cannot be produced with forward thrust.
    """
    f = np.asarray(f_global, dtype=float)
    v = np.asarray(v_global, dtype=float)
    psi = np.asarray(psi, dtype=float)
    phi_p = principal_roll(f, psi)
    if phi_prev is None:
        phi = phi_p
    else:
        phi = phi_p + np.pi * np.round((np.asarray(phi_prev, dtype=float) - phi_p) / np.pi)
    cps, sps = np.cos(psi), np.sin(psi)
    cph, sph = np.cos(phi), np.sin(phi)
    f1x = cps * f[..., 0] + sps * f[..., 1]
    f1y = -sps * f[..., 0] + cps * f[..., 1]
    v1x = cps * v[..., 0] + sps * v[..., 1]
    v1y = -sps * v[..., 0] + cps * v[..., 1]
    f2z = -sph * f1y + cph * f[..., 2]
    v2z = -sph * v1y + cph * v[..., 2]
    speed = np.linalg.norm(v, axis=-1)
    a_ = f1x + c.K_L * v1x * speed
    b_ = -(f2z + c.K_L * v2z * speed)
    theta = np.arctan2(b_, a_)
    thrust = (-f2z - c.K_D * v2z * speed) * np.sin(theta) + (f1x + c.K_D * v1x * speed) * np.cos(
        theta
    )
    if theta_prev is not None:
        tp = np.asarray(theta_prev, dtype=float)
        theta = theta + 2.0 * np.pi * np.round((tp - theta) / (2.0 * np.pi))
    return phi, theta, thrust


def inputs_from_torque(
    tau_local: np.ndarray, T_total: np.ndarray, v_local: np.ndarray, c: LFCoefficients
) -> np.ndarray:
    """Allocate torque and total thrust to ``(T1, T2, delta1, delta2)`` (Eq. invDyn).

    Parameters
    ----------
    tau_local : array_like, shape (..., 3)
        Required torque in the body frame [N m].
    T_total : array_like, shape (...)
        Total thrust [N].
    v_local : array_like, shape (..., 3)
        Air-relative velocity in the body frame [m/s]; the elevons need
        ``v_x |v| != 0``.
    c : LFCoefficients
        Model coefficients.

    Returns
    -------
    ndarray, shape (..., 4)
        ``(T1, T2, delta1, delta2)`` [N, N, rad, rad].
    """
    tau = np.asarray(tau_local, dtype=float)
    thrust = np.asarray(T_total, dtype=float)
    v = np.asarray(v_local, dtype=float)
    vxs = v[..., 0] * np.linalg.norm(v, axis=-1)
    diff = (c.K_psi / c.K_phi * tau[..., 0] - tau[..., 2]) / (2.0 * c.lT_y)
    rx = tau[..., 0] / c.K_phi
    ry = tau[..., 1] / c.K_theta
    with np.errstate(divide="ignore", invalid="ignore"):
        d1 = (ry - rx) / (2.0 * vxs)
        d2 = (rx + ry) / (2.0 * vxs)
    return np.stack([0.5 * thrust + diff, 0.5 * thrust - diff, d1, d2], axis=-1)


def roll_branch(phi_principal: np.ndarray, phi_prev: float | None = None) -> np.ndarray:
    """Continuous roll along a trajectory from the principal values (period-pi unwrap).

    Parameters
    ----------
    phi_principal : array_like, shape (N,)
        Wings-level roll values along time (:func:`principal_roll`).
    phi_prev : float, optional
        Roll the first node should be closest to (default 0: wings level).

    Returns
    -------
    ndarray, shape (N,)
        ``phi_principal + k_i pi`` with no jump larger than pi/2 between nodes.
    """
    p = np.unwrap(np.asarray(phi_principal, dtype=float), period=np.pi)
    ref = 0.0 if phi_prev is None else float(phi_prev)
    return p + np.pi * np.round((ref - p[0]) / np.pi)


# --------------------------------------------------------------------------------------
# CasADi: the same maps as symbolic expressions
# --------------------------------------------------------------------------------------

def _split(c):
    return [c[i] for i in range(len(COEFF_NAMES))]


def _sym_attitude_thrust(f, psi, v, c, b):
    """Symbolic roll, pitch, thrust, and the intermediate frames (``b`` = roll branch)."""
    m, ixx, iyy, izz, lty, kl, kd, kphi, ktheta, kpsi = _split(c)
    cps, sps = ca.cos(psi), ca.sin(psi)
    f1x = cps * f[0] + sps * f[1]
    f1y = -sps * f[0] + cps * f[1]
    f1z = f[2]
    v1x = cps * v[0] + sps * v[1]
    v1y = -sps * v[0] + cps * v[1]
    v1z = v[2]
    phi = ca.atan2(-b * f1y, b * f1z)
    cph, sph = ca.cos(phi), ca.sin(phi)
    f2z = -sph * f1y + cph * f1z
    v2y = cph * v1y + sph * v1z
    v2z = -sph * v1y + cph * v1z
    speed = ca.sqrt(ca.sumsqr(v))
    a_ = f1x + kl * v1x * speed
    b_ = -(f2z + kl * v2z * speed)
    theta = ca.atan2(b_, a_)
    cth, sth = ca.cos(theta), ca.sin(theta)
    thrust = (-f2z - kd * v2z * speed) * sth + (f1x + kd * v1x * speed) * cth
    v_loc = ca.vertcat(cth * v1x - sth * v2z, v2y, sth * v1x + cth * v2z)
    return phi, theta, thrust, v_loc, speed


def _sym_rates_matrix(phi, theta):
    cph, sph = ca.cos(phi), ca.sin(phi)
    cth, sth = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(
        ca.horzcat(-sth * cph, cth, 0),
        ca.horzcat(sph, 0, 1),
        ca.horzcat(cth * cph, sth, 0),
    )


def _sym_inputs_from_torque(tau, thrust, v_loc, c):
    m, ixx, iyy, izz, lty, kl, kd, kphi, ktheta, kpsi = _split(c)
    vxs = v_loc[0] * ca.sqrt(ca.sumsqr(v_loc))
    diff = (kpsi / kphi * tau[0] - tau[2]) / (2 * lty)
    rx = tau[0] / kphi
    ry = tau[1] / ktheta
    return ca.vertcat(
        0.5 * thrust + diff, 0.5 * thrust - diff, (ry - rx) / (2 * vxs), (rx + ry) / (2 * vxs)
    )


def _sym_rotation(q):
    cps, sps = ca.cos(q[0]), ca.sin(q[0])
    cph, sph = ca.cos(q[1]), ca.sin(q[1])
    cth, sth = ca.cos(q[2]), ca.sin(q[2])
    rz = ca.vertcat(ca.horzcat(cps, -sps, 0), ca.horzcat(sps, cps, 0), ca.horzcat(0, 0, 1))
    rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, cph, -sph), ca.horzcat(0, sph, cph))
    ry = ca.vertcat(ca.horzcat(cth, 0, sth), ca.horzcat(0, 1, 0), ca.horzcat(-sth, 0, cth))
    return ca.mtimes([rz, rx, ry])


def lf_force_torque_sym(xi, u, c, wind=None):
    """Symbolic twin of :func:`lf_force_torque` (CasADi SX/MX column vectors)."""
    m, ixx, iyy, izz, lty, kl, kd, kphi, ktheta, kpsi = _split(c)
    r = _sym_rotation(xi[3:6])
    v_air = xi[6:9] if wind is None else xi[6:9] - wind
    v_loc = ca.mtimes(r.T, v_air)
    speed = ca.sqrt(ca.sumsqr(v_loc))
    vxs = v_loc[0] * speed
    f_loc = ca.vertcat(u[0] + u[1] - kd * vxs, 0, -kl * v_loc[2] * speed)
    tau = ca.vertcat(
        kphi * vxs * (u[3] - u[2]),
        ktheta * vxs * (u[2] + u[3]),
        kpsi * vxs * (u[3] - u[2]) + lty * (u[1] - u[0]),
    )
    return ca.mtimes(r, f_loc), tau


@lru_cache(maxsize=None)
def lf_dynamics_casadi(with_wind: bool = False) -> ca.Function:
    """CasADi function ``xi_dot = F(xi, u, c[, wind])`` of Eq. (rbd).

    Parameters
    ----------
    with_wind : bool
        Add a fourth input, the global wind velocity (3,).

    Returns
    -------
    casadi.Function
        ``lf_dynamics(xi[12], u[4], c[10]) -> xi_dot[12]``.
    """
    xi = ca.SX.sym("xi", 12)
    u = ca.SX.sym("u", 4)
    c = ca.SX.sym("c", len(COEFF_NAMES))
    wind = ca.SX.sym("wind", 3) if with_wind else None
    m, ixx, iyy, izz = c[0], c[1], c[2], c[3]
    f, tau = lf_force_torque_sym(xi, u, c, wind)
    w = xi[9:12]
    inertia = ca.vertcat(ixx, iyy, izz)
    w_dot = (tau - ca.cross(w, inertia * w)) / inertia
    phi, theta = xi[4], xi[5]
    cph, sph = ca.cos(phi), ca.sin(phi)
    cth, sth = ca.cos(theta), ca.sin(theta)
    psi_dot = (cth * w[2] - sth * w[0]) / cph
    q_dot = ca.vertcat(psi_dot, cth * w[0] + sth * w[2], w[1] - sph * psi_dot)
    acc = f / m - ca.vertcat(0, 0, G)
    xi_dot = ca.vertcat(xi[6:9], q_dot, acc, w_dot)
    args = [xi, u, c] + ([wind] if with_wind else [])
    names = ["xi", "u", "c"] + (["wind"] if with_wind else [])
    return ca.Function("lf_dynamics", args, [xi_dot], names, ["xi_dot"])


@lru_cache(maxsize=None)
def attitude_thrust_from_force_casadi() -> ca.Function:
    """CasADi twin of :func:`attitude_thrust_from_force`.

    Returns
    -------
    casadi.Function
        ``attitude_thrust(f[3], psi, v[3], c[10], branch) -> (phi, theta, T_total)``
        with ``branch = +1`` for ``phi = atan2(-f'_y, f'_z)`` and ``-1`` for the
        flipped branch; ``phi`` and ``theta`` are in ``(-pi, pi]``.
    """
    f = ca.SX.sym("f", 3)
    psi = ca.SX.sym("psi")
    v = ca.SX.sym("v", 3)
    c = ca.SX.sym("c", len(COEFF_NAMES))
    b = ca.SX.sym("branch")
    phi, theta, thrust, _, _ = _sym_attitude_thrust(f, psi, v, c, b)
    return ca.Function(
        "attitude_thrust", [f, psi, v, c, b], [phi, theta, thrust],
        ["f", "psi", "v", "c", "branch"], ["phi", "theta", "T_total"],
    )


@lru_cache(maxsize=None)
def _flat_map_sx():
    z = ca.SX.sym("z", len(FLAT_INPUT_NAMES))
    c = ca.SX.sym("c", len(COEFF_NAMES))
    b = ca.SX.sym("branch")
    v, a, j, s = z[0:3], z[3:6], z[6:9], z[9:12]
    psi, psid, psidd = z[12], z[13], z[14]
    m, ixx, iyy, izz = c[0], c[1], c[2], c[3]
    f = m * (a + ca.vertcat(0, 0, G))
    phi, theta, thrust, v_loc, speed = _sym_attitude_thrust(f, psi, v, c, b)
    # time derivatives by the chain rule (exact forward-mode directional derivatives)
    x1 = ca.vertcat(v, a, psi)
    x1_dot = ca.vertcat(a, j, psid)
    phi_dot = ca.jtimes(phi, x1, x1_dot)
    theta_dot = ca.jtimes(theta, x1, x1_dot)
    q_dot = ca.vertcat(psid, phi_dot, theta_dot)
    omega = ca.mtimes(_sym_rates_matrix(phi, theta), q_dot)
    x2 = ca.vertcat(v, a, j, psi, psid)
    x2_dot = ca.vertcat(a, j, s, psid, psidd)
    omega_dot = ca.jtimes(omega, x2, x2_dot)
    inertia = ca.vertcat(ixx, iyy, izz)
    tau = inertia * omega_dot + ca.cross(omega, inertia * omega)
    u = _sym_inputs_from_torque(tau, thrust, v_loc, c)
    out = ca.vertcat(
        psi, phi, theta, omega, omega_dot, u, thrust, tau, v_loc, phi_dot, theta_dot, psid, speed
    )
    return z, c, b, out


@lru_cache(maxsize=None)
def flat_map_casadi() -> ca.Function:
    """CasADi flat map of one node: flat-output derivatives to attitude, rates and inputs.

    Returns
    -------
    casadi.Function
        ``flat_map(z[15], c[10], branch) -> out[24]`` with ``z`` ordered as
        :data:`FLAT_INPUT_NAMES` (velocity, acceleration, jerk, snap, psi and its
        first two derivatives) and ``out`` as :data:`FLAT_OUTPUT_NAMES`.
    """
    z, c, b, out = _flat_map_sx()
    return ca.Function("flat_map", [z, c, b], [out], ["z", "c", "branch"], ["out"])


@lru_cache(maxsize=None)
def flat_map_jacobian_casadi() -> ca.Function:
    """CasADi flat map with its exact Jacobians.

    Returns
    -------
    casadi.Function
        ``flat_map_jac(z[15], c[10], branch) -> (out[24], d_out_dz[24x15], d_out_dc[24x10])``.
    """
    z, c, b, out = _flat_map_sx()
    return ca.Function(
        "flat_map_jac", [z, c, b], [out, ca.jacobian(out, z), ca.jacobian(out, c)],
        ["z", "c", "branch"], ["out", "jac", "jac_c"],
    )


@lru_cache(maxsize=64)
def _mapped(n: int, with_jac: bool) -> ca.Function:
    fun = flat_map_jacobian_casadi() if with_jac else flat_map_casadi()
    return fun.map(n, "serial")


def evaluate_flat_map(
    z: np.ndarray, c: LFCoefficients | np.ndarray, branch: np.ndarray, with_jac: bool = False
):
    """Evaluate :func:`flat_map_casadi` over ``N`` nodes.

    Parameters
    ----------
    z : ndarray, shape (N, 15)
        Node inputs (:data:`FLAT_INPUT_NAMES`).
    c : LFCoefficients or ndarray (10,)
        Model coefficients.
    branch : ndarray, shape (N,)
        Roll branch ``+-1`` per node.
    with_jac : bool
        Also return the Jacobians.

    Returns
    -------
    out : ndarray, shape (N, 24)
        Outputs (:data:`FLAT_OUTPUT_NAMES`); angles in ``(-pi, pi]``.
    jac : ndarray, shape (N, 24, 15)
        Only with ``with_jac``: ``d out / d z`` per node.
    jac_c : ndarray, shape (N, 24, 10)
        Only with ``with_jac``: ``d out / d c`` per node.
    """
    z = np.asarray(z, dtype=float)
    n = z.shape[0]
    carr = c.to_array() if isinstance(c, LFCoefficients) else np.asarray(c, dtype=float)
    fun = _mapped(n, with_jac)
    cm = np.repeat(carr[:, None], n, axis=1)
    res = fun(z.T, cm, np.asarray(branch, dtype=float).reshape(1, n))
    if with_jac:
        out = np.asarray(res[0]).T
        jac = np.asarray(res[1]).reshape(24, n, 15).transpose(1, 0, 2)
        jac_c = np.asarray(res[2]).reshape(24, n, 10).transpose(1, 0, 2)
        return out, jac, jac_c
    return np.asarray(res).T


def branch_for(f_global: np.ndarray, psi: np.ndarray, phi_prev: float | None = None):
    """Continuous roll along a trajectory and the branch sign of each node.

    Parameters
    ----------
    f_global : ndarray, shape (N, 3)
        Required force ``m (a + g e_z)`` along time.
    psi : ndarray, shape (N,)
        Yaw along time.
    phi_prev : float, optional
        Roll the first node should be closest to (default 0).

    Returns
    -------
    phi : ndarray, shape (N,)
        Continuous roll.
    branch : ndarray, shape (N,)
        ``+1`` where ``phi = atan2(-f'_y, f'_z) mod 2 pi``, else ``-1``.
    """
    f = np.asarray(f_global, dtype=float)
    psi = np.asarray(psi, dtype=float)
    phi = roll_branch(principal_roll(f, psi), phi_prev)
    f1y = -np.sin(psi) * f[..., 0] + np.cos(psi) * f[..., 1]
    phi_a = np.arctan2(-f1y, f[..., 2])
    branch = np.where(np.cos(phi - phi_a) >= 0.0, 1.0, -1.0)
    return phi, branch


def _align(angle: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Shift ``angle`` by multiples of 2 pi onto ``target``."""
    return angle + 2.0 * np.pi * np.round((target - angle) / (2.0 * np.pi))


def flat_to_state_input(
    pos: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
    jerk: np.ndarray,
    snap: np.ndarray,
    psi: np.ndarray,
    psi_dot: np.ndarray,
    psi_ddot: np.ndarray,
    c: LFCoefficients,
    phi_prev: float | None = None,
    theta_prev: float | None = None,
    full: bool = False,
):
    """State and input along a trajectory from the flat output and its derivatives.

    Parameters
    ----------
    pos, vel, acc, jerk, snap : array_like, shape (N, 3)
        Position and its first four time derivatives (global).
    psi, psi_dot, psi_ddot : array_like, shape (N,)
        Yaw and its first two derivatives.
    c : LFCoefficients
        Model coefficients.
    phi_prev : float, optional
        Roll the first node's branch should be closest to (default 0: wings level).
    theta_prev : float, optional
        Pitch the first node should be closest to (default: in ``(-pi, pi]``).
    full : bool
        Also return a dictionary of extras: ``omega_dot`` (N, 3), ``tau`` (N, 3),
        ``T_total`` (N,), ``v_local`` (N, 3), ``q_dot`` (N, 3), ``branch`` (N,).

    Returns
    -------
    xi : ndarray, shape (N, 12)
        State along time; roll and pitch continuous (no pi jumps).
    u : ndarray, shape (N, 4)
        Input along time.
    extras : dict
        Only with ``full=True``.
    """
    pos = np.atleast_2d(np.asarray(pos, dtype=float))
    vel = np.atleast_2d(np.asarray(vel, dtype=float))
    acc = np.atleast_2d(np.asarray(acc, dtype=float))
    jerk = np.atleast_2d(np.asarray(jerk, dtype=float))
    snap = np.atleast_2d(np.asarray(snap, dtype=float))
    psi = np.atleast_1d(np.asarray(psi, dtype=float))
    psi_dot = np.atleast_1d(np.asarray(psi_dot, dtype=float))
    psi_ddot = np.atleast_1d(np.asarray(psi_ddot, dtype=float))
    f = c.m * (acc + np.array([0.0, 0.0, G]))
    phi_c, branch = branch_for(f, psi, phi_prev)
    z = np.column_stack([vel, acc, jerk, snap, psi, psi_dot, psi_ddot])
    out = evaluate_flat_map(z, c, branch)
    phi = _align(out[:, 1], phi_c)
    theta = np.unwrap(out[:, 2])
    if theta_prev is not None:
        theta = theta + 2.0 * np.pi * np.round((theta_prev - theta[0]) / (2.0 * np.pi))
    xi = np.column_stack([pos, psi, phi, theta, vel, out[:, 3:6]])
    u = out[:, 9:13]
    if not full:
        return xi, u
    extras = {
        "omega_dot": out[:, 6:9],
        "tau": out[:, 14:17],
        "T_total": out[:, 13],
        "v_local": out[:, 17:20],
        "q_dot": np.column_stack([out[:, 22], out[:, 20], out[:, 21]]),
        "branch": branch,
    }
    return xi, u, extras
