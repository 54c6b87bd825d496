"""Boundary-condition pre-problem of each mission (paper Eq. bc).

For fixed end positions and orientations, the pre-problem chooses the duration
``T`` and the free boundary entries of a
:class:`~daimyo_mdao.components.trajectory.missions.MissionSpec` (end speeds, free
end positions) so that a cubic polynomial for the flat output ``sigma(t)``
minimises the thrust integral ``int_0^T (T1 + T2) dt`` subject to the input
limits (0..25 N, +-15 deg) on a uniform time grid. The cubic is a Hermite polynomial
through the end positions and velocities of each flat output (for the turn: a cubic
arc angle on the half circle, see :mod:`daimyo_mdao.components.trajectory.missions`). The end
states ``xi(0)``, ``xi(T)`` (attitude and body rates included) follow from the
cubic through the flat maps and become the boundary conditions of the B-spline OCP.

Everything is one CasADi expression of the free entries and the low-fidelity
coefficients, so the OpenMDAO component's partials are exact. The integral is the
trapezoidal rule on ``num_nodes`` nodes (default 41).

Measured with the paper's baseline coefficients (this module's tests): cruise
27.50 m/s, 3.63 s, 17.25 N s; turn 20.49 m/s, R 30.6 m, 4.67 s; take-off
``x_out`` 32.7 m, 2.17 s; landing 80 m, 18.4 m, 5 m/s per axis, 4.33 s; the table
prints 27.50/3.63/17.25, 20.60/30.64/4.67, 32.67/2.17 and 80/18.31/5/4.33.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
import openmdao.api as om

from daimyo_mdao import mpi
from daimyo_mdao.components.constants import PAPER_LIMITS, ActuatorLimits, G
from daimyo_mdao.components.trajectory.flat_casadi import flat_map_casadi
from daimyo_mdao.components.trajectory.flat_maps import branch_for
from daimyo_mdao.components.trajectory.lf_model import MODEL_NAMES, LFCoefficients
from daimyo_mdao.components.trajectory.missions import (
    MissionSpec,
    get_mission,
)
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.nesting import SubproblemComp

#: Default node count of the pre-problem's time grid.
BC_NUM_NODES: int = 41

#: Order of the 12 state entries.
STATE_NAMES: tuple[str, ...] = (
    "x", "y", "z", "psi", "phi", "theta", "vx", "vy", "vz", "omega_x", "omega_y", "omega_z",
)


def _hermite(p0, v0, p1, v1, T, tau):
    """Cubic Hermite polynomial in ``tau = t / T`` (values at ``tau``)."""
    h00 = 2 * tau**3 - 3 * tau**2 + 1
    h10 = tau**3 - 2 * tau**2 + tau
    h01 = -2 * tau**3 + 3 * tau**2
    h11 = tau**3 - tau**2
    return h00 * p0 + h10 * T * v0 + h01 * p1 + h11 * T * v1


def sigma_expression(mission: MissionSpec, x: ca.SX, tau: ca.SX) -> tuple[ca.SX, Any]:
    """Flat output of the pre-problem's polynomial and its time derivatives.

    Parameters
    ----------
    mission : MissionSpec
        The mission.
    x : casadi.SX, shape (n_free,)
        Free entries.
    tau : casadi.SX
        Normalised time ``t / T`` (scalar symbol).

    Returns
    -------
    derivs : casadi.SX, shape (21,)
        ``pos(3), vel(3), acc(3), jerk(3), snap(3), psi, psi_dot, psi_ddot, psi_dddot``
        plus ``T`` and ``t``.
    bd : dict
        :meth:`MissionSpec.boundary` of ``x``.
    """
    bd = mission.boundary([x[i] for i in range(x.numel())])
    T = bd["T"]
    if mission.path == "arc":
        chi = _hermite(0.0, bd["chi_rate"], math.pi, bd["chi_rate"], T, tau)
        radius = bd["radius"]
        sig = ca.vertcat(radius * ca.sin(chi), -radius * ca.cos(chi),
                         mission.altitude + 0 * tau, chi)
    else:
        comps = [
            _hermite(bd["p_in"][k], bd["v_in"][k], bd["p_out"][k], bd["v_out"][k], T, tau)
            for k in range(3)
        ]
        comps.append(_hermite(bd["psi_in"], bd["psi_rate_in"], bd["psi_out"],
                              bd["psi_rate_out"], T, tau))
        sig = ca.vertcat(*comps)
    ders = [sig]
    for _ in range(4):
        ders.append(ca.jacobian(ders[-1], tau) / T)
    pos = ders[0][0:3]
    psi = ders[0][3]
    out = ca.vertcat(
        pos, ders[1][0:3], ders[2][0:3], ders[3][0:3], ders[4][0:3],
        psi, ders[1][3], ders[2][3], ders[3][3], T, tau * T,
    )
    return out, bd


@lru_cache(maxsize=None)
def sigma_casadi(mission: MissionSpec | str) -> ca.Function:
    """CasADi function ``sigma(x, tau) -> derivs[21]`` of :func:`sigma_expression`."""
    mission = get_mission(mission)
    x = ca.SX.sym("x", len(mission.free))
    tau = ca.SX.sym("tau")
    out, _ = sigma_expression(mission, x, tau)
    return ca.Function("sigma_" + mission.name, [x, tau], [out], ["x", "tau"], ["derivs"])


def _node_expression(mission: MissionSpec):
    """Symbolic flat map of the pre-problem's polynomial at one normalised time."""
    x = ca.SX.sym("x", len(mission.free))
    tau = ca.SX.sym("tau")
    c = ca.SX.sym("c", len(MODEL_NAMES))
    b = ca.SX.sym("branch")
    d, _ = sigma_expression(mission, x, tau)
    z = ca.vertcat(d[3:15], d[15:18])
    out = flat_map_casadi()(z, c, b)
    return x, tau, c, b, d, out


@lru_cache(maxsize=None)
def _bc_functions(mission: MissionSpec | str, num_nodes: int):
    """Value and Jacobian functions of the pre-problem on a uniform grid."""
    mission = get_mission(mission)
    x, tau, c, b, d, out = _node_expression(mission)
    node = ca.Function("node", [x, tau, c, b], [d, out])
    taus = np.linspace(0.0, 1.0, num_nodes)
    bs = ca.SX.sym("b", num_nodes)
    dm, om_ = node.map(num_nodes, "serial")(x, ca.DM(taus).T, c, bs.T)
    T = dm[19, 0]
    w = np.full(num_nodes, 1.0 / (num_nodes - 1))
    w[0] = w[-1] = 0.5 / (num_nodes - 1)
    thrust_total = om_[13, :]
    integral = T * ca.mtimes(thrust_total, ca.DM(w))
    u = om_[9:13, :].T  # (N, 4)
    u_flat = ca.reshape(u.T, -1, 1)  # row-major (N, 4)

    def state(k):
        return ca.vertcat(dm[0:3, k], om_[0:3, k], dm[3:6, k], om_[3:6, k])

    xi_in, xi_out = state(0), state(num_nodes - 1)
    outs = [integral, u_flat, xi_in, xi_out]
    names = ["thrust_integral", "u", "xi_in", "xi_out"]
    val = ca.Function("bc_val", [x, c, bs], outs, ["x", "c", "branch"], names)
    allout = ca.vertcat(*outs)
    jac = ca.Function(
        "bc_jac", [x, c, bs], [allout, ca.jacobian(allout, x), ca.jacobian(allout, c)],
        ["x", "c", "branch"], ["out", "d_dx", "d_dc"],
    )
    acc_psi = ca.Function("acc_psi", [x], [dm[6:9, :].T, dm[15, :].T])
    return val, jac, acc_psi, [o.numel() for o in outs], names


def branch_of(mission: MissionSpec, x: np.ndarray, num_nodes: int, c: LFCoefficients):
    """Continuous roll branch (+-1 per node) of the pre-problem's polynomial."""
    _, _, acc_psi, _, _ = _bc_functions(mission, num_nodes)
    acc, psi = acc_psi(np.asarray(x, dtype=float))
    f = c.m * (np.asarray(acc) + np.array([0.0, 0.0, G]))
    _, branch = branch_for(f, np.asarray(psi).ravel())
    return branch


@dataclass(frozen=True)
class BoundaryConditions:
    """Result of the pre-problem of one mission.

    Attributes
    ----------
    mission : str
        Mission name.
    free : dict
        Chosen free entries by name (SI).
    T : float
        Duration [s].
    xi_in, xi_out : ndarray, shape (12,)
        End states ``(p, q, v, omega)`` from the cubic through the flat maps.
    thrust_integral : float
        ``int (T1 + T2) dt`` of the cubic [N s].
    max_violation : float
        Largest input-limit violation on the grid (N or rad; 0 when feasible).
    """

    mission: str
    free: dict[str, float]
    T: float
    xi_in: np.ndarray
    xi_out: np.ndarray
    thrust_integral: float
    max_violation: float


def evaluate_polynomial(
    mission: MissionSpec | str, x: np.ndarray, c: LFCoefficients, num_nodes: int = BC_NUM_NODES
) -> dict[str, np.ndarray]:
    """Evaluate the pre-problem's cubic for given free entries.

    Parameters
    ----------
    mission : MissionSpec or str
        The mission.
    x : array_like
        Free entries in ``mission.free_names`` order.
    c : LFCoefficients
        Low-fidelity coefficients.
    num_nodes : int
        Grid size.

    Returns
    -------
    dict
        ``thrust_integral``, ``u`` (N, 4), ``xi_in``, ``xi_out`` (12,), ``T``,
        ``violation`` (largest input-limit violation).
    """
    mission = get_mission(mission)
    val, _, _, _, names = _bc_functions(mission, num_nodes)
    x = np.asarray(x, dtype=float)
    br = branch_of(mission, x, num_nodes, c)
    res = val(x, c.to_array(), br)
    out = {n: np.asarray(r).ravel() for n, r in zip(names, res)}
    out["u"] = out["u"].reshape(num_nodes, 4)
    out["thrust_integral"] = float(out["thrust_integral"][0])
    out["T"] = float(x[list(mission.free_names).index("T")])
    out["violation"] = input_violation(out["u"])
    return out


def input_violation(u: np.ndarray, scaled: bool = False,
                    limits: ActuatorLimits = PAPER_LIMITS) -> float:
    """Largest violation of the input limits.

    Parameters
    ----------
    u : array_like, shape (N, 4)
        Inputs ``(T1, T2, delta1, delta2)``.
    scaled : bool
        Return it relative to the limit (thrust over its maximum, deflection over
        the elevon limit) instead of in N and rad.
    limits : ActuatorLimits
        The vehicle's input limits.

    Returns
    -------
    float
        0 when all limits hold.
    """
    u = np.asarray(u, dtype=float)
    v = np.maximum(limits.lower - u, u - limits.upper)
    if scaled:
        v = v / limits.scale
    return float(max(0.0, v.max()))


def input_bounds(num_nodes: int, limits: ActuatorLimits = PAPER_LIMITS
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower, upper limits and scaling references of ``u`` on a grid, shape (N, 4)."""
    return (np.tile(limits.lower, (num_nodes, 1)), np.tile(limits.upper, (num_nodes, 1)),
            np.tile(limits.scale, (num_nodes, 1)))


def pyoptsparse_available() -> bool:
    """Whether ``pyoptsparse`` (with its OpenMDAO driver) can be imported."""
    try:
        import pyoptsparse  # noqa: F401
    except ImportError:
        return False
    return True


def default_driver(maxiter: int = 200, tol: float = 1e-9, optimizer: str | None = None):
    """Gradient-based driver for the trajectory subproblems.

    ``pyOptSparseDriver`` with IPOPT when pyoptsparse is installed, else SciPy SLSQP.

    Parameters
    ----------
    maxiter : int
        Iteration limit.
    tol : float
        Convergence tolerance.
    optimizer : str, optional
        Force ``"SLSQP"`` (SciPy) or a pyOptSparse optimizer name.

    Returns
    -------
    om.Driver
        A configured driver.
    """
    if optimizer in (None, "IPOPT", "SNOPT") and pyoptsparse_available():
        drv = om.pyOptSparseDriver(optimizer=optimizer or "IPOPT", print_results=False)
        if drv.options["optimizer"] == "IPOPT":
            drv.opt_settings["print_level"] = 0
            drv.opt_settings["max_iter"] = maxiter
            drv.opt_settings["tol"] = tol
            drv.opt_settings["hessian_approximation"] = "limited-memory"
        return drv
    return om.ScipyOptimizeDriver(optimizer="SLSQP", maxiter=maxiter, tol=tol, disp=False)


class BoundaryPolynomialComp(om.ExplicitComponent):
    """Thrust integral, inputs and end states of the pre-problem's cubic (exact partials).

    Inputs are the mission's free entries (one input each, named as in the
    :class:`MissionSpec`) and the low-fidelity coefficient vector ``c``.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("mission", types=MissionSpec, desc="Mission specification")
        self.options.declare("num_nodes", default=BC_NUM_NODES, types=int,
                             desc="Nodes of the uniform time grid")

    def setup(self):
        """Declare inputs and outputs."""
        mission = self.options["mission"]
        n = self.options["num_nodes"]
        for f in mission.free:
            self.add_input(f.name, val=f.initial, units=f.units, desc=f.desc)
        self.add_input("c", val=LFCoefficients.from_paper().to_array(),
                       desc="Low-fidelity coefficients " + " ".join(MODEL_NAMES) + " (SI)")
        self.add_output("thrust_integral", val=0.0, units="N*s",
                        desc="Thrust integral of the cubic")
        self.add_output("u", val=np.zeros((n, 4)), desc="Inputs T1 T2 [N] delta1 delta2 [rad]")
        self.add_output("xi_in", val=np.zeros(12), desc="Initial state (p, q, v, omega) SI")
        self.add_output("xi_out", val=np.zeros(12), desc="Final state (p, q, v, omega) SI")
        _, _, _, sizes, names = _bc_functions(mission, n)
        self._sizes = sizes
        self._names = names

    def setup_partials(self):
        """Dense partials with respect to every input."""
        mission = self.options["mission"]
        self.declare_partials("*", [f.name for f in mission.free] + ["c"])

    def _x(self, inputs) -> np.ndarray:
        return np.array([float(inputs[f.name][0]) for f in self.options["mission"].free])

    def _branch(self, inputs, x):
        try:
            c = LFCoefficients.from_array(inputs["c"])
        except BadInputError as exc:
            raise om.AnalysisError(f"{self.pathname}: {exc}") from None
        return branch_of(self.options["mission"], x, self.options["num_nodes"], c)

    def compute(self, inputs, outputs):
        """Evaluate the cubic through the flat maps."""
        mission = self.options["mission"]
        n = self.options["num_nodes"]
        x = self._x(inputs)
        val, _, _, _, names = _bc_functions(mission, n)
        res = val(x, np.asarray(inputs["c"]), self._branch(inputs, x))
        for name, r in zip(names, res):
            arr = np.asarray(r).ravel()
            outputs[name] = arr.reshape(outputs[name].shape)

    def compute_partials(self, inputs, partials):
        """Exact Jacobian from CasADi."""
        mission = self.options["mission"]
        n = self.options["num_nodes"]
        x = self._x(inputs)
        _, jac, _, _, names = _bc_functions(mission, n)
        _, dx, dc = jac(x, np.asarray(inputs["c"]), self._branch(inputs, x))
        dx, dc = np.asarray(dx), np.asarray(dc)
        start = 0
        for name, size in zip(names, self._sizes):
            rows = slice(start, start + size)
            for k, f in enumerate(mission.free):
                partials[name, f.name] = dx[rows, k:k + 1]
            partials[name, "c"] = dc[rows, :]
            start += size


def build_bc_problem(
    mission: MissionSpec | str,
    c: LFCoefficients | None = None,
    num_nodes: int = BC_NUM_NODES,
    optimizer: str | None = None,
    limits: ActuatorLimits = PAPER_LIMITS,
) -> om.Problem:
    """Un-setup pre-problem of one mission with its gradient-based driver.

    Parameters
    ----------
    mission : MissionSpec or str
        The mission.
    c : LFCoefficients, optional
        Initial coefficients (set ``c`` before running to change them).
    num_nodes : int
        Grid size.
    optimizer : str, optional
        Passed to :func:`default_driver`.
    limits : ActuatorLimits
        Input limits imposed on the grid.

    Returns
    -------
    om.Problem
        Design variables: the free entries (bounds of the spec, scaled to [0, 1]);
        objective: the thrust integral; constraints: input limits on the grid.
    """
    mission = get_mission(mission)
    c = c or LFCoefficients.from_paper()
    prob = om.Problem(comm=mpi.self_comm(), reports=False)
    ivc = om.IndepVarComp()
    for f in mission.free:
        ivc.add_output(f.name, val=f.initial, units=f.units, desc=f.desc)
    ivc.add_output("c", val=c.to_array(), desc="Low-fidelity coefficients (SI)")
    prob.model.add_subsystem("ivc", ivc, promotes=["*"])
    prob.model.add_subsystem(
        "cubic", BoundaryPolynomialComp(mission=mission, num_nodes=num_nodes), promotes=["*"]
    )
    for f in mission.free:
        prob.model.add_design_var(f.name, lower=f.lower, upper=f.upper, ref0=f.lower, ref=f.upper)
    prob.model.add_objective("thrust_integral", ref=10.0)
    lower, upper, ref = input_bounds(num_nodes, limits)
    prob.model.add_constraint("u", lower=lower, upper=upper, ref=ref)
    prob.driver = default_driver(maxiter=200, tol=1e-8, optimizer=optimizer)
    return prob


def _check_feasible(prob: om.Problem, limits: ActuatorLimits = PAPER_LIMITS) -> None:
    viol = input_violation(prob.get_val("u"), scaled=True, limits=limits)
    if viol > 1e-5:
        raise om.AnalysisError(f"boundary-condition pre-problem infeasible (violation {viol:.3g})")


def bc_subproblem_comp(
    mission: MissionSpec | str, num_nodes: int = BC_NUM_NODES, optimizer: str | None = None,
    limits: ActuatorLimits = PAPER_LIMITS,
) -> SubproblemComp:
    """Return the pre-problem as a nested subproblem (``daimyo_mdao.nesting``).

    Inputs: ``c`` and the starting values ``init_<name>`` of the free entries
    (default: the spec's; set on every run, so a result never depends on the
    previous design's). Outputs: ``T``, ``xi_in``, ``xi_out``, ``bc_thrust_integral``
    and the chosen free entries ``free_<name>``.
    """
    mission = get_mission(mission)
    outputs = {"T": "T", "xi_in": "xi_in", "xi_out": "xi_out",
               "bc_thrust_integral": "thrust_integral"}
    inputs = {"c": "c"}
    for f in mission.free:
        inputs[f"init_{f.name}"] = f.name
        if f.name != "T":
            outputs[f"free_{f.name}"] = f.name
    return SubproblemComp(
        problem_factory=lambda: build_bc_problem(mission, num_nodes=num_nodes,
                                                 optimizer=optimizer, limits=limits),
        inputs=inputs, outputs=outputs, check=lambda p: _check_feasible(p, limits),
    )


def solve_boundary_conditions(
    mission: MissionSpec | str,
    c: LFCoefficients,
    num_nodes: int = BC_NUM_NODES,
    prob: om.Problem | None = None,
    limits: ActuatorLimits = PAPER_LIMITS,
) -> BoundaryConditions:
    """Solve the pre-problem of one mission.

    Parameters
    ----------
    mission : MissionSpec or str
        The mission.
    c : LFCoefficients
        Low-fidelity coefficients.
    num_nodes : int
        Grid size.
    prob : om.Problem, optional
        A set-up problem of :func:`build_bc_problem` to reuse (built with ``limits``).
    limits : ActuatorLimits
        Input limits.

    Returns
    -------
    BoundaryConditions
        The chosen boundary conditions.

    Raises
    ------
    om.AnalysisError
        The driver failed or the result violates the input limits.
    """
    mission = get_mission(mission)
    if prob is None:
        prob = build_bc_problem(mission, c, num_nodes, limits=limits)
        prob.setup()
    prob.set_val("c", c.to_array())
    for f in mission.free:
        prob.set_val(f.name, f.initial)
    result = prob.run_driver()
    if not result.success:
        raise om.AnalysisError(f"pre-problem of {mission.name} failed: {result.exit_status}")
    _check_feasible(prob, limits)
    return BoundaryConditions(
        mission=mission.name,
        free={f.name: float(prob.get_val(f.name)[0]) for f in mission.free},
        T=float(prob.get_val("T")[0]),
        xi_in=np.array(prob.get_val("xi_in")),
        xi_out=np.array(prob.get_val("xi_out")),
        thrust_integral=float(prob.get_val("thrust_integral")[0]),
        max_violation=input_violation(prob.get_val("u"), limits=limits),
    )
