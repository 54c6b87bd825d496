"""Does a design fly in the reality emulator? The check the ablations end with.

For one design (the 12 variables) and a :class:`~daimyo_mdao.problems.budget.Budget`
this runs the design evaluation of the DAIMYO problem
(:class:`~daimyo_mdao.problems.evaluation.Evaluator`: the same blocks, settings and
seeds as the outer loop), so that it can report *why* a design fails and how well it
tracks where it flies:

1. geometry and mass, the AVL aero block (phi-theory K's, trim, the HF kriging
   surrogates) and the reference trajectory of each mission (pre-problem and
   flat OCP on the low-fidelity model);
2. optionally, given gains (e.g. those tuned on the low-fidelity plant) flown
   as they are in the emulator;
3. the FCP: the gains tuned in the emulator with the design loop's tuning
   budget, then flown over ``budget.n_samples`` Monte Carlo samples of every
   mission (common random numbers, the ``flight`` block's seed and mission
   keys), giving the mean and variance (Eq. UP) of the summed thrust integral.

A design *flies* when step 4 finds gains with which every sample of every
mission flew in the tuning, and every flight of step 5 flew too.

Every result is a JSON-ready dictionary (plain floats, ``None`` for what does
not exist); see :func:`emulator_check`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, GAIN_NAMES
from daimyo_mdao.components.trajectory.missions import mission_stream_ids
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.evaluation import DesignEvaluation, Evaluator, emulator_settings
from daimyo_mdao.problems.problem_spec import ProblemSpec, problem_for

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
                  missions: Sequence[str] | None = None,
                  problem: ProblemSpec | None = None) -> DesignModels:
    """Run the geometry, aero and trajectory blocks of one design (the design evaluation's).

    Parameters
    ----------
    design : mapping
        The 12 design variables (m, deg, -).
    budget : Budget
        ``aero_doe`` and ``trajectory_nodes`` are used.
    seed : int
        Seed of the aero DoE (as in the design loop).
    missions : sequence of str, optional
        Missions to solve (default: the problem's).
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's tail-sitter).

    Returns
    -------
    DesignModels

    Raises
    ------
    StageFailure
        ``stage="aero"`` or ``"trajectory"``.
    """
    problem = problem_for(problem, missions)
    res = Evaluator(problem, budget, seed, through="trajectory").evaluate(design)
    if not res.success:
        raise StageFailure(res.stage or "other", res.error or "")
    return DesignModels(design=dict(res.design), geometry=res.geometry_values, aero=res.aero,
                        coefficients=res.coefficients, references=res.references,
                        airframe=res.airframe)



def emulator(models: DesignModels, aero: str = "hf", disturbances: Any = None,
             problem: ProblemSpec | None = None) -> Any:
    """Build the emulator of a design exactly as the ``flight`` block builds it.

    Parameters
    ----------
    models : DesignModels
        The design's blocks.
    aero : {"hf", "lf"}
        ``"hf"``: the AVL surrogates (the reality emulator, controller on the
        aero block's trim schedule); ``"lf"``: the phi-theory model (no trim).
    disturbances : Disturbances, optional
        Stochasticity (default: the problem's).
    problem : ProblemSpec, optional
        Its actuator limits (default: the paper's).

    Returns
    -------
    Emulator
    """
    from daimyo_mdao.components.flight.emulator import build_emulator
    from daimyo_mdao.components.flight.emulator_comp import slipstream_for

    if aero not in ("hf", "lf"):
        raise BadInputError(f"aero must be 'hf' or 'lf', got {aero!r}")
    problem = ProblemSpec.paper() if problem is None else problem
    hf = aero == "hf"
    wash = slipstream_for(models.coefficients, problem.prop_wash, aero, models.aero.delta_star,
                          models.aero.CL_delta, models.aero.surrogates.S)
    airframe = dataclasses.replace(models.airframe, prop_wash=wash)
    return build_emulator(models.coefficients, airframe,
                          models.aero.surrogates if hf else None, models.aero if hf else None,
                          problem.disturbances if disturbances is None else disturbances,
                          emulator_settings(problem))


def flight_record(models: DesignModels, gains: Mapping[str, float], n_samples: int,
                  seed: int = 0, aero: str = "hf", disturbances: Any = None,
                  problem: ProblemSpec | None = None) -> dict[str, Any]:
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
    problem : ProblemSpec, optional
        Its limits and default disturbances (default: the paper's).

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

    em = emulator(models, aero, disturbances, problem)
    refs = models.references
    res = em.fly(refs, gains_array(dict(gains)), int(n_samples), int(seed),
                 mission_ids=mission_stream_ids(tuple(r.mission for r in refs)))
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


def _tuning_record(res: DesignEvaluation) -> dict[str, Any]:
    info = res.tuning or {}
    tuned = res.stage not in ("aero", "trajectory", "tuning", "geometry")
    return {"aero": "hf", "success": tuned, "gains": res.gains if tuned else None,
            "fcp_mean": info.get("fcp_mean") if tuned else None,
            "error": None if tuned else res.error, "time_s": res.seconds,
            "n_candidates": info.get("n_candidates"),
            "n_failed_candidates": info.get("n_failed_candidates")}


def emulator_check(design: Mapping[str, float], budget: Budget, seed: int = 0, *,
                   missions: Sequence[str] | None = None, disturbances: Any = None,
                   given_gains: Mapping[str, float] | None = None,
                   tune: bool = True, problem: ProblemSpec | None = None) -> dict[str, Any]:
    """Try to fly a design in the reality emulator; report whether and how it flies.

    The design goes through the design evaluation
    (:class:`~daimyo_mdao.problems.evaluation.Evaluator`): with ``given_gains``
    flown as they are, and with the gains tuned in the emulator.

    Parameters
    ----------
    design : mapping
        The 12 design variables (m, deg, -).
    budget : Budget
        The design loop's budget (aero DoE, nodes, tuning budget, samples).
    seed : int
        Seed of every random stream (as in the design loop).
    missions : sequence of str, optional
        Missions flown (default: the problem's).
    disturbances : Disturbances, optional
        Stochasticity of the emulator (default: the problem's).
    given_gains : mapping, optional
        Gains to fly as they are first (reported as ``given_gains``), e.g.
        the ones tuned on the low-fidelity plant.
    tune : bool
        Tune the gains in the emulator (the FCP) and fly the tuned gains.
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's tail-sitter).

    Returns
    -------
    dict
        ``variables``; ``flies`` (tuned in the emulator and every flight of the
        tuned gains flew); ``stage`` (``"aero"``, ``"trajectory"``,
        ``"tuning"`` or ``"flight"``: the first block that failed, None when
        it flies); ``error``; ``trajectories`` (per mission: success,
        duration, reference thrust integral); ``given_gains`` (a
        :func:`flight_record`, when gains were given); ``tuning``; ``flight``
        (the tuned gains' :func:`flight_record`); ``mean``, ``variance`` (of that
        flight, None unless it flies); ``m`` (mass) and ``L_over_D`` (trimmed
        C_L/C_D); ``time_s``.
    """
    t0 = time.perf_counter()
    problem = problem_for(problem, missions)
    out: dict[str, Any] = {
        "variables": {n: float(design[n]) for n in DESIGN_VARIABLE_NAMES}, "flies": False,
        "stage": None, "error": None, "trajectories": None, "tuning": None, "flight": None,
        "mean": None, "variance": None,
    }
    try:
        models = design_models(design, budget, seed, problem=problem)
    except StageFailure as exc:
        out.update(stage=exc.stage, error=str(exc))
        out["time_s"] = time.perf_counter() - t0
        return out
    out["m"] = float(models.geometry["m"])
    out["L_over_D"] = float(models.aero.C_L_star / models.aero.C_D_star)
    out["trajectories"] = {
        r.mission: {"success": True, "T": float(r.T),
                    "thrust_integral": _float(r.thrust_integral)} for r in models.references}
    if given_gains is not None:
        out["given_gains"] = flight_record(models, given_gains, budget.n_samples, seed, "hf",
                                           disturbances, problem)
    if tune:
        res = Evaluator(problem, budget, seed, disturbances=disturbances).evaluate(design)
        out["tuning"] = _tuning_record(res)
        if not out["tuning"]["success"]:
            out.update(stage="tuning", error=res.error)
        else:
            flight = flight_record(models, res.gains, budget.n_samples, seed, "hf",
                                   disturbances, problem)
            out["flight"] = flight
            out.update(mean=flight["mean"], variance=flight["variance"])
            if flight["success"]:
                out["flies"] = True
            else:
                out.update(stage="flight", error=flight["crash_summary"])
    out["time_s"] = time.perf_counter() - t0
    return out
