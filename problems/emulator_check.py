"""Does a design fly in the reality emulator? The check the ablations end with.

For one design (the 12 variables) and a :class:`~daimyo_mdao.problems.budget.Budget`
this runs the same blocks, settings and seeds as one design evaluation of
``problems/daimyo_tailsitter.py`` (:func:`~daimyo_mdao.problems.daimyo_tailsitter.add_design_blocks`
with ``aero="hf"``), but as plain calls, so that it can report *why* a design
fails and how well it tracks where it flies:

1. geometry and mass, the AVL aero block (``AeroOptions(n_doe=budget.aero_doe,
   seed=seed)``: phi-theory K's, trim, the HF kriging surrogates);
2. the reference trajectory of each mission (pre-problem and flat OCP on the
   low-fidelity model, ``budget.trajectory_nodes`` export nodes);
3. optionally, given gains (e.g. those tuned on the low-fidelity plant) flown
   as they are in the emulator;
4. the FCP: the gains tuned in the emulator with the design loop's tuning
   budget (:func:`~daimyo_mdao.problems.daimyo_tailsitter.tuning_settings`,
   the nested single-objective BO of :mod:`~daimyo_mdao.components.flight.tuning`);
5. the tuned gains flown over ``budget.n_samples`` Monte Carlo samples of
   every mission (common random numbers, the ``flight`` block's seed and
   mission keys), giving the mean and variance (Eq. UP) of the summed thrust
   integral.

A design *flies* when step 4 finds gains with which every sample of every
mission flew in the tuning, and every flight of step 5 flew too.

Every result is a JSON-ready dictionary (plain floats, ``None`` for what does
not exist); see :func:`emulator_check`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, GAIN_NAMES
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.tailsitter_architecture import MISSION_NAMES

#: Per-mission metrics of a flight record (SI: m, rad, N s).
MISSION_METRICS: tuple[str, ...] = (
    "rms_position_error", "max_position_error", "final_position_error",
    "rms_attitude_error", "max_attitude_error",
)


@dataclass(frozen=True, eq=False)
class DesignModels:
    """What the geometry, aero and trajectory blocks give one design.

    Attributes
    ----------
    design : dict
        The 12 design variables (m, deg, -).
    geometry : dict
        :func:`~daimyo_mdao.components.geometry.mass.geometry_and_mass` output.
    aero : AeroResult
        The AVL block's result (K's, trim, surrogates).
    coefficients : LFCoefficients
        The low-fidelity model (controller and trajectories).
    references : list of ReferenceTrajectory
        One per mission, in mission order.
    airframe : Airframe
        The flown vehicle.
    """

    design: dict
    geometry: dict
    aero: Any
    coefficients: Any
    references: list
    airframe: Any


class StageFailure(Exception):
    """A block before the flights failed (``stage`` names it)."""

    def __init__(self, stage: str, message: str, details: dict | None = None):
        super().__init__(message)
        self.stage = stage
        self.details = details or {}


def _float(v: Any) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def design_models(design: Mapping[str, float], budget: Budget, seed: int = 0,
                  missions: Sequence[str] = MISSION_NAMES) -> DesignModels:
    """Run the geometry, aero and trajectory blocks of one design.

    Parameters
    ----------
    design : mapping
        The 12 design variables (m, deg, -).
    budget : Budget
        ``aero_doe`` and ``trajectory_nodes`` are used.
    seed : int
        Seed of the aero DoE (as in the design loop).
    missions : sequence of str
        Missions to solve.

    Returns
    -------
    DesignModels

    Raises
    ------
    StageFailure
        ``stage="aero"`` or ``"trajectory"`` (``details["trajectories"]`` then
        holds each mission's outcome).
    """
    from daimyo_mdao.components.aero.analysis import aero_analysis
    from daimyo_mdao.components.aero.options import AeroOptions
    from daimyo_mdao.components.flight.emulator_types import Airframe
    from daimyo_mdao.components.geometry.mass import geometry_and_mass
    from daimyo_mdao.components.trajectory.lf_model import LFCoefficients
    from daimyo_mdao.components.trajectory.solve import solve_mission_full

    design = {n: float(design[n]) for n in DESIGN_VARIABLE_NAMES}
    geom = geometry_and_mass(design)
    try:
        aero = aero_analysis(design, AeroOptions(n_doe=budget.aero_doe, seed=seed))
    except om.AnalysisError as exc:
        raise StageFailure("aero", str(exc)) from None
    try:
        coeffs = LFCoefficients.from_mapping(
            {**{n: float(geom[n]) for n in ("m", "I_xx", "I_yy", "I_zz", "lT_y")},
             **aero.lf_coefficients_mapping()})
    except BadInputError as exc:
        raise StageFailure("aero", f"invalid low-fidelity coefficients: {exc}") from None
    refs, trajectories, failed = [], {}, []
    for name in missions:
        try:
            sol = solve_mission_full(name, coeffs, ref_nodes=budget.trajectory_nodes,
                                     raise_on_failure=False)
        except om.AnalysisError as exc:  # the pre-problem itself failed
            trajectories[name] = {"success": False, "message": str(exc)}
            failed.append(name)
            continue
        trajectories[name] = {"success": bool(sol.success), "message": sol.message,
                              "T": float(sol.reference.T),
                              "thrust_integral": _float(sol.reference.thrust_integral)}
        if not sol.success:
            failed.append(name)
        refs.append(sol.reference)
    if failed:
        raise StageFailure("trajectory", f"trajectory of {', '.join(failed)} failed",
                           {"trajectories": trajectories})
    return DesignModels(design=design, geometry=geom, aero=aero, coefficients=coeffs,
                        references=refs, airframe=Airframe.from_geometry(geom))


def emulator(models: DesignModels, aero: str = "hf", disturbances: Any = None) -> Any:
    """Build the emulator of a design exactly as the ``flight`` block builds it.

    Parameters
    ----------
    models : DesignModels
        The design's blocks.
    aero : {"hf", "lf"}
        ``"hf"``: the AVL surrogates (the reality emulator, controller on the
        aero block's trim schedule); ``"lf"``: the phi-theory model (no trim).
    disturbances : Disturbances, optional
        Stochasticity (default: the documented defaults).

    Returns
    -------
    Emulator
    """
    from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel
    from daimyo_mdao.components.flight.controller import CascadedController, trim_kwargs
    from daimyo_mdao.components.flight.disturbances import Disturbances
    from daimyo_mdao.components.flight.emulator import Emulator
    from daimyo_mdao.components.flight.emulator_types import CrashBounds, EmulatorSettings
    from daimyo_mdao.components.flight.plant import LFAeroModel

    settings = EmulatorSettings()
    if aero == "hf":
        plant, trim = KrigingAeroModel(models.aero.surrogates), trim_kwargs(models.aero)
    elif aero == "lf":
        plant, trim = LFAeroModel(models.coefficients), {}
    else:
        raise BadInputError(f"aero must be 'hf' or 'lf', got {aero!r}")
    ctrl = CascadedController(models.coefficients, dt=settings.dt, **trim)
    dist = Disturbances() if disturbances is None else disturbances
    return Emulator(plant, models.airframe, ctrl, dist, settings, CrashBounds())


def flight_record(models: DesignModels, gains: Mapping[str, float], n_samples: int,
                  seed: int = 0, aero: str = "hf", disturbances: Any = None) -> dict[str, Any]:
    """Fly one gain set over every mission and sample; report success and tracking.

    Parameters
    ----------
    models : DesignModels
        The design's blocks.
    gains : mapping
        The six gains by name.
    n_samples : int
        Monte Carlo samples per mission.
    seed : int
        Common-random-number seed (the ``flight`` block's).
    aero : {"hf", "lf"}
        Plant, see :func:`emulator`.
    disturbances : Disturbances, optional
        Stochasticity.

    Returns
    -------
    dict
        ``gains``, ``success`` (every flight flew), ``n_flights``,
        ``n_failed_flights``, ``crash_summary``, ``mean`` and ``variance`` of
        the thrust integral summed over the missions (None unless every flight
        flew), and per mission ``missions[name]``: ``success``, ``n_failed``,
        ``crash_reasons`` (name -> count), ``first_crash_time`` [s] and the
        mission ``duration`` [s], the :data:`MISSION_METRICS` averaged
        over the flights that flew (None if none did), ``thrust_integral_mean``,
        ``thrust_integral_std`` (None unless all flew) and
        ``reference_thrust_integral`` (the low-fidelity OCP's).
    """
    from daimyo_mdao.components.flight.controller import gains_array
    from daimyo_mdao.components.flight.emulator_types import CRASH_REASONS
    from daimyo_mdao.uncertainty import monte_carlo_moments

    em = emulator(models, aero, disturbances)
    refs = models.references
    res = em.fly(refs, gains_array(dict(gains)), int(n_samples), int(seed),
                 mission_ids=list(range(len(refs))))
    missions = {}
    for m, ref in enumerate(refs):
        ok = res.success[m, :, 0]
        reasons, counts = np.unique(res.crash_reason[m, ~ok, 0], return_counts=True)
        rec: dict[str, Any] = {
            "success": bool(np.all(ok)), "n_failed": int(np.sum(~ok)),
            "crash_reasons": {CRASH_REASONS[int(r)]: int(c) for r, c in zip(reasons, counts)},
            "first_crash_time": _float(np.min(res.crash_time[m, ~ok, 0])) if np.any(~ok)
            else None,
            "duration": float(ref.T),
        }
        with np.errstate(all="ignore"):
            for key in MISSION_METRICS:
                vals = getattr(res, key)[m, :, 0]
                rec[key] = _float(np.nanmean(vals)) if np.any(ok) else None
            thrust = res.thrust_integral[m, :, 0]
            rec["thrust_integral_mean"] = _float(np.mean(thrust)) if np.all(ok) else None
            rec["thrust_integral_std"] = _float(np.std(thrust)) if np.all(ok) else None
        rec["reference_thrust_integral"] = _float(ref.thrust_integral)
        missions[ref.mission] = rec
    mean = var = None
    if res.all_success:
        mu, v = monte_carlo_moments(res.thrust_integral[:, :, 0].sum(axis=0))
        mean, var = float(mu), float(v)
    return {
        "gains": {n: float(gains[n]) for n in GAIN_NAMES}, "aero": aero,
        "success": res.all_success, "n_flights": int(res.success.size),
        "n_failed_flights": int(np.sum(~res.success)), "crash_summary": res.crash_summary(),
        "mean": mean, "variance": var, "missions": missions,
    }


def tune_in_emulator(models: DesignModels, budget: Budget, seed: int = 0, aero: str = "hf",
                     disturbances: Any = None) -> dict[str, Any]:
    """Tune the gains of a design (the FCP) with the design loop's tuning budget.

    Parameters
    ----------
    models : DesignModels
        The design's blocks.
    budget : Budget
        ``tuning_initial``, ``tuning_iterations``, ``tuning_samples``,
        ``stop_fraction``.
    seed : int
        Seed of the tuning BO and of its common random numbers.
    aero : {"hf", "lf"}
        Plant the gains are tuned on.
    disturbances : Disturbances, optional
        Stochasticity.

    Returns
    -------
    dict
        ``success``, ``gains`` (None on failure), ``fcp_mean``,
        ``n_candidates``, ``n_failed_candidates``, ``error`` (None on success),
        ``time_s``.
    """
    from daimyo_mdao.components.flight.disturbances import Disturbances
    from daimyo_mdao.components.flight.tuning import set_flight_inputs, tuning_subproblem
    from daimyo_mdao.problems.daimyo_tailsitter import tuning_settings

    dist = Disturbances() if disturbances is None else disturbances
    settings = tuning_settings(budget, seed, dist, aero)
    refs = models.references
    surr = models.aero.surrogates if aero == "hf" else None
    shapes = None if surr is None else {k: np.shape(v) for k, v in surr.to_arrays().items()}
    comp = tuning_subproblem(int(np.asarray(refs[0].t).size), settings,
                             tuple(r.mission for r in refs), shapes)
    outer = om.Problem(reports=False)
    outer.model.add_subsystem("tuning", comp, promotes=["*"])
    outer.setup()
    set_flight_inputs(outer, refs, models.coefficients, models.airframe, surr,
                      models.aero if aero == "hf" else None)
    t0 = time.perf_counter()
    out: dict[str, Any] = {"aero": aero, "success": False, "gains": None, "fcp_mean": None,
                           "error": None}
    try:
        outer.run_model()
        out["success"] = True
        out["gains"] = {n: float(v) for n, v in zip(GAIN_NAMES, outer.get_val("gains"))}
        out["fcp_mean"] = _float(outer.get_val("fcp_mean")[0])
    except om.AnalysisError as exc:
        out["error"] = str(exc)
    out["time_s"] = time.perf_counter() - t0
    ev = getattr(comp.inner_problem.driver, "evaluated", None)
    if ev is not None:
        out["n_candidates"] = int(len(ev))
        out["n_failed_candidates"] = int(np.sum(~np.asarray(ev.success, dtype=bool)))
    else:
        out["n_candidates"] = out["n_failed_candidates"] = None
    return out


def emulator_check(design: Mapping[str, float], budget: Budget, seed: int = 0, *,
                   missions: Sequence[str] = MISSION_NAMES, disturbances: Any = None,
                   given_gains: Mapping[str, float] | None = None,
                   tune: bool = True) -> dict[str, Any]:
    """Try to fly a design in the reality emulator; report whether and how it flies.

    Parameters
    ----------
    design : mapping
        The 12 design variables (m, deg, -).
    budget : Budget
        The design loop's budget (aero DoE, nodes, tuning budget, samples).
    seed : int
        Seed of every random stream (as in the design loop).
    missions : sequence of str
        Missions flown.
    disturbances : Disturbances, optional
        Stochasticity of the emulator.
    given_gains : mapping, optional
        Gains to fly as they are first (reported as ``given_gains``), e.g.
        the ones tuned on the low-fidelity plant.
    tune : bool
        Tune the gains in the emulator (the FCP) and fly the tuned gains.

    Returns
    -------
    dict
        ``variables``; ``flies`` (tuned in the emulator and every flight of the
        tuned gains flew); ``stage`` (``"aero"``, ``"trajectory"``,
        ``"tuning"`` or ``"flight"``: the first block that failed, None when
        it flies); ``error``; ``trajectories`` (per mission: success,
        duration, reference thrust integral); ``given_gains`` (a
        :func:`flight_record`, when gains were given); ``tuning``
        (:func:`tune_in_emulator`); ``flight`` (the tuned gains'
        :func:`flight_record`); ``mean``, ``variance`` (of that flight, None
        unless it flies); ``m`` (mass) and ``L_over_D`` (trimmed C_L/C_D);
        ``time_s``.
    """
    t0 = time.perf_counter()
    out: dict[str, Any] = {
        "variables": {n: float(design[n]) for n in DESIGN_VARIABLE_NAMES}, "flies": False,
        "stage": None, "error": None, "trajectories": None, "tuning": None, "flight": None,
        "mean": None, "variance": None,
    }
    try:
        models = design_models(design, budget, seed, missions)
    except StageFailure as exc:
        out.update(stage=exc.stage, error=str(exc), trajectories=exc.details.get("trajectories"))
        out["time_s"] = time.perf_counter() - t0
        return out
    out["m"] = float(models.geometry["m"])
    out["L_over_D"] = float(models.aero.C_L_star / models.aero.C_D_star)
    out["trajectories"] = {
        r.mission: {"success": True, "T": float(r.T),
                    "thrust_integral": _float(r.thrust_integral)} for r in models.references}
    if given_gains is not None:
        out["given_gains"] = flight_record(models, given_gains, budget.n_samples, seed, "hf",
                                           disturbances)
    if tune:
        tuning = tune_in_emulator(models, budget, seed, "hf", disturbances)
        out["tuning"] = tuning
        if not tuning["success"]:
            out.update(stage="tuning", error=tuning["error"])
        else:
            flight = flight_record(models, tuning["gains"], budget.n_samples, seed, "hf",
                                   disturbances)
            out["flight"] = flight
            out.update(mean=flight["mean"], variance=flight["variance"])
            if flight["success"]:
                out["flies"] = True
            else:
                out.update(stage="flight", error=flight["crash_summary"])
    out["time_s"] = time.perf_counter() - t0
    return out
