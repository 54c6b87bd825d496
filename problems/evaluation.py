"""One design's evaluation, defined once: every consumer evaluates a design through here.

:class:`DesignEvaluationGroup` holds the inner loops of the paper's XDSM for one
design -- geometry and mass, AVL aero (phi-theory coefficients, trim, HF surrogates),
the low-fidelity coefficient vector, per mission the boundary-condition pre-problem
and the flat OCP, the control tuning (FCP), the flights of the tuned gains in the
reality emulator and the Monte Carlo propagation (UP) -- for a
:class:`~daimyo_mdao.problems.problem_spec.ProblemSpec`, a
:class:`~daimyo_mdao.problems.budget.Budget` and a seed. The outer problem
(``problems/daimyo_tailsitter.py``) is this group under the BO driver;
:class:`Evaluator` / :func:`evaluate_design` run it for one design in plain Python
(``daimyo fly``, the reality gap of a run, the emulator check of the ablations, the
parameter study's outputs, the benchmarks), so all of them fly the same model with
the same settings.

Given ``gains``, the group flies those gains instead of tuning (the tuning block is
replaced by an independent variable ``tuning.gains``).
"""

from __future__ import annotations

import dataclasses
import re
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
import openmdao.api as om

from daimyo_mdao import mpi
from daimyo_mdao.components.aero.comp import AVLAeroComp
from daimyo_mdao.components.aero.options import AeroOptions
from daimyo_mdao.components.aero.prop_wash import PropWash, PropWashComp
from daimyo_mdao.components.aero.surrogates import surrogate_array_shapes
from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, GAIN_NAMES
from daimyo_mdao.components.flight.controller import TRIM_INPUTS
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.flight.emulator_comp import (
    PROP_WASH_INPUTS,
    REFERENCE_KEYS,
    EmulatorComp,
    slipstream_for,
)
from daimyo_mdao.components.flight.emulator_types import EmulatorSettings, FlightResult
from daimyo_mdao.components.flight.tuning import TuningSettings, tuning_subproblem
from daimyo_mdao.components.geometry.comp import GeometryMassComp
from daimyo_mdao.components.trajectory.lf_model import (
    COEFF_UNITS,
    MODEL_NAMES,
    LFCoefficients,
)
from daimyo_mdao.components.trajectory.mission_groups import MissionBCGroup, MissionOCPGroup
from daimyo_mdao.components.trajectory.reference import ReferenceTrajectory
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.problem_spec import ProblemSpec
from daimyo_mdao.problems.tailsitter_architecture import mission_subsystem_names
from daimyo_mdao.uncertainty import MonteCarloUPComp

__all__ = ["OBJECTIVES", "DesignEvaluation", "DesignEvaluationGroup", "Evaluator",
           "LFCoefficientsComp", "add_reference_thrust", "aero_options", "emulator_settings",
           "evaluate_design",
           "failure_stage", "lf_coefficients_for_design", "tuning_settings"]

#: Promoted names of the two objectives.
OBJECTIVES: tuple[str, str] = ("thrust_mean", "thrust_variance")

#: Order of the stages of one evaluation (what :func:`failure_stage` reports).
STAGES: tuple[str, ...] = ("geometry", "aero", "trajectory", "tuning", "flight", "up")

#: Geometry-block outputs the aero block reads.
_GEOMETRY_TO_AERO = ("x_le", "y_le", "z_le", "chord", "twist", "S", "b", "c", "x_cog", "z_cog",
                     "ldelta_x", "ldelta_y")


class LFCoefficientsComp(om.ExplicitComponent):
    """Assemble the low-fidelity coefficient vector (``MODEL_NAMES`` order) of a design.

    Mass properties come from the geometry block, the phi-theory K's from AVL, the
    prop wash's ``kappa`` and ``K_muT`` from ``aero.wash`` (0 without prop wash). With the
    stall model (option ``stall``) ``K_D`` is the aero block's ``K_D_attached`` and
    ``K_S`` its suction coefficient; without it ``K_S`` is 0 and ``K_D`` the paper's.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("stall", default=False, types=bool,
                             desc="The stall model: K_D and K_S of the attached-flow fit")

    def setup(self):
        """Declare one input per coefficient and the stacked vector."""
        for n in MODEL_NAMES:
            self.add_input(n, val=0.0 if n in ("kappa", "K_muT", "K_S") else 1.0,
                           units=COEFF_UNITS[n], desc=f"Low-fidelity coefficient {n}")
        self.add_input("K_D_attached", val=1.0, units="kg/m",
                       desc="Chordwise drag of the attached-flow fit (the stall model's K_D)")
        self.add_output("lf_coefficients", val=np.ones(len(MODEL_NAMES)),
                        desc=" ".join(MODEL_NAMES) + " (SI)")
        stall = self.options["stall"]
        for i, n in enumerate(MODEL_NAMES):
            if n == "K_S" and not stall:
                continue
            src = "K_D_attached" if (n == "K_D" and stall) else n
            self.declare_partials("lf_coefficients", src, rows=[i], cols=[0], val=1.0)

    def compute(self, inputs, outputs):
        """Stack the inputs; a non-physical set (no control authority) fails the design."""
        values = {n: float(inputs[n][0]) for n in MODEL_NAMES}
        if self.options["stall"]:
            values["K_D"] = float(inputs["K_D_attached"][0])
        else:
            values["K_S"] = 0.0
        try:
            LFCoefficients.from_mapping(values)
        except BadInputError as exc:
            raise om.AnalysisError(
                f"{self.pathname}: the design's low-fidelity model is not physical ({exc}); "
                "e.g. an elevon without pitch or roll authority"
            ) from None
        outputs["lf_coefficients"] = [values[n] for n in MODEL_NAMES]


# ------------------------------------------------------------------------ settings
def aero_options(problem: ProblemSpec, n_doe: int, seed: int) -> AeroOptions:
    """Aero-block settings of a problem (surrogate DoE size, seed, airfoil, trim limit)."""
    return AeroOptions(n_doe=n_doe, seed=seed, airfoil_file=problem.airfoil_file,
                       max_trim_deflection=problem.limits.elevon)


def emulator_settings(problem: ProblemSpec) -> EmulatorSettings:
    """Emulator settings of a problem (its actuator limits and the stall model's switch)."""
    return EmulatorSettings(limits=problem.limits, stall=problem.stall)


def tuning_settings(problem: ProblemSpec, budget: Budget, seed: int,
                    disturbances: Disturbances | None = None, aero: str = "hf"
                    ) -> TuningSettings:
    """FCP settings of a problem at a budget: inner BO budget, samples, seeds, gain box."""
    lower, upper = problem.gain_bounds
    return TuningSettings(
        n_samples=budget.tuning_samples, seed=seed, aero=aero,
        disturbances=problem.disturbances if disturbances is None else disturbances,
        emulator=emulator_settings(problem), n_initial=budget.tuning_initial,
        max_iterations=budget.tuning_iterations, stop_fraction=budget.stop_fraction,
        bo_seed=seed, gain_lower=lower, gain_upper=upper, prop_wash=problem.prop_wash,
    )


# --------------------------------------------------------------------------- group
def add_geometry_and_aero(group: om.Group, problem: ProblemSpec, options: AeroOptions,
                          lf_coefficients: bool = True) -> None:
    """Add the geometry block and the aero block (``aero.avl``, ``aero.lf``) and connect them.

    Parameters
    ----------
    group : om.Group
        Where (in its ``setup``, or on a model before setup).
    problem : ProblemSpec
        Mass model, mass parameters and design-variable bounds.
    options : AeroOptions
        The aero block's settings.
    lf_coefficients : bool
        Also assemble the low-fidelity coefficient vector ``aero.lf_coefficients``.
    """
    group.add_subsystem("geometry", GeometryMassComp(
        mass_model=problem.mass_model, mass_parameters=problem.mass,
        variables=problem.variable_map), promotes_inputs=list(DESIGN_VARIABLE_NAMES))
    grp = group.add_subsystem("aero", om.Group())
    grp.add_subsystem("avl", AVLAeroComp(aero_options=options), promotes_outputs=["*"])
    for n in _GEOMETRY_TO_AERO:
        group.connect(f"geometry.{n}", f"aero.avl.{n}")
    group.connect("f_con", "aero.avl.f_con")
    if not lf_coefficients:
        return
    grp.add_subsystem("wash", PropWashComp(prop_wash=problem.prop_wash))
    for n in ("K_theta", "trim_slope", "alpha_star", "incidence"):
        group.connect(f"aero.{n}", f"aero.wash.{n}")
    for n in ("chord", "y_le"):
        group.connect(f"geometry.{n}", f"aero.wash.{n}")
    grp.add_subsystem("lf", LFCoefficientsComp(stall=problem.stall),
                      promotes_outputs=["lf_coefficients"])
    for n in ("m", "I_xx", "I_yy", "I_zz", "lT_y"):
        group.connect(f"geometry.{n}", f"aero.lf.{n}")
    for n in ("K_L", "K_D", "K_phi", "K_theta", "K_psi", "K_D_attached", "K_S"):
        group.connect(f"aero.{n}", f"aero.lf.{n}")
    for n in ("kappa", "K_muT"):
        group.connect(f"aero.wash.{n}", f"aero.lf.{n}")


def add_reference_thrust(group: om.Group, missions: Sequence[str]) -> None:
    """Add ``reference`` computing ``reference_thrust``, the sum of the references' thrust.

    Parameters
    ----------
    group : om.Group
        Holds one ``ocp_<mission>`` block per mission (``thrust_integral`` [N s]).
    missions : sequence of str
        The missions, in order.
    """
    missions = tuple(missions)
    expr = "reference_thrust = " + " + ".join(missions)
    kwargs: dict[str, Any] = {m: {"units": "N*s", "val": 0.0} for m in missions}
    kwargs["reference_thrust"] = {"units": "N*s", "val": 0.0}
    group.add_subsystem("reference", om.ExecComp(expr, **kwargs),
                        promotes_outputs=["reference_thrust"])
    for name in missions:
        _, ocp = mission_subsystem_names(name, missions)
        group.connect(f"{ocp}.thrust_integral", f"reference.{name}")


class DesignEvaluationGroup(om.Group):
    """The inner loops of one design evaluation (every XDSM block but the outer driver).

    Subsystems: ``geometry``, ``aero`` (``avl``, ``lf``), ``bc_<mission>`` and
    ``ocp_<mission>`` per mission, ``tuning`` (or, with ``gains``, an independent
    variable of the gains), ``flight``, ``up``; the design variables are promoted
    inputs, ``thrust_mean`` and ``thrust_variance`` (:data:`OBJECTIVES`) promoted
    outputs. A failed block raises ``om.AnalysisError``.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("problem", default=ProblemSpec.paper(), types=ProblemSpec,
                             recordable=False, desc="The co-design problem")
        self.options.declare("budget", default=Budget.quick(), types=Budget, recordable=False,
                             desc="Samples, tuning budget, aero DoE size, node counts")
        self.options.declare("seed", default=0, types=int,
                             desc="Seed of the aero DoE, the inner BO and the common random "
                                  "numbers")
        self.options.declare("aero", default="hf", values=("hf", "lf"),
                             desc="Emulator plant: the AVL surrogates (the reality emulator) "
                                  "or the low-fidelity model (the ablation without it)")
        self.options.declare("disturbances", default=None, allow_none=True,
                             types=(Disturbances, type(None)), recordable=False,
                             desc="Stochasticity (None: the problem's)")
        self.options.declare("gains", default=None, allow_none=True,
                             types=(tuple, list, np.ndarray, type(None)), recordable=False,
                             desc="Fly these six gains instead of tuning (None: tune)")
        self.options.declare("record_flights", default=False, types=bool,
                             desc="Keep the flown trajectories (flight.last_result)")
        self.options.declare("through", default="up", values=("aero", "trajectory", "up"),
                             desc="Last stage: 'aero' stops after the low-fidelity "
                                  "coefficients, 'trajectory' after the references")
        self.options.declare("reference_thrust", default=False, types=bool,
                             desc="Add reference.reference_thrust: the references' thrust "
                                  "integrals summed over the missions (promoted)")

    def setup(self):
        """Add the blocks in the XDSM's order."""
        problem: ProblemSpec = self.options["problem"]
        budget: Budget = self.options["budget"]
        seed, aero = self.options["seed"], self.options["aero"]
        dist = self.options["disturbances"] or problem.disturbances
        missions = problem.missions
        names = problem.mission_names
        n_nodes = budget.trajectory_nodes
        a_opts = aero_options(problem, budget.aero_doe, seed)
        shapes = surrogate_array_shapes(a_opts) if aero == "hf" else None
        add_geometry_and_aero(self, problem, a_opts)
        if self.options["through"] == "aero":
            return
        for m in missions:
            bc, ocp = mission_subsystem_names(m.name, names)
            self.add_subsystem(bc, MissionBCGroup(mission=m, limits=problem.limits))
            self.add_subsystem(ocp, MissionOCPGroup(ref_nodes=n_nodes, limits=problem.limits))
            self.connect("aero.lf_coefficients", [f"{bc}.c", f"{ocp}.c"])
            for n in ("T", "xi_in", "xi_out", "coeffs_free0"):
                self.connect(f"{bc}.{n}", f"{ocp}.{n}")
        if self.options["through"] == "trajectory":
            return
        targets = ["flight"]
        if self.options["gains"] is None:
            settings = tuning_settings(problem, budget, seed, dist, aero)
            self.add_subsystem("tuning", tuning_subproblem(n_nodes, settings, names, shapes))
            targets.insert(0, "tuning")
        else:
            gains = np.asarray(self.options["gains"], dtype=float).reshape(6)
            ivc = self.add_subsystem("tuning", om.IndepVarComp())
            ivc.add_output("gains", val=gains, desc="Gains flown (not tuned)")
        self.add_subsystem("flight", EmulatorComp(
            missions=names, mission_ids=problem.mission_ids, n_nodes=n_nodes,
            n_samples=budget.n_samples, seed=seed, aero=aero, surrogate_shapes=shapes,
            disturbances=dist, settings=emulator_settings(problem),
            record=self.options["record_flights"], prop_wash=problem.prop_wash))
        self.add_subsystem("up", MonteCarloUPComp(n_samples=budget.n_samples, units="N*s"),
                           promotes_outputs=[("mean", OBJECTIVES[0]),
                                             ("variance", OBJECTIVES[1])])
        for target in targets:
            self.connect("aero.lf_coefficients", f"{target}.lf_coefficients")
            self.connect("geometry.m", f"{target}.mass")
            self.connect("geometry.inertia", f"{target}.inertia")
            self.connect("geometry.lT_y", f"{target}.lT_y")
            for name in (*TRIM_INPUTS, *PROP_WASH_INPUTS):
                self.connect(f"aero.{name}", f"{target}.{name}")
            for key in shapes or {}:
                self.connect(f"aero.surr_{key}", f"{target}.surr_{key}")
            for name in names:
                _, ocp = mission_subsystem_names(name, names)
                for key in REFERENCE_KEYS:
                    self.connect(f"{ocp}.{key}", f"{target}.ref_{name}_{key}")
        self.connect("tuning.gains", "flight.gains")
        self.connect("flight.thrust_samples", "up.values")
        self.connect("flight.sample_success", "up.success")
        if self.options["reference_thrust"]:
            add_reference_thrust(self, names)

    def set_fixed_design(self) -> None:
        """Hold the problem's fixed design variables (set the defaults of their inputs)."""
        problem: ProblemSpec = self.options["problem"]
        spec = problem.variable_map
        for n, v in problem.fixed_values.items():
            self.set_input_defaults(n, v, units=spec[n].units)


def failure_stage(message: str, missions: Sequence[str] = ()) -> str:
    """Return the stage (:data:`STAGES`) an ``om.AnalysisError`` message comes from.

    OpenMDAO names the failing system by its path (``'aero.avl' <class ...>``, or
    the nesting helper's ``tuning: ...``); the top-level name is the block.
    """
    found = re.search(r"'([\w.]+)' <class", message) or re.match(r"([\w.]+): ", message)
    top = found.group(1).split(".")[0] if found else ""
    if top.startswith(("bc_", "ocp_")):
        return "trajectory"
    return top if top in STAGES else "other"


# ----------------------------------------------------------------------- plain call
@dataclass(frozen=True, eq=False)
class DesignEvaluation:
    """The outcome of one design's evaluation (:func:`evaluate_design`).

    Attributes
    ----------
    design : dict
        The 12 design variables (m, deg, -).
    success : bool
        Every block ran and every flight flew.
    stage : str or None
        The first block that failed (:data:`STAGES`), None on success.
    error : str or None
        Its message.
    mean, variance : float or None
        The objectives (Eq. UP) [N s, (N s)^2].
    gains : dict or None
        The gains flown (tuned or given).
    geometry : dict
        The geometry block's outputs (SI) that ran.
    aero : AeroResult or None
        The aero block's result (K's, trim, surrogates, details).
    coefficients : LFCoefficients or None
        The low-fidelity model.
    references : list of ReferenceTrajectory
        One per mission that was solved.
    flights : FlightResult or None
        The final flights (recorded when asked).
    tuning : dict or None
        ``n_candidates``, ``n_failed_candidates``, ``fcp_mean`` of the tuning.
    seconds : float
        Wall time.
    prop_wash : PropWash
        The problem's prop-wash settings (the flown slipstream, :meth:`airframe_for`).
    """

    design: dict
    success: bool
    stage: str | None
    error: str | None
    mean: float | None
    variance: float | None
    gains: dict | None
    geometry: dict = field(default_factory=dict)
    aero: Any = None
    coefficients: Any = None
    references: list = field(default_factory=list)
    flights: FlightResult | None = None
    tuning: dict | None = None
    seconds: float = float("nan")
    prop_wash: PropWash = PropWash()

    @property
    def geometry_values(self) -> dict[str, Any]:
        """The geometry outputs as floats (``inertia`` as a 3 x 3 array)."""
        return {k: (np.array(v) if k == "inertia" else float(np.ravel(v)[0]))
                for k, v in self.geometry.items()}

    @property
    def airframe(self) -> Any:
        """The flown vehicle (:class:`~daimyo_mdao.components.flight.emulator_types.Airframe`)."""
        return self.airframe_for("hf")

    def airframe_for(self, aero: str = "hf") -> Any:
        """Return the vehicle the ``flight`` block flies with the plant ``aero`` ("hf", "lf").

        Mass properties of the geometry block and, with prop wash, the slipstream
        of :func:`~daimyo_mdao.components.flight.emulator_comp.slipstream_for`.
        """
        from daimyo_mdao.components.flight.emulator_types import Airframe

        frame = Airframe.from_geometry(self.geometry_values)
        if self.coefficients is None or self.aero is None:
            return frame
        wash = slipstream_for(self.coefficients, self.prop_wash, aero, self.aero.delta_star,
                              self.aero.CL_delta, self.aero.surrogates.S)
        return dataclasses.replace(frame, prop_wash=wash)


class Evaluator:
    """A set-up design evaluation, reused for many designs (one AVL worker, one setup).

    Parameters
    ----------
    problem : ProblemSpec
        The co-design problem.
    budget : Budget
        Its settings for this evaluation.
    seed : int
        Seed of every random stream.
    gains : mapping or sequence, optional
        Fly these gains instead of tuning.
    aero : {"hf", "lf"}
        Emulator plant.
    disturbances : Disturbances, optional
        Stochasticity (default: the problem's).
    record_flights : bool
        Keep the flown trajectories (for plots, CSVs, the failure taxonomy).
    through : {"up", "trajectory", "aero"}
        Stop after the references (``"trajectory"``: no tuning, no flights) or after
        the low-fidelity coefficients (``"aero"``).
    """

    def __init__(self, problem: ProblemSpec, budget: Budget, seed: int = 0,
                 gains: Mapping[str, float] | Sequence[float] | None = None, aero: str = "hf",
                 disturbances: Disturbances | None = None, record_flights: bool = False,
                 through: str = "up"):
        self.problem, self.budget, self.seed = problem, budget, int(seed)
        if isinstance(gains, Mapping):
            gains = tuple(float(gains[n]) for n in GAIN_NAMES)
        self.given_gains = None if gains is None else tuple(float(g) for g in gains)
        group = DesignEvaluationGroup(problem=problem, budget=budget, seed=self.seed, aero=aero,
                                      disturbances=disturbances, gains=self.given_gains,
                                      record_flights=record_flights, through=through)
        self.through = through
        group.set_fixed_design()
        self.prob = om.Problem(group, comm=mpi.self_comm(), reports=False)
        self.prob.setup(**mpi.setup_options())
        self.prob.final_setup()

    def evaluate(self, design: Mapping[str, float]) -> DesignEvaluation:
        """Evaluate one design (the 12 variables, m, deg, -); never raises for a failed block."""
        problem, prob = self.problem, self.prob
        design = problem.with_design(design)
        problem.validate_design(design)
        spec = problem.variable_map
        for n in DESIGN_VARIABLE_NAMES:
            prob.set_val(n, design[n], units=spec[n].units)
        t0 = time.perf_counter()
        stage = error = None
        try:
            prob.run_model()
        except om.AnalysisError as exc:
            error = str(exc)
            stage = failure_stage(error, problem.mission_names)
        return self._result(design, stage, error, time.perf_counter() - t0)

    def _result(self, design: dict, stage: str | None, error: str | None,
                seconds: float) -> DesignEvaluation:
        model, names = self.prob.model, self.problem.mission_names
        reached = STAGES.index(stage) if stage in STAGES else len(STAGES)
        # nothing after the last stage built was run
        reached = min(reached, {"aero": 2, "trajectory": 3}.get(self.through, reached))
        geometry = ({n: np.array(self.prob.get_val(f"geometry.{n}"))
                     for n in ("m", "x_cog", "lT_y", "b", "c", "S", "AR", "I_xx", "I_yy",
                               "I_zz", "inertia")} if reached > 0 else {})
        aero = model.aero.avl.last_result if reached > 1 else None
        coefficients = (LFCoefficients.from_array(self.prob.get_val("aero.lf_coefficients"))
                        if reached > 1 else None)
        refs = []
        if reached > 2:
            for name in names:
                bc, ocp = mission_subsystem_names(name, names)
                arrays = {k: np.array(self.prob.get_val(f"{ocp}.{k}")) for k in REFERENCE_KEYS}
                for k in ("thrust_integral", "objective", "feasible"):
                    arrays[k] = np.array(self.prob.get_val(f"{ocp}.{k}"))
                arrays["solve_time_s"] = np.array([
                    getattr(model, bc).pre.last_run_time_s
                    + getattr(model, ocp).solve.last_run_time_s])
                refs.append(ReferenceTrajectory.from_arrays(arrays, name))
        gains = tuning = None
        if reached > 3:
            gains = {n: float(v) for n, v in zip(GAIN_NAMES, self.prob.get_val("tuning.gains"))}
        if self.given_gains is None and reached >= 3 and self.through != "trajectory":
            ev = getattr(model.tuning.inner_problem.driver, "evaluated", None)
            if ev is not None:
                tuning = {"n_candidates": int(len(ev)),
                          "n_failed_candidates": int(np.sum(~np.asarray(ev.success, bool)))}
                if reached > 3:
                    tuning["fcp_mean"] = float(self.prob.get_val("tuning.fcp_mean")[0])
        flights = model.flight.last_result if reached > 4 else None
        ok = stage is None
        if flights is not None and not flights.all_success and stage in (None, "up"):
            # the propagation refuses crashed samples: the flights are where it failed
            ok, stage, error = False, "flight", flights.crash_summary()
        full = ok and self.through == "up"
        mean = float(self.prob.get_val(OBJECTIVES[0])[0]) if full else None
        variance = float(self.prob.get_val(OBJECTIVES[1])[0]) if full else None
        return DesignEvaluation(design=design, success=ok, stage=stage, error=error, mean=mean,
                                variance=variance, gains=gains, geometry=geometry, aero=aero,
                                coefficients=coefficients, references=refs, flights=flights,
                                tuning=tuning, seconds=seconds,
                                prop_wash=self.problem.prop_wash)


def lf_coefficients_for_design(design: Mapping[str, float], problem: ProblemSpec | None = None,
                               budget: Budget | None = None, seed: int = 0) -> LFCoefficients:
    """Low-fidelity coefficients of a design: the evaluation's geometry and aero blocks.

    Parameters
    ----------
    design : mapping
        The 12 design variables (m, deg, -).
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's).
    budget : Budget, optional
        Its ``aero_doe`` is used (default: the paper budget's 100 states).
    seed : int
        Seed of the aero DoE.

    Returns
    -------
    LFCoefficients

    Raises
    ------
    om.AnalysisError
        The geometry or aero block failed.
    """
    problem = ProblemSpec.paper() if problem is None else problem
    res = Evaluator(problem, Budget.paper() if budget is None else budget, seed,
                    through="aero").evaluate(design)
    if not res.success:
        raise om.AnalysisError(f"{res.stage}: {res.error}")
    return res.coefficients


def evaluate_design(problem: ProblemSpec, design: Mapping[str, float], budget: Budget,
                    seed: int = 0, **options: Any) -> DesignEvaluation:
    """Evaluate one design through the inner loops (see :class:`Evaluator` for ``options``).

    Parameters
    ----------
    problem : ProblemSpec
        The co-design problem.
    design : mapping
        The 12 design variables (m, deg, -); the problem's fixed ones are imposed.
    budget : Budget
        Samples, tuning budget, aero DoE, nodes.
    seed : int
        Seed of every random stream.
    **options
        ``gains``, ``aero``, ``disturbances``, ``record_flights``.

    Returns
    -------
    DesignEvaluation
    """
    return Evaluator(problem, budget, seed, **options).evaluate(design)
