"""Tests of the missions and the boundary-condition pre-problem (Eq. bc)."""

import math

import numpy as np
import openmdao.api as om
import pytest
from openmdao.utils.assert_utils import assert_check_partials

from daimyo_mdao.components.constants import G
from daimyo_mdao.components.trajectory.boundary_conditions import (
    BoundaryPolynomialComp,
    bc_subproblem_comp,
    evaluate_polynomial,
    input_violation,
    solve_boundary_conditions,
)
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients, rotation_matrix
from daimyo_mdao.components.trajectory.missions import MISSION_NAMES, MISSIONS, get_mission
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.resources import paper_tables

BASE = LFCoefficients.from_paper("baseline")
D1 = LFCoefficients.from_paper("design1")
TABLE = paper_tables()["missions"]


@pytest.fixture(scope="module")
def bcs():
    return {(d, m): solve_boundary_conditions(m, c) for d, c in (("baseline", BASE),
                                                                  ("design1", D1))
            for m in MISSION_NAMES}


def test_mission_specs():
    assert tuple(MISSIONS) == MISSION_NAMES
    for m in MISSIONS.values():
        assert "T" in m.free_names
        for f in m.free:
            assert f.lower < f.upper and f.lower <= f.initial <= f.upper
        bd = m.boundary(m.initial_values())
        assert len(bd["p_in"]) == 3 and bd["T"] == m.free[-1].initial
    bd = get_mission("turn").boundary([20.0, 5.0])
    assert bd["radius"] == pytest.approx(20.0**2 / (G * math.tan(0.95)))
    assert bd["p_in"][1] == -bd["radius"] and bd["v_out"][0] == -20.0
    with pytest.raises(BadInputError, match="unknown mission"):
        get_mission("loop")
    with pytest.raises(BadInputError, match="expects 2 free values"):
        get_mission("cruise").boundary([1.0])
    with pytest.raises(AttributeError):
        get_mission("cruise").name = "x"


def test_cruise_known_optimum(bcs):
    # steady level flight minimises thrust * 100 / V at V^4 = 3 (m g)^2 / (K_L K_D)
    c = BASE
    v_opt = (3 * (c.m * G) ** 2 / (c.K_L * c.K_D)) ** 0.25
    assert v_opt == pytest.approx(27.56, abs=0.01)
    bc = bcs["baseline", "cruise"]
    # the minimum is flat in V: 1 % in V costs 0.01 % of thrust integral
    assert bc.free["V"] == pytest.approx(v_opt, rel=0.01)
    assert bc.T == pytest.approx(100.0 / bc.free["V"], rel=3e-3)
    theta = math.atan2(-c.m * G, c.K_L * v_opt**2)
    thrust = c.K_D * v_opt**2 * math.cos(theta) - c.m * G * math.sin(theta)
    assert bc.thrust_integral == pytest.approx(thrust * 100 / v_opt, rel=1e-3)  # 17.27 N s
    tab = TABLE["baseline"]["cruise"]
    assert bc.free["V"] == pytest.approx(tab["v1_in"], rel=0.05)
    assert bc.T == pytest.approx(tab["T"], rel=0.05)
    assert bc.thrust_integral == pytest.approx(tab["l_OCP"], rel=0.01)
    assert bc.xi_in[5] == pytest.approx(tab["q3_in"], abs=0.005)


def test_turn_against_table_and_steady_turn(bcs):
    bc = bcs["baseline", "turn"]
    tab = TABLE["baseline"]["turn"]
    c, bank = BASE, 0.95
    n = 1 / math.cos(bank)
    v_steady = ((n * c.m * G) ** 2 / (3 * c.K_L * c.K_D)) ** 0.25
    assert bc.free["V"] == pytest.approx(v_steady, rel=0.03)
    assert bc.free["V"] == pytest.approx(tab["v1_in"], rel=0.05)
    assert bc.T == pytest.approx(tab["T"], rel=0.05)
    radius = -bc.xi_in[1]
    assert radius == pytest.approx(tab["p2_out"], rel=0.05)
    assert bc.T == pytest.approx(math.pi * radius / bc.free["V"], rel=0.01)
    # fixed bank at both ends; pitch as the table; yaw from 0 to pi
    assert bc.xi_in[4] == pytest.approx(-0.95, abs=1e-9)
    assert bc.xi_out[4] == pytest.approx(-0.95, abs=1e-9)
    assert bc.xi_in[5] == pytest.approx(tab["q3_in"], abs=0.01)
    assert bc.xi_out[3] == pytest.approx(math.pi)


def test_takeoff_and_landing_against_table(bcs):
    for mission, keys in (("takeoff", ("p1_out",)), ("landing", ("p1_out", "p3_out"))):
        bc = bcs["baseline", mission]
        tab = TABLE["baseline"][mission]
        assert bc.T == pytest.approx(tab["T"], rel=0.15)
        for k in keys:
            idx = {"p1_out": 0, "p3_out": 2}[k]
            assert bc.xi_out[idx] == pytest.approx(tab[k], rel=0.15)
        assert bc.xi_out[5] == pytest.approx(tab["q3_out"], abs=0.02)
        assert np.linalg.norm(bc.xi_in[6:9]) == pytest.approx(
            np.hypot(tab["v1_in"], tab["v3_in"]), rel=1e-3)
    assert bcs["baseline", "landing"].xi_out[10] == pytest.approx(
        TABLE["baseline"]["landing"]["W3_out"], abs=0.05)


def test_takeoff_start_is_the_tables_attitude_on_the_continuous_branch(bcs):
    # table: q_in = (0, -3.14, 0.73), the inverted branch; ours: wings level, same thrust axis
    bc = bcs["baseline", "takeoff"]
    tab = TABLE["baseline"]["takeoff"]
    assert bc.xi_in[4] == pytest.approx(0.0, abs=1e-12)
    r_ours = rotation_matrix(bc.xi_in[3:6])
    r_tab = rotation_matrix([0.0, -math.pi, -bc.xi_in[5]])
    assert np.allclose(r_ours[:, 0], r_tab[:, 0], atol=1e-12)  # same thrust axis
    assert np.allclose(r_ours[:, 1:], -r_tab[:, 1:], atol=1e-12)  # wings flipped
    assert -bc.xi_in[5] == pytest.approx(tab["q3_in"], abs=0.01)


@pytest.mark.parametrize("design", ["baseline", "design1"])
def test_all_missions_feasible_and_continuous(bcs, design):
    c = BASE if design == "baseline" else D1
    for m in MISSION_NAMES:
        bc = bcs[design, m]
        assert bc.max_violation < 1e-8
        res = evaluate_polynomial(m, [bc.free[k] for k in get_mission(m).free_names], c)
        assert input_violation(res["u"], scaled=True) < 1e-5
        assert np.abs(np.diff(res["u"], axis=0)).max() < 3.0
        for spec in get_mission(m).free:
            assert spec.lower - 1e-9 <= bc.free[spec.name] <= spec.upper + 1e-9


def test_design1_cruise_and_turn_against_table(bcs):
    for m in ("cruise", "turn"):
        bc = bcs["design1", m]
        tab = TABLE["design1"][m]
        assert bc.free["V"] == pytest.approx(tab["v1_in"], rel=0.05)
        assert bc.T == pytest.approx(tab["T"], rel=0.05)


@pytest.mark.parametrize("mission", ["turn", "landing"])
def test_polynomial_comp_partials(mission):
    spec = get_mission(mission)
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("p", BoundaryPolynomialComp(mission=spec, num_nodes=5),
                             promotes=["*"])
    prob.setup(force_alloc_complex=False)
    for f, v in zip(spec.free, spec.initial_values()):
        prob.set_val(f.name, v * 1.05)
    prob.set_val("c", BASE.to_array())
    prob.run_model()
    data = prob.check_partials(out_stream=None, method="fd", step=1e-7, form="central")
    assert_check_partials(data, atol=2e-4, rtol=2e-5)


def test_subproblem_comp_matches_and_fails_on_infeasible():
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("bc", bc_subproblem_comp("cruise"), promotes=["*"])
    prob.setup()
    prob.set_val("c", BASE.to_array())
    prob.run_model()
    ref = solve_boundary_conditions("cruise", BASE)
    assert prob.get_val("T")[0] == pytest.approx(ref.T, rel=1e-6)
    assert np.allclose(prob.get_val("xi_in"), ref.xi_in, atol=1e-6)
    assert prob.get_val("free_V")[0] == pytest.approx(ref.free["V"], rel=1e-6)
    # a 40 kg airframe needs more than 2 x 25 N: the pre-problem cannot be feasible
    heavy = LFCoefficients.from_mapping({**BASE.to_dict(), "m": 40.0})
    prob.set_val("c", heavy.to_array())
    with pytest.raises(om.AnalysisError):
        prob.run_model()


def test_subproblem_restarts_from_the_spec():
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("bc", bc_subproblem_comp("takeoff"), promotes=["*"])
    prob.setup()
    assert prob.get_val("init_x_out")[0] == get_mission("takeoff").free[0].initial
    prob.set_val("c", D1.to_array())
    prob.run_model()
    first = prob.get_val("T")[0]
    prob.set_val("c", BASE.to_array())
    prob.run_model()
    prob.set_val("c", D1.to_array())
    prob.run_model()
    assert prob.get_val("T")[0] == first  # bit-identical: no warm start from the last design
