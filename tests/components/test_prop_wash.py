"""Tests of the prop wash: LF model, flat map, emulator slipstream, settings (issue 16)."""

import argparse
import dataclasses
import math

import numpy as np
import openmdao.api as om
import pytest
from fd_checks import central_jacobian
from openmdao.utils.assert_utils import assert_check_partials
from scipy.integrate import solve_ivp

from daimyo_mdao.cli.common import problem_of
from daimyo_mdao.components.aero.prop_wash import (
    PropWash,
    PropWashComp,
    outer_panel_fraction,
    thrust_moment_coefficient,
)
from daimyo_mdao.components.constants import RHO, G
from daimyo_mdao.components.flight.disturbances import Disturbances, DisturbanceSamples
from daimyo_mdao.components.flight.emulator_types import Airframe, Slipstream
from daimyo_mdao.components.flight.plant import LFAeroModel, _derivative, _Plant
from daimyo_mdao.components.trajectory.flat_casadi import (
    evaluate_flat_map,
    flat_map_jacobian_casadi,
    flat_to_state_input,
)
from daimyo_mdao.components.trajectory.flat_maps import FLAT_OUTPUT_NAMES, inputs_from_torque
from daimyo_mdao.components.trajectory.lf_model import (
    LFCoefficients,
    lf_dynamics,
    lf_force_torque,
    rotation_matrix,
)
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.problem_file import problem_from_dict, problem_to_dict
from daimyo_mdao.problems.problem_spec import ProblemSpec

C0 = LFCoefficients.from_paper("baseline")
WASH = PropWash(enabled=True)
# K_muT of the baseline's trim as the aero block gives it (quick budget: trim_slope -0.0966,
# alpha_star 0.1061 rad, incidence 0.0017 rad), on the paper's K_theta and the outer panels'
# 43 % of the area
K_MUT = thrust_moment_coefficient(WASH.kappa, C0.K_theta, -0.0966, 0.1061, 0.0017, 0.43)
CPW = dataclasses.replace(C0, kappa=WASH.kappa, K_muT=K_MUT)
OUT = {n: i for i, n in enumerate(FLAT_OUTPUT_NAMES)}


def _paper_torque(xi, u, c):
    """The paper's Eq. (forces) torque, written out as before the prop wash."""
    v_loc = np.einsum("nji,nj->ni", rotation_matrix(xi[:, 3:6]), xi[:, 6:9])
    vxs = v_loc[:, 0] * np.linalg.norm(v_loc, axis=1)
    d1, d2 = u[:, 2], u[:, 3]
    return np.stack([c.K_phi * vxs * (d2 - d1), c.K_theta * vxs * (d1 + d2),
                     c.K_psi * vxs * (d2 - d1) + c.lT_y * (u[:, 1] - u[:, 0])], axis=1)


def _random_states(seed, n=30):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-0.6, 0.6, (n, 3))
    v = rng.normal(size=(n, 3)) * 5 + [15, 0, 0]
    xi = np.concatenate([rng.normal(size=(n, 3)), q, v, rng.normal(size=(n, 3))], 1)
    u = np.column_stack([rng.uniform(0, 25, (n, 2)), rng.uniform(-0.26, 0.26, (n, 2))])
    return xi, u


# ------------------------------------------------------------------ settings and kappa
def test_kappa_from_momentum_theory():
    # kappa = k_w eta 2 / (rho A_p), 12 in disk: 0.8 * 0.75 * 2 / (1.225 * 0.0730) = 13.43 m/kg
    area = math.pi * 0.3048**2 / 4
    assert WASH.disk_area == pytest.approx(area, rel=1e-12)
    assert WASH.kappa == pytest.approx(0.8 * 0.75 * 2 / (RHO * area), rel=1e-12)
    assert WASH.kappa == pytest.approx(13.43, abs=0.01)
    assert PropWash().kappa == 0.0                      # the switch off: the paper's model
    with pytest.raises(BadInputError, match="immersed_span_fraction"):
        PropWash(True, immersed_span_fraction=1.5)
    with pytest.raises(BadInputError, match="prop_wash"):
        PropWash("yes")


def test_prop_wash_comp_values_and_partials():
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("w", PropWashComp(prop_wash=WASH), promotes=["*"])
    prob.setup()
    vals = {"K_theta": 0.0096, "trim_slope": -0.0966, "alpha_star": 0.106,
            "incidence": 0.0017, "chord": [0.35, 0.3, 0.2], "y_le": [0.0, 0.2, 0.5]}
    for k, v in vals.items():
        prob.set_val(k, v)
    prob.run_model()
    # hand calculation: outer share 0.3 * 0.5 / (0.3 * 0.5 + 0.2 * 0.65) = 0.5357
    f = 0.15 / (0.15 + 0.13)
    assert outer_panel_fraction([0.35, 0.3, 0.2], [0.0, 0.2, 0.5]) == pytest.approx(f)
    assert prob.get_val("K_muT")[0] == pytest.approx(
        WASH.kappa * 0.0096 * -0.0966 * (0.106 - 0.0017) * f, rel=1e-12)
    assert prob.get_val("kappa")[0] == pytest.approx(WASH.kappa)
    data = prob.check_partials(method="fd", form="central", step=1e-7, out_stream=None)
    assert_check_partials(data, atol=1e-8, rtol=1e-5)


def test_problem_file_switch_round_trip_and_cli():
    spec = ProblemSpec.paper().with_prop_wash(True)
    tables = problem_to_dict(spec)
    assert tables["vehicle"]["prop_wash"] is True
    assert tables["vehicle"]["propeller_diameter"] == pytest.approx(0.3048)
    assert problem_from_dict(tables).prop_wash == spec.prop_wash
    assert problem_from_dict({}).prop_wash == PropWash()     # default off
    with pytest.raises(BadInputError, match=r"\[vehicle\] prop_wash must be true or false"):
        problem_from_dict({"vehicle": {"prop_wash": 1}})
    with pytest.raises(BadInputError, match=r"\[vehicle\] wake_factor"):
        problem_from_dict({"vehicle": {"wake_factor": 0.0}})
    on = problem_of(argparse.Namespace(problem=None, prop_wash="on"))
    assert on.prop_wash.enabled and on.prop_wash.kappa == pytest.approx(WASH.kappa)
    assert problem_of(argparse.Namespace(problem=None, prop_wash="off")) == ProblemSpec.paper()


# -------------------------------------------------- the switch off: today's numbers
def test_switch_off_and_zero_thrust_give_the_paper_model():
    xi, u = _random_states(1)
    _, tau_off = lf_force_torque(xi, u, C0)
    assert np.allclose(tau_off, _paper_torque(xi, u, C0), rtol=1e-12, atol=1e-12)
    # prop wash on, propellers stopped: the slipstream terms vanish
    u0 = u.copy()
    u0[:, 0:2] = 0.0
    f_on, tau_on = lf_force_torque(xi, u0, dataclasses.replace(CPW, K_muT=K_MUT))
    f_off, _ = lf_force_torque(xi, u0, C0)
    assert np.allclose(tau_on, _paper_torque(xi, u0, C0), rtol=1e-12, atol=1e-12)
    assert np.array_equal(f_on, f_off)
    # the allocation is the paper's Eq. invDyn
    v_loc = np.einsum("nji,nj->ni", rotation_matrix(xi[:, 3:6]), xi[:, 6:9])
    vxs = v_loc[:, 0] * np.linalg.norm(v_loc, axis=1)
    thrust = u[:, 0] + u[:, 1]
    inv = inputs_from_torque(tau_off, thrust, v_loc, C0)
    rx, ry = tau_off[:, 0] / C0.K_phi, tau_off[:, 1] / C0.K_theta
    assert np.allclose(inv[:, 2], (ry - rx) / (2 * vxs), rtol=1e-12, atol=1e-12)
    assert np.allclose(inv[:, 3], (rx + ry) / (2 * vxs), rtol=1e-12, atol=1e-12)


def test_flat_map_attitude_and_thrust_unchanged_elevons_paper_without_wash():
    rng = np.random.default_rng(2)
    z = np.concatenate([rng.normal(size=(20, 3)) + [20, 0, 0], rng.normal(size=(20, 12))], 1)
    br = np.ones(20)
    off = evaluate_flat_map(z, C0, br)
    on = evaluate_flat_map(z, CPW, br)
    keep = [OUT[n] for n in FLAT_OUTPUT_NAMES if not n.startswith(("T", "delta"))
            or n == "T_total"]
    assert np.array_equal(on[:, keep], off[:, keep])       # no elevon term in the force
    # without prop wash the elevons are the paper's Eq. invDyn of the map's own torque
    tau = off[:, [OUT["tau_x"], OUT["tau_y"], OUT["tau_z"]]]
    v = off[:, [OUT["v_local_x"], OUT["v_local_y"], OUT["v_local_z"]]]
    vxs = v[:, 0] * np.linalg.norm(v, axis=1)
    rx, ry = tau[:, 0] / C0.K_phi, tau[:, 1] / C0.K_theta
    assert np.allclose(off[:, OUT["delta1"]], (ry - rx) / (2 * vxs), rtol=1e-12, atol=1e-12)
    assert np.allclose(off[:, OUT["delta2"]], (rx + ry) / (2 * vxs), rtol=1e-12, atol=1e-12)
    # the 10-entry vector (no prop wash) and the 12-entry one with zeros are the same map
    assert np.array_equal(evaluate_flat_map(z, C0.to_array()[:10], br), off)


def test_plant_slipstream_vanishes_at_zero_thrust():
    rng = np.random.default_rng(3)
    n = 8
    ds = DisturbanceSamples.draw(Disturbances.none(), 1, n, 5, 0, 0.01)
    frame = Airframe.from_lf(C0)
    wash = Slipstream(kappa=CPW.kappa, derivatives=Slipstream.phi_derivatives(CPW, 0.4),
                      K_muT=CPW.K_muT, delta_ref=0.05, wake_factor=0.8,
                      disk_area=WASH.disk_area, momentum=True)
    x = np.concatenate([rng.normal(size=(3, n)), np.tile([[1.0], [0], [0], [0]], n),
                        rng.normal(size=(3, n)) + [[20], [0], [0]], rng.normal(size=(3, n))])
    u = np.concatenate([np.zeros((2, n)), rng.uniform(-0.2, 0.2, (2, n))])
    gust = np.zeros((3, n))
    aero = LFAeroModel(C0)
    plain = _derivative(x, u, gust, aero, _Plant(frame, ds, np.arange(n)))
    washed = _derivative(x, u, gust, aero,
                         _Plant(dataclasses.replace(frame, prop_wash=wash), ds, np.arange(n)))
    assert np.allclose(washed, plain, rtol=1e-12, atol=1e-12)


def test_kappa_scatter_leaves_the_other_draws_unchanged():
    a = DisturbanceSamples.draw(Disturbances(), 2, 5, 20, 7, 0.01)
    b = DisturbanceSamples.draw(dataclasses.replace(Disturbances(), prop_wash_scale=0.0),
                                2, 5, 20, 7, 0.01)
    for f in dataclasses.fields(a):
        if f.name != "prop_wash_scale":
            assert np.array_equal(getattr(a, f.name), getattr(b, f.name)), f.name
    assert b.prop_wash_scale is None
    s = a.prop_wash_scale
    assert s.shape == (10,) and np.all((s >= 0.5) & (s <= 1.5)) and np.std(s) > 0.05


# ------------------------------------------------------------------ hover physics
def test_hover_authority_is_k_theta_kappa_thrust():
    t_i = C0.m * G / 2
    xi = np.zeros((1, 12))
    xi[0, 4] = -math.pi / 2      # thrust axis up (theta = -90 deg)
    h = 1e-4
    for c in (C0, CPW):
        per = []
        for k in (2, 3):
            up, dn = np.array([[t_i, t_i, 0.0, 0.0]]), np.array([[t_i, t_i, 0.0, 0.0]])
            up[0, k], dn[0, k] = h, -h
            per.append((lf_force_torque(xi, up, c)[1] - lf_force_torque(xi, dn, c)[1])[0, 1]
                       / (2 * h))
        expected = c.K_theta * c.kappa * t_i
        assert per == pytest.approx([expected, expected], rel=1e-9, abs=1e-15)
    # finite (today 0): 0.0295 kg * 13.43 m/kg * 11.66 N = 4.6 N m per elevon radian
    assert C0.K_theta * CPW.kappa * t_i == pytest.approx(4.62, abs=0.01)


def _hover_z(snap_x=5.0):
    z = np.zeros(15)
    z[9] = snap_x                # pitch acceleration in hover comes with snap
    return z


def test_flat_map_at_hover_finite_with_exact_jacobians():
    fj = flat_map_jacobian_casadi()
    carr = CPW.to_array()
    z = _hover_z()
    out, jac, jac_c = (np.asarray(a) for a in fj(z, carr, 1.0))
    out = out.ravel()
    assert np.all(np.isfinite(out)) and np.all(np.isfinite(jac)) and np.all(np.isfinite(jac_c))
    assert out[OUT["T_total"]] == pytest.approx(C0.m * G, rel=1e-12)
    assert abs(out[OUT["delta1"]]) < math.radians(15)
    num = central_jacobian(lambda zz: fj(zz, carr, 1.0)[0], z, 1e-6)
    assert np.allclose(jac, num, rtol=1e-5, atol=1e-6)
    # relative steps; the stall model's K_S = 0 takes an absolute one
    num_c = central_jacobian(lambda cc: fj(z, cc, 1.0)[0], carr,
                             1e-6 * np.where(carr != 0.0, np.abs(carr), 1.0))
    assert np.allclose(jac_c, num_c, rtol=1e-5, atol=1e-6)
    # and in forward flight with prop wash (the kappa and K_muT columns included)
    zf = np.concatenate([[20, 1, 2], np.random.default_rng(6).normal(size=9), [0.3, 0.2, 0.1]])
    out, _, jac_c = (np.asarray(a) for a in fj(zf, carr, 1.0))
    for k in (10, 11):
        dc = np.zeros(carr.size)
        dc[k] = 1e-6 * (abs(carr[k]) or 1.0)   # the stall model's K_S = 0: an absolute step
        fd = (np.asarray(fj(zf, carr + dc, 1.0)[0]).ravel()
              - np.asarray(fj(zf, carr - dc, 1.0)[0]).ravel()) / (2 * dc[k])
        assert np.allclose(jac_c[:, k], fd, rtol=1e-5, atol=1e-8)


def test_hover_pitch_acceleration_closed_form():
    # symmetric hover, commanded pitch acceleration: delta = (I_yy qdot - K_muT T) /
    # (2 K_theta kappa T_i)
    thrust = C0.m * G
    t_i = thrust / 2
    qdot = 3.0
    d = inputs_from_torque(np.array([0.0, C0.I_yy * qdot, 0.0]), thrust, np.zeros(3), CPW)
    closed = (C0.I_yy * qdot - CPW.K_muT * thrust) / (2 * C0.K_theta * CPW.kappa * t_i)
    assert d[0] == pytest.approx(t_i) and d[1] == pytest.approx(t_i)
    assert d[2] == pytest.approx(closed, rel=1e-12) and d[3] == pytest.approx(closed, rel=1e-12)
    # the flat map through the same closed form, at its own pitch acceleration
    out = evaluate_flat_map(_hover_z()[None, :], CPW, np.ones(1))[0]
    wdy = out[OUT["omega_dot_y"]]
    assert abs(wdy) > 0.1
    closed = (C0.I_yy * wdy - CPW.K_muT * thrust) / (2 * C0.K_theta * CPW.kappa * t_i)
    assert out[OUT["delta1"]] == pytest.approx(closed, rel=1e-9)
    assert out[OUT["delta2"]] == pytest.approx(closed, rel=1e-9)
    # the hover trim of the immersed strip: qdot = 0 needs delta = -K_muT / (K_theta kappa)
    trim = inputs_from_torque(np.zeros(3), thrust, np.zeros(3), CPW)[2]
    assert trim == pytest.approx(-CPW.K_muT / (C0.K_theta * CPW.kappa), rel=1e-12)
    assert 0.0 < math.degrees(trim) < 1.0


def test_side_mapping_one_propeller_stopped():
    # T1 (left propeller) runs, T2 stopped, no airspeed: only delta2 (left elevon) acts
    xi = np.zeros((1, 12))
    xi[0, 4] = -math.pi / 2
    t1 = 20.0
    _, base = lf_force_torque(xi, np.array([[t1, 0.0, 0.0, 0.0]]), CPW)
    _, d1 = lf_force_torque(xi, np.array([[t1, 0.0, 0.1, 0.0]]), CPW)
    _, d2 = lf_force_torque(xi, np.array([[t1, 0.0, 0.0, 0.1]]), CPW)
    assert np.allclose(d1 - base, 0.0, atol=1e-15)
    roll = (d2 - base)[0, 0]
    # the left elevon down lifts the left wing (+y): roll about +x is positive
    assert roll == pytest.approx(CPW.K_phi * CPW.kappa * t1 * 0.1, rel=1e-12) and roll > 0
    assert (d2 - base)[0, 1] > 0
    # the emulator's slipstream: the same sides, with momentum theory
    wash = Slipstream(kappa=CPW.kappa, derivatives=Slipstream.phi_derivatives(CPW, 0.4),
                      K_muT=CPW.K_muT, wake_factor=0.8, disk_area=WASH.disk_area,
                      momentum=True)
    zero = np.zeros(1)
    f_a, t_a = wash.force_torque_rows(zero, np.full(1, t1), zero, np.array([[0.1], [0.0]]))
    f_b, t_b = wash.force_torque_rows(zero, np.full(1, t1), zero, np.array([[0.0], [0.1]]))
    f_0, t_0 = wash.force_torque_rows(zero, np.full(1, t1), zero, np.zeros((2, 1)))
    assert np.allclose(t_a - t_0, 0.0) and np.allclose(f_a - f_0, 0.0)
    assert (t_b - t_0)[0, 0] == pytest.approx(roll, rel=1e-12)   # hover: w = kappa T exactly
    assert (f_b - f_0)[2, 0] > 0                                 # elevon lift along +z
    assert t_0[1, 0] == pytest.approx(CPW.K_muT * t1, rel=1e-12)  # the strip's moment


def test_cruise_authority_changes_by_a_few_per_cent():
    # baseline cruise: 27 m/s level, thrust = drag = K_D V^2 (paper's K_D), each propeller half
    v0 = 27.0
    t_i = C0.K_D * v0**2 / 2
    gain_lf = CPW.kappa * t_i / v0**2
    assert 0.01 < gain_lf < 0.06                      # 3.2 % for the baseline
    wash = Slipstream(kappa=CPW.kappa, derivatives=Slipstream.phi_derivatives(CPW),
                      wake_factor=WASH.wake_factor, disk_area=WASH.disk_area, momentum=True)
    gain_mt = float(wash.flow_increment(np.array([v0]), np.array([t_i]))[0]) / v0**2
    assert 0.01 < gain_mt < 0.06
    # momentum theory: far above the induced velocity the increment tends to
    # kappa T / sqrt(k_w) (velocity, not pressure, grows by sqrt(k_w)); in hover kappa T
    assert gain_mt == pytest.approx(gain_lf / math.sqrt(WASH.wake_factor), rel=0.03)
    hover = wash.flow_increment(np.zeros(1), np.array([11.7]))[0]
    assert hover == pytest.approx(CPW.kappa * 11.7, rel=1e-12)
    # descent through the own wake (v_x < 0) is treated as hover
    assert wash.flow_increment(np.array([-3.0]), np.array([11.7]))[0] == hover


def test_flatness_round_trip_through_hover():
    # a planar manoeuvre that starts and passes through hover (v = 0 at t = 0 and pi)
    amp_x, amp_z, w = 2.0, 0.5, 1.0

    def flat(t):
        t = np.atleast_1d(t)
        s, co = np.sin(w * t), np.cos(w * t)
        zero = np.zeros_like(t)

        def vec(x, z):
            return np.stack([amp_x * x, zero, amp_z * z], 1)

        pos = vec(1 - co, 1 - co) + [0, 0, 100]
        return (pos, vec(w * s, w * s), vec(w**2 * co, w**2 * co),
                vec(-(w**3) * s, -(w**3) * s), vec(-(w**4) * co, -(w**4) * co),
                zero, zero, zero)

    def state_input(t):
        return flat_to_state_input(*flat(t), CPW)

    xi0, u0 = state_input(0.0)
    assert np.all(np.isfinite(u0)) and np.abs(u0[0, 2:4]).max() < math.radians(15)
    t_end = 4.0
    sol = solve_ivp(lambda t, x: lf_dynamics(x, state_input(t)[1][0], CPW), (0, t_end),
                    xi0[0], method="DOP853", rtol=1e-10, atol=1e-10, dense_output=True,
                    max_step=0.05)
    tt = np.linspace(0, t_end, 41)
    xi_ref, u_ref = state_input(tt)
    xi_sim = sol.sol(tt).T
    assert np.abs(u_ref[:, 2:4]).max() < math.radians(15)
    assert np.abs(xi_sim[:, 0:3] - xi_ref[:, 0:3]).max() < 1e-4
    assert np.abs(xi_sim[:, 3:6] - xi_ref[:, 3:6]).max() < 1e-4
    # without prop wash the same manoeuvre needs unbounded elevons at hover
    _, u_paper = flat_to_state_input(*flat(np.array([1e-3])), C0)
    assert np.abs(u_paper[0, 2:4]).max() > 1.0


def test_negative_thrust_blows_no_slipstream():
    # an optimiser's iterate below the thrust limit: the elevon behind it sees the free
    # stream only, so w_i never crosses zero (the flat map's elevons stay finite)
    from daimyo_mdao.components.trajectory.lf_model import lf_elevons

    args = dict(vxs=50.0, k_phi=0.02, k_theta=0.01, kappa=13.4, k_mut=-5.6e-4)
    at_zero = lf_elevons(0.01, 0.02, 10.0, 10.0, 0.0, **args)
    below = lf_elevons(0.01, 0.02, 10.0, 10.0, -400.0, **args)
    assert below == at_zero
    assert np.all(np.isfinite(below))


def test_takeoff_pre_problem_with_prop_wash_keeps_the_thrust_optimum():
    # the baseline's AVL-based coefficients (quick budget) with its prop wash: the force
    # equation holds no elevon term, so the pre-problem's optimum is the paper model's;
    # the elevons need less deflection (an iterate with T < 0 once made it diverge)
    from daimyo_mdao.components.trajectory.boundary_conditions import (
        solve_boundary_conditions,
    )

    avl = LFCoefficients(m=2.377915, I_xx=0.11089073, I_yy=0.02819391991, I_zz=0.13908464991,
                         lT_y=0.35, K_L=0.59329067184, K_D=0.0047196031, K_phi=0.0197924299,
                         K_theta=0.0096065267, K_psi=0.00123538479, kappa=13.4253417782,
                         K_muT=-0.000557260815)
    paper_model = dataclasses.replace(avl, kappa=0.0, K_muT=0.0)
    off = solve_boundary_conditions("takeoff", paper_model)
    on = solve_boundary_conditions("takeoff", avl)
    assert on.T == pytest.approx(off.T, rel=1e-5)
    assert on.free["x_out"] == pytest.approx(off.free["x_out"], rel=1e-5)
    assert on.thrust_integral == pytest.approx(off.thrust_integral, rel=1e-5)
