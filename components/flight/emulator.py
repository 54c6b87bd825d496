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
  are evaluated at the stage times (:meth:`Emulator.integrate_period`, which a
  subclass may override, e.g. with an adaptive reference integrator). Against 4
  substeps, 128 HF flights each of the baseline and of a stable Sobol design (8
  samples, 4 gain sets, all missions) change their thrust integral by at most
  0.075 % (0.005 % summed over the missions, far below the Monte Carlo spread),
  their state-error integral by 0.2 % and their crash set not at all; 2 substeps
  cost 1.5 times as much for 0.004 % (``tests/components/test_emulator.py``
  checks the default against its half step).
* **Irreducible stochasticity** eps: :class:`Disturbances` (module
  :mod:`~daimyo_mdao.components.flight.disturbances`, re-exported here; wind, turbulence,
  thrust, aerodynamic, mass, inertia and cog scatter, initial-state error,
  sensor noise), drawn with common random numbers: the realisation of sample
  ``s`` of mission ``m`` depends only on ``(seed, m, s)``, never on the design,
  the gains or the mission duration.
* **Crash detection** (:class:`CrashBounds`; the reasons for each bound are in
  :mod:`~daimyo_mdao.components.flight.failures`): a non-finite state, a ground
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
prefix of the arrays (finished missions cost nothing). Crashed flights ride on as
ghosts only until a quarter of the airborne flights are ghosts (and at least 64 fly):
then the crashed and the landed flights leave the arrays (order kept, so the prefix
rule holds), which changes no result (``record=True`` keeps every flight to the end).
With ``stop_failed_gain_sets`` a gain set's first crash also ends its other flights
(the control tuning, where the set has failed).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from daimyo_mdao.components.attitude import (
    euler_from_rotation,
    quaternion_from_rotvec,
    quaternion_multiply,
    quaternion_to_rotation,
    rotation_angle,
    rotation_error,
)
from daimyo_mdao.components.flight.disturbances import (
    Disturbances,
    DisturbanceSamples,
    _draw_cached,
)
from daimyo_mdao.components.flight.emulator_types import (
    AeroModel,
    Airframe,
    Controller,
    CrashBounds,
    EmulatorSettings,
    FlightResult,
    Measurement,
)
from daimyo_mdao.components.flight.plant import LFAeroModel, _derivative, _Plant, _state_from_xi
from daimyo_mdao.components.flight.reference_grid import (
    ReferenceGrid,
    ReferenceLike,
)
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.threads import blas_limit

#: Per-flight results of :meth:`Emulator._run` and their types.
_PER_FLIGHT: dict[str, type] = {
    "alive": bool, "reason": int, "crash_time": float, "thrust_integral": float,
    "state_error_integral": float, "input_rate_integral": float, "pos2": float,
    "att2": float, "pos_max": float, "att_max": float, "pos_final": float,
}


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
            mission_ids: Sequence[int] | None = None,
            stop_failed_gain_sets: bool = False) -> FlightResult:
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
        stop_failed_gain_sets : bool
            Stop every flight of a gain set as soon as one of its flights crashes
            (crash reason 6, "not flown: its gain set crashed", at that time); what
            the tuning needs, where a gain set fails when any of its flights does.
            The flights that do fly are the same as without it.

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
        with np.errstate(all="ignore"), blas_limit(self.settings.blas_threads):
            out = self._run(grid, ds, plant, mission, pair, steps, n_active, n_alive_k, K,
                            record, gain_id, bool(stop_failed_gain_sets))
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
        return FlightResult(success=success, **res, n_flight_steps=int(out["n_integrated"]),
                            t=t_list, xi=xi_list, u=u_list, v_air=va_list)

    # ----------------------------------------------------------------------------------
    def state_derivative(self, x: np.ndarray, u: np.ndarray, gust: np.ndarray,
                         plant: _Plant) -> np.ndarray:
        """Time derivative of the internal state of some flights (the rigid body, Eq. rbd).

        Parameters
        ----------
        x : ndarray, shape (13, n)
            Internal state: position, unit quaternion (local to global), global
            velocity, body rates.
        u : ndarray, shape (4, n)
            Applied inputs ``T1 T2 [N] delta1 delta2 [rad]``.
        gust : ndarray, shape (3, n)
            Turbulence velocity (global) [m/s].
        plant : _Plant
            The flights' parameters, as :meth:`integrate_period` receives them.

        Returns
        -------
        ndarray, shape (13, n)
        """
        return _derivative(x, u, gust, self.aero, plant)

    def integrate_period(self, x: np.ndarray, u0: np.ndarray, du: np.ndarray, g0: np.ndarray,
                         dg: np.ndarray, fraction: np.ndarray, plant: _Plant) -> np.ndarray:
        """Advance the flights over one control period: classical RK4 (overridable).

        The emulator calls this once per control period with the flights still
        flying; a subclass may override it to integrate the same right-hand side
        (:meth:`state_derivative`) another way, e.g. an adaptive reference
        integrator for accuracy checks. Over the period the applied input and the
        turbulence ramp linearly: at ``t_k + s dt`` they are ``u0 + s du`` and
        ``g0 + s dg``. This implementation takes ``settings.substeps`` Runge-Kutta 4
        steps of the whole batch and renormalises the quaternion after each.

        Parameters
        ----------
        x : ndarray, shape (13, n)
            Internal state at ``t_k`` (see :meth:`state_derivative`); not modified.
        u0, du : ndarray, shape (4, n)
            Applied input at ``t_k`` and its change over a full period.
        g0, dg : ndarray, shape (3, n)
            Turbulence velocity at ``t_k`` and its change over a full period.
        fraction : ndarray, shape (n,)
            Part of the period flown: 1, except in a mission's last period, which
            ends at its duration ``T``.
        plant : _Plant
            The flights' parameters (internal; ``plant.select(idx)`` picks flights
            along the last axis); pass it on to :meth:`state_derivative`.

        Returns
        -------
        ndarray, shape (13, n)
            Internal state at ``t_k + fraction * dt``, with a unit quaternion.
        """
        dt = self.settings.dt
        sub = int(self.settings.substeps)
        aero = self.aero
        wk = fraction
        xs = x.copy()
        partial = bool(np.any(wk < 1.0))
        h = wk * (dt / sub) if partial else dt / sub
        for j in range(sub):
            s0, sm, s1 = j / sub, (j + 0.5) / sub, (j + 1.0) / sub
            if partial:
                s0, sm, s1 = s0 * wk, sm * wk, s1 * wk
            ua, um, ub = u0 + s0 * du, u0 + sm * du, u0 + s1 * du
            ga, gm, gb = g0 + s0 * dg, g0 + sm * dg, g0 + s1 * dg
            k1 = _derivative(xs, ua, ga, aero, plant)
            k2 = _derivative(xs + (0.5 * h) * k1, um, gm, aero, plant)
            k3 = _derivative(xs + (0.5 * h) * k2, um, gm, aero, plant)
            k4 = _derivative(xs + h * k3, ub, gb, aero, plant)
            xs += (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
            qn = np.sqrt(np.sum(xs[3:7] * xs[3:7], axis=0))
            xs[3:7] /= qn
        return xs

    # ----------------------------------------------------------------------------------
    def _run(self, grid: ReferenceGrid, ds: DisturbanceSamples, plant: _Plant,
             mission: np.ndarray, pair: np.ndarray, steps: np.ndarray, n_active: np.ndarray,
             n_alive_k: np.ndarray, K: np.ndarray, record: bool, gain_id: np.ndarray,
             stop_gain_sets: bool) -> dict[str, np.ndarray]:
        dt = grid.dt
        n = mission.size
        n_total = n
        mission_all = mission
        k_max = int(steps.max())
        bounds = self.bounds
        foh = self.settings.hold == "foh"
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
        u_lo = self.settings.limits.lower[:, None]
        u_hi = self.settings.limits.upper[:, None]
        u_prev = np.clip(np.array(u0, dtype=float), u_lo, u_hi)

        # per-flight arrays in the current order (flights that crashed or landed are
        # dropped from them now and then, below); perm maps them to the flights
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
        perm = np.arange(n)
        done = {key: np.zeros(n_total, dtype=dt_) for key, dt_ in _PER_FLIGHT.items()}
        done["crash_time"][:] = np.nan
        n_integrated = 0

        def flush(perm: np.ndarray, *values: np.ndarray) -> None:
            # the current per-flight results, in _PER_FLIGHT's order, to their flights
            for key, val in zip(_PER_FLIGHT, values):
                done[key][perm] = val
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
                if stop_gain_sets:
                    # the gain set has failed: its other flights need not fly on
                    stop = np.isin(gain_id[:na], gain_id[idx]) & alive[:na]
                    alive[:na][stop] = False
                    reason[:na][stop] = 6
                    crash_t[:na][stop] = k * dt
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
            if not record and nk >= 64 and np.count_nonzero(~alive[:nk]) >= nk // 4:
                # drop crashed flights (ghosts) and finished ones from the arrays
                keep = np.nonzero(alive & (steps > k))[0]
                flush(perm, alive, reason, crash_t, thrust, serr, urate, pos2, att2, pos_max,
                      att_max, pos_final)
                (alive, reason, crash_t, thrust, serr, urate, pos2, att2, pos_max, att_max,
                 pos_final, e2_prev, mission, pair, steps, gain_id, perm) = (
                    a[keep] for a in (alive, reason, crash_t, thrust, serr, urate, pos2, att2,
                                      pos_max, att_max, pos_final, e2_prev, mission, pair,
                                      steps, gain_id, perm))
                x, u_prev, K = x[:, keep], u_prev[:, keep], K[:, keep]
                R = R[:, :, keep]
                weights = weights[:, keep]
                cstate = {key: val[..., keep] for key, val in cstate.items()}
                plant = plant.select(keep)
                n = keep.size
                n_active = np.array([(steps > j).sum() for j in range(k_max + 1)])
                n_alive_k = np.array([(steps >= j).sum() for j in range(k_max + 1)])
                nk = na = int(n_active[k])
                if nk == 0:
                    break
                ref = grid.sample(k, mission[:na])
            n_integrated += nk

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
            u_new = np.clip(np.nan_to_num(u_new, nan=0.0), u_lo, u_hi)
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

            # ---- integrate the period (the last one ends at T) ----
            P = plant if nk == n else plant.view(nk)
            g0 = ds.gust[k][:, pr]
            dg = ds.gust[k + 1][:, pr] - g0
            x[:, :nk] = self.integrate_period(x[:, :nk], u0, du, g0, dg, wk, P)
            u_prev[:, :nk] = u_new

        flush(perm, alive, reason, crash_t, thrust, serr, urate, pos2, att2, pos_max, att_max,
              pos_final)
        n_samp = grid.n_steps[mission_all] + 1
        return {
            "alive": done["alive"], "crash_reason": done["reason"],
            "crash_time": done["crash_time"],
            "thrust_integral": done["thrust_integral"],
            "state_error_integral": done["state_error_integral"],
            "input_rate_integral": done["input_rate_integral"],
            "rms_position_error": np.sqrt(done["pos2"] / n_samp),
            "max_position_error": done["pos_max"],
            "rms_attitude_error": np.sqrt(done["att2"] / n_samp),
            "max_attitude_error": done["att_max"],
            "final_position_error": done["pos_final"],
            "n_integrated": n_integrated,
            **({"xi": np.moveaxis(rec_xi, 2, 0), "u": np.moveaxis(rec_u, 2, 0),
                "v_air": np.moveaxis(rec_va, 2, 0)} if record else {}),
        }


def build_emulator(coefficients: Any, airframe: Airframe, surrogates: Any | None = None,
                   trim: Any | None = None, disturbances: Disturbances | None = None,
                   settings: EmulatorSettings | None = None, bounds: CrashBounds | None = None,
                   controller_settings: Any | None = None) -> Emulator:
    """Build the reality emulator of one design the way every flight block does.

    Parameters
    ----------
    coefficients : LFCoefficients
        The design's low-fidelity model (the controller's model; the plant too
        without ``surrogates``).
    airframe : Airframe
        The flown vehicle.
    surrogates : AeroSurrogates, optional
        The HF kriging surrogates of AVL (the reality emulator's plant); None: the
        low-fidelity phi-theory model as the plant.
    trim : AeroResult or mapping, optional
        The aero block's trim schedule (``controller.TRIM_INPUTS``); None: no trim.
    disturbances : Disturbances, optional
        Stochasticity (default: the documented defaults).
    settings : EmulatorSettings, optional
        Control rate, integration, actuator limits.
    bounds : CrashBounds, optional
        Crash detection.
    controller_settings : ControllerSettings, optional
        Controller options.

    Returns
    -------
    Emulator
    """
    from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel
    from daimyo_mdao.components.flight.controller import CascadedController, trim_kwargs

    settings = EmulatorSettings() if settings is None else settings
    aero = (LFAeroModel(coefficients) if surrogates is None
            else KrigingAeroModel(surrogates, kernel=settings.kriging_kernel))
    if settings.stall and surrogates is not None:
        from daimyo_mdao.components.aero.stall import StalledAero

        aero = StalledAero(aero, float(coefficients.K_D))
    ctrl = CascadedController(coefficients, dt=settings.dt, settings=controller_settings,
                              limits=settings.limits,
                              **(trim_kwargs(trim) if trim is not None else {}))
    return Emulator(aero, airframe, ctrl, disturbances, settings, bounds)
