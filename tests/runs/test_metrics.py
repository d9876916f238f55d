"""Metrics of §5.2 and the tracking-error figures, on hand-made signals with hand-computed answers."""

import numpy as np
import pytest

from eddy_drake.runs.metrics import (
    normalized_angular_path_length,
    normalized_path_length,
    orientation_error_angle,
    position_error,
    saturation_fraction,
    settling_index,
    settling_time,
    tracking_summary,
)


def yaw_quaternion(yaw):
    yaw = np.asarray(yaw, dtype=float)
    zeros = np.zeros_like(yaw)
    return np.stack([np.cos(yaw / 2), zeros, zeros, np.sin(yaw / 2)], axis=-1)


def test_position_error_is_a_norm_per_sample():
    actual = np.array([[3.0, 4.0, 0.0], [1.0, 1.0, 1.0]])
    desired = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, -1.0]])
    np.testing.assert_allclose(position_error(actual, desired), [5.0, 2.0])


def test_orientation_error_angle_ignores_quaternion_sign():
    q1 = yaw_quaternion([0.0, 0.5, 3.0])
    q2 = yaw_quaternion([0.2, -0.5, -3.0])
    # 3 and -3 rad about z differ by 6 rad, i.e. 2 pi - 6 the short way.
    np.testing.assert_allclose(orientation_error_angle(q1, -q2), [0.2, 1.0, 2 * np.pi - 6.0])


def test_tracking_summary_hand_values():
    times = np.array([0.0, 1.0, 3.0])
    actual = np.zeros((3, 13))
    actual[:, 3] = 1.0
    actual[:, 0] = [0.0, 0.1, 0.3]  # position errors 0, 0.1, 0.3 m
    desired = np.zeros((3, 19))
    desired[:, 3:7] = yaw_quaternion([0.2, 0.0, 0.4])  # orientation errors 0.2, 0, 0.4 rad
    summary = tracking_summary(times, actual, desired)
    # Trapezoids: (0 + 0.1)/2 * 1 + (0.1 + 0.3)/2 * 2 = 0.45 over 3 s.
    assert summary["mean_position_error"] == pytest.approx(0.15)
    assert summary["max_position_error"] == pytest.approx(0.3)
    assert summary["final_position_error"] == pytest.approx(0.3)
    # (0.2 + 0)/2 * 1 + (0 + 0.4)/2 * 2 = 0.5 over 3 s.
    assert summary["mean_orientation_error"] == pytest.approx(0.5 / 3)
    assert summary["max_orientation_error"] == pytest.approx(0.4)
    assert summary["duration"] == 3.0


def test_tracking_summary_rejects_bad_input():
    good = np.tile([0, 0, 0, 1, 0, 0, 0], (3, 1)).astype(float)
    with pytest.raises(ValueError, match="actual_states"):
        tracking_summary([0.0, 1.0, 2.0], good[:, :6], good)
    with pytest.raises(ValueError, match="desired_states"):
        tracking_summary([0.0, 1.0, 2.0], good, good[:2])
    with pytest.raises(ValueError, match="times"):
        tracking_summary([0.0, 2.0, 1.0], good, good)
    bad = good.copy()
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="actual_states"):
        tracking_summary([0.0, 1.0, 2.0], bad, good)


def test_settling_waits_for_both_errors_to_stay_in_the_band():
    times = np.arange(8.0)
    # Band: 1% of 1.0 and of 2.0.  Position dips in at 2, leaves at 3 (overshoot), in for good at 4.
    position = np.array([1.0, 0.5, 0.005, 0.02, 0.009, 0.001, 0.0, 0.0])
    orientation = np.array([2.0, 1.0, 0.5, 0.01, 0.01, 0.03, 0.019, 0.0])
    # Orientation is out at 5 (0.03 > 0.02), in from 6: both hold from index 6.
    assert settling_index(position, orientation) == 6
    assert settling_time(times, position, orientation) == 6.0
    # Exactly on the threshold counts as inside.
    assert settling_index(np.array([1.0, 0.01]), np.array([1.0, 0.01])) == 1


def test_settling_never_and_zero_initial_error():
    position = np.array([1.0, 0.1, 0.001, 0.5])
    orientation = np.array([1.0, 0.0, 0.0, 0.0])
    assert settling_index(position, orientation) is None
    assert settling_time(np.arange(4.0), position, orientation) is None
    # A zero initial orientation error (a position-only trial) is ignored.
    assert settling_index(np.array([1.0, 0.5, 0.0]), np.zeros(3)) == 2
    assert settling_index(np.zeros(3), np.zeros(3)) == 0
    with pytest.raises(ValueError, match="position_error"):
        settling_index(np.ones(3), np.ones(4))
    with pytest.raises(ValueError, match="times"):
        settling_time(np.arange(2.0), np.ones(3), np.ones(3))


def test_normalized_path_length_straight_and_overshoot():
    # Straight from 1.0 m out to the 1% sphere: 0.99 m travelled, ratio 1.
    straight = np.column_stack([np.linspace(1.0, 0.01, 12), np.zeros(12), np.zeros(12)])
    assert normalized_path_length(straight, 11, 1.0) == pytest.approx(1.0)
    # Overshoot 0.2 m past the goal and come back: 1.0 + 0.2 + 0.2 = 1.4 m -> 1.4 / 0.99.
    overshoot = np.array([[1.0, 0.0], [0.0, 0.0], [-0.2, 0.0], [0.0, 0.0], [0.0, 0.0]])
    assert normalized_path_length(overshoot, 3, 1.0) == pytest.approx(1.4 / 0.99)
    # Only samples up to the settling index count.
    assert normalized_path_length(overshoot, 1, 1.0) == pytest.approx(1.0 / 0.99)
    # An L-shaped path: 3 + 4 for a 5 m initial error.
    corner = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 4.0, 0.0]])
    assert normalized_path_length(corner, 2, 5.0) == pytest.approx(7.0 / (0.99 * 5.0))
    with pytest.raises(ValueError, match="settle_index"):
        normalized_path_length(corner, 3, 5.0)
    with pytest.raises(ValueError, match="initial_error"):
        normalized_path_length(corner, 2, 0.0)


def test_normalized_angular_path_length():
    # 1 rad about z, overshoot to -0.1 and back to 0: 1.0 + 0.1 + 0.1 = 1.2 rad.
    yaws = np.array([1.0, 0.5, 0.0, -0.1, 0.0])
    quaternions = yaw_quaternion(yaws)
    quaternions[2] *= -1.0  # the sign of a sample must not matter
    assert normalized_angular_path_length(quaternions, 4, 1.0) == pytest.approx(1.2 / 0.99)
    with pytest.raises(ValueError, match="quaternions"):
        normalized_angular_path_length(np.zeros((3, 3)), 1, 1.0)


def test_saturation_fraction():
    strengths = np.array([40.0, 39.99999999, 20.0, 0.0, 40.0])
    assert saturation_fraction(strengths, 40.0) == pytest.approx(3 / 5)
    assert saturation_fraction(strengths, 40.0, tol=0.6) == pytest.approx(4 / 5)
    per_source = np.array([[40.0, 0.0], [10.0, 10.0], [0.0, 40.0], [0.0, 0.0]])
    assert saturation_fraction(per_source, 40.0) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="max_dipole"):
        saturation_fraction(strengths, 0.0)
    with pytest.raises(ValueError, match="dipole_strengths"):
        saturation_fraction([-1.0], 40.0)
