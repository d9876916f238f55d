"""Camera model, marker rendering, detection and PnP: round trips against the true pose."""

import cv2
import numpy as np
import pytest

from eddy_drake.common.rotations import (
    angle_between,
    quaternion_from_rotation_vector,
    quaternion_from_yaw,
    yaw_from_quaternion,
)
from eddy_drake.sensing.vision import (
    ArucoMarker,
    MarkerPoseEstimator,
    MarkerRenderer,
    PinholeCamera,
    marker_pose_in_camera,
    refine_corners_by_edges,
    top_down_camera,
)

CAMERA = top_down_camera(0.5)
MARKER = ArucoMarker()  # DICT_4X4_50, id 0, 5 cm


def pose7(position, quaternion):
    return np.concatenate([np.asarray(position, dtype=float), quaternion])


def yaw_error_deg(estimate, yaw):
    return np.degrees(abs(np.angle(np.exp(1j * (yaw_from_quaternion(estimate[3:]) - yaw)))))


def true_corners(camera, marker, pose):
    camera_R_marker, camera_p_marker = marker_pose_in_camera(camera, marker, pose)
    points = marker.corner_points @ camera_R_marker.T + camera_p_marker
    pixels = points[:, :2] / points[:, 2:3] * [camera.fx, camera.fy]
    return pixels + [camera.cx, camera.cy]


# --- the camera model ---------------------------------------------------------------------------


def test_projection_by_hand():
    # Camera 0.5 m above the origin looking down: (0.1, 0.05, 0) is 0.5 m ahead, 0.1 m to the right
    # and 0.05 m up in the image: u = 319.5 + 600 * 0.1 / 0.5 = 439.5, v = 239.5 - 600 * 0.05 / 0.5.
    assert np.allclose(CAMERA.project([0.1, 0.05, 0.0]), [439.5, 179.5])
    assert np.allclose(CAMERA.project([0.0, 0.0, 0.25]), [319.5, 239.5])
    assert np.allclose(CAMERA.project([0.05, 0.0, 0.25]), [319.5 + 600 * 0.05 / 0.25, 239.5])
    assert np.allclose(CAMERA.intrinsic_matrix, [[600, 0, 319.5], [0, 600, 239.5], [0, 0, 1]])


def test_the_top_view_is_not_mirrored():
    # The printed marker's top-left corner (corner 0) of a body at rest shows up at the top left.
    renderer = MarkerRenderer(CAMERA, MARKER, noise_std=0.0)
    estimator = MarkerPoseEstimator(CAMERA, MARKER)
    image = renderer.render(pose7([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]))
    corners = estimator.detect_corners(image)
    assert corners is not None
    assert corners[0, 0] < corners[1, 0] and corners[0, 1] < corners[3, 1]
    # 5 cm at 0.5 m with f = 600 px: 60 px a side, centred on the principal point.
    assert np.allclose(np.linalg.norm(corners[1] - corners[0]), 60.0, atol=0.1)
    assert np.allclose(corners.mean(axis=0), [319.5, 239.5], atol=0.1)


# --- round trips --------------------------------------------------------------------------------

PLANAR_POSES = [
    ([0.0, 0.0, 0.0], 0.0),
    ([0.1, 0.05, 0.0], 0.5),
    ([-0.12, 0.08, 0.0], -2.0),
    ([0.15, -0.1, 0.0], 3.0),
    ([-0.05, -0.12, 0.0], 1.3),
    ([0.2, 0.13, 0.0], -0.8),
]


@pytest.mark.parametrize("edge_refinement", [True, False])
@pytest.mark.parametrize("position, yaw", PLANAR_POSES)
def test_round_trip_planar_poses(position, yaw, edge_refinement):
    renderer = MarkerRenderer(CAMERA, MARKER, noise_std=2.0, seed=3)
    estimator = MarkerPoseEstimator(CAMERA, MARKER, edge_refinement=edge_refinement)
    pose = pose7(position, quaternion_from_yaw(yaw))
    estimate = estimator.estimate(renderer.render(pose, np.random.default_rng(1)))
    assert estimate is not None
    assert np.linalg.norm(estimate[:3] - pose[:3]) < 3e-3
    assert yaw_error_deg(estimate, yaw) < 1.0
    if edge_refinement:  # the default pipeline is an order of magnitude better
        assert np.linalg.norm(estimate[:3] - pose[:3]) < 0.5e-3
        assert yaw_error_deg(estimate, yaw) < 0.2


@pytest.mark.parametrize("rotation_vector", [[0.35, 0.0, 0.0], [0.0, 0.3, 0.5], [-0.4, 0.2, 2.0]])
def test_round_trip_tilted_poses(rotation_vector):
    renderer = MarkerRenderer(CAMERA, MARKER, noise_std=2.0, seed=3)
    estimator = MarkerPoseEstimator(CAMERA, MARKER)
    quaternion = quaternion_from_rotation_vector(rotation_vector)
    pose = pose7([0.03, -0.02, 0.02], quaternion)
    estimate = estimator.estimate(renderer.render(pose, np.random.default_rng(2)))
    assert np.linalg.norm(estimate[:3] - pose[:3]) < 3e-3
    assert np.degrees(angle_between(estimate[3:], quaternion)) < 1.0


def test_marker_offset_on_the_body_is_undone():
    marker = ArucoMarker(
        body_p_marker=[0.02, -0.01, 0.015], body_q_marker=quaternion_from_yaw(np.pi / 2)
    )
    renderer = MarkerRenderer(CAMERA, marker, noise_std=2.0, seed=4)
    estimator = MarkerPoseEstimator(CAMERA, marker)
    pose = pose7([0.05, 0.03, 0.0], quaternion_from_yaw(0.4))
    estimate = estimator.estimate(renderer.render(pose, np.random.default_rng(3)))
    assert np.linalg.norm(estimate[:3] - pose[:3]) < 1e-3
    assert yaw_error_deg(estimate, 0.4) < 0.2
    # The marker itself sits 0.015 m higher and turned by 90 deg: its image is not the body pose.
    plain = MarkerPoseEstimator(CAMERA, ArucoMarker()).estimate(
        renderer.render(pose, np.random.default_rng(3))
    )
    assert np.isclose(plain[2], 0.015, atol=1e-3)
    assert np.isclose(yaw_error_deg(plain, 0.4), 90.0, atol=0.5)


def test_other_heights_and_a_5x5_marker():
    for height in (0.3, 0.7):
        camera = top_down_camera(height)
        marker = ArucoMarker(dictionary="DICT_5X5_50", marker_id=7, side=0.06)
        renderer = MarkerRenderer(camera, marker, noise_std=2.0, seed=5)
        estimator = MarkerPoseEstimator(camera, marker)
        pose = pose7([0.04, -0.03, 0.0], quaternion_from_yaw(-1.0))
        estimate = estimator.estimate(renderer.render(pose, np.random.default_rng(4)))
        assert np.linalg.norm(estimate[:3] - pose[:3]) < 3e-3
        assert yaw_error_deg(estimate, -1.0) < 1.0
        # A different id of the same dictionary is not this marker.
        other = MarkerPoseEstimator(camera, ArucoMarker(dictionary="DICT_5X5_50", marker_id=8))
        assert other.estimate(renderer.render(pose, np.random.default_rng(4))) is None


def test_edge_refinement_removes_the_corner_bias():
    renderer = MarkerRenderer(CAMERA, MARKER, noise_std=0.0)
    estimator = MarkerPoseEstimator(CAMERA, MARKER)
    for yaw in np.linspace(0.0, 1.5, 6):
        pose = pose7([0.05, 0.02, 0.0], quaternion_from_yaw(yaw))
        image = renderer.render(pose)
        truth = true_corners(CAMERA, MARKER, pose)
        aruco = estimator.detect_aruco_corners(image)
        refined = refine_corners_by_edges(image, aruco, 10.0)
        assert np.max(np.abs(refined - truth)) < 0.1
        assert np.mean(np.abs(refined - truth)) < 0.5 * np.mean(np.abs(aruco - truth))


# --- misses -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "pose",
    [
        pose7([1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]),  # out of view (the view is +-0.27 m wide)
        pose7([0.0, 0.0, 0.0], quaternion_from_rotation_vector([np.pi, 0.0, 0.0])),  # face down
        pose7([0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]),  # above (behind) the camera
        pose7([0.265, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]),  # half out of the frame
    ],
)
def test_a_marker_out_of_view_is_a_miss(pose):
    renderer = MarkerRenderer(CAMERA, MARKER, noise_std=2.0, seed=6)
    estimator = MarkerPoseEstimator(CAMERA, MARKER)
    assert estimator.estimate(renderer.render(pose, np.random.default_rng(5))) is None


def test_a_blank_noisy_frame_is_a_miss():
    renderer = MarkerRenderer(CAMERA, MARKER, noise_std=8.0, seed=7)
    image = renderer.blank()
    noisy = renderer._add_noise(image, np.random.default_rng(6))
    assert MarkerPoseEstimator(CAMERA, MARKER).estimate(noisy) is None


# --- noise --------------------------------------------------------------------------------------


@pytest.mark.parametrize("fresh_noise", [False, True])
def test_seeded_noise_is_deterministic_and_has_the_right_spread(fresh_noise):
    pose = pose7([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
    first = MarkerRenderer(CAMERA, MARKER, noise_std=3.0, seed=8, fresh_noise=fresh_noise)
    second = MarkerRenderer(CAMERA, MARKER, noise_std=3.0, seed=8, fresh_noise=fresh_noise)
    a = first.render(pose, np.random.default_rng(42))
    b = second.render(pose, np.random.default_rng(42))
    c = first.render(pose, np.random.default_rng(43))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    clean = MarkerRenderer(CAMERA, MARKER, noise_std=0.0).render(pose)
    background = (a.astype(float) - clean)[:100, :100]  # away from the marker, far from 0 and 255
    assert abs(background.mean()) < 0.1
    assert np.isclose(background.std(), np.sqrt(3.0**2 + 1.0 / 12.0), rtol=0.05)  # + rounding
    with pytest.raises(ValueError, match="rng"):
        first.render(pose)


# --- lens distortion ----------------------------------------------------------------------------

# A moderate barrel lens, like a webcam's (OpenCV's k1, k2, p1, p2, k3).
DISTORTION = [-0.25, 0.08, 0.001, -0.0005, 0.0]
DISTORTED_CAMERA = top_down_camera(0.5, distortion=DISTORTION)


def test_projection_through_the_lens_is_opencv_s():
    points = np.array([[0.1, 0.06, 0.0], [-0.15, -0.1, 0.02], [0.0, 0.0, 0.0], [0.2, 0.0, -0.01]])
    expected, _ = cv2.projectPoints(
        DISTORTED_CAMERA.world_to_camera(points),
        np.zeros(3),
        np.zeros(3),
        DISTORTED_CAMERA.intrinsic_matrix,
        np.array(DISTORTION),
    )
    np.testing.assert_allclose(DISTORTED_CAMERA.project(points), expected.reshape(-1, 2), atol=1e-9)
    # The renderer's inverse map sends every pixel's ray back through the lens onto that pixel.
    map_x, map_y = DISTORTED_CAMERA.undistorted_pixel_maps()
    ideal = np.stack([map_x, map_y], axis=-1).astype(float)
    normalised = (ideal - [DISTORTED_CAMERA.cx, DISTORTED_CAMERA.cy]) / DISTORTED_CAMERA.fx
    rows, columns = np.mgrid[0:480, 0:640]
    seen = DISTORTED_CAMERA.pixels_of_normalized(normalised)
    np.testing.assert_allclose(seen, np.stack([columns, rows], axis=-1), atol=2e-3)


@pytest.fixture(scope="module")
def distorted_frames():
    """Frames of the marker through the barrel lens, off the optical axis (where it bends most)."""
    renderer = MarkerRenderer(DISTORTED_CAMERA, MARKER, seed=4)
    rng = np.random.default_rng(9)
    poses = [
        pose7(position, quaternion_from_yaw(yaw))
        for position, yaw in [
            ([0.10, 0.06, 0.0], 0.4),
            ([-0.12, -0.08, 0.0], -1.0),
            ([0.15, -0.1, 0.0], 2.0),
        ]
    ]
    return poses, [renderer.render(pose, rng) for pose in poses]


def test_the_rendered_corners_are_where_the_lens_puts_them(distorted_frames):
    poses, frames = distorted_frames
    # Detected on the raw frame, the marker's corners are where OpenCV's model projects them
    # (cornerSubPix's own bias is 0.1-0.3 px), px away from where an ideal pinhole would.
    detector = MarkerPoseEstimator(CAMERA, MARKER)
    shifts = []
    for pose, frame in zip(poses, frames, strict=True):
        corners = detector.detect_aruco_corners(frame)
        world = true_world_corners(pose)
        np.testing.assert_allclose(corners, DISTORTED_CAMERA.project(world), atol=0.5)
        shifts.append(np.linalg.norm(corners - CAMERA.project(world), axis=1))
    assert np.min(np.mean(shifts, axis=1)) > 1.0 and np.max(shifts) > 3.0


def test_pose_error_stays_small_when_the_detector_knows_the_distortion(distorted_frames):
    poses, frames = distorted_frames
    knows = MarkerPoseEstimator(DISTORTED_CAMERA, MARKER)
    blind = MarkerPoseEstimator(CAMERA, MARKER)  # the same lens, assumed ideal
    known_errors, blind_errors = [], []
    for pose, frame in zip(poses, frames, strict=True):
        known, unknown = knows.estimate(frame), blind.estimate(frame)
        known_errors.append(np.linalg.norm(known[:3] - pose[:3]))
        blind_errors.append(np.linalg.norm(unknown[:3] - pose[:3]))
        assert angle_between(known[3:], pose[3:]) < np.radians(1.0)
    # Undistorting with the lens' own coefficients: as accurate as an ideal lens (~0.1 mm rms).
    assert max(known_errors) < 1e-3
    # Ignoring them: the marker looks shrunk towards the image centre, so PnP puts it mm to cm
    # too far away along the ray.
    assert min(blind_errors) > 5e-3 and min(blind_errors) > 5 * max(known_errors)


def true_world_corners(pose):
    """The marker's corners (4, 3) in the world for a body at ``pose`` (marker at the origin)."""
    from eddy_drake.sensing.vision import pose7_to_matrix

    rotation, position = pose7_to_matrix(pose)
    return MARKER.corner_points @ rotation.T + position


# --- validation ---------------------------------------------------------------------------------


def test_configuration_errors_name_the_field():
    with pytest.raises(ValueError, match="dictionary"):
        ArucoMarker(dictionary="DICT_9X9_50")
    with pytest.raises(ValueError, match="marker_id"):
        ArucoMarker(marker_id=50)
    with pytest.raises(ValueError, match="side"):
        ArucoMarker(side=0.0)
    with pytest.raises(ValueError, match="world_R_camera"):
        PinholeCamera(world_R_camera=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="fx"):
        PinholeCamera(fx=-1.0)
    with pytest.raises(ValueError, match="height"):
        top_down_camera(0.0)
    with pytest.raises(ValueError, match="noise_std"):
        MarkerRenderer(CAMERA, MARKER, noise_std=-1.0)
    with pytest.raises(ValueError, match="distortion"):
        PinholeCamera(distortion=[0.1, 0.0])
