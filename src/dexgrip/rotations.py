"""Orientation helpers: quaternions (w, x, y, z) and the Euler angles of the paper's eq. (2).

The paper turns the IMU's Euler angles into a rotation matrix with eq. (2), which is
``R = Rz(phi) @ Ry(theta) @ Rx(psi)``: yaw ``phi`` about z, pitch ``theta`` about y, roll ``psi``
about x (intrinsic z-y'-x''). dexgrip stores Euler angles as ``(roll, pitch, yaw)`` =
``(psi, theta, phi)`` in radians, the order IMUs usually print them.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray


def euler_to_matrix(euler: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix of eq. (2) from ``(roll, pitch, yaw)`` in radians."""
    psi, theta, phi = np.asarray(euler, dtype=np.float64)  # roll, pitch, yaw
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cs, ss = np.cos(psi), np.sin(psi)
    return np.array(
        [
            [
                cf * ct,
                cf * st * ss - sf * cs,
                cf * st * cs + sf * ss,
            ],
            [
                sf * ct,
                sf * st * ss + cf * cs,
                sf * st * cs - cf * ss,
            ],
            [-st, ct * ss, ct * cs],
        ]
    )


def quat_to_matrix(quat: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix of a unit quaternion ``(w, x, y, z)`` (normalised first)."""
    w, x, y, z = unit_quat(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_to_euler(quat: ArrayLike) -> NDArray[np.float64]:
    """``(roll, pitch, yaw)`` in radians of a quaternion, so that eq. (2) gives it back."""
    w, x, y, z = unit_quat(quat)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(min(1.0, max(-1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def euler_to_quat(euler: ArrayLike) -> NDArray[np.float64]:
    """Quaternion ``(w, x, y, z)`` of ``(roll, pitch, yaw)`` in radians (eq. (2) convention)."""
    roll, pitch, yaw = np.asarray(euler, dtype=np.float64) / 2.0
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def quat_multiply(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Hamilton product ``a * b`` of quaternions ``(w, x, y, z)``."""
    aw, ax, ay, az = np.asarray(a, dtype=np.float64)
    bw, bx, by, bz = np.asarray(b, dtype=np.float64)
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_conjugate(q: ArrayLike) -> NDArray[np.float64]:
    """Conjugate (= inverse for unit quaternions) of ``(w, x, y, z)``."""
    w, x, y, z = np.asarray(q, dtype=np.float64)
    return np.array([w, -x, -y, -z])


def rotation_vector_between(q_from: ArrayLike, q_to: ArrayLike) -> NDArray[np.float64]:
    """World-frame rotation vector (axis * angle, radians) that turns ``q_from`` into ``q_to``.

    For a small step this is the angle turned about each world axis, which is what the skill
    rewards measure.
    """
    aw, ax, ay, az = unit_quat(q_to)
    bw, bx, by, bz = unit_quat(q_from)
    # dq = q_to * conj(q_from)
    w = aw * bw + ax * bx + ay * by + az * bz
    x = -aw * bx + ax * bw - ay * bz + az * by
    y = -aw * by + ax * bz + ay * bw - az * bx
    z = -aw * bz - ax * by + ay * bx + az * bw
    if w < 0:  # shortest way round
        w, x, y, z = -w, -x, -y, -z
    sin_half = math.sqrt(x * x + y * y + z * z)
    if sin_half < 1e-12:
        return np.array([2.0 * x, 2.0 * y, 2.0 * z])
    scale = 2.0 * math.atan2(sin_half, w) / sin_half
    return np.array([x * scale, y * scale, z * scale])


def random_quat(rng: np.random.Generator) -> NDArray[np.float64]:
    """Uniformly random unit quaternion (Shoemake's method) from an injected generator."""
    u1, u2, u3 = rng.random(3)
    a, b = np.sqrt(1 - u1), np.sqrt(u1)
    return np.array(
        [
            b * np.cos(2 * np.pi * u3),
            a * np.sin(2 * np.pi * u2),
            a * np.cos(2 * np.pi * u2),
            b * np.sin(2 * np.pi * u3),
        ]
    )


def unit_quat(q: ArrayLike, *, min_norm: float = 1e-12) -> tuple[float, float, float, float]:
    """The unit quaternion of ``q`` as floats (Python arithmetic: fast on 4 numbers); a
    ``ValueError`` for a non-finite one or one shorter than ``min_norm``."""
    try:
        if type(q) is tuple and len(q) == 4:  # the backends' readings: four floats
            w, x, y, z = map(float, q)
        else:
            arr = np.asarray(q, dtype=np.float64)
            if arr.shape != (4,):
                raise ValueError
            w, x, y, z = arr.tolist()
    except (TypeError, ValueError):
        raise ValueError(f"quaternion {q!r} is not a finite non-zero 4-vector") from None
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n == math.inf:  # the squares overflowed: maybe a huge but finite quaternion
        n = math.hypot(w, x, y, z)
    if not math.isfinite(n) or n < min_norm:
        raise ValueError(f"quaternion {[w, x, y, z]} is not a finite non-zero 4-vector")
    return w / n, x / n, y / n, z / n
