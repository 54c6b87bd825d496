"""Why a flight failed: the failure taxonomy of the reality emulator.

Every failed flight of a :class:`~daimyo_mdao.components.flight.emulator_types.FlightResult`
recorded with ``record=True`` is described by one :class:`FlightFailure`: the
mission and sample, the crash criterion and time, and the state at the crash
sample (airspeed, angle of attack and sideslip of the air-relative velocity in
the body frame, the body rates), how long before it the elevons and the
propellers sat on their limits, and whether the aerodynamic state lay inside
the box the HF surrogates were trained in
(:class:`~daimyo_mdao.components.aero.options.StateRanges`;
outside it the kriging models return to their linear trend fitted to AVL).

The crash criteria (:class:`~daimyo_mdao.components.flight.emulator_types.CrashBounds`) are
what a flight test would count as the loss of the vehicle or of the mission:

* **ground strike**: below ``ground_z``, i.e. into the ground, where a mission
  has one (the paper's missions are manoeuvres in their own frames and have
  none: see :class:`~daimyo_mdao.components.flight.emulator_types.CrashBounds`);
* **body rate beyond 20 rad/s** (1150 deg/s): a tumbling vehicle. The missions'
  references stay below 2 rad/s, a commercial autopilot's gyro saturates at
  35 rad/s, and no recovery is possible from such a rate within the missions'
  100 m;
* **attitude departure of 90 deg** from the reference: the wing lifts in a
  direction the mission does not use; an autopilot would switch to recovery;
* **position error beyond 20 m**, a fifth of the missions' extent: the mission
  is not flown (the vehicle is outside any corridor a flight plan would allow);
* **non-finite state**: the simulation itself broke down (never seen so far).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np

from daimyo_mdao.components.constants import PAPER_LIMITS, ActuatorLimits

__all__ = ["FlightFailure", "explain_failures", "failure_counts", "format_failures"]


@dataclass(frozen=True)
class FlightFailure:
    """One failed flight and the state it failed in.

    Attributes
    ----------
    mission : str
        Mission name.
    sample : int
        Monte Carlo sample.
    gain_set : int
        Index of the gain set in the flight batch.
    criterion : str
        Crash criterion (:data:`~daimyo_mdao.components.flight.emulator_types.CRASH_REASONS`).
    time : float
        Crash time [s].
    airspeed : float
        Air-relative speed at the crash sample [m/s].
    alpha, beta : float
        Angle of attack ``atan2(-v_z, v_x)`` and sideslip ``asin(-v_y / |v|)`` of the
        body-frame air velocity [deg].
    rates : tuple of float
        Body rates ``(p, q, r)`` at the crash sample [rad/s].
    elevon_limited : float
        Fraction of the samples in the ``window`` before the crash with an elevon on
        its limit.
    thrust_limited : float
        The same for a propeller at zero or full thrust.
    in_doe_box : bool
        Whether the aerodynamic state at the crash lay inside the surrogates' DoE box.
    outside_box_fraction : float
        Fraction of the flown samples (up to the crash) outside that box.
    """

    mission: str
    sample: int
    gain_set: int
    criterion: str
    time: float
    airspeed: float
    alpha: float
    beta: float
    rates: tuple[float, float, float]
    elevon_limited: float
    thrust_limited: float
    in_doe_box: bool
    outside_box_fraction: float

    def to_dict(self) -> dict[str, Any]:
        """Return the record as plain JSON-ready values."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


def _box_states(v_air: np.ndarray, omega: np.ndarray, b: float, c: float) -> np.ndarray:
    """``alpha beta p_hat q_hat r_hat`` of body air velocities ``(n, 3)`` and rates ``(n, 3)``."""
    speed = np.sqrt(np.sum(v_air * v_air, axis=1))
    safe = np.where(speed > 1e-9, speed, 1.0)
    alpha = np.arctan2(-v_air[:, 2], v_air[:, 0])
    beta = np.arcsin(np.clip(-v_air[:, 1] / safe, -1.0, 1.0))
    return np.column_stack([alpha, beta, omega[:, 0] * b / (2 * safe),
                            omega[:, 1] * c / (2 * safe), omega[:, 2] * b / (2 * safe)])


def explain_failures(result: Any, missions: Sequence[str], b: float, c: float,
                     ranges: Any = None, window: float = 0.5,
                     limits: ActuatorLimits = PAPER_LIMITS) -> list[FlightFailure]:
    """Describe every failed flight of a recorded flight result.

    Parameters
    ----------
    result : FlightResult
        Flights flown with ``record=True``.
    missions : sequence of str
        Mission names in the result's order.
    b, c : float
        Reference span and chord of the surrogates' nondimensional rates [m].
    ranges : StateRanges, optional
        The surrogates' DoE box (default:
        :class:`~daimyo_mdao.components.aero.options.StateRanges`).
    window : float
        Time before the crash over which saturation is measured [s].
    limits : ActuatorLimits
        The vehicle's input limits (what "saturated" means).

    Returns
    -------
    list of FlightFailure
        In mission, sample, gain-set order.
    """
    from daimyo_mdao.components.aero.options import StateRanges
    from daimyo_mdao.components.flight.emulator_types import CRASH_REASONS

    if not result.xi:
        raise ValueError("explain_failures needs flights recorded with record=True")
    ranges = StateRanges() if ranges is None else ranges
    lo = np.array([ranges.alpha[0], ranges.beta[0], ranges.p_hat[0], ranges.q_hat[0],
                   ranges.r_hat[0]])
    hi = np.array([ranges.alpha[1], ranges.beta[1], ranges.p_hat[1], ranges.q_hat[1],
                   ranges.r_hat[1]])
    out: list[FlightFailure] = []
    n_m, n_s, n_g = result.success.shape
    for m in range(n_m):
        t = result.t[m]
        dt = float(t[1] - t[0]) if t.size > 1 else 0.01
        for s in range(n_s):
            for g in range(n_g):
                if result.success[m, s, g]:
                    continue
                xi, u, va = result.xi[m][s, g], result.u[m][s, g], result.v_air[m][s, g]
                flown = np.nonzero(np.all(np.isfinite(xi), axis=1))[0]
                k = int(flown[-1]) if flown.size else 0
                states = _box_states(va[: k + 1], xi[: k + 1, 9:12], b, c)
                inside = np.all((states >= lo) & (states <= hi), axis=1)
                k0 = max(0, k - int(round(window / dt)))
                uu = u[k0: k + 1]
                elev = np.any(np.abs(uu[:, 2:4]) >= limits.elevon - 1e-9, axis=1)
                thr = np.any((uu[:, 0:2] <= limits.thrust_min + 1e-9)
                             | (uu[:, 0:2] >= limits.thrust_max - 1e-9), axis=1)
                speed = float(np.linalg.norm(va[k])) if np.all(np.isfinite(va[k])) else math.nan
                out.append(FlightFailure(
                    mission=str(missions[m]), sample=s, gain_set=g,
                    criterion=CRASH_REASONS[int(result.crash_reason[m, s, g])],
                    time=float(result.crash_time[m, s, g]), airspeed=speed,
                    alpha=math.degrees(float(states[-1, 0])),
                    beta=math.degrees(float(states[-1, 1])),
                    rates=tuple(float(w) for w in xi[k, 9:12]),
                    elevon_limited=float(np.mean(elev)) if elev.size else 0.0,
                    thrust_limited=float(np.mean(thr)) if thr.size else 0.0,
                    in_doe_box=bool(inside[-1]),
                    outside_box_fraction=float(np.mean(~inside)),
                ))
    return out


def failure_counts(failures: Sequence[FlightFailure]) -> dict[str, dict[str, int]]:
    """Count failures by mission and criterion: ``{mission: {criterion: n}}``."""
    counts: dict[str, dict[str, int]] = {}
    for f in failures:
        row = counts.setdefault(f.mission, {})
        row[f.criterion] = row.get(f.criterion, 0) + 1
    return counts


def format_failures(failures: Sequence[FlightFailure]) -> str:
    """Return the failures as a fixed-width text table (one line per failed flight)."""
    head = (f"{'mission':<8} {'smp':>3} {'criterion':<27} {'t [s]':>6} {'V [m/s]':>7} "
            f"{'alpha':>6} {'beta':>6} {'|rate|':>6} {'elev sat':>8} {'thr sat':>7} "
            f"{'DoE box':>7}")
    lines = [head]
    for f in failures:
        rate = max(abs(r) for r in f.rates)
        lines.append(
            f"{f.mission:<8} {f.sample:>3} {f.criterion:<27} {f.time:>6.2f} {f.airspeed:>7.1f} "
            f"{f.alpha:>6.1f} {f.beta:>6.1f} {rate:>6.1f} {f.elevon_limited:>8.0%} "
            f"{f.thrust_limited:>7.0%} {'in' if f.in_doe_box else 'OUT':>7}")
    return "\n".join(lines)
