"""Irreducible stochasticity of the reality emulator, drawn as common random numbers.

The paper leaves the stochasticity ``eps`` of its high-fidelity environment
undefined; :class:`Disturbances` defines it with documented, physically
motivated defaults, and :meth:`DisturbanceSamples.draw` draws one realisation
per (mission, sample) pair from streams that depend only on
``(seed, mission, sample, stream)``: the same seed gives the same disturbances
for every design and every gain candidate (common random numbers), a longer
mission extends the time series without changing their start, and more samples
leave the earlier ones unchanged.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from scipy.signal import lfilter

from daimyo_mdao.errors import BadInputError

__all__ = ["Disturbances", "DisturbanceSamples", "sample_generator"]


@dataclass(frozen=True)
class Disturbances:
    """Irreducible stochasticity eps of the reality emulator (the paper leaves it undefined).

    All entries are standard deviations of zero-mean normal scatter (scale
    factors scatter around 1). The defaults describe a calm-day flight test of
    a 2.4 kg, 1 m span foam flying wing with consumer-grade avionics:

    Parameters
    ----------
    wind : float
        Steady horizontal wind, per global component [m/s]: 1 m/s is a light
        breeze (Beaufort 1-2) at 100 m.
    wind_vertical : float
        Steady vertical wind (thermals, slope lift) [m/s].
    turbulence : float
        Gust velocity per global axis [m/s], first-order Gauss-Markov in time:
        0.5 m/s is light turbulence (MIL-F-8785C low-altitude model,
        sigma = 0.1 W20 with W20 below 15 kt).
    turbulence_time : float
        Correlation time of the gusts [s]; ``L = V tau`` gives 5-14 m at the
        missions' 10-27 m/s, the low-altitude Dryden scale near the ground.
    thrust_scale : float
        Thrust effectiveness per propeller (motor, propeller and battery
        spread, ~3 %).
    aero_force_scale : float
        Multiplier per body axis on the aerodynamic force: the viscous and
        manufacturing effects a vortex-lattice model misses (~5 %).
    aero_moment_scale : float
        Multiplier per body axis on the aerodynamic moment (~5 %).
    elevon_bias : float
        Residual elevon offset per surface after trimming on the ground [rad]
        (0.2 deg: servo centring resolution and linkage play).
    mass_scale : float
        Take-off mass (battery, payload), 2 %.
    inertia_scale : float
        Principal moments of inertia, 5 % each (the tensor is scaled as
        ``D I D`` with ``D = diag(sqrt(s))``).
    cog_offset : tuple of float
        Cog position error along body x, y, z [m] (2, 0.5, 1 mm): balancing
        tolerance of a wing balanced on its marked cog. Moments about the true
        cog gain ``-dr x f``.
    initial_position, initial_attitude, initial_velocity, initial_rate : float
        Error of the state at mission start per component [m, rad, m/s, rad/s]
        (5 cm, 1 deg, 0.1 m/s, 0.02 rad/s): the hand-over from the previous
        manoeuvre.
    prop_wash_scale : float
        Multiplier on the prop wash's ``kappa`` per flight, both sides alike (20 %):
        the immersed span fraction and the wake development behind the disk are
        estimates of momentum theory, each good to 10-15 %. Acts only on a vehicle
        with prop wash, and is drawn from a stream of its own, so every other
        draw is the same with and without it.
    noise_position, noise_attitude, noise_velocity, noise_rate : float
        White measurement noise of the state estimate fed to the controller,
        per component and 100 Hz sample [m, rad, m/s, rad/s] (2 cm, 0.05 deg,
        0.05 m/s, 0.002 rad/s: an RTK-GNSS/INS estimate and a MEMS gyro of
        0.01 deg/s/sqrt(Hz)); the velocity noise also applies to the air-data
        velocity.
    """

    wind: float = 1.0
    wind_vertical: float = 0.2
    turbulence: float = 0.5
    turbulence_time: float = 0.5
    thrust_scale: float = 0.03
    aero_force_scale: float = 0.05
    aero_moment_scale: float = 0.05
    elevon_bias: float = math.radians(0.2)
    mass_scale: float = 0.02
    inertia_scale: float = 0.05
    cog_offset: tuple[float, float, float] = (0.002, 0.0005, 0.001)
    initial_position: float = 0.05
    initial_attitude: float = math.radians(1.0)
    initial_velocity: float = 0.1
    initial_rate: float = 0.02
    noise_position: float = 0.02
    noise_attitude: float = math.radians(0.05)
    noise_velocity: float = 0.05
    noise_rate: float = 0.002
    prop_wash_scale: float = 0.2

    def __post_init__(self):
        """Validate: every entry finite and non-negative, correlation time positive."""
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            vals = val if isinstance(val, tuple) else (val,)
            if f.name == "cog_offset" and len(vals) != 3:
                raise BadInputError("Disturbances.cog_offset must have three entries")
            for v in vals:
                if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                    raise BadInputError(f"Disturbances.{f.name} must be finite and >= 0, got {val}")
        if self.turbulence_time <= 0.0:
            raise BadInputError("Disturbances.turbulence_time must be positive")

    @classmethod
    def none(cls) -> Disturbances:
        """Deterministic emulator (the paper's setting for its trajectory figures)."""
        zeros = {f.name: 0.0 for f in dataclasses.fields(cls)}
        zeros["cog_offset"] = (0.0, 0.0, 0.0)
        zeros["turbulence_time"] = 1.0
        return cls(**zeros)

    @property
    def is_deterministic(self) -> bool:
        """True when every scatter is zero."""
        return all(
            (v == (0.0, 0.0, 0.0)) if isinstance(v, tuple) else v == 0.0
            for f in dataclasses.fields(self) if f.name != "turbulence_time"
            for v in [getattr(self, f.name)]
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary of the entries."""
        return dataclasses.asdict(self)


#: Stream identifiers of the common-random-number draws (order never changes).
_STREAM_STATIC, _STREAM_TURBULENCE, _STREAM_NOISE, _STREAM_PROP_WASH = 0, 1, 2, 3
#: Number of scalars drawn per flight from the static stream.
_N_STATIC = 3 + 2 + 3 + 3 + 2 + 1 + 3 + 3 + 12


def sample_generator(seed: int, *key: int) -> np.random.Generator:
    """Random generator of one common-random-number stream.

    The stream is a pure function of ``(seed, *key)``: the same seed gives the
    same disturbances for every design and every gain candidate, and adding
    samples or missions leaves the earlier ones unchanged.
    """
    return np.random.default_rng(np.random.SeedSequence([int(seed), *map(int, key)]))


@dataclass(frozen=True, eq=False)
class DisturbanceSamples:
    """One realisation of :class:`Disturbances` per (mission, sample) pair.

    Arrays have the pair axis last (``n_pairs = n_missions * n_samples``, pair
    ``m * n_samples + s``); time series are time-major on the 100 Hz grid.
    """

    wind: np.ndarray            #: (3, P) steady wind, global [m/s]
    gust: np.ndarray            #: (K + 2, 3, P) turbulence on the sample grid [m/s]
    thrust_scale: np.ndarray    #: (2, P)
    force_scale: np.ndarray     #: (3, P)
    moment_scale: np.ndarray    #: (3, P)
    elevon_bias: np.ndarray     #: (2, P) [rad]
    mass_scale: np.ndarray      #: (P,)
    inertia_scale: np.ndarray   #: (3, P)
    cog_offset: np.ndarray      #: (3, P) [m]
    initial_error: np.ndarray   #: (12, P): position, rotation vector, velocity, rates
    noise: np.ndarray           #: (K + 2, 12, P): position, rotation vector, velocity, rates
    prop_wash_scale: np.ndarray | None = None  #: (P,) kappa multiplier (None: 1)

    @classmethod
    def draw(
        cls, dist: Disturbances, n_missions: int, n_samples: int, n_steps: int, seed: int,
        dt: float, mission_ids: Sequence[int] | None = None,
    ) -> DisturbanceSamples:
        """Draw the disturbances of ``n_missions x n_samples`` flights.

        Parameters
        ----------
        dist : Disturbances
            Standard deviations.
        n_missions, n_samples : int
            Pairs drawn: every sample of every mission.
        n_steps : int
            Control periods to cover (time series get ``n_steps + 2`` samples).
        seed : int
            Common-random-number seed.
        dt : float
            Control period [s] (for the turbulence filter).
        mission_ids : sequence of int, optional
            Stream key of each mission (default ``0 .. n_missions - 1``); use
            the mission's fixed index so that flying a subset of the missions
            reproduces their samples.

        Returns
        -------
        DisturbanceSamples
        """
        ids = list(range(n_missions)) if mission_ids is None else [int(i) for i in mission_ids]
        n_t = n_steps + 2
        n_pairs = n_missions * n_samples
        static = np.empty((_N_STATIC, n_pairs))
        white_g = np.empty((n_t, 3, n_pairs))
        white_n = np.empty((n_t, 12, n_pairs))
        for im, mid in enumerate(ids):
            for s in range(n_samples):
                j = im * n_samples + s
                static[:, j] = sample_generator(seed, mid, s, _STREAM_STATIC).standard_normal(
                    _N_STATIC)
                # time-major draws: a longer mission extends, never changes, the series
                white_g[:, :, j] = sample_generator(
                    seed, mid, s, _STREAM_TURBULENCE).standard_normal((n_t, 3))
                white_n[:, :, j] = sample_generator(
                    seed, mid, s, _STREAM_NOISE).standard_normal((n_t, 12))
        it = iter(range(_N_STATIC))

        def take(k: int) -> np.ndarray:
            rows = [next(it) for _ in range(k)]
            return static[rows]

        wind = take(3) * np.array([dist.wind, dist.wind, dist.wind_vertical])[:, None]
        thrust = 1.0 + dist.thrust_scale * take(2)
        force = 1.0 + dist.aero_force_scale * take(3)
        moment = 1.0 + dist.aero_moment_scale * take(3)
        bias = dist.elevon_bias * take(2)
        mass = 1.0 + dist.mass_scale * take(1)[0]
        inertia = 1.0 + dist.inertia_scale * take(3)
        cog = np.asarray(dist.cog_offset)[:, None] * take(3)
        init_std = np.repeat([dist.initial_position, dist.initial_attitude,
                              dist.initial_velocity, dist.initial_rate], 3)
        init = init_std[:, None] * take(12)
        # guard against unphysical tails of the scale factors
        thrust, force, moment = (np.clip(a, 0.5, 1.5) for a in (thrust, force, moment))
        mass, inertia = np.clip(mass, 0.5, 1.5), np.clip(inertia, 0.5, 1.5)
        # first-order Gauss-Markov gusts, stationary from t = 0
        a = math.exp(-dt / dist.turbulence_time)
        drive = white_g.copy()
        drive[1:] *= math.sqrt(1.0 - a * a)
        gust = dist.turbulence * lfilter([1.0], [1.0, -a], drive, axis=0)
        noise_std = np.repeat([dist.noise_position, dist.noise_attitude,
                               dist.noise_velocity, dist.noise_rate], 3)
        noise = noise_std[None, :, None] * white_n
        wash = None
        if dist.prop_wash_scale > 0.0:
            xi = np.array([sample_generator(seed, mid, s, _STREAM_PROP_WASH).standard_normal()
                           for mid in ids for s in range(n_samples)])
            wash = np.clip(1.0 + dist.prop_wash_scale * xi, 0.5, 1.5)
        return cls(wind=wind, gust=gust, thrust_scale=thrust, force_scale=force,
                   moment_scale=moment, elevon_bias=bias, mass_scale=mass,
                   inertia_scale=inertia, cog_offset=cog, initial_error=init, noise=noise,
                   prop_wash_scale=wash)


_DRAW_CACHE: dict[tuple, DisturbanceSamples] = {}


def _draw_cached(dist: Disturbances, n_missions: int, n_samples: int, n_steps: int, seed: int,
                 dt: float, mission_ids: tuple[int, ...] | None) -> DisturbanceSamples:
    """:meth:`DisturbanceSamples.draw` with a small cache (tuning flies the same eps often)."""
    key = (dist, n_missions, n_samples, n_steps, seed, dt, mission_ids)
    if key not in _DRAW_CACHE:
        if len(_DRAW_CACHE) >= 4:
            _DRAW_CACHE.pop(next(iter(_DRAW_CACHE)))
        _DRAW_CACHE[key] = DisturbanceSamples.draw(dist, n_missions, n_samples, n_steps, seed,
                                                   dt, mission_ids)
    return _DRAW_CACHE[key]
