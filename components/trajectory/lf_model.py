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

#: The paper's coefficients (mass, inertia, lever arm, phi-theory K's): the keys of a
#: ``--lf-coefficients`` file and of the paper's table.
COEFF_NAMES: tuple[str, ...] = (
    "m", "I_xx", "I_yy", "I_zz", "lT_y", "K_L", "K_D", "K_phi", "K_theta", "K_psi",
)


#: The prop-wash coefficients (:mod:`~daimyo_mdao.components.aero.prop_wash`): 0 without
#: prop wash, the paper's model.
PROP_WASH_NAMES: tuple[str, ...] = ("kappa", "K_muT")


#: The stall model's coefficient (:func:`lf_chordwise_force`): 0 without it, the paper's
#: model.
STALL_NAMES: tuple[str, ...] = ("K_S",)


#: Order of the coefficient vector ``c`` (13,) used by the CasADi functions and passed
#: between the blocks: :data:`COEFF_NAMES`, :data:`PROP_WASH_NAMES`, :data:`STALL_NAMES`.
MODEL_NAMES: tuple[str, ...] = COEFF_NAMES + PROP_WASH_NAMES + STALL_NAMES

#: Angle of attack [rad] at which the stall model (:func:`attached_share`) has lost half
#: of the leading-edge suction: 12 deg, a typical stall of a thick reflexed flying-wing
#: section at the Reynolds numbers of a 1 m drone.
STALL_ANGLE: float = math.radians(12.0)

#: Half width [rad] of the stall model's blend: the suction is whole up to
#: ``STALL_ANGLE - STALL_WIDTH`` (9 deg) and gone from ``STALL_ANGLE + STALL_WIDTH`` (15 deg).
STALL_WIDTH: float = math.radians(3.0)

#: ``cos(alpha)`` at the ends of the stall model's blend (:func:`attached_share`): fully
#: stalled at or below ``COS_STALLED`` (15 deg), fully attached from ``COS_ATTACHED`` (9 deg).
COS_STALLED: float = math.cos(STALL_ANGLE + STALL_WIDTH)
COS_ATTACHED: float = math.cos(STALL_ANGLE - STALL_WIDTH)


#: Units of the coefficients (SI).
COEFF_UNITS: dict[str, str] = {
    "m": "kg", "I_xx": "kg*m**2", "I_yy": "kg*m**2", "I_zz": "kg*m**2", "lT_y": "m",
    "K_L": "kg/m", "K_D": "kg/m", "K_phi": "kg", "K_theta": "kg", "K_psi": "kg",
    "kappa": "m/kg", "K_muT": "m", "K_S": "kg/m",
}


_STRICTLY_POSITIVE = ("m", "I_xx", "I_yy", "I_zz", "lT_y", "K_L", "K_phi", "K_theta")


# K_psi (yaw per differential elevon) may take either sign: AVL gives a small adverse
# (negative) value for some planforms, and the allocation only uses K_psi / K_phi.
# kappa (prop wash) and K_S (stall model) take either sign too: PropWash gives kappa >= 0
# and the attached-flow fit K_S >= 0, the emulator flies a slipstream only for kappa > 0,
# and a finite-difference check of the flat maps steps about kappa = 0 and K_S = 0.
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
    kappa : float
        Prop wash: each elevon's ``v_x |v|`` grows by ``kappa`` times the thrust of the
        propeller in front of it [m/kg] (0: the paper's model; see :func:`lf_torque`).
    K_muT : float
        Prop wash: pitching moment (nose down) per newton of total thrust [m].
    K_S : float
        Stall model: leading-edge suction, the chordwise force ``K_S v_z^2`` of attached
        flow below the stall [kg/m] (0: the paper's model; see
        :func:`lf_chordwise_force`).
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
    kappa: float = 0.0
    K_muT: float = 0.0
    K_S: float = 0.0

    @classmethod
    def from_mapping(cls, d: Mapping[str, Any], allow_extra: bool = False) -> "LFCoefficients":
        """Build validated coefficients from a mapping.

        Parameters
        ----------
        d : mapping
            ``m I_xx I_yy I_zz lT_y K_L K_D K_phi K_theta K_psi`` (SI), optionally the
            prop-wash ``kappa`` and ``K_muT`` and the stall model's ``K_S`` (default 0).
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
            ``m, I, lT_y, K_L, K_phi, K_theta > 0`` or ``K_D >= 0`` (``K_psi``, ``K_S``,
            ``kappa`` and ``K_muT`` may take either sign).
        """
        if not isinstance(d, Mapping):
            raise BadInputError("low-fidelity coefficients must be a JSON object / mapping")
        missing = [n for n in COEFF_NAMES if n not in d]
        if missing:
            raise BadInputError(f"missing low-fidelity coefficient(s): {', '.join(missing)}")
        extra = sorted(set(d) - set(MODEL_NAMES))
        if extra and not allow_extra:
            raise BadInputError(
                f"unknown low-fidelity coefficient(s): {', '.join(map(str, extra))} "
                f"(expected {' '.join(COEFF_NAMES)}, optionally "
                f"{' '.join(PROP_WASH_NAMES + STALL_NAMES)})"
            )
        vals: dict[str, float] = {}
        for n in MODEL_NAMES:
            if n not in d:  # an optional prop-wash or stall coefficient
                continue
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

    @property
    def has_prop_wash(self) -> bool:
        """True when a prop-wash coefficient is non-zero."""
        return self.kappa != 0.0 or self.K_muT != 0.0

    @property
    def has_stall(self) -> bool:
        """True when the stall model's suction coefficient is non-zero."""
        return self.K_S != 0.0

    def to_dict(self) -> dict[str, float]:
        """Return the coefficients as a plain dictionary (SI).

        The keys are :data:`COEFF_NAMES`, :data:`PROP_WASH_NAMES` when the model has prop
        wash and :data:`STALL_NAMES` when it has the stall model (so a model without them
        writes what it always wrote).
        """
        names = COEFF_NAMES + (PROP_WASH_NAMES if self.has_prop_wash else ()) + (
            STALL_NAMES if self.has_stall else ())
        return {k: float(v) for k, v in asdict(self).items() if k in names}

    def to_array(self) -> np.ndarray:
        """Return the coefficients as a (13,) array in :data:`MODEL_NAMES` order."""
        return np.array([getattr(self, n) for n in MODEL_NAMES], dtype=float)

    @classmethod
    def from_array(cls, arr: np.ndarray) -> "LFCoefficients":
        """Inverse of :meth:`to_array` (validated).

        10 entries: no prop wash; 12: no stall model (the vectors of earlier versions).
        """
        arr = np.asarray(arr, dtype=float).reshape(-1)
        sizes = (len(COEFF_NAMES), len(COEFF_NAMES + PROP_WASH_NAMES), len(MODEL_NAMES))
        if arr.size not in sizes:
            raise BadInputError(f"expected {len(MODEL_NAMES)} (or {sizes[1]} or {sizes[0]}) "
                                f"coefficients, got {arr.size}")
        return cls.from_mapping(dict(zip(MODEL_NAMES, arr.tolist())))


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


def blowing_thrust(t):
    """Thrust that blows a slipstream, ``max(T, 0)``, written once for numpy and CasADi.

    ``(T + |T|) / 2``: ``T`` itself, bit for bit, for ``T >= 0`` and 0 below. A
    propeller pulls no negative slipstream, and an optimiser's iterate with ``T < 0``
    (outside the thrust limits, which hold only at its solution) must not drive ``w_i =
    v_x |v| + kappa T_j`` through zero, where the elevons of the flat map are singular.
    """
    return 0.5 * (t + abs(t))


#: Added to ``|v|^2`` under the square root of the airspeed: below the resolution of any
#: airspeed above 1e-92 m/s (the sum rounds back to ``|v|^2``: the values are bit for bit
#: those of ``sqrt(|v|^2)``), it keeps the chain-rule derivatives of ``|v|`` (``v / |v|``,
#: ``1 / |v|^3``) finite at zero airspeed, where the phi-theory terms ``v_i |v|`` are
#: continuously differentiable and the factors of ``v`` send those derivatives to 0 (hover
#: with prop wash).
SPEED_FLOOR_SQ: float = 1e-200


def _is_casadi(x) -> bool:
    return type(x).__module__.split(".")[0] == "casadi"


def attached_share(vx, vz):
    """Share of the leading-edge suction the flow keeps: 1 attached, 0 stalled.

    A smoothstep (continuous slope) in ``cos(alpha) = v_x / |(v_x, v_z)|`` from 1 at
    ``|alpha| = STALL_ANGLE - STALL_WIDTH`` (9 deg) to 0 at ``STALL_ANGLE + STALL_WIDTH``
    (15 deg; half at 12.4 deg); reversed flow (``v_x < 0``) and zero airspeed count as
    stalled. The cosine, with :data:`SPEED_FLOOR_SQ` under its root, keeps the
    derivatives finite at zero airspeed (hover), where ``atan2``'s are not. Written once
    for numpy and CasADi.

    Parameters
    ----------
    vx, vz : array_like or casadi.SX
        Body-frame air velocity along the chord and normal to it [m/s].

    Returns
    -------
    array_like or casadi.SX
        The share, shaped as the inputs.
    """
    c_lo, span = COS_STALLED, COS_ATTACHED - COS_STALLED
    if _is_casadi(vx) or _is_casadi(vz):
        import casadi as ca

        cos_a = vx / ca.sqrt(vx * vx + vz * vz + SPEED_FLOOR_SQ)
        s = ca.fmin(ca.fmax((cos_a - c_lo) / span, 0.0), 1.0)
    else:
        cos_a = vx / np.sqrt(vx * vx + vz * vz + SPEED_FLOOR_SQ)
        s = np.clip((cos_a - c_lo) / span, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def lf_chordwise_force(vx, vz, vxs, k_d, k_s):
    """Aerodynamic force along the thrust axis (body x) of the model, thrust excluded.

    The paper's phi-theory drag ``-K_D v_x |v|``, plus with the stall model the
    leading-edge suction of attached flow, ``K_S v_z^2`` times :func:`attached_share`:
    the chordwise part of a resultant that stands perpendicular to the air velocity (a
    lift ``K_S V^2 sin(alpha)`` tilted forward by ``alpha``), lost beyond the stall, where
    a wing, like a flat plate, feels only a force normal to its surface. With ``K_S = 0``
    (a float) the paper's term to the last bit. Written once for numpy and CasADi.

    Parameters
    ----------
    vx, vz : array_like or casadi.SX
        Body-frame air velocity along the chord and normal to it [m/s].
    vxs : array_like or casadi.SX
        ``v_x |v|`` [m^2/s^2].
    k_d, k_s : float or casadi.SX
        ``K_D`` and ``K_S`` [kg/m].

    Returns
    -------
    array_like or casadi.SX
        Force [N], positive forward.
    """
    drag = -k_d * vxs
    if isinstance(k_s, (int, float)) and k_s == 0.0:
        return drag
    return drag + k_s * attached_share(vx, vz) * (vz * vz)


def lf_torque(vxs, t1, t2, d1, d2, k_phi, k_theta, k_psi, lt_y, kappa, k_mut):
    """Torque of Eq. (forces) with prop wash, written once for numpy and CasADi.

    Each elevon sees ``w_i = v_x |v| + kappa T_j``, ``T_j`` the thrust of the
    propeller in front of it (``w_1 = vxs + kappa T2``: the right elevon behind the
    right propeller; ``w_2 = vxs + kappa T1``), and the immersed wing strip adds
    ``K_muT (T1 + T2)`` about body y (:mod:`~daimyo_mdao.components.aero.prop_wash`)::

        tau_x = K_phi (w_2 d_2 - w_1 d_1)
        tau_y = K_theta (w_1 d_1 + w_2 d_2) + K_muT (T_1 + T_2)
        tau_z = K_psi (w_2 d_2 - w_1 d_1) + lT_y (T_2 - T_1)

    The slipstream terms are added to the paper's expressions as they are, so
    ``kappa = K_muT = 0`` gives the paper's torques to the last bit.

    Parameters
    ----------
    vxs : array_like or casadi.SX
        ``v_x |v|`` of the body-frame air velocity [m^2/s^2].
    t1, t2, d1, d2 : array_like or casadi.SX
        Thrusts [N] and elevons [rad].
    k_phi, k_theta, k_psi, lt_y, kappa, k_mut : float or casadi.SX
        Coefficients (:class:`LFCoefficients`).

    Returns
    -------
    tuple
        ``(tau_x, tau_y, tau_z)`` [N m], each shaped as the inputs.
    """
    p1, p2 = blowing_thrust(t1), blowing_thrust(t2)
    anti = kappa * (p1 * d2 - p2 * d1)     # slipstream part of w_2 d_2 - w_1 d_1
    sym = kappa * (p2 * d1 + p1 * d2)      # slipstream part of w_1 d_1 + w_2 d_2
    tau_x = k_phi * vxs * (d2 - d1) + k_phi * anti
    tau_y = k_theta * vxs * (d1 + d2) + k_theta * sym + k_mut * (t1 + t2)
    tau_z = k_psi * vxs * (d2 - d1) + k_psi * anti + lt_y * (t2 - t1)
    return tau_x, tau_y, tau_z


def lf_elevons(tau_x, tau_y, thrust, t1, t2, vxs, k_phi, k_theta, kappa, k_mut):
    """Elevons that produce a roll and pitch torque: :func:`lf_torque` inverted.

    With the thrusts known (the allocation's differential thrust does not involve
    the elevons), ``w_2 d_2 - w_1 d_1 = tau_x / K_phi`` and ``w_1 d_1 + w_2 d_2 =
    (tau_y - K_muT T) / K_theta`` give ``d_1`` and ``d_2``; written once for numpy and
    CasADi (``kappa = K_muT = 0``: the paper's Eq. invDyn to the last bit).

    Returns
    -------
    tuple
        ``(delta1, delta2)`` [rad].
    """
    rx = tau_x / k_phi
    ry = (tau_y - k_mut * thrust) / k_theta
    w1 = vxs + kappa * blowing_thrust(t2)
    w2 = vxs + kappa * blowing_thrust(t1)
    return (ry - rx) / (2 * w1), (rx + ry) / (2 * w2)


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
    f_x = lf_chordwise_force(v_loc[..., 0], v_loc[..., 2], vxs, c.K_D, c.K_S)
    f_loc = np.stack(
        [t1 + t2 + f_x, np.zeros_like(vxs), -c.K_L * v_loc[..., 2] * speed], axis=-1
    )
    tau = np.stack(lf_torque(vxs, t1, t2, d1, d2, c.K_phi, c.K_theta, c.K_psi, c.lT_y,
                             c.kappa, c.K_muT), axis=-1)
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
