"""Performance metrics of §5.2 and of the tracking-error figures (Figs. 13, 15, 21).

* Tracking error (Figs. 15 and 21: "average absolute error per trial"): the position error norm and
  the orientation error angle between the actual and the desired pose, per sample, and their
  time averages over a trial.
* Settling time (§5.2): the time at which the object's centre enters the sphere of radius 1% of the
  initial position error and the orientation error drops below 1% of its initial value, after which
  neither error ever exceeds its threshold again.
* Normalised path length (§5.2, Fig. 6): the distance travelled from the start to the settling
  time divided by the shortest possible distance, 99% of the initial error (the object only has to
  reach the 1% sphere).  1 is a straight path without overshoot.  The rotational analogue sums the
  angles between successive orientations.
* Saturation fraction (§5.4: "saturated at full power 75% of the time"): the share of samples at
  which the commanded dipole strength is at its limit.

States follow ``eddy_drake.common.layouts``: the first 7 entries of ``state`` (13) and ``desired_state``
(19) are both the pose [p (3), q (4)], which is all these metrics read.
"""

from __future__ import annotations

import numpy as np

from eddy_drake.common.layouts import POSITION, QUATERNION
from eddy_drake.common.rotations import angle_between
from eddy_drake.common.validation import as_finite_array, as_nonnegative_array, as_positive_array

SETTLING_FRACTION = 0.01
"""§5.2's settling band: 1% of the initial error."""


def position_error(actual_positions, desired_positions) -> np.ndarray:
    """Euclidean distance per sample, m: (..., 3) and (..., 3) -> (...)."""
    actual = np.asarray(actual_positions, dtype=float)
    desired = np.asarray(desired_positions, dtype=float)
    return np.linalg.norm(actual - desired, axis=-1)


def orientation_error_angle(q_actual, q_desired) -> np.ndarray:
    """Angle of the rotation between the orientations per sample, rad in [0, pi] (sign of q ignored)."""
    return angle_between(q_actual, q_desired)


def _pose_rows(name: str, states, count: int | None = None) -> np.ndarray:
    states = as_finite_array(name, states)
    if states.ndim != 2 or states.shape[1] < 7:
        raise ValueError(
            f"{name}: expected shape (N, >= 7) with the pose first, got {states.shape}"
        )
    if count is not None and states.shape[0] != count:
        raise ValueError(f"{name}: expected {count} rows (one per time), got {states.shape[0]}")
    return states


def _time_average(times: np.ndarray, values: np.ndarray) -> float:
    """Trapezoidal time average (robust to uneven sampling); the value itself for one sample."""
    if times.size == 1:
        return float(values[0])
    # Written out: np.trapezoid is numpy >= 2 only and pyproject allows 1.26.
    integral = np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(times))
    return float(integral / (times[-1] - times[0]))


def tracking_summary(times, actual_states, desired_states) -> dict[str, float]:
    """Time-averaged and worst tracking errors of one trial.

    Args:
        times: (N,) sample times, s, strictly increasing.
        actual_states: (N, >= 7) rows starting with the pose [p, q] (``state`` layout).
        desired_states: (N, >= 7) rows starting with the pose (``desired_state`` layout).

    Returns:
        ``mean_position_error`` (m, trapezoidal time average), ``max_position_error``,
        ``final_position_error``, ``mean_orientation_error`` (rad), ``max_orientation_error``,
        ``final_orientation_error``, and ``duration`` (s).

    Raises:
        ValueError: naming ``times``, ``actual_states`` or ``desired_states`` on bad shapes or NaN.
    """
    times = as_finite_array("times", times)
    if times.ndim != 1 or times.size == 0:
        raise ValueError(f"times: expected shape (N,) with N >= 1, got {times.shape}")
    if np.any(np.diff(times) <= 0.0):
        raise ValueError("times: must be strictly increasing")
    actual = _pose_rows("actual_states", actual_states, times.size)
    desired = _pose_rows("desired_states", desired_states, times.size)
    position = position_error(actual[:, POSITION], desired[:, POSITION])
    orientation = orientation_error_angle(actual[:, QUATERNION], desired[:, QUATERNION])
    return {
        "mean_position_error": _time_average(times, position),
        "max_position_error": float(position.max()),
        "final_position_error": float(position[-1]),
        "mean_orientation_error": _time_average(times, orientation),
        "max_orientation_error": float(orientation.max()),
        "final_orientation_error": float(orientation[-1]),
        "duration": float(times[-1] - times[0]),
    }


def settling_index(
    position_error, orientation_error, fraction: float = SETTLING_FRACTION
) -> int | None:
    """First sample from which both errors stay within ``fraction`` of their initial values.

    An error whose initial value is zero has no scale and is ignored (a position-only or
    orientation-only trial); if both are zero the trial is settled from sample 0.

    Returns:
        The index, or None if the last sample is still outside the band (never settles).
    """
    position = as_nonnegative_array("position_error", position_error)
    orientation = as_nonnegative_array("orientation_error", orientation_error)
    if position.ndim != 1 or position.size == 0 or orientation.shape != position.shape:
        raise ValueError(
            "position_error, orientation_error: expected equal shapes (N,), got "
            f"{position.shape} and {orientation.shape}"
        )
    fraction = float(as_positive_array("fraction", fraction))
    inside = np.ones(position.size, dtype=bool)
    for error in (position, orientation):
        if error[0] > 0.0:
            inside &= error <= fraction * error[0]
    outside = np.flatnonzero(~inside)
    if outside.size == 0:
        return 0
    if outside[-1] == position.size - 1:
        return None
    return int(outside[-1] + 1)


def settling_time(
    times, position_error, orientation_error, fraction: float = SETTLING_FRACTION
) -> float | None:
    """§5.2's settling time: ``times[settling_index(...)]``, or None if the trial never settles.

    Time is resolved to the sampling: the first sample inside the band for good.
    """
    times = as_finite_array("times", times)
    index = settling_index(position_error, orientation_error, fraction)
    if times.shape != np.shape(position_error):
        raise ValueError(f"times: expected shape {np.shape(position_error)}, got {times.shape}")
    return None if index is None else float(times[index])


def normalized_path_length(positions, settle_index: int, initial_error: float) -> float:
    """Distance travelled over samples 0..``settle_index`` divided by 0.99 ``initial_error`` (§5.2).

    Args:
        positions: (N, 3) object positions (or (N, d) for any d).
        settle_index: index of the settling sample (``settling_index``), inclusive.
        initial_error: the initial distance to the goal, m, > 0.
    """
    positions = as_finite_array("positions", positions)
    if positions.ndim != 2:
        raise ValueError(f"positions: expected shape (N, d), got {positions.shape}")
    return _path_ratio(
        np.linalg.norm(np.diff(positions, axis=0), axis=1), settle_index, initial_error, "positions"
    )


def normalized_angular_path_length(quaternions, settle_index: int, initial_angle: float) -> float:
    """Rotation travelled (sum of angles between successive samples) over 0.99 ``initial_angle``.

    Args:
        quaternions: (N, 4) orientations [w, x, y, z].
        settle_index: index of the settling sample, inclusive.
        initial_angle: the initial orientation error, rad, > 0.
    """
    quaternions = as_finite_array("quaternions", quaternions)
    if quaternions.ndim != 2 or quaternions.shape[1] != 4:
        raise ValueError(f"quaternions: expected shape (N, 4), got {quaternions.shape}")
    steps = angle_between(quaternions[1:], quaternions[:-1])
    return _path_ratio(steps, settle_index, initial_angle, "quaternions")


def _path_ratio(steps: np.ndarray, settle_index: int, initial: float, samples_name: str) -> float:
    initial = float(as_positive_array("initial_error", initial))
    if not isinstance(settle_index, int | np.integer) or not 0 <= settle_index <= steps.size:
        raise ValueError(
            f"settle_index: expected an integer in [0, {steps.size}] (the samples of "
            f"{samples_name}), got {settle_index!r}"
        )
    return float(np.sum(steps[:settle_index]) / ((1.0 - SETTLING_FRACTION) * initial))


def saturation_fraction(dipole_strengths, max_dipole: float, tol: float = 1e-6) -> float:
    """Share of samples commanding the full dipole strength, in [0, 1].

    Args:
        dipole_strengths: (N,) commanded dipole strength per sample, A m^2, or (N, n) per source
            (a sample counts as saturated if any source is).
        max_dipole: the limit, A m^2 (40 for the Omnimagnets).
        tol: relative tolerance: saturated means m >= (1 - tol) max_dipole.
    """
    strengths = as_nonnegative_array("dipole_strengths", dipole_strengths)
    if strengths.ndim not in (1, 2) or strengths.shape[0] == 0:
        raise ValueError(f"dipole_strengths: expected shape (N,) or (N, n), got {strengths.shape}")
    max_dipole = float(as_positive_array("max_dipole", max_dipole))
    tol = float(as_nonnegative_array("tol", tol))
    saturated = strengths >= (1.0 - tol) * max_dipole
    if saturated.ndim == 2:
        saturated = saturated.any(axis=1)
    return float(np.mean(saturated))
