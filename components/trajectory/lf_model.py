"""The low-fidelity tail-sitter model: phi-theory forces and torques, rigid-body dynamics.

The rigid-body equations (paper Eq. rbd) with the phi-theory forces and torques
(Eq. forces) on which the trajectories and the controller are designed.

Conventions (DESIGN.md section 2)
---------------------------------
Global frame x forward, y left, z up, gravity ``-g e_z``. ``q = (psi, phi, theta)``,
``R = Rz(psi) Rx(phi) Ry(theta)`` maps body to global, ``w' = Rz^T w``,
``w'' = Rx^T w'``, ``w''' = Ry^T w'' = w_local``. Body x is the thrust axis, y the
left wing, z up. Positive theta tips the nose down (cruise theta ~ -0.05, hover
theta = -pi/2). With positive K's, Eq. (forces) makes ``delta2`` the left elevon and
``delta1`` the right one (positive = trailing edge down), ``T1`` the left propeller
and ``T2`` the right one.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Mapping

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
