"""Quaternion helpers against scipy's Rotation (an independent implementation) and hand values."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from eddy_drake.common.rotations import (
    angle_between,
    matrix_to_quaternion,
    orientation_error,
    quaternion_conjugate,
    quaternion_from_rotation_vector,
    quaternion_from_yaw,
    quaternion_multiply,
    quaternion_normalize,
    quaternion_to_matrix,
    rotate,
    rotation_vector_from_quaternion,
    yaw_from_quaternion,
)


def to_scipy(q):
    """[w, x, y, z] -> scipy Rotation (scipy stores [x, y, z, w])."""
    q = np.asarray(q)
    return Rotation.from_quat(np.concatenate([q[..., 1:], q[..., :1]], axis=-1))


def from_scipy(rotation):
    xyzw = rotation.as_quat()
    return np.concatenate([xyzw[..., 3:], xyzw[..., :3]], axis=-1)


def same_rotation(q1, q2, atol=1e-12):
    """Quaternions equal up to sign."""
    q1, q2 = np.asarray(q1), np.asarray(q2)
    dot = np.abs(np.sum(q1 * q2, axis=-1))
    return np.allclose(dot, 1.0, atol=atol)


@pytest.fixture
def random_quaternions():
    return from_scipy(Rotation.random(200, random_state=7))


def test_multiply_matches_scipy_composition(random_quaternions):
    q1 = random_quaternions[:100]
    q2 = random_quaternions[100:]
    expected = from_scipy(to_scipy(q1) * to_scipy(q2))
    assert same_rotation(quaternion_multiply(q1, q2), expected)


def test_multiply_hand_values():
    # i * j = k, j * i = -k.
    i = np.array([0.0, 1.0, 0.0, 0.0])
    j = np.array([0.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(quaternion_multiply(i, j), [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(quaternion_multiply(j, i), [0.0, 0.0, 0.0, -1.0])


def test_conjugate_is_inverse(random_quaternions):
    product = quaternion_multiply(random_quaternions, quaternion_conjugate(random_quaternions))
    np.testing.assert_allclose(product, np.tile([1.0, 0.0, 0.0, 0.0], (200, 1)), atol=1e-12)


def test_normalize_and_sign():
    q = np.array([[-2.0, 0.0, 0.0, 0.0], [0.0, 3.0, 4.0, 0.0], [-1.0, 1.0, 1.0, 1.0]])
    unit = quaternion_normalize(q)
    np.testing.assert_allclose(np.linalg.norm(unit, axis=-1), 1.0)
    np.testing.assert_allclose(unit[1], [0.0, 0.6, 0.8, 0.0])
    positive = quaternion_normalize(q, positive_w=True)
    np.testing.assert_allclose(positive[0], [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(positive[2], [0.5, -0.5, -0.5, -0.5])
    with pytest.raises(ValueError, match="q"):
        quaternion_normalize([0.0, 0.0, 0.0, 0.0])


def test_wrong_shape_names_argument():
    with pytest.raises(ValueError, match="q"):
        quaternion_to_matrix([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="v"):
        rotate([1.0, 0.0, 0.0, 0.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="R"):
        matrix_to_quaternion(np.eye(4))


def test_matrix_matches_scipy(random_quaternions):
    np.testing.assert_allclose(
        quaternion_to_matrix(random_quaternions),
        to_scipy(random_quaternions).as_matrix(),
        atol=1e-12,
    )


def test_matrix_round_trip_including_half_turns(random_quaternions):
    # Half turns (w = 0) are where the trace-based formula divides by ~0; Shepperd's pivot avoids it.
    half_turns = quaternion_normalize(
        np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0, 1, 1, 1]])
    )
    near_half = quaternion_normalize(np.array([[1e-9, 1.0, -2.0, 0.5]]))
    quaternions = np.concatenate([random_quaternions, half_turns, near_half, [[1.0, 0, 0, 0]]])
    recovered = matrix_to_quaternion(quaternion_to_matrix(quaternions))
    assert same_rotation(recovered, quaternions)
    assert np.all(recovered[..., 0] >= 0.0)
    np.testing.assert_allclose(np.linalg.norm(recovered, axis=-1), 1.0)


def test_matrix_to_quaternion_matches_scipy_on_batch_shape():
    matrices = Rotation.random(12, random_state=3).as_matrix().reshape(3, 4, 3, 3)
    q = matrix_to_quaternion(matrices)
    assert q.shape == (3, 4, 4)
    expected = from_scipy(Rotation.from_matrix(matrices.reshape(12, 3, 3))).reshape(3, 4, 4)
    assert same_rotation(q, expected)


def test_exp_matches_scipy_and_is_stable_at_zero():
    rng = np.random.default_rng(1)
    vectors = rng.normal(size=(100, 3)) * rng.uniform(0.0, np.pi, size=(100, 1))
    expected = from_scipy(Rotation.from_rotvec(vectors))
    assert same_rotation(quaternion_from_rotation_vector(vectors), expected)
    np.testing.assert_array_equal(quaternion_from_rotation_vector(np.zeros(3)), [1.0, 0, 0, 0])
    tiny = np.array([1e-12, -2e-12, 3e-12])
    # First-order: q = [1, v / 2].
    np.testing.assert_allclose(
        quaternion_from_rotation_vector(tiny), [1.0, *(tiny / 2.0)], rtol=1e-12, atol=0
    )


def test_log_matches_scipy(random_quaternions):
    expected = to_scipy(random_quaternions).as_rotvec()
    np.testing.assert_allclose(
        rotation_vector_from_quaternion(random_quaternions), expected, atol=1e-12
    )


def test_log_picks_shortest_rotation():
    # -q is the same rotation; a quaternion with w < 0 encodes angle > pi the long way round.
    angle = 0.3
    q = quaternion_from_rotation_vector([0.0, 0.0, angle])
    np.testing.assert_allclose(rotation_vector_from_quaternion(-q), [0.0, 0.0, angle], atol=1e-15)
    # 300 degrees about +z is 60 degrees about -z.
    q_long = np.array([np.cos(np.radians(150)), 0.0, 0.0, np.sin(np.radians(150))])
    np.testing.assert_allclose(
        rotation_vector_from_quaternion(q_long), [0.0, 0.0, -np.pi / 3], atol=1e-14
    )


def test_log_near_zero_and_pi():
    tiny = np.array([3e-10, -1e-10, 2e-10])
    np.testing.assert_allclose(
        rotation_vector_from_quaternion(quaternion_from_rotation_vector(tiny)), tiny, rtol=1e-12
    )
    np.testing.assert_array_equal(rotation_vector_from_quaternion([1.0, 0, 0, 0]), np.zeros(3))
    axis = np.array([2.0, -1.0, 2.0]) / 3.0
    half_turn = np.array([0.0, *axis])
    np.testing.assert_allclose(rotation_vector_from_quaternion(half_turn), np.pi * axis, atol=1e-15)
    for deficit in (1e-6, 1e-9, 1e-12):
        vector = (np.pi - deficit) * axis
        recovered = rotation_vector_from_quaternion(quaternion_from_rotation_vector(vector))
        np.testing.assert_allclose(recovered, vector, atol=1e-14)


def test_yaw_round_trip_and_hand_value():
    yaws = np.linspace(-np.pi + 1e-9, np.pi, 37)
    np.testing.assert_allclose(yaw_from_quaternion(quaternion_from_yaw(yaws)), yaws, atol=1e-12)
    # A quarter turn about z maps body x to world y.
    q = quaternion_from_yaw(np.pi / 2)
    np.testing.assert_allclose(rotate(q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-15)
    # Yaw of a general rotation equals scipy's intrinsic z-y-x first angle.
    rotations = Rotation.random(50, random_state=5)
    np.testing.assert_allclose(
        yaw_from_quaternion(from_scipy(rotations)), rotations.as_euler("ZYX")[:, 0], atol=1e-12
    )


def test_orientation_error_takes_actual_to_desired(random_quaternions):
    q_desired = random_quaternions[:100]
    q_actual = random_quaternions[100:]
    error = orientation_error(q_desired, q_actual)
    # Applying the world-frame rotation exp(error) after q_actual gives q_desired.
    assert same_rotation(
        quaternion_multiply(quaternion_from_rotation_vector(error), q_actual), q_desired
    )
    assert np.all(np.linalg.norm(error, axis=-1) <= np.pi + 1e-12)
    # Hand case: desired is 0.2 rad about z from identity -> error = +0.2 z.
    np.testing.assert_allclose(
        orientation_error(quaternion_from_yaw(0.2), [1.0, 0.0, 0.0, 0.0]), [0, 0, 0.2], atol=1e-15
    )


def test_angle_between(random_quaternions):
    q1 = random_quaternions[:100]
    q2 = random_quaternions[100:]
    expected = (to_scipy(q1) * to_scipy(q2).inv()).magnitude()
    np.testing.assert_allclose(angle_between(q1, q2), expected, atol=1e-12)
    np.testing.assert_allclose(angle_between(q1, -q1), 0.0, atol=1e-7)
    np.testing.assert_allclose(
        angle_between(quaternion_from_yaw(0.0), quaternion_from_yaw(np.pi)), np.pi
    )


def test_rotate_matches_scipy(random_quaternions):
    rng = np.random.default_rng(2)
    vectors = rng.normal(size=(200, 3))
    np.testing.assert_allclose(
        rotate(random_quaternions, vectors), to_scipy(random_quaternions).apply(vectors), atol=1e-12
    )
    # Broadcasting: one quaternion, many vectors.
    q = random_quaternions[0]
    np.testing.assert_allclose(
        rotate(q, vectors), (quaternion_to_matrix(q) @ vectors.T).T, atol=1e-12
    )
