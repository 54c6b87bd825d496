"""The stall model: leading-edge suction below the stall in the low-fidelity model, none beyond."""

import dataclasses
import math

import casadi as ca
import numpy as np
import openmdao.api as om
import pytest
from fd_checks import central_jacobian

from daimyo_mdao.components.aero.stall import FIT_ANGLES, StalledAero, fit_attached_flow
from daimyo_mdao.components.constants import G
from daimyo_mdao.components.flight.plant import LFAeroModel
from daimyo_mdao.components.trajectory.flat_casadi import (
    evaluate_flat_map,
    flat_map_jacobian_casadi,
    flat_to_state_input,
)
from daimyo_mdao.components.trajectory.flat_maps import FLAT_OUTPUT_NAMES
from daimyo_mdao.components.trajectory.lf_model import (
    STALL_ANGLE,
    STALL_WIDTH,
    LFCoefficients,
    attached_share,
    lf_chordwise_force,
    lf_dynamics,
    lf_force_torque,
)
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.problem_file import problem_from_dict, problem_to_dict
from daimyo_mdao.problems.problem_spec import ProblemSpec

C0 = LFCoefficients.from_paper("baseline")
#: The baseline with the stall model (the aero block's fit gives about these).
CS = dataclasses.replace(C0, K_D=0.0026, K_S=0.38)
#: And with prop wash (the elevons have authority at zero airspeed).
CSW = dataclasses.replace(CS, kappa=13.4, K_muT=0.0009)
OUT = {n: i for i, n in enumerate(FLAT_OUTPUT_NAMES)}
LO, HI = math.degrees(STALL_ANGLE - STALL_WIDTH), math.degrees(STALL_ANGLE + STALL_WIDTH)


def _v(alpha_deg, speed=12.0):
    a = np.radians(np.asarray(alpha_deg, dtype=float))
    return speed * np.cos(a), speed * np.sin(a)


def test_attached_share_is_a_smoothstep_from_9_to_15_deg_for_numpy_and_casadi():
    alpha = np.linspace(-30.0, 30.0, 6001)
    vx, vz = _v(alpha)
    share = attached_share(vx, vz)
    inside = np.abs(alpha) <= LO - 1e-6
    outside = np.abs(alpha) >= HI + 1e-6
    assert np.all(share[inside] == 1.0) and np.all(share[outside] == 0.0)
    right = alpha >= 0
    assert np.all(np.diff(share[right]) <= 0.0)                   # monotone
    assert np.max(np.abs(np.diff(share))) < 3e-3                  # no jump (0.01 deg steps)
    np.testing.assert_array_equal(share, attached_share(vx, -vz))  # both signs of alpha
    # reversed flow and zero airspeed are stalled
    assert attached_share(-10.0, 0.5) == 0.0 and attached_share(0.0, 0.0) == 0.0
    # CasADi: the same values, and finite derivatives at zero airspeed (hover)
    x, z = ca.SX.sym("x"), ca.SX.sym("z")
    f = ca.Function("s", [x, z], [attached_share(x, z), ca.jacobian(attached_share(x, z),
                                                                    ca.vertcat(x, z))])
    for a in (0.0, 5.0, 10.0, 12.0, 14.0, 40.0):
        vx1, vz1 = _v(a)
        val, jac = f(vx1, vz1)
        assert float(val) == pytest.approx(float(attached_share(vx1, vz1)), abs=1e-15)
        assert np.all(np.isfinite(np.asarray(jac)))
    assert np.all(np.isfinite(np.asarray(f(0.0, 0.0)[1])))


def test_chordwise_force_without_suction_is_the_paper_drag_bit_for_bit():
    rng = np.random.default_rng(1)
    vx, vz = rng.normal(size=50) * 10, rng.normal(size=50) * 10
    vxs = vx * np.hypot(vx, vz)
    np.testing.assert_array_equal(lf_chordwise_force(vx, vz, vxs, C0.K_D, 0.0), -C0.K_D * vxs)
    # attached flow: the resultant of a lift K_S V^2 sin(alpha) perpendicular to the air
    # velocity has the chordwise part K_S v_z^2 (forward at either sign of alpha)
    vx1, vz1 = _v([-8.0, 3.0, 8.0], 15.0)
    f = lf_chordwise_force(vx1, vz1, vx1 * 15.0, CS.K_D, CS.K_S)
    np.testing.assert_allclose(f, -CS.K_D * vx1 * 15.0 + CS.K_S * vz1**2, rtol=1e-15)
    vx2, vz2 = _v([20.0, 60.0], 15.0)   # stalled: the drag alone
    np.testing.assert_array_equal(lf_chordwise_force(vx2, vz2, vx2 * 15.0, CS.K_D, CS.K_S),
                                  -CS.K_D * (vx2 * 15.0))


def test_coefficient_vector_keeps_the_old_sizes():
    assert CS.to_array().size == 13 and CS.has_stall and not C0.has_stall
    assert "K_S" not in C0.to_dict() and CS.to_dict()["K_S"] == 0.38
    assert LFCoefficients.from_array(C0.to_array()[:12]) == C0
    assert LFCoefficients.from_array(CS.to_array()) == CS
    with pytest.raises(BadInputError, match="expected 13"):
        LFCoefficients.from_array(np.ones(11))


def test_flat_map_with_suction_changes_only_the_thrust():
    rng = np.random.default_rng(2)
    z = np.concatenate([rng.normal(size=(30, 3)) * [3, 1, 3] + [18, 0, 0],
                        rng.normal(size=(30, 12))], 1)
    br = np.ones(30)
    off = evaluate_flat_map(z, dataclasses.replace(CS, K_S=0.0), br)
    on = evaluate_flat_map(z, CS, br)
    same = [OUT[n] for n in ("psi", "phi", "theta", "omega_x", "omega_y", "omega_z",
                             "omega_dot_x", "omega_dot_y", "omega_dot_z", "tau_x", "tau_y",
                             "tau_z", "v_local_x", "v_local_y", "v_local_z")]
    np.testing.assert_array_equal(on[:, same], off[:, same])
    vl = off[:, [OUT["v_local_x"], OUT["v_local_z"]]]
    suction = CS.K_S * attached_share(vl[:, 0], vl[:, 1]) * vl[:, 1] ** 2
    np.testing.assert_allclose(on[:, OUT["T_total"]], off[:, OUT["T_total"]] - suction,
                               rtol=1e-12, atol=1e-12)
    assert np.count_nonzero(suction > 1e-3) > 5          # the case exercises the suction


def test_flatness_round_trip_with_suction_through_the_blend():
    # level flight braking from 20 to 4 m/s: the pitch-up takes the angle of attack from
    # attached flow through the blend to stall; the inputs of the flat map produce,
    # through the model's own dynamics, the flat output's acceleration
    t = np.linspace(0.0, 2.0, 81)
    zero = np.zeros_like(t)
    vel = np.stack([20.0 - 8.0 * t, zero, zero], 1)
    acc = np.stack([-8.0 + zero, zero, zero], 1)
    jer = np.zeros_like(vel)
    pos = np.stack([20.0 * t - 4.0 * t**2, zero, 100.0 + zero], 1)
    xi, u = flat_to_state_input(pos, vel, acc, jer, np.zeros_like(vel), zero, zero, zero, CS)
    xd = lf_dynamics(xi, u, CS)
    np.testing.assert_allclose(xd[:, 6:9], acc, atol=1e-9)
    f, _ = lf_force_torque(xi, u, CS)
    np.testing.assert_allclose(f, CS.m * (acc + [0, 0, G]), atol=1e-9)
    r_alpha = []
    for x in xi:
        c, s = math.cos(x[5]), math.sin(x[5])
        vlx, vlz = c * x[6] - s * x[8], s * x[6] + c * x[8]
        r_alpha.append(math.degrees(abs(math.atan2(vlz, vlx))))
    assert min(r_alpha) < LO and max(r_alpha) > HI       # through the whole blend
    # the suction takes thrust off where the flow is attached
    _, u0 = flat_to_state_input(pos, vel, acc, jer, np.zeros_like(vel), zero, zero, zero,
                                dataclasses.replace(CS, K_S=0.0))
    total, total0 = u[:, 0] + u[:, 1], u0[:, 0] + u0[:, 1]
    assert np.all(total <= total0 + 1e-12) and np.any(total < total0 - 0.1)


@pytest.mark.parametrize("z0", ["forward", "hover"])
def test_flat_map_jacobians_with_suction_match_finite_differences(z0):
    fj = flat_map_jacobian_casadi()
    carr = CSW.to_array()
    if z0 == "forward":
        z = np.array([16.0, 0.5, 2.5, -1.0, 0.3, -2.0, 0.4, 0.2, -0.3, 0.1, 0.0, 0.2,
                      0.1, 0.05, 0.0])
    else:
        z = np.zeros(15)
        z[9] = 5.0
    out, jac, jac_c = (np.asarray(a) for a in fj(z, carr, 1.0))
    assert np.all(np.isfinite(jac)) and np.all(np.isfinite(jac_c))
    num = central_jacobian(lambda zz: fj(zz, carr, 1.0)[0], z, 1e-6)
    np.testing.assert_allclose(jac, num, rtol=1e-5, atol=1e-6)
    k_s = len(carr) - 1
    num_c = central_jacobian(lambda ks: fj(z, np.concatenate([carr[:k_s], ks]), 1.0)[0],
                             carr[k_s:], 1e-6)
    np.testing.assert_allclose(jac_c[:, k_s:], num_c, rtol=1e-5, atol=1e-6)
    if z0 == "forward":
        assert abs(jac_c[OUT["T_total"], k_s]) > 1e-3      # the suction moves the thrust


class _Avl:
    """A potential-flow stand-in: ``F_x = -K_D v_x |v| + K_S v_z^2`` exactly, plus a moment."""

    def __init__(self, k_d, k_s):
        self.k_d, self.k_s = k_d, k_s

    def force_torque(self, v, w, d):
        speed = np.linalg.norm(v, axis=1)
        f = np.stack([-self.k_d * v[:, 0] * speed + self.k_s * v[:, 2] ** 2,
                      0.1 * v[:, 1] * speed, -0.5 * v[:, 0] * v[:, 2]], axis=1)
        return f, np.stack([d[:, 0], d[:, 1], speed], axis=1)


def test_fit_attached_flow_recovers_a_known_model():
    k_d, k_s, rms = fit_attached_flow(_Avl(0.003, 0.41), 0.05)
    assert k_d == pytest.approx(0.003, rel=1e-10) and k_s == pytest.approx(0.41, rel=1e-10)
    assert rms < 1e-10
    assert np.degrees(np.abs(FIT_ANGLES)).max() <= LO + 1e-9   # only attached flow


def test_stalled_aero_is_avl_when_attached_and_the_drag_beyond():
    hf = _Avl(0.002, 0.5)
    plant = StalledAero(hf, k_d=0.003)
    alpha = np.array([0.0, 5.0, -8.9, 11.0, 13.0, 15.1, 40.0, 90.0, -60.0, 170.0])
    vx, vz = _v(alpha)
    v = np.stack([vx, np.full_like(vx, 0.4), vz], axis=1)
    w, d = np.zeros_like(v), np.tile([0.05, -0.02], (alpha.size, 1))
    f, tau = plant.force_torque(v, w, d)
    f_hf, tau_hf = hf.force_torque(v, w, d)
    np.testing.assert_array_equal(f[:, 1:], f_hf[:, 1:])
    np.testing.assert_array_equal(tau, tau_hf)
    attached = np.abs(alpha) < LO
    np.testing.assert_array_equal(f[attached, 0], f_hf[attached, 0])
    stalled = np.abs(alpha) > HI
    speed = np.linalg.norm(v, axis=1)
    np.testing.assert_allclose(f[stalled, 0], -0.003 * vx[stalled] * speed[stalled],
                               rtol=1e-14, atol=1e-14)
    keep = attached_share(vx, vz)
    blend = ~attached & ~stalled
    np.testing.assert_allclose(f[blend, 0], keep[blend] * f_hf[blend, 0]
                               + (1 - keep[blend]) * (-0.003 * vx[blend] * speed[blend]))
    # the emulator's component-first rows give the same numbers
    fr, tr = plant.force_torque_rows(v.T, w.T, d.T)
    np.testing.assert_array_equal(fr.T, f)
    np.testing.assert_array_equal(tr.T, tau)
    with pytest.raises(ValueError):
        StalledAero(hf, k_d=float("nan"))


def test_lf_plant_and_model_force_agree_with_suction():
    rng = np.random.default_rng(4)
    v = rng.normal(size=(40, 3)) * [8, 2, 3] + [12, 0, 0]
    w, d = rng.normal(size=(40, 3)) * 0.2, rng.normal(size=(40, 2)) * 0.1
    f, _ = LFAeroModel(CS).force_torque(v, w, d)
    speed = np.linalg.norm(v, axis=1)
    np.testing.assert_array_equal(f[:, 0], lf_chordwise_force(v[:, 0], v[:, 2],
                                                              v[:, 0] * speed, CS.K_D, CS.K_S))
    fr, _ = LFAeroModel(CS).force_torque_rows(v.T, w.T, d.T)
    np.testing.assert_array_equal(fr.T, f)


def test_problem_switch_widens_the_landing_and_round_trips():
    base = ProblemSpec.paper()
    assert not base.stall
    on = base.with_stall(True)
    z_out = {f.name: f for f in dict((m.name, m) for m in on.missions)["landing"].free}["z_out"]
    assert on.stall and z_out.upper == 40.0
    assert base.with_stall(True, landing_height=None).missions == base.missions
    assert on.with_stall(None) is on
    def landing_z(spec):
        return {f.name: f for f in dict((m.name, m) for m in spec.missions)["landing"].free
                }["z_out"].upper

    data = problem_to_dict(on)
    assert data["vehicle"]["stall"] is True
    back = problem_from_dict(data)           # its own landing table: kept as written
    assert back.stall and landing_z(back) == 40.0
    data["missions"]["landing"]["free"]["z_out"]["upper"] = 25.0
    assert landing_z(problem_from_dict(data)) == 25.0
    data["vehicle"]["stall"] = "yes"
    with pytest.raises(BadInputError, match="stall must be true or false"):
        problem_from_dict(data)
    # a file without its own landing table: the switch widens the paper's landing
    assert problem_from_dict({"vehicle": {"stall": True}}) == on
    assert problem_from_dict({"vehicle": {"stall": False}}) == base


def test_lf_coefficients_comp_takes_the_fit_only_with_the_switch():
    from daimyo_mdao.components.trajectory.lf_model import MODEL_NAMES
    from daimyo_mdao.problems.evaluation import LFCoefficientsComp

    out = {}
    for stall in (False, True):
        p = om.Problem()
        p.model.add_subsystem("lf", LFCoefficientsComp(stall=stall), promotes=["*"])
        p.setup()
        for n, v in C0.to_dict().items():
            p.set_val(n, v)
        p.set_val("K_D_attached", 0.0026)
        p.set_val("K_S", 0.38)
        p.run_model()
        out[stall] = LFCoefficients.from_array(p.get_val("lf_coefficients"))
        data = p.check_partials(out_stream=None, method="fd")
        for (of, wrt), v in data["lf"].items():
            np.testing.assert_allclose(v["J_fwd"], v["J_fd"], atol=1e-6, err_msg=f"{of} {wrt}")
    assert out[False] == C0
    assert out[True] == dataclasses.replace(C0, K_D=0.0026, K_S=0.38)
    assert len(MODEL_NAMES) == 13


def test_cli_switch_sets_the_stall_model_and_travels_to_the_mpi_ranks():
    import argparse

    from daimyo_mdao.cli import build_parser
    from daimyo_mdao.cli.common import problem_of
    from daimyo_mdao.cli.run import relaunch_command

    on = problem_of(argparse.Namespace(problem=None, prop_wash=None, stall="on"))
    assert on == ProblemSpec.paper().with_stall(True)
    assert problem_of(argparse.Namespace(problem=None, prop_wash="on", stall="off")) == \
        ProblemSpec.paper().with_prop_wash(True)
    args = build_parser().parse_args(["run", "--budget", "tiny", "--stall", "on",
                                      "--ranks", "2"])
    cmd = relaunch_command(args)
    assert cmd[cmd.index("--stall") + 1] == "on"
    fly = build_parser().parse_args(["fly", "--design", "baseline", "--stall", "off"])
    assert fly.stall == "off"
