"""Attitude kinematics in structure-of-arrays layout for the vectorised emulator.

Everything here works on many flights at once with the *component axis first*
and the flight axis last: a set of ``n`` vectors is an array ``(3, n)``, a set
of rotation matrices is ``(3, 3, n)``, a set of unit quaternions ``(4, n)``.
Each component is then a contiguous ``(n,)`` row, which keeps the many small
element-wise numpy operations of the closed-loop simulation fast.

Conventions (DESIGN.md section 2): yaw-roll-pitch Euler angles
``q = (psi, phi, theta)`` with ``R = Rz(psi) Rx(phi) Ry(theta)`` mapping local
(body) to global coordinates. Quaternions are scalar-first ``(w, x, y, z)``
and represent the same local-to-global rotation.

Every rotation has two Euler triples in this convention,
``(psi, phi, theta)`` and ``(psi + pi, pi - phi, theta + pi)`` (plus ``2 pi``
shifts of each angle); :func:`euler_from_rotation` returns the one closest to
a given triple, which is how flown attitudes are reported on the branch of
the reference they track.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "matmul3",
    "matvec3",
    "transpose_matmul3",
    "euler_to_rotation",
    "euler_to_quaternion",
    "quaternion_to_rotation",
    "quaternion_multiply",
    "quaternion_from_rotvec",
    "euler_from_rotation",
    "rotation_error",
    "rotation_angle",
    "wrap_angle",
]


def matmul3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Products ``A B`` of 3 x 3 matrices in ``(3, 3, ...)`` layout."""
    return np.array([[a[i, 0] * b[0, k] + a[i, 1] * b[1, k] + a[i, 2] * b[2, k]
                      for k in range(3)] for i in range(3)])


def transpose_matmul3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Products ``A^T B`` of 3 x 3 matrices in ``(3, 3, ...)`` layout."""
    return np.array([[a[0, i] * b[0, k] + a[1, i] * b[1, k] + a[2, i] * b[2, k]
                      for k in range(3)] for i in range(3)])


def matvec3(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Products ``A v`` in ``(3, 3, ...)`` / ``(3, ...)`` layout."""
    return np.array([a[i, 0] * v[0] + a[i, 1] * v[1] + a[i, 2] * v[2] for i in range(3)])


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)``."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def euler_to_rotation(psi: np.ndarray, phi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Rotation matrices ``Rz(psi) Rx(phi) Ry(theta)`` in ``(3, 3, ...)`` layout.

    Parameters
    ----------
    psi, phi, theta : ndarray
        Yaw, roll and pitch angles [rad], same shape ``s``.

    Returns
    -------
    ndarray
        Shape ``(3, 3) + s``; ``R[i, j]`` is the (i, j) entry for every flight.
    """
    cs, ss = np.cos(psi), np.sin(psi)
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    sfst = sf * st
    sfct = sf * ct
    return np.array([
        [cs * ct - ss * sfst, -ss * cf, cs * st + ss * sfct],
        [ss * ct + cs * sfst, cs * cf, ss * st - cs * sfct],
        [-cf * st, sf, cf * ct],
    ])


def euler_to_quaternion(psi: np.ndarray, phi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Return unit quaternions ``qz(psi) qx(phi) qy(theta)``, ``(4, ...)``, scalar first."""
    cz, sz = np.cos(0.5 * psi), np.sin(0.5 * psi)
    cx, sx = np.cos(0.5 * phi), np.sin(0.5 * phi)
    cy, sy = np.cos(0.5 * theta), np.sin(0.5 * theta)
    # qz * qx = (cz cx, cz sx, sz sx, sz cx)
    a0, a1, a2, a3 = cz * cx, cz * sx, sz * sx, sz * cx
    # (a) * qy, qy = (cy, 0, sy, 0)
    return np.array([
        a0 * cy - a2 * sy,
        a1 * cy - a3 * sy,
        a0 * sy + a2 * cy,
        a3 * cy + a1 * sy,
    ])


def quaternion_to_rotation(qt: np.ndarray) -> np.ndarray:
    """Rotation matrices from unit quaternions ``(4, ...)`` -> ``(3, 3, ...)``."""
    w, x, y, z = qt
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return np.array([
        [1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)],
        [2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)],
        [2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)],
    ])


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of quaternions in ``(4, ...)`` layout."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array([
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    ])


def quaternion_from_rotvec(rv: np.ndarray) -> np.ndarray:
    """Return the unit quaternions of rotation vectors ``(3, ...)`` (axis times angle)."""
    angle = np.sqrt(np.sum(rv * rv, axis=0))
    half = 0.5 * angle
    # sin(half)/angle, with its limit 1/2 at zero angle
    k = np.where(angle > 1e-8, np.sin(half) / np.where(angle > 1e-8, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half)[None], k * rv], axis=0)


def rotation_error(r_des: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Attitude error vector ``vee(R_des^T R - R^T R_des) / 2`` in the body frame.

    It equals ``sin(angle) * axis`` of the rotation ``R_des^T R`` (from the
    desired to the actual body frame), so for small errors it is the rotation
    vector; it is the error of geometric attitude control (Lee et al., 2010),
    free of Euler-angle branches and singularities.

    Parameters
    ----------
    r_des, r : ndarray
        Desired and actual rotation matrices, ``(3, 3, ...)``.

    Returns
    -------
    ndarray
        ``(3, ...)`` error vector.
    """
    # E = R_des^T R ; e = vee(E - E^T) / 2 ; E_ik = sum_j Rd_ji R_jk
    def e(i, k):
        return r_des[0, i] * r[0, k] + r_des[1, i] * r[1, k] + r_des[2, i] * r[2, k]

    return 0.5 * np.array([e(2, 1) - e(1, 2), e(0, 2) - e(2, 0), e(1, 0) - e(0, 1)])


def rotation_angle(r_a: np.ndarray, r_b: np.ndarray) -> np.ndarray:
    """Geodesic angle [rad] between rotations ``(3, 3, ...)``: ``acos((tr(Ra^T Rb) - 1)/2)``."""
    tr = np.sum(r_a * r_b, axis=(0, 1))
    return np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))


def euler_from_rotation(r: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
    """Euler angles ``(psi, phi, theta)`` of rotations, on the branch closest to ``near``.

    Parameters
    ----------
    r : ndarray
        Rotation matrices ``(3, 3, ...)``.
    near : ndarray, optional
        ``(3, ...)`` angles; of the two Euler triples of each rotation (each
        shifted by multiples of ``2 pi``) the one closest to ``near`` in the
        Euclidean sense is returned. Default: the principal triple with
        ``phi`` in ``[-pi/2, pi/2]`` and the others in ``[-pi, pi)``.

    Returns
    -------
    ndarray
        ``(3, ...)`` angles [rad].
    """
    phi = np.arcsin(np.clip(r[2, 1], -1.0, 1.0))
    theta = np.arctan2(-r[2, 0], r[2, 2])
    psi = np.arctan2(-r[0, 1], r[1, 1])
    a = np.array([psi, phi, theta])
    if near is None:
        return a
    near = np.asarray(near, dtype=float)
    b = np.array([psi + np.pi, np.pi - phi, theta + np.pi])
    a = near + wrap_angle(a - near)
    b = near + wrap_angle(b - near)
    da = np.sum((a - near) ** 2, axis=0)
    db = np.sum((b - near) ** 2, axis=0)
    return np.where(da <= db, a, b)
