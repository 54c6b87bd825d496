"""Plain-Python entry points of the trajectory blocks: one mission's pre-problem and OCP.

The set-up problems are built once per node counts and optimizer and reused (the
same builders as the OpenMDAO groups of
:mod:`~daimyo_mdao.components.trajectory.mission_groups`).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.constants import PAPER_LIMITS, ActuatorLimits
from daimyo_mdao.components.trajectory.boundary_conditions import (
    BC_NUM_NODES,
    BoundaryConditions,
    build_bc_problem,
    input_violation,
    solve_boundary_conditions,
)
from daimyo_mdao.components.trajectory.bspline import N_BASIS, BSplineBasis
from daimyo_mdao.components.trajectory.initial_guess import (
    initial_coefficients,
)
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
from daimyo_mdao.components.trajectory.mission_groups import (
    EXPORT_TOLERANCE,
    OCP_NUM_NODES,
    REF_NUM_NODES,
    _ocp_check,
    build_ocp_problem,
)
from daimyo_mdao.components.trajectory.missions import MissionSpec, get_mission
from daimyo_mdao.components.trajectory.ocp_comps import (
    _trapz_weights,
)
from daimyo_mdao.components.trajectory.reference import ReferenceTrajectory


@dataclass
class _Solvers:
    bc: dict
    ocp: om.Problem | None = None


_SOLVER_CACHE: dict[tuple, _Solvers] = {}


def _solvers(mission: MissionSpec, bc_nodes: int, ocp_nodes: int, optimizer: str | None,
             limits: ActuatorLimits) -> _Solvers:
    key = (bc_nodes, ocp_nodes, optimizer, limits)
    s = _SOLVER_CACHE.get(key)
    if s is None:
        s = _SOLVER_CACHE[key] = _Solvers(bc={})
    if mission not in s.bc:
        p = build_bc_problem(mission, num_nodes=bc_nodes, optimizer=optimizer, limits=limits)
        p.setup()
        s.bc[mission] = p
    if s.ocp is None:
        s.ocp = build_ocp_problem(ocp_nodes, optimizer=optimizer, limits=limits)
        s.ocp.setup()
    return s


def reference_from_coefficients(
    mission: str, coeffs: np.ndarray, T: float, c: LFCoefficients,
    num_nodes: int = REF_NUM_NODES, **extra
) -> ReferenceTrajectory:
    """Evaluate a B-spline flat trajectory on the export grid.

    Parameters
    ----------
    mission : str
        Mission name.
    coeffs : ndarray, shape (13, 4)
        B-spline coefficients.
    T : float
        Duration [s].
    c : LFCoefficients
        Low-fidelity coefficients.
    num_nodes : int
        Export grid size.
    **extra
        ``objective``, ``feasible``, ``solve_time_s``.

    Returns
    -------
    ReferenceTrajectory
        The reference.
    """
    from daimyo_mdao.components.trajectory.flat_casadi import flat_to_state_input

    basis = BSplineBasis(np.linspace(0.0, 1.0, num_nodes))
    d = basis.evaluate(coeffs, T)
    xi, u, ex = flat_to_state_input(d[0][:, :3], d[1][:, :3], d[2][:, :3], d[3][:, :3],
                                    d[4][:, :3], d[0][:, 3], d[1][:, 3], d[2][:, 3], c, full=True)
    t = basis.tau * T
    w = _trapz_weights(num_nodes)
    return ReferenceTrajectory(
        mission=mission, t=t, xi=xi, u=u, acc=d[2][:, :3], omega_dot=ex["omega_dot"], T=T,
        thrust_integral=float(T * w @ (u[:, 0] + u[:, 1])), **extra,
    )


@dataclass(frozen=True)
class MissionSolution:
    """Everything :func:`solve_mission_full` computes for one mission."""

    reference: ReferenceTrajectory
    bc: BoundaryConditions
    coeffs: np.ndarray
    coeffs0: np.ndarray
    objective: float
    ocp_thrust_integral: float
    success: bool
    message: str
    bc_time_s: float
    ocp_time_s: float
    iterations: int


def solve_mission_full(
    mission: MissionSpec | str,
    coeffs: LFCoefficients,
    bc_nodes: int = BC_NUM_NODES,
    ocp_nodes: int = OCP_NUM_NODES,
    ref_nodes: int = REF_NUM_NODES,
    optimizer: str | None = None,
    raise_on_failure: bool = True,
    limits: ActuatorLimits = PAPER_LIMITS,
) -> MissionSolution:
    """Pre-problem and B-spline OCP of one mission (cached, set-up problems).

    Parameters
    ----------
    mission : MissionSpec or str
        The mission.
    coeffs : LFCoefficients
        Low-fidelity coefficients of the design.
    bc_nodes, ocp_nodes, ref_nodes : int
        Grid sizes of the pre-problem, the OCP and the exported reference.
    optimizer : str, optional
        Inner optimizer (default: IPOPT if pyoptsparse is installed, else SLSQP).
    raise_on_failure : bool
        Raise :class:`om.AnalysisError` when a solve fails (default); otherwise
        return the last iterate with ``success=False``.
    limits : ActuatorLimits
        Input limits of the pre-problem and the OCP.

    Returns
    -------
    MissionSolution
        Reference trajectory, boundary conditions, coefficients and timings.
    """
    mission = get_mission(mission)
    solvers = _solvers(mission, bc_nodes, ocp_nodes, optimizer, limits)
    t0 = time.perf_counter()
    bc = solve_boundary_conditions(mission, coeffs, bc_nodes, prob=solvers.bc[mission],
                                   limits=limits)
    t1 = time.perf_counter()
    free = np.array([bc.free[n] for n in mission.free_names])
    c0 = initial_coefficients(mission, free)
    prob = solvers.ocp
    prob.set_val("T", bc.T)
    prob.set_val("c", coeffs.to_array())
    prob.set_val("xi_in", bc.xi_in)
    prob.set_val("xi_out", bc.xi_out)
    prob.set_val("coeffs_free", c0[2:N_BASIS - 2])
    result = prob.run_driver()
    t2 = time.perf_counter()
    success = bool(result.success)
    message = str(getattr(result, "message", ""))
    try:
        _ocp_check(prob, limits)
    except om.AnalysisError as exc:
        success, message = False, str(exc)
    if not success and raise_on_failure:
        raise om.AnalysisError(f"trajectory OCP of {mission.name} failed: {message}")
    sol_coeffs = np.array(prob.get_val("coeffs"))
    ref = reference_from_coefficients(mission.name, sol_coeffs, bc.T, coeffs, ref_nodes)
    if success and input_violation(ref.u, scaled=True, limits=limits) > EXPORT_TOLERANCE:
        success, message = False, "input limits violated between the OCP nodes"
        if raise_on_failure:
            raise om.AnalysisError(f"trajectory OCP of {mission.name} failed: {message}")
    ref = dataclasses.replace(ref, objective=float(prob.get_val("objective")[0]),
                              feasible=success, solve_time_s=t2 - t0)
    return MissionSolution(
        reference=ref, bc=bc, coeffs=sol_coeffs, coeffs0=c0,
        objective=float(prob.get_val("objective")[0]),
        ocp_thrust_integral=float(prob.get_val("thrust_integral")[0]), success=success,
        message=message, bc_time_s=t1 - t0, ocp_time_s=t2 - t1,
        iterations=int(getattr(result, "iter_count", -1) or -1),
    )


def solve_mission(mission: MissionSpec | str, coeffs: LFCoefficients) -> ReferenceTrajectory:
    """Solve one mission and return its reference trajectory.

    Parameters
    ----------
    mission : MissionSpec or str
        ``cruise``, ``turn``, ``takeoff`` or ``landing``.
    coeffs : LFCoefficients
        Low-fidelity coefficients of the design.

    Returns
    -------
    ReferenceTrajectory
        On the fixed export grid of :data:`REF_NUM_NODES` nodes.

    Raises
    ------
    om.AnalysisError
        The pre-problem or the OCP failed or is infeasible.
    """
    return solve_mission_full(mission, coeffs).reference
