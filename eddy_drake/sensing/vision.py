"""Fiducial pose measurement: a pinhole camera, a rendered ArUco marker, detection and PnP.

The paper (§5.1, Figure 1) tracks the raft with "a camera above the water tank [that detects] a
fiducial marker rigidly attached to an object of interest".  This module is that measurement chain,
usable both in simulation (render the marker at the true pose, add image noise) and on the rig
(detect in a camera frame):

* ``PinholeCamera``: intrinsics fx, fy, cx, cy (640 x 480, f = 600 px by default), OpenCV's lens
  distortion [k1, k2, p1, p2, k3] (Brown-Conrady: radial k, tangential p; zero by default) and the
  camera's pose in the world; ``top_down_camera`` looks straight down (-z) at a given height.  The
  camera frame is OpenCV's: x right, y down in the image, z along the optical axis.
* ``ArucoMarker``: a predefined ``cv2.aruco`` dictionary marker of a given side, fixed to the body
  at ``body_p_marker`` / ``body_q_marker``.  The marker frame is OpenCV's (``SOLVEPNP_IPPE_SQUARE``):
  origin at the centre, x to the right of the printed image, y up, z out of the printed face.
* ``MarkerRenderer``: draws the marker (with a white quiet zone) into a grey frame with one
  ``warpPerspective`` of a small region of interest, blurs it (lens) and adds seeded Gaussian noise.
  With lens distortion the region is rendered as the ideal pinhole sees it and resampled
  (``cv2.remap``) at the undistorted position of every distorted pixel (OpenCV's model, inverted
  once per camera by OpenCV's iterative undistortion), so the image is what that lens would record.
* ``MarkerPoseEstimator``: undistorts the frame with the camera's coefficients (``cv2.remap`` with
  ``cv2.initUndistortRectifyMap``, same K) when it has any, then ``cv2.aruco.ArucoDetector`` with
  ``CORNER_REFINE_SUBPIX``, ``refine_corners_by_edges`` (which needs straight sides: the reason to
  undistort the image, not only the corners), then ``cv2.solvePnP(..., SOLVEPNP_IPPE_SQUARE)``;
  returns the body's world pose7 [p, q], or None for a missed detection.

Choices (measured in analysis/benchmarks/bench_vision.py, see analysis/notes/vision.md):

* Rendering warps only the marker's bounding box, supersampled so that the texture is never
  minified (point samples of a minified texture alias: edges snap to the pixel grid by up to
  0.3 px), then area-averaged back (a pixel integrates light like a sensor pixel), then blurred by a
  Gaussian of ``blur_sigma`` (0.7 px by default, a sharp lens).
* Image noise: a field of rounded Gaussian grey levels is drawn once from the renderer's seed; each
  frame adds a window of it at an offset drawn from the caller's ``numpy.random.Generator``.  Rounding
  before adding is exact for integer images, so a frame is exactly "true image + Gaussian noise,
  rounded, saturated".  Windows at different offsets are pixelwise uncorrelated (white noise) but not
  independent; ``fresh_noise=True`` draws a new field per frame instead (much slower; the cost is
  in analysis/notes/implementation_measurements.md).
* ``cornerSubPix`` (CORNER_REFINE_SUBPIX) is biased towards the inside of the blurred L-shaped
  corners of a marker by 0.1-0.3 px, which shrinks the marker and puts it ~1.5-2 mm too far away at
  0.5 m.  ``refine_corners_by_edges`` re-estimates each corner as the intersection of straight lines
  fitted to sub-pixel edge points along the sides, away from the corners, which removes that bias:
  median translation error 1.9 mm -> 0.07 mm, yaw 0.1 deg -> 0.01 deg (5 cm marker, 0.5 m, 2 grey
  levels of noise).  Its window for cornerSubPix is also widened to 11 x 11 px (relative size 1
  module), which halves the bias when the edge refinement is off.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from eddy_drake.common.rotations import (
    matrix_to_quaternion,
    quaternion_normalize,
    quaternion_to_matrix,
)
from eddy_drake.common.validation import as_finite_array, as_positive_array

TOP_DOWN_ROTATION = np.diag([1.0, -1.0, -1.0])
"""world_R_camera of a camera looking down -z: image x along world +x, image y along world -y."""


@dataclass(frozen=True)
class PinholeCamera:
    """A pinhole camera with OpenCV's lens distortion, and its pose in the world.

    Pixel centres are at integer coordinates (OpenCV's convention); the default principal point is
    the image centre ((width - 1) / 2, (height - 1) / 2).  ``distortion`` is OpenCV's
    [k1, k2, p1, p2, k3]: a normalised image point (x, y), r^2 = x^2 + y^2, is seen at
    x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2) (and y alike, p1 and p2 swapped).
    """

    width: int = 640
    height: int = 480
    fx: float = 600.0
    fy: float = 600.0
    cx: float | None = None
    cy: float | None = None
    world_p_camera: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.5]))
    world_R_camera: np.ndarray = field(default_factory=lambda: TOP_DOWN_ROTATION.copy())
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(5))

    def __post_init__(self):
        if int(self.width) < 16 or int(self.height) < 16:
            raise ValueError(f"width, height: need at least 16 px (got {self.width}x{self.height})")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        as_positive_array("fx", self.fx)
        as_positive_array("fy", self.fy)
        cx = (self.width - 1) / 2.0 if self.cx is None else float(as_finite_array("cx", self.cx))
        cy = (self.height - 1) / 2.0 if self.cy is None else float(as_finite_array("cy", self.cy))
        object.__setattr__(self, "cx", cx)
        object.__setattr__(self, "cy", cy)
        position = as_finite_array("world_p_camera", self.world_p_camera).reshape(3)
        rotation = as_finite_array("world_R_camera", self.world_R_camera).reshape(3, 3)
        if (
            not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-9)
            or np.linalg.det(rotation) < 0
        ):
            raise ValueError(f"world_R_camera: must be a rotation matrix (got {rotation!r})")
        object.__setattr__(self, "world_p_camera", position)
        object.__setattr__(self, "world_R_camera", rotation)
        distortion = as_finite_array("distortion", self.distortion).reshape(-1)
        if distortion.shape != (5,):
            raise ValueError(
                f"distortion: expected OpenCV's 5 coefficients [k1, k2, p1, p2, k3] "
                f"(got {distortion.tolist()})"
            )
        object.__setattr__(self, "distortion", distortion)

    @property
    def distorted(self) -> bool:
        """Whether the lens has any distortion."""
        return bool(np.any(self.distortion != 0.0))

    def distort_normalized(self, points) -> np.ndarray:
        """Normalised image points (..., 2) (x/z, y/z) -> where the lens puts them (..., 2)."""
        points = np.asarray(points, dtype=float)
        k1, k2, p1, p2, k3 = self.distortion
        x, y = points[..., 0], points[..., 1]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return np.stack([xd, yd], axis=-1)

    def pixels_of_normalized(self, points) -> np.ndarray:
        """Pixel coordinates (..., 2) of normalised image points (..., 2), through the lens."""
        distorted = self.distort_normalized(points)
        return distorted * np.array([self.fx, self.fy]) + np.array([self.cx, self.cy])

    @property
    def intrinsic_matrix(self) -> np.ndarray:
        """K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def world_to_camera(self, points_world) -> np.ndarray:
        """Points (..., 3) in the world -> camera frame (x right, y down, z forward)."""
        points = np.asarray(points_world, dtype=float)
        return (points - self.world_p_camera) @ self.world_R_camera

    def project(self, points_world) -> np.ndarray:
        """Pixel coordinates (..., 2) of world points (assumed in front of the camera), through
        the lens."""
        camera_points = self.world_to_camera(points_world)
        depth = camera_points[..., 2:3]
        return self.pixels_of_normalized(camera_points[..., :2] / depth)

    def undistorted_pixel_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """For every pixel (row, column) of the recorded image, where the ideal pinhole would have
        seen that ray: (map_x, map_y), (height, width) float32, NaN where the inversion of the
        lens model does not converge (far outside a plausible field of view)."""
        rows, columns = np.mgrid[0 : self.height, 0 : self.width].astype(np.float64)
        pixels = np.stack([columns.ravel(), rows.ravel()], axis=-1).reshape(-1, 1, 2)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4
            normalised = cv2.undistortPointsIter(
                pixels, self.intrinsic_matrix, self.distortion, None, None, criteria
            )
        else:  # OpenCV 5: undistortPoints takes the termination criteria
            normalised = cv2.undistortPoints(
                pixels, self.intrinsic_matrix, self.distortion, R=None, P=None, criteria=criteria
            )
        normalised = normalised.reshape(-1, 2)
        # Keep only where the model maps the solution back onto the pixel.
        residual = np.linalg.norm(
            self.pixels_of_normalized(normalised) - pixels.reshape(-1, 2), axis=1
        )
        ideal = normalised * np.array([self.fx, self.fy]) + np.array([self.cx, self.cy])
        ideal[residual > 1e-3] = np.nan
        map_x = ideal[:, 0].reshape(self.height, self.width).astype(np.float32)
        map_y = ideal[:, 1].reshape(self.height, self.width).astype(np.float32)
        return map_x, map_y


def top_down_camera(
    height: float = 0.5,
    center_xy=(0.0, 0.0),
    *,
    width: int = 640,
    image_height: int = 480,
    focal_length: float = 600.0,
    distortion=(0.0, 0.0, 0.0, 0.0, 0.0),
) -> PinholeCamera:
    """A camera ``height`` m above (center_xy, 0) looking straight down -z (the tank camera).

    Image x runs along world +x and image y along world -y, so the image is the top view as seen
    from above (not mirrored).
    """
    height = float(as_positive_array("height", height))
    center = as_finite_array("center_xy", center_xy).reshape(2)
    return PinholeCamera(
        width=width,
        height=image_height,
        fx=focal_length,
        fy=focal_length,
        world_p_camera=np.array([center[0], center[1], height]),
        world_R_camera=TOP_DOWN_ROTATION.copy(),
        distortion=np.asarray(distortion, dtype=float),
    )


_DICTIONARY_NAMES = tuple(name for name in dir(cv2.aruco) if name.startswith("DICT_"))


@dataclass(frozen=True)
class ArucoMarker:
    """A square ArUco marker rigidly attached to a body.

    Attributes:
        dictionary: name of a ``cv2.aruco`` predefined dictionary, e.g. "DICT_4X4_50".
        marker_id: the marker's id in that dictionary.
        side: side of the black square, m.
        quiet_zone: width of the white margin on each side, as a fraction of ``side``.
        body_p_marker: marker centre in the body frame, m.
        body_q_marker: marker orientation in the body frame [w, x, y, z]; with the identity the
            printed face points along body +z (up for a raft floating level).
    """

    dictionary: str = "DICT_4X4_50"
    marker_id: int = 0
    side: float = 0.05
    quiet_zone: float = 0.25
    body_p_marker: np.ndarray = field(default_factory=lambda: np.zeros(3))
    body_q_marker: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))

    def __post_init__(self):
        if self.dictionary not in _DICTIONARY_NAMES:
            raise ValueError(
                f"dictionary: unknown cv2.aruco dictionary {self.dictionary!r}; "
                f"choose one of {', '.join(_DICTIONARY_NAMES)}"
            )
        size = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary)).bytesList
        if not 0 <= int(self.marker_id) < size.shape[0]:
            raise ValueError(
                f"marker_id: {self.dictionary} has ids 0..{size.shape[0] - 1} (got {self.marker_id})"
            )
        object.__setattr__(self, "marker_id", int(self.marker_id))
        object.__setattr__(self, "side", float(as_positive_array("side", self.side)))
        quiet_zone = float(as_finite_array("quiet_zone", self.quiet_zone))
        if not 0.1 <= quiet_zone <= 2.0:
            raise ValueError(f"quiet_zone: must be in [0.1, 2.0] of the side (got {quiet_zone})")
        object.__setattr__(self, "quiet_zone", quiet_zone)
        object.__setattr__(
            self, "body_p_marker", as_finite_array("body_p_marker", self.body_p_marker).reshape(3)
        )
        try:
            quaternion = quaternion_normalize(
                as_finite_array("body_q_marker", self.body_q_marker).reshape(4)
            )
        except ValueError as error:
            raise ValueError(f"body_q_marker: {error}") from error
        object.__setattr__(self, "body_q_marker", quaternion)

    @property
    def aruco_dictionary(self):
        """The ``cv2.aruco.Dictionary`` object."""
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))

    @property
    def modules(self) -> int:
        """Cells along a side, border included (6 for a 4x4 dictionary)."""
        return int(self.aruco_dictionary.markerSize) + 2

    @property
    def corner_points(self) -> np.ndarray:
        """The 4 corners (4, 3) in the marker frame, in ``SOLVEPNP_IPPE_SQUARE``'s order."""
        half = 0.5 * self.side
        return np.array(
            [[-half, half, 0.0], [half, half, 0.0], [half, -half, 0.0], [-half, -half, 0.0]]
        )


def pose7_to_matrix(pose7) -> tuple[np.ndarray, np.ndarray]:
    """(R (3, 3), p (3,)) of a pose [x, y, z, qw, qx, qy, qz] (quaternion assumed unit)."""
    pose7 = np.asarray(pose7, dtype=float)
    return quaternion_to_matrix(pose7[3:7]), pose7[:3].copy()


def matrix_to_pose7(rotation, translation) -> np.ndarray:
    """Pose [x, y, z, qw, qx, qy, qz] (qw >= 0) of a rotation matrix and a translation."""
    return np.concatenate([np.asarray(translation, dtype=float), matrix_to_quaternion(rotation)])


def marker_pose_in_camera(camera: PinholeCamera, marker: ArucoMarker, world_pose7_body):
    """camera_T_marker as (R, t) of a body at ``world_pose7_body`` carrying ``marker``."""
    world_R_body, world_p_body = pose7_to_matrix(world_pose7_body)
    body_R_marker = quaternion_to_matrix(marker.body_q_marker)
    world_R_marker = world_R_body @ body_R_marker
    world_p_marker = world_p_body + world_R_body @ marker.body_p_marker
    camera_R_marker = camera.world_R_camera.T @ world_R_marker
    camera_p_marker = camera.world_R_camera.T @ (world_p_marker - camera.world_p_camera)
    return camera_R_marker, camera_p_marker


def body_pose_from_camera(
    camera: PinholeCamera, marker: ArucoMarker, camera_R_marker, camera_p_marker
) -> np.ndarray:
    """World pose7 of the body: world_T_camera * camera_T_marker * inverse(body_T_marker)."""
    world_R_marker = camera.world_R_camera @ camera_R_marker
    world_p_marker = camera.world_p_camera + camera.world_R_camera @ camera_p_marker
    body_R_marker = quaternion_to_matrix(marker.body_q_marker)
    world_R_body = world_R_marker @ body_R_marker.T
    world_p_body = world_p_marker - world_R_body @ marker.body_p_marker
    return matrix_to_pose7(world_R_body, world_p_body)


class MarkerRenderer:
    """Draws a marker at a body pose into a grey 8-bit frame (simulation's camera).

    Args:
        camera: the camera model.
        marker: the marker and where it sits on the body.
        background_level: grey level (0-255) of everything but the marker and its quiet zone.
        noise_std: standard deviation of the additive Gaussian noise, grey levels (0 = none).
        blur_sigma: standard deviation (px) of a Gaussian optical blur (the lens' point spread;
            0 = an ideal lens whose only blur is the pixel's own area).
        seed: seed of the noise field (see the module docstring).
        fresh_noise: draw a whole new noise field per frame instead of a window of a fixed one.
        texture_pixels_per_module: resolution of the marker texture.
    """

    def __init__(
        self,
        camera: PinholeCamera,
        marker: ArucoMarker,
        *,
        background_level: float = 90.0,
        noise_std: float = 2.0,
        blur_sigma: float = 0.7,
        seed: int = 0,
        fresh_noise: bool = False,
        texture_pixels_per_module: int = 16,
    ):
        self.camera = camera
        self.marker = marker
        level = float(as_finite_array("background_level", background_level))
        if not 0.0 <= level <= 255.0:
            raise ValueError(f"background_level: must be in [0, 255] (got {level})")
        self.background_level = int(round(level))
        self.noise_std = float(as_finite_array("noise_std", noise_std))
        if self.noise_std < 0.0:
            raise ValueError(f"noise_std: must be >= 0 (got {self.noise_std})")
        self.fresh_noise = bool(fresh_noise)
        self.blur_sigma = float(as_finite_array("blur_sigma", blur_sigma))
        if not 0.0 <= self.blur_sigma <= 5.0:
            raise ValueError(f"blur_sigma: must be in [0, 5] px (got {self.blur_sigma})")
        self._blur_margin = int(np.ceil(3.0 * self.blur_sigma))
        self._pixels_per_module = int(texture_pixels_per_module)
        if self._pixels_per_module < 2:
            raise ValueError("texture_pixels_per_module: must be >= 2")
        marker_pixels = marker.modules * self._pixels_per_module
        margin = int(round(marker.quiet_zone * marker_pixels))
        texture = np.full((marker_pixels + 2 * margin,) * 2, 255, dtype=np.uint8)
        texture[margin : margin + marker_pixels, margin : margin + marker_pixels] = (
            cv2.aruco.generateImageMarker(marker.aruco_dictionary, marker.marker_id, marker_pixels)
        )
        self._texture = texture
        # Texture pixel (column, row) -> marker-plane point (x, y, 1): x right, y up, centred.
        size = texture.shape[0]
        metres_per_pixel = marker.side / marker_pixels
        centre = (size - 1) / 2.0
        self._texture_to_plane = np.array(
            [
                [metres_per_pixel, 0.0, -metres_per_pixel * centre],
                [0.0, -metres_per_pixel, metres_per_pixel * centre],
                [0.0, 0.0, 1.0],
            ]
        )
        # The texture's outer edges (pixel edges, not centres), homogeneous.
        edge = size - 0.5
        self._texture_outline = np.array(
            [[-0.5, -0.5, 1.0], [edge, -0.5, 1.0], [edge, edge, 1.0], [-0.5, edge, 1.0]]
        ).T
        # With a distorting lens: where each recorded pixel looks in the ideal image (once).
        self._ideal_maps = camera.undistorted_pixel_maps() if camera.distorted else None
        self._noise_field = None
        if self.noise_std > 0.0 and not self.fresh_noise:
            field_rng = np.random.default_rng(seed)
            shape = (2 * camera.height, 2 * camera.width)
            self._noise_field = np.rint(self.noise_std * field_rng.standard_normal(shape)).astype(
                np.int16
            )

    def blank(self) -> np.ndarray:
        """A frame showing only the background, (height, width) uint8."""
        return np.full((self.camera.height, self.camera.width), self.background_level, np.uint8)

    def render(self, world_pose7_body, rng: np.random.Generator | None = None) -> np.ndarray:
        """The frame (height, width) uint8 seen with the body at ``world_pose7_body``.

        A marker behind the camera, closer than 1 cm, or turned away from it (its face not towards
        the camera) is not drawn.  ``rng`` draws the noise; it is required when ``noise_std`` > 0.
        """
        image = self.blank()
        self._draw_marker(image, world_pose7_body)
        return self._add_noise(image, rng)

    def _draw_marker(self, image: np.ndarray, world_pose7_body) -> None:
        camera = self.camera
        camera_R_marker, camera_p_marker = marker_pose_in_camera(
            camera, self.marker, world_pose7_body
        )
        # Face visible only if its normal points back towards the camera centre.
        if float(camera_R_marker[:, 2] @ camera_p_marker) >= 0.0:
            return
        plane_to_camera = np.column_stack(
            [camera_R_marker[:, 0], camera_R_marker[:, 1], camera_p_marker]
        )
        homography = camera.intrinsic_matrix @ plane_to_camera @ self._texture_to_plane
        outline = homography @ self._texture_outline
        if np.any(outline[2] < 0.01):
            return  # part of the marker is behind (or at) the camera
        outline_pixels = outline[:2] / outline[2]
        margin = 1 + self._blur_margin  # background pixels the blur spreads into
        if self._ideal_maps is None:
            bounds = self._bounds(outline_pixels, margin)
            if bounds is None:
                return  # out of view
            x0, x1, y0, y1 = bounds
            roi = self._warp_region(homography, outline_pixels, x0, x1, y0, y1)
        else:
            # Where the lens puts the marker: the outline's edges (straight in the ideal image)
            # through the distortion, densely sampled.
            corners = outline_pixels.T
            steps = np.linspace(0.0, 1.0, 33)[:-1, None]
            edges = np.concatenate(
                [
                    a + steps * (b - a)
                    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True)
                ]
            )
            centre = np.array([camera.cx, camera.cy])
            focal = np.array([camera.fx, camera.fy])
            bounds = self._bounds(
                camera.pixels_of_normalized((edges - centre) / focal).T, margin + 1
            )
            if bounds is None:
                return
            x0, x1, y0, y1 = bounds
            map_x = self._ideal_maps[0][y0:y1, x0:x1]
            map_y = self._ideal_maps[1][y0:y1, x0:x1]
            if not np.any(np.isfinite(map_x)):
                return
            # Render the ideal pinhole's view of that part, then resample it through the lens.
            u0 = int(np.floor(np.nanmin(map_x))) - 2
            u1 = int(np.ceil(np.nanmax(map_x))) + 3
            v0 = int(np.floor(np.nanmin(map_y))) - 2
            v1 = int(np.ceil(np.nanmax(map_y))) + 3
            if (u1 - u0) * (v1 - v0) > 4 * camera.width * camera.height:
                return  # the lens model folds over out here: nothing sensible to draw
            ideal = self._warp_region(homography, outline_pixels, u0, u1, v0, v1)
            roi = cv2.remap(
                ideal,
                np.nan_to_num(map_x - u0, nan=-10.0),
                np.nan_to_num(map_y - v0, nan=-10.0),
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=self.background_level,
            )
        if self.blur_sigma > 0.0:
            roi = cv2.GaussianBlur(roi, (0, 0), self.blur_sigma, borderType=cv2.BORDER_REPLICATE)
        image[y0:y1, x0:x1] = roi

    def _bounds(self, pixels: np.ndarray, margin: int):
        """(x0, x1, y0, y1): the pixels' bounding box (2, k) plus ``margin``, clipped to the
        image, or None if nothing is in view."""
        camera = self.camera
        x0 = max(int(np.floor(pixels[0].min())) - margin, 0)
        x1 = min(int(np.ceil(pixels[0].max())) + margin + 1, camera.width)
        y0 = max(int(np.floor(pixels[1].min())) - margin, 0)
        y1 = min(int(np.ceil(pixels[1].max())) + margin + 1, camera.height)
        if x1 <= x0 or y1 <= y0:
            return None
        return x0, x1, y0, y1

    def _warp_region(self, homography, outline_pixels, x0: int, x1: int, y0: int, y1: int):
        """The ideal pinhole's view of pixels [x0, x1) x [y0, y1) (uint8, pixel-area averaged)."""
        # Supersample so that the texture is never minified (point samples of a minified texture
        # alias: edges snap to the pixel grid by up to 0.3 px), then area-average back.
        sides = np.diff(outline_pixels, axis=1, append=outline_pixels[:, :1])
        side_pixels = float(np.min(np.linalg.norm(sides, axis=0)))  # worst minification
        texture_per_image = self._texture.shape[0] / max(side_pixels, 1e-9)
        supersample = int(np.clip(np.ceil(texture_per_image), 1, 8))
        # Supersampled pixel (j, i) has its centre at image (x0 + (j + 0.5) / s - 0.5, ...).
        to_roi = np.array(
            [
                [supersample, 0.0, supersample * (0.5 - x0) - 0.5],
                [0.0, supersample, supersample * (0.5 - y0) - 0.5],
                [0.0, 0.0, 1.0],
            ]
        )
        roi_size = ((x1 - x0) * supersample, (y1 - y0) * supersample)
        roi = cv2.warpPerspective(
            self._texture,
            to_roi @ homography,
            roi_size,
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=self.background_level,
        )
        if supersample > 1:
            roi = cv2.resize(roi, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        return roi

    def _add_noise(self, image: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        if self.noise_std <= 0.0:
            return image
        if rng is None:
            raise ValueError("rng: a numpy Generator is required when noise_std > 0")
        height, width = image.shape
        if self._noise_field is None:
            noise = np.rint(self.noise_std * rng.standard_normal((height, width))).astype(np.int16)
        else:
            row = int(rng.integers(0, height + 1))
            column = int(rng.integers(0, width + 1))
            noise = self._noise_field[row : row + height, column : column + width]
        return cv2.add(image, noise, dtype=cv2.CV_8U)  # saturating: clips to [0, 255]


def refine_corners_by_edges(
    image: np.ndarray,
    corners: np.ndarray,
    module_pixels: float,
    *,
    points_per_side: int = 12,
    samples_per_profile: int = 33,
) -> np.ndarray | None:
    """Corners as intersections of straight lines fitted to sub-pixel points on the four sides.

    ``cornerSubPix`` (ArUco's CORNER_REFINE_SUBPIX) is biased 0.1-0.3 px towards the inside of a
    blurred L-shaped corner, which shrinks the marker and biases the depth by ~1.5 mm at 0.5 m.  The
    sides of the marker are straight in a distortion-free image, and their points away from the
    corners are unbiased, so: sample grey-level profiles across each side at ``points_per_side``
    places between 20% and 80% of its length, locate the edge in each profile by the area method
    (for a monotone step blurred by any symmetric kernel, the edge sits at h - integral of the
    normalised profile over [-h, h]), fit a line per side, and intersect neighbouring lines.

    Args:
        image: grey frame (H, W) uint8.
        corners: initial corners (4, 2) in the clockwise order ArUco returns (dark inside).
        module_pixels: approximate size of one marker cell in pixels (bounds the profile length
            so that it stays within the black border and the white quiet zone).

    Returns:
        Refined corners (4, 2), or None when the refinement is not trustworthy (low contrast, the
        profiles leave the image, or a corner moves by more than 2 px); callers then keep the
        initial corners.
    """
    corners = np.asarray(corners, dtype=float)
    half_length = 0.45 * float(module_pixels)
    if half_length < 1.0:
        return None
    fractions, centred_fractions, unit_offsets = _profile_layout(
        points_per_side, samples_per_profile
    )
    following = corners[_NEXT]
    sides = following - corners
    lengths = np.sqrt(np.einsum("ij,ij->i", sides, sides))[:, None]
    if lengths.min() < 4.0:
        return None
    tangents = sides / lengths
    # Outward normals: (t_y, -t_x) for corners clockwise on screen (positive signed area, y down).
    signed_area = np.sum(corners[:, 0] * following[:, 1] - following[:, 0] * corners[:, 1])
    normals = tangents[:, ::-1] * (np.array([1.0, -1.0]) if signed_area > 0.0 else [-1.0, 1.0])
    offsets = half_length * unit_offsets
    bases = corners[:, None, :] + fractions[None, :, None] * sides[:, None, :]  # (4, K, 2)
    points = bases[:, :, None, :] + offsets[None, None, :, None] * normals[:, None, None, :]
    map_x = points[..., 0].reshape(1, -1).astype(np.float32)
    map_y = points[..., 1].reshape(1, -1).astype(np.float32)
    height, width = image.shape[:2]
    if map_x.min() < 0 or map_y.min() < 0 or map_x.max() > width - 1 or map_y.max() > height - 1:
        return None
    profiles = cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR).astype(float)
    profiles = profiles.reshape(4, points_per_side, samples_per_profile)
    end = max(2, samples_per_profile // 6)
    dark = profiles[..., :end].sum(axis=-1) / end
    bright = profiles[..., -end:].sum(axis=-1) / end
    contrast = bright - dark
    if contrast.min() < 20.0:
        return None
    # Trapezoid integral of the normalised profile over [-h, h].
    step = offsets[1] - offsets[0]
    trapezoid = profiles.sum(axis=-1) - 0.5 * (profiles[..., 0] + profiles[..., -1])
    area = step * (trapezoid - (samples_per_profile - 1) * dark) / contrast
    edge_offsets = half_length - area  # (4, K), along the outward normal
    # Per side, edge offset = a + b s (s along the side); the line is corner + a n + s (t + b n).
    offset_mean = edge_offsets.mean(axis=1)
    slope = (edge_offsets @ centred_fractions) / (
        lengths[:, 0] * float(centred_fractions @ centred_fractions)
    )
    intercept = offset_mean - slope * lengths[:, 0] * fractions.mean()
    line_points = corners + intercept[:, None] * normals
    line_directions = tangents + slope[:, None] * normals
    # Corner j is where side j-1 (ending at it) meets side j (starting at it):
    # P_j + u D_j = P_{j-1} + v D_{j-1}  ->  u = cross(P_{j-1} - P_j, D_{j-1}) / cross(D_j, D_{j-1}).
    previous_points = line_points[_PREVIOUS]
    previous_directions = line_directions[_PREVIOUS]
    gap = previous_points - line_points
    denominator = (
        line_directions[:, 0] * previous_directions[:, 1]
        - line_directions[:, 1] * previous_directions[:, 0]
    )
    if np.abs(denominator).min() < 1e-6:
        return None
    along_line = (gap[:, 0] * previous_directions[:, 1] - gap[:, 1] * previous_directions[:, 0]) / (
        denominator
    )
    refined = line_points + along_line[:, None] * line_directions
    if not np.all(np.isfinite(refined)) or np.abs(refined - corners).max() > 2.0:
        return None
    return refined


_NEXT = np.array([1, 2, 3, 0])
_PREVIOUS = np.array([3, 0, 1, 2])
_PROFILE_LAYOUTS: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _profile_layout(points_per_side: int, samples_per_profile: int):
    """Cached (fractions along a side, the same centred, offsets across it in [-1, 1])."""
    key = (points_per_side, samples_per_profile)
    if key not in _PROFILE_LAYOUTS:
        fractions = np.linspace(0.2, 0.8, points_per_side)
        _PROFILE_LAYOUTS[key] = (
            fractions,
            fractions - fractions.mean(),
            np.linspace(-1.0, 1.0, samples_per_profile),
        )
    return _PROFILE_LAYOUTS[key]


def grey_frame(image) -> np.ndarray:
    """A C-contiguous (height, width) uint8 grey frame; BGR or BGRA uint8 frames are converted.

    Raises:
        ValueError: naming ``image`` for another dtype, shape or an empty frame (OpenCV would
            raise a raw ``cv2.error`` deep inside the detector).
    """
    frame = np.asarray(image)
    if frame.dtype != np.uint8:
        raise ValueError(f"image: expected uint8 pixels (got {frame.dtype})")
    if frame.ndim == 3 and frame.shape[2] == 1:
        frame = frame[:, :, 0]
    if frame.ndim == 3 and frame.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2GRAY if frame.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        frame = cv2.cvtColor(np.ascontiguousarray(frame), code)
    if frame.ndim != 2 or min(frame.shape) < 1:
        raise ValueError(f"image: expected a (height, width) grey frame (got shape {frame.shape})")
    return np.ascontiguousarray(frame)


class MarkerPoseEstimator:
    """Detects the marker in a grey frame and returns the body's world pose.

    Args:
        camera: the camera model (intrinsics and pose in the world).
        marker: the marker and where it sits on the body.
        subpixel: refine corners with ``CORNER_REFINE_SUBPIX`` (without it the depth is biased by
            millimetres at 0.5 m; the docs' benchmark page has the numbers).
        edge_refinement: then re-estimate the corners from lines fitted to the marker's sides
            (``refine_corners_by_edges``; removes cornerSubPix's inward bias, analysis/notes/vision.md).
        max_reprojection_error: a detection whose PnP solution reprojects the corners worse than
            this (px, RMS) is rejected as a miss.
    """

    def __init__(
        self,
        camera: PinholeCamera,
        marker: ArucoMarker,
        *,
        subpixel: bool = True,
        edge_refinement: bool = True,
        max_reprojection_error: float = 2.0,
    ):
        self.camera = camera
        self.marker = marker
        self.edge_refinement = bool(edge_refinement)
        self.max_reprojection_error = float(
            as_positive_array("max_reprojection_error", max_reprojection_error)
        )
        parameters = cv2.aruco.DetectorParameters()
        if subpixel:
            parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
            parameters.cornerRefinementWinSize = 5
            parameters.relativeCornerRefinmentWinSize = 1.0
            parameters.cornerRefinementMinAccuracy = 0.01
            parameters.cornerRefinementMaxIterations = 50
        self._detector = cv2.aruco.ArucoDetector(marker.aruco_dictionary, parameters)
        self._object_points = marker.corner_points
        self._camera_matrix = camera.intrinsic_matrix
        self._no_distortion = np.zeros(5)
        # A distorting lens: frames are undistorted first (same K), so the marker's sides are
        # straight again for refine_corners_by_edges and PnP sees an ideal pinhole.
        self._undistort_maps = None
        if camera.distorted:
            self._undistort_maps = cv2.initUndistortRectifyMap(
                self._camera_matrix,
                camera.distortion,
                None,
                self._camera_matrix,
                (camera.width, camera.height),
                cv2.CV_32FC1,
            )

    def undistort(self, image: np.ndarray) -> np.ndarray:
        """The frame as the ideal pinhole (same K) would have recorded it; unchanged without
        distortion."""
        if self._undistort_maps is None:
            return image
        return cv2.remap(
            image, *self._undistort_maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )

    def detect_aruco_corners(self, image: np.ndarray) -> np.ndarray | None:
        """ArUco's corners (4, 2) of the marker (IPPE_SQUARE order), or None if it is not seen."""
        corners, ids, _ = self._detector.detectMarkers(image)
        if ids is None:
            return None
        matches = np.flatnonzero(ids.ravel() == self.marker.marker_id)
        if len(matches) == 0:
            return None
        return np.asarray(corners[int(matches[0])], dtype=float).reshape(4, 2)

    def detect_corners(self, image: np.ndarray) -> np.ndarray | None:
        """Final image corners (4, 2): ArUco's, then edge-refined when enabled and trustworthy."""
        image = grey_frame(image)
        corners = self.detect_aruco_corners(image)
        if corners is None or not self.edge_refinement:
            return corners
        sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
        refined = refine_corners_by_edges(image, corners, float(sides.min()) / self.marker.modules)
        return corners if refined is None else refined

    def camera_pose_from_corners(self, corners: np.ndarray):
        """camera_T_marker as (R, t) from 4 image corners, or None if PnP fails or fits badly."""
        ok, rotation_vector, translation = cv2.solvePnP(
            self._object_points,
            corners,
            self._camera_matrix,
            self._no_distortion,
            flags=cv2.SOLVEPNP_IPPE_SQUARE,
        )
        if not ok:
            return None
        rotation = cv2.Rodrigues(rotation_vector)[0]
        translation = translation.reshape(3)
        if translation[2] <= 0.0 or not np.all(np.isfinite(translation)):
            return None
        camera_points = self._object_points @ rotation.T + translation
        reprojected = camera_points[:, :2] / camera_points[:, 2:3] * np.array(
            [self.camera.fx, self.camera.fy]
        ) + np.array([self.camera.cx, self.camera.cy])
        rms = float(np.sqrt(np.mean(np.sum((reprojected - corners) ** 2, axis=1))))
        if rms > self.max_reprojection_error:
            return None
        return rotation, translation

    def estimate(self, image: np.ndarray) -> np.ndarray | None:
        """World pose7 [x, y, z, qw, qx, qy, qz] of the body, or None for a missed detection.

        Raises:
            ValueError: for a frame that is not (height, width) uint8 grey or (h, w, 3|4) BGR(A)
                uint8 (``grey_frame``), instead of a raw ``cv2.error``.
        """
        corners = self.detect_corners(self.undistort(grey_frame(image)))
        if corners is None:
            return None
        camera_pose = self.camera_pose_from_corners(corners)
        if camera_pose is None:
            return None
        return body_pose_from_camera(self.camera, self.marker, *camera_pose)
