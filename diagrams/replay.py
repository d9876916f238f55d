"""``eddy-drake replay VIDEO --out DIR``: the pose pipeline of §5.1 on a recorded video.

Each frame goes through the rig's measurement chain: ArUco detection with sub-pixel and edge-line
corner refinement and ``solvePnP`` (``eddy_drake.sensing.vision.MarkerPoseEstimator``), then the online
smoothing-spline tracker (``eddy_drake.sensing.tracking``) configured exactly as the control stack
configures its PoseTracker (the settings are read off the stack that ``add_control_stack`` builds
for the scenario; only the window's capacity grows to hold the window's duration at the video's
frame rate).  The tracker here sees every frame and is evaluated at each frame's time, so the
smoothed pose and velocity are what an online tracker at the frame rate would have output then
(causal: no frame after it is used).

Outputs in DIR:

* ``tracked_trajectory.csv``: per frame ``time, valid, x, y, z, qw, qx, qy, qz`` (the raw PnP pose,
  empty for a missed detection) and ``smoothed_x ... smoothed_qz, vx, vy, vz, wx, wy, wz`` (the
  tracker's estimate; empty before the first detection).  SI units, world frame, quaternions
  [w, x, y, z].
* ``tracked_trajectory.png``: the top view (x, y) of the raw and the smoothed path.

Frame times are frame index / the file's frame rate (``CAP_PROP_FPS``; the scenario's camera rate
if the file has none).  The camera (height, intrinsics, image size) and the marker (dictionary, id,
side) come from the scenario's ``sensing.sensor`` ``!ArucoCamera`` (the default camera for a
``!NoisyPose`` scenario; default scenario: the shipped default).

``record_simulated_video`` writes the simulated camera's view of the marker moving along given
poses (the renderer of ``eddy_drake.systems.aruco_camera.ArucoCamera``, with its noise and blur) to a lossless
FFV1 ``.avi``, for tests and for trying the pipeline without a rig.
"""

from __future__ import annotations

import csv
import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from pydrake.systems.framework import DiagramBuilder

from eddy_drake.common import atomic_io, layouts
from eddy_drake.common.output_folder import OutputFolder
from eddy_drake.diagrams import control_stack
from eddy_drake.diagrams.rig_interface import scenario_camera, scenario_marker
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import Scenario
from eddy_drake.sensing import tracking
from eddy_drake.sensing.vision import MarkerPoseEstimator, MarkerRenderer
from eddy_drake.systems.video_capture_source import open_video_capture, to_grey

CSV_NAME = "tracked_trajectory.csv"
PNG_NAME = "tracked_trajectory.png"
CSV_COLUMNS = (
    ["time", "valid", "x", "y", "z", "qw", "qx", "qy", "qz"]
    + [f"smoothed_{name}" for name in ("x", "y", "z", "qw", "qx", "qy", "qz")]
    + ["vx", "vy", "vz", "wx", "wy", "wz"]
)
# The simulated camera's rendering (systems/aruco_camera.py defaults).
CAMERA_BLUR_SIGMA = 0.7
CAMERA_BACKGROUND_LEVEL = 90.0
# FFV1 in an AVI container is lossless (frames read back bit for bit) and ships with
# opencv-python-headless's FFmpeg; MJPG is the fallback (lossy, much smaller, the marker position
# practically unchanged; analysis/notes/implementation_measurements.md).
VIDEO_CODECS = ("FFV1", "MJPG")


@dataclass
class ReplayResult:
    """What ``replay_video`` measured, frame by frame (n frames)."""

    times: np.ndarray  # (n,) s
    measurements: np.ndarray  # (n, 9) pose_measurement rows (layouts.py)
    smoothed_states: np.ndarray  # (n, 13) tracker state; NaN before the first detection
    csv_path: Path
    png_path: Path

    @property
    def detection_rate(self) -> float:
        return float(np.mean(layouts.is_valid(self.measurements[:, layouts.MEASUREMENT_VALID])))


def stack_tracker_settings(scenario: Scenario) -> tracking.TrackerSettings:
    """The ``TrackerSettings`` of the PoseTracker that ``add_control_stack`` builds for ``scenario``."""
    return control_stack.add_control_stack(DiagramBuilder(), scenario).tracker.settings


def replay_video(
    video_path: str | os.PathLike,
    out_dir: str | os.PathLike | OutputFolder,
    *,
    scenario: Scenario | None = None,
) -> ReplayResult:
    """Tracks the marker through a video and writes the CSV and the PNG (module docstring).

    ``out_dir`` is checked before the video is read (``eddy_drake.common.output_folder``: a file
    there that eddy-drake did not write is never replaced).

    Raises:
        ValueError: if the video cannot be opened, has no frames, or its frames are not the size of
            the scenario's camera; ``OutputPathError`` (a ValueError) for an unusable ``out_dir``.
    """
    folder = (
        out_dir
        if isinstance(out_dir, OutputFolder)
        else OutputFolder(out_dir, (CSV_NAME, PNG_NAME), inputs=(video_path,))
    )
    scenario = scenario if scenario is not None else load_scenario()
    camera = scenario_camera(scenario)
    estimator = MarkerPoseEstimator(camera, scenario_marker(scenario))
    settings = stack_tracker_settings(scenario)
    try:
        capture = open_video_capture(video_path)
    except ValueError as error:
        raise ValueError(f"video_path: {error}") from None
    fps = capture.get(cv2.CAP_PROP_FPS)
    fps = fps if np.isfinite(fps) and fps > 0.0 else scenario.sensing.rate_hz
    # The stack sizes the window for its pose rate; a video may have more frames per second.
    capacity = int(np.ceil(settings.window_duration * fps)) + 4
    settings = dataclasses.replace(settings, capacity=max(settings.capacity, capacity))

    window = tracking.empty_window(settings.capacity)
    knots = tracking.empty_knots(settings.capacity) if settings.warm_start else None
    measurements, states = [], []
    try:
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            grey = to_grey(frame)
            if grey.shape != (camera.height, camera.width):
                raise ValueError(
                    f"video_path: {grey.shape[1]}x{grey.shape[0]} frames, the scenario's camera "
                    f"is {camera.width}x{camera.height}"
                )
            time_s = len(measurements) / fps
            measurement = np.full(layouts.MEASUREMENT_SIZE, np.nan)
            measurement[layouts.MEASUREMENT_TIME] = time_s
            pose = estimator.estimate(grey)
            measurement[layouts.MEASUREMENT_VALID] = 0.0 if pose is None else 1.0
            if pose is not None:
                measurement[layouts.MEASUREMENT_POSE] = pose
            window, _ = tracking.append_measurement(window, measurement)
            estimate = tracking.estimate_state(window, time_s, settings, knots)
            states.append(
                np.full(layouts.STATE_SIZE, np.nan)
                if estimate is None
                else tracking.state_vector(*estimate)
            )
            measurements.append(measurement)
    finally:
        capture.release()
    if not measurements:
        raise ValueError(f"video_path: no frames could be read from {os.fspath(video_path)!r}")

    measurements = np.asarray(measurements)
    states = np.asarray(states)
    folder.clear()
    csv_path = folder / CSV_NAME
    png_path = folder / PNG_NAME
    _write_csv(csv_path, measurements, states)
    _plot_top_view(png_path, measurements, states, Path(video_path).name)
    folder.written(CSV_NAME, PNG_NAME)
    return ReplayResult(
        measurements[:, layouts.MEASUREMENT_TIME], measurements, states, csv_path, png_path
    )


def _write_csv(path: Path, measurements: np.ndarray, states: np.ndarray) -> None:
    def cell(value):
        return "" if not np.isfinite(value) else repr(float(value))

    with atomic_io.atomic_open(path, "w") as stream:  # temp file, fsync, rename
        writer = csv.writer(stream)
        writer.writerow(CSV_COLUMNS)
        for measurement, state in zip(measurements, states, strict=True):
            row = [cell(measurement[0]), str(int(measurement[1]))]
            row += [cell(v) for v in measurement[layouts.MEASUREMENT_POSE]]
            row += [cell(v) for v in state]
            writer.writerow(row)


def read_tracked_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The columns of a ``tracked_trajectory.csv`` as arrays (empty cells as NaN)."""
    with Path(path).open(newline="") as stream:
        rows = list(csv.reader(stream))
    header, body = rows[0], rows[1:]
    values = np.array([[float(c) if c else np.nan for c in row] for row in body]).reshape(
        len(body), len(header)
    )
    return {name: values[:, k] for k, name in enumerate(header)}


def _plot_top_view(path: Path, measurements, states, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    valid = layouts.is_valid(measurements[:, layouts.MEASUREMENT_VALID])
    raw = measurements[valid][:, layouts.MEASUREMENT_POSITION] * 1e3
    smooth = states[:, layouts.POSITION] * 1e3
    figure, axes = plt.subplots(figsize=(6, 6))
    axes.plot(raw[:, 0], raw[:, 1], ".", markersize=3, color="0.6", label="raw (PnP)")
    axes.plot(smooth[:, 0], smooth[:, 1], "-", color="C0", linewidth=1.5, label="smoothed")
    axes.set_aspect("equal", adjustable="datalim")
    axes.set_xlabel("x (mm)")
    axes.set_ylabel("y (mm)")
    axes.set_title(f"{title}: {valid.sum()} of {len(valid)} frames detected")
    axes.grid(True, alpha=0.3)
    axes.legend()
    figure.tight_layout()
    with atomic_io.atomic_open(path, "wb") as stream:
        figure.savefig(stream, dpi=120, format="png")
    plt.close(figure)


def record_simulated_video(
    path: str | os.PathLike,
    poses,
    *,
    frame_rate_hz: float,
    scenario: Scenario | None = None,
    seed: int = 0,
    codec: str = "FFV1",
) -> Path:
    """Writes the simulated camera's frames of the marker body at ``poses`` (n, 7) to ``path``.

    Args:
        path: the video file (``.avi`` for FFV1 and MJPG).
        poses: (n, 7) body poses [x, y, z, qw, qx, qy, qz], one per frame.
        frame_rate_hz: the file's frame rate (frame k is at time k / frame_rate_hz).
        scenario: camera, marker and image noise (``sensing.sensor``, an ``!ArucoCamera``);
            default: the shipped default.
        seed: image noise seed; frame k's noise is drawn from ``default_rng((seed, k))``, as the
            ``ArucoCamera`` does.
        codec: a FourCC in ``VIDEO_CODECS``.

    Raises:
        ValueError: for a bad ``poses`` shape, an unknown codec, or a writer that does not open.
    """
    if codec not in VIDEO_CODECS:
        raise ValueError(f"codec: must be one of {list(VIDEO_CODECS)} (got {codec!r})")
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != 7 or len(poses) == 0:
        raise ValueError(f"poses: expected (n, 7) body poses (got shape {poses.shape})")
    if not frame_rate_hz > 0.0:
        raise ValueError(f"frame_rate_hz: must be > 0 (got {frame_rate_hz})")
    scenario = scenario if scenario is not None else load_scenario()
    camera = scenario_camera(scenario)
    renderer = MarkerRenderer(
        camera,
        scenario_marker(scenario),
        background_level=CAMERA_BACKGROUND_LEVEL,
        noise_std=scenario_build.camera_sensor(scenario).image_noise_std,
        blur_sigma=CAMERA_BLUR_SIGMA,
        seed=seed,
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(
        str(path),
        cv2.VideoWriter_fourcc(*codec),
        float(frame_rate_hz),
        (camera.width, camera.height),
        isColor=False,
    )
    if not writer.isOpened():
        raise ValueError(f"codec: cv2.VideoWriter cannot write {codec} to {str(path)!r}")
    try:
        for index, pose in enumerate(poses):
            writer.write(renderer.render(pose, np.random.default_rng((seed, index))))
    finally:
        writer.release()
    return path
