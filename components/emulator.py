"""Reality emulator: many closed-loop 6-DOF flights of the tail-sitter at once.

The emulator is the paper's high-fidelity environment F_HF(xi, u | d, eps)
(Sections "Rigid body dynamics", "High-fidelity aerodynamic model" and the
"reality emulating feedback control updating approach", Fig. control_timing):

* **Rigid body** (Eq. rbd): ``m dv/dt = R f_local - m g e_z`` and
  ``I dOmega/dt + Omega x I Omega = tau_local`` with the full inertia tensor
  of the geometry block. Attitude is integrated as a unit quaternion (the
  yaw-roll-pitch angles of the paper's state are singular at ``phi = +-pi/2``,
  which the take-off manoeuvre crosses); states are reported as the paper's
  ``xi = (p, q, v, Omega)`` with the Euler triple chosen on the branch of the
  reference (see :func:`~daimyo_mdao.components.attitude.euler_from_rotation`).
* **Forces** (Eq. AVL): an aerodynamic model object with
  ``force_torque(v_local (n,3), omega_local (n,3), delta (n,2)) ->
  (f_aero_local (n,3), tau_aero_local (n,3))`` gives the aerodynamic force and
  moment about the cog; the emulator adds the thrust ``T1 + T2`` along body x
  and the differential-thrust yaw moment ``lT_y (T2 - T1)``. The low-fidelity
  phi-theory law (:class:`LFAeroModel`) and the kriging surrogates of AVL
  (``aero_avl.AeroSurrogates``, or its fast evaluation
  :class:`~daimyo_mdao.components.aero.kriging_model.KrigingAeroModel`) plug in the
  same way; a model may also offer ``force_torque_rows`` on ``(3, n)`` arrays,
  which the emulator then calls instead. ``v_local`` is the air-relative
  velocity in the body frame.
* **Control timing**: the controller samples the (noisy) state at 100 Hz,
  including the air-relative velocity (an air-data system: the true air
  velocity with the velocity noise). The
  command computed from the sample at ``t_k`` is reached at ``t_{k+1}``: between
  samples the applied input ramps linearly from the previous command to the new
  one (first-order hold with a one-sample delay; what a flight computer whose
  sensing and computing take one period produces). Commands are saturated at
  ``0 <= T_i <= 25 N`` and ``|delta_i| <= 15 deg``.
* **Integration**: classical Runge-Kutta 4 with ``substeps`` steps per control
  period (default 1, i.e. the 10 ms period); the input ramp and the turbulence
  are evaluated at the stage times. Against 4 substeps, 128 HF flights each of
  the baseline and of a stable Sobol design (8 samples, 4 gain sets, all
  missions) change their thrust integral by at most 0.075 % (0.005 % summed
  over the missions, far below the Monte Carlo spread), their state-error
  integral by 0.2 % and their crash set not at all; 2 substeps cost 1.5 times
  as much for 0.004 % (``tests/components/test_emulator.py`` checks the
  default against its half step).
* **Irreducible stochasticity** eps: :class:`Disturbances` (module
  :mod:`~daimyo_mdao.components.disturbances`, re-exported here; wind, turbulence,
  thrust, aerodynamic, mass, inertia and cog scatter, initial-state error,
  sensor noise), drawn with common random numbers: the realisation of sample
  ``s`` of mission ``m`` depends only on ``(seed, m, s)``, never on the design,
  the gains or the mission duration.
* **Crash detection** (:class:`CrashBounds`; the reasons for each bound are in
  :mod:`~daimyo_mdao.components.failures`): a non-finite state, a ground
  strike (below ``ground_z``; none in the paper's missions), an attitude
  departure from the reference (> 90 deg), a body rate beyond 20 rad/s or a
  position error beyond 20 m ends that flight as
  failed; a failed flight rides on as a harmless ghost on the reference (so the
  arrays keep their shape), its integrals reported as NaN and its recorded
  trajectory ending at the crash (NaN after the crash sample).
* **Per-flight integrals**: the thrust integral ``int (T1 + T2) dt`` of the
  applied inputs (exact for the piecewise-linear hold), the squared state
  error and the squared input rate of l_FCP, tracking statistics.

Vectorisation: all flights (missions x samples x gain candidates) advance
together; arrays are laid out component-first ``(k, n_flights)`` so each
component is a contiguous row, and no Python loop runs per flight. Flights are
ordered by mission length so that the flights still airborne at any step are a
prefix of the arrays (finished missions cost nothing).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple, Protocol, Sequence

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.attitude import (
    euler_from_rotation,
    euler_to_quaternion,
    quaternion_from_rotvec,
    quaternion_multiply,
    quaternion_to_rotation,
    rotation_angle,
    rotation_error,
)
from daimyo_mdao.components.constants import DELTA_MAX, RHO, T_MAX, T_MIN, G  # noqa: F401
from daimyo_mdao.components.disturbances import (  # noqa: F401  (re-exported)
    Disturbances,
    DisturbanceSamples,
    _draw_cached,
    sample_generator,
)
from daimyo_mdao.components.references import (  # noqa: F401  (re-exported)
    FlatReference,
    ReferenceGrid,
    ReferenceLike,
    ReferenceSample,
    hermite_reference,
    reference_from_flat_output,
)
from daimyo_mdao.errors import BadInputError

#: Lower and upper input limits, u = (T1, T2, delta1, delta2).
U_LOWER = np.array([T_MIN, T_MIN, -DELTA_MAX, -DELTA_MAX])
U_UPPER = np.array([T_MAX, T_MAX, DELTA_MAX, DELTA_MAX])

#: Crash reason codes in :attr:`FlightResult.crash_reason`.
CRASH_REASONS: dict[int, str] = {
    0: "none",
    1: "non-finite state",
    2: "ground strike",
    3: "attitude departure",
    4: "body rate beyond bound",
    5: "position error beyond bound",
}


# --------------------------------------------------------------------------------------
# Vehicle and aerodynamic models
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Airframe:
    """Mass properties and thrust lever arm of the flown (emulated) vehicle.

    Parameters
    ----------
    m : float
        Mass [kg].
    inertia : ndarray
        3 x 3 inertia tensor about the cog in the body frame [kg m^2].
    lT_y : float
        Propeller distance from the symmetry plane [m]; the left propeller (T1)
        sits at ``y = +lT_y``, the right one (T2) at ``y = -lT_y``.
    """

    m: float
    inertia: np.ndarray
    lT_y: float

    def __post_init__(self):
        """Validate."""
        inertia = np.asarray(self.inertia, dtype=float)
        object.__setattr__(self, "inertia", inertia)
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise BadInputError("Airframe.inertia must be a finite 3 x 3 matrix")
        if not np.allclose(inertia, inertia.T):
            raise BadInputError("Airframe.inertia must be symmetric")
        if np.any(np.linalg.eigvalsh(inertia) <= 0.0):
            raise BadInputError("Airframe.inertia must be positive definite")
        if not (math.isfinite(self.m) and self.m > 0.0):
            raise BadInputError(f"Airframe.m must be positive, got {self.m}")
        if not (math.isfinite(self.lT_y) and self.lT_y > 0.0):
            raise BadInputError(f"Airframe.lT_y must be positive, got {self.lT_y}")

    @classmethod
    def from_geometry(cls, geo: Mapping[str, Any]) -> Airframe:
        """Build from the output of :func:`~daimyo_mdao.components.geometry.geometry_and_mass`."""
        if "inertia" in geo:
            inertia = np.asarray(geo["inertia"], dtype=float)
        else:
            inertia = np.array([
                [geo["I_xx"], geo.get("I_xy", 0.0), geo.get("I_xz", 0.0)],
                [geo.get("I_xy", 0.0), geo["I_yy"], geo.get("I_yz", 0.0)],
                [geo.get("I_xz", 0.0), geo.get("I_yz", 0.0), geo["I_zz"]],
            ])
        return cls(m=float(geo["m"]), inertia=inertia, lT_y=float(geo["lT_y"]))

    @classmethod
    def from_lf(cls, c: Any) -> Airframe:
        """Build from low-fidelity coefficients (diagonal inertia)."""
        return cls(m=float(c.m), inertia=np.diag([c.I_xx, c.I_yy, c.I_zz]), lT_y=float(c.lT_y))


class AeroModel(Protocol):
    """Interface of an aerodynamic model the emulator can fly with."""

    def force_torque(
        self, v_local: np.ndarray, omega_local: np.ndarray, delta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Aerodynamic force and moment about the cog, body frame, thrust excluded.

        Parameters
        ----------
        v_local : ndarray
            ``(n, 3)`` air-relative velocity in the body frame [m/s].
        omega_local : ndarray
            ``(n, 3)`` body rates [rad/s].
        delta : ndarray
            ``(n, 2)`` elevon deflections (delta1 right, delta2 left) [rad].

        Returns
        -------
        tuple of ndarray
            ``(f_aero_local (n, 3) [N], tau_aero_local (n, 3) [N m])``.
        """
        ...


class LFAeroModel:
    """The paper's low-fidelity phi-theory aerodynamics (Eq. forces), thrust excluded.

    ``f = (-K_D vx |v|, 0, -K_L vz |v|)``,
    ``tau = (K_phi vx |v| (d2 - d1), K_theta vx |v| (d1 + d2), K_psi vx |v| (d2 - d1))``
    with ``v`` the air-relative body-frame velocity. It is the aerodynamic part
    of :func:`~daimyo_mdao.components.flatness.lf_force_torque` (a test checks
    the two agree), written on body-frame inputs so that it plugs into the
    emulator like the high-fidelity surrogates.

    Parameters
    ----------
    coefficients : LFCoefficients
        Any object with attributes ``K_L K_D K_phi K_theta K_psi``.
    """

    def __init__(self, coefficients: Any):
        self.coefficients = coefficients
        self._k = tuple(float(getattr(coefficients, n))
                        for n in ("K_L", "K_D", "K_phi", "K_theta", "K_psi"))

    def force_torque(
        self, v_local: np.ndarray, omega_local: np.ndarray, delta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Aerodynamic force and moment (see :class:`AeroModel`)."""
        k_l, k_d, k_phi, k_theta, k_psi = self._k
        vx, vz = v_local[:, 0], v_local[:, 2]
        speed = np.sqrt(np.sum(v_local * v_local, axis=1))
        vxs = vx * speed
        d1, d2 = delta[:, 0], delta[:, 1]
        diff = d2 - d1
        zero = np.zeros_like(vx)
        f = np.stack([-k_d * vxs, zero, -k_l * vz * speed], axis=1)
        tau = np.stack([k_phi * vxs * diff, k_theta * vxs * (d1 + d2), k_psi * vxs * diff], axis=1)
        return f, tau

    def force_torque_rows(
        self, v_local: np.ndarray, omega_local: np.ndarray, delta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Compute :meth:`force_torque` in component-first layout ``(3, n)``, ``(2, n)``.

        The emulator uses this fast path when an aerodynamic model offers it.
        """
        k_l, k_d, k_phi, k_theta, k_psi = self._k
        vx, vy, vz = v_local[0], v_local[1], v_local[2]
        speed = np.sqrt(vx * vx + vy * vy + vz * vz)
        vxs = vx * speed
        d1, d2 = delta[0], delta[1]
        diff = d2 - d1
        f = np.empty((3, vx.size))
        tau = np.empty((3, vx.size))
        f[0] = -k_d * vxs
        f[1] = 0.0
        f[2] = -k_l * vz * speed
        tau[0] = k_phi * vxs * diff
        tau[1] = k_theta * vxs * (d1 + d2)
        tau[2] = k_psi * vxs * diff
        return f, tau


@dataclass(frozen=True)
class CrashBounds:
    """Limits beyond which an emulated flight counts as crashed.

    Parameters
    ----------
    ground_z : float
        Ground strike below this altitude [m]; ``-inf`` (default): no ground. The
        paper's four missions are manoeuvres in their own frames whose ``z = 0`` is
        not the ground: the take-off ends in level flight at 27 m/s at ``z = 0``,
        the landing starts there in level flight and climbs 18 m to the hover
        point, so a ground at ``z = 0`` would call a few decimetres of sink in
        level flight a crash (it did: landing flights failed 0.6 s after their
        start, 1 m below the start altitude). Set it for missions flown over a
        known ground; the position error bound catches a dive in the others.
    max_attitude_error : float
        Departure: geodesic angle between flown and reference attitude [rad]
        (90 deg: the wing no longer produces lift in the intended direction).
    max_rate : float
        Largest body-rate component [rad/s] (20 rad/s; the references stay
        below 2 rad/s, a tumbling vehicle exceeds it within a fraction of a second).
    max_position_error : float
        Distance from the reference position [m] (20 m: a fifth of the
        missions' 100 m extent; further away the mission is not flown). The
        low-fidelity references glide with zero thrust in parts of the
        landing, where a vehicle with less drag than the model cannot brake:
        it overshoots along the track by several metres without being in any
        danger, which a tighter bound would count as a crash.
    """

    ground_z: float = -math.inf
    max_attitude_error: float = math.radians(90.0)
    max_rate: float = 20.0
    max_position_error: float = 20.0


@dataclass(frozen=True)
class EmulatorSettings:
    """Numerical settings of the emulator.

    Parameters
    ----------
    control_rate : float
        Controller sampling rate [Hz] (the paper's 100 Hz).
    substeps : int
        Runge-Kutta 4 steps per control period (1: accurate to < 0.1 % in the
        thrust integral, see the module notes).
    hold : str
        ``"foh"``: one-sample delay and first-order hold (the paper's);
        ``"zoh"``: the command is applied at once and held (ideal, for studies).
    integrator : str
        ``"rk4"``: the vectorised fixed-step Runge-Kutta 4 (default);
        ``"scipy"``: ``scipy.integrate.solve_ivp`` (adaptive RK45, ``rtol``)
        flight by flight and period by period -- a reference for accuracy
        checks and the baseline of ``benchmarks/emulator.py``, not for use.
    rtol : float
        Relative tolerance of the ``"scipy"`` integrator (absolute: ``rtol``
        times 1e-3).
    """

    control_rate: float = 100.0
    substeps: int = 1
    hold: str = "foh"
    integrator: str = "rk4"
    rtol: float = 1e-8

    def __post_init__(self):
        """Validate."""
        if not (self.control_rate > 0.0 and math.isfinite(self.control_rate)):
            raise BadInputError("EmulatorSettings.control_rate must be positive")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise BadInputError("EmulatorSettings.substeps must be a positive integer")
        if self.hold not in ("foh", "zoh"):
            raise BadInputError("EmulatorSettings.hold must be 'foh' or 'zoh'")
        if self.integrator not in ("rk4", "scipy"):
            raise BadInputError("EmulatorSettings.integrator must be 'rk4' or 'scipy'")

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate


# --------------------------------------------------------------------------------------
# Measurements
# --------------------------------------------------------------------------------------
class Measurement(NamedTuple):
    """State estimate handed to the controller, component-first ``(k, n)``."""

    p: np.ndarray      #: (3, n) position
    R: np.ndarray      #: (3, 3, n) attitude (local to global)
    v: np.ndarray      #: (3, n) global (ground) velocity
    omega: np.ndarray  #: (3, n) body rates
    v_air: np.ndarray  #: (3, n) air-relative velocity in the global frame (air data)


# --------------------------------------------------------------------------------------
# Controllers and results
# --------------------------------------------------------------------------------------
class Controller(Protocol):
    """Interface of a feedback law flown by the emulator (see ``controller.py``)."""

    def reset(self, gains: np.ndarray, ref: ReferenceSample) -> dict[str, np.ndarray]:
        """Return the controller state of ``n`` flights (arrays with the flight axis last)."""
        ...

    def command(self, meas: Measurement, ref: ReferenceSample, ref_next: ReferenceSample,
                gains: np.ndarray, state: dict[str, np.ndarray]) -> np.ndarray:
        """Return the saturated command ``(4, n)``; update ``state`` in place."""
        ...


class OpenLoopController:
    """Plays back the reference inputs (no feedback); for tests and as a baseline."""

    def reset(self, gains: np.ndarray, ref: ReferenceSample) -> dict[str, np.ndarray]:
        """No state."""
        return {}

    def command(self, meas, ref, ref_next, gains, state) -> np.ndarray:
        """Return the reference input at the next sample (reached there by the hold)."""
        return ref_next.u.copy()


@dataclass(frozen=True, eq=False)
class FlightResult:
    """Outcome of a batch of emulated flights, arrays shaped ``(missions, samples, gains)``.

    Integrals of failed flights are NaN.

    Attributes
    ----------
    success : ndarray of bool
    crash_reason : ndarray of int
        Codes of :data:`CRASH_REASONS` (0 = flew).
    crash_time : ndarray
        Time of the crash [s] (NaN if none).
    thrust_integral : ndarray
        ``int_0^T (T1 + T2) dt`` of the applied inputs [N s] (l_CDP, Eq. l_CDP).
    state_error_integral : ndarray
        ``int_0^T |xi* - xi|^2 dt`` with the attitude part the rotation vector of
        ``R*^T R`` (branch-free); trapezoid on the 100 Hz samples.
    input_rate_integral : ndarray
        ``int_0^T |du/dt|^2 dt`` of the applied (piecewise linear) inputs.
    rms_position_error, max_position_error : ndarray
        Over the samples ``t_k <= T`` [m].
    rms_attitude_error, max_attitude_error : ndarray
        Geodesic angle between flown and reference attitude [rad].
    final_position_error : ndarray
        At ``t = T`` (last sample) [m].
    t : list of ndarray
        Per mission, sample times ``(K_m + 1,)`` (only with ``record=True``).
    xi, u : list of ndarray
        Per mission, flown states ``(S, G, K_m + 1, 12)`` (Euler angles on the
        reference's branch) and applied inputs ``(S, G, K_m + 1, 4)`` (only with
        ``record=True``); a crashed flight's rows after its crash sample are NaN.
    v_air : list of ndarray
        Per mission, the air-relative velocity in the body frame ``(S, G, K_m + 1, 3)``
        (wind and gusts included; only with ``record=True``).
    n_flight_steps : int
        Control periods simulated (flights x steps), for speed figures.
    """

    success: np.ndarray
    crash_reason: np.ndarray
    crash_time: np.ndarray
    thrust_integral: np.ndarray
    state_error_integral: np.ndarray
    input_rate_integral: np.ndarray
    rms_position_error: np.ndarray
    max_position_error: np.ndarray
    rms_attitude_error: np.ndarray
    max_attitude_error: np.ndarray
    final_position_error: np.ndarray
    n_flight_steps: int = 0
    t: list = field(default_factory=list)
    xi: list = field(default_factory=list)
    u: list = field(default_factory=list)
    v_air: list = field(default_factory=list)

    @property
    def all_success(self) -> bool:
        """True when every flight flew."""
        return bool(np.all(self.success))

    def crash_summary(self) -> str:
        """One line naming the failed flights' reasons (empty if none)."""
        bad = ~self.success
        if not np.any(bad):
            return ""
        reasons, counts = np.unique(self.crash_reason[bad], return_counts=True)
        parts = [f"{c} x {CRASH_REASONS[int(r)]}" for r, c in zip(reasons, counts)]
        return f"{int(bad.sum())} of {bad.size} flights failed: " + ", ".join(parts)


# --------------------------------------------------------------------------------------
# The emulator
# --------------------------------------------------------------------------------------
class _Plant:
    """Per-flight plant parameters in component-first layout (internal)."""

    def __init__(self, airframe: Airframe, ds: DisturbanceSamples, pair: np.ndarray):
        n = pair.size
        self.mass = airframe.m * ds.mass_scale[pair]
        s = np.sqrt(ds.inertia_scale[:, pair])                     # (3, n)
        inertia = airframe.inertia[:, :, None] * s[:, None, :] * s[None, :, :]  # (3, 3, n)
        self.inertia = inertia
        self.inertia_inv = np.moveaxis(np.linalg.inv(np.moveaxis(inertia, 2, 0)), 0, 2)
        off = inertia[[0, 0, 1], [1, 2, 2]]
        self.diagonal = bool(np.all(off == 0.0))
        self.inertia_diag = np.ascontiguousarray(inertia[[0, 1, 2], [0, 1, 2]])
        self.inertia_diag_inv = 1.0 / self.inertia_diag
        self.inv_mass = 1.0 / self.mass
        self.lT_y = float(airframe.lT_y)
        self.thrust_scale = ds.thrust_scale[:, pair]
        self.force_scale = ds.force_scale[:, pair]
        self.moment_scale = ds.moment_scale[:, pair]
        self.elevon_bias = ds.elevon_bias[:, pair]
        self.cog = ds.cog_offset[:, pair]
        self.wind = ds.wind[:, pair]
        self.has_cog = bool(np.any(self.cog != 0.0))
        self.n = n

    def view(self, n: int) -> _Plant:
        """Parameters of the first n flights (views)."""
        return self.select(slice(0, n))

    def select(self, idx: slice | np.ndarray) -> _Plant:
        """Parameters of some flights (``idx`` indexes the flight axis)."""
        new = object.__new__(_Plant)
        for k, v in self.__dict__.items():
            setattr(new, k, v[..., idx] if isinstance(v, np.ndarray) else v)
        new.n = new.mass.size
        return new


def _derivative(x: np.ndarray, u: np.ndarray, gust: np.ndarray, aero: AeroModel,
                P: _Plant) -> np.ndarray:
    """Time derivative of the internal state ``(13, n)``: p, quaternion, v, Omega.

    Written row by row (each row a contiguous ``(n,)`` array) to keep the number
    of numpy calls and temporaries small; this function is most of the run time.
    """
    q0, q1, q2, q3 = x[3], x[4], x[5], x[6]
    # rotation matrix (local -> global) of the unit quaternion
    xx, yy, zz = q1 * q1, q2 * q2, q3 * q3
    xy, xz, yz = q1 * q2, q1 * q3, q2 * q3
    wx, wy, wz = q0 * q1, q0 * q2, q0 * q3
    r00 = 1.0 - 2.0 * (yy + zz)
    r01 = 2.0 * (xy - wz)
    r02 = 2.0 * (xz + wy)
    r10 = 2.0 * (xy + wz)
    r11 = 1.0 - 2.0 * (xx + zz)
    r12 = 2.0 * (yz - wx)
    r20 = 2.0 * (xz - wy)
    r21 = 2.0 * (yz + wx)
    r22 = 1.0 - 2.0 * (xx + yy)
    w0, w1, w2 = x[10], x[11], x[12]
    va = x[7:10] - P.wind - gust
    a0, a1, a2 = va[0], va[1], va[2]
    v_loc = np.empty((3, x.shape[1]))
    v_loc[0] = r00 * a0 + r10 * a1 + r20 * a2
    v_loc[1] = r01 * a0 + r11 * a1 + r21 * a2
    v_loc[2] = r02 * a0 + r12 * a1 + r22 * a2
    delta = u[2:4] + P.elevon_bias
    rows = getattr(aero, "force_torque_rows", None)
    if rows is not None:
        f, tau = rows(v_loc, x[10:13], delta)
    else:
        f_a, t_a = aero.force_torque(v_loc.T, x[10:13].T, delta.T)
        f, tau = np.array(f_a.T), np.array(t_a.T)
    f *= P.force_scale
    tau *= P.moment_scale
    t1 = u[0] * P.thrust_scale[0]
    t2 = u[1] * P.thrust_scale[1]
    f[0] += t1 + t2
    tau[2] += P.lT_y * (t2 - t1)
    f0, f1, f2 = f[0], f[1], f[2]
    if P.has_cog:
        c0, c1, c2 = P.cog[0], P.cog[1], P.cog[2]
        tau[0] -= c1 * f2 - c2 * f1
        tau[1] -= c2 * f0 - c0 * f2
        tau[2] -= c0 * f1 - c1 * f0
    out = np.empty_like(x)
    out[0:3] = x[7:10]
    inv_m = P.inv_mass
    out[7] = (r00 * f0 + r01 * f1 + r02 * f2) * inv_m
    out[8] = (r10 * f0 + r11 * f1 + r12 * f2) * inv_m
    out[9] = (r20 * f0 + r21 * f1 + r22 * f2) * inv_m - G
    if P.diagonal:
        jx, jy, jz = P.inertia_diag
        hx, hy, hz = jx * w0, jy * w1, jz * w2
        out[10] = (tau[0] - (w1 * hz - w2 * hy)) * P.inertia_diag_inv[0]
        out[11] = (tau[1] - (w2 * hx - w0 * hz)) * P.inertia_diag_inv[1]
        out[12] = (tau[2] - (w0 * hy - w1 * hx)) * P.inertia_diag_inv[2]
    else:
        J = P.inertia
        hx = J[0, 0] * w0 + J[0, 1] * w1 + J[0, 2] * w2
        hy = J[1, 0] * w0 + J[1, 1] * w1 + J[1, 2] * w2
        hz = J[2, 0] * w0 + J[2, 1] * w1 + J[2, 2] * w2
        b0 = tau[0] - (w1 * hz - w2 * hy)
        b1 = tau[1] - (w2 * hx - w0 * hz)
        b2 = tau[2] - (w0 * hy - w1 * hx)
        Ji = P.inertia_inv
        out[10] = Ji[0, 0] * b0 + Ji[0, 1] * b1 + Ji[0, 2] * b2
        out[11] = Ji[1, 0] * b0 + Ji[1, 1] * b1 + Ji[1, 2] * b2
        out[12] = Ji[2, 0] * b0 + Ji[2, 1] * b1 + Ji[2, 2] * b2
    out[3] = -0.5 * (q1 * w0 + q2 * w1 + q3 * w2)
    out[4] = 0.5 * (q0 * w0 + q2 * w2 - q3 * w1)
    out[5] = 0.5 * (q0 * w1 - q1 * w2 + q3 * w0)
    out[6] = 0.5 * (q0 * w2 + q1 * w1 - q2 * w0)
    return out


def _state_from_xi(xi: np.ndarray) -> np.ndarray:
    """Convert paper states (12, n) to the internal state (13, n)."""
    return np.concatenate([xi[0:3], euler_to_quaternion(xi[3], xi[4], xi[5]), xi[6:12]], axis=0)


class Emulator:
    """Vectorised closed-loop reality emulator.

    Parameters
    ----------
    aero : AeroModel
        Aerodynamic model (:class:`LFAeroModel` or the HF surrogates' adapter).
    airframe : Airframe
        Flown vehicle's nominal mass properties.
    controller : Controller
        Feedback law (``controller.CascadedController``).
    disturbances : Disturbances
        Stochasticity (default: :class:`Disturbances` defaults).
    settings : EmulatorSettings
        Control rate, integration substeps, hold.
    bounds : CrashBounds
        Crash detection limits.
    """

    def __init__(self, aero: AeroModel, airframe: Airframe, controller: Controller,
                 disturbances: Disturbances | None = None,
                 settings: EmulatorSettings | None = None, bounds: CrashBounds | None = None):
        self.aero = aero
        self.airframe = airframe
        self.controller = controller
        self.disturbances = Disturbances() if disturbances is None else disturbances
        self.settings = EmulatorSettings() if settings is None else settings
        self.bounds = CrashBounds() if bounds is None else bounds

    def fly(self, references: Sequence[ReferenceLike], gains: np.ndarray, n_samples: int = 1,
            seed: int = 0, record: bool = False,
            mission_ids: Sequence[int] | None = None) -> FlightResult:
        """Fly every mission with every disturbance sample and every gain set.

        Parameters
        ----------
        references : sequence of ReferenceLike
            One reference per mission (M).
        gains : ndarray
            ``(6,)`` or ``(G, 6)`` gain sets ``kq_p kq_d kq_i kp_p kp_d kp_i``.
        n_samples : int
            Monte Carlo samples S per mission (1 for the deterministic case).
        seed : int
            Common-random-number seed of the disturbances.
        record : bool
            Keep the flown trajectories (memory ``M S G K 16`` floats).
        mission_ids : sequence of int, optional
            Stream key of each mission (see :meth:`DisturbanceSamples.draw`).

        Returns
        -------
        FlightResult
        """
        gains = np.atleast_2d(np.asarray(gains, dtype=float))
        if gains.ndim != 2 or gains.shape[1] != 6 or not np.all(np.isfinite(gains)):
            raise BadInputError("gains must be finite with shape (6,) or (G, 6)")
        n_samples = int(n_samples)
        if n_samples < 1:
            raise BadInputError("n_samples must be at least 1")
        dt = self.settings.dt
        grid = ReferenceGrid(references, dt)
        n_m, n_s, n_g = grid.n_missions, n_samples, gains.shape[0]
        k_max = int(grid.n_steps.max())
        ds = _draw_cached(self.disturbances, n_m, n_s, k_max, int(seed), dt,
                          None if mission_ids is None else tuple(int(i) for i in mission_ids))

        # flights ordered by mission length (longest first) -> active flights are a prefix
        mission_order = np.argsort(-grid.n_steps, kind="stable")
        m_idx, s_idx, g_idx = np.meshgrid(mission_order, np.arange(n_s), np.arange(n_g),
                                          indexing="ij")
        mission, sample, gain_id = m_idx.ravel(), s_idx.ravel(), g_idx.ravel()
        pair = mission * n_s + sample
        steps = grid.n_steps[mission]                      # periods per flight
        n_active = np.array([(steps > k).sum() for k in range(k_max + 1)])
        n_alive_k = np.array([(steps >= k).sum() for k in range(k_max + 1)])
        K = np.ascontiguousarray(gains[gain_id].T)          # (6, n)

        plant = _Plant(self.airframe, ds, pair)
        with np.errstate(all="ignore"):
            out = self._run(grid, ds, plant, mission, pair, steps, n_active, n_alive_k, K,
                            record)
        # back to (M, S, G) in the caller's mission order
        order = np.lexsort((gain_id, sample, mission))

        def shape(a: np.ndarray) -> np.ndarray:
            return a[order].reshape(n_m, n_s, n_g)

        success = shape(out["alive"])
        res = {k: shape(out[k]) for k in (
            "crash_reason", "crash_time", "thrust_integral", "state_error_integral",
            "input_rate_integral", "rms_position_error", "max_position_error",
            "rms_attitude_error", "max_attitude_error", "final_position_error")}
        for k in ("thrust_integral", "state_error_integral", "input_rate_integral",
                  "rms_position_error", "max_position_error", "rms_attitude_error",
                  "max_attitude_error", "final_position_error"):
            res[k] = np.where(success, res[k], np.nan)
        t_list, xi_list, u_list, va_list = [], [], [], []
        if record:
            xi_all, u_all, va_all = out["xi"][order], out["u"][order], out["v_air"][order]
            for m in range(n_m):
                km = int(grid.n_steps[m])
                sel = slice(m * n_s * n_g, (m + 1) * n_s * n_g)
                t_list.append(np.minimum(np.arange(km + 1) * dt, grid.durations[m]))
                xi_list.append(xi_all[sel, : km + 1].reshape(n_s, n_g, km + 1, 12))
                u_list.append(u_all[sel, : km + 1].reshape(n_s, n_g, km + 1, 4))
                va_list.append(va_all[sel, : km + 1].reshape(n_s, n_g, km + 1, 3))
        return FlightResult(success=success, **res, n_flight_steps=int(steps.sum()),
                            t=t_list, xi=xi_list, u=u_list, v_air=va_list)

    # ----------------------------------------------------------------------------------
    def _solve_ivp_period(self, x: np.ndarray, u0: np.ndarray, du: np.ndarray, g0: np.ndarray,
                          dg: np.ndarray, length: np.ndarray, P: _Plant) -> np.ndarray:
        """Integrate one control period flight by flight with ``solve_ivp`` (reference path)."""
        from scipy.integrate import solve_ivp

        dt = self.settings.dt
        out = np.empty_like(x)
        rtol = self.settings.rtol
        for j in range(x.shape[1]):
            pj = P.select(slice(j, j + 1))
            uj, duj, gj, dgj = u0[:, j:j + 1], du[:, j:j + 1], g0[:, j:j + 1], dg[:, j:j + 1]

            def fun(t, y, pj=pj, uj=uj, duj=duj, gj=gj, dgj=dgj):
                s = t / dt
                return _derivative(y[:, None], uj + s * duj, gj + s * dgj, self.aero, pj)[:, 0]

            sol = solve_ivp(fun, (0.0, float(length[j])), x[:, j], method="RK45", rtol=rtol,
                            atol=rtol * 1e-3)
            y = sol.y[:, -1]
            y[3:7] /= np.linalg.norm(y[3:7])
            out[:, j] = y
        return out

    # ----------------------------------------------------------------------------------
    def _run(self, grid: ReferenceGrid, ds: DisturbanceSamples, plant: _Plant,
             mission: np.ndarray, pair: np.ndarray, steps: np.ndarray, n_active: np.ndarray,
             n_alive_k: np.ndarray, K: np.ndarray, record: bool) -> dict[str, np.ndarray]:
        dt = grid.dt
        n = mission.size
        k_max = int(steps.max())
        bounds = self.bounds
        sub = int(self.settings.substeps)
        foh = self.settings.hold == "foh"
        aero = self.aero
        ctrl = self.controller

        # initial state: reference plus initial error (rotation-vector perturbation)
        ref0 = grid.sample(0, mission)
        xi0 = np.concatenate([ref0.p, ref0.q, ref0.v, ref0.omega], axis=0)
        x = _state_from_xi(xi0)
        e0 = ds.initial_error[:, pair]
        x[0:3] += e0[0:3]
        x[3:7] = quaternion_multiply(x[3:7], quaternion_from_rotvec(e0[3:6]))
        x[7:10] += e0[6:9]
        x[10:13] += e0[9:12]
        cstate = ctrl.reset(K, ref0)
        # input applied at t_0: the controller's initial actuator state, else the reference's
        u0 = cstate.get("u_applied", ref0.u)
        u_prev = np.clip(np.array(u0, dtype=float), U_LOWER[:, None], U_UPPER[:, None])

        alive = np.ones(n, dtype=bool)
        reason = np.zeros(n, dtype=int)
        crash_t = np.full(n, np.nan)
        thrust = np.zeros(n)
        serr = np.zeros(n)
        urate = np.zeros(n)
        pos2 = np.zeros(n)
        att2 = np.zeros(n)
        pos_max = np.zeros(n)
        att_max = np.zeros(n)
        pos_final = np.zeros(n)
        e2_prev = np.zeros(n)
        weights = np.stack([grid.interval_weight(k) for k in range(k_max + 1)])[:, mission]
        if record:
            rec_xi = np.full((k_max + 1, 12, n), np.nan)
            rec_u = np.full((k_max + 1, 4, n), np.nan)
            rec_va = np.full((k_max + 1, 3, n), np.nan)

        for k in range(k_max + 1):
            na = int(n_alive_k[k])          # flights whose sample k is inside the mission
            xs = x[:, :na]
            ref = grid.sample(k, mission[:na])
            R = quaternion_to_rotation(xs[3:7])
            # ---- errors, crash detection at sample k (true state) ----
            dp = xs[0:3] - ref.p
            pe2 = np.sum(dp * dp, axis=0)
            ang = rotation_angle(ref.R, R)
            erot = rotation_error(ref.R, R)
            # rotation vector of R*^T R: angle * axis, axis = erot / sin(angle)
            scale = np.where(ang > 1e-9, ang / np.maximum(np.sin(ang), 1e-12), 1.0)
            rv2 = np.sum(erot * erot, axis=0) * scale * scale
            dv = xs[7:10] - ref.v
            dw = xs[10:13] - ref.omega
            e2 = pe2 + rv2 + np.sum(dv * dv, axis=0) + np.sum(dw * dw, axis=0)
            finite = np.all(np.isfinite(xs), axis=0)
            bad = np.zeros(na, dtype=int)
            bad = np.where(np.sqrt(pe2) > bounds.max_position_error, 5, bad)
            bad = np.where(np.max(np.abs(xs[10:13]), axis=0) > bounds.max_rate, 4, bad)
            bad = np.where(ang > bounds.max_attitude_error, 3, bad)
            bad = np.where(xs[2] < bounds.ground_z, 2, bad)
            bad = np.where(finite, bad, 1)
            new_fail = (bad > 0) & alive[:na]
            if record:
                # the record ends at the crash: the crash sample holds the true state,
                # later samples of a crashed flight are NaN (never the ghost below)
                near = ref.q
                xi_k = np.concatenate([xs[0:3], euler_from_rotation(R, near), xs[7:13]], axis=0)
                gone = ~alive[:na]
                xi_k[:, gone] = np.nan
                rec_xi[k, :, :na] = xi_k
                u_k = u_prev[:, :na].copy()
                u_k[:, gone] = np.nan
                rec_u[k, :, :na] = u_k
                va = xs[7:10] - plant.wind[:, :na] - ds.gust[k][:, pair[:na]]
                va_loc = np.einsum("ijn,in->jn", R, va)          # R^T v_air: body frame
                va_loc[:, gone] = np.nan
                rec_va[k, :, :na] = va_loc
            if np.any(new_fail):
                idx = np.nonzero(new_fail)[0]
                alive[idx] = False
                reason[idx] = bad[idx]
                crash_t[idx] = k * dt
            if np.any(~alive[:na]):
                # failed flights become harmless ghosts riding on the reference
                dead = np.nonzero(~alive[:na])[0]
                xr = np.concatenate([ref.p, ref.q, ref.v, ref.omega], axis=0)[:, dead]
                x[:, dead] = _state_from_xi(xr)
                R[:, :, dead] = ref.R[:, :, dead]
                pe2[dead] = 0.0
                ang[dead] = 0.0
                e2[dead] = 0.0
            # sample statistics (samples 0..K_m)
            pos2[:na] += pe2
            att2[:na] += ang * ang
            np.maximum(pos_max[:na], np.sqrt(pe2), out=pos_max[:na])
            np.maximum(att_max[:na], ang, out=att_max[:na])
            last = steps[:na] == k
            pos_final[:na][last] = np.sqrt(pe2[last])
            if k > 0:
                wprev = weights[k - 1, :na]
                serr[:na] += 0.5 * dt * wprev * (e2_prev[:na] + e2)
            e2_prev[:na] = e2
            nk = int(n_active[k])          # flights that still fly period k
            if nk == 0:
                break

            # ---- controller at t_k on the measured state ----
            xs = x[:, :nk]
            pr = pair[:nk]
            noise = ds.noise[k][:, pr]
            Rm = R[:, :, :nk] if not np.any(noise[3:6]) else quaternion_to_rotation(
                quaternion_multiply(xs[3:7], quaternion_from_rotvec(noise[3:6])))
            v_m = xs[7:10] + noise[6:9]
            meas = Measurement(p=xs[0:3] + noise[0:3], R=Rm, v=v_m, omega=xs[10:13] + noise[9:12],
                               v_air=v_m - plant.wind[:, :nk] - ds.gust[k][:, pr])
            refk = ref if nk == na else grid.sample(k, mission[:nk])
            ref_next = grid.sample(k + 1, mission[:nk])
            cs = {key: val[..., :nk] for key, val in cstate.items()}
            u_new = ctrl.command(meas, refk, ref_next, K[:, :nk], cs)
            u_new = np.clip(np.nan_to_num(u_new, nan=0.0), U_LOWER[:, None], U_UPPER[:, None])
            u0 = u_prev[:, :nk]
            if not foh:
                u0 = u_new
            du = u_new - u0

            # ---- integrals over period k (partial last period weighted) ----
            wk = weights[k, :nk]
            tsum0 = u0[0] + u0[1]
            tsum_end = tsum0 + wk * (du[0] + du[1])
            thrust[:nk] += 0.5 * dt * wk * (tsum0 + tsum_end)
            urate[:nk] += wk * np.sum(du * du, axis=0) / dt

            # ---- integrate the period with RK4 substeps (the last one ends at T) ----
            P = plant if nk == n else plant.view(nk)
            g0 = ds.gust[k][:, pr]
            dg = ds.gust[k + 1][:, pr] - g0
            if self.settings.integrator == "scipy":
                x[:, :nk] = self._solve_ivp_period(x[:, :nk], u0, du, g0, dg, wk * dt, P)
                u_prev[:, :nk] = u_new
                continue
            xs = x[:, :nk].copy()
            partial = bool(np.any(wk < 1.0))
            h = wk * (dt / sub) if partial else dt / sub
            for j in range(sub):
                s0, sm, s1 = j / sub, (j + 0.5) / sub, (j + 1.0) / sub
                if partial:
                    s0, sm, s1 = s0 * wk, sm * wk, s1 * wk
                ua, um, ub = u0 + s0 * du, u0 + sm * du, u0 + s1 * du
                ga, gm, gb = g0 + s0 * dg, g0 + sm * dg, g0 + s1 * dg
                k1 = _derivative(xs, ua, ga, aero, P)
                k2 = _derivative(xs + (0.5 * h) * k1, um, gm, aero, P)
                k3 = _derivative(xs + (0.5 * h) * k2, um, gm, aero, P)
                k4 = _derivative(xs + h * k3, ub, gb, aero, P)
                xs += (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
                qn = np.sqrt(np.sum(xs[3:7] * xs[3:7], axis=0))
                xs[3:7] /= qn
            x[:, :nk] = xs
            u_prev[:, :nk] = u_new

        n_samp = steps + 1
        return {
            "alive": alive, "crash_reason": reason, "crash_time": crash_t,
            "thrust_integral": thrust, "state_error_integral": serr,
            "input_rate_integral": urate,
            "rms_position_error": np.sqrt(pos2 / n_samp),
            "max_position_error": pos_max,
            "rms_attitude_error": np.sqrt(att2 / n_samp),
            "max_attitude_error": att_max,
            "final_position_error": pos_final,
            **({"xi": np.moveaxis(rec_xi, 2, 0), "u": np.moveaxis(rec_u, 2, 0),
                "v_air": np.moveaxis(rec_va, 2, 0)} if record else {}),
        }


# --------------------------------------------------------------------------------------
# OpenMDAO component
# --------------------------------------------------------------------------------------
#: Keys of a reference trajectory's arrays passed through OpenMDAO.
REFERENCE_KEYS: tuple[str, ...] = ("t", "xi", "u", "acc", "omega_dot", "T")


def _reference_shapes(n_nodes: int) -> dict[str, tuple[int, ...]]:
    return {"t": (n_nodes,), "xi": (n_nodes, 12), "u": (n_nodes, 4), "acc": (n_nodes, 3),
            "omega_dot": (n_nodes, 3), "T": (1,)}


class EmulatorComp(om.ExplicitComponent):
    """Closed-loop flights of every mission and Monte Carlo sample for one gain set.

    Inputs: ``gains`` (6,); per mission ``ref_<mission>_<key>`` for the keys of
    :data:`REFERENCE_KEYS` (the arrays of ``flat_ocp.ReferenceTrajectory.to_arrays``
    on ``n_nodes`` nodes); the controller's model ``lf_coefficients`` (10,) in
    ``flatness.COEFF_NAMES`` order and its elevon trim schedule ``delta_star``,
    ``alpha_star``, ``incidence``, ``trim_slope`` (the aero
    block's trimmed deflection; used with ``aero="hf"``, see
    ``controller.CascadedController``); the flown vehicle's ``mass``, ``inertia``
    (3, 3) and ``lT_y``; with ``aero="hf"`` the surrogate arrays ``surr_<name>`` of
    shapes ``surrogate_shapes`` (``aero_avl.surrogate_array_shapes``), evaluated by
    :class:`~daimyo_mdao.components.aero.kriging_model.KrigingAeroModel`, with
    ``aero="lf"`` the phi-theory model of ``lf_coefficients`` itself.

    Outputs (missions x samples): ``thrust_integral``, ``state_error_integral``,
    ``input_rate_integral``, ``fcp_integral`` (``w4 state + w5 input rate``),
    ``rms_position_error``, ``success``; and per sample the sums over the missions
    ``thrust_samples``, ``fcp_samples`` and ``sample_success`` (1 when all of the
    sample's missions flew), shaped ``(1, N)`` for
    :class:`~daimyo_mdao.uncertainty.MonteCarloUPComp`. A failed flight is not an
    error here (its integrals are 0 and its success 0): the propagation decides.
    No derivatives (gradient-free loops only).

    **Batched gain sets.** The emulator flies many gain sets in one vectorised
    call at a fraction of the cost of one call each (3x for 14 sets of 64
    flights, measured), with bit-identical results per gain set (flights are
    independent; common random numbers do not depend on the batch). A driver
    that knows several points ahead (the tuning BO's initial design) announces
    them with :meth:`prefetch`; the next :meth:`compute` flies all of them and
    the current one together and keeps the results, and the following computes
    at those gains only read them. The cache belongs to the current values of
    all other inputs (a digest of them) and is dropped when they change, so a
    reused inner problem never returns another design's flights.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("missions", types=tuple, desc="Mission names, in order")
        self.options.declare("mission_ids", default=None, types=(tuple, type(None)),
                             allow_none=True,
                             desc="Common-random-number key of each mission (default: 0..M-1)")
        self.options.declare("n_nodes", types=int, lower=2, desc="Reference nodes per mission")
        self.options.declare("n_samples", default=16, types=int, lower=1,
                             desc="Monte Carlo samples per mission")
        self.options.declare("seed", default=0, types=int, desc="Common-random-number seed")
        self.options.declare("aero", default="hf", values=("hf", "lf"),
                             desc="hf: kriging surrogates of AVL; lf: the phi-theory model")
        self.options.declare("surrogate_shapes", default=None, types=(dict, type(None)),
                             allow_none=True, desc="Shapes of the surrogate arrays (aero='hf')")
        self.options.declare("disturbances", default=Disturbances(), types=Disturbances,
                             desc="Stochasticity of the emulator")
        self.options.declare("settings", default=EmulatorSettings(), types=EmulatorSettings,
                             desc="Control rate, substeps, hold")
        self.options.declare("bounds", default=CrashBounds(), types=CrashBounds,
                             desc="Crash detection limits")
        self.options.declare("controller_settings", default=None, allow_none=True,
                             desc="controller.ControllerSettings (None: defaults)")
        self.options.declare("w4", default=0.1, types=float, desc="l_FCP state weight (paper)")
        self.options.declare("w5", default=1.0, types=float,
                             desc="l_FCP input-rate weight (paper)")
        self.last_result: FlightResult | None = None
        self._pending: list[np.ndarray] = []
        self._cache: dict[bytes, dict[str, np.ndarray]] = {}
        self._cache_key: bytes | None = None
        #: flights flown so far by this component: gain sets and emulator calls
        self.n_gain_sets_flown = 0
        self.n_fly_calls = 0

    def prefetch(self, gain_sets: Sequence[np.ndarray]) -> None:
        """Announce gain sets the next computes will ask for (flown together at the next one).

        Parameters
        ----------
        gain_sets : sequence of array_like
            ``(6,)`` gain vectors in the model's units.
        """
        self._pending = [np.asarray(g, dtype=float).reshape(6).copy() for g in gain_sets]

    def _inputs_digest(self, inputs) -> bytes:
        h = hashlib.blake2b(digest_size=16)
        for name in sorted(inputs.keys()):
            if name != "gains":
                h.update(name.encode())
                h.update(np.ascontiguousarray(inputs[name], dtype=float).tobytes())
        return h.digest()

    def setup(self):
        """Declare inputs and outputs."""
        missions = self.options["missions"]
        m, n = len(missions), self.options["n_samples"]
        self.add_input("gains", val=np.zeros(6), desc="kq_p kq_d kq_i kp_p kp_d kp_i")
        units = {"t": "s", "T": "s", "acc": "m/s**2", "omega_dot": "rad/s**2"}
        for name in missions:
            for key, shape in _reference_shapes(self.options["n_nodes"]).items():
                val = np.ones(shape) if key == "T" else np.zeros(shape)
                if key == "t":
                    val = np.linspace(0.0, 1.0, shape[0])
                self.add_input(f"ref_{name}_{key}", val=val, units=units.get(key),
                               desc=f"Reference {key} of mission {name}")
        self.add_input("lf_coefficients", val=np.ones(10),
                       desc="Controller model m I_xx I_yy I_zz lT_y K_L K_D K_phi K_theta K_psi")
        self.add_input("mass", val=1.0, units="kg", desc="Flown vehicle mass")
        self.add_input("inertia", val=np.eye(3), units="kg*m**2", desc="Flown inertia tensor")
        self.add_input("lT_y", val=0.3, units="m", desc="Propeller lateral lever arm")
        self.add_input("delta_star", val=0.0, units="rad",
                       desc="Trim elevon of the design's operating point (controller trim)")
        self.add_input("alpha_star", val=0.0, units="rad",
                       desc="Wing angle of attack of that operating point (trim schedule)")
        self.add_input("incidence", val=0.0, units="rad",
                       desc="Wing incidence relative to the thrust axis (trim schedule)")
        self.add_input("trim_slope", val=0.0,
                       desc="d delta_trim / d alpha of the trim schedule (0: constant trim)")
        if self.options["aero"] == "hf":
            shapes = self.options["surrogate_shapes"]
            if not shapes:
                raise ValueError(f"{self.msginfo}: aero='hf' needs surrogate_shapes")
            for key, shape in shapes.items():
                self.add_input(f"surr_{key}", val=np.zeros(shape),
                               desc=f"HF surrogate array {key}")
        for key, units_, desc in (
            ("thrust_integral", "N*s", "int (T1 + T2) dt per mission and sample"),
            ("state_error_integral", None, "int |xi* - xi|^2 dt per mission and sample"),
            ("input_rate_integral", None, "int |du/dt|^2 dt per mission and sample"),
            ("fcp_integral", None, "int l_FCP dt per mission and sample"),
            ("rms_position_error", "m", "RMS position error per mission and sample"),
            ("success", None, "1 if the flight did not crash"),
        ):
            self.add_output(key, val=np.zeros((m, n)), units=units_, desc=desc)
        self.add_output("thrust_samples", val=np.zeros((1, n)), units="N*s",
                        desc="Thrust integral of each sample summed over the missions")
        self.add_output("fcp_samples", val=np.zeros((1, n)),
                        desc="l_FCP integral of each sample summed over the missions")
        self.add_output("sample_success", val=np.zeros((1, n)),
                        desc="1 if all missions of the sample flew")

    def _references(self, inputs) -> list:
        from daimyo_mdao.components.flat_ocp import ReferenceTrajectory

        refs = []
        for name in self.options["missions"]:
            d = {key: np.asarray(inputs[f"ref_{name}_{key}"]) for key in REFERENCE_KEYS}
            d["thrust_integral"] = np.array([np.nan])
            refs.append(ReferenceTrajectory.from_arrays(d, name))
        return refs

    def emulator(self, inputs) -> Emulator:
        """Build the emulator for the current inputs (aero model, airframe, controller)."""
        from daimyo_mdao.components.controller import CascadedController, trim_kwargs
        from daimyo_mdao.components.flatness import LFCoefficients

        try:
            c = LFCoefficients.from_array(inputs["lf_coefficients"])
            airframe = Airframe(m=float(inputs["mass"][0]), inertia=inputs["inertia"].copy(),
                                lT_y=float(inputs["lT_y"][0]))
        except BadInputError as exc:
            raise om.AnalysisError(f"{self.pathname}: {exc}") from None
        if self.options["aero"] == "hf":
            from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel
            from daimyo_mdao.components.aero.surrogates import AeroSurrogates

            keys = self.options["surrogate_shapes"]
            aero = KrigingAeroModel(
                AeroSurrogates.from_arrays({k: np.asarray(inputs[f"surr_{k}"]) for k in keys}))
        else:
            aero = LFAeroModel(c)
        settings = self.options["settings"]
        trim = trim_kwargs(inputs) if self.options["aero"] == "hf" else {}
        ctrl = CascadedController(c, dt=settings.dt, settings=self.options["controller_settings"],
                                  **trim)
        return Emulator(aero, airframe, ctrl, self.options["disturbances"], settings,
                        self.options["bounds"])

    def _outputs_of(self, res: FlightResult, g: int) -> dict[str, np.ndarray]:
        """Return the component outputs for gain set ``g`` of a flight result."""
        ok = res.success[:, :, g]
        w4, w5 = self.options["w4"], self.options["w5"]
        vals = {
            "thrust_integral": res.thrust_integral[:, :, g],
            "state_error_integral": res.state_error_integral[:, :, g],
            "input_rate_integral": res.input_rate_integral[:, :, g],
            "rms_position_error": res.rms_position_error[:, :, g],
        }
        vals["fcp_integral"] = w4 * vals["state_error_integral"] + w5 * vals["input_rate_integral"]
        out = {key: np.where(ok, v, 0.0) for key, v in vals.items()}
        out["success"] = ok.astype(float)
        out["thrust_samples"] = np.sum(out["thrust_integral"], axis=0)[None, :]
        out["fcp_samples"] = np.sum(out["fcp_integral"], axis=0)[None, :]
        out["sample_success"] = np.all(ok, axis=0).astype(float)[None, :]
        return out

    def compute(self, inputs, outputs):
        """Fly all missions and samples (or read the flights of a prefetched batch)."""
        gains = np.asarray(inputs["gains"], dtype=float).reshape(6)
        digest = self._inputs_digest(inputs)
        if digest != self._cache_key:
            self._cache, self._cache_key = {}, digest
        hit = self._cache.get(gains.tobytes())
        if hit is None:
            batch = [gains] + [g for g in self._pending
                               if g.tobytes() != gains.tobytes()
                               and g.tobytes() not in self._cache and np.all(np.isfinite(g))]
            self._pending = []
            try:
                refs = self._references(inputs)
                em = self.emulator(inputs)
                ids = self.options["mission_ids"]
                res = em.fly(refs, np.array(batch), self.options["n_samples"],
                             self.options["seed"], mission_ids=ids)
            except BadInputError as exc:
                raise om.AnalysisError(f"{self.pathname}: {exc}") from None
            self.n_fly_calls += 1
            self.n_gain_sets_flown += len(batch)
            self.last_result = res
            for g, vec in enumerate(batch):
                self._cache[vec.tobytes()] = self._outputs_of(res, g)
            hit = self._cache[gains.tobytes()]
        for key, v in hit.items():
            outputs[key] = v
