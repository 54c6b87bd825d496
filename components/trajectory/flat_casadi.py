"""The low-fidelity model and the flat maps as CasADi expressions (values and exact Jacobians).

The flat map sends the flat output ``sigma = (x, y, z, psi)`` and its derivatives to the
state ``xi = (p_global, q, v_global, omega_local)`` and the input ``u = (T1, T2, delta1,
delta2)``. All CasADi functions take the coefficient vector ``c`` (13,) in the order of
:data:`~daimyo_mdao.components.trajectory.lf_model.MODEL_NAMES` (``LFCoefficients.to_array()``):
the paper's ten coefficients, then the prop wash's ``kappa`` and ``K_muT`` (0 without it)
and the stall model's suction ``K_S`` (0 without it; it changes only the thrust, along
whose axis it acts: :func:`~daimyo_mdao.components.trajectory.lf_model.lf_chordwise_force`).
With prop wash the elevons see ``w_i = v_x |v| + kappa T_j``
(:func:`~daimyo_mdao.components.trajectory.lf_model.lf_torque`): the force equation
holds no elevon term, so roll, pitch and total thrust are those of the paper's flat
map, and the elevons follow from the moment equations
(:func:`~daimyo_mdao.components.trajectory.lf_model.lf_elevons`, the same expressions
as the numpy model), with exact Jacobians.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from daimyo_mdao.components.constants import G
from daimyo_mdao.components.trajectory.flat_maps import (
    FLAT_INPUT_NAMES,
    _align,
    branch_for,
)
from daimyo_mdao.components.trajectory.lf_model import (
    MODEL_NAMES,
    SPEED_FLOOR_SQ,
    LFCoefficients,
    attached_share,
    lf_chordwise_force,
    lf_elevons,
    lf_torque,
)

#: Length of the coefficient vector ``c``.
N_COEFF: int = len(MODEL_NAMES)




def _speed(v):
    """Airspeed ``|v|`` of a CasADi vector, finite derivatives at zero (:data:`SPEED_FLOOR_SQ`)."""
    return ca.sqrt(ca.sumsqr(v) + SPEED_FLOOR_SQ)


def _split(c):
    return [c[i] for i in range(N_COEFF)]


def _sym_attitude_thrust(f, psi, v, c, b):
    """Symbolic roll, pitch, thrust, and the intermediate frames (``b`` = roll branch)."""
    m, ixx, iyy, izz, lty, kl, kd, kphi, ktheta, kpsi, kappa, kmut, ks = _split(c)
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
    speed = _speed(v)
    a_ = f1x + kl * v1x * speed
    b_ = -(f2z + kl * v2z * speed)
    theta = ca.atan2(b_, a_)
    cth, sth = ca.cos(theta), ca.sin(theta)
    v_loc = ca.vertcat(cth * v1x - sth * v2z, v2y, sth * v1x + cth * v2z)
    # T = m a_x - F_x,aero along the thrust axis; the suction term is 0 for K_S = 0
    thrust = ((-f2z - kd * v2z * speed) * sth + (f1x + kd * v1x * speed) * cth
              - ks * attached_share(v_loc[0], v_loc[2]) * (v_loc[2] * v_loc[2]))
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
    m, ixx, iyy, izz, lty, kl, kd, kphi, ktheta, kpsi, kappa, kmut, ks = _split(c)
    vxs = v_loc[0] * _speed(v_loc)
    diff = (kpsi / kphi * tau[0] - tau[2]) / (2 * lty)
    t1, t2 = 0.5 * thrust + diff, 0.5 * thrust - diff
    d1, d2 = lf_elevons(tau[0], tau[1], thrust, t1, t2, vxs, kphi, ktheta, kappa, kmut)
    return ca.vertcat(t1, t2, d1, d2)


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
    m, ixx, iyy, izz, lty, kl, kd, kphi, ktheta, kpsi, kappa, kmut, ks = _split(c)
    r = _sym_rotation(xi[3:6])
    v_air = xi[6:9] if wind is None else xi[6:9] - wind
    v_loc = ca.mtimes(r.T, v_air)
    speed = _speed(v_loc)
    vxs = v_loc[0] * speed
    f_x = lf_chordwise_force(v_loc[0], v_loc[2], vxs, kd, ks)
    f_loc = ca.vertcat(u[0] + u[1] + f_x, 0, -kl * v_loc[2] * speed)
    tau = ca.vertcat(*lf_torque(vxs, u[0], u[1], u[2], u[3], kphi, ktheta, kpsi, lty, kappa,
                                kmut))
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
        ``lf_dynamics(xi[12], u[4], c[12]) -> xi_dot[12]``.
    """
    xi = ca.SX.sym("xi", 12)
    u = ca.SX.sym("u", 4)
    c = ca.SX.sym("c", N_COEFF)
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
        ``attitude_thrust(f[3], psi, v[3], c[12], branch) -> (phi, theta, T_total)``
        with ``branch = +1`` for ``phi = atan2(-f'_y, f'_z)`` and ``-1`` for the
        flipped branch; ``phi`` and ``theta`` are in ``(-pi, pi]``.
    """
    f = ca.SX.sym("f", 3)
    psi = ca.SX.sym("psi")
    v = ca.SX.sym("v", 3)
    c = ca.SX.sym("c", N_COEFF)
    b = ca.SX.sym("branch")
    phi, theta, thrust, _, _ = _sym_attitude_thrust(f, psi, v, c, b)
    return ca.Function(
        "attitude_thrust", [f, psi, v, c, b], [phi, theta, thrust],
        ["f", "psi", "v", "c", "branch"], ["phi", "theta", "T_total"],
    )


@lru_cache(maxsize=None)
def _flat_map_sx():
    z = ca.SX.sym("z", len(FLAT_INPUT_NAMES))
    c = ca.SX.sym("c", N_COEFF)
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
        ``flat_map(z[15], c[12], branch) -> out[24]`` with ``z`` ordered as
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
        ``flat_map_jac(z[15], c[12], branch) -> (out[24], d_out_dz[24x15], d_out_dc[24x12])``.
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
    c : LFCoefficients or ndarray (13,)
        Model coefficients (10 entries: no prop wash; 12: no stall model).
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
    jac_c : ndarray, shape (N, 24, 13)
        Only with ``with_jac``: ``d out / d c`` per node.
    """
    z = np.asarray(z, dtype=float)
    n = z.shape[0]
    carr = c.to_array() if isinstance(c, LFCoefficients) else np.asarray(c, dtype=float)
    if carr.size < N_COEFF:  # 10: the paper's (no prop wash), 12: no stall model
        carr = np.concatenate([carr, np.zeros(N_COEFF - carr.size)])
    fun = _mapped(n, with_jac)
    cm = np.repeat(carr[:, None], n, axis=1)
    res = fun(z.T, cm, np.asarray(branch, dtype=float).reshape(1, n))
    if with_jac:
        out = np.asarray(res[0]).T
        jac = np.asarray(res[1]).reshape(24, n, 15).transpose(1, 0, 2)
        jac_c = np.asarray(res[2]).reshape(24, n, N_COEFF).transpose(1, 0, 2)
        return out, jac, jac_c
    return np.asarray(res).T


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
