"""Reference trajectories resampled on the 100 Hz control grid (what the controller reads)."""

from __future__ import annotations

from typing import NamedTuple, Protocol, Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from daimyo_mdao.components.attitude import euler_to_rotation
from daimyo_mdao.errors import BadInputError

__all__ = ["ReferenceGrid", "ReferenceLike", "ReferenceSample"]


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
