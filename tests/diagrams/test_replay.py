"""Replay: record the simulated camera's view of a marker on a known path, track it back."""

import numpy as np
import pytest

from eddy_drake.cli import main as cli
from eddy_drake.diagrams.replay import (
    CSV_COLUMNS,
    read_tracked_csv,
    record_simulated_video,
    replay_video,
)
from eddy_drake.scenario.loading import load_scenario

FRAME_RATE = 30.0
FRAMES = 90  # 3 s
RADIUS = 0.03  # m
ANGULAR_RATE = 2.0 * np.pi / 6.0  # rad/s: half a circle in 3 s, 31.4 mm/s
MISSED = slice(80, 85)  # frames with the marker moved out of the camera's view


def known_path():
    """A half circle of radius 3 cm about the tank centre, turning 0.5 rad/s, on the water."""
    times = np.arange(FRAMES) / FRAME_RATE
    angle = ANGULAR_RATE * times
    positions = np.stack([RADIUS * np.cos(angle), RADIUS * np.sin(angle), 0.0 * times], axis=1)
    yaw = 0.3 + 0.5 * times
    zeros = np.zeros_like(yaw)
    quaternions = np.stack([np.cos(yaw / 2), zeros, zeros, np.sin(yaw / 2)], axis=1)
    velocities = RADIUS * ANGULAR_RATE * np.stack([-np.sin(angle), np.cos(angle)], axis=1)
    return times, positions, quaternions, yaw, velocities


CAMERA = "sensing: {sensor: !ArucoCamera {}}"


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    scenario = load_scenario("square_copper_tank", scenario_text=CAMERA)
    times, positions, quaternions, yaw, velocities = known_path()
    poses = np.hstack([positions, quaternions])
    poses[MISSED, 0] = 1.0  # 1 m east: outside the 0.27 m half-width the camera sees at 0.5 m
    folder = tmp_path_factory.mktemp("replay")
    video = record_simulated_video(
        folder / "half_circle.avi", poses, frame_rate_hz=FRAME_RATE, scenario=scenario
    )
    result = replay_video(video, folder / "out", scenario=scenario)
    return result, folder, video


@pytest.mark.slow
def test_every_frame_is_replayed_at_the_file_s_frame_rate(replayed):
    result, _, _ = replayed
    times, *_ = known_path()
    assert len(result.times) == FRAMES
    np.testing.assert_allclose(result.times, times, atol=1e-12)
    valid = result.measurements[:, 1]
    assert np.all(valid[MISSED] == 0.0)
    assert np.all(np.delete(valid, np.r_[MISSED]) == 1.0)
    assert result.detection_rate == pytest.approx(85 / 90)


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
def test_raw_poses_match_the_known_path_to_a_millimetre(replayed):
    result, _, _ = replayed
    _, positions, _, yaw, _ = known_path()
    seen = result.measurements[:, 1] == 1.0
    raw = result.measurements[seen]
    # 5 cm marker 0.5 m below a 600 px camera: a pixel is 0.83 mm; errors are a fraction of that.
    xy_error = np.linalg.norm(raw[:, 2:4] - positions[seen, 0:2], axis=1)
    assert np.max(xy_error) < 1e-3
    assert np.median(xy_error) < 2.5e-4
    assert np.max(np.abs(raw[:, 4])) < 3e-3  # depth, the worst-conditioned direction
    raw_yaw = 2.0 * np.arctan2(raw[:, 8], raw[:, 5])
    yaw_error = np.angle(np.exp(1j * (raw_yaw - yaw[seen])))
    assert np.max(np.abs(yaw_error)) < np.radians(0.5)


def test_the_smoothed_track_follows_the_path_and_its_speed(replayed):
    result, _, _ = replayed
    _, positions, _, _, velocities = known_path()
    settled = np.arange(FRAMES) >= 15  # after 0.5 s of samples
    smoothed = result.smoothed_states
    assert np.all(np.isfinite(smoothed))  # the first frame is a detection
    position_error = np.linalg.norm(smoothed[:, 0:2] - positions[:, 0:2], axis=1)
    # Through the 5 missed frames the tracker extrapolates (at most 0.2 s) and then holds.
    assert np.max(position_error[settled & (np.arange(FRAMES) < MISSED.start)]) < 2e-3
    speed_error = np.linalg.norm(smoothed[:, 7:9] - velocities, axis=1)
    assert np.median(speed_error[settled]) < 0.2 * RADIUS * ANGULAR_RATE
    np.testing.assert_allclose(smoothed[:, 2], 0.0, atol=1e-12)  # planar tracker: z = 0


def test_the_csv_holds_every_frame_and_the_png_is_written(replayed):
    result, _, _ = replayed
    assert result.csv_path.name == "tracked_trajectory.csv"
    header = result.csv_path.read_text().splitlines()[0].split(",")
    assert header == CSV_COLUMNS
    assert header[:9] == ["time", "valid", "x", "y", "z", "qw", "qx", "qy", "qz"]
    columns = read_tracked_csv(result.csv_path)
    np.testing.assert_allclose(columns["time"], result.times)
    np.testing.assert_array_equal(columns["valid"], result.measurements[:, 1])
    assert np.all(np.isnan(columns["x"][MISSED]))  # a missed frame has empty pose cells
    np.testing.assert_allclose(columns["smoothed_x"], result.smoothed_states[:, 0])
    np.testing.assert_allclose(columns["vy"], result.smoothed_states[:, 8])
    png = result.png_path.read_bytes()
    assert result.png_path.name == "tracked_trajectory.png"
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
def test_the_cli_replays_a_video(replayed, tmp_path):
    _, _, video = replayed
    assert cli.main(["replay", str(video), "--out", str(tmp_path / "cli")]) == 0
    columns = read_tracked_csv(tmp_path / "cli" / "tracked_trajectory.csv")
    assert len(columns["time"]) == FRAMES
    assert (tmp_path / "cli" / "tracked_trajectory.png").exists()


def test_replay_uses_the_scenario_s_camera(replayed, tmp_path):
    _, _, video = replayed
    # The video is 640 x 480; a scenario with another image size is refused, naming both.
    other = load_scenario(
        "square_copper_tank",
        scenario_text="sensing: {sensor: !ArucoCamera {intrinsics: {width: 800, height: 600}}}",
    )
    with pytest.raises(ValueError, match="the scenario's camera is 800x600"):
        replay_video(video, tmp_path / "out", scenario=other)


def test_bad_inputs_are_named(tmp_path):
    with pytest.raises(ValueError, match="video_path"):
        replay_video(tmp_path / "missing.avi", tmp_path / "out")
    with pytest.raises(ValueError, match="poses"):
        record_simulated_video(tmp_path / "x.avi", np.zeros((3, 6)), frame_rate_hz=30.0)
    with pytest.raises(ValueError, match="codec"):
        record_simulated_video(
            tmp_path / "x.avi", np.zeros((3, 7)), frame_rate_hz=30.0, codec="XVID"
        )


LENS = (
    "sensing: {sensor: !ArucoCamera {intrinsics: {distortion: [-0.25, 0.08, 0.001, -0.0005, 0.0]}}}"
)


def test_replay_with_the_scenario_s_lens(tmp_path):
    # A lens with barrel distortion records the marker off the optical axis; replaying with the
    # scenario that knows the lens (--scenario-text) undistorts it, the ideal camera does not
    # (it sees the marker shrunk towards the image centre: ~1 cm too far away, along the ray).
    positions = np.array([[0.12, 0.07, 0.0], [0.12, 0.08, 0.0], [-0.13, -0.06, 0.0]])
    poses = np.hstack([positions, np.tile([1.0, 0.0, 0.0, 0.0], (len(positions), 1))])
    lens = load_scenario("square_copper_tank", scenario_text=LENS)
    video = record_simulated_video(tmp_path / "lens.avi", poses, frame_rate_hz=10.0, scenario=lens)
    errors = {}
    for name, texts in (("knows", ["--scenario-text", LENS]), ("ideal", [])):
        out = tmp_path / name
        argv = ["replay", str(video), "--scenario", "square_copper_tank", *texts, "--out", str(out)]
        assert cli.main(argv) == 0
        columns = read_tracked_csv(out / "tracked_trajectory.csv")
        measured = np.stack([columns["x"], columns["y"], columns["z"]], axis=1)
        errors[name] = np.linalg.norm(measured - positions, axis=1)
    assert errors["knows"].max() < 1e-3  # single frames: ~0.1 mm rms in depth, as an ideal lens
    assert errors["ideal"].min() > 5e-3
