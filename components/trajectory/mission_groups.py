"""The trajectory blocks of the XDSM: one OCP problem, and the per-mission BC and OCP groups.

OpenMDAO structure of one OCP (:func:`build_ocp_problem`): ``SplineCoefficientsComp``,
``FlatBSplineComp`` (coefficients to the flat output's derivatives; partials from the
basis matrices), ``FlatnessComp`` (flat maps of
:mod:`daimyo_mdao.components.flatness`; partials from CasADi), ``OCPCostComp`` and
``BoundaryDefectComp`` (analytic partials), driven by SLSQP (or IPOPT through
pyOptSparse when installed). :class:`MissionTrajectoryGroup` nests the pre-problem
and the OCP with :class:`daimyo_mdao.nesting.SubproblemComp` and evaluates the
reference trajectory on a fixed export grid of :data:`REF_NUM_NODES` nodes, fine
enough that integrating the low-fidelity model with the inputs interpolated
linearly between nodes reproduces the states to a few millimetres.
"""

from __future__ import annotations

import numpy as np
import openmdao.api as om

from daimyo_mdao import mpi
from daimyo_mdao.components.constants import PAPER_LIMITS, ActuatorLimits
from daimyo_mdao.components.trajectory.boundary_conditions import (
    BC_NUM_NODES,
    bc_subproblem_comp,
    default_driver,
    input_bounds,
    input_violation,
)
from daimyo_mdao.components.trajectory.bspline import N_BASIS
from daimyo_mdao.components.trajectory.initial_guess import (
    InitialGuessComp,
)
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
from daimyo_mdao.components.trajectory.missions import MISSION_NAMES, MissionSpec, get_mission
from daimyo_mdao.components.trajectory.ocp_comps import (
    W_THRUST,
    BoundaryDefectComp,
    FlatTrajectoryGroup,
    OCPCostComp,
    SplineCoefficientsComp,
    StateAssemblyComp,
    _trapz_weights,
)
from daimyo_mdao.nesting import SubproblemComp

#: Nodes of the OCP's integration and constraint grid.
OCP_NUM_NODES: int = 41


#: Nodes of the exported reference trajectory (fixed for every mission).
REF_NUM_NODES: int = 801


#: Input-limit violation tolerated on the export grid, relative to the limit. The
#: limits are imposed on the OCP grid (as in the paper); between its nodes the
#: smooth inputs may overshoot slightly (measured at most 3.3e-4 of the limit).
EXPORT_TOLERANCE: float = 1e-2


def build_ocp_problem(
    num_nodes: int = OCP_NUM_NODES,
    optimizer: str | None = None,
    derivatives: str = "analytic",
    maxiter: int = 200,
    tol: float = 1e-5,
    coeff_ref: tuple[float, float, float, float] = (10.0, 10.0, 10.0, 1.0),
    objective_ref: float = 100.0 * W_THRUST,
    defect_ref: float = 0.01,
    limits: ActuatorLimits = PAPER_LIMITS,
) -> om.Problem:
    """Un-setup B-spline OCP (any mission: T, boundary states and guess are inputs).

    Parameters
    ----------
    num_nodes : int
        Nodes of the integration and constraint grid.
    optimizer : str, optional
        Passed to :func:`~daimyo_mdao.components.trajectory.boundary_conditions.default_driver`.
    derivatives : str
        ``"analytic"`` (default): the components' analytic partials; ``"fd"``:
        forward-difference total derivatives of the whole model (OpenMDAO's
        ``approx_totals``, step ``1e-7``).
    maxiter, tol : int, float
        Driver settings. With the default scaling the objective is about
        ``thrust_integral / 100``, so ``tol = 1e-5`` stops at a relative change of about
        ``1e-5..1e-4`` of the thrust integral (measured: within 0.07 % of the objective
        at ``tol = 3e-6``, at a fraction of the iterations).
    coeff_ref, objective_ref, defect_ref : float
        Scaling references of the coefficients (per flat output), the objective and
        the boundary defects.

    limits : ActuatorLimits
        Input limits imposed on the grid.

    Returns
    -------
    om.Problem
        Inputs to set: ``T``, ``c``, ``xi_in``, ``xi_out`` and the initial
        ``coeffs_free`` (interior coefficients, rows 2..10 of the full (13, 4) array).
    """
    n = num_nodes
    prob = om.Problem(comm=mpi.self_comm(), reports=False)
    model = prob.model
    ivc = om.IndepVarComp()
    ivc.add_output("coeffs_free", val=np.zeros((N_BASIS - 4, 4)),
                   desc="Interior B-spline coefficients x, y, z [m], psi [rad]")
    ivc.add_output("T", val=1.0, units="s", desc="Mission duration")
    ivc.add_output("c", val=LFCoefficients.from_paper().to_array(),
                   desc="Low-fidelity coefficients (SI)")
    ivc.add_output("xi_in", val=np.zeros(12), desc="Required initial state (SI)")
    ivc.add_output("xi_out", val=np.zeros(12), desc="Required final state (SI)")
    model.add_subsystem("ivc", ivc, promotes=["*"])
    if derivatives not in ("analytic", "fd"):
        raise ValueError(f"derivatives must be analytic or fd, got {derivatives!r}")
    model.add_subsystem("ends", SplineCoefficientsComp(), promotes=["*"])
    model.add_subsystem("traj", FlatTrajectoryGroup(num_nodes=n), promotes=["*"])
    model.add_subsystem("cost", OCPCostComp(num_nodes=n), promotes=["*"])
    model.add_subsystem("bnd", BoundaryDefectComp(num_nodes=n), promotes=["*"])
    model.add_design_var("coeffs_free", ref=np.tile(coeff_ref, (N_BASIS - 4, 1)))
    model.add_objective("objective", ref=objective_ref)
    lower, upper, ref = input_bounds(n, limits)
    model.add_constraint("u", lower=lower, upper=upper, ref=ref)
    model.add_constraint("defect_in", equals=0.0, ref=defect_ref)
    model.add_constraint("defect_out", equals=0.0, ref=defect_ref)
    if derivatives == "fd":
        # finite-difference totals instead of the analytic partials
        model.approx_totals(method="fd", step=1e-7)
    prob.driver = default_driver(maxiter=maxiter, tol=tol, optimizer=optimizer)
    return prob


def _ocp_check(prob: om.Problem, limits: ActuatorLimits = PAPER_LIMITS) -> None:
    viol = input_violation(prob.get_val("u"), scaled=True, limits=limits)
    defect = max(np.abs(prob.get_val("defect_in")).max(), np.abs(prob.get_val("defect_out")).max())
    if viol > 1e-4 or defect > 1e-5:
        raise om.AnalysisError(
            f"trajectory OCP infeasible (input violation {viol:.3g}, boundary defect {defect:.3g})"
        )


def ocp_subproblem_comp(num_nodes: int = OCP_NUM_NODES, optimizer: str | None = None,
                        limits: ActuatorLimits = PAPER_LIMITS) -> SubproblemComp:
    """Return the OCP as a nested subproblem: inputs ``T c xi_in xi_out coeffs_free0``."""
    return SubproblemComp(
        problem_factory=lambda: build_ocp_problem(num_nodes, optimizer=optimizer,
                                                  limits=limits),
        inputs={"T": "T", "c": "c", "xi_in": "xi_in", "xi_out": "xi_out",
                "coeffs_free0": "coeffs_free"},
        outputs={"coeffs": "coeffs", "objective": "objective",
                 "ocp_thrust_integral": "thrust_integral"},
        check=lambda p: _ocp_check(p, limits),
    )


class ReferenceComp(om.ExplicitComponent):
    """Thrust integral of the reference on the export grid and the feasibility flag."""

    def initialize(self):
        """Declare options."""
        self.options.declare("num_nodes", types=int, desc="Export grid nodes")
        self.options.declare("limits", default=PAPER_LIMITS, types=ActuatorLimits,
                             desc="Input limits")

    def setup(self):
        """Declare inputs and outputs."""
        n = self.options["num_nodes"]
        self.add_input("u", val=np.zeros((n, 4)), desc="Inputs on the export grid")
        self.add_input("T", val=1.0, units="s", desc="Mission duration")
        self.add_output("thrust_integral", val=0.0, units="N*s",
                        desc="int (T1 + T2) dt on the export grid")
        self.add_output("feasible", val=1.0, desc="1 if the inputs respect the limits, else 0")
        self._w = _trapz_weights(n)

    def setup_partials(self):
        """Analytic partials (the flag is piecewise constant: zero partials)."""
        n = self.options["num_nodes"]
        cols = np.column_stack([4 * np.arange(n), 4 * np.arange(n) + 1]).ravel()
        self.declare_partials("thrust_integral", "u", rows=np.zeros(2 * n, int), cols=cols)
        self.declare_partials("thrust_integral", "T")

    def compute(self, inputs, outputs):
        """Integrate and check the limits."""
        u = inputs["u"]
        outputs["thrust_integral"] = inputs["T"][0] * self._w @ (u[:, 0] + u[:, 1])
        ok = input_violation(u, scaled=True, limits=self.options["limits"]) <= EXPORT_TOLERANCE
        outputs["feasible"] = 1.0 if ok else 0.0

    def compute_partials(self, inputs, partials):
        """Analytic partials."""
        u = inputs["u"]
        partials["thrust_integral", "u"] = np.repeat(inputs["T"][0] * self._w, 2)
        partials["thrust_integral", "T"] = self._w @ (u[:, 0] + u[:, 1])


class MissionBCGroup(om.Group):
    """One mission's boundary-condition pre-problem (nested) and the OCP's initial guess.

    Input ``c``; outputs ``T``, ``xi_in``, ``xi_out``, ``bc_thrust_integral``, the
    chosen free entries ``free_<name>`` and ``coeffs_free0`` (the cubic projected
    onto the B-spline basis).
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("mission", types=(MissionSpec, str), desc="Mission (spec or name)")
        self.options.declare("bc_nodes", default=BC_NUM_NODES, types=int,
                             desc="Pre-problem grid")
        self.options.declare("optimizer", default=None, allow_none=True,
                             desc="Inner optimizer (None: IPOPT if available, else SLSQP)")
        self.options.declare("limits", default=PAPER_LIMITS, types=ActuatorLimits,
                             desc="Input limits")

    def setup(self):
        """Pre-problem (nested) then the cubic projected onto the B-spline basis."""
        mission = get_mission(self.options["mission"])
        free = [f.name for f in mission.free if f.name != "T"]
        self.add_subsystem(
            "pre", bc_subproblem_comp(mission, self.options["bc_nodes"], self.options["optimizer"],
                                      self.options["limits"]),
            promotes_inputs=["c"],
            promotes_outputs=["T", "xi_in", "xi_out", "bc_thrust_integral"]
            + [f"free_{n}" for n in free],
        )
        self.add_subsystem(
            "guess", InitialGuessComp(mission=mission),
            promotes_inputs=["T"] + [(n, f"free_{n}") for n in free],
            promotes_outputs=["coeffs_free0"],
        )


class MissionOCPGroup(om.Group):
    """One mission's B-spline flat OCP (nested) and its reference on the export grid.

    Inputs ``T``, ``c``, ``xi_in``, ``xi_out``, ``coeffs_free0``; outputs ``coeffs``,
    ``objective``, ``ocp_thrust_integral``, ``thrust_integral``, ``feasible`` and the
    reference ``t`` (N,), ``xi`` (N, 12), ``u`` (N, 4), ``acc`` (N, 3),
    ``omega_dot`` (N, 3) on ``ref_nodes`` nodes.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("ocp_nodes", default=OCP_NUM_NODES, types=int, desc="OCP grid")
        self.options.declare("ref_nodes", default=REF_NUM_NODES, types=int,
                             desc="Export grid of the reference trajectory")
        self.options.declare("optimizer", default=None, allow_none=True,
                             desc="Inner optimizer (None: IPOPT if available, else SLSQP)")
        self.options.declare("limits", default=PAPER_LIMITS, types=ActuatorLimits,
                             desc="Input limits")

    def setup(self):
        """OCP subproblem, flat maps on the export grid, thrust integral."""
        lim = self.options["limits"]
        self.add_subsystem(
            "solve", ocp_subproblem_comp(self.options["ocp_nodes"], self.options["optimizer"], lim),
            promotes_inputs=["T", "c", "xi_in", "xi_out", "coeffs_free0"],
            promotes_outputs=["coeffs", "objective", "ocp_thrust_integral"],
        )
        n = self.options["ref_nodes"]
        self.add_subsystem("ref", FlatTrajectoryGroup(num_nodes=n),
                           promotes_inputs=["coeffs", "T", "c"],
                           promotes_outputs=["q", "omega", "omega_dot", "u", "flat_derivs"])
        self.add_subsystem("state", StateAssemblyComp(num_nodes=n),
                           promotes_inputs=["T", "q", "omega", "flat_derivs"],
                           promotes_outputs=["t", "xi", "acc"])
        self.add_subsystem("integral", ReferenceComp(num_nodes=n, limits=lim),
                           promotes_inputs=["u", "T"],
                           promotes_outputs=["thrust_integral", "feasible"])


class MissionTrajectoryGroup(om.Group):
    """One mission: :class:`MissionBCGroup` then :class:`MissionOCPGroup`, all promoted.

    Inputs: ``c`` (low-fidelity coefficients). Outputs (promoted): ``T``, ``xi_in``,
    ``xi_out``, ``coeffs``, ``objective``, ``thrust_integral``, ``feasible`` and the
    reference ``t`` (N,), ``xi`` (N, 12), ``u`` (N, 4), ``acc`` (N, 3),
    ``omega_dot`` (N, 3) on the fixed export grid of ``ref_nodes`` nodes.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("mission", types=MissionSpec, desc="Mission specification")
        self.options.declare("bc_nodes", default=BC_NUM_NODES, types=int,
                             desc="Pre-problem grid")
        self.options.declare("ocp_nodes", default=OCP_NUM_NODES, types=int, desc="OCP grid")
        self.options.declare("ref_nodes", default=REF_NUM_NODES, types=int,
                             desc="Export grid of the reference trajectory")
        self.options.declare("optimizer", default=None, allow_none=True,
                             desc="Inner optimizer (None: IPOPT if available, else SLSQP)")
        self.options.declare("limits", default=PAPER_LIMITS, types=ActuatorLimits,
                             desc="Input limits")

    def setup(self):
        """Wire the two stages."""
        opt, lim = self.options["optimizer"], self.options["limits"]
        self.add_subsystem("bc", MissionBCGroup(mission=self.options["mission"],
                                                bc_nodes=self.options["bc_nodes"],
                                                optimizer=opt, limits=lim), promotes=["*"])
        self.add_subsystem("ocp", MissionOCPGroup(ocp_nodes=self.options["ocp_nodes"],
                                                  ref_nodes=self.options["ref_nodes"],
                                                  optimizer=opt, limits=lim), promotes=["*"])


class TrajectoryGroup(om.Group):
    """The four missions for one design (outer model block); input ``c``."""

    def initialize(self):
        """Declare options."""
        self.options.declare("missions", default=MISSION_NAMES, types=tuple,
                             desc="Mission names")
        self.options.declare("ref_nodes", default=REF_NUM_NODES, types=int,
                             desc="Export grid nodes")
        self.options.declare("optimizer", default=None, allow_none=True, desc="Inner optimizer")

    def setup(self):
        """One :class:`MissionTrajectoryGroup` per mission, all fed by ``c``."""
        for name in self.options["missions"]:
            self.add_subsystem(
                name,
                MissionTrajectoryGroup(mission=get_mission(name),
                                       ref_nodes=self.options["ref_nodes"],
                                       optimizer=self.options["optimizer"]),
                promotes_inputs=["c"],
            )
