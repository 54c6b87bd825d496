"""Tests of the B-spline flat OCP, its components and the nested mission group."""

import math

import numpy as np
import openmdao.api as om
import pytest
from openmdao.utils.assert_utils import assert_check_partials
from scipy.integrate import solve_ivp

from daimyo_mdao.components.trajectory.boundary_conditions import input_violation
from daimyo_mdao.components.trajectory.bspline import N_BASIS, BSplineBasis, knot_vector
from daimyo_mdao.components.trajectory.initial_guess import InitialGuessComp, initial_coefficients
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients, lf_dynamics
from daimyo_mdao.components.trajectory.mission_groups import (
    MissionTrajectoryGroup,
    ReferenceComp,
    build_ocp_problem,
)
from daimyo_mdao.components.trajectory.missions import MISSION_NAMES, get_mission
from daimyo_mdao.components.trajectory.ocp_comps import StateAssemblyComp
from daimyo_mdao.components.trajectory.reference import ReferenceTrajectory
from daimyo_mdao.components.trajectory.solve import (
    reference_from_coefficients,
    solve_mission,
    solve_mission_full,
)

BASE = LFCoefficients.from_paper("baseline")
D1 = LFCoefficients.from_paper("design1")


@pytest.fixture(scope="module")
def solutions():
    return {m: solve_mission_full(m, BASE) for m in MISSION_NAMES}


def test_basis_is_the_papers():
    knots = knot_vector()
    assert len(np.unique(knots)) == 9 and knots.size == N_BASIS + 5 + 1
    tau = np.linspace(0, 1, 57)
    b = BSplineBasis(tau)
    assert b.mats[0].shape == (57, 13)
    assert np.allclose(b.mats[0].sum(axis=1), 1.0)  # partition of unity
    # a quintic is in the span: least squares reproduces it and its derivatives
    poly = np.polynomial.Polynomial([1.0, -2.0, 0.5, 3.0, -1.0, 0.7])
    coef, *_ = np.linalg.lstsq(b.mats[0], poly(tau), rcond=None)
    for d in range(5):
        assert np.allclose(b.mats[d] @ coef, poly.deriv(d)(tau) if d else poly(tau), atol=1e-8)
    # time scaling: d/dt = d/dtau / T
    ders = b.evaluate(np.tile(coef[:, None], (1, 4)), 2.0)
    assert np.allclose(ders[2][:, 0], poly.deriv(2)(tau) / 4.0, atol=1e-8)


def _ocp_at_guess(mission, n=6):
    from daimyo_mdao.components.trajectory.boundary_conditions import solve_boundary_conditions

    bc = solve_boundary_conditions(mission, BASE)
    free = np.array([bc.free[k] for k in get_mission(mission).free_names])
    prob = build_ocp_problem(n)
    prob.setup()
    for k, v in (("T", bc.T), ("c", BASE.to_array()), ("xi_in", bc.xi_in),
                 ("xi_out", bc.xi_out)):
        prob.set_val(k, v)
    c0 = initial_coefficients(mission, free)
    prob.set_val("coeffs_free", c0[2:N_BASIS - 2])
    return prob, c0, bc


@pytest.mark.parametrize("mission", ["turn", "takeoff"])
def test_ocp_component_partials(mission):
    prob, c0, _ = _ocp_at_guess(mission)
    rng = np.random.default_rng(0)
    prob.set_val("coeffs_free", c0[2:N_BASIS - 2] + 0.05 * rng.normal(size=(N_BASIS - 4, 4)))
    prob.run_model()
    data = prob.check_partials(out_stream=None, method="fd", step=1e-7, form="central")
    assert_check_partials(data, atol=2e-4, rtol=2e-5)


def test_reference_and_guess_component_partials():
    n = 5
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("state", StateAssemblyComp(num_nodes=n), promotes=["*"])
    prob.model.add_subsystem("ref", ReferenceComp(num_nodes=n), promotes=["*"])
    prob.model.add_subsystem("guess", InitialGuessComp(mission=get_mission("landing")))
    prob.setup()
    rng = np.random.default_rng(1)
    prob.set_val("flat_derivs", rng.normal(size=(5, n, 4)))
    prob.set_val("u", rng.uniform(1, 5, size=(n, 4)))
    prob.set_val("T", 3.0)
    prob.run_model()
    data = prob.check_partials(out_stream=None, method="fd", step=1e-7, form="central")
    assert_check_partials(data, atol=2e-4, rtol=2e-5)


@pytest.mark.parametrize("mission", ["cruise", "landing"])
def test_initial_guess_meets_boundary_states(mission):
    prob, c0, bc = _ocp_at_guess(mission, n=41)  # the pre-problem grid: same trapezoid
    prob.run_model()
    assert np.abs(prob.get_val("defect_in")).max() < 1e-9
    assert np.abs(prob.get_val("defect_out")).max() < 1e-9
    assert np.allclose(prob.get_val("coeffs"), c0, atol=1e-9)
    # a cubic is in the quintic spline space: the projection is exact
    assert prob.get_val("thrust_integral")[0] == pytest.approx(bc.thrust_integral, rel=1e-9)


def test_solutions_feasible_and_meet_boundary_states(solutions):
    for m, sol in solutions.items():
        ref = sol.reference
        assert sol.success and ref.feasible, m
        assert ref.t.shape == (801,) and ref.xi.shape == (801, 12) and ref.u.shape == (801, 4)
        assert np.allclose(ref.xi[0], sol.bc.xi_in, atol=1e-5), m
        assert np.allclose(ref.xi[-1], sol.bc.xi_out, atol=1e-5), m
        assert input_violation(ref.u, scaled=True) < 1e-3, m
        # never worse than the pre-problem's cubic (its thrust integral)
        assert ref.thrust_integral <= sol.bc.thrust_integral * (1 + 2e-3), m
        assert ref.T == sol.bc.T


def test_no_pi_jumps(solutions):
    for m, sol in solutions.items():
        ref = sol.reference
        assert np.abs(np.diff(ref.xi[:, 3:6], axis=0)).max() < 0.05, m
        assert np.abs(np.diff(ref.xi[:, 9:12], axis=0)).max() < 0.1, m
        assert np.abs(np.diff(ref.u, axis=0)).max() < 0.5, m
    assert np.abs(solutions["takeoff"].reference.xi[:, 4]).max() < 1e-9  # wings level


def test_round_trip_integration(solutions):
    """solve_ivp of the LF model from xi*(0) with u*(t) (linear between nodes) -> xi*(t)."""
    for m, sol in solutions.items():
        ref = sol.reference

        def rhs(t, x, ref=ref):
            u = np.array([np.interp(t, ref.t, ref.u[:, k]) for k in range(4)])
            return lf_dynamics(x, u, BASE)

        out = solve_ivp(rhs, (0.0, ref.T), ref.xi[0], method="DOP853", rtol=1e-10,
                        atol=1e-10, t_eval=ref.t[::10], max_step=ref.T / 400)
        err = out.y.T - ref.xi[::10]
        assert np.abs(err[:, 0:3]).max() < 0.01, m  # 1 cm
        assert np.abs(err[:, 3:6]).max() < 1e-3, m  # 1 mrad


def test_design1_all_missions_feasible():
    for m in MISSION_NAMES:
        ref = solve_mission(m, D1)
        assert ref.feasible and np.isfinite(ref.thrust_integral)
        assert np.abs(np.diff(ref.xi[:, 3:6], axis=0)).max() < 0.05


def test_reference_arrays_round_trip(solutions):
    ref = solutions["turn"].reference
    arrs = ref.to_arrays()
    assert set(arrs) >= {"t", "xi", "u", "acc", "omega_dot", "T", "thrust_integral"}
    back = ReferenceTrajectory.from_arrays(arrs, mission="turn")
    assert back.T == ref.T and back.feasible and np.array_equal(back.xi, ref.xi)
    # acc is the derivative of the velocity, omega_dot that of the body rates
    assert np.allclose(np.gradient(ref.xi[:, 6:9], ref.t, axis=0)[2:-2], ref.acc[2:-2],
                       atol=1e-3)
    assert np.allclose(np.gradient(ref.xi[:, 9:12], ref.t, axis=0)[2:-2],
                       ref.omega_dot[2:-2], atol=1e-3)
    again = reference_from_coefficients("turn", solutions["turn"].coeffs, ref.T, BASE)
    assert np.allclose(again.xi, ref.xi)


def test_turn_is_a_half_circle(solutions):
    ref = solutions["turn"].reference
    radius = -ref.xi[0, 1]
    r = np.hypot(ref.xi[:, 0], ref.xi[:, 1])
    assert np.abs(r / radius - 1).max() < 0.02
    assert ref.xi[-1, 3] == pytest.approx(math.pi)


def test_mission_group_nested():
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("cruise", MissionTrajectoryGroup(mission=get_mission("cruise"),
                                                              ref_nodes=51), promotes=["*"])
    prob.setup()
    prob.set_val("c", BASE.to_array())
    prob.run_model()
    ref = solve_mission("cruise", BASE)
    assert prob.get_val("T")[0] == pytest.approx(ref.T, rel=1e-6)
    assert prob.get_val("thrust_integral")[0] == pytest.approx(ref.thrust_integral, rel=1e-4)
    assert prob.get_val("feasible")[0] == 1.0
    assert prob.get_val("xi").shape == (51, 12)
    assert np.allclose(prob.get_val("xi")[0], ref.xi[0], atol=1e-6)
    heavy = LFCoefficients.from_mapping({**BASE.to_dict(), "m": 40.0})
    prob.set_val("c", heavy.to_array())
    with pytest.raises(om.AnalysisError):
        prob.run_model()


@pytest.mark.slow
@pytest.mark.parametrize("design", ["baseline", "design1"])
def test_all_missions_feasible_with_own_aero_block(design):
    from daimyo_mdao.components.design import preset_design
    from daimyo_mdao.problems.evaluation import lf_coefficients_for_design

    c = lf_coefficients_for_design(preset_design(design))
    for m in MISSION_NAMES:
        ref = solve_mission(m, c)
        assert ref.feasible, m
        assert np.abs(np.diff(ref.xi[:, 3:6], axis=0)).max() < 0.05, m


def test_trajectory_group_two_missions():
    from daimyo_mdao.components.trajectory.mission_groups import TrajectoryGroup

    prob = om.Problem(reports=False)
    prob.model.add_subsystem("traj", TrajectoryGroup(missions=("cruise", "turn"), ref_nodes=21),
                             promotes_inputs=["c"])
    prob.setup()
    prob.set_val("c", D1.to_array())
    prob.run_model()
    for m in ("cruise", "turn"):
        assert prob.get_val(f"traj.{m}.feasible")[0] == 1.0
        assert prob.get_val(f"traj.{m}.u").shape == (21, 4)
    assert prob.get_val("traj.cruise.T")[0] == pytest.approx(3.17, rel=0.05)  # design 1 table
