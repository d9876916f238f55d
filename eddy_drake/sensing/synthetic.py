"""Known motions to test and benchmark the pose tracker (``eddy_drake.sensing.tracking``) against.

``planar_circle``: the object's centre on a circle in the plane z = 0 at constant speed, with a
constant yaw rate, so that its velocity is known in closed form: with w = 2 pi / period,
p = R (cos wt, sin wt, 0), v = R w (-sin wt, cos wt, 0), yaw = yaw_rate t.
"""

from __future__ import annotations

import numpy as np

__all__ = ["planar_circle"]


def planar_circle(
    times, radius: float, period: float, yaw_rate: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions (n, 3) m, velocities (n, 3) m/s, yaws (n,) rad) at ``times`` (n,) s on a circle of
    ``radius`` m about the origin, one turn per ``period`` s, turning at ``yaw_rate`` rad/s."""
    times = np.asarray(times, dtype=float)
    w = 2 * np.pi / period
    positions = np.column_stack(
        [radius * np.cos(w * times), radius * np.sin(w * times), np.zeros_like(times)]
    )
    velocities = np.column_stack(
        [-radius * w * np.sin(w * times), radius * w * np.cos(w * times), np.zeros_like(times)]
    )
    return positions, velocities, yaw_rate * times
