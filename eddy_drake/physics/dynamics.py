"""Rigid-body helpers and the water-tank drag of Eq. 24.

Eq. 24: f = -(a v + c |v| v), tau = -(b w + d |w| w), with the coefficients the paper fitted on its
rig (§5.1): a = 8.12e-3 N s/m, b = 1.13e-5 N m s/rad, c = 2.15 N s^2/m^2, d = 1.90e-4 N m s^2/rad^2.
The tank only observes planar motion, so the planar simulator applies it to (vx, vy, wz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from eddy_drake.common.kernel_arrays import kernel_array


@dataclass(frozen=True)
class DragCoefficients:
    linear_translational: float = 8.12e-3  # a, N s / m
    linear_rotational: float = 1.13e-5  # b, N m s / rad
    quadratic_translational: float = 2.15  # c, N s^2 / m^2
    quadratic_rotational: float = 1.90e-4  # d, N m s^2 / rad^2


PAPER_DRAG = DragCoefficients()


def drag_wrench(velocity, coefficients: DragCoefficients = PAPER_DRAG) -> np.ndarray:
    """Eq. 24 for spatial velocities (..., 6) = [v (3), w (3)]; returns the drag wrench (..., 6)."""
    velocity = np.asarray(velocity, dtype=float)
    if velocity.shape == (6,):  # one velocity (the controller, every step): plain floats
        vx, vy, vz, wx, wy, wz = velocity.tolist()
        c = coefficients
        linear = -(
            c.linear_translational
            + c.quadratic_translational * math.sqrt(vx * vx + vy * vy + vz * vz)
        )
        angular = -(
            c.linear_rotational + c.quadratic_rotational * math.sqrt(wx * wx + wy * wy + wz * wz)
        )
        return np.array(
            [linear * vx, linear * vy, linear * vz, angular * wx, angular * wy, angular * wz]
        )
    out = np.empty(velocity.shape)
    c = coefficients
    _drag_rows(
        kernel_array(velocity).reshape(-1, 6),
        c.linear_translational,
        c.quadratic_translational,
        c.linear_rotational,
        c.quadratic_rotational,
        out.reshape(-1, 6),
    )
    return out


@numba.njit(cache=True)
def _drag_rows(velocities, linear_t, quadratic_t, linear_r, quadratic_r, out):
    """Eq. 24 per row of velocities (N, 6) into out (N, 6); callable from the estimator's kernels."""
    for k in range(velocities.shape[0]):
        vx, vy, vz = velocities[k, 0], velocities[k, 1], velocities[k, 2]
        wx, wy, wz = velocities[k, 3], velocities[k, 4], velocities[k, 5]
        linear = -(linear_t + quadratic_t * math.sqrt(vx * vx + vy * vy + vz * vz))
        angular = -(linear_r + quadratic_r * math.sqrt(wx * wx + wy * wy + wz * wz))
        out[k, 0], out[k, 1], out[k, 2] = linear * vx, linear * vy, linear * vz
        out[k, 3], out[k, 4], out[k, 5] = angular * wx, angular * wy, angular * wz


def drag_wrench_jacobian(velocity, coefficients: DragCoefficients = PAPER_DRAG) -> np.ndarray:
    """d(drag)/d(velocity), (..., 6, 6): -(k I + q (|v| I + v v^T / |v|)) per block."""
    velocity = np.asarray(velocity, dtype=float)
    jac = np.zeros(velocity.shape[:-1] + (6, 6))
    for block, (k, q) in enumerate(
        [
            (coefficients.linear_translational, coefficients.quadratic_translational),
            (coefficients.linear_rotational, coefficients.quadratic_rotational),
        ]
    ):
        v = velocity[..., 3 * block : 3 * block + 3]
        norm = np.linalg.norm(v, axis=-1)[..., None, None]
        outer = v[..., :, None] * v[..., None, :] / np.maximum(norm, 1e-300)
        jac[..., 3 * block : 3 * block + 3, 3 * block : 3 * block + 3] = -(
            k * np.eye(3) + q * (norm * np.eye(3) + outer)
        )
    return jac
