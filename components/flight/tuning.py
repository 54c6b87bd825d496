"""Control tuning: the paper's feedback control problem (FCP, Eq. fcp) as a subproblem.

``k* = argmin_k  E_eps[ sum_missions int_0^T l_FCP dt ]`` with
``l_FCP = w4 |xi* - xi|^2 + w5 |du/dt|^2``, ``w4 = 0.1``, ``w5 = 1.0`` (Eq. l_FCD),
flown in the reality emulator (:class:`~daimyo_mdao.components.flight.emulator_comp.EmulatorComp`)
and propagated over the Monte Carlo samples with common random numbers
(:class:`~daimyo_mdao.uncertainty.MonteCarloUPComp`). The six gains are tuned
within the paper's bounds by the framework's Bayesian optimisation in
single-objective form (:class:`~daimyo_mdao.drivers.DaimyoBODriver`, as the paper
does), and the inner problem is wrapped by the nesting helper
(:class:`~daimyo_mdao.nesting.SubproblemComp`), so

* a gain candidate whose flights crash fails (the propagation raises
  ``om.AnalysisError``; the BO records it as failed and learns the failure
  region with its classifier);
* no gain set that flies all missions means the inner driver reports failure
  and the subproblem raises ``om.AnalysisError``: a failed design for the outer
  optimisation;
* after the run the inner model is left at the best gains (the driver restores
  the best point), so the subproblem outputs the tuned gains, their l_FCP
  expectation and the mean and variance of the thrust integral (Eq. UP) that
  the outer conceptual design problem optimises.

Readings of the paper: the state error ``|xi* - xi|^2`` mixes units as printed
(m, rad, m/s, rad/s), with the attitude part the rotation vector between the
flown and the reference attitude; ``|du/dt|^2`` mixes N/s and rad/s as printed.
The search is warm-started from :data:`WARM_START_GAINS` (tuned for the
baseline), :data:`STIFF_POSITION_GAINS` (the position loop at the paper's
upper stiffness bound with a light integral: it flies the stable designs whose
AVL wing the phi-theory model describes less well, where the baseline's gains
drift out of the 20 m bound) and the paper's printed baseline gains, evaluated
first in the BO's initial design; not from the previous design's gains, which
would make a run depend on evaluation order (resume, MPI).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import openmdao.api as om

from daimyo_mdao import mpi
from daimyo_mdao.components.aero.prop_wash import PropWash
from daimyo_mdao.components.design import GAIN_NAMES, TUNED_GAINS
from daimyo_mdao.components.flight.controller import (
    GAIN_LOWER,
    GAIN_UPPER,
    TRIM_INPUTS,
    ControllerSettings,
    trim_values,
)
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.flight.emulator_comp import (
    PROP_WASH_INPUTS,
    REFERENCE_KEYS,
    EmulatorComp,
)
from daimyo_mdao.components.flight.emulator_types import CrashBounds, EmulatorSettings
from daimyo_mdao.components.trajectory.missions import MISSION_NAMES, mission_stream_ids
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.nesting import SubproblemComp
from daimyo_mdao.uncertainty import DEFAULT_SAMPLES, MonteCarloUPComp

#: Weights of l_FCP (paper, Section "Inner loop control tuning").
W4, W5 = 0.1, 1.0

#: The project's gains tuned for the baseline (:data:`~daimyo_mdao.components.design.TUNED_GAINS`):
#: the warm start of every tuning. A fixed, documented warm start rather than the previous
#: design's gains keeps a run reproducible when it is resumed or evaluated in parallel.
WARM_START_GAINS: tuple[float, ...] = tuple(TUNED_GAINS[n] for n in GAIN_NAMES)
#: Position loop at the paper's upper bound kp_p = 0.8 with damping and a light integral,
#: the second warm start: of the six first Sobol designs of the quick budget it flies two
#: under disturbances (4 samples, every mission) that :data:`WARM_START_GAINS` does not.
STIFF_POSITION_GAINS: tuple[float, ...] = (1294.0, 12.5, 2000.0, 0.8, 1.0, 0.3)
#: The paper's printed baseline gains (Table of variables), the third warm start.
PAPER_BASELINE_GAINS: tuple[float, ...] = (1508.0752, 12.0, 467.764, 0.0091, 0.1817, 0.0)



@dataclass(frozen=True)
class TuningSettings:
    """Settings of the FCP subproblem.

    Parameters
    ----------
    n_samples : int
        Monte Carlo samples per mission (see :mod:`daimyo_mdao.uncertainty`).
    seed : int
        Common-random-number seed of the disturbances.
    w4, w5 : float
        Weights of l_FCP (paper: 0.1 and 1.0).
    aero : str
        ``"hf"`` (the reality emulator) or ``"lf"`` (phi-theory plant; studies, tests).
    disturbances : Disturbances
        Stochasticity.
    emulator : EmulatorSettings
        Emulator numerics.
    bounds : CrashBounds
        Crash detection.
    controller : ControllerSettings
        Controller options.
    n_initial : int or None
        Initial Sobol design of the BO (None: the paper's ``11 d - 5 = 61``).
    max_iterations : int
        Gain candidates proposed after it (in batches of ``batch_size``).
    stop_fraction : float
        BO stopping threshold on the acquisition (paper: 0.1 %).
    bo_seed : int
        Seed of the BO.
    batch_size : int
        Candidates proposed per BO iteration after the initial design (kriging
        believer) and flown together: at 64 flights per candidate the emulator's time
        per step is mostly fixed cost, so a batch costs far less than its candidates
        one at a time.
    give_up_after_initial : bool
        End the tuning, the design failed, when no candidate of the initial design
        (the warm-start gain sets and the Sobol candidates) flies every sample of
        every mission. On a recorded run every successful design sampled was flown
        by a warm-start gain set (``benchmarks/failures.py --first-success``,
        README), so the iterations after a failed initial design would only confirm
        the failure.
    gain_lower, gain_upper : tuple of float
        Search box (default: the paper's bounds).
    initial_gains : tuple of tuple of float
        Gain sets evaluated first (warm start; those outside the box are skipped).
    prop_wash : PropWash
        Propeller disk and wake factor of the flown slipstream (flown where the
        model's ``kappa > 0``).
    """

    n_samples: int = DEFAULT_SAMPLES
    seed: int = 0
    w4: float = W4
    w5: float = W5
    aero: str = "hf"
    disturbances: Disturbances = field(default_factory=Disturbances)
    emulator: EmulatorSettings = field(default_factory=EmulatorSettings)
    bounds: CrashBounds = field(default_factory=CrashBounds)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    n_initial: int | None = 20
    max_iterations: int = 30
    stop_fraction: float = 1e-3
    bo_seed: int = 0
    batch_size: int = 4
    give_up_after_initial: bool = True
    gain_lower: tuple[float, ...] = tuple(GAIN_LOWER)
    gain_upper: tuple[float, ...] = tuple(GAIN_UPPER)
    initial_gains: tuple[tuple[float, ...], ...] = field(
        default_factory=lambda: (WARM_START_GAINS, STIFF_POSITION_GAINS, PAPER_BASELINE_GAINS))
    prop_wash: PropWash = field(default_factory=PropWash)

    def __post_init__(self):
        """Validate."""
        if self.n_samples < 1:
            raise BadInputError("TuningSettings.n_samples must be >= 1")
        if self.aero not in ("hf", "lf"):
            raise BadInputError("TuningSettings.aero must be 'hf' or 'lf'")
        if int(self.batch_size) != self.batch_size or self.batch_size < 1:
            raise BadInputError("TuningSettings.batch_size must be a positive integer")
        lo, hi = np.asarray(self.gain_lower), np.asarray(self.gain_upper)
        if lo.shape != (6,) or hi.shape != (6,) or np.any(lo > hi):
            raise BadInputError("gain bounds must be six values with lower <= upper")


class FlightEvaluationGroup(om.Group):
    """Emulator flights of one gain set plus the Monte Carlo moments (Eq. UP).

    Promotes the :class:`EmulatorComp` inputs and the outputs ``fcp_mean``
    (the FCP objective: expectation of the l_FCP integral summed over the
    missions), ``fcp_variance``, ``thrust_mean`` and ``thrust_variance`` (the
    CDP's objectives: moments of the thrust integral summed over the missions).
    Any crashed flight raises ``om.AnalysisError``.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("missions", default=MISSION_NAMES, types=tuple, desc="Mission names")
        self.options.declare("n_nodes", types=int, desc="Reference nodes per mission")
        self.options.declare("settings", default=TuningSettings(), types=TuningSettings,
                             desc="Tuning settings")
        self.options.declare("surrogate_shapes", default=None, types=(dict, type(None)),
                             allow_none=True, desc="Surrogate array shapes (aero='hf')")

    def setup(self):
        """Build the flights and the two propagations."""
        s: TuningSettings = self.options["settings"]
        n = s.n_samples
        ids = mission_stream_ids(self.options["missions"])
        self.add_subsystem("flights", EmulatorComp(
            missions=self.options["missions"], mission_ids=ids, n_nodes=self.options["n_nodes"],
            n_samples=n, seed=s.seed, aero=s.aero,
            surrogate_shapes=self.options["surrogate_shapes"], disturbances=s.disturbances,
            settings=s.emulator, bounds=s.bounds, controller_settings=s.controller,
            w4=float(s.w4), w5=float(s.w5), prop_wash=s.prop_wash,
            stop_failed_gain_sets=True), promotes_inputs=["*"])
        self.add_subsystem("up_fcp", MonteCarloUPComp(n_samples=n),
                           promotes_outputs=[("mean", "fcp_mean"), ("variance", "fcp_variance")])
        self.add_subsystem("up_thrust", MonteCarloUPComp(n_samples=n, units="N*s"),
                           promotes_outputs=[("mean", "thrust_mean"),
                                             ("variance", "thrust_variance")])
        self.connect("flights.fcp_samples", "up_fcp.values")
        self.connect("flights.sample_success", "up_fcp.success")
        self.connect("flights.thrust_samples", "up_thrust.values")
        self.connect("flights.sample_success", "up_thrust.success")

    def prefetch_design_batch(self, cases: Sequence[Mapping[str, np.ndarray]]) -> None:
        """Batch hook of :class:`~daimyo_mdao.drivers.DaimyoBODriver`: fly these gains together.

        Parameters
        ----------
        cases : sequence of mapping
            Design-variable values of the designs the driver evaluates next;
            those holding ``gains`` (the tuning problem's design variable) are
            passed to :meth:`EmulatorComp.prefetch`.
        """
        gains = [c["gains"] for c in cases if "gains" in c]
        if gains:
            self.flights.prefetch(gains)


def tuning_problem_factory(n_nodes: int, settings: TuningSettings = TuningSettings(),
                           missions: Sequence[str] = MISSION_NAMES,
                           surrogate_shapes: Mapping[str, tuple] | None = None,
                           driver_factory: Callable[[], om.Driver] | None = None
                           ) -> Callable[[], om.Problem]:
    """Zero-argument factory of the inner FCP problem (for :class:`SubproblemComp`).

    Parameters
    ----------
    n_nodes : int
        Reference nodes per mission.
    settings : TuningSettings
        Samples, weights, disturbances, BO budget.
    missions : sequence of str
        Missions flown.
    surrogate_shapes : mapping, optional
        Surrogate array shapes (``aero="hf"``).
    driver_factory : callable, optional
        Returns the inner driver (default: single-objective ``DaimyoBODriver``).

    Returns
    -------
    callable
    """
    missions = tuple(missions)
    shapes = None if surrogate_shapes is None else dict(surrogate_shapes)

    def factory() -> om.Problem:
        prob = om.Problem(comm=mpi.self_comm(), reports=False)
        prob.model.add_subsystem("fcp", FlightEvaluationGroup(
            missions=missions, n_nodes=n_nodes, settings=settings, surrogate_shapes=shapes),
            promotes=["*"])
        prob.model.add_design_var("gains", lower=np.asarray(settings.gain_lower),
                                  upper=np.asarray(settings.gain_upper))
        prob.model.add_objective("fcp_mean")
        prob.driver = driver_factory() if driver_factory is not None else default_driver(settings)
        return prob

    return factory


def default_driver(settings: TuningSettings) -> om.Driver:
    """Single-objective Bayesian optimisation of the gains (the paper's choice)."""
    from daimyo_mdao.drivers import DaimyoBODriver

    lo, hi = np.asarray(settings.gain_lower), np.asarray(settings.gain_upper)
    warm = [g for g in settings.initial_gains
            if np.all(np.asarray(g) >= lo) and np.all(np.asarray(g) <= hi)]
    # the paper's stop rule inside the tuning (its budget is small and fixed; the outer
    # loop's front rule is for a front, not for one objective of 36 candidates)
    q = int(settings.batch_size)
    # the driver's default initial design, 11 d - 5 (d: the six gains)
    n0 = 11 * len(GAIN_NAMES) - 5 if settings.n_initial is None else int(settings.n_initial)
    return DaimyoBODriver(n_initial=settings.n_initial,
                          max_iterations=-(-int(settings.max_iterations) // q), q=q,
                          max_evaluations=n0 + int(settings.max_iterations),
                          stop_fraction=settings.stop_fraction, seed=settings.bo_seed,
                          stop_rule="first", stop_patience=1,
                          give_up_after_initial=bool(settings.give_up_after_initial),
                          initial_points=[list(g) for g in warm] or None)


def passed_inputs(missions: Sequence[str], surrogate_shapes: Mapping | None) -> dict[str, str]:
    """Names of the inputs a tuning subproblem takes (outer name = inner name)."""
    names = [f"ref_{m}_{k}" for m in missions for k in REFERENCE_KEYS]
    names += ["lf_coefficients", "mass", "inertia", "lT_y", *TRIM_INPUTS, *PROP_WASH_INPUTS]
    names += [f"surr_{k}" for k in (surrogate_shapes or {})]
    return {n: n for n in names}


#: Outputs of the tuning subproblem (outer name -> inner promoted name).
TUNING_OUTPUTS: dict[str, str] = {
    "gains": "gains", "fcp_mean": "fcp_mean", "thrust_mean": "thrust_mean",
    "thrust_variance": "thrust_variance",
}


def tuning_subproblem(n_nodes: int, settings: TuningSettings = TuningSettings(),
                      missions: Sequence[str] = MISSION_NAMES,
                      surrogate_shapes: Mapping[str, tuple] | None = None,
                      driver_factory: Callable[[], om.Driver] | None = None) -> SubproblemComp:
    """Build the FCP as one component: references, model and surrogates in; gains out.

    Inputs are :func:`passed_inputs`, outputs :data:`TUNING_OUTPUTS`. A design for
    which no gain candidate flies every sample of every mission raises
    ``om.AnalysisError``.
    """
    return SubproblemComp(
        problem_factory=tuning_problem_factory(n_nodes, settings, missions, surrogate_shapes,
                                               driver_factory),
        inputs=passed_inputs(missions, surrogate_shapes), outputs=dict(TUNING_OUTPUTS),
        describe_failure=_describe_tuning_failure,
    )


def _describe_tuning_failure(prob: om.Problem) -> str:
    """Say why the FCP failed: how many gain candidates were flown, none flew everything."""
    ev = getattr(prob.driver, "evaluated", None)
    n = 0 if ev is None else len(ev)
    early = ("; stopped after the initial design, none of which flew"
             if getattr(prob.driver, "stop_reason", "") == "no success in the initial design"
             else "")
    return (f"no gain set flew every sample of every mission ({n} candidates tried{early}); "
            "the design is not flyable with this controller and tuning budget")


# --------------------------------------------------------------------------------------
# Plain-Python entry point
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TuningResult:
    """Outcome of :func:`tune_gains`.

    Attributes
    ----------
    gains : dict
        Tuned gains by name.
    fcp_mean, thrust_mean, thrust_variance : float
        At the tuned gains.
    n_evaluations, n_failed : int
        Gain candidates flown, and how many crashed.
    evaluated_gains, evaluated_fcp : ndarray
        Every candidate ``(n, 6)`` and its objective (NaN where it failed).
    """

    gains: dict[str, float]
    fcp_mean: float
    thrust_mean: float
    thrust_variance: float
    n_evaluations: int
    n_failed: int
    evaluated_gains: np.ndarray
    evaluated_fcp: np.ndarray


def set_flight_inputs(prob: om.Problem, references: Sequence[Any], lf_coefficients: Any,
                      airframe: Any, surrogates: Any | None = None,
                      trim: Any | None = None) -> None:
    """Set the inputs of a problem built from :func:`tuning_problem_factory`.

    Parameters
    ----------
    prob : om.Problem
        Set-up problem.
    references : sequence of ReferenceTrajectory
        In the problem's mission order.
    lf_coefficients : LFCoefficients
        The controller's model.
    airframe : Airframe
        Flown vehicle.
    surrogates : AeroSurrogates, optional
        With ``aero="hf"``.
    trim : AeroResult or mapping, optional
        The aero block's :data:`~daimyo_mdao.components.flight.controller.TRIM_INPUTS`
        (the controller's trim schedule); None: no trim.
    """
    for ref in references:
        arrays = ref.to_arrays()
        for key in REFERENCE_KEYS:
            prob.set_val(f"ref_{ref.mission}_{key}", arrays[key])
    prob.set_val("lf_coefficients", lf_coefficients.to_array())
    prob.set_val("mass", airframe.m)
    prob.set_val("inertia", airframe.inertia)
    prob.set_val("lT_y", airframe.lT_y)
    values = dict.fromkeys(TRIM_INPUTS, 0.0) if trim is None else trim_values(trim)
    for name in PROP_WASH_INPUTS:  # the slipstream's elevon lift, where the trim has it
        keyed = isinstance(trim, Mapping) or hasattr(trim, "keys")
        has = trim is not None and (name in trim if keyed else hasattr(trim, name))
        values[name] = (float(np.ravel(trim[name] if keyed else getattr(trim, name))[0])
                        if has else 0.0)
    for name, val in values.items():
        prob.set_val(name, val)
    if surrogates is not None:
        for key, val in surrogates.to_arrays().items():
            prob.set_val(f"surr_{key}", val)


def tune_gains(references: Sequence[Any], lf_coefficients: Any, airframe: Any,
               surrogates: Any | None = None, settings: TuningSettings = TuningSettings(),
               driver_factory: Callable[[], om.Driver] | None = None,
               trim: Any | None = None) -> TuningResult:
    """Tune the six gains for one design (the FCP) and report the tuned closed loop.

    Parameters
    ----------
    references : sequence of ReferenceTrajectory
        The design's missions (the paper's or others).
    lf_coefficients : LFCoefficients
        The controller's model.
    airframe : Airframe
        Flown vehicle.
    surrogates : AeroSurrogates, optional
        HF aerodynamics (``settings.aero == "hf"``).
    settings : TuningSettings
        See there.
    driver_factory : callable, optional
        Inner driver (default: single-objective BO).
    trim : AeroResult or mapping, optional
        The aero block's trim schedule (see :func:`set_flight_inputs`).

    Returns
    -------
    TuningResult

    Raises
    ------
    om.AnalysisError
        No gain candidate flew every sample of every mission.
    """
    missions = tuple(r.mission for r in references)
    n_nodes = int(np.asarray(references[0].t).size)
    if any(np.asarray(r.t).size != n_nodes for r in references):
        raise BadInputError("all references must have the same number of nodes")
    shapes = None
    if settings.aero == "hf":
        if surrogates is None:
            raise BadInputError("aero='hf' needs the surrogates")
        shapes = {k: np.shape(v) for k, v in surrogates.to_arrays().items()}
    comp = tuning_subproblem(n_nodes, settings, missions, shapes, driver_factory)
    outer = om.Problem(comm=mpi.self_comm(), reports=False)
    outer.model.add_subsystem("tuning", comp, promotes=["*"])
    outer.setup()
    set_flight_inputs(outer, references, lf_coefficients, airframe, surrogates, trim)
    outer.run_model()
    inner = comp.inner_problem
    gains = np.asarray(outer.get_val("gains"))
    drv = inner.driver
    ev = getattr(drv, "evaluated", None)
    if ev is not None:
        xs = np.asarray(ev.X)
        ys = np.where(ev.success, np.asarray(ev.Y)[:, 0], np.nan)
        n_eval, n_fail = len(ev), int(np.sum(~np.asarray(ev.success)))
    else:
        xs, ys = gains[None, :], np.array([float(outer.get_val("fcp_mean")[0])])
        n_eval, n_fail = 1, 0
    return TuningResult(
        gains={n: float(v) for n, v in zip(GAIN_NAMES, gains)},
        fcp_mean=float(outer.get_val("fcp_mean")[0]),
        thrust_mean=float(outer.get_val("thrust_mean")[0]),
        thrust_variance=float(outer.get_val("thrust_variance")[0]),
        n_evaluations=n_eval, n_failed=n_fail, evaluated_gains=xs, evaluated_fcp=ys,
    )
