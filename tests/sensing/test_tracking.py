"""PoseTracker core: smoothing beats finite differences, irregular/dropped samples, 6-DOF chart."""

import numpy as np
import pytest
from scipy.interpolate import splev, splrep

from eddy_drake.common import layouts
from eddy_drake.common.rotations import (
    orientation_error,
    quaternion_from_rotation_vector,
    quaternion_from_yaw,
    quaternion_multiply,
    quaternion_to_matrix,
    yaw_from_quaternion,
)
from eddy_drake.sensing.synthetic import planar_circle
from eddy_drake.sensing.tracking import (
    METHODS,
    TrackerSettings,
    _continued_spline,
    _exp_times,
    _relative_rotation_vectors,
    _spline_endpoint,
    _unwrap,
    _usable_knots,
    _yaws,
    append_measurement,
    empty_knots,
    empty_window,
    estimate_state,
    left_jacobian,
    window_samples,
)


def measurement(time, position, quaternion, valid=1.0):
    row = np.zeros(layouts.MEASUREMENT_SIZE)
    row[layouts.MEASUREMENT_TIME] = time
    row[layouts.MEASUREMENT_VALID] = valid
    row[layouts.MEASUREMENT_POSITION] = position
    row[layouts.MEASUREMENT_QUATERNION] = quaternion
    return row


def circle(times, radius=0.05, period=20.0, yaw_rate=0.2):
    """Planar truth: a circle at constant speed with a constant yaw rate."""
    return planar_circle(times, radius, period, yaw_rate)


def run_tracker(settings, times, positions, yaws, valid=None, query_lag=0.0, fit_every=1):
    """Feeds the samples one by one; returns the estimates after every ``fit_every``-th (poses,
    velocities), with a knot memory if ``settings.warm_start``."""
    window = empty_window(settings.capacity)
    knots = empty_knots(settings.capacity) if settings.warm_start else None
    valid = np.ones(len(times), dtype=bool) if valid is None else valid
    poses, velocities = [], []
    for index, (time, position, yaw, ok) in enumerate(
        zip(times, positions, yaws, valid, strict=True)
    ):
        window, _ = append_measurement(
            window, measurement(time, position, quaternion_from_yaw(yaw), float(ok))
        )
        if index % fit_every:
            continue
        pose, velocity = estimate_state(window, time + query_lag, settings, knots)
        poses.append(pose)
        velocities.append(velocity)
    return np.array(poses), np.array(velocities)


# --- the window ---------------------------------------------------------------------------------


def test_append_accepts_only_valid_newer_samples():
    window = empty_window(4)
    q = quaternion_from_yaw(0.3)
    window, added = append_measurement(window, measurement(1.0, [1, 2, 0], 2.0 * q))
    assert added and np.allclose(window[-1, layouts.MEASUREMENT_QUATERNION], q)  # normalised
    for rejected in (
        measurement(2.0, [1, 2, 0], q, valid=0.0),  # a miss
        measurement(1.0, [1, 2, 0], q),  # the same frame again (held by the sensor)
        measurement(0.5, [1, 2, 0], q),  # older
        measurement(2.0, [np.nan, 2, 0], q),
        measurement(2.0, [1, 2, 0], np.zeros(4)),
    ):
        unchanged, added = append_measurement(window, rejected)
        assert not added and unchanged is window
    for k in range(6):  # overflow: the oldest rows fall out
        window, added = append_measurement(window, measurement(2.0 + k, [k, 0, 0], q))
        assert added
    times, positions, _ = window_samples(window, 100.0)
    assert np.allclose(times, [4.0, 5.0, 6.0, 7.0])
    assert np.allclose(positions[:, 0], [2, 3, 4, 5])
    times, _, _ = window_samples(window, 1.5)  # only within the duration of the newest
    assert np.allclose(times, [6.0, 7.0])


def test_empty_window_has_no_estimate_and_one_sample_holds_still():
    settings = TrackerSettings()
    window = empty_window(settings.capacity)
    assert estimate_state(window, 1.0, settings) is None
    q = quaternion_from_yaw(1.2)
    window, _ = append_measurement(window, measurement(1.0, [0.1, -0.2, 0.0], q))
    pose, velocity = estimate_state(window, 1.05, settings)
    assert np.allclose(pose, [0.1, -0.2, 0.0, *q])
    assert np.allclose(velocity, 0.0)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("count", [2, 3])
def test_few_samples_fall_back_to_a_line(method, count):
    settings = TrackerSettings(method=method)
    times = np.array([0.0, 0.04, 0.1])[:count]
    positions = np.column_stack([0.01 + 0.02 * times, -0.03 * times, np.zeros(count)])
    poses, velocities = run_tracker(settings, times, positions, 0.5 * times)
    assert np.allclose(velocities[-1], [0.02, -0.03, 0.0, 0.0, 0.0, 0.5], atol=1e-9)
    assert np.allclose(poses[-1][:3], positions[-1], atol=1e-12)


# --- accuracy -----------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["spline", "spline_per_coordinate", "quadratic"])
def test_noise_free_motion_is_recovered_exactly(method):
    # Quadratic position, constant yaw rate: every smoother reproduces it (splines and the quadratic
    # fit are exact for polynomials up to degree 2 whatever the smoothing factor).
    settings = TrackerSettings(method=method)
    times = np.arange(0.0, 4.0, 1.0 / 30.0)
    positions = np.column_stack([0.01 * times + 0.002 * times**2, 0.03 - 0.004 * times, 0 * times])
    _, velocities = run_tracker(settings, times, positions, 0.1 + 0.3 * times)
    expected = np.column_stack(
        [0.01 + 0.004 * times, -0.004 + 0 * times, 0 * times, 0 * times, 0 * times, 0.3 + 0 * times]
    )
    assert np.allclose(velocities[5:], expected[5:], atol=1e-8)


def velocity_errors(settings, seed):
    rng = np.random.default_rng(seed)
    times = np.arange(0.0, 30.0, 1.0 / 30.0)
    positions, true_velocities, yaws = circle(times)
    noisy = positions + 1e-3 * rng.standard_normal(positions.shape) * [1, 1, 0]
    noisy_yaws = yaws + 0.01 * rng.standard_normal(len(times))
    _, velocities = run_tracker(settings, times, noisy, noisy_yaws)
    settled = times > 3.5  # after the window has filled
    linear = np.linalg.norm(velocities[settled, :2] - true_velocities[settled, :2], axis=1)
    angular = velocities[settled, 5] - 0.2
    return np.sqrt(np.mean(linear**2)), np.sqrt(np.mean(angular**2))


@pytest.mark.parametrize(
    "method, ratio",
    # Per-coordinate splines with s = n add knots more often (one chi-square per coordinate), hence
    # the looser bound; see tracking.py.
    [("spline", 0.1), ("spline_per_coordinate", 0.25), ("quadratic", 0.1)],
)
def test_smoothing_beats_finite_differences_by_a_clear_margin(method, ratio):
    baseline_linear, baseline_angular = velocity_errors(
        TrackerSettings(method="finite_difference"), seed=7
    )
    # Two-sample differences of 1 mm noise at 30 Hz: sqrt(2 * 2) * 1 mm * 30 Hz = 60 mm/s.
    assert 0.05 < baseline_linear < 0.07
    linear, angular = velocity_errors(TrackerSettings(method=method), seed=7)
    assert linear < ratio * baseline_linear
    assert angular < ratio * baseline_angular


def test_irregular_timestamps_and_dropped_frames():
    rng = np.random.default_rng(8)
    intervals = rng.uniform(0.5, 1.5, 900) / 30.0  # +-50% jitter
    times = np.cumsum(intervals)
    positions, true_velocities, yaws = circle(times)
    noisy = positions + 1e-3 * rng.standard_normal(positions.shape) * [1, 1, 0]
    valid = rng.uniform(size=len(times)) > 0.3  # 30% of the frames are misses
    valid[40:70] = False  # and a full second without a detection
    settings = TrackerSettings()
    # Misses carry garbage poses: they must not enter the window.
    garbage = np.where(valid[:, None], noisy, 10.0)
    _, velocities = run_tracker(settings, times, garbage, yaws, valid)
    settled = (times > 4.0) & valid
    errors = np.linalg.norm(velocities[settled, :2] - true_velocities[settled, :2], axis=1)
    assert np.all(np.isfinite(velocities))
    assert np.sqrt(np.mean(errors**2)) < 0.006  # vs ~75 mm/s for differences at this rate
    assert np.max(np.abs(velocities[:, :2])) < 0.1  # no 10 m jump ever got in


def test_heading_crossing_pi_is_unwrapped():
    settings = TrackerSettings()
    times = np.arange(0.0, 6.0, 1.0 / 30.0)
    yaws = np.pi - 0.5 + 0.4 * times  # crosses +pi at t = 1.25 s
    poses, velocities = run_tracker(settings, times, np.zeros((len(times), 3)), yaws)
    assert np.allclose(velocities[3:, 5], 0.4, atol=1e-8)
    heading_error = np.angle(np.exp(1j * (yaw_from_quaternion(poses[:, 3:]) - yaws)))
    assert np.max(np.abs(heading_error)) < 1e-8


def test_extrapolation_to_the_query_time_is_linear_and_bounded():
    settings = TrackerSettings(max_extrapolation=0.2)
    times = np.arange(0.0, 2.0, 1.0 / 30.0)
    positions = np.column_stack([0.02 * times, np.zeros_like(times), np.zeros_like(times)])
    window = empty_window(settings.capacity)
    for time, position in zip(times, positions, strict=True):
        window, _ = append_measurement(
            window, measurement(time, position, quaternion_from_yaw(0.1 * time))
        )
    newest = times[-1]
    pose, _ = estimate_state(window, newest + 0.05, settings)
    assert np.isclose(pose[0], 0.02 * (newest + 0.05))
    assert np.isclose(yaw_from_quaternion(pose[3:]), 0.1 * (newest + 0.05))
    held, _ = estimate_state(window, newest + 5.0, settings)  # stale: held at 0.2 s ahead
    assert np.isclose(held[0], 0.02 * (newest + 0.2))
    earlier, _ = estimate_state(window, newest - 1.0, settings)  # never extrapolates backwards
    assert np.isclose(earlier[0], 0.02 * newest)


# --- 6-DOF --------------------------------------------------------------------------------------


def spin(times, omega, q0, velocity):
    """Constant world angular velocity omega: q(t) = exp(omega t) q0; linear motion."""
    quaternions = quaternion_multiply(quaternion_from_rotation_vector(np.outer(times, omega)), q0)
    positions = np.outer(times, velocity) + [0.01, -0.02, 0.03]
    return positions, quaternions


def run_6dof(settings, times, positions, quaternions):
    window = empty_window(settings.capacity)
    for time, position, quaternion in zip(times, positions, quaternions, strict=True):
        window, _ = append_measurement(window, measurement(time, position, quaternion))
    return window


@pytest.mark.parametrize("method", ["spline", "quadratic"])
def test_6dof_constant_spin_about_a_tilted_axis(method):
    settings = TrackerSettings(mode="6dof", method=method)
    omega = np.array([0.3, -0.5, 0.4])  # 0.71 rad/s: 2.1 rad within the 3 s window
    q0 = quaternion_from_rotation_vector([0.4, 0.2, -1.0])
    velocity = np.array([0.01, 0.0, -0.005])
    times = np.arange(0.0, 4.0, 1.0 / 30.0)
    positions, quaternions = spin(times, omega, q0, velocity)
    window = run_6dof(settings, times, positions, quaternions)
    pose, estimate = estimate_state(window, times[-1] + 0.1, settings)
    assert np.allclose(estimate[:3], velocity, atol=1e-8)
    assert np.allclose(estimate[3:], omega, atol=1e-6)
    truth_position, truth_quaternion = spin(np.array([times[-1] + 0.1]), omega, q0, velocity)
    assert np.allclose(pose[:3], truth_position[0], atol=1e-9)
    assert np.linalg.norm(orientation_error(pose[3:], truth_quaternion[0])) < 1e-6


def test_6dof_noisy_angular_velocity_is_smoothed():
    rng = np.random.default_rng(9)
    omega = np.array([0.0, 0.2, 0.1])
    q0 = quaternion_from_rotation_vector([0.0, 0.0, 0.5])
    times = np.arange(0.0, 8.0, 1.0 / 30.0)
    positions, quaternions = spin(times, omega, q0, np.zeros(3))
    noise = quaternion_from_rotation_vector(0.01 * rng.standard_normal((len(times), 3)))
    noisy = quaternion_multiply(noise, quaternions)
    errors = {}
    for method in ("spline", "finite_difference"):
        settings = TrackerSettings(mode="6dof", method=method)
        window = empty_window(settings.capacity)
        collected = []
        for time, position, quaternion in zip(times, positions, noisy, strict=True):
            window, _ = append_measurement(window, measurement(time, position, quaternion))
            if time > 3.5:
                collected.append(estimate_state(window, time, settings)[1][3:] - omega)
        errors[method] = np.sqrt(np.mean(np.sum(np.square(collected), axis=1)))
    assert errors["spline"] < 0.15 * errors["finite_difference"]


def test_left_jacobian_gives_the_world_angular_velocity():
    # R(t) = exp([r0 + rdot t]x) R0; omega from a central finite difference of R(t) R(t)^T.
    r0 = np.array([0.7, -0.4, 1.1])
    rdot = np.array([0.2, 0.5, -0.3])
    rotation0 = quaternion_to_matrix(quaternion_from_rotation_vector([0.1, 0.2, 0.3]))
    step = 1e-6

    def rotation(t):
        return quaternion_to_matrix(quaternion_from_rotation_vector(r0 + rdot * t)) @ rotation0

    derivative = (rotation(step) - rotation(-step)) / (2 * step)
    skew = derivative @ rotation(0.0).T
    omega = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
    assert np.allclose(left_jacobian(r0) @ rdot, omega, atol=1e-8)
    assert np.allclose(left_jacobian(np.zeros(3)), np.eye(3))
    small = np.array([1e-6, 0.0, 0.0])
    assert np.allclose(left_jacobian(small), np.eye(3), atol=1e-6)


# --- the inlined fast helpers against eddy_drake.common.rotations / scipy -------------------------------


def test_fast_helpers_agree_with_the_rotations_module():
    rng = np.random.default_rng(10)
    quaternions = rng.standard_normal((50, 4))
    quaternions /= np.linalg.norm(quaternions, axis=1, keepdims=True)
    reference = quaternions[-1]
    assert np.allclose(_yaws(quaternions), yaw_from_quaternion(quaternions))
    assert np.allclose(
        _relative_rotation_vectors(quaternions, reference),
        orientation_error(quaternions, reference),
    )
    assert np.allclose(_relative_rotation_vectors(reference[None], reference), 0.0, atol=1e-7)
    vector = np.array([0.3, -0.1, 0.7])
    expected = quaternion_multiply(quaternion_from_rotation_vector(vector), reference)
    expected = expected if expected[0] >= 0 else -expected
    assert np.allclose(_exp_times(vector, reference), expected)
    angles = np.cumsum(rng.uniform(-2.0, 2.0, 200))
    assert np.allclose(
        _unwrap(np.angle(np.exp(1j * angles))), np.unwrap(np.angle(np.exp(1j * angles)))
    )


def test_spline_endpoint_matches_splev():
    rng = np.random.default_rng(11)
    tau = np.sort(rng.uniform(-3.0, 0.0, 80))
    tau[-1] = 0.0
    values = np.sin(3 * tau) + 0.05 * rng.standard_normal(80)
    knots, coefficients, _ = splrep(tau, values, k=3, s=0.1)
    value, slope = _spline_endpoint(knots, coefficients[: len(knots) - 4, None])
    assert np.isclose(value[0], splev(0.0, (knots, coefficients, 3)))
    assert np.isclose(slope[0], splev(0.0, (knots, coefficients, 3), der=1))


def test_settings_validation_names_the_field():
    with pytest.raises(ValueError, match="mode"):
        TrackerSettings(mode="3d")
    with pytest.raises(ValueError, match="method"):
        TrackerSettings(method="kalman")
    with pytest.raises(ValueError, match="position_noise_std"):
        TrackerSettings(position_noise_std=0.0)
    with pytest.raises(ValueError, match="capacity"):
        TrackerSettings(capacity=1)


def test_fused_sample_gate_matches_the_numpy_functions():
    """``_gated_samples`` (the hot path) = window_samples + position_outliers + _unwrap(_yaws)."""
    from eddy_drake.sensing import tracking

    rng = np.random.default_rng(5)
    for trial in range(60):
        capacity = int(rng.integers(2, 40))
        window = tracking.empty_window(capacity)
        filled = int(rng.integers(0, capacity + 1))
        t = np.cumsum(rng.uniform(0.05, 0.2, filled))
        for k in range(filled):
            row = window[capacity - filled + k]
            row[0], row[1] = t[k], 1.0 if rng.uniform() > 0.15 else 0.0
            row[2:5] = rng.normal(scale=0.01, size=3)
            if rng.uniform() < 0.1:  # a wild sample the gate must drop
                row[2:5] += rng.normal(scale=1.0, size=3)
            yaw = rng.uniform(-np.pi, np.pi) if trial % 2 else 0.3 * k  # wraps past pi
            row[5:9] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        duration = float(rng.uniform(0.2, 5.0))
        times, positions, quaternions = tracking.window_samples(window, duration)
        if len(times) >= 3:
            keep = ~tracking.position_outliers(positions, 0.02)
            times, positions, quaternions = times[keep], positions[keep], quaternions[keep]
        got = tracking._gated_samples(window, duration, 0.02, True)
        np.testing.assert_array_equal(got[0], times)
        np.testing.assert_array_equal(got[1], positions)
        np.testing.assert_array_equal(got[2], quaternions)
        if len(times):
            np.testing.assert_allclose(
                got[3], tracking._unwrap(tracking._yaws(quaternions)), rtol=0, atol=1e-12
            )
        ungated = tracking._gated_samples(window, duration, -1.0, False)
        np.testing.assert_array_equal(ungated[0], tracking.window_samples(window, duration)[0])


# --- the warm start (each fit continues from the last fit's knots) ------------------------------


def noisy_spline_data(seed, count=200, dimension=6):
    rng = np.random.default_rng(seed)
    tau = np.linspace(-20.0, 0.0, count)
    clean = np.column_stack([np.sin(0.3 * (j + 1) * tau + j) * 50.0 for j in range(dimension)])
    return tau, clean + rng.standard_normal(clean.shape)


@pytest.mark.slow
def test_a_warm_start_on_the_same_data_is_fitpacks_own_fit():
    # Given the knots FITPACK's cold search found, the continued fit takes the same road to p:
    # splprep's result (an independent reference) to rounding.
    from scipy.interpolate import splprep

    tau, values = noisy_spline_data(3)
    smoothing = values.size + np.sqrt(2.0 * values.size)
    (knots, coefficients, _), _ = splprep(values.T, u=tau, k=3, s=smoothing)
    cold = np.array(coefficients).T[: len(knots) - 4]
    assert len(knots) > 12  # a real knot search happened
    fit = _continued_spline(tau, values, smoothing, *_usable_knots(tau, knots[4:-4]))
    assert fit is not None
    assert np.array_equal(fit[0], knots)
    assert np.allclose(fit[1], cold, rtol=1e-9, atol=1e-9 * np.abs(cold).max())


def test_a_warm_start_adds_knots_where_the_old_ones_do_not_fit():
    # Too few start knots for the data: parcur adds knots until the residual is within s.
    tau, values = noisy_spline_data(4)
    smoothing = values.size + np.sqrt(2.0 * values.size)
    start = tau[[50, 150]]
    knots, coefficients = _continued_spline(tau, values, smoothing, *_usable_knots(tau, start))
    assert len(knots) - 8 > 2 and set(start) <= set(knots)
    assert coefficients.shape == (len(knots) - 4, values.shape[1])
    fitted = np.column_stack(
        [splev(tau, (knots, np.r_[coefficients[:, j], np.zeros(4)], 3)) for j in range(6)]
    )
    residual = float(np.sum((fitted - values) ** 2))
    assert abs(residual - smoothing) < 2e-3 * smoothing  # f(p) = s within FITPACK's tolerance


def test_usable_knots_keep_only_knots_on_samples_with_data_between():
    tau = np.arange(-2.0, 0.01, 0.1)  # 21 samples, -2.0 .. 0.0
    tau[-1] = 0.0
    candidates = np.array([-2.5, -2.0, -1.9, -1.5, -1.45, -1.4, -1.0 + 1e-12, -0.1, 0.0, 0.3])
    kept, inside = _usable_knots(tau, candidates)
    # -2.5, -2.0 (the end), 0.0 and 0.3: outside; -1.9: no sample between it and tau[0]; -1.45:
    # not on a sample; -1.4: next to -1.5 with none between; -0.1: none between it and the end.
    assert np.allclose(kept, [-1.5, -1.0])
    assert list(inside) == [4, 4, 9]  # samples strictly inside each interval
    assert inside.sum() + kept.size + 2 == tau.size


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["planar", "6dof"])
def test_a_warm_started_tracker_is_as_accurate_as_a_cold_one_in_slow_motion(mode):
    # A 20 s window at 10 Hz, a fit every 0.5 s, 0.1 mm noise, 3 mm/s: the knots matter (the cold
    # fits have 1-3), and the warm start's velocity errors against the truth stay the cold ones'
    # (analysis/sensitivity/tracker_window_study.py shows where they do not: fast motion, tiny noise).
    errors = {}
    for warm in (False, True):
        squared = []
        for seed in range(3):
            rng = np.random.default_rng(seed)
            times = np.arange(0.0, 60.0, 0.1)
            positions, true_velocities, yaws = circle(times, radius=0.02, period=40.0)
            noisy = positions + 1e-4 * rng.standard_normal(positions.shape)
            noisy[:, 2] = 0.0 if mode == "planar" else noisy[:, 2]
            noisy_yaws = yaws + 1e-3 * rng.standard_normal(len(times))
            settings = TrackerSettings(
                mode=mode,
                window_duration=20.0,
                capacity=204,
                position_noise_std=1e-4,
                angle_noise_std=1e-3,
                warm_start=warm,
            )
            _, velocities = run_tracker(settings, times, noisy, noisy_yaws, fit_every=5)
            settled = times[::5] > 20.0
            squared.append(
                np.mean((velocities[settled, :2] - true_velocities[::5][settled, :2]) ** 2)
            )
        errors[warm] = np.sqrt(np.mean(squared))
    # a 0.1 mm, 10 Hz two-sample difference: ~1.4 mm/s; both splines are several times better
    assert errors[False] < 5e-4 and errors[True] < 5e-4
    assert errors[True] < 1.2 * errors[False]


def test_the_tracker_system_keeps_its_knots_in_discrete_state():
    # The PoseTracker's estimate with warm_start equals estimate_state fed the same windows with a
    # knot memory of its own: the memory lives in the context, not in the system.
    from pydrake.systems.analysis import Simulator

    from eddy_drake.systems.pose_tracker import PoseTracker

    rng = np.random.default_rng(5)
    tracker = PoseTracker(
        period_s=0.5,
        window=64,
        position_noise_m=1e-5,
        orientation_noise_rad=1e-4,
        window_duration_s=5.0,
        ingest_period_s=0.1,
        fit_offset_s=0.5 - 2e-3,
        warm_start=True,
    )
    settings = tracker.settings
    simulator = Simulator(tracker)
    context = simulator.get_mutable_context()
    window, knots, expected = empty_window(settings.capacity), empty_knots(settings.capacity), None
    for step in range(120):
        time = 0.1 * step
        fit = (
            0.5 * np.ceil(time / 0.5) - 2e-3
        )  # the fit before this sample, if in (time - 0.1, time)
        if step > 0 and time - 0.1 < fit < time:
            simulator.AdvanceTo(fit + 1e-4)  # the fit sees the samples up to the previous one
            expected = estimate_state(window, fit, settings, knots)
        row = measurement(
            time,
            [0.02 * np.sin(0.5 * time), 0.01 * time, 0.0] + 1e-5 * rng.standard_normal(3),
            quaternion_from_yaw(0.05 * time),
        )
        tracker.get_input_port().FixValue(context, row)
        window, _ = append_measurement(window, row)
        simulator.AdvanceTo(time + 1e-4)
    state = tracker.get_output_port().Eval(context)
    assert np.isfinite(knots).sum() > 0
    assert np.allclose(state[:7], expected[0], atol=1e-12)
    assert np.allclose(state[7:], expected[1], atol=1e-12)


def test_a_warm_start_survives_dropouts_outliers_and_gaps():
    rng = np.random.default_rng(12)
    settings = TrackerSettings(window_duration=5.0, capacity=64, warm_start=True)
    times = np.cumsum(rng.uniform(0.02, 0.2, 400))
    positions, _, yaws = circle(times, radius=0.03, period=15.0)
    noisy = positions + 5e-4 * rng.standard_normal(positions.shape)
    noisy[rng.random(len(times)) < 0.03] += 0.1  # outliers the gate removes
    valid = rng.random(len(times)) > 0.2
    valid[150:190] = False  # a long gap: the window thins to a few samples, then refills
    window = empty_window(settings.capacity)
    knots = empty_knots(settings.capacity)
    for time, position, yaw, ok in zip(times, noisy, yaws, valid, strict=True):
        window, _ = append_measurement(
            window, measurement(time, position, quaternion_from_yaw(yaw), float(ok))
        )
        estimate = estimate_state(window, time, settings, knots)
        seen = np.any(layouts.is_valid(window[:, layouts.MEASUREMENT_VALID]))
        assert (estimate is not None) == seen
        assert estimate is None or all(np.all(np.isfinite(part)) for part in estimate)
        held = knots[np.isfinite(knots)]
        assert np.all(np.diff(held) > 0.0) and np.all(held <= time)


def test_the_cold_fit_is_splprep_exactly():
    from scipy.interpolate import splprep

    from eddy_drake.sensing.tracking import _smoothing_spline

    for seed, (count, dimension) in enumerate([(200, 6), (50, 3), (12, 6)]):
        tau, values = noisy_spline_data(seed, count, dimension)
        smoothing = values.size + np.sqrt(2.0 * values.size)
        (knots, coefficients, _), _ = splprep(values.T, u=tau, k=3, s=smoothing)
        ours = _smoothing_spline(tau, values, smoothing)
        assert np.array_equal(ours[0], knots)
        assert np.array_equal(ours[1], np.array(coefficients).T[: len(knots) - 4])
