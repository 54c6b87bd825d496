"""Axes and inputs of AVL's results: states, surrogate features, frames and mirror images.

AVL's body-axis coefficients ``CX CY CZ Cl Cm Cn`` are in the standard
aircraft axes: x forward, y right, z down; ``Cl`` right wing down, ``Cm`` nose
up, ``Cn`` nose right positive; forces over ``q S``, roll and yaw moments over
``q S b``, pitch over ``q S c``; all about the moment reference point, which
is set to the cog (AVL's run-case ``X cg`` as well, because ``execute_run``
overwrites the reference point with it). The DESIGN.md body frame (x thrust,
y left, z up) is AVL's rotated 180 deg about x; :func:`avl_to_body` converts.

AVL's sideslip is the standard one, ``beta = asin(v_right / |v|)``, i.e.
``beta = asin(-v_y / |v|)`` with the DESIGN.md ``v_y`` (left). AVL's rate
inputs ``pb/2V``, ``rb/2V`` are *stability-axis* rates (measured: at
alpha = 30 deg a unit ``pb/2V`` gives AVL body rates ``(cos a, 0, sin a)``);
:func:`state_to_avl` converts body rates to them.
"""

from __future__ import annotations

import math

import numpy as np

#: Body-axis force and moment coefficients (AVL's in AVL axes, or rotated to the
#: DESIGN.md body axes by :func:`avl_to_body`).
AVL_COEFFICIENTS: tuple[str, ...] = ("CX", "CY", "CZ", "Cl", "Cm", "Cn")


#: A flight state as sampled: angle of attack, sideslip (AVL sign) [rad], right and
#: left elevon [rad, trailing edge down], body rates p b/2V, q c/2V, r b/2V
#: about the DESIGN.md body axes (x thrust, y left, z up).
STATE_NAMES: tuple[str, ...] = ("alpha", "beta", "delta1", "delta2", "p_hat", "q_hat", "r_hat")


#: Surrogate inputs: the unit air-relative velocity in the DESIGN.md body axes, the
#: symmetric and antisymmetric elevon deflections ``(delta1 + delta2) / 2`` and
#: ``(delta1 - delta2) / 2`` [rad] (AVL's ``sym`` and ``anti`` controls) and the three
#: nondimensional body rates. The mirror image about the symmetry plane flips the
#: sign of ``vy_hat delta_anti p_hat r_hat`` and keeps the others (:data:`MIRROR_FEATURES`).
FEATURE_NAMES: tuple[str, ...] = (
    "vx_hat", "vy_hat", "vz_hat", "delta_sym", "delta_anti", "p_hat", "q_hat", "r_hat",
)


#: Sign of each state (:data:`STATE_NAMES`, with the elevons swapped) in the mirror image.
MIRROR_STATES = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])


#: Sign of each feature (:data:`FEATURE_NAMES`) in the mirror image.
MIRROR_FEATURES = np.array([1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0, -1.0])


#: Sign of each body-axis coefficient (:data:`AVL_COEFFICIENTS`) in the mirror image:
#: side force, roll and yaw change sign, the longitudinal ones do not.
MIRROR_COEFFICIENTS = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def state_to_avl(states: np.ndarray) -> np.ndarray:
    """Map states in the surrogate input space to AVL run-case inputs.

    Parameters
    ----------
    states : ndarray, shape (n, 7)
        ``alpha beta delta1 delta2 p_hat q_hat r_hat`` (:data:`STATE_NAMES`), angles
        in rad, rates nondimensional about the DESIGN.md body axes.

    Returns
    -------
    ndarray, shape (n, 7)
        AVL ``alpha`` [deg], ``beta`` [deg], ``sym`` [deg], ``anti`` [deg],
        stability-axis ``pb/2V``, ``qc/2V``, ``rb/2V`` in AVL's axes.
    """
    s = np.atleast_2d(np.asarray(states, float))
    a = s[:, 0]
    p_a, q_a, r_a = s[:, 4], -s[:, 5], -s[:, 6]  # (x, y, z) -> (x, -y, -z)
    ca, sa = np.cos(a), np.sin(a)
    out = np.empty_like(s)
    out[:, 0] = np.rad2deg(a)
    out[:, 1] = np.rad2deg(s[:, 1])
    out[:, 2] = np.rad2deg(0.5 * (s[:, 2] + s[:, 3]))
    out[:, 3] = np.rad2deg(0.5 * (s[:, 2] - s[:, 3]))
    out[:, 4] = p_a * ca + r_a * sa
    out[:, 5] = q_a
    out[:, 6] = -p_a * sa + r_a * ca
    return out


def states_to_features(states: np.ndarray) -> np.ndarray:
    """Surrogate inputs (:data:`FEATURE_NAMES`) of sampled states (:data:`STATE_NAMES`).

    The velocity direction of ``alpha, beta`` in the DESIGN.md body axes is
    ``(cos a cos b, -sin b, -sin a cos b)``; the elevons become their symmetric and
    antisymmetric parts; the rates are copied.
    """
    s = np.atleast_2d(np.asarray(states, float))
    a, b = s[:, 0], s[:, 1]
    return np.column_stack([np.cos(a) * np.cos(b), -np.sin(b), -np.sin(a) * np.cos(b),
                            0.5 * (s[:, 2] + s[:, 3]), 0.5 * (s[:, 2] - s[:, 3]), s[:, 4:]])


def mirror_states(states: np.ndarray) -> np.ndarray:
    """Mirror images of flight states about the symmetry plane (:data:`STATE_NAMES`).

    Sideslip, roll and yaw rate change sign and the two elevons swap: the
    airframe is symmetric, so AVL's answer there is the mirror of its answer at
    the original state (:func:`mirror_coefficients`).
    """
    s = np.array(np.atleast_2d(np.asarray(states, float)))
    s[:, [2, 3]] = s[:, [3, 2]]
    return s * MIRROR_STATES


def mirror_coefficients(coeffs: np.ndarray) -> np.ndarray:
    """Body-axis coefficients (:data:`AVL_COEFFICIENTS`, DESIGN.md axes) of the mirror image."""
    return np.asarray(coeffs, float) * MIRROR_COEFFICIENTS


def avl_to_body(coeffs: np.ndarray) -> np.ndarray:
    """Rotate AVL body-axis coefficients (x fwd, y right, z down) to the DESIGN.md body axes.

    Parameters
    ----------
    coeffs : ndarray, shape (..., 6)
        ``CX CY CZ Cl Cm Cn`` from AVL.

    Returns
    -------
    ndarray, shape (..., 6)
        Force and moment coefficients about x thrust, y left, z up.
    """
    return np.asarray(coeffs) * np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])


def incidence_matrix(incidence: float) -> np.ndarray:
    """Rotation ``M`` from the body (thrust-axis) frame to the wing (AVL geometry) frame.

    DESIGN.md axes (x thrust, y left, z up). The wing is mounted at the
    incidence ``i`` (nose up) relative to the thrust axis, so a velocity along
    the thrust axis meets the wing at ``alpha_wing = i``: ``v_wing = M v_body``
    with ``alpha_wing = alpha_body + i``; forces and moments go back with
    ``M.T``.
    """
    ci, si = math.cos(incidence), math.sin(incidence)
    return np.array([[ci, 0.0, si], [0.0, 1.0, 0.0], [-si, 0.0, ci]])


def body_to_wing_states(states: np.ndarray, incidence: float) -> np.ndarray:
    """States of the surrogate input space about the body axes, seen by the wing.

    Parameters
    ----------
    states : ndarray, shape (n, 7)
        ``alpha beta delta1 delta2 p_hat q_hat r_hat`` (:data:`STATE_NAMES`)
        about the body (thrust-axis) frame.
    incidence : float
        Wing incidence relative to the thrust axis [rad] (:func:`incidence_matrix`).

    Returns
    -------
    ndarray, shape (n, 7)
        The same flight states about the wing's (AVL geometry) axes:
        ``alpha`` and ``beta`` of the rotated air velocity, the roll and yaw
        rates rotated (both are made nondimensional with ``b / 2V``), pitch
        rate and deflections unchanged. ``incidence = 0`` returns a copy.
    """
    s = np.array(np.atleast_2d(np.asarray(states, float)))
    if incidence == 0.0:
        return s
    m = incidence_matrix(incidence)
    v = states_to_features(s)[:, :3] @ m.T
    out = s.copy()
    out[:, 0] = np.arctan2(-v[:, 2], v[:, 0])
    out[:, 1] = np.arcsin(np.clip(-v[:, 1], -1.0, 1.0))
    rates = np.column_stack([s[:, 4], np.zeros(len(s)), s[:, 6]]) @ m.T
    out[:, 4], out[:, 6] = rates[:, 0], rates[:, 2]
    return out


def wing_to_body_coefficients(coeffs: np.ndarray, incidence: float) -> np.ndarray:
    """Rotate DESIGN.md-axis coefficients about the wing axes into the body axes.

    Parameters
    ----------
    coeffs : ndarray, shape (..., 6)
        ``CX CY CZ Cl Cm Cn`` about the wing (AVL geometry) axes, already in
        the DESIGN.md orientation (:func:`avl_to_body`).
    incidence : float
        Wing incidence [rad].

    Returns
    -------
    ndarray, shape (..., 6)
        The same force and moment (about the same point, the cog) in body
        axes. Roll and yaw share the reference length ``b`` and mix; pitch
        is unchanged.
    """
    c = np.array(coeffs, dtype=float)
    if incidence == 0.0:
        return c
    mt = incidence_matrix(incidence).T
    out = c.copy()
    out[..., 0:3] = c[..., 0:3] @ mt.T
    out[..., 3:6] = c[..., 3:6] @ mt.T
    return out
