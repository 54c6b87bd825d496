"""What the reality emulator flies and returns: airframe, interfaces, settings, results.

The emulator (:mod:`~daimyo_mdao.components.flight.emulator`) flies an :class:`Airframe`
with an aerodynamic model (:class:`AeroModel`) under a :class:`Controller`, within
:class:`CrashBounds` and with :class:`EmulatorSettings`, and returns a
:class:`FlightResult`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple, Protocol

import numpy as np

from daimyo_mdao.components.constants import PAPER_LIMITS, RHO, ActuatorLimits
from daimyo_mdao.components.flight.reference_grid import (
    ReferenceSample,
)
from daimyo_mdao.errors import BadInputError

#: Crash reason codes in :attr:`FlightResult.crash_reason`.
CRASH_REASONS: dict[int, str] = {
    0: "none",
    1: "non-finite state",
    2: "ground strike",
    3: "attitude departure",
    4: "body rate beyond bound",
    5: "position error beyond bound",
    6: "not flown: its gain set crashed",
}


@dataclass(frozen=True, eq=False)
class Slipstream:
    """The propellers' slipstream over the elevons of the flown vehicle (prop wash).

    Each elevon sees, besides the free stream of the aerodynamic model, the
    slipstream of the propeller in front of it (``delta1``, the right elevon, behind
    ``T2``, the right propeller; ``delta2`` behind ``T1``). Per side the emulator adds
    the slipstream's dynamic-pressure increment ``rho w / 2`` (``w`` in m^2/s^2, on
    the immersed part of the span) times the elevon's control derivatives, about the
    deflection ``delta_ref`` at which the immersed strip flies at zero lift, and the
    strip's zero-lift moment ``K_muT w / kappa`` about body y
    (:mod:`~daimyo_mdao.components.aero.prop_wash`).

    ``momentum=True`` (the reality emulator): actuator-disk theory with the axial
    inflow ``V_0 = max(v_x, 0)``: ``V_w^2 = V_0^2 + 2 T / (rho A_p)``, the velocity at
    the elevon ``V_e = V_0 + sqrt(k_w) (V_w - V_0)`` and ``w = eta (V_e^2 - V_0^2)``,
    ``eta = kappa rho A_p / (2 k_w)``. In hover that is ``kappa T``; in fast flight
    (``V_0`` far above the induced velocity) it tends to ``kappa T / sqrt(k_w)``: the
    dynamic-pressure increment then grows with the velocity increment (factor
    ``sqrt(k_w)``), not with its square (``k_w``), a gap of 12 % of a few per cent
    that the low-fidelity model does not have. Descent through the own wake
    (``v_x < 0``, where momentum theory does not hold) is treated as hover.
    ``momentum=False`` (the low-fidelity plant): ``w = kappa T``, the low-fidelity
    model's own term.

    Parameters
    ----------
    kappa : float
        ``k_w eta 2 / (rho A_p)`` [m/kg] (> 0).
    derivatives : ndarray, shape (6, 2)
        Body force [kg/m] and moment [kg] per unit ``w`` and radian of each elevon
        (columns delta1, delta2): the phi-theory ``(0, 0, 0, -K_phi, K_theta, -K_psi)``
        and ``(0, 0, 0, K_phi, K_theta, K_psi)``, with the elevon lift of AVL for the
        reality emulator.
    K_muT : float
        Zero-lift moment of the immersed strip about body y per newton of thrust in
        hover [m].
    delta_ref : float
        Deflection about which the derivatives act [rad] (the aero block's trim
        ``delta_star`` for the AVL plant, 0 for the low-fidelity plant, whose
        deflections are the model's).
    wake_factor : float
        ``k_w`` (momentum theory only).
    disk_area : float
        ``A_p`` [m^2] (momentum theory only).
    momentum : bool
        Momentum theory (True) or the low-fidelity ``kappa T`` (False).
    rho : float
        Air density [kg/m^3].
    """

    kappa: float
    derivatives: np.ndarray
    K_muT: float = 0.0
    delta_ref: float = 0.0
    wake_factor: float = 1.0
    disk_area: float = 1.0
    momentum: bool = False
    rho: float = RHO

    def __post_init__(self):
        """Validate."""
        d = np.asarray(self.derivatives, dtype=float)
        object.__setattr__(self, "derivatives", d)
        if d.shape != (6, 2) or not np.all(np.isfinite(d)):
            raise BadInputError("Slipstream.derivatives must be a finite 6 x 2 array")
        for name in ("kappa", "wake_factor", "disk_area", "rho"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise BadInputError(f"Slipstream.{name} must be positive, got {v}")
        if not (math.isfinite(self.K_muT) and math.isfinite(self.delta_ref)):
            raise BadInputError("Slipstream.K_muT and delta_ref must be finite")

    @classmethod
    def low_fidelity(cls, c: Any) -> Slipstream:
        """Return the low-fidelity model's slipstream (``w = kappa T``, phi-theory derivatives)."""
        return cls(kappa=float(c.kappa), derivatives=cls.phi_derivatives(c), K_muT=float(c.K_muT))

    @staticmethod
    def phi_derivatives(c: Any, z_delta: float = 0.0) -> np.ndarray:
        """``(6, 2)`` derivatives of the phi-theory moments, elevon lift ``z_delta`` [kg/m]."""
        return np.array([[0.0, 0.0], [0.0, 0.0], [z_delta, z_delta],
                         [-c.K_phi, c.K_phi], [c.K_theta, c.K_theta], [-c.K_psi, c.K_psi]])

    def flow_increment(self, vx: np.ndarray, thrust: np.ndarray) -> np.ndarray:
        """``w`` [m^2/s^2] of an elevon behind a propeller of thrust ``thrust`` at inflow ``vx``."""
        t = np.maximum(thrust, 0.0)
        if not self.momentum:
            return self.kappa * t
        rho, area, kw = self.rho, self.disk_area, self.wake_factor
        eta = self.kappa * rho * area / (2.0 * kw)
        v0 = np.maximum(vx, 0.0)
        dv = np.sqrt(v0 * v0 + (2.0 / (rho * area)) * t) - v0
        return eta * (2.0 * math.sqrt(kw) * v0 * dv + kw * dv * dv)

    def force_torque_rows(self, vx: np.ndarray, t1: np.ndarray, t2: np.ndarray,
                          delta: np.ndarray, scale: np.ndarray | float = 1.0
                          ) -> tuple[np.ndarray, np.ndarray]:
        """Slipstream force and moment ``(3, n)`` each, body frame.

        Parameters
        ----------
        vx : ndarray, shape (n,)
            Body-x air velocity [m/s].
        t1, t2 : ndarray, shape (n,)
            Thrust of the left and right propeller [N].
        delta : ndarray, shape (2, n)
            ``delta1`` (right), ``delta2`` (left) [rad].
        scale : ndarray or float
            Scatter of ``kappa`` per flight (``Disturbances.prop_wash_scale``).
        """
        w1 = self.flow_increment(vx, t2) * scale     # right elevon, right propeller
        w2 = self.flow_increment(vx, t1) * scale
        e1 = w1 * (delta[0] - self.delta_ref)
        e2 = w2 * (delta[1] - self.delta_ref)
        d = self.derivatives
        f = d[0:3, 0:1] * e1 + d[0:3, 1:2] * e2
        tau = d[3:6, 0:1] * e1 + d[3:6, 1:2] * e2
        tau[1] += (self.K_muT / self.kappa) * (w1 + w2)
        return f, tau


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
    prop_wash : Slipstream, optional
        The slipstream over the elevons; None (default): none, the paper's vehicle.
    """

    m: float
    inertia: np.ndarray
    lT_y: float
    prop_wash: Slipstream | None = None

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
        """Build from the output of :func:`~daimyo_mdao.components.geometry.mass.geometry_and_mass`.

        Parameters
        ----------
        geo : mapping
            Mass, inertia (tensor or moments) and ``lT_y``.

        Returns
        -------
        Airframe
        """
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
        """Build from low-fidelity coefficients (diagonal inertia; their prop wash, if any)."""
        wash = Slipstream.low_fidelity(c) if getattr(c, "kappa", 0.0) > 0.0 else None
        return cls(m=float(c.m), inertia=np.diag([c.I_xx, c.I_yy, c.I_zz]), lT_y=float(c.lT_y),
                   prop_wash=wash)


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
    limits : ActuatorLimits
        Saturation of the commands (the vehicle's input limits).
    blas_threads : int or None
        BLAS threads while flying (:func:`~daimyo_mdao.threads.blas_limit`; None
        leaves the process's setting). The kriging's products are small; a
        multi-threaded OpenBLAS costs several times the CPU time per flight-step
        (``benchmarks/emulator.py --hf`` prints both).
    kriging_kernel : {"auto", "compiled", "numpy"}
        How the HF surrogates' kriging sums are evaluated
        (:class:`~daimyo_mdao.components.aero.kriging_model.KrigingAeroModel`): the
        compiled kernel where it applies (``"auto"``), or NumPy's passes, the path
        every evaluation flew before the kernel (the same numbers to about 1e-8).
    stall : bool
        The stall model (:mod:`~daimyo_mdao.components.aero.stall`): the HF surrogates'
        chordwise force loses AVL's leading-edge suction beyond the stall
        (:class:`~daimyo_mdao.components.aero.stall.StalledAero`, with the
        low-fidelity model's ``K_D``). False: AVL's attached flow at every angle (the
        paper's emulator).
    """

    control_rate: float = 100.0
    substeps: int = 1
    hold: str = "foh"
    limits: ActuatorLimits = PAPER_LIMITS
    blas_threads: int | None = 1
    kriging_kernel: str = "auto"
    stall: bool = False

    def __post_init__(self):
        """Validate."""
        if not (self.control_rate > 0.0 and math.isfinite(self.control_rate)):
            raise BadInputError("EmulatorSettings.control_rate must be positive")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise BadInputError("EmulatorSettings.substeps must be a positive integer")
        if self.hold not in ("foh", "zoh"):
            raise BadInputError("EmulatorSettings.hold must be 'foh' or 'zoh'")
        if self.blas_threads is not None and int(self.blas_threads) < 1:
            raise BadInputError("EmulatorSettings.blas_threads must be None or >= 1")
        if self.kriging_kernel not in ("auto", "compiled", "numpy"):
            raise BadInputError("EmulatorSettings.kriging_kernel must be 'auto', 'compiled' "
                                "or 'numpy'")

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate


class Measurement(NamedTuple):
    """State estimate handed to the controller, component-first ``(k, n)``."""

    p: np.ndarray      #: (3, n) position
    R: np.ndarray      #: (3, 3, n) attitude (local to global)
    v: np.ndarray      #: (3, n) global (ground) velocity
    omega: np.ndarray  #: (3, n) body rates
    v_air: np.ndarray  #: (3, n) air-relative velocity in the global frame (air data)


class Controller(Protocol):
    """Interface of a feedback law flown by the emulator (see ``controller.py``).

    Any object with these two methods can be flown (no base class is needed):
    :class:`~daimyo_mdao.components.flight.controller.CascadedController` is the
    library's; the tests fly others (open loop, constant commands). All arrays
    are component-first with the flight axis last, ``n`` flights at once.
    """

    def reset(self, gains: np.ndarray, ref: ReferenceSample) -> dict[str, np.ndarray]:
        """Return the controller state of ``n`` flights at ``t = 0``.

        Parameters
        ----------
        gains : ndarray, shape (6, n)
            Gains ``kq_p kq_d kq_i kp_p kp_d kp_i`` of each flight.
        ref : ReferenceSample
            The references at ``t = 0``.

        Returns
        -------
        dict of str to ndarray
            Arrays with the flight axis last (the emulator drops the rows of
            finished flights). An optional ``"u_applied"`` entry ``(4, n)`` is the
            input applied at ``t = 0`` (default: the reference's).
        """
        ...

    def command(self, meas: Measurement, ref: ReferenceSample, ref_next: ReferenceSample,
                gains: np.ndarray, state: dict[str, np.ndarray]) -> np.ndarray:
        """Return the command ``(4, n)`` computed from the sample at ``t_k``.

        Parameters
        ----------
        meas : Measurement
            The measured (noisy) state at ``t_k``.
        ref, ref_next : ReferenceSample
            The references at ``t_k`` and ``t_{k+1}`` (where the command is reached).
        gains : ndarray, shape (6, n)
            Gains of each flight.
        state : dict of str to ndarray
            The controller state (as :meth:`reset` returned it), updated in place.

        Returns
        -------
        ndarray, shape (4, n)
            ``T1 T2 [N] delta1 delta2 [rad]``; the emulator saturates it to its
            actuator limits (NaN becomes 0).
        """
        ...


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
        Control periods integrated (flights x steps; a crashed flight until it is
        dropped from the batch), for speed figures.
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
