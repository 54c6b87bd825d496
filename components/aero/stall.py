"""The stall model: leading-edge suction below the stall, none beyond it, in both models.

AVL is potential flow, attached at every angle of attack: its resultant stands
perpendicular to the air velocity, so its chordwise force pulls forward (leading-edge
suction) up to 90 deg, where a stalled wing, like a flat plate, feels only a force
normal to its surface. The paper's phi-theory model has the opposite limit: a chordwise
drag ``-K_D v_x |v|`` at every angle, no suction. Along a landing the two differ by
several m/s of deceleration (README, "Prop wash"), which hides what the slipstream does
for the elevons.

With the stall model (``ProblemSpec.stall``, ``stall = true`` in a problem file's
``[vehicle]`` table) both models get the same attached-flow limit:

* the low-fidelity model's chordwise force becomes ``-K_D v_x |v| + K_S s v_z^2``
  (:func:`~daimyo_mdao.components.trajectory.lf_model.lf_chordwise_force`, ``s`` the
  share of attached flow, 1 up to 9 deg and 0 from 15 deg:
  :func:`~daimyo_mdao.components.trajectory.lf_model.attached_share`), with ``K_D`` and
  ``K_S`` fitted to the emulator's own chordwise force in attached flow
  (:func:`fit_attached_flow`, the aero block's ``K_D_attached`` and ``K_S``);
* the reality emulator keeps AVL's force where the flow is attached and loses its
  suction beyond the stall (:class:`StalledAero`): its chordwise force there is the
  same ``-K_D v_x |v|``; AVL's normal and side force and its moments stay.

The normal force is left as it is in both (the phi-theory normal force grows with
``sin(alpha)`` beyond AVL's above about 20 deg: ``problems/aero_gap.py``). The force
equation's attitude map is unchanged (the suction acts along the thrust axis), so only
the thrust of the flat map changes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from daimyo_mdao.components.trajectory.lf_model import attached_share

__all__ = ["FIT_ANGLES", "FIT_SPEEDS", "StalledAero", "fit_attached_flow"]

#: Angles of attack [rad] of the attached-flow fit (:func:`fit_attached_flow`): -9 to 9 deg,
#: where :func:`~daimyo_mdao.components.trajectory.lf_model.attached_share` is 1.
FIT_ANGLES: np.ndarray = np.radians(np.linspace(-9.0, 9.0, 19))

#: Airspeeds [m/s] of the attached-flow fit: the landing's and the turn's to cruise.
FIT_SPEEDS: tuple[float, ...] = (8.0, 15.0, 25.0)


def fit_attached_flow(aero: Any, delta_trim: float) -> tuple[float, float, float]:
    """Fit ``F_x = -K_D v_x |v| + K_S v_z^2`` to an aerodynamic model in attached flow.

    Least squares over :data:`FIT_ANGLES` x :data:`FIT_SPEEDS` (no sideslip, no
    rotation, both elevons at the trim ``delta_trim``, from which the phi-theory model
    counts them).

    Parameters
    ----------
    aero : AeroModel
        The emulator's aerodynamics (``force_torque(v_local, omega_local, delta)``).
    delta_trim : float
        Trim deflection of both elevons [rad] (``AeroResult.delta_star``).

    Returns
    -------
    K_D, K_S : float
        Chordwise drag and suction coefficients [kg/m] (``K_S`` clipped at 0).
    rms : float
        RMS residual of the fit [N].
    """
    rows, rhs = [], []
    for speed in FIT_SPEEDS:
        a = FIT_ANGLES
        v = np.stack([speed * np.cos(a), np.zeros_like(a), speed * np.sin(a)], axis=1)
        force, _ = aero.force_torque(v, np.zeros_like(v), np.full((a.size, 2), delta_trim))
        rows.append(np.stack([-v[:, 0] * speed, v[:, 2] ** 2], axis=1))
        rhs.append(np.asarray(force)[:, 0])
    a_mat, b_vec = np.concatenate(rows), np.concatenate(rhs)
    (k_d, k_s), *_ = np.linalg.lstsq(a_mat, b_vec, rcond=None)
    k_d, k_s = max(float(k_d), 0.0), max(float(k_s), 0.0)
    rms = float(np.sqrt(np.mean((b_vec - a_mat @ np.array([k_d, k_s])) ** 2)))
    return k_d, k_s, rms


class StalledAero:
    """The reality emulator's aerodynamics with the leading-edge suction lost beyond stall.

    AVL's moments and normal and side force stay; its chordwise force is blended with the
    attached-flow share ``s`` (:func:`~daimyo_mdao.components.trajectory.lf_model.attached_share`)
    into a stalled wing's, the drag ``-K_D v_x |v|`` alone: ``s F_x,AVL + (1 - s) (-K_D
    v_x |v|)``. AVL's force exactly where ``s = 1`` (up to 9 deg), the drag alone where ``s
    = 0`` (from 15 deg, reversed flow and zero airspeed included).

    Parameters
    ----------
    hf : AeroModel
        The emulator's aerodynamic model (AVL's kriging surrogates).
    k_d : float
        Chordwise drag coefficient of the stalled wing [kg/m] (the low-fidelity model's
        ``K_D``).
    """

    def __init__(self, hf: Any, k_d: float):
        if not (math.isfinite(k_d) and k_d >= 0.0):
            raise ValueError(f"k_d must be finite and >= 0, got {k_d!r}")
        self.hf = hf
        self.k_d = float(k_d)

    def _chordwise(self, fx: np.ndarray, vx: np.ndarray, vz: np.ndarray,
                   speed: np.ndarray) -> np.ndarray:
        keep = attached_share(vx, vz)
        stalled = -self.k_d * (vx * speed)
        return np.where(keep == 1.0, fx, keep * fx + (1.0 - keep) * stalled)

    def force_torque(self, v_local: np.ndarray, omega_local: np.ndarray,
                     delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """AVL's force and moment, its chordwise force stalled (rows ``(n, 3)``)."""
        force, tau = self.hf.force_torque(v_local, omega_local, delta)
        force = np.array(force, dtype=float)
        speed = np.sqrt(np.sum(v_local * v_local, axis=1))
        force[:, 0] = self._chordwise(force[:, 0], v_local[:, 0], v_local[:, 2], speed)
        return force, tau

    def force_torque_rows(self, v_local: np.ndarray, omega_local: np.ndarray,
                          delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`force_torque` in component-first layout ``(3, n)`` (the emulator's)."""
        if hasattr(self.hf, "force_torque_rows"):
            force, tau = self.hf.force_torque_rows(v_local, omega_local, delta)
        else:
            force, tau = self.hf.force_torque(v_local.T, omega_local.T, delta.T)
            force, tau = force.T, tau.T
        force = np.array(force, dtype=float)
        vx, vy, vz = v_local[0], v_local[1], v_local[2]
        speed = np.sqrt(vx * vx + vy * vy + vz * vz)
        force[0] = self._chordwise(force[0], vx, vz, speed)
        return force, tau
