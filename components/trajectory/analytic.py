"""References from analytic flat outputs through the flat maps (tests, benchmarks, studies).

The optimised references come from the trajectory OCP; these build a
:class:`~daimyo_mdao.components.trajectory.reference.ReferenceTrajectory` from any
smooth flat output, e.g. the cubic Hermite polynomials of the pre-problem.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from daimyo_mdao.components.trajectory.reference import ReferenceTrajectory


def reference_from_flat_output(
    t: np.ndarray, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, jerk: np.ndarray,
    snap: np.ndarray, psi: np.ndarray, psi_dot: np.ndarray, psi_ddot: np.ndarray,
    coefficients: Any, mission: str = "custom",
) -> ReferenceTrajectory:
    """State, input and derivatives along a flat output through the flat maps (Appendix A).

    Parameters
    ----------
    t : ndarray
        ``(N,)`` node times from 0 to T [s].
    pos, vel, acc, jerk, snap : ndarray
        ``(N, 3)`` position and its first four derivatives.
    psi, psi_dot, psi_ddot : ndarray
        ``(N,)`` yaw and its first two derivatives.
    coefficients : LFCoefficients
        Low-fidelity model.
    mission : str
        Name.

    Returns
    -------
    ReferenceTrajectory
    """
    from daimyo_mdao.components.trajectory.flat_casadi import flat_to_state_input

    xi, u, extras = flat_to_state_input(pos, vel, acc, jerk, snap, psi, psi_dot, psi_ddot,
                                        coefficients, full=True)
    t = np.asarray(t, dtype=float)
    thrust = u[:, 0] + u[:, 1]
    integral = float(np.sum(0.5 * np.diff(t) * (thrust[1:] + thrust[:-1])))
    return ReferenceTrajectory(mission=mission, t=t, xi=xi, u=u, acc=np.asarray(acc, dtype=float),
                         omega_dot=extras["omega_dot"], T=float(t[-1]),
                         thrust_integral=integral)


def hermite_reference(
    p0: Sequence[float], v0: Sequence[float], p1: Sequence[float], v1: Sequence[float],
    T: float, coefficients: Any, psi0: float = 0.0, psi1: float = 0.0,
    psi_dot0: float = 0.0, psi_dot1: float = 0.0, n_nodes: int = 201,
    mission: str = "custom",
) -> ReferenceTrajectory:
    """Build a reference along cubic Hermite flat outputs between boundary states.

    The paper's boundary-condition pre-problem (Eq. bc) uses such third-order
    polynomials for ``sigma = (x, y, z, psi)``; they make smooth, non-steady
    test manoeuvres without the trajectory optimiser.

    Parameters
    ----------
    p0, v0, p1, v1 : sequence of float
        Position and velocity at ``t = 0`` and ``t = T`` (global).
    T : float
        Duration [s].
    coefficients : LFCoefficients
        Low-fidelity model.
    psi0, psi1, psi_dot0, psi_dot1 : float
        Yaw and yaw rate at both ends.
    n_nodes : int
        Time nodes.
    mission : str
        Name.

    Returns
    -------
    ReferenceTrajectory
    """
    t = np.linspace(0.0, float(T), int(n_nodes))
    s = t / T
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, \
        s**3 - s**2
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    e00, e10, e01, e11 = 12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2
    f00, f10, f01, f11 = 12.0, 6.0, -12.0, 6.0

    def cubic(a0, b0, a1, b1):
        a0, b0, a1, b1 = (np.asarray(x, dtype=float) for x in (a0, b0, a1, b1))
        val = np.outer(h00, a0) + np.outer(h10, T * b0) + np.outer(h01, a1) + np.outer(h11, T * b1)
        d1 = (np.outer(d00, a0) + np.outer(d10, T * b0) + np.outer(d01, a1)
              + np.outer(d11, T * b1)) / T
        d2 = (np.outer(e00, a0) + np.outer(e10, T * b0) + np.outer(e01, a1)
              + np.outer(e11, T * b1)) / T**2
        d3 = np.ones_like(t)[:, None] * (f00 * a0 + f10 * T * b0 + f01 * a1 + f11 * T * b1) / T**3
        return val, d1, d2, d3

    pos, vel, acc, jerk = cubic(p0, v0, p1, v1)
    yaw, yaw_d, yaw_dd, _ = cubic([psi0], [psi_dot0], [psi1], [psi_dot1])
    return reference_from_flat_output(t, pos, vel, acc, jerk, np.zeros_like(pos), yaw[:, 0],
                                      yaw_d[:, 0], yaw_dd[:, 0], coefficients, mission)
