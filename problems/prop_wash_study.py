"""The landing with and without prop wash: the flights, the figures of merit and the plot.

The paper's landing ends in a pitch-up into hover that the elevons cannot fly
without the propellers' slipstream (``v_x |v| -> 0``). This module flies one
design's landing deterministically (no disturbances, the given gains, the reality
emulator) once per prop-wash setting and measures what the prop wash changes:

* the RMS attitude error over the last second of the landing,
* the time the elevons sit on their limit,
* the final position error and the end speed.

A low-``kappa`` case flies the references and the controller of the nominal
prop-wash model in a vehicle whose slipstream is weaker (``kappa_scale < 1``, the
low end of ``Disturbances.prop_wash_scale``). The paper's vehicle and controller can fly
the prop-wash reference (``vehicle_prop_wash=False``: the comparison without prop wash
where the paper's model plans no landing), on the emulator, the low-fidelity plant or one
of the diagnostic plants of :mod:`~daimyo_mdao.problems.aero_gap` (``aero``), which also
measures the two models' force difference along a reference. ``benchmarks/prop_wash.py`` prints the
figures and writes ``docs/figures/landing_prop_wash.png``; the tests of
``tests/problems/test_prop_wash_landing.py`` assert them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from daimyo_mdao.components.attitude import euler_to_rotation, rotation_angle
from daimyo_mdao.components.flight.controller import gains_array
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.flight.emulator import Emulator, build_emulator
from daimyo_mdao.components.flight.emulator_types import FlightResult
from daimyo_mdao.components.flight.plant import LFAeroModel
from daimyo_mdao.components.flight.reference_grid import ReferenceGrid
from daimyo_mdao.components.trajectory.missions import MISSIONS, MissionSpec
from daimyo_mdao.problems.aero_gap import PLANTS, diagnostic_aero
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.emulator_check import DesignModels, design_models
from daimyo_mdao.problems.evaluation import emulator_settings
from daimyo_mdao.problems.problem_spec import ProblemSpec

__all__ = ["PLANTS", "LandingFigures", "fly_landing", "hover_landing", "landing_figures",
           "plot_landings"]


def hover_landing(lower: float = 0.2, upper: float = 1.0) -> MissionSpec:
    """Return the landing ending near hover: end speed ``s`` per axis in ``[lower, upper]``.

    The paper's landing ends climbing at 1 to 5 m/s per axis (the pre-problem takes
    5); toward a true hover ``v_x |v|`` vanishes and only the slipstream leaves the
    elevons any authority. A mission option (``problem.replace(missions=...)``).
    """
    base = MISSIONS["landing"]
    mid = 0.5 * (lower + upper)
    free = tuple(dataclasses.replace(f, lower=lower, upper=upper, initial=mid)
                 if f.name == "s_out" else f for f in base.free)
    return dataclasses.replace(base, free=free, v_out=(mid, 0.0, mid),
                               description=base.description + ", ending near hover")


@dataclass(frozen=True)
class LandingFigures:
    """Figures of merit of one deterministic landing (SI, radians).

    Attributes
    ----------
    success : bool
        The flight flew to the end (no crash criterion hit).
    rms_attitude_error_last : float
        RMS of the geodesic attitude error over the last ``window`` seconds [rad].
    rms_attitude_error : float
        RMS attitude error over the whole landing [rad] (the emulator's).
    elevon_limit_time : float
        Time during which an elevon sits on its limit [s].
    final_position_error : float
        Distance to the reference's end point at the end [m].
    end_speed : float
        Flown speed at the end [m/s].
    duration : float
        Length of the landing [s].
    """

    success: bool
    rms_attitude_error_last: float
    rms_attitude_error: float
    elevon_limit_time: float
    final_position_error: float
    end_speed: float
    duration: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary."""
        return dataclasses.asdict(self)


def _mission_index(models: DesignModels, mission: str) -> int:
    names = [r.mission for r in models.references]
    return names.index(mission)


def fly_landing(design: Mapping[str, float], gains: Mapping[str, float],
                prop_wash: bool, problem: ProblemSpec | None = None,
                budget: Budget | None = None, seed: int = 0, kappa_scale: float = 1.0,
                models: DesignModels | None = None, mission: str = "landing",
                vehicle_prop_wash: bool | None = None, aero: str = "hf",
                ) -> tuple[DesignModels, FlightResult]:
    """Fly one design's landing without disturbances, with or without prop wash.

    Parameters
    ----------
    design : mapping
        The 12 design variables (m, deg, -).
    gains : mapping
        The six gains flown.
    prop_wash : bool
        The problem's prop-wash switch (the references, the controller's model and
        the flown vehicle all follow it).
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's); its prop-wash parameters are used.
    budget : Budget, optional
        Aero DoE and trajectory nodes (default: quick).
    seed : int
        Seed of the aero DoE.
    kappa_scale : float
        Multiplier on the flown vehicle's slipstream only (the model keeps the nominal
        ``kappa``): the low-``kappa`` sensitivity.
    models : DesignModels, optional
        The design's blocks from an earlier call with the same switch (skips them).
    mission : str
        The mission flown (default ``landing``).
    vehicle_prop_wash : bool, optional
        Whether the controller's model and the flown vehicle have the slipstream
        (default: ``prop_wash``). ``prop_wash=True, vehicle_prop_wash=False`` flies the
        reference planned with prop wash with the paper's vehicle and controller
        (``kappa = K_muT = 0``, no slipstream): the comparison without prop wash for a
        landing that only the prop-wash model can plan (the hover-end landing). The
        reference's attitude and thrust do not depend on the prop wash (the force
        equation has no elevon term); only its elevons do, and the controller
        recomputes those from its own model.
    aero : {"hf", "lf", "hf-model-force", "hf-model-chord", "hf-stall"}
        The flown plant: ``"hf"`` the reality emulator (AVL's kriging surrogates),
        ``"lf"`` the low-fidelity model itself (no reality gap: what is left is
        elevon authority alone), ``"hf-model-force"`` the reality emulator with the
        low-fidelity model's aerodynamic force in place of AVL's (AVL's moments, trim
        and slipstream kept; :class:`~daimyo_mdao.problems.aero_gap.ModelForceAero`): a
        diagnostic that removes the reality gap of the force alone (``"hf-model-chord"``:
        of its chordwise component alone); ``"hf-stall"`` the
        reality emulator whose chordwise force loses AVL's leading-edge suction beyond
        stall (:class:`~daimyo_mdao.problems.aero_gap.StalledAero`).

    Returns
    -------
    models : DesignModels
        The design's geometry, aero, model and reference.
    result : FlightResult
        The recorded flight (one sample).
    """
    from daimyo_mdao.components.flight.emulator_comp import slipstream_for

    vehicle_prop_wash = prop_wash if vehicle_prop_wash is None else vehicle_prop_wash
    if vehicle_prop_wash and not prop_wash:
        raise ValueError("vehicle_prop_wash=True needs prop_wash=True (the model's kappa)")
    if aero not in PLANTS:
        raise ValueError(f"aero must be one of {', '.join(PLANTS)}, got {aero!r}")
    problem = (ProblemSpec.paper() if problem is None else problem).with_prop_wash(prop_wash)
    problem = problem.with_missions([mission])
    budget = Budget.quick() if budget is None else budget
    if models is None:
        models = design_models(design, budget, seed, problem=problem)
    coefficients = models.coefficients
    hf = aero != "lf"
    if vehicle_prop_wash:
        wash = slipstream_for(coefficients, problem.prop_wash, "hf" if hf else "lf",
                              models.aero.delta_star, models.aero.CL_delta,
                              models.aero.surrogates.S)
    else:
        wash = None
        coefficients = dataclasses.replace(coefficients, kappa=0.0, K_muT=0.0)
    if wash is not None and kappa_scale != 1.0:
        wash = dataclasses.replace(wash, kappa=wash.kappa * kappa_scale,
                                   K_muT=wash.K_muT * kappa_scale)
    airframe = dataclasses.replace(models.airframe, prop_wash=wash)
    em = build_emulator(coefficients, airframe, models.aero.surrogates if hf else None,
                        models.aero if hf else None, Disturbances.none(),
                        emulator_settings(problem))
    if aero not in ("hf", "lf"):
        em = Emulator(diagnostic_aero(aero, em.aero, LFAeroModel(models.coefficients)),
                      em.airframe, em.controller, em.disturbances, em.settings, em.bounds)
    res = em.fly(models.references, gains_array(dict(gains)), 1, seed, record=True,
                 mission_ids=problem.mission_ids)
    return models, res


def landing_figures(models: DesignModels, result: FlightResult, elevon_limit: float,
                    window: float = 1.0, mission: str = "landing") -> LandingFigures:
    """Measure a recorded landing (see :class:`LandingFigures`).

    Parameters
    ----------
    models : DesignModels
        The blocks the flight was flown with (its reference).
    result : FlightResult
        The recorded flight (:func:`fly_landing`).
    elevon_limit : float
        The elevons' limit [rad].
    window : float
        Length of the final stretch of the attitude error [s].
    mission : str
        The mission measured.
    """
    m = _mission_index(models, mission)
    ref = models.references[m]
    t = np.asarray(result.t[m])
    xi = np.asarray(result.xi[m])[0, 0]
    u = np.asarray(result.u[m])[0, 0]
    flown = np.all(np.isfinite(xi), axis=1)
    grid = ReferenceGrid([ref], float(t[1] - t[0]))
    k = min(t.size, grid.rotations.shape[0])
    r_flown = euler_to_rotation(xi[:k, 3], xi[:k, 4], xi[:k, 5])     # (3, 3, k)
    r_ref = np.moveaxis(grid.rotations[:k, :, :, 0], 0, 2)
    ang = rotation_angle(r_ref, r_flown)
    last = (t[:k] >= float(ref.T) - window) & flown[:k]
    dt = float(t[1] - t[0])
    on_limit = np.any(np.abs(u[:, 2:4]) >= elevon_limit * (1.0 - 1e-9), axis=1) & flown
    end = np.flatnonzero(flown)[-1]
    return LandingFigures(
        success=bool(result.success[m, 0, 0]),
        rms_attitude_error_last=float(np.sqrt(np.mean(ang[last] ** 2))),
        rms_attitude_error=float(result.rms_attitude_error[m, 0, 0]),
        elevon_limit_time=float(np.sum(on_limit) * dt),
        final_position_error=float(np.linalg.norm(xi[end, 0:3] - np.asarray(ref.xi)[-1, 0:3])),
        end_speed=float(np.linalg.norm(xi[end, 6:9])),
        duration=float(ref.T))


def plot_landings(runs: Sequence[tuple[str, DesignModels, FlightResult]], path: str | Path,
                  elevon_limit: float, title: str = "", mission: str = "landing") -> Path:
    """Plot landings side by side: pitch, altitude and elevons against the reference.

    Parameters
    ----------
    runs : sequence of (label, DesignModels, FlightResult)
        The flights to compare (same design and mission).
    path : str or Path
        Image file written (folders created).
    elevon_limit : float
        The elevons' limit [rad] (drawn as lines).
    title : str
        Figure title.
    mission : str
        The mission plotted.

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    (ax_th, ax_z), (ax_x, ax_d) = axes
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (label, models, res) in enumerate(runs):
        m = _mission_index(models, mission)
        ref = models.references[m]
        t, xi, u = res.t[m], res.xi[m][0, 0], res.u[m][0, 0]
        col = colours[i % len(colours)]
        tr, xr = np.asarray(ref.t), np.asarray(ref.xi)
        ax_th.plot(tr, np.degrees(xr[:, 5]), "--", color=col, lw=1)
        ax_th.plot(t, np.degrees(xi[:, 5]), color=col, label=label)
        ax_z.plot(tr, xr[:, 2], "--", color=col, lw=1)
        ax_z.plot(t, xi[:, 2], color=col)
        ax_x.plot(tr, xr[:, 0], "--", color=col, lw=1)
        ax_x.plot(t, xi[:, 0], color=col)
        ax_d.plot(t, np.degrees(u[:, 2]), color=col, lw=1)
        ax_d.plot(t, np.degrees(u[:, 3]), ":", color=col, lw=1)
    lim = np.degrees(elevon_limit)
    for s in (-1, 1):
        ax_d.axhline(s * lim, color="k", lw=0.8)
    ax_th.set_ylabel("pitch theta [deg]")
    ax_z.set_ylabel("altitude z [m]")
    ax_x.set_ylabel("x [m]")
    ax_d.set_ylabel("elevons delta1 (solid), delta2 (dotted) [deg]")
    for ax in (ax_x, ax_d):
        ax.set_xlabel("t [s]")
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    ax_th.legend(title="flown (solid), reference (dashed)", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
