"""The flat maps of Appendix A in numpy: force to attitude and thrust, torque to inputs.

The tail-sitter is differentially flat in ``sigma = (x, y, z, psi)``; these maps send
the required force and torque to the attitude, total thrust and the four inputs, and
choose the roll branch.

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
"""

from __future__ import annotations

import numpy as np

from daimyo_mdao.components.trajectory.lf_model import (
    LFCoefficients,
    attached_share,
    lf_elevons,
)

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
    if c.K_S != 0.0:   # the stall model's suction along the thrust axis (lf_chordwise_force)
        vlx = np.cos(theta) * v1x - np.sin(theta) * v2z
        vlz = np.sin(theta) * v1x + np.cos(theta) * v2z
        thrust = thrust - c.K_S * attached_share(vlx, vlz) * (vlz * vlz)
    if theta_prev is not None:
        tp = np.asarray(theta_prev, dtype=float)
        theta = theta + 2.0 * np.pi * np.round((tp - theta) / (2.0 * np.pi))
    return phi, theta, thrust


def inputs_from_torque(
    tau_local: np.ndarray, T_total: np.ndarray, v_local: np.ndarray, c: LFCoefficients
) -> np.ndarray:
    """Allocate torque and total thrust to ``(T1, T2, delta1, delta2)`` (Eq. invDyn).

    The differential thrust follows from the yaw and roll torques; the elevons from
    the roll and pitch torques with the prop wash of the model
    (:func:`~daimyo_mdao.components.trajectory.lf_model.lf_elevons`).

    Parameters
    ----------
    tau_local : array_like, shape (..., 3)
        Required torque in the body frame [N m].
    T_total : array_like, shape (...)
        Total thrust [N].
    v_local : array_like, shape (..., 3)
        Air-relative velocity in the body frame [m/s]; without prop wash the
        elevons need ``v_x |v| != 0``.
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
    t1, t2 = 0.5 * thrust + diff, 0.5 * thrust - diff
    with np.errstate(divide="ignore", invalid="ignore"):
        d1, d2 = lf_elevons(tau[..., 0], tau[..., 1], thrust, t1, t2, vxs, c.K_phi,
                            c.K_theta, c.kappa, c.K_muT)
    return np.stack([t1, t2, d1, d2], axis=-1)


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
