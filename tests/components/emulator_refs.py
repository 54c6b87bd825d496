"""Analytic reference manoeuvres for the emulator and controller tests (no trajectory OCP)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from daimyo_mdao.components.trajectory.analytic import reference_from_flat_output


def flat_reference(sigma, T: float, coefficients, n_nodes: int = 301, mission: str = "custom"):
    """Reference from a CasADi flat output ``sigma(t) -> (x, y, z, psi)`` (exact derivatives)."""
    t = ca.SX.sym("t")
    s = sigma(t)
    ders = [s]
    for _ in range(4):
        ders.append(ca.jacobian(ders[-1], t))
    f = ca.Function("sigma", [t], ders)
    tt = np.linspace(0.0, T, n_nodes)
    vals = [np.array(v).reshape(4, n_nodes).T for v in f.map(n_nodes)(tt.reshape(1, -1))]
    pos, vel, acc, jerk, snap = (v[:, :3] for v in vals)
    psi, psi_d, psi_dd = vals[0][:, 3], vals[1][:, 3], vals[2][:, 3]
    return reference_from_flat_output(tt, pos, vel, acc, jerk, snap, psi, psi_d, psi_dd,
                                      coefficients, mission)


def accelerating_turn(coefficients, T: float = 4.0):
    """Banked turn of radius 60 m, speeding up from 20 to 24 m/s, heading along the path."""
    R, v0, a = 60.0, 20.0, 1.0

    def sigma(t):
        s = v0 * t + 0.5 * a * t**2
        ang = s / R
        return ca.vertcat(R * ca.sin(ang), R * (1 - ca.cos(ang)), 100.0 + 0 * t, ang)

    return flat_reference(sigma, T, coefficients, mission="turn")


def climbing_weave(coefficients, T: float = 3.5):
    """Cruise with a gentle climb and a lateral weave, heading along the velocity."""
    def sigma(t):
        x = 25.0 * t
        y = 4.0 * (1 - ca.cos(1.2 * t))
        z = 100.0 + 3.0 * (1 - ca.cos(0.9 * t))
        psi = ca.atan2(4.0 * 1.2 * ca.sin(1.2 * t), 25.0)
        return ca.vertcat(x, y, z, psi)

    return flat_reference(sigma, T, coefficients, mission="cruise")


def transition(coefficients, T: float = 3.0):
    """Climb-out from 12 m/s to 24 m/s forward flight (a gentle take-off-like transition)."""
    def sigma(t):
        s = t / T
        x = 12.0 * t + 2.0 * T * s**3
        z = 20.0 + 6.0 * t - 3.0 * T * s**2 + T * s**3
        return ca.vertcat(x, 0 * t, z, 0 * t)

    return flat_reference(sigma, T, coefficients, mission="takeoff")
