"""Where the two aerodynamic models part: force comparisons and diagnostic plants.

The trajectories and the controller use the low-fidelity phi-theory force
``(-K_D v_x |v|, 0, -K_L v_z |v|)``; the reality emulator flies AVL's kriging
surrogates. This module measures the difference and offers plants that remove parts
of it, so that a study can tell which part of the reality gap a flight error comes
from:

* :func:`force_gap`: the two forces along one reference, and their impulse;
* :func:`force_sweep`: the two forces over the angle of attack at a fixed speed (the
  figure :func:`plot_force_sweep`): AVL's attached flow keeps the leading-edge suction
  up to 90 deg, the phi-theory force has none at any angle;
* the diagnostic plants of :data:`PLANTS` (:func:`diagnostic_aero`):
  :class:`ModelForceAero` (the model's force, AVL's moments) and
  :class:`~daimyo_mdao.components.aero.stall.StalledAero` (AVL's force with its suction
  lost beyond the stall, the emulator of the stall model, here with the paper's
  low-fidelity model, which has no suction).

They are diagnostics of the reality gap; the plant a run flies is the reality emulator
(``"hf"``, with the stall model when ``ProblemSpec.stall`` is on).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from daimyo_mdao.components.aero.stall import StalledAero
from daimyo_mdao.components.attitude import euler_to_rotation
from daimyo_mdao.components.flight.plant import LFAeroModel
from daimyo_mdao.problems.emulator_check import DesignModels

__all__ = ["PLANTS", "AlphaSweep", "ForceGap", "ModelForceAero", "StalledAero",
           "diagnostic_aero", "force_gap", "force_sweep", "plot_force_sweep"]

#: The plants a landing study flies (:func:`~daimyo_mdao.problems.prop_wash_study.fly_landing`'s
#: ``aero``): the reality emulator, the low-fidelity model itself, and the two
#: diagnostic plants of :func:`diagnostic_aero`.
PLANTS = ("hf", "lf", "hf-model-force", "hf-model-chord", "hf-stall")

def _angle_of_attack(v_local: np.ndarray) -> np.ndarray:
    """Body angle of attack ``atan2(v_z, v_x)`` of rows ``(n, 3)`` [rad]."""
    return np.arctan2(v_local[:, 2], v_local[:, 0])


class ModelForceAero:
    """The reality emulator's aerodynamics with the low-fidelity model's force.

    AVL's moments (and so its trim, static margin and control derivatives) stay; the
    aerodynamic force becomes the phi-theory model's ``(-K_D v_x |v|, 0, -K_L v_z |v|)``.
    A diagnostic plant: flown with it, a landing shows what is left of the reality gap
    once the two models agree on the force, which they do not: the phi-theory model
    has no leading-edge suction, AVL's attached flow the full suction at any angle of
    attack (:func:`force_gap`). With ``chordwise_only`` only the chordwise (body x)
    component is the model's, AVL's normal and side force stay: that plant tells whether
    the normal force's difference (the model's grows with ``sin(alpha)`` beyond AVL's)
    matters too.

    Parameters
    ----------
    hf : AeroModel
        The emulator's aerodynamic model (AVL's kriging surrogates).
    lf : LFAeroModel
        The design's low-fidelity aerodynamics.
    chordwise_only : bool
        Replace only the chordwise force (default False: the whole force).
    """

    def __init__(self, hf: Any, lf: Any, chordwise_only: bool = False):
        self.hf = hf
        self.lf = lf
        self.chordwise_only = bool(chordwise_only)

    def force_torque(self, v_local: np.ndarray, omega_local: np.ndarray,
                     delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force of the low-fidelity model, moment of the emulator (body frame)."""
        f_hf, tau = self.hf.force_torque(v_local, omega_local, delta)
        force, _ = self.lf.force_torque(v_local, omega_local, delta)
        if self.chordwise_only:
            f_hf = np.array(f_hf, dtype=float)
            f_hf[:, 0] = force[:, 0]
            return f_hf, tau
        return force, tau


def diagnostic_aero(name: str, hf: Any, lf: Any) -> Any:
    """Build the diagnostic plant ``name`` of :data:`PLANTS` on the emulator's aerodynamics.

    Parameters
    ----------
    name : {"hf-model-force", "hf-model-chord", "hf-stall"}
        :class:`ModelForceAero` (the whole force, or only its chordwise component) or
        :class:`StalledAero` (with the model's ``K_D``).
    hf : AeroModel
        The emulator's aerodynamic model.
    lf : LFAeroModel
        The design's low-fidelity aerodynamics.

    Returns
    -------
    AeroModel
    """
    if name in ("hf-model-force", "hf-model-chord"):
        return ModelForceAero(hf, lf, chordwise_only=name == "hf-model-chord")
    if name == "hf-stall":
        return StalledAero(hf, float(lf.coefficients.K_D))
    raise ValueError(f"no diagnostic plant {name!r} (expected hf-model-force, "
                     "hf-model-chord or hf-stall)")


@dataclass(frozen=True)
class ForceGap:
    """The two models' aerodynamic forces along one reference (SI, global frame).

    Attributes
    ----------
    impulse : ndarray
        ``(3,)`` integral over the reference of the low-fidelity model's aerodynamic
        force minus the reality emulator's (AVL's kriging surrogates), global frame
        [N s]. Negative x: the low-fidelity model decelerates the vehicle more.
    delta_v : ndarray
        ``impulse / m``: the speed the vehicle would miss by the end if nothing but
        the aerodynamics differed [m/s].
    t, alpha, fx_lf, fx_hf : ndarray
        Along the reference: time [s], body angle of attack ``atan2(v_z, v_x)``
        [rad] and the body-x (chordwise) aerodynamic force of each model [N].
    force : ndarray
        ``(n, 3)`` the low-fidelity model's force minus the emulator's along the
        reference, global frame [N] (``impulse`` is its integral).
    """

    impulse: np.ndarray
    delta_v: np.ndarray
    t: np.ndarray
    alpha: np.ndarray
    fx_lf: np.ndarray
    fx_hf: np.ndarray
    force: np.ndarray

    def impulse_where(self, mask: np.ndarray) -> np.ndarray:
        """Integral of ``force`` over the intervals whose two ends both satisfy ``mask``.

        Parameters
        ----------
        mask : ndarray of bool
            ``(n,)`` per node, e.g. ``np.abs(gap.alpha) < np.radians(20)``.

        Returns
        -------
        ndarray
            ``(3,)`` [N s].
        """
        both = mask[1:] & mask[:-1]
        seg = 0.5 * (self.force[1:] + self.force[:-1]) * np.diff(self.t)[:, None]
        return np.sum(seg[both], axis=0)


def force_gap(models: DesignModels, mission: str = "landing", stall: bool = False) -> ForceGap:
    """Compare the two models' aerodynamic forces along a reference (no wind, no control).

    Both models are evaluated at the reference's states and inputs: the low-fidelity
    phi-theory model the trajectory was planned with, and the reality emulator's
    kriging surrogates of AVL at the reference's elevons plus the trim ``delta_star``
    (the controller's constant trim; its schedule is left out). This is the reality
    gap the flown vehicle meets before any feedback: where it is large the controller
    has to correct the trajectory with the attitude, and the attitude error grows
    whatever the elevons' authority.

    Parameters
    ----------
    models : DesignModels
        One design's blocks (:func:`fly_landing`'s first return value).
    mission : str
        The mission whose reference is compared.
    stall : bool
        The emulator of the stall model (:class:`StalledAero` with the model's ``K_D``);
        pass the problem's ``stall``.

    Returns
    -------
    ForceGap
    """
    from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel

    ref = models.references[[r.mission for r in models.references].index(mission)]
    t, xi, u = np.asarray(ref.t), np.asarray(ref.xi), np.asarray(ref.u)
    R = euler_to_rotation(xi[:, 3], xi[:, 4], xi[:, 5])                  # (3, 3, n)
    v_local = np.einsum("jin,nj->ni", R, xi[:, 6:9])
    omega = xi[:, 9:12]
    f_lf, _ = LFAeroModel(models.coefficients).force_torque(v_local, omega, u[:, 2:4])
    hf: Any = KrigingAeroModel(models.aero.surrogates)
    if stall:
        hf = StalledAero(hf, float(models.coefficients.K_D))
    f_hf, _ = hf.force_torque(v_local, omega, u[:, 2:4] + float(models.aero.delta_star))
    gap = np.einsum("ijn,nj->ni", R, f_lf - f_hf)
    impulse = np.sum(0.5 * (gap[1:] + gap[:-1]) * np.diff(t)[:, None], axis=0)
    return ForceGap(impulse=impulse, delta_v=impulse / float(models.coefficients.m), t=t,
                    alpha=_angle_of_attack(v_local), fx_lf=f_lf[:, 0],
                    fx_hf=f_hf[:, 0], force=gap)


@dataclass(frozen=True)
class AlphaSweep:
    """The two models' aerodynamic forces over the angle of attack (body frame, SI).

    Attributes
    ----------
    speed : float
        Airspeed of the sweep [m/s] (no sideslip, no rotation, elevons at the trim
        ``delta_star`` for the emulator and at zero for the phi-theory model, whose
        elevons are counted from the trim).
    alpha : ndarray
        Angles of attack [rad].
    fx_lf, fz_lf, fx_hf, fz_hf : ndarray
        Chordwise (body x, positive forward) and normal (body z) force of the paper's
        low-fidelity model and of the paper's emulator (AVL) [N].
    fx_lf_stall, fx_stalled : ndarray
        Chordwise force of the stall model's two models: the low-fidelity model with the
        aero block's ``K_D_attached`` and ``K_S``, and :class:`StalledAero` [N] (their
        normal force is the paper's pair's).
    """

    speed: float
    alpha: np.ndarray
    fx_lf: np.ndarray
    fz_lf: np.ndarray
    fx_hf: np.ndarray
    fz_hf: np.ndarray
    fx_stalled: np.ndarray
    fx_lf_stall: np.ndarray


def force_sweep(models: DesignModels, speed: float = 15.0,
                alpha: np.ndarray | None = None) -> AlphaSweep:
    """Evaluate both models' forces from 0 to 90 deg of angle of attack at one speed.

    The paper's pair and the stall model's pair alike, whatever the problem's switch
    (from the aero block's ``K_D``, ``K_D_attached`` and ``K_S``).

    Parameters
    ----------
    models : DesignModels
        One design's blocks (coefficients and AVL surrogates).
    speed : float
        Airspeed [m/s].
    alpha : ndarray, optional
        Angles [rad] (default 0 to 90 deg by 0.5 deg, inside the AVL DoE's -30 to 90 deg).

    Returns
    -------
    AlphaSweep
    """
    from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel

    a = np.radians(np.arange(0.0, 90.01, 0.5)) if alpha is None else np.asarray(alpha, float)
    v = np.stack([speed * np.cos(a), np.zeros_like(a), speed * np.sin(a)], axis=1)
    w = np.zeros_like(v)
    d = np.zeros((a.size, 2))
    aero = models.aero
    hf = KrigingAeroModel(aero.surrogates)
    paper = dataclasses.replace(models.coefficients, K_D=float(aero.K_D), K_S=0.0)
    stall = dataclasses.replace(paper, K_D=float(aero.K_D_attached), K_S=float(aero.K_S))
    trim = d + float(aero.delta_star)
    f_hf, _ = hf.force_torque(v, w, trim)
    f_lf, _ = LFAeroModel(paper).force_torque(v, w, d)
    f_st, _ = StalledAero(hf, stall.K_D).force_torque(v, w, trim)
    f_lf_st, _ = LFAeroModel(stall).force_torque(v, w, d)
    return AlphaSweep(speed=float(speed), alpha=a, fx_lf=f_lf[:, 0], fz_lf=f_lf[:, 2],
                      fx_hf=f_hf[:, 0], fz_hf=f_hf[:, 2], fx_stalled=f_st[:, 0],
                      fx_lf_stall=f_lf_st[:, 0])


def plot_force_sweep(sweeps: Sequence[tuple[str, AlphaSweep]], path: str | Path) -> Path:
    """Plot chordwise and normal force of both models over the angle of attack.

    Parameters
    ----------
    sweeps : sequence of (label, AlphaSweep)
        One line pair per design.
    path : str or Path
        Image file written (folders created).

    Returns
    -------
    Path
    """
    import matplotlib

    from daimyo_mdao import plot_style

    fig = plot_style.new_figure(15, 4.4)
    ax_x, ax_zoom, ax_z = fig.subplots(1, 3)
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (label, sw) in enumerate(sweeps):
        col = colours[i % len(colours)]
        deg = np.degrees(sw.alpha)
        for ax in (ax_x, ax_zoom):
            ax.plot(deg, sw.fx_hf, color=col, label=f"{label}: emulator (AVL)")
            ax.plot(deg, sw.fx_lf, "--", color=col, label=f"{label}: phi-theory model")
            ax.plot(deg, sw.fx_stalled, ":", color=col, lw=2.0,
                    label=f"{label}, stall model: emulator (suction lost beyond stall)")
            ax.plot(deg, sw.fx_lf_stall, "-.", color=col,
                    label=f"{label}, stall model: phi-theory model with suction")
        ax_z.plot(deg, -sw.fz_hf, color=col, label=f"{label}: emulator (AVL)")
        ax_z.plot(deg, -sw.fz_lf, "--", color=col, label=f"{label}: phi-theory model")
    near = [np.concatenate([sw.fx_lf, sw.fx_stalled, sw.fx_lf_stall]) for _, sw in sweeps]
    lo, hi = float(np.min(np.concatenate(near))), float(np.max(np.concatenate(near)))
    pad = 0.15 * (hi - lo + 1e-9)
    ax_zoom.set_xlim(0.0, 30.0)
    ax_zoom.set_ylim(lo - pad, hi + pad)
    ax_zoom.set_title("the same, 0 to 30 deg", fontsize=9)
    speeds = sorted({sw.speed for _, sw in sweeps})
    ax_x.set_ylabel("chordwise force, body x, forward [N]")
    ax_z.set_ylabel("normal force, body -z [N]")
    for ax in (ax_x, ax_zoom, ax_z):
        ax.set_xlabel("angle of attack [deg]")
        plot_style.light_grid(ax)
    ax_x.legend(fontsize=7)
    fig.suptitle(f"aerodynamic force at {', '.join(f'{s:g}' for s in speeds)} m/s "
                 f"(no sideslip, no rotation, trimmed elevons)")
    return plot_style.save_figure(fig, path, formats=("png",))[0]
