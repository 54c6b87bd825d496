"""Reference trajectories for the emulator: resampling on the control grid, analytic references.

:class:`ReferenceGrid` samples the references of several missions on the 100 Hz
control grid (what the controller reads each period);
:func:`reference_from_flat_output` and :func:`hermite_reference` build
references from analytic flat outputs through the flat maps of Appendix A
(tests, benchmarks and studies; the optimised references come from
``flat_ocp``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from daimyo_mdao.components.attitude import euler_to_rotation
from daimyo_mdao.errors import BadInputError

__all__ = ["FlatReference", "ReferenceGrid", "ReferenceLike", "ReferenceSample",
           "hermite_reference", "reference_from_flat_output"]


class ReferenceLike(Protocol):
    """What the emulator reads from a reference trajectory (``flat_ocp.ReferenceTrajectory``)."""

    t: np.ndarray          # (N,) [s]
    xi: np.ndarray         # (N, 12)
    u: np.ndarray          # (N, 4)
    acc: np.ndarray        # (N, 3) global acceleration [m/s^2]
    omega_dot: np.ndarray  # (N, 3) body angular acceleration [rad/s^2]
    T: float               # duration [s]


class ReferenceSample(NamedTuple):
    """Reference quantities of every flight at one instant, component-first ``(k, n)``."""

    p: np.ndarray          #: (3, n) position
    q: np.ndarray          #: (3, n) yaw, roll, pitch (unwrapped)
    v: np.ndarray          #: (3, n) global velocity
    omega: np.ndarray      #: (3, n) body rates
    u: np.ndarray          #: (4, n) reference inputs
    acc: np.ndarray        #: (3, n) global acceleration
    omega_dot: np.ndarray  #: (3, n) body angular acceleration
    R: np.ndarray          #: (3, 3, n) reference attitude (local to global)


# channel layout of the gridded references
_CH_P, _CH_Q, _CH_V, _CH_W, _CH_U, _CH_A, _CH_WD = (
    slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 16), slice(16, 19),
    slice(19, 22))
_N_CH = 22


class ReferenceGrid:
    """Reference trajectories of several missions resampled on the control grid.

    Each channel is interpolated with a not-a-knot cubic spline through the
    reference nodes (Euler angles unwrapped first), sampled at
    ``t_k = min(k dt, T)`` for ``k = 0 .. K + 1`` (``K = ceil(T / dt)``; the
    extra sample serves the controller's one-step preview) and held at the
    final value beyond ``T``.

    Parameters
    ----------
    references : sequence of ReferenceLike
        One per mission.
    dt : float
        Control period [s].
    """

    def __init__(self, references: Sequence[ReferenceLike], dt: float):
        if len(references) == 0:
            raise BadInputError("at least one reference trajectory is needed")
        self.dt = float(dt)
        self.durations = np.array([float(r.T) for r in references])
        if np.any(~np.isfinite(self.durations)) or np.any(self.durations <= 0.0):
            raise BadInputError("reference durations must be positive and finite")
        self.n_steps = np.ceil(self.durations / self.dt - 1e-9).astype(int)
        k_max = int(self.n_steps.max())
        n_m = len(references)
        self.channels = np.empty((k_max + 2, _N_CH, n_m))
        for m, ref in enumerate(references):
            t = np.asarray(ref.t, dtype=float)
            xi = np.asarray(ref.xi, dtype=float)
            if xi.ndim != 2 or xi.shape[1] != 12 or xi.shape[0] != t.size:
                raise BadInputError("reference xi must have shape (len(t), 12)")
            data = np.concatenate([
                xi[:, 0:3], np.unwrap(xi[:, 3:6], axis=0), xi[:, 6:12],
                np.asarray(ref.u, dtype=float), np.asarray(ref.acc, dtype=float),
                np.asarray(ref.omega_dot, dtype=float)], axis=1)
            if not np.all(np.isfinite(data)):
                raise BadInputError(f"reference {m} holds non-finite values")
            spline = CubicSpline(t, data, axis=0)
            tk = np.minimum(np.arange(k_max + 2) * self.dt, self.durations[m])
            tk = np.minimum(tk, t[-1])
            self.channels[:, :, m] = spline(tk)
        q = self.channels[:, _CH_Q, :]
        self.rotations = euler_to_rotation(q[:, 0], q[:, 1], q[:, 2])  # (3, 3, K+2, M)
        self.rotations = np.ascontiguousarray(np.moveaxis(self.rotations, 2, 0))

    @property
    def n_missions(self) -> int:
        """Number of missions."""
        return self.channels.shape[2]

    def interval_weight(self, k: int) -> np.ndarray:
        """Fraction ``clip((T - t_k) / dt, 0, 1)`` of period k inside each mission, (M,)."""
        return np.clip((self.durations - k * self.dt) / self.dt, 0.0, 1.0)

    def sample(self, k: int, mission: np.ndarray) -> ReferenceSample:
        """Return the reference of flights flying ``mission`` (indices, (n,)) at sample k."""
        c = self.channels[k][:, mission]
        return ReferenceSample(
            p=c[_CH_P], q=c[_CH_Q], v=c[_CH_V], omega=c[_CH_W], u=c[_CH_U], acc=c[_CH_A],
            omega_dot=c[_CH_WD], R=self.rotations[k][:, :, mission])


# --------------------------------------------------------------------------------------
# References from an analytic flat output (tests, benchmarks, studies)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FlatReference:
    """A reference trajectory with the fields the emulator reads (see :class:`ReferenceLike`).

    ``flat_ocp.ReferenceTrajectory`` is the optimised counterpart; this one is
    built from any smooth flat output by :func:`reference_from_flat_output`.
    """

    mission: str
    t: np.ndarray
    xi: np.ndarray
    u: np.ndarray
    acc: np.ndarray
    omega_dot: np.ndarray
    T: float
    thrust_integral: float

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Fixed-shape arrays, as ``flat_ocp.ReferenceTrajectory.to_arrays``."""
        d = {k: np.asarray(getattr(self, k), dtype=float) for k in ("t", "xi", "u", "acc",
                                                                     "omega_dot")}
        d["T"] = np.array([self.T])
        d["thrust_integral"] = np.array([self.thrust_integral])
        return d


def reference_from_flat_output(
    t: np.ndarray, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, jerk: np.ndarray,
    snap: np.ndarray, psi: np.ndarray, psi_dot: np.ndarray, psi_ddot: np.ndarray,
    coefficients: Any, mission: str = "custom",
) -> FlatReference:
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
    FlatReference
    """
    from daimyo_mdao.components.flatness import flat_to_state_input

    xi, u, extras = flat_to_state_input(pos, vel, acc, jerk, snap, psi, psi_dot, psi_ddot,
                                        coefficients, full=True)
    t = np.asarray(t, dtype=float)
    thrust = u[:, 0] + u[:, 1]
    integral = float(np.sum(0.5 * np.diff(t) * (thrust[1:] + thrust[:-1])))
    return FlatReference(mission=mission, t=t, xi=xi, u=u, acc=np.asarray(acc, dtype=float),
                         omega_dot=extras["omega_dot"], T=float(t[-1]),
                         thrust_integral=integral)


def hermite_reference(
    p0: Sequence[float], v0: Sequence[float], p1: Sequence[float], v1: Sequence[float],
    T: float, coefficients: Any, psi0: float = 0.0, psi1: float = 0.0,
    psi_dot0: float = 0.0, psi_dot1: float = 0.0, n_nodes: int = 201,
    mission: str = "custom",
) -> FlatReference:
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
    FlatReference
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
