"""Cascaded static feedback linearisation of the tail-sitter (after Ritz & D'Andrea).

The paper's feedback law (Section "Feedback control design", Eqs. control_f and
control_tau and the attitude law that follows them), vectorised over flights
and gain sets (arrays component-first, flight axis last):

1. **Position loop** (Eq. control_f): desired acceleration
   ``a_c = a* - kp_d (v - v*) - kp_p (p - p*) - kp_i gamma_p`` with
   ``d gamma_p / dt = p - p*``, and desired force ``f_c = m (a_c + g e_z)``.
2. **Desired attitude**: roll, pitch and total thrust that make the
   low-fidelity model produce ``f_c`` at the reference yaw ``psi*`` (the flat
   maps of Appendix A,
   :func:`~daimyo_mdao.components.trajectory.flat_maps.attitude_thrust_from_force`,
   continued on the branch of the previous command).
3. **Attitude loop** (Eq. control_tau): with the geometric attitude error
   ``e_R = vee(R_c^T R - R^T R_c) / 2`` (body frame) and the reference rates
   carried into the current body frame, ``Omega_d = R^T R_c Omega*``,
   ``dOmega_c = R^T R_c dOmega* - Omega x Omega_d - kq_d (Omega - Omega_d)
   - kq_p e_R - kq_i gamma_q`` with ``d gamma_q / dt = e_R``, and
   ``tau_c = I dOmega_c + Omega x I Omega``.
4. **Allocation**: ``(T1, T2, delta1, delta2)`` from ``tau_c`` and the total
   thrust by the low-fidelity inverse (Eq. invDyn,
   :func:`~daimyo_mdao.components.trajectory.flat_maps.inputs_from_torque`), saturated.

Readings of the paper (documented choices)
------------------------------------------
* The printed attitude law has ``+k`` terms; with the paper's positive gains
  only negative feedback is stable, so the gains multiply the errors with a
  minus sign (as in the position law).
* ``Delta q`` is taken as the rotation error ``e_R`` rather than a difference
  of Euler angles: it is the same to first order, has no branch jumps (the
  paper's "abrupt pi" in the take-off attitude) and no singularity.
* The six gains are scalars applied to all three axes of their loop, as the
  paper's table lists them.
* **Delay compensation** (default on): the emulator reaches a command one
  sample after measuring (first-order hold with a one-sample delay), so the
  controller computes the command for ``t_{k+1}``: it uses the reference at
  ``t_{k+1}`` and propagates the measured state one period with its own
  low-fidelity model and the input currently applied. Without it the
  feedforward lags the reference by one period.
* **Command limits**: the position loop's feedback acceleration is limited
  in norm (``max_feedback_acc``) and the roll command hands over to the
  reference roll where the required force leaves the roll undefined (see
  :meth:`CascadedController._roll_command`).
* **Anti-windup**: an integrator stops integrating while the actuators of its
  loop saturate (thrust or the acceleration limit for the position loop,
  elevons for the attitude loop)
  and its contribution is clamped to ``max_integral_acc`` /
  ``max_integral_ang_acc``.
* **Trim**: the phi-theory model has no pitching moment at zero deflection,
  while the real (AVL) wing needs the trim deflection ``delta_star`` of its
  operating point -- where the phi-theory coefficients are taken. The
  controller reads the model's deflections as deviations from that trim
  (``elevon_trim``); without it the untrimmed nose-up moment pitches the HF
  vehicle up by several degrees before the attitude integrator catches up, and
  the excess lift (about 8 N per degree at cruise) sends it off the reference.
* **Trim schedule**: away from the operating point the AVL wing's pitching
  moment changes with the angle of attack (``Cm_alpha``: the static margin),
  which the phi-theory model does not have either. Like an autopilot's
  airspeed/alpha trim schedule, the trim follows the measured (air-data)
  body angle of attack: ``delta_trim = delta_star + trim_slope (alpha -
  trim_alpha)`` with ``trim_slope = -Cm_alpha / Cm_delta`` of the aero block,
  faded out below 5 m/s airspeed (where the angle of attack is ill-defined and
  the moments vanish) and limited to the elevon range. For a design with a
  20 % static margin the moment of a 3 degree excursion needs about 3 degrees
  of elevon; left to the attitude integrator it pitches the vehicle away
  before the integrator catches up. ``trim_slope = 0`` gives the constant trim.
* **Prop wash**: the model's ``kappa`` and ``K_muT``
  (:mod:`~daimyo_mdao.components.aero.prop_wash`) enter both the prediction and the
  allocation, so the controller inverts the same slipstream model the references
  were planned with; in the allocation the elevons divide by ``w_i = v_x |v| +
  kappa T_j`` instead of ``v_x |v|``, which stays finite in hover. Without prop wash
  (``kappa = K_muT = 0``) both are the paper's to the last bit.
* The controller knows none of the disturbances except through its sensors:
  position, attitude, ground velocity and rates, and the air velocity of an
  air-data system (``use_air_data``), all noisy; its model is the design's
  low-fidelity coefficients (nominal mass and diagonal inertia).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from daimyo_mdao.components.attitude import (
    euler_to_rotation,
    matmul3,
    matvec3,
    rotation_error,
    transpose_matmul3,
)
from daimyo_mdao.components.constants import PAPER_LIMITS, ActuatorLimits, G
from daimyo_mdao.components.design import GAIN_NAMES, GAINS
from daimyo_mdao.components.flight import controller_kernel
from daimyo_mdao.components.flight.emulator_types import Measurement
from daimyo_mdao.components.flight.reference_grid import ReferenceSample
from daimyo_mdao.components.trajectory.flat_maps import (
    attitude_thrust_from_force,
    inputs_from_torque,
)
from daimyo_mdao.components.trajectory.lf_model import (
    LFCoefficients,
    lf_chordwise_force,
    lf_torque,
)
from daimyo_mdao.errors import BadInputError

#: Lower and upper bounds of the six gains (paper Table of variables), GAIN_NAMES order.
GAIN_LOWER = np.array([GAINS[n].lower for n in GAIN_NAMES])
GAIN_UPPER = np.array([GAINS[n].upper for n in GAIN_NAMES])


def gains_array(gains: Any) -> np.ndarray:
    """Gains as an array ``(6,)`` or ``(G, 6)`` in :data:`GAIN_NAMES` order.

    Parameters
    ----------
    gains : mapping, sequence of mappings or array_like
        ``{name: value}`` (or a list of them), or an array ``(6,)`` / ``(G, 6)``.

    Returns
    -------
    ndarray
    """
    if isinstance(gains, dict):
        missing = [n for n in GAIN_NAMES if n not in gains]
        if missing:
            raise BadInputError(f"missing gain(s): {', '.join(missing)}")
        return np.array([float(gains[n]) for n in GAIN_NAMES])
    if isinstance(gains, (list, tuple)) and gains and isinstance(gains[0], dict):
        return np.stack([gains_array(g) for g in gains])
    arr = np.asarray(gains, dtype=float)
    if arr.shape[-1] != 6 or arr.ndim > 2:
        raise BadInputError(f"gains must have 6 entries per set, got shape {arr.shape}")
    return arr


#: The controller state's arrays in the order of ``controller_kernel.command_rows``.
_STATE_KEYS: tuple[str, ...] = ("gamma_p", "gamma_q", "phi", "theta", "u_applied", "trim",
                                "sat_thrust", "sat_elevon", "acc_limited")

#: Aero-block scalars that set the controller's elevon trim schedule (:func:`trim_kwargs`).
TRIM_INPUTS: tuple[str, ...] = ("delta_star", "alpha_star", "incidence", "trim_slope")


def trim_values(values: Any) -> dict[str, float]:
    """Return the :data:`TRIM_INPUTS` of the aero block's results as floats.

    Parameters
    ----------
    values : AeroResult or mapping
        Anything with :data:`TRIM_INPUTS` as attributes or keys (an
        ``AeroResult``, a dict of scalars, OpenMDAO inputs).

    Returns
    -------
    dict
        ``{name: value}`` for :data:`TRIM_INPUTS`.
    """
    keyed = isinstance(values, Mapping) or hasattr(values, "keys")
    return {n: float(np.asarray(values[n] if keyed else getattr(values, n),
                                dtype=float).ravel()[0]) for n in TRIM_INPUTS}


def trim_kwargs(values: Any) -> dict[str, float]:
    """Trim arguments of :class:`CascadedController` from the aero block's results.

    Parameters
    ----------
    values : AeroResult or mapping
        See :func:`trim_values`.

    Returns
    -------
    dict
        ``elevon_trim`` (``delta_star``), ``trim_alpha`` (``alpha_star -
        incidence``, the operating point's body-frame angle of attack) and
        ``trim_slope``.
    """
    v = trim_values(values)
    return {"elevon_trim": v["delta_star"], "trim_alpha": v["alpha_star"] - v["incidence"],
            "trim_slope": v["trim_slope"]}


@dataclass(frozen=True)
class ControllerSettings:
    """Settings of :class:`CascadedController`.

    Parameters
    ----------
    delay_compensation : bool
        Command for ``t_{k+1}``: reference preview plus one-period state
        prediction with the low-fidelity model (see module notes).
    use_air_data : bool
        Use the measured air velocity (air-data system) in the aerodynamic
        terms of the flat maps and the allocation; otherwise the ground
        velocity (the controller then mistakes wind for airspeed).
    min_forward_speed : float
        Floor on the body-x airspeed in the elevon allocation [m/s] (Eq.
        invDyn divides by ``v_x |v|``); below it the command saturates.
    max_integral_acc : float
        Clamp of the position integrator's contribution ``kp_i |gamma_p|``
        per axis [m/s^2].
    max_feedback_acc : float
        Limit on the norm of the position loop's feedback acceleration
        ``|a_c - a*|`` [m/s^2] (0.5 g): keeps the required force away from
        free fall, where the flat roll is undefined, as a tilt limit does in
        multicopter position control. The position integrator is frozen while
        the limit acts.
    max_integral_ang_acc : float
        Clamp of the attitude integrator's contribution ``kq_i |gamma_q|`` per
        axis [rad/s^2].
    """

    delay_compensation: bool = True
    use_air_data: bool = True
    min_forward_speed: float = 1.0
    max_integral_acc: float = 3.0
    max_feedback_acc: float = 5.0
    max_integral_ang_acc: float = 1000.0


class CascadedController:
    """The paper's cascaded feedback-linearising controller for many flights at once.

    Parameters
    ----------
    model : LFCoefficients
        The design's low-fidelity model (mass, inertia, lever arm, K's): what
        the controller believes the vehicle is.
    dt : float
        Control period [s] (0.01 s: the paper's 100 Hz).
    settings : ControllerSettings, optional
        Options.
    elevon_trim : float
        Symmetric elevon deflection of the design's trimmed operating point
        (``delta_star`` of the aero block) [rad]. The phi-theory model is the
        linearisation at that point (its coefficients are taken there) and has
        no pitching moment at zero deflection, so its deflections are read as
        deviations from the trim: the commanded surfaces are
        ``delta_LF + elevon_trim`` (saturated), as an autopilot's trim offset.
        0 (default) flies the low-fidelity deflections as they are.
    trim_alpha : float
        Body-frame angle of attack of that operating point [rad]
        (``alpha_star - incidence`` of the aero block).
    trim_slope : float
        ``d delta_trim / d alpha`` of the trim schedule (``trim_slope`` of the
        aero block); 0 (default): constant trim ``elevon_trim``.
    limits : ActuatorLimits
        Saturation of the commands (the vehicle's input limits).
    kernel : {"auto", "numpy"}
        How :meth:`command` runs: the compiled loop over the flights
        (:mod:`~daimyo_mdao.components.flight.controller_kernel`, the same commands bit for
        bit, several times faster) where Numba is installed (``"auto"``), or the NumPy
        passes (``"numpy"``, the reference form).
    """

    #: Airspeeds [m/s] between which the trim schedule fades in.
    TRIM_FADE_SPEEDS: tuple[float, float] = (2.0, 5.0)

    def __init__(self, model: LFCoefficients, dt: float = 0.01,
                 settings: ControllerSettings | None = None, elevon_trim: float = 0.0,
                 trim_alpha: float = 0.0, trim_slope: float = 0.0,
                 limits: ActuatorLimits = PAPER_LIMITS, kernel: str = "auto"):
        if kernel not in ("auto", "numpy"):
            raise BadInputError(f"controller kernel must be 'auto' or 'numpy', got {kernel!r}")
        self.model = model
        self.limits = limits
        self._u_lo, self._u_hi = limits.lower[:, None], limits.upper[:, None]
        self.dt = float(dt)
        self.settings = ControllerSettings() if settings is None else settings
        self.elevon_trim = float(elevon_trim)
        self.trim_alpha = float(trim_alpha)
        self.trim_slope = float(trim_slope)
        for name, v in (("elevon_trim", self.elevon_trim), ("trim_alpha", self.trim_alpha),
                        ("trim_slope", self.trim_slope)):
            if not np.isfinite(v):
                raise BadInputError(f"controller {name} must be finite, got {v}")
        self._inertia = np.array([model.I_xx, model.I_yy, model.I_zz])[:, None]
        self.kernel = "compiled" if kernel == "auto" and controller_kernel.AVAILABLE else "numpy"
        st = self.settings
        self._model_row = np.ascontiguousarray(model.to_array(), dtype=float)
        self._settings_row = np.array([
            self.dt, float(st.delay_compensation), float(st.use_air_data),
            st.min_forward_speed, st.max_integral_acc, st.max_feedback_acc,
            st.max_integral_ang_acc, self.elevon_trim, self.trim_alpha, self.trim_slope,
            self.TRIM_FADE_SPEEDS[0], self.TRIM_FADE_SPEEDS[1], self.limits.elevon, G],
            dtype=float)
        self._u_lo_row = np.ascontiguousarray(limits.lower, dtype=float)
        self._u_hi_row = np.ascontiguousarray(limits.upper, dtype=float)

    def trim_deflection(self, v_loc: np.ndarray) -> np.ndarray:
        """Symmetric elevon trim ``(n,)`` of the trim schedule at a body-frame air velocity.

        Parameters
        ----------
        v_loc : ndarray
            ``(3, n)`` air-relative velocity in the body frame [m/s].

        Returns
        -------
        ndarray
            ``delta_star + w trim_slope (alpha - trim_alpha)`` limited to the
            elevon range, ``w`` the low-speed fade (see module notes).
        """
        n = v_loc.shape[1]
        base = np.full(n, self.elevon_trim)
        if self.trim_slope != 0.0:
            speed = np.sqrt(np.sum(v_loc * v_loc, axis=0))
            lo, hi = self.TRIM_FADE_SPEEDS
            w = np.clip((speed - lo) / (hi - lo), 0.0, 1.0)
            alpha = np.arctan2(-v_loc[2], v_loc[0])
            dev = alpha - self.trim_alpha
            dev = dev - 2.0 * np.pi * np.round(dev / (2.0 * np.pi))
            base = base + w * self.trim_slope * dev
        return np.clip(base, -self.limits.elevon, self.limits.elevon)

    @staticmethod
    def _trim_rows(trim: np.ndarray) -> np.ndarray:
        """``(4, n)`` input offset of a symmetric trim ``(n,)``."""
        z = np.zeros_like(trim)
        return np.array([z, z, trim, trim])

    # -------------------------------------------------------------------------------
    def reset(self, gains: np.ndarray, ref: ReferenceSample) -> dict[str, np.ndarray]:
        """Return the controller state of ``n`` flights at mission start.

        Parameters
        ----------
        gains : ndarray
            ``(6, n)`` gains per flight.
        ref : ReferenceSample
            Reference at ``t_0``.

        Returns
        -------
        dict of ndarray
            ``gamma_p (3, n)``, ``gamma_q (3, n)``, ``phi (n,)``, ``theta (n,)``
            (last commanded attitude, for the branch), ``u_applied (4, n)``
            (input at the current sample; the emulator starts its hold from
            it), ``trim`` (n,) (the elevon trim in it), ``sat_thrust``,
            ``sat_elevon``, ``acc_limited`` (n,).
        """
        n = gains.shape[1]
        R0 = euler_to_rotation(ref.q[0], ref.q[1], ref.q[2])
        v0 = np.array([R0[0, i] * ref.v[0] + R0[1, i] * ref.v[1] + R0[2, i] * ref.v[2]
                       for i in range(3)])
        trim = self.trim_deflection(v0) * np.ones(n)
        return {
            "gamma_p": np.zeros((3, n)),
            "gamma_q": np.zeros((3, n)),
            "phi": ref.q[1].copy(),
            "theta": ref.q[2].copy(),
            "u_applied": np.clip(ref.u + self._trim_rows(trim), self._u_lo, self._u_hi),
            "trim": trim,
            "sat_thrust": np.zeros(n),
            "sat_elevon": np.zeros(n),
            "acc_limited": np.zeros(n),
        }

    # -------------------------------------------------------------------------------
    def _rates(self, R: np.ndarray, v: np.ndarray, w: np.ndarray,
               u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Low-fidelity acceleration (global) and angular acceleration (body), Eq. (rbd)."""
        c = self.model
        v_loc = np.array([R[0, i] * v[0] + R[1, i] * v[1] + R[2, i] * v[2] for i in range(3)])
        speed = np.sqrt(np.sum(v_loc * v_loc, axis=0))
        vxs = v_loc[0] * speed
        f_x = u[0] + u[1] + lf_chordwise_force(v_loc[0], v_loc[2], vxs, c.K_D, c.K_S)
        f_z = -c.K_L * v_loc[2] * speed
        acc = np.array([(R[i, 0] * f_x + R[i, 2] * f_z) / c.m for i in range(3)])
        acc[2] -= G
        tau = np.array(lf_torque(vxs, u[0], u[1], u[2], u[3], c.K_phi, c.K_theta, c.K_psi,
                                 c.lT_y, c.kappa, c.K_muT))
        J = self._inertia
        Jw = J * w
        wdot = (tau - np.array([w[1] * Jw[2] - w[2] * Jw[1], w[2] * Jw[0] - w[0] * Jw[2],
                                w[0] * Jw[1] - w[1] * Jw[0]])) / J
        return acc, wdot

    @staticmethod
    def _rotate(R: np.ndarray, rv: np.ndarray) -> np.ndarray:
        """``R exp(hat(rv))`` (body-frame rotation vector rv) by Rodrigues' formula."""
        ang = np.sqrt(np.sum(rv * rv, axis=0))
        a = np.where(ang > 1e-9, np.sin(ang) / np.maximum(ang, 1e-12), 1.0)
        b = np.where(ang > 1e-9, (1.0 - np.cos(ang)) / np.maximum(ang * ang, 1e-24), 0.5)
        x, y, z = rv
        bxy, bxz, byz = b * x * y, b * x * z, b * y * z
        bxx, byy, bzz = b * x * x, b * y * y, b * z * z
        ax, ay, az = a * x, a * y, a * z
        E = np.array([[1.0 - byy - bzz, bxy - az, bxz + ay],
                      [bxy + az, 1.0 - bxx - bzz, byz - ax],
                      [bxz - ay, byz + ax, 1.0 - bxx - byy]])
        return matmul3(R, E)

    def _predict(self, meas: Measurement, u: np.ndarray) -> Measurement:
        """Propagate the measurement one period (explicit midpoint rule, LF model, input u).

        The aerodynamic forces use the air velocity; the wind is taken as constant.
        """
        h = self.dt
        R, v, w, va = meas.R, meas.v, meas.omega, meas.v_air
        acc, wdot = self._rates(R, va, w, u)
        va_m = va + (0.5 * h) * acc
        w_m = w + (0.5 * h) * wdot
        R_m = self._rotate(R, (0.5 * h) * w)
        acc_m, wdot_m = self._rates(R_m, va_m, w_m, u)
        return Measurement(p=meas.p + h * (v + (0.5 * h) * acc), R=self._rotate(R, h * w_m),
                           v=v + h * acc_m, omega=w + h * wdot_m, v_air=va + h * acc_m)

    def _roll_command(self, f_c: np.ndarray, psi_c: np.ndarray, v: np.ndarray,
                      phi_ref: np.ndarray, phi_prev: np.ndarray) -> np.ndarray:
        """Commanded roll: the flat roll of ``f_c``, handed over to the reference where ill-posed.

        Without lateral force the roll only orients the body x-z plane so that
        it contains the required force; when the force has (almost) no
        component in the roll plane (``f'_y = f'_z = 0``, e.g. where a take-off
        reference decelerates the climb at about 1 g) any roll works and the
        flat roll ``-atan(f'_y / f'_z)`` turns noise into full-authority roll
        commands. The command is therefore
        ``phi_ref + w wrap(phi_flat - phi_ref)`` with
        ``w = s^2 / (s^2 + (0.05 m g)^2)``, ``s = |(f'_y, f'_z)|``: the flat
        roll wherever the force defines it (w > 0.99 at 0.5 g) and the
        reference roll where it does not. The difference is wrapped with period
        pi, so the command stays on the reference's branch.
        """
        c = self.model
        phi_flat, _, _ = attitude_thrust_from_force(f_c.T, psi_c, v.T, c, phi_prev=phi_prev)
        f1y = -np.sin(psi_c) * f_c[0] + np.cos(psi_c) * f_c[1]
        s2 = f1y * f1y + f_c[2] * f_c[2]
        f0 = 0.05 * c.m * G
        w = s2 / (s2 + f0 * f0)
        d = phi_flat - phi_ref
        d = d - np.pi * np.round(d / np.pi)
        out = phi_ref + w * d
        return np.where(np.isfinite(out), out, phi_prev)

    # -------------------------------------------------------------------------------
    def command(self, meas: Measurement, ref: ReferenceSample, ref_next: ReferenceSample,
                gains: np.ndarray, state: dict[str, np.ndarray]) -> np.ndarray:
        """Saturated command ``(4, n)`` from the measured state; updates ``state`` in place.

        Parameters
        ----------
        meas : Measurement
            State estimate at ``t_k``.
        ref, ref_next : ReferenceSample
            Reference at ``t_k`` and ``t_{k+1}``.
        gains : ndarray
            ``(6, n)``: ``kq_p kq_d kq_i kp_p kp_d kp_i`` per flight.
        state : dict of ndarray
            From :meth:`reset`; modified in place.

        Returns
        -------
        ndarray
            ``(4, n)`` command ``(T1, T2, delta1, delta2)``.
        """
        if self.kernel == "compiled":
            return self._command_compiled(meas, ref, ref_next, gains, state)
        c = self.model
        st = self.settings
        dt = self.dt
        kq_p, kq_d, kq_i, kp_p, kp_d, kp_i = gains
        if st.delay_compensation:
            x = self._predict(meas, state["u_applied"] - self._trim_rows(state["trim"]))
            r = ref_next
        else:
            x, r = meas, ref
        R, v, w = x.R, x.v, x.omega
        va = x.v_air if st.use_air_data else v

        # ---- position loop (Eq. control_f) ----
        ep = x.p - r.p
        ev = v - r.v
        free_p = (state["sat_thrust"] == 0.0) & (state["acc_limited"] == 0.0)
        gp = state["gamma_p"]
        gp += np.where(free_p, dt * ep, 0.0)
        lim_p = st.max_integral_acc / np.maximum(kp_i, 1e-12)
        np.clip(gp, -lim_p, lim_p, out=gp)
        fb = -kp_d * ev - kp_p * ep - kp_i * gp
        fb_norm = np.sqrt(np.sum(fb * fb, axis=0))
        limited = fb_norm > st.max_feedback_acc
        fb *= np.where(limited, st.max_feedback_acc / np.maximum(fb_norm, 1e-12), 1.0)
        f_c = c.m * (r.acc + fb)
        f_c[2] += c.m * G

        # ---- desired attitude and thrust (flat maps, Appendix A) ----
        psi_c = r.q[0]
        phi_c = self._roll_command(f_c, psi_c, va, r.q[1], state["phi"])
        # project the force on the roll plane of phi_c (exactly f_c where phi_c is the flat roll)
        cps, sps = np.cos(psi_c), np.sin(psi_c)
        cph, sph = np.cos(phi_c), np.sin(phi_c)
        f1x = cps * f_c[0] + sps * f_c[1]
        f1y = -sps * f_c[0] + cps * f_c[1]
        f2z = -sph * f1y + cph * f_c[2]
        f2z = np.where(np.abs(f2z) < 1e-9, 1e-9, f2z)
        f_roll = np.array([cps * f1x + sps * sph * f2z, sps * f1x - cps * sph * f2z, cph * f2z])
        _, theta_c, thrust = attitude_thrust_from_force(
            f_roll.T, psi_c, va.T, c, phi_prev=phi_c, theta_prev=state["theta"])
        ok = np.isfinite(phi_c) & np.isfinite(theta_c)
        phi_c = np.where(ok, phi_c, state["phi"])
        theta_c = np.where(ok, theta_c, state["theta"])
        thrust = np.where(np.isfinite(thrust), thrust, 0.0)
        state["phi"][...] = phi_c
        state["theta"][...] = theta_c
        Rc = euler_to_rotation(psi_c, phi_c, theta_c)

        # ---- attitude loop (Eq. control_tau) ----
        e_r = rotation_error(Rc, R)
        # carry the reference rates from the commanded into the current body frame
        E = transpose_matmul3(R, Rc)                       # R^T Rc
        w_d = matvec3(E, r.omega)
        wd_d = matvec3(E, r.omega_dot)
        cross_w = np.array([w[1] * w_d[2] - w[2] * w_d[1], w[2] * w_d[0] - w[0] * w_d[2],
                            w[0] * w_d[1] - w[1] * w_d[0]])
        free_q = state["sat_elevon"] == 0.0
        gq = state["gamma_q"]
        gq += np.where(free_q, dt * e_r, 0.0)
        lim_q = st.max_integral_ang_acc / np.maximum(kq_i, 1e-12)
        np.clip(gq, -lim_q, lim_q, out=gq)
        alpha_c = wd_d - cross_w - kq_d * (w - w_d) - kq_p * e_r - kq_i * gq
        J = self._inertia
        Jw = J * w
        tau_c = J * alpha_c + np.array([w[1] * Jw[2] - w[2] * Jw[1], w[2] * Jw[0] - w[0] * Jw[2],
                                        w[0] * Jw[1] - w[1] * Jw[0]])

        # ---- allocation (Eq. invDyn) and saturation ----
        v_loc = np.array([R[0, i] * va[0] + R[1, i] * va[1] + R[2, i] * va[2] for i in range(3)])
        trim = self.trim_deflection(v_loc)
        v_loc[0] = np.maximum(v_loc[0], st.min_forward_speed)
        u = inputs_from_torque(tau_c.T, thrust, v_loc.T, c).T + self._trim_rows(trim)
        u = np.nan_to_num(u, nan=0.0, posinf=1e6, neginf=-1e6)
        sat = np.clip(u, self._u_lo, self._u_hi)
        state["sat_thrust"][...] = np.any(sat[0:2] != u[0:2], axis=0)
        state["sat_elevon"][...] = np.any(sat[2:4] != u[2:4], axis=0)
        state["acc_limited"][...] = limited
        state["u_applied"][...] = sat
        state["trim"][...] = trim
        return sat

    def _command_compiled(self, meas: Measurement, ref: ReferenceSample,
                          ref_next: ReferenceSample, gains: np.ndarray,
                          state: dict[str, np.ndarray]) -> np.ndarray:
        """:meth:`command` by the compiled loop (the same numbers, bit for bit).

        Every array goes in C-contiguous (views are copied, and the state's copies
        written back), so the loop is compiled for one signature only.
        """
        r = ref_next if self.settings.delay_compensation else ref
        c = np.ascontiguousarray
        st = {k: c(state[k], dtype=float) for k in _STATE_KEYS}
        out = np.empty((4, gains.shape[1]))
        controller_kernel.command_rows(
            c(meas.p, dtype=float), c(meas.R, dtype=float), c(meas.v, dtype=float),
            c(meas.omega, dtype=float), c(meas.v_air, dtype=float),
            c(r.p, dtype=float), c(r.q, dtype=float), c(r.v, dtype=float),
            c(r.omega, dtype=float), c(r.acc, dtype=float), c(r.omega_dot, dtype=float),
            c(gains, dtype=float), *(st[k] for k in _STATE_KEYS), self._model_row,
            self._settings_row, self._u_lo_row, self._u_hi_row, out)
        for k in _STATE_KEYS:
            if st[k] is not state[k]:
                state[k][...] = st[k]
        return out

