"""Reference trajectories: derivatives against finite differences, waypoints, the paper's tasks."""

import numpy as np
import pytest

from eddy_drake.common.layouts import DESIRED_STATE_SIZE
from eddy_drake.common.rotations import (
    angle_between,
    quaternion_conjugate,
    quaternion_from_rotation_vector,
    quaternion_from_yaw,
    quaternion_multiply,
    rotate,
    rotation_vector_from_quaternion,
    yaw_from_quaternion,
)
from eddy_drake.control.trajectories import (
    BLOCK_U_DURATION,
    SQUARE_TASK_DURATION,
    PoseTrajectory,
    block_u_task,
    regulation_task,
    square_task,
    trajectory_from_waypoints,
)


def general_trajectory(interpolation="rest_to_rest"):
    """Four 6-DOF waypoints with rotations about changing axes, one of them larger than pi/2."""
    rotation_vectors = np.array(
        [[0.0, 0.0, 0.0], [0.3, -0.2, 0.5], [1.2, 0.4, -0.9], [0.0, 2.0, 0.0]]
    )
    return PoseTrajectory(
        times=[1.0, 3.0, 4.5, 8.0],
        positions=[[0.0, 0.0, 0.0], [0.1, -0.05, 0.02], [0.12, 0.04, -0.03], [0.0, 0.0, 0.0]],
        quaternions=quaternion_from_rotation_vector(rotation_vectors),
        interpolation=interpolation,
    )


def finite_difference_angular_velocity(q_before, q_after, step):
    """World angular velocity from two quaternions 2 step apart: log(q+ q-*) / (2 step)."""
    return rotation_vector_from_quaternion(
        quaternion_multiply(q_after, quaternion_conjugate(q_before))
    ) / (2.0 * step)


@pytest.mark.parametrize("interpolation", ["rest_to_rest", "spline"])
def test_derivatives_match_finite_differences(interpolation):
    trajectory = general_trajectory(interpolation)
    step = 1e-4
    # Sample inside the segments (the acceleration of rest-to-rest jumps at the waypoints).
    times = np.array([1.3, 2.2, 2.9, 3.4, 4.0, 5.1, 6.7, 7.9])
    centre = trajectory.evaluate_many(times)
    before = trajectory.evaluate_many(times - step)
    after = trajectory.evaluate_many(times + step)
    velocity_fd = (after[:, 0:3] - before[:, 0:3]) / (2.0 * step)
    np.testing.assert_allclose(centre[:, 7:10], velocity_fd, rtol=1e-6, atol=1e-10)
    acceleration_fd = (after[:, 7:10] - before[:, 7:10]) / (2.0 * step)
    np.testing.assert_allclose(centre[:, 13:16], acceleration_fd, rtol=1e-5, atol=1e-9)
    omega_fd = finite_difference_angular_velocity(before[:, 3:7], after[:, 3:7], step)
    np.testing.assert_allclose(centre[:, 10:13], omega_fd, rtol=1e-6, atol=1e-9)
    alpha_fd = (after[:, 10:13] - before[:, 10:13]) / (2.0 * step)
    np.testing.assert_allclose(centre[:, 16:19], alpha_fd, rtol=1e-5, atol=1e-8)


def test_quaternion_derivative_kinematics():
    # q_dot = 1/2 [0, omega] * q for a world-frame angular velocity.
    trajectory = general_trajectory()
    step = 1e-5
    for t in (2.1, 3.7, 6.0):
        state = trajectory.evaluate(t)
        q_dot_fd = (trajectory.evaluate(t + step)[3:7] - trajectory.evaluate(t - step)[3:7]) / (
            2 * step
        )
        expected = 0.5 * quaternion_multiply(np.concatenate([[0.0], state[10:13]]), state[3:7])
        np.testing.assert_allclose(q_dot_fd, expected, atol=1e-8)


@pytest.mark.parametrize("interpolation", ["rest_to_rest", "spline"])
def test_waypoints_are_hit(interpolation):
    trajectory = general_trajectory(interpolation)
    states = trajectory.evaluate_many(trajectory.times)
    assert states.shape == (4, DESIRED_STATE_SIZE)
    np.testing.assert_allclose(states[:, 0:3], trajectory.positions, atol=1e-14)
    np.testing.assert_allclose(angle_between(states[:, 3:7], trajectory.quaternions), 0, atol=1e-7)
    # The input quaternions, up to sign, are the stored ones.
    given = quaternion_from_rotation_vector(np.array([[0.0, 2.0, 0.0]]))
    np.testing.assert_allclose(angle_between(trajectory.quaternions[3], given), 0.0, atol=1e-7)


def test_rest_at_every_waypoint_and_straight_segments():
    trajectory = general_trajectory()
    step = 1e-7
    for t in trajectory.times:
        for sample in (t - step, t + step):
            np.testing.assert_allclose(trajectory.evaluate(sample)[7:13], 0.0, atol=1e-6)
    # Rest-to-rest segments run straight between the waypoints: the midpoint is the mean.
    middle = trajectory.evaluate(2.0)
    np.testing.assert_allclose(middle[0:3], [0.05, -0.025, 0.01], atol=1e-15)
    # Hand value: at u = 1/2 the speed is 1.5 * length / duration along the segment.
    np.testing.assert_allclose(middle[7:10], 1.5 * np.array([0.1, -0.05, 0.02]) / 2.0, rtol=1e-12)


def test_spline_mode_rests_only_at_the_ends():
    trajectory = general_trajectory("spline")
    np.testing.assert_allclose(trajectory.evaluate(1.0 + 1e-9)[7:10], 0.0, atol=1e-8)
    np.testing.assert_allclose(trajectory.evaluate(8.0 - 1e-9)[7:10], 0.0, atol=1e-8)
    assert np.linalg.norm(trajectory.evaluate(3.0)[7:10]) > 1e-3


def test_holds_before_start_and_after_end():
    trajectory = general_trajectory()
    early = trajectory.evaluate_many([-5.0, 0.0, 0.999])
    late = trajectory.evaluate_many([8.0, 9.0, 1e6])
    np.testing.assert_allclose(early[:, 0:3], 0.0)
    np.testing.assert_allclose(early[:, 3:7], np.tile([1.0, 0, 0, 0], (3, 1)))
    np.testing.assert_allclose(late[:, 0:3], 0.0, atol=1e-15)
    end_quaternion = quaternion_from_rotation_vector([0.0, 2.0, 0.0])
    np.testing.assert_allclose(angle_between(late[:, 3:7], end_quaternion), 0.0, atol=1e-7)
    np.testing.assert_array_equal(early[:, 7:], 0.0)
    np.testing.assert_array_equal(late[:, 7:], 0.0)
    assert trajectory.start_time == 1.0 and trajectory.end_time == 8.0


def test_quaternions_stay_sign_continuous():
    # Waypoints given with alternating signs must not make the reference jump to -q.
    yaws = np.array([0.0, 1.0, 2.0, 3.0])
    quaternions = quaternion_from_yaw(yaws) * np.array([1.0, -1.0, 1.0, -1.0])[:, None]
    trajectory = PoseTrajectory([0.0, 1.0, 2.0, 3.0], np.zeros((4, 3)), quaternions)
    q = trajectory.evaluate_many(np.linspace(0.0, 3.0, 301))[:, 3:7]
    assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0.99)
    np.testing.assert_allclose(
        np.unwrap(yaw_from_quaternion(q))[[0, 100, 200, 300]], yaws, atol=1e-12
    )


@pytest.mark.parametrize("interpolation", ["rest_to_rest", "spline"])
def test_scalar_and_vectorised_paths_agree(interpolation):
    # evaluate() has its own scalar arithmetic; it must give evaluate_many's rows, including at the
    # waypoints, the ends, and a zero-rotation segment.
    trajectory = PoseTrajectory(
        [0.0, 1.0, 2.5, 4.0],
        [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.2, -0.1], [0.0, 0.0, 0.0]],
        quaternion_from_rotation_vector([[0.0, 0, 0], [0.0, 0, 0], [0.5, -1.0, 2.0], [0.0, 3, 0]]),
        interpolation=interpolation,
    )
    times = np.concatenate([[-1.0, 0.0, 1.0, 2.5, 4.0, 7.0], np.linspace(0.01, 3.99, 37)])
    many = trajectory.evaluate_many(times)
    for row, t in zip(many, times, strict=True):
        np.testing.assert_allclose(trajectory.evaluate(t), row, rtol=1e-13, atol=1e-15)


def test_single_waypoint_is_a_setpoint():
    trajectory = PoseTrajectory([2.0], [[1.0, 2.0, 3.0]], [[0.0, 0.0, 0.0, 2.0]])
    state = trajectory.evaluate(10.0)
    np.testing.assert_allclose(state[:7], [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(state[7:], 0.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"times": [0.0, 1.0, 1.0]}, "times"),
        ({"times": [0.0, 2.0, 1.0]}, "times"),
        ({"times": [0.0, np.nan, 2.0]}, "times"),
        ({"positions": np.zeros((3, 2))}, "positions"),
        ({"positions": [[0, 0, 0], [np.nan, 0, 0], [0, 0, 0]]}, "positions"),
        ({"quaternions": np.zeros((3, 4))}, "quaternions"),
        ({"quaternions": np.ones((2, 4))}, "quaternions"),
        ({"interpolation": "linear"}, "interpolation"),
    ],
)
def test_invalid_waypoints_name_the_field(kwargs, field):
    arguments = {
        "times": [0.0, 1.0, 2.0],
        "positions": np.zeros((3, 3)),
        "quaternions": np.tile([1.0, 0, 0, 0], (3, 1)),
    }
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=field):
        PoseTrajectory(**arguments)


def test_trajectory_from_waypoints_durations_and_yaws():
    trajectory = trajectory_from_waypoints(
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], [2.0, 3.0], yaws=[0.0, 0.0, 0.5], start_time=10.0
    )
    np.testing.assert_allclose(trajectory.times, [10.0, 12.0, 15.0])
    np.testing.assert_allclose(trajectory.positions[:, 2], 0.0)
    np.testing.assert_allclose(yaw_from_quaternion(trajectory.evaluate(20.0)[3:7]), 0.5)
    uniform = trajectory_from_waypoints(np.zeros((4, 3)), 5.0)
    np.testing.assert_allclose(uniform.times, [0.0, 5.0, 10.0, 15.0])
    with pytest.raises(ValueError, match="segment_durations"):
        trajectory_from_waypoints(np.zeros((3, 3)), [1.0, 0.0])
    with pytest.raises(ValueError, match="segment_durations"):
        trajectory_from_waypoints(np.zeros((3, 3)), [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="yaws"):
        trajectory_from_waypoints(np.zeros((3, 3)), 1.0, yaws=[0.0, 1.0])
    with pytest.raises(ValueError, match="positions"):
        trajectory_from_waypoints(np.zeros((3, 4)), 1.0)


def signed_area(points):
    """Shoelace formula; > 0 for a counter-clockwise polygon."""
    x, y = points[:, 0], points[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def test_square_task_geometry_and_timing():
    trajectory = square_task(center=(0.01, -0.02), half_size=0.05)
    assert trajectory.start_time == 0.0
    assert trajectory.end_time == pytest.approx(SQUARE_TASK_DURATION)
    positions = trajectory.positions
    np.testing.assert_allclose(positions[0], [0.01, -0.02, 0.0])  # starts at the centre
    corners = positions[1::2]  # each corner is reached, then held for the turn
    np.testing.assert_allclose(positions[2::2], corners[:4])
    np.testing.assert_allclose(np.abs(corners[:4, :2] - [0.01, -0.02]), 0.05)
    np.testing.assert_allclose(corners[-1], corners[0])  # closes the square
    # Counter-clockwise: positive signed area, 0.1 m x 0.1 m.
    path = trajectory.evaluate_many(np.linspace(360.0, 2400.0, 4001))[:, 0:2]
    assert signed_area(path) == pytest.approx(0.01, rel=1e-6)


def test_square_task_heading_toward_next_corner_on_edges():
    trajectory = square_task()
    times = trajectory.times
    # Segments: approach, then (turn, edge) x 4.
    for edge in range(4):
        start, end = times[2 + 2 * edge], times[3 + 2 * edge]
        target = trajectory.positions[3 + 2 * edge]
        for t in np.linspace(start, end, 7)[:-1]:
            state = trajectory.evaluate(t)
            heading = rotate(state[3:7], [1.0, 0.0, 0.0])
            toward = target - state[0:3]
            toward /= np.linalg.norm(toward)
            np.testing.assert_allclose(heading, toward, atol=1e-12)
            np.testing.assert_allclose(state[10:13], 0.0, atol=1e-15)  # heading held
            # And the motion points along the heading (or is at rest at the corner).
            assert np.dot(state[7:10], heading) >= 0.0
            np.testing.assert_allclose(np.cross(state[7:10], heading), 0.0, atol=1e-18)


def test_square_task_turns_in_place_counter_clockwise():
    trajectory = square_task()
    times = trajectory.times
    for edge in range(1, 4):
        start, end = times[1 + 2 * edge], times[2 + 2 * edge]
        states = trajectory.evaluate_many(np.linspace(start, end, 21))
        np.testing.assert_allclose(states[:, 0:3] - states[0, 0:3], 0.0, atol=1e-15)  # in place
        np.testing.assert_array_equal(states[:, 7:10], 0.0)
        assert np.all(states[1:-1, 12] > 0.0)  # positive rotation about z
        np.testing.assert_allclose(angle_between(states[0, 3:7], states[-1, 3:7]), np.pi / 2)


def test_square_task_rejects_bad_sizes():
    with pytest.raises(ValueError, match="half_size"):
        square_task(half_size=0.0)
    with pytest.raises(ValueError, match="turn_time"):
        square_task(turn_time=-1.0)
    with pytest.raises(ValueError, match="center"):
        square_task(center=(0.0, 0.0, 0.0))


def test_block_u_task():
    trajectory = block_u_task(center=(0.02, 0.0), scale=0.04)
    assert len(trajectory.times) == 14
    assert trajectory.end_time == pytest.approx(BLOCK_U_DURATION)
    outline = trajectory.positions[1:-1, 0:2]
    assert signed_area(outline) > 0.0
    # Hand area of the letter in letter units: 2 x 2 box minus the gap (0.6 x 1.5) minus the two
    # notches under the serifs (0.2 x 1.75 each) = 4 - 0.9 - 0.7 = 2.4.
    assert signed_area(outline) == pytest.approx(2.4 * 0.04**2)
    np.testing.assert_allclose(trajectory.positions[0], [0.02, 0.0, 0.0])
    np.testing.assert_allclose(trajectory.positions[-1], trajectory.positions[1])
    states = trajectory.evaluate_many(np.linspace(0.0, BLOCK_U_DURATION, 500))
    np.testing.assert_allclose(angle_between(states[:, 3:7], [1.0, 0, 0, 0]), 0.0, atol=1e-7)
    np.testing.assert_array_equal(states[:, 10:13], 0.0)
    # Time shared by length: the same peak speed 1.5 L / T on every segment.
    lengths = np.linalg.norm(np.diff(trajectory.positions, axis=0), axis=1)
    np.testing.assert_allclose(
        lengths / np.diff(trajectory.times), lengths[0] / trajectory.times[1]
    )
    uniform = block_u_task(segment_time=10.0, time_by_length=False)
    np.testing.assert_allclose(np.diff(uniform.times), 10.0)


def test_regulation_task():
    initial = np.concatenate(
        [[0.02, -0.01, 0.03], quaternion_from_rotation_vector([0.4, 0.0, -0.3])]
    )
    trajectory = regulation_task(initial, duration=40.0, start_time=5.0)
    assert (trajectory.start_time, trajectory.end_time) == (5.0, 45.0)
    np.testing.assert_allclose(trajectory.evaluate(0.0)[:7], initial)
    final = trajectory.evaluate(50.0)
    np.testing.assert_allclose(final[:3], 0.0, atol=1e-15)
    np.testing.assert_allclose(angle_between(final[3:7], [1.0, 0, 0, 0]), 0.0, atol=1e-7)
    # Straight line, shortest rotation: at the midpoint half way in both.
    middle = trajectory.evaluate(25.0)
    np.testing.assert_allclose(middle[:3], initial[:3] / 2.0, atol=1e-15)
    np.testing.assert_allclose(
        rotation_vector_from_quaternion(middle[3:7]), [0.2, 0.0, -0.15], atol=1e-12
    )
    step = regulation_task(initial, duration=0.0)
    np.testing.assert_allclose(step.evaluate(0.0)[:7], [0, 0, 0, 1, 0, 0, 0])
    with pytest.raises(ValueError, match="initial_pose7"):
        regulation_task([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="final_pose7"):
        regulation_task(initial, final_pose7=np.zeros(7))
    with pytest.raises(ValueError, match="duration"):
        regulation_task(initial, duration=-1.0)
