"""The reference trajectory of a mission: the one type every block passes on."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ReferenceTrajectory:
    """Reference (feedforward) trajectory of one mission on a fixed node grid.

    Attributes
    ----------
    mission : str
        Mission name.
    t : ndarray, shape (N,)
        Time nodes [s], uniform on ``[0, T]``.
    xi : ndarray, shape (N, 12)
        State ``(p, q, v_global, omega_local)`` (SI, rad); roll and pitch continuous.
    u : ndarray, shape (N, 4)
        Input ``(T1, T2, delta1, delta2)`` [N, N, rad, rad].
    acc : ndarray, shape (N, 3)
        Reference acceleration (global) [m/s^2].
    omega_dot : ndarray, shape (N, 3)
        Reference body angular acceleration [rad/s^2].
    T : float
        Duration [s].
    thrust_integral : float
        ``int (T1 + T2) dt`` on the node grid [N s].
    objective : float
        OCP objective ``int l_OCP dt`` (paper weights).
    feasible : bool
        Solved and within the input limits and boundary states.
    solve_time_s : float
        Wall time of the pre-problem plus the OCP [s].
    """

    mission: str
    t: np.ndarray
    xi: np.ndarray
    u: np.ndarray
    acc: np.ndarray
    omega_dot: np.ndarray
    T: float
    thrust_integral: float
    objective: float = float("nan")
    feasible: bool = True
    solve_time_s: float = float("nan")

    _ARRAYS = ("t", "xi", "u", "acc", "omega_dot")

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Fixed-shape numeric arrays (``T``, ``thrust_integral``, ... as shape (1,))."""
        d = {k: np.asarray(getattr(self, k), dtype=float) for k in self._ARRAYS}
        d["T"] = np.array([self.T])
        d["thrust_integral"] = np.array([self.thrust_integral])
        d["objective"] = np.array([self.objective])
        d["feasible"] = np.array([1.0 if self.feasible else 0.0])
        d["solve_time_s"] = np.array([self.solve_time_s])
        return d

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray], mission: str = "") -> "ReferenceTrajectory":
        """Inverse of :meth:`to_arrays`."""
        def scalar(k, default=float("nan")):
            return float(np.asarray(d[k]).ravel()[0]) if k in d else default

        return cls(
            mission=mission,
            **{k: np.asarray(d[k], dtype=float) for k in cls._ARRAYS},
            T=scalar("T"), thrust_integral=scalar("thrust_integral"),
            objective=scalar("objective"), feasible=bool(scalar("feasible", 1.0) > 0.5),
            solve_time_s=scalar("solve_time_s"),
        )

    @property
    def xi_in(self) -> np.ndarray:
        """Initial state."""
        return self.xi[0]

    @property
    def xi_out(self) -> np.ndarray:
        """Final state."""
        return self.xi[-1]
