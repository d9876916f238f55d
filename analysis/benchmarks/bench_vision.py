"""Benchmark: the camera pipeline per 640x480 frame, and the pose tracker per update.

Goals: detection + PnP <= 2 ms per frame; tracker update <= 0.1 ms.

Vision: random planar poses of a 5 cm DICT_4X4_50 marker under a top-down camera at 0.5 m (f = 600
px, 2 grey levels of noise, 0.7 px blur); per frame the time to render, to detect (ArucoDetector
with CORNER_REFINE_SUBPIX), to refine the corners from the edges, and to solve PnP (IPPE_SQUARE),
and the pose errors, with and without the edge refinement.

Lens distortion: the same random poses through a barrel lens (OpenCV's k1 = -0.25, k2 = 0.08, p1 =
0.001, p2 = -0.0005): the pose error and the time per frame (the detector's undistortion included)
for an ideal lens, for the lens with the detector knowing its coefficients, and not knowing them.

Tracker: 30 Hz samples with sigma = 1 mm and 0.01 rad (hardware-like; the simulated camera is ~10x
better) along a circle of radius 5 cm at three speeds (periods 120 s, 30 s, 10 s: 2.6, 10, 31 mm/s;
the paper's trajectories are at the slow end), 2% dropped frames, +-20% timestamp jitter; for each
method the time of one update (append + estimate) in planar and 6-DOF mode and the RMS error of the
velocity at the newest sample.  Last, the whole chain: the tracker fed by the rendered and detected
marker moving on the 30 s circle.

    python -m analysis.benchmarks.bench_vision [--frames 300] [--out analysis/results]
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from analysis.common.runner import experiment_parser
from eddy_drake.common.rotations import (
    quaternion_from_rotation_vector,
    quaternion_from_yaw,
    yaw_from_quaternion,
)
from eddy_drake.sensing.synthetic import planar_circle
from eddy_drake.sensing.tracking import (
    TrackerSettings,
    append_measurement,
    empty_window,
    estimate_state,
)
from eddy_drake.sensing.vision import (
    ArucoMarker,
    MarkerPoseEstimator,
    MarkerRenderer,
    body_pose_from_camera,
    refine_corners_by_edges,
    top_down_camera,
)

DETECTION_GOAL_MS = 2.0
TRACKER_GOAL_MS = 0.1
RATE_HZ = 30.0
POSITION_NOISE = 1e-3
ANGLE_NOISE = 0.01
PERIODS_S = (120.0, 30.0, 10.0)
RADIUS = 0.05
YAW_RATE = 0.1  # rad/s

# (label, settings overrides); the first row is the default.
TRACKER_CASES = [
    ("spline (default: splprep, s = m + sqrt(2m), 3 s)", {}),
    ("spline, s = n sigma^2 (margin 0), 3 s", {"smoothing_margin": 0.0}),
    ("spline, 2 s window", {"window_duration": 2.0}),
    ("spline_per_coordinate (splrep), 3 s", {"method": "spline_per_coordinate"}),
    ("quadratic least squares, 1 s", {"method": "quadratic", "window_duration": 1.0}),
    ("quadratic least squares, 3 s", {"method": "quadratic"}),
    ("finite difference", {"method": "finite_difference"}),
]


def median_ms(samples) -> float:
    return 1e3 * float(np.median(samples))


def vision_benchmark(frames: int, seed: int = 0) -> dict:
    camera = top_down_camera(0.5)
    marker = ArucoMarker()
    renderer = MarkerRenderer(camera, marker, noise_std=2.0, blur_sigma=0.7, seed=seed)
    estimator = MarkerPoseEstimator(camera, marker)
    rng = np.random.default_rng(seed)
    timings = {"render": [], "detect_subpix": [], "edge_refine": [], "pnp": []}
    errors = {"subpix": [], "subpix+edges": []}
    misses = 0
    for _ in range(frames):
        yaw = rng.uniform(-np.pi, np.pi)
        position = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.1, 0.1), 0.0])
        pose = np.concatenate([position, quaternion_from_yaw(yaw)])
        start = time.perf_counter()
        image = renderer.render(pose, rng)
        rendered = time.perf_counter()
        corners = estimator.detect_aruco_corners(image)
        detected = time.perf_counter()
        if corners is None:
            misses += 1
            continue
        refined = refine_corners_by_edges(
            image, corners, np.linalg.norm(corners[1] - corners[0]) / 6
        )
        edged = time.perf_counter()
        estimator.camera_pose_from_corners(refined if refined is not None else corners)
        solved = time.perf_counter()
        timings["render"].append(rendered - start)
        timings["detect_subpix"].append(detected - rendered)
        timings["edge_refine"].append(edged - detected)
        timings["pnp"].append(solved - edged)
        for label, points in (("subpix", corners), ("subpix+edges", refined)):
            if points is None or (found := estimator.camera_pose_from_corners(points)) is None:
                continue
            estimate = body_pose_from_camera(camera, marker, *found)
            yaw_error = np.angle(np.exp(1j * (yaw_from_quaternion(estimate[3:]) - yaw)))
            errors[label].append(
                (1e3 * np.linalg.norm(estimate[:3] - position), np.degrees(abs(yaw_error)))
            )
    total = np.add(np.add(timings["detect_subpix"], timings["edge_refine"]), timings["pnp"])
    result = {
        "frames": frames,
        "misses": misses,
        "median_ms": {name: median_ms(values) for name, values in timings.items()},
        "detect_and_pnp_ms": {
            "median": median_ms(total),
            "p95": 1e3 * float(np.percentile(total, 95)),
        },
        "errors": {},
    }
    for label, values in errors.items():
        values = np.array(values)
        result["errors"][label] = {
            "translation_mm_median": float(np.median(values[:, 0])),
            "translation_mm_p95": float(np.percentile(values[:, 0], 95)),
            "translation_mm_max": float(np.max(values[:, 0])),
            "yaw_deg_median": float(np.median(values[:, 1])),
            "yaw_deg_max": float(np.max(values[:, 1])),
        }
    result["goal_met"] = result["detect_and_pnp_ms"]["median"] <= DETECTION_GOAL_MS
    return result


def planar_truth(times, period):
    return planar_circle(times, RADIUS, period, YAW_RATE)


def sample_times(rng, duration):
    intervals = rng.uniform(0.8, 1.2, int(duration * RATE_HZ * 1.3)) / RATE_HZ
    times = np.cumsum(intervals)
    return times[times < duration]


def measurement_rows(times, positions, quaternions, valid):
    rows = np.zeros((len(times), 9))
    rows[:, 0] = times
    rows[:, 1] = valid
    rows[:, 2:5] = positions
    rows[:, 5:9] = quaternions
    return rows


def run_tracker(settings, rows, warmup_s=3.5):
    """Feeds the rows one by one; returns (update times, velocities at the valid settled rows)."""
    window = empty_window(settings.capacity)
    update_times, velocities, used = [], [], []
    for index, row in enumerate(rows):
        start = time.perf_counter()
        window, _ = append_measurement(window, row)
        estimate = estimate_state(window, row[0], settings)
        update_times.append(time.perf_counter() - start)
        if estimate is not None and row[1] > 0.5 and row[0] > warmup_s:
            velocities.append(estimate[1])
            used.append(index)
    return np.array(update_times), np.array(velocities), np.array(used)


def tracker_benchmark(seed: int = 1, duration: float = 60.0) -> list[dict]:
    rng = np.random.default_rng(seed)
    datasets = []
    for period in PERIODS_S:
        times = sample_times(rng, duration)
        positions, velocities, yaws = planar_truth(times, period)
        noisy_positions = positions + POSITION_NOISE * rng.standard_normal(positions.shape) * [
            1,
            1,
            0,
        ]
        noisy_yaws = yaws + ANGLE_NOISE * rng.standard_normal(len(times))
        valid = (rng.uniform(size=len(times)) > 0.02).astype(float)
        planar_rows = measurement_rows(
            times, noisy_positions, quaternion_from_yaw(noisy_yaws), valid
        )
        # 6-DOF: the same path plus z noise, and orientation noise on all three axes.
        noisy_3d = positions + POSITION_NOISE * rng.standard_normal(positions.shape)
        rotation_noise = ANGLE_NOISE * rng.standard_normal((len(times), 3))
        rotation_noise[:, 2] += yaws
        spatial_rows = measurement_rows(
            times, noisy_3d, quaternion_from_rotation_vector(rotation_noise), valid
        )
        datasets.append((period, velocities, planar_rows, spatial_rows))
    rows = []
    for label, overrides in TRACKER_CASES:
        entry = {"method": label, "settings": overrides}
        planar_update, spatial_update = [], []
        noise = {"position_noise_std": POSITION_NOISE, "angle_noise_std": ANGLE_NOISE}
        for period, velocities, planar_rows, spatial_rows in datasets:
            settings = TrackerSettings(mode="planar", **noise, **overrides)
            updates, estimates, used = run_tracker(settings, planar_rows)
            planar_update.append(updates)
            error = np.linalg.norm(estimates[:, :2] - velocities[used, :2], axis=1)
            entry[f"velocity_rms_mm_s_period_{period:g}s"] = 1e3 * float(np.sqrt(np.mean(error**2)))
            entry[f"yaw_rate_rms_mrad_s_period_{period:g}s"] = 1e3 * float(
                np.sqrt(np.mean((estimates[:, 5] - YAW_RATE) ** 2))
            )
            spatial = TrackerSettings(mode="6dof", **noise, **overrides)
            updates, _, _ = run_tracker(spatial, spatial_rows)
            spatial_update.append(updates)
        entry["update_ms_planar"] = median_ms(np.concatenate(planar_update))
        entry["update_ms_6dof"] = median_ms(np.concatenate(spatial_update))
        entry["goal_met"] = (
            max(entry["update_ms_planar"], entry["update_ms_6dof"]) <= TRACKER_GOAL_MS
        )
        rows.append(entry)
    return rows


def chain_benchmark(seed: int = 2, duration: float = 30.0, period: float = 30.0) -> dict:
    """Render + detect a marker moving on the circle, then track it: end-to-end velocity error."""
    rng = np.random.default_rng(seed)
    camera = top_down_camera(0.5)
    marker = ArucoMarker()
    renderer = MarkerRenderer(camera, marker, noise_std=2.0, blur_sigma=0.7, seed=seed)
    estimator = MarkerPoseEstimator(camera, marker)
    times = np.arange(0.0, duration, 1.0 / RATE_HZ)
    positions, velocities, yaws = planar_truth(times, period)
    rows = []
    for time_s, position, yaw in zip(times, positions, yaws, strict=True):
        estimate = estimator.estimate(
            renderer.render(np.concatenate([position, quaternion_from_yaw(yaw)]), rng)
        )
        rows.append([time_s, 0.0] + [0.0] * 7 if estimate is None else [time_s, 1.0, *estimate])
    rows = np.array(rows)
    result = {"period_s": period, "frames": len(rows), "misses": int(np.sum(rows[:, 1] == 0))}
    measured = rows[rows[:, 1] > 0.5]
    truth_at_measured = planar_truth(measured[:, 0], period)[0]
    result["measurement_noise_mm"] = 1e3 * float(
        np.sqrt(np.mean(np.sum((measured[:, 2:4] - truth_at_measured[:, :2]) ** 2, axis=1) / 2))
    )
    # The camera is ~10x better than the hardware-like 1 mm: tell the tracker so.
    for label, method in (
        ("spline", "spline"),
        ("quadratic 1 s", "quadratic"),
        ("finite difference", "finite_difference"),
    ):
        settings = TrackerSettings(
            method=method,
            window_duration=1.0 if method == "quadratic" else 3.0,
            position_noise_std=1e-4,
            angle_noise_std=2e-3,
        )
        _, estimates, used = run_tracker(settings, rows)
        error = np.linalg.norm(estimates[:, :2] - velocities[used, :2], axis=1)
        result[f"velocity_rms_mm_s_{label}"] = 1e3 * float(np.sqrt(np.mean(error**2)))
    return result


#: A moderate barrel lens, like a webcam's (OpenCV's k1, k2, p1, p2, k3).
BENCH_DISTORTION = (-0.25, 0.08, 0.001, -0.0005, 0.0)


def distortion_benchmark(frames: int, seed: int = 3) -> list[dict]:
    """Pose errors and the estimator's time per frame with and without lens distortion."""
    marker = ArucoMarker()
    ideal = top_down_camera(0.5)
    lens = top_down_camera(0.5, distortion=BENCH_DISTORTION)
    cases = [
        ("ideal lens", ideal, ideal),
        ("lens, known", lens, lens),
        ("lens, unknown", lens, ideal),
    ]
    rows = []
    for label, recording, assumed in cases:
        renderer = MarkerRenderer(recording, marker, noise_std=2.0, blur_sigma=0.7, seed=seed)
        estimator = MarkerPoseEstimator(assumed, marker)
        rng = np.random.default_rng(seed)
        errors, times, misses = [], [], 0
        for _ in range(frames):
            position = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.1, 0.1), 0.0])
            pose = np.concatenate([position, quaternion_from_yaw(rng.uniform(-np.pi, np.pi))])
            image = renderer.render(pose, rng)
            start = time.perf_counter()
            estimate = estimator.estimate(image)
            times.append(time.perf_counter() - start)
            if estimate is None:
                misses += 1
                continue
            errors.append(1e3 * np.linalg.norm(estimate[:3] - position))
        rows.append(
            {
                "case": label,
                "frames": frames,
                "misses": misses,
                "estimate_ms_median": median_ms(times),
                "translation_mm_median": float(np.median(errors)),
                "translation_mm_p95": float(np.percentile(errors, 95)),
                "translation_mm_max": float(np.max(errors)),
            }
        )
    return rows


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, None, executor=False)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--quick", action="store_true", help="60 frames")
    args = parser.parse_args(argv)
    if args.quick:
        args.frames = min(args.frames, 60)

    vision = vision_benchmark(args.frames)
    print(
        f"Vision, {args.frames} frames 640x480 (median ms): "
        + ", ".join(f"{name} {value:.3f}" for name, value in vision["median_ms"].items())
    )
    print(
        f"  detect + refine + PnP: median {vision['detect_and_pnp_ms']['median']:.2f} ms, "
        f"p95 {vision['detect_and_pnp_ms']['p95']:.2f} ms "
        f"(goal <= {DETECTION_GOAL_MS} ms: {'met' if vision['goal_met'] else 'NOT met'}); "
        f"misses {vision['misses']}"
    )
    print(f"  {'corners':<14}{'trans med':>10}{'p95':>8}{'max':>8} mm{'yaw med':>10}{'max':>8} deg")
    for label, stats in vision["errors"].items():
        print(
            f"  {label:<14}{stats['translation_mm_median']:>10.3f}{stats['translation_mm_p95']:>8.3f}"
            f"{stats['translation_mm_max']:>8.3f}   {stats['yaw_deg_median']:>10.3f}{stats['yaw_deg_max']:>8.3f}"
        )

    distortion = distortion_benchmark(args.frames)
    print(f"\nLens distortion {list(BENCH_DISTORTION)}, {args.frames} frames")
    print(f"  {'case':<16}{'estimate ms':>12}{'trans med':>10}{'p95':>8}{'max':>8} mm{'misses':>8}")
    for row in distortion:
        print(
            f"  {row['case']:<16}{row['estimate_ms_median']:>12.2f}"
            f"{row['translation_mm_median']:>10.3f}{row['translation_mm_p95']:>8.3f}"
            f"{row['translation_mm_max']:>8.3f}   {row['misses']:>8d}"
        )

    tracker = tracker_benchmark()
    header = "".join(f"{f'v rms T={p:g}s':>14}" for p in PERIODS_S)
    print("\nTracker, sigma = 1 mm / 0.01 rad at 30 Hz (velocity RMS at the newest sample, mm/s)")
    print(f"  {'method':<50}{'planar ms':>10}{'6dof ms':>9}{header}{'yaw mrad/s T=30':>17}")
    for row in tracker:
        speeds = "".join(f"{row[f'velocity_rms_mm_s_period_{p:g}s']:>14.2f}" for p in PERIODS_S)
        print(
            f"  {row['method']:<50}{row['update_ms_planar']:>10.3f}{row['update_ms_6dof']:>9.3f}"
            f"{speeds}{row['yaw_rate_rms_mrad_s_period_30s']:>17.1f}"
        )
    default = tracker[0]
    print(
        f"  default update: planar {default['update_ms_planar']:.3f} ms, 6-DOF "
        f"{default['update_ms_6dof']:.3f} ms (goal <= {TRACKER_GOAL_MS} ms: "
        f"{'met' if default['goal_met'] else 'NOT met'})"
    )

    chain = chain_benchmark()
    print(
        f"\nChain (rendered camera -> tracker, 30 s circle): measurement noise "
        f"{chain['measurement_noise_mm']:.3f} mm, misses {chain['misses']}/{chain['frames']}; velocity RMS "
        + ", ".join(
            f"{key.removeprefix('velocity_rms_mm_s_')} {value:.2f}"
            for key, value in chain.items()
            if key.startswith("velocity_rms")
        )
        + " mm/s"
    )

    results = {
        "goals": {"detect_and_pnp_ms": DETECTION_GOAL_MS, "tracker_update_ms": TRACKER_GOAL_MS},
        "vision": vision,
        "distortion": {"coefficients": list(BENCH_DISTORTION), "cases": distortion},
        "tracker": tracker,
        "chain": chain,
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_vision.json").write_text(json.dumps(results, indent=2))
    print(f"\nwrote {out / 'bench_vision.json'}")
    return results


if __name__ == "__main__":
    main()
