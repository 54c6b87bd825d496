"""Tests of the low-fidelity model and the flat maps (components/flatness.py)."""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from daimyo_mdao.components.constants import G
from daimyo_mdao.components.trajectory.flat_casadi import (
    attitude_thrust_from_force_casadi,
    evaluate_flat_map,
    flat_map_jacobian_casadi,
    flat_to_state_input,
    lf_dynamics_casadi,
)
from daimyo_mdao.components.trajectory.flat_maps import (
    FLAT_OUTPUT_NAMES,
    attitude_thrust_from_force,
    inputs_from_torque,
    principal_roll,
)
from daimyo_mdao.components.trajectory.lf_model import (
    COEFF_NAMES,
    LFCoefficients,
    euler_rates,
    lf_dynamics,
    lf_force_torque,
    rates_matrix,
    rotation_matrix,
)
from daimyo_mdao.errors import BadInputError

C = LFCoefficients.from_paper("baseline")


def helix(t, radius=30.0, w=0.7, amp=2.0):
    """Analytic climbing/descending turn with its derivatives up to snap."""
    t = np.atleast_1d(t)
    s, co = np.sin(w * t), np.cos(w * t)
    z0 = np.zeros_like(t)
    pos = np.stack([radius * s, -radius * co, 100 + amp * np.sin(t)], 1)
    vel = np.stack([radius * w * co, radius * w * s, amp * np.cos(t)], 1)
    acc = np.stack([-radius * w**2 * s, radius * w**2 * co, -amp * np.sin(t)], 1)
    jer = np.stack([-radius * w**3 * co, -radius * w**3 * s, -amp * np.cos(t)], 1)
    sna = np.stack([radius * w**4 * s, -radius * w**4 * co, amp * np.sin(t)], 1)
    psi = w * t + 0.1 * np.sin(t)
    psid = w + 0.1 * np.cos(t)
    psidd = -0.1 * np.sin(t) + z0
    return pos, vel, acc, jer, sna, psi, psid, psidd


def test_from_paper_values():
    # paper Table of variables, baseline column
    assert C.m == pytest.approx(2.3764)
    assert C.K_L == pytest.approx(0.6014)
    assert C.lT_y == pytest.approx(0.35)
    d = C.to_dict()
    assert tuple(d) == COEFF_NAMES
    assert LFCoefficients.from_mapping(d) == C
    assert LFCoefficients.from_array(C.to_array()) == C
    assert LFCoefficients.from_paper("design1").K_L == pytest.approx(0.722)


@pytest.mark.parametrize(
    "change, msg",
    [
        ({"m": -1.0}, "m must be > 0"),
        ({"K_L": 0.0}, "K_L must be > 0"),
        ({"K_D": -1e-3}, "K_D must be >= 0"),
        ({"I_xx": float("nan")}, "not finite"),
        ({"K_phi": True}, "must be a number"),
        ({"K_psi": "0.1"}, "must be a number"),
        ({"bogus": 1.0}, "unknown"),
    ],
)
def test_from_mapping_rejects(change, msg):
    d = {**C.to_dict(), **change}
    with pytest.raises(BadInputError, match=msg):
        LFCoefficients.from_mapping(d)


def test_from_mapping_missing_and_extra_allowed():
    d = C.to_dict()
    del d["K_theta"]
    with pytest.raises(BadInputError, match="missing.*K_theta"):
        LFCoefficients.from_mapping(d)
    assert LFCoefficients.from_mapping({**C.to_dict(), "S": 0.3}, allow_extra=True) == C


def test_rotation_matrix_orthonormal_and_composition():
    rng = np.random.default_rng(0)
    q = rng.uniform(-3, 3, size=(20, 3))
    r = rotation_matrix(q)
    assert np.allclose(np.einsum("nij,nkj->nik", r, r), np.eye(3), atol=1e-14)
    assert np.allclose(np.linalg.det(r), 1.0)

    def rz(a):
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    def rx(a):
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    def ry(a):
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    for qi, ri in zip(q, r):
        assert np.allclose(ri, rz(qi[0]) @ rx(qi[1]) @ ry(qi[2]), atol=1e-14)
    # positive theta tips the nose (body x) down; positive phi lifts the left wing (+y)
    assert rotation_matrix([0, 0, 0.1])[2, 0] < 0
    assert rotation_matrix([0, 0.1, 0])[2, 1] > 0


def test_euler_rates_inverse_and_kinematics():
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.2, 1.2, size=(30, 3))
    w = rng.normal(size=(30, 3))
    qd = euler_rates(q, w)
    assert np.allclose(np.einsum("nij,nj->ni", rates_matrix(q), qd), w, atol=1e-12)
    # R_dot = R [omega]x, checked by central differences
    h = 1e-6
    r_dot = (rotation_matrix(q + h * qd) - rotation_matrix(q - h * qd)) / (2 * h)
    skew = np.zeros((30, 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    skew -= skew.transpose(0, 2, 1)
    assert np.allclose(r_dot, rotation_matrix(q) @ skew, atol=1e-7)


def test_cruise_trim_hand_calculation():
    # steady level flight: tan(theta) = -m g / (K_L V^2), T = K_D V^2 cos - m g sin
    v_inf = 27.56
    theta = math.atan2(-C.m * G, C.K_L * v_inf**2)
    thrust = C.K_D * v_inf**2 * math.cos(theta) - C.m * G * math.sin(theta)
    n = 3
    z3 = np.zeros((n, 3))
    vel = np.tile([v_inf, 0, 0], (n, 1))
    xi, u = flat_to_state_input(z3, vel, z3, z3, z3, np.zeros(n), np.zeros(n), np.zeros(n), C)
    assert np.allclose(xi[:, 4], 0.0) and np.allclose(xi[:, 5], theta)
    assert np.allclose(u[:, 0] + u[:, 1], thrust)
    assert np.allclose(u[:, 0], u[:, 1]) and np.allclose(u[:, 2:], 0.0, atol=1e-15)
    assert np.allclose(lf_dynamics(xi, u, C), np.concatenate([vel, np.zeros((n, 9))], 1),
                       atol=1e-12)
    assert theta == pytest.approx(-0.05, abs=0.005)  # paper Table of missions: q3 = -0.05


def test_hover_is_thrust_axis_up():
    phi, theta, thrust = attitude_thrust_from_force([0, 0, C.m * G], 0.0, [0, 0, 0], C)
    assert phi == 0.0 and theta == pytest.approx(-np.pi / 2) and thrust == pytest.approx(C.m * G)


def test_flat_map_algebraic_round_trip():
    t = np.linspace(0, 4, 60)
    pos, vel, acc, jer, sna, psi, psid, psidd = helix(t)
    xi, u, ex = flat_to_state_input(pos, vel, acc, jer, sna, psi, psid, psidd, C, full=True)
    xd = lf_dynamics(xi, u, C)
    assert np.allclose(xd[:, 0:3], vel, atol=1e-12)
    assert np.allclose(xd[:, 6:9], acc, atol=1e-10)
    assert np.allclose(xd[:, 3:6], ex["q_dot"], atol=1e-10)
    assert np.allclose(xd[:, 9:12], ex["omega_dot"], atol=1e-9)
    # the q_dot of the map is the time derivative of q (central differences)
    qd_fd = np.gradient(xi[:, 3:6], t, axis=0, edge_order=2)
    assert np.allclose(qd_fd[1:-1], ex["q_dot"][1:-1], atol=5e-4)
    # the force the inputs produce is the force the flat output asks for
    f, tau = lf_force_torque(xi, u, C)
    assert np.allclose(f, C.m * (acc + [0, 0, G]), atol=1e-10)
    assert np.allclose(tau, ex["tau"], atol=1e-10)


def test_integrated_round_trip_solve_ivp():
    # integrate the LF equations from xi(0) with u(t) from the flat map: back to xi(t)
    t_end = 3.0

    def u_of(t):
        pos, vel, acc, jer, sna, psi, psid, psidd = helix(t)
        return flat_to_state_input(pos, vel, acc, jer, sna, psi, psid, psidd, C)

    xi0, _ = u_of(0.0)
    sol = solve_ivp(lambda t, x: lf_dynamics(x, u_of(t)[1][0], C), (0, t_end), xi0[0],
                    method="DOP853", rtol=1e-11, atol=1e-11, dense_output=True)
    tt = np.linspace(0, t_end, 31)
    xi_ref, _ = u_of(tt)
    xi_sim = sol.sol(tt).T
    assert np.abs(xi_sim[:, 0:3] - xi_ref[:, 0:3]).max() < 1e-3
    assert np.abs(xi_sim[:, 3:6] - xi_ref[:, 3:6]).max() < 1e-4


def test_takeoff_force_flip_has_no_pi_jump():
    # planar decelerating climb: required force points down first, then up
    t = np.linspace(0, 2, 201)
    az = -15.0 + 12.0 * t  # f_z = m (a_z + g) < 0 for t < 0.43 s
    n = t.size
    z = np.zeros(n)
    acc = np.column_stack([6.0 + z, z, az])
    vel = np.column_stack([5 + 6 * t, z, 10 - 15 * t + 6 * t**2])
    jer = np.column_stack([z, z, 12.0 + z])
    xi, u = flat_to_state_input(np.zeros((n, 3)), vel, acc, jer, np.zeros((n, 3)), z, z, z, C)
    assert np.all(xi[:, 4] == 0.0)  # wings level throughout
    assert np.abs(np.diff(xi[:, 5])).max() < 0.1  # pitch continuous
    assert np.abs(np.diff(u, axis=0)).max() < 1.0
    # the paper's two-argument arctangent would have started inverted
    f = C.m * (acc + [0, 0, G])
    paper_phi = -np.arctan2(f[:, 1], f[:, 2])
    assert abs(abs(paper_phi[0]) - np.pi) < 1e-12 and paper_phi[-1] == 0.0


def test_branch_follows_phi_prev_and_flip_symmetry():
    rng = np.random.default_rng(3)
    f = rng.normal(size=(10, 3)) * 10 + [0, 0, 20]
    v = rng.normal(size=(10, 3)) + [20, 0, 0]
    psi = rng.uniform(-1, 1, 10)
    phi0, th0, t0 = attitude_thrust_from_force(f, psi, v, C)
    assert np.all(np.abs(phi0) <= np.pi / 2 + 1e-12)
    phi1, th1, t1 = attitude_thrust_from_force(f, psi, v, C, phi_prev=phi0 + np.pi)
    assert np.allclose(phi1, phi0 + np.pi) and np.allclose(th1, -th0) and np.allclose(t1, t0)
    # both branches produce the required force
    for phi, th, thrust in ((phi0, th0, t0), (phi1, th1, t1)):
        q = np.column_stack([psi, phi, th])
        xi = np.concatenate([np.zeros((10, 3)), q, v, np.zeros((10, 3))], 1)
        uu = np.column_stack([thrust / 2, thrust / 2, np.zeros(10), np.zeros(10)])
        assert np.allclose(lf_force_torque(xi, uu, C)[0], f, atol=1e-10)
    _, th2, _ = attitude_thrust_from_force(f, psi, v, C, theta_prev=th0 + 2 * np.pi)
    assert np.allclose(th2, th0 + 2 * np.pi)


def test_flat_map_continuous_through_3d_force_reversal():
    # yawing trajectory whose lateral and vertical force both pass near zero
    t = np.linspace(0, 3, 301)
    n = t.size
    z = np.zeros(n)
    acc = np.column_stack([z + 1.0, 2.0 * np.sin(2 * t), -G - 3.0 * np.cos(1.5 * t)])
    jer = np.column_stack([z, 4.0 * np.cos(2 * t), 4.5 * np.sin(1.5 * t)])
    sna = np.column_stack([z, -8.0 * np.sin(2 * t), 6.75 * np.cos(1.5 * t)])
    vel = np.column_stack([15 + t, -np.cos(2 * t), -2 * np.sin(1.5 * t)])
    psi, psid = 0.2 * t, 0.2 + z
    xi, u = flat_to_state_input(np.zeros((n, 3)), vel, acc, jer, sna, psi, psid, z, C)
    assert np.abs(np.diff(xi[:, 3:6], axis=0)).max() < 0.3
    p = principal_roll(C.m * (acc + [0, 0, G]), psi)
    assert np.abs(np.diff(p)).max() > 2.0  # the principal value does jump here


def test_inputs_from_torque_inverts_lf_torque():
    rng = np.random.default_rng(4)
    n = 25
    q = rng.uniform(-0.5, 0.5, (n, 3))
    v = rng.normal(size=(n, 3)) + [20, 0, 0]
    xi = np.concatenate([np.zeros((n, 3)), q, v, np.zeros((n, 3))], 1)
    u = np.column_stack([rng.uniform(0, 25, (n, 2)), rng.uniform(-0.26, 0.26, (n, 2))])
    _, tau = lf_force_torque(xi, u, C)
    v_loc = np.einsum("nji,nj->ni", rotation_matrix(q), v)
    assert np.allclose(inputs_from_torque(tau, u[:, 0] + u[:, 1], v_loc, C), u, atol=1e-11)


def test_casadi_twins_match_numpy():
    rng = np.random.default_rng(5)
    fdyn = lf_dynamics_casadi()
    fdyn_w = lf_dynamics_casadi(with_wind=True)
    fatt = attitude_thrust_from_force_casadi()
    carr = C.to_array()
    for _ in range(10):
        xi = np.concatenate([rng.normal(size=3), rng.uniform(-1, 1, 3), rng.normal(size=3) +
                             [15, 0, 0], rng.normal(size=3)])
        u = np.concatenate([rng.uniform(0, 25, 2), rng.uniform(-0.2, 0.2, 2)])
        wind = rng.normal(size=3)
        assert np.allclose(np.asarray(fdyn(xi, u, carr)).ravel(), lf_dynamics(xi, u, C))
        assert np.allclose(np.asarray(fdyn_w(xi, u, carr, wind)).ravel(),
                           lf_dynamics(xi, u, C, wind=wind))
        f = rng.normal(size=3) * 10
        phi, th, thrust = attitude_thrust_from_force(f, xi[3], xi[6:9], C)
        br = 1.0 if np.cos(phi - np.arctan2(*(
            np.array([-(-np.sin(xi[3]) * f[0] + np.cos(xi[3]) * f[1]), f[2]])))) > 0 else -1.0
        res = [float(r) for r in fatt(f, xi[3], xi[6:9], carr, br)]
        assert res[0] == pytest.approx(phi) and res[2] == pytest.approx(thrust)
        assert np.cos(res[1] - th) == pytest.approx(1.0)


def test_flat_map_jacobian_matches_finite_differences():
    rng = np.random.default_rng(6)
    fj = flat_map_jacobian_casadi()
    zc = np.concatenate([[20, 1, 2], rng.normal(size=9), [0.3, 0.2, 0.1]])
    out, jac, jac_c = fj(zc, C.to_array(), 1.0)
    jac, jac_c = np.asarray(jac), np.asarray(jac_c)
    h = 1e-6
    num = np.zeros_like(jac)
    for k in range(15):
        dz = np.zeros(15)
        dz[k] = h
        num[:, k] = (np.asarray(fj(zc + dz, C.to_array(), 1.0)[0]).ravel()
                     - np.asarray(fj(zc - dz, C.to_array(), 1.0)[0]).ravel()) / (2 * h)
    assert np.allclose(jac, num, rtol=1e-5, atol=1e-6)
    carr = C.to_array()
    num_c = np.zeros_like(jac_c)
    for k in range(len(COEFF_NAMES)):  # the prop-wash columns: tests/components/test_prop_wash.py
        dc = np.zeros(carr.size)
        dc[k] = 1e-6 * carr[k]
        num_c[:, k] = (np.asarray(fj(zc, carr + dc, 1.0)[0]).ravel()
                       - np.asarray(fj(zc, carr - dc, 1.0)[0]).ravel()) / (2 * dc[k])
    k = len(COEFF_NAMES)
    assert np.allclose(jac_c[:, :k], num_c[:, :k], rtol=1e-5, atol=1e-5)
    # the vectorised evaluation returns the same per node
    zs = np.stack([zc, zc, zc + 0.1])
    o, j, jc = evaluate_flat_map(zs, C, np.array([1.0, -1.0, 1.0]), with_jac=True)
    assert o.shape == (3, len(FLAT_OUTPUT_NAMES)) and j.shape == (3, 24, 15)
    assert np.allclose(j[0], jac) and np.allclose(jc[0], jac_c)
    assert np.allclose(j[2], np.asarray(fj(zc + 0.1, C.to_array(), 1.0)[1]))
    assert np.allclose(j[1], np.asarray(fj(zc, C.to_array(), -1.0)[1]))
    # flipped branch: roll + pi, pitch negated, same thrust, same roll rate
    assert np.allclose(np.cos(o[1, 1] - o[0, 1]), -1.0)
    assert o[1, 2] == pytest.approx(-o[0, 2]) and o[1, 13] == pytest.approx(o[0, 13])
    assert j[1][1] == pytest.approx(j[0][1])


def test_casadi_flat_map_is_symbolic_function():
    assert isinstance(flat_map_jacobian_casadi(), ca.Function)
    assert flat_map_jacobian_casadi().n_in() == 3
