"""Unit-quaternion helpers for poses, reference trajectories and orientation feedback.

Quaternions are [w, x, y, z] (Drake's order, see ``eddy_drake.common.layouts``), unit norm, and act on
world-frame vectors as ``rotate(q, v) = q v q*``.  Every function is vectorised over leading axes.

The orientation feedback of the paper's PD controller (Eq. 25) needs the rotation that takes the
actual orientation to the desired one; here that is ``orientation_error(q_desired, q_actual)``, the
rotation vector (axis times angle, world frame) of ``q_desired * conj(q_actual)``.  The exponential
and logarithm maps are written with ``sinc``/``atan2`` so they stay accurate at zero angle and at pi.

These functions are on the controllers' hot path: they check only the size of the last axis and
document the rest (quaternions assumed unit, except where normalisation is the point).
"""

from __future__ import annotations

import math

import numpy as np


def _quaternions(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] != 4:
        raise ValueError(f"q: expected quaternions of shape (..., 4) [w, x, y, z], got {q.shape}")
    return q


def _vectors(v, name: str = "v") -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.ndim == 0 or v.shape[-1] != 3:
        raise ValueError(f"{name}: expected vectors of shape (..., 3), got {v.shape}")
    return v


def quaternion_multiply(q1, q2) -> np.ndarray:
    """Hamilton product ``q1 * q2`` (apply q2 first, then q1), broadcast over leading axes."""
    q1 = _quaternions(q1)
    q2 = _quaternions(q2)
    w1, x1, y1, z1 = np.moveaxis(q1, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(q2, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def quaternion_conjugate(q) -> np.ndarray:
    """[w, -x, -y, -z]: the inverse of a unit quaternion."""
    q = _quaternions(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quaternion_normalize(q, *, positive_w: bool = False) -> np.ndarray:
    """Unit quaternion along ``q``; with ``positive_w`` also picks the sign with w >= 0.

    q and -q are the same rotation; ``positive_w`` gives a canonical representative (the one whose
    rotation angle is in [0, pi]).

    Raises:
        ValueError: if some quaternion has (near) zero norm, which has no direction.
    """
    q = _quaternions(q)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < 1e-12) or not np.all(np.isfinite(norm)):
        raise ValueError(f"q: cannot normalise a zero or non-finite quaternion (norms {norm})")
    unit = q / norm
    if positive_w:
        unit = np.where(unit[..., :1] < 0.0, -unit, unit)
    return unit


def quaternion_to_matrix(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    q = _quaternions(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    rows = [
        [1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)],
        [2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)],
        [2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def matrix_to_quaternion(R) -> np.ndarray:
    """Unit quaternions (..., 4) with w >= 0 of rotation matrices (..., 3, 3).

    Shepperd's method: each matrix uses whichever of 4 w^2, 4 x^2, 4 y^2, 4 z^2 is largest as the
    pivot, so no division by a small number happens (accurate near angle pi as well as near 0).
    """
    R = np.asarray(R, dtype=float)
    if R.ndim < 2 or R.shape[-2:] != (3, 3):
        raise ValueError(f"R: expected rotation matrices of shape (..., 3, 3), got {R.shape}")
    r00, r11, r22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    trace = r00 + r11 + r22
    # Candidate (4 * component^2) for w, x, y, z.
    pivots = np.stack(
        [1.0 + trace, 1.0 + r00 - r11 - r22, 1.0 - r00 + r11 - r22, 1.0 - r00 - r11 + r22], axis=-1
    )
    choice = np.argmax(pivots, axis=-1)
    s = 2.0 * np.sqrt(np.maximum(np.take_along_axis(pivots, choice[..., None], -1)[..., 0], 1e-300))
    d21 = R[..., 2, 1] - R[..., 1, 2]
    d02 = R[..., 0, 2] - R[..., 2, 0]
    d10 = R[..., 1, 0] - R[..., 0, 1]
    s01 = R[..., 0, 1] + R[..., 1, 0]
    s02 = R[..., 0, 2] + R[..., 2, 0]
    s12 = R[..., 1, 2] + R[..., 2, 1]
    candidates = np.stack(
        [
            np.stack([s / 4.0, d21 / s, d02 / s, d10 / s], axis=-1),
            np.stack([d21 / s, s / 4.0, s01 / s, s02 / s], axis=-1),
            np.stack([d02 / s, s01 / s, s / 4.0, s12 / s], axis=-1),
            np.stack([d10 / s, s02 / s, s12 / s, s / 4.0], axis=-1),
        ],
        axis=-2,
    )
    q = np.take_along_axis(candidates, choice[..., None, None], axis=-2)[..., 0, :]
    return quaternion_normalize(q, positive_w=True)


def quaternion_from_rotation_vector(v) -> np.ndarray:
    """Exponential map: rotation vector (axis * angle, rad) (..., 3) -> unit quaternion (..., 4).

    ``sin(angle / 2) / angle`` is evaluated as ``sinc`` so the map is exact through angle 0.
    """
    v = _vectors(v)
    angle = np.linalg.norm(v, axis=-1)
    half_sinc = 0.5 * np.sinc(angle / (2.0 * np.pi))  # sin(angle/2) / angle, = 1/2 at 0
    return np.concatenate([np.cos(0.5 * angle)[..., None], half_sinc[..., None] * v], axis=-1)


def rotation_vector_from_quaternion(q) -> np.ndarray:
    """Logarithm map: unit quaternion -> rotation vector of the shortest rotation (angle <= pi).

    The sign of q is chosen with w >= 0 (the shorter of the two equivalent rotations); the angle is
    ``2 atan2(|xyz|, w)``, accurate near 0 (where ``|xyz|`` is tiny) and near pi (where w is tiny).
    At exactly pi both signs of the axis are the same rotation; the axis of ``xyz`` is returned.
    """
    q = _quaternions(q)
    q = np.where(q[..., :1] < 0.0, -q, q)
    w = q[..., 0]
    vector = q[..., 1:]
    sine = np.linalg.norm(vector, axis=-1)
    angle = 2.0 * np.arctan2(sine, w)
    # angle / sine -> 2 / w as sine -> 0 (Taylor: 2/w - 2 sine^2 / (3 w^3)); w ~ 1 there.
    small = sine < 1e-6
    safe_sine = np.where(small, 1.0, sine)
    scale = np.where(small, 2.0 / np.where(small, w, 1.0), angle / safe_sine)
    return scale[..., None] * vector


def quaternion_from_yaw(yaw) -> np.ndarray:
    """Rotation by ``yaw`` (rad) about world z: [cos(yaw/2), 0, 0, sin(yaw/2)], shape (..., 4)."""
    yaw = np.asarray(yaw, dtype=float)
    zeros = np.zeros_like(yaw)
    return np.stack([np.cos(0.5 * yaw), zeros, zeros, np.sin(0.5 * yaw)], axis=-1)


def yaw_from_quaternion(q) -> np.ndarray:
    """Heading (rad, in (-pi, pi]) of the body x axis projected on the world xy plane.

    This is the z angle of the z-y-x (yaw-pitch-roll) decomposition; for a pure rotation about z it
    inverts ``quaternion_from_yaw``.
    """
    q = _quaternions(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def orientation_error(q_desired, q_actual) -> np.ndarray:
    """World-frame rotation vector (..., 3) of ``q_desired * conj(q_actual)``.

    It is the shortest rotation that, applied after ``q_actual``, gives ``q_desired``; the PD
    feedback torque points along it.  Its norm is ``angle_between(q_desired, q_actual)``.
    """
    if np.shape(q_desired) == (4,) and np.shape(q_actual) == (4,):
        return _orientation_error_one(q_desired, q_actual)
    return rotation_vector_from_quaternion(
        quaternion_multiply(q_desired, quaternion_conjugate(q_actual))
    )


def _orientation_error_one(q_desired, q_actual) -> np.ndarray:
    return np.array(
        orientation_error_floats(
            np.asarray(q_desired, dtype=float).tolist(), np.asarray(q_actual, dtype=float).tolist()
        )
    )


def orientation_error_floats(q_desired, q_actual) -> tuple[float, float, float]:
    """``orientation_error`` of one pair (two 4-sequences of Python floats) in plain floats: the
    controller calls it every period, where numpy's per-call overhead on 4-vectors was most of
    its cost.  Same formulas."""
    w1, x1, y1, z1 = q_desired
    w2, x2, y2, z2 = q_actual
    x2, y2, z2 = -x2, -y2, -z2  # conj(q_actual)
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    x = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    y = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    z = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    sine = math.sqrt(x * x + y * y + z * z)
    if sine < 1e-6:
        scale = 2.0 / w
    else:
        scale = 2.0 * math.atan2(sine, w) / sine
    return scale * x, scale * y, scale * z


def angle_between(q1, q2) -> np.ndarray:
    """Angle (rad, in [0, pi]) of the rotation between two orientations (sign of q ignored)."""
    relative = quaternion_multiply(q1, quaternion_conjugate(q2))
    sine = np.linalg.norm(relative[..., 1:], axis=-1)
    return 2.0 * np.arctan2(sine, np.abs(relative[..., 0]))


def rotate(q, v) -> np.ndarray:
    """Rotates vectors (..., 3) by unit quaternions (..., 4): ``q v q*`` (broadcast)."""
    q = _quaternions(q)
    v = _vectors(v)
    w = q[..., :1]
    u = q[..., 1:]
    # v' = v + 2 w (u x v) + 2 u x (u x v), cheaper than building the matrix.
    uv = np.cross(u, v)
    return v + 2.0 * w * uv + 2.0 * np.cross(u, uv)
