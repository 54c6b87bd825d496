"""The cascaded controller's command as one compiled loop over the flights.

:meth:`~daimyo_mdao.components.flight.controller.CascadedController.command` is some
three hundred elementwise NumPy operations on ``(n,)`` rows per control period (the
one-period prediction, the position loop, two flat maps, the attitude loop and the
allocation); as NumPy passes each costs a call and a temporary, which at the emulator's
batch sizes is most of the controller's time. :func:`command_rows` does the same
operations flight by flight, compiled by Numba, in the NumPy form's order, without fused
multiply-adds or reassociation (Numba's default floating-point semantics) and with the
same elementary functions (``sin``, ``cos``, ``atan2`` and ``sqrt`` of the C library,
which NumPy calls too on processors without AVX-512), so every command is bit for bit the
NumPy form's. ``tests/components/test_controller_kernel.py`` keeps the NumPy form as its
reference, on random states and on whole flights. Without Numba the NumPy form runs.

NumPy's semantics that the loop keeps: ``np.round`` rounds half to even (``np.rint``),
``np.maximum``/``np.clip`` propagate NaN, ``np.where`` evaluates both branches (only the
chosen value matters), and a division by zero gives ``inf``/``nan`` instead of raising
(``error_model="numpy"``).
"""

from __future__ import annotations

import math

import numpy as np

from daimyo_mdao.components.trajectory.lf_model import COS_ATTACHED, COS_STALLED, SPEED_FLOOR_SQ
from daimyo_mdao.jit import AVAILABLE as _NUMBA
from daimyo_mdao.jit import cached_njit as _jit

__all__ = ["AVAILABLE", "SETTING_FIELDS", "command_rows"]

#: Whether Numba imported (the compiled loop exists).
AVAILABLE = _NUMBA

#: Order of the settings vector handed to :func:`command_rows`.
SETTING_FIELDS: tuple[str, ...] = (
    "dt", "delay_compensation", "use_air_data", "min_forward_speed", "max_integral_acc",
    "max_feedback_acc", "max_integral_ang_acc", "elevon_trim", "trim_alpha", "trim_slope",
    "fade_lo", "fade_hi", "elevon_limit", "G",
)

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_COS_SPAN = COS_ATTACHED - COS_STALLED


@_jit(error_model="numpy")
def _nmax(a, b):  # pragma: no cover - compiled
    """``np.maximum`` of two floats (NaN if either is NaN)."""
    if a != a or b != b:
        return a + b
    return a if a >= b else b


@_jit(error_model="numpy")
def _clip(a, lo, hi):  # pragma: no cover - compiled
    """``np.clip`` of a float (NaN stays NaN)."""
    if a != a:
        return a
    if a < lo:
        return lo
    if a > hi:
        return hi
    return a


@_jit(error_model="numpy")
def _torque(vxs, t1, t2, d1, d2, k_phi, k_theta, k_psi, lt_y, kappa, k_mut):  # pragma: no cover
    """:func:`~daimyo_mdao.components.trajectory.lf_model.lf_torque` of one flight."""
    p1 = 0.5 * (t1 + abs(t1))
    p2 = 0.5 * (t2 + abs(t2))
    anti = kappa * (p1 * d2 - p2 * d1)
    sym = kappa * (p2 * d1 + p1 * d2)
    tau_x = k_phi * vxs * (d2 - d1) + k_phi * anti
    tau_y = k_theta * vxs * (d1 + d2) + k_theta * sym + k_mut * (t1 + t2)
    tau_z = k_psi * vxs * (d2 - d1) + k_psi * anti + lt_y * (t2 - t1)
    return tau_x, tau_y, tau_z


@_jit(error_model="numpy")
def _suction(vx, vz, ks):  # pragma: no cover - compiled
    """``K_S attached_share(vx, vz) vz^2`` of one flight (``lf_model.lf_chordwise_force``)."""
    s = _clip((vx / math.sqrt(vx * vx + vz * vz + SPEED_FLOOR_SQ) - COS_STALLED) / _COS_SPAN,
              0.0, 1.0)
    return ks * (s * s * (3.0 - 2.0 * s)) * (vz * vz)


@_jit(error_model="numpy")
def _rates(R, v0, v1, v2, w0, w1, w2, u0, u1, u2, u3, mv):  # pragma: no cover - compiled
    """``CascadedController._rates`` of one flight: acceleration and angular acceleration."""
    m, ixx, iyy, izz, lty, kl, kd, kphi, ktheta, kpsi, kappa, kmut, ks, g = (
        mv[0], mv[1], mv[2], mv[3], mv[4], mv[5], mv[6], mv[7], mv[8], mv[9], mv[10], mv[11],
        mv[12], mv[13])
    l0 = R[0, 0] * v0 + R[1, 0] * v1 + R[2, 0] * v2
    l1 = R[0, 1] * v0 + R[1, 1] * v1 + R[2, 1] * v2
    l2 = R[0, 2] * v0 + R[1, 2] * v1 + R[2, 2] * v2
    speed = math.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
    vxs = l0 * speed
    f_a = -kd * vxs
    if ks != 0.0:
        f_a = f_a + _suction(l0, l2, ks)
    f_x = u0 + u1 + f_a
    f_z = -kl * l2 * speed
    a0 = (R[0, 0] * f_x + R[0, 2] * f_z) / m
    a1 = (R[1, 0] * f_x + R[1, 2] * f_z) / m
    a2 = (R[2, 0] * f_x + R[2, 2] * f_z) / m
    a2 -= g
    t0, t1, t2 = _torque(vxs, u0, u1, u2, u3, kphi, ktheta, kpsi, lty, kappa, kmut)
    j0w, j1w, j2w = ixx * w0, iyy * w1, izz * w2
    b0 = (t0 - (w1 * j2w - w2 * j1w)) / ixx
    b1 = (t1 - (w2 * j0w - w0 * j2w)) / iyy
    b2 = (t2 - (w0 * j1w - w1 * j0w)) / izz
    return a0, a1, a2, b0, b1, b2


@_jit(error_model="numpy")
def _rotate(R, x, y, z, out):  # pragma: no cover - compiled
    """``CascadedController._rotate``: ``out = R exp(hat(rv))`` by Rodrigues' formula."""
    ang = math.sqrt(x * x + y * y + z * z)
    if ang > 1e-9:
        a = math.sin(ang) / _nmax(ang, 1e-12)
        b = (1.0 - math.cos(ang)) / _nmax(ang * ang, 1e-24)
    else:
        a = 1.0
        b = 0.5
    bxy, bxz, byz = b * x * y, b * x * z, b * y * z
    bxx, byy, bzz = b * x * x, b * y * y, b * z * z
    ax, ay, az = a * x, a * y, a * z
    e00, e01, e02 = 1.0 - byy - bzz, bxy - az, bxz + ay
    e10, e11, e12 = bxy + az, 1.0 - bxx - bzz, byz - ax
    e20, e21, e22 = bxz - ay, byz + ax, 1.0 - bxx - byy
    for i in range(3):
        r0, r1, r2 = R[i, 0], R[i, 1], R[i, 2]
        out[i, 0] = r0 * e00 + r1 * e10 + r2 * e20
        out[i, 1] = r0 * e01 + r1 * e11 + r2 * e21
        out[i, 2] = r0 * e02 + r1 * e12 + r2 * e22


@_jit(error_model="numpy")
def _principal_roll(f0, f1, f2, psi):  # pragma: no cover - compiled
    """:func:`~daimyo_mdao.components.trajectory.flat_maps.principal_roll` of one force."""
    f1y = -math.sin(psi) * f0 + math.cos(psi) * f1
    phi0 = math.atan2(-f1y, f2)
    return phi0 - _PI * np.rint(phi0 / _PI)


@_jit(error_model="numpy")
def command_rows(p, R, v, w, va, rp, rq, rv, rw, racc, rwd, gains, gamma_p, gamma_q,
                 phi_state, theta_state, u_applied, trim_state, sat_thrust, sat_elevon,
                 acc_limited, model, settings, u_lo, u_hi, out):  # pragma: no cover - compiled
    """One control period of ``CascadedController.command`` for every flight.

    Parameters: the measurement ``p, v, w, va (3, n)``, ``R (3, 3, n)``; the reference
    the command is for (``ref_next`` with delay compensation, else ``ref``): ``rp, rq,
    rv, rw, racc, rwd (3, n)``; ``gains (6, n)``; the controller state (updated in
    place) ``gamma_p, gamma_q (3, n)``, ``phi_state, theta_state, trim_state,
    sat_thrust, sat_elevon, acc_limited (n,)``, ``u_applied (4, n)``; the model vector
    (``LFCoefficients.to_array()``, the order of
    :data:`~daimyo_mdao.components.trajectory.lf_model.MODEL_NAMES`), the settings vector
    (:data:`SETTING_FIELDS`),
    the input limits ``u_lo, u_hi (4,)``. Writes the saturated command to ``out (4, n)``.
    """
    m, ixx, iyy, izz, lty, kl, kd, kphi, ktheta, kpsi, kappa, kmut, ks = (
        model[0], model[1], model[2], model[3], model[4], model[5], model[6], model[7],
        model[8], model[9], model[10], model[11], model[12])
    dt = settings[0]
    delay = settings[1] != 0.0
    air = settings[2] != 0.0
    min_fwd, max_int, max_fb, max_int_ang = settings[3], settings[4], settings[5], settings[6]
    el_trim, trim_alpha, trim_slope = settings[7], settings[8], settings[9]
    fade_lo, fade_hi, el_lim, g = settings[10], settings[11], settings[12], settings[13]
    mv = np.empty(14)
    mv[:13] = model[:13]
    mv[13] = g
    mg = m * g
    f0_roll = 0.05 * m * g
    half_h = 0.5 * dt
    Rx = np.empty((3, 3))
    Rp = np.empty((3, 3))
    Rj = np.empty((3, 3))
    n = p.shape[1]
    for j in range(n):
        for a in range(3):
            for b in range(3):
                Rj[a, b] = R[a, b, j]
        if delay:
            # ---- one-period prediction with the applied input (explicit midpoint) ----
            trim0 = trim_state[j]
            u0 = u_applied[0, j] - 0.0
            u1 = u_applied[1, j] - 0.0
            u2 = u_applied[2, j] - trim0
            u3 = u_applied[3, j] - trim0
            va0, va1, va2 = va[0, j], va[1, j], va[2, j]
            w0, w1, w2 = w[0, j], w[1, j], w[2, j]
            a0, a1, a2, b0, b1, b2 = _rates(Rj, va0, va1, va2, w0, w1, w2, u0, u1, u2, u3, mv)
            vm0, vm1, vm2 = va0 + half_h * a0, va1 + half_h * a1, va2 + half_h * a2
            wm0, wm1, wm2 = w0 + half_h * b0, w1 + half_h * b1, w2 + half_h * b2
            _rotate(Rj, half_h * w0, half_h * w1, half_h * w2, Rp)
            am0, am1, am2, bm0, bm1, bm2 = _rates(Rp, vm0, vm1, vm2, wm0, wm1, wm2,
                                                  u0, u1, u2, u3, mv)
            x_p0 = p[0, j] + dt * (v[0, j] + half_h * a0)
            x_p1 = p[1, j] + dt * (v[1, j] + half_h * a1)
            x_p2 = p[2, j] + dt * (v[2, j] + half_h * a2)
            _rotate(Rj, dt * wm0, dt * wm1, dt * wm2, Rx)
            x_v0, x_v1, x_v2 = v[0, j] + dt * am0, v[1, j] + dt * am1, v[2, j] + dt * am2
            x_w0, x_w1, x_w2 = w0 + dt * bm0, w1 + dt * bm1, w2 + dt * bm2
            x_a0, x_a1, x_a2 = va0 + dt * am0, va1 + dt * am1, va2 + dt * am2
        else:
            x_p0, x_p1, x_p2 = p[0, j], p[1, j], p[2, j]
            for a in range(3):
                for b in range(3):
                    Rx[a, b] = Rj[a, b]
            x_v0, x_v1, x_v2 = v[0, j], v[1, j], v[2, j]
            x_w0, x_w1, x_w2 = w[0, j], w[1, j], w[2, j]
            x_a0, x_a1, x_a2 = va[0, j], va[1, j], va[2, j]
        if air:
            c0, c1, c2 = x_a0, x_a1, x_a2
        else:
            c0, c1, c2 = x_v0, x_v1, x_v2
        kq_p, kq_d, kq_i = gains[0, j], gains[1, j], gains[2, j]
        kp_p, kp_d, kp_i = gains[3, j], gains[4, j], gains[5, j]

        # ---- position loop (Eq. control_f) ----
        ep0, ep1, ep2 = x_p0 - rp[0, j], x_p1 - rp[1, j], x_p2 - rp[2, j]
        ev0, ev1, ev2 = x_v0 - rv[0, j], x_v1 - rv[1, j], x_v2 - rv[2, j]
        free_p = (sat_thrust[j] == 0.0) and (acc_limited[j] == 0.0)
        lim_p = max_int / _nmax(kp_i, 1e-12)
        gp0 = _clip(gamma_p[0, j] + (dt * ep0 if free_p else 0.0), -lim_p, lim_p)
        gp1 = _clip(gamma_p[1, j] + (dt * ep1 if free_p else 0.0), -lim_p, lim_p)
        gp2 = _clip(gamma_p[2, j] + (dt * ep2 if free_p else 0.0), -lim_p, lim_p)
        gamma_p[0, j], gamma_p[1, j], gamma_p[2, j] = gp0, gp1, gp2
        fb0 = -kp_d * ev0 - kp_p * ep0 - kp_i * gp0
        fb1 = -kp_d * ev1 - kp_p * ep1 - kp_i * gp1
        fb2 = -kp_d * ev2 - kp_p * ep2 - kp_i * gp2
        fb_norm = math.sqrt(fb0 * fb0 + fb1 * fb1 + fb2 * fb2)
        limited = fb_norm > max_fb
        scale = max_fb / _nmax(fb_norm, 1e-12) if limited else 1.0
        fb0, fb1, fb2 = fb0 * scale, fb1 * scale, fb2 * scale
        fc0 = m * (racc[0, j] + fb0)
        fc1 = m * (racc[1, j] + fb1)
        fc2 = m * (racc[2, j] + fb2)
        fc2 += mg

        # ---- commanded roll (CascadedController._roll_command) ----
        psi_c = rq[0, j]
        phi_ref = rq[1, j]
        phi_prev = phi_state[j]
        phi_p = _principal_roll(fc0, fc1, fc2, psi_c)
        phi_flat = phi_p + _PI * np.rint((phi_prev - phi_p) / _PI)
        f1y = -math.sin(psi_c) * fc0 + math.cos(psi_c) * fc1
        s2 = f1y * f1y + fc2 * fc2
        wgt = s2 / (s2 + f0_roll * f0_roll)
        d = phi_flat - phi_ref
        d = d - _PI * np.rint(d / _PI)
        phi_c = phi_ref + wgt * d
        if not math.isfinite(phi_c):
            phi_c = phi_prev

        # ---- the force on the roll plane, pitch and thrust (flat maps, Appendix A) ----
        cps, sps = math.cos(psi_c), math.sin(psi_c)
        cph, sph = math.cos(phi_c), math.sin(phi_c)
        f1x = cps * fc0 + sps * fc1
        f1y = -sps * fc0 + cps * fc1
        f2z = -sph * f1y + cph * fc2
        if abs(f2z) < 1e-9:
            f2z = 1e-9
        fr0 = cps * f1x + sps * sph * f2z
        fr1 = sps * f1x - cps * sph * f2z
        fr2 = cph * f2z
        phi_p = _principal_roll(fr0, fr1, fr2, psi_c)
        phi_m = phi_p + _PI * np.rint((phi_c - phi_p) / _PI)
        cph2, sph2 = math.cos(phi_m), math.sin(phi_m)
        g1x = cps * fr0 + sps * fr1
        g1y = -sps * fr0 + cps * fr1
        v1x = cps * c0 + sps * c1
        v1y = -sps * c0 + cps * c1
        g2z = -sph2 * g1y + cph2 * fr2
        v2z = -sph2 * v1y + cph2 * c2
        speed = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        a_ = g1x + kl * v1x * speed
        b_ = -(g2z + kl * v2z * speed)
        theta_c = math.atan2(b_, a_)
        thrust = ((-g2z - kd * v2z * speed) * math.sin(theta_c)
                  + (g1x + kd * v1x * speed) * math.cos(theta_c))
        if ks != 0.0:
            vlz = math.sin(theta_c) * v1x + math.cos(theta_c) * v2z
            thrust = thrust - _suction(math.cos(theta_c) * v1x - math.sin(theta_c) * v2z,
                                       vlz, ks)
        theta_c = theta_c + _TWO_PI * np.rint((theta_state[j] - theta_c) / _TWO_PI)
        if not (math.isfinite(phi_c) and math.isfinite(theta_c)):
            phi_c = phi_state[j]
            theta_c = theta_state[j]
        if not math.isfinite(thrust):
            thrust = 0.0
        phi_state[j] = phi_c
        theta_state[j] = theta_c

        # ---- commanded attitude (attitude.euler_to_rotation) ----
        cs, ss = math.cos(psi_c), math.sin(psi_c)
        cf, sf = math.cos(phi_c), math.sin(phi_c)
        ct, st = math.cos(theta_c), math.sin(theta_c)
        sfst = sf * st
        sfct = sf * ct
        q00, q01, q02 = cs * ct - ss * sfst, -ss * cf, cs * st + ss * sfct
        q10, q11, q12 = ss * ct + cs * sfst, cs * cf, ss * st - cs * sfct
        q20, q21, q22 = -cf * st, sf, cf * ct

        # ---- attitude loop (Eq. control_tau) ----
        # E = Rc^T R (rotation_error) and R^T Rc (the reference rates' frame)
        e21 = q02 * Rx[0, 1] + q12 * Rx[1, 1] + q22 * Rx[2, 1]
        e12 = q01 * Rx[0, 2] + q11 * Rx[1, 2] + q21 * Rx[2, 2]
        e02 = q00 * Rx[0, 2] + q10 * Rx[1, 2] + q20 * Rx[2, 2]
        e20 = q02 * Rx[0, 0] + q12 * Rx[1, 0] + q22 * Rx[2, 0]
        e10 = q01 * Rx[0, 0] + q11 * Rx[1, 0] + q21 * Rx[2, 0]
        e01 = q00 * Rx[0, 1] + q10 * Rx[1, 1] + q20 * Rx[2, 1]
        er0, er1, er2 = 0.5 * (e21 - e12), 0.5 * (e02 - e20), 0.5 * (e10 - e01)
        t00 = Rx[0, 0] * q00 + Rx[1, 0] * q10 + Rx[2, 0] * q20
        t01 = Rx[0, 0] * q01 + Rx[1, 0] * q11 + Rx[2, 0] * q21
        t02 = Rx[0, 0] * q02 + Rx[1, 0] * q12 + Rx[2, 0] * q22
        t10 = Rx[0, 1] * q00 + Rx[1, 1] * q10 + Rx[2, 1] * q20
        t11 = Rx[0, 1] * q01 + Rx[1, 1] * q11 + Rx[2, 1] * q21
        t12 = Rx[0, 1] * q02 + Rx[1, 1] * q12 + Rx[2, 1] * q22
        t20 = Rx[0, 2] * q00 + Rx[1, 2] * q10 + Rx[2, 2] * q20
        t21 = Rx[0, 2] * q01 + Rx[1, 2] * q11 + Rx[2, 2] * q21
        t22 = Rx[0, 2] * q02 + Rx[1, 2] * q12 + Rx[2, 2] * q22
        o0, o1, o2 = rw[0, j], rw[1, j], rw[2, j]
        wd0 = t00 * o0 + t01 * o1 + t02 * o2
        wd1 = t10 * o0 + t11 * o1 + t12 * o2
        wd2 = t20 * o0 + t21 * o1 + t22 * o2
        o0, o1, o2 = rwd[0, j], rwd[1, j], rwd[2, j]
        wdd0 = t00 * o0 + t01 * o1 + t02 * o2
        wdd1 = t10 * o0 + t11 * o1 + t12 * o2
        wdd2 = t20 * o0 + t21 * o1 + t22 * o2
        cw0 = x_w1 * wd2 - x_w2 * wd1
        cw1 = x_w2 * wd0 - x_w0 * wd2
        cw2 = x_w0 * wd1 - x_w1 * wd0
        free_q = sat_elevon[j] == 0.0
        lim_q = max_int_ang / _nmax(kq_i, 1e-12)
        gq0 = _clip(gamma_q[0, j] + (dt * er0 if free_q else 0.0), -lim_q, lim_q)
        gq1 = _clip(gamma_q[1, j] + (dt * er1 if free_q else 0.0), -lim_q, lim_q)
        gq2 = _clip(gamma_q[2, j] + (dt * er2 if free_q else 0.0), -lim_q, lim_q)
        gamma_q[0, j], gamma_q[1, j], gamma_q[2, j] = gq0, gq1, gq2
        al0 = wdd0 - cw0 - kq_d * (x_w0 - wd0) - kq_p * er0 - kq_i * gq0
        al1 = wdd1 - cw1 - kq_d * (x_w1 - wd1) - kq_p * er1 - kq_i * gq1
        al2 = wdd2 - cw2 - kq_d * (x_w2 - wd2) - kq_p * er2 - kq_i * gq2
        j0w, j1w, j2w = ixx * x_w0, iyy * x_w1, izz * x_w2
        tc0 = ixx * al0 + (x_w1 * j2w - x_w2 * j1w)
        tc1 = iyy * al1 + (x_w2 * j0w - x_w0 * j2w)
        tc2 = izz * al2 + (x_w0 * j1w - x_w1 * j0w)

        # ---- allocation (Eq. invDyn), trim schedule and saturation ----
        l0 = Rx[0, 0] * c0 + Rx[1, 0] * c1 + Rx[2, 0] * c2
        l1 = Rx[0, 1] * c0 + Rx[1, 1] * c1 + Rx[2, 1] * c2
        l2 = Rx[0, 2] * c0 + Rx[1, 2] * c1 + Rx[2, 2] * c2
        base = el_trim
        if trim_slope != 0.0:
            sp = math.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
            fade = _clip((sp - fade_lo) / (fade_hi - fade_lo), 0.0, 1.0)
            dev = math.atan2(-l2, l0) - trim_alpha
            dev = dev - _TWO_PI * np.rint(dev / _TWO_PI)
            base = base + fade * trim_slope * dev
        trim = _clip(base, -el_lim, el_lim)
        l0 = _nmax(l0, min_fwd)
        vxs = l0 * math.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
        diff = (kpsi / kphi * tc0 - tc2) / (2.0 * lty)
        t1 = 0.5 * thrust + diff
        t2 = 0.5 * thrust - diff
        rx_ = tc0 / kphi
        ry_ = (tc1 - kmut * thrust) / ktheta
        w1_ = vxs + kappa * (0.5 * (t2 + abs(t2)))
        w2_ = vxs + kappa * (0.5 * (t1 + abs(t1)))
        cmd0 = t1 + 0.0
        cmd1 = t2 + 0.0
        cmd2 = (ry_ - rx_) / (2 * w1_) + trim
        cmd3 = (rx_ + ry_) / (2 * w2_) + trim
        sat_t = False
        sat_e = False
        for i in range(4):
            ui = cmd0 if i == 0 else (cmd1 if i == 1 else (cmd2 if i == 2 else cmd3))
            if ui != ui:
                ui = 0.0
            elif ui == np.inf:
                ui = 1e6
            elif ui == -np.inf:
                ui = -1e6
            si = _clip(ui, u_lo[i], u_hi[i])
            if si != ui:
                if i < 2:
                    sat_t = True
                else:
                    sat_e = True
            out[i, j] = si
            u_applied[i, j] = si
        sat_thrust[j] = 1.0 if sat_t else 0.0
        sat_elevon[j] = 1.0 if sat_e else 0.0
        acc_limited[j] = 1.0 if limited else 0.0
        trim_state[j] = trim
