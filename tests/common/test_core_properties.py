"""Reliability, property-based tests of the core (hypothesis): over about 12,000 generated inputs in
all, from the documented ranges and far outside them (NaN, Inf, 1e300, garbage bytes), every
validated entry point either raises ValueError or returns finite numbers, and no output exceeds
a limit.

Per test ``max_examples`` is set so that the total stays small (seconds each); ``deadline=None``
because the first inverse solve compiles its numba kernel.
"""

import math
import zlib

import numpy as np
import pytest
from drake import lcmt_drake_signal, lcmt_image
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eddy_drake.common.validation import MAX_DIPOLE_STRENGTH
from eddy_drake.control import inverse
from eddy_drake.physics import exact, physics_model, superposition, wrench_model
from eddy_drake.physics.sources import OmnimagnetLimits, tank_layout
from eddy_drake.rig import lcm_messages, omnimagnet
from eddy_drake.sensing import tracking

# (examples, inputs per example) per test: the in-range model tests draw a batch of 32 inputs per
# example (the models broadcast), the others one input each.  The total is asserted below.
EXAMPLES = {
    "wrench_model": (1000, 1),
    "physics_model": (700, 1),
    "wrench_in_range": (100, 32),
    "physics_in_range": (60, 32),
    "canonical": (500, 1),
    "inverse": (300, 1),
    "drive": (1000, 1),
    "sanitize": (600, 1),
    "image": (700, 1),
    "signal": (300, 1),
    "tracker": (200, 1),
    "limits": (300, 1),
    "exact": (150, 1),
    "axis_scale": (60, 1),
    "near_surface": (60, 1),
    "superposition": (300, 1),
    "phasors": (300, 1),
}
BATCH = 32


def _settings(key):
    return settings(
        max_examples=EXAMPLES[key][0],
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
        derandomize=True,  # the same inputs every run: a failure reproduces
    )


def test_the_property_tests_generate_at_least_ten_thousand_inputs():
    assert sum(examples * batch for examples, batch in EXAMPLES.values()) >= 10_000


# Any float, with the interesting ones (NaN, +-Inf, huge, tiny, zero) drawn often.
any_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e154, 1e62, -1e200, math.inf, -math.inf, math.nan]),
    st.floats(-1e3, 1e3),
)


def _log_uniform(low, high):
    return st.floats(math.log10(low), math.log10(high)).map(lambda e: 10.0**e)


def _vector(element, size=3):
    return st.lists(element, min_size=size, max_size=size)


# Plausible physical inputs, widely spread (log-uniform over many decades).
radius = _log_uniform(1e-4, 1.0)
conductivity = _log_uniform(1e3, 1e11)
frequency = _log_uniform(1e-2, 1e5)
dipole = st.one_of(st.just(0.0), _log_uniform(1e-6, MAX_DIPOLE_STRENGTH))
unit_axis = _vector(st.floats(-1.0, 1.0)).filter(lambda v: np.linalg.norm(v) > 1e-3)
direction_and_scale = st.tuples(unit_axis, _log_uniform(1.001, 1e4))  # |rho| / r


def _finite_or_named_error(function, *args, **kwargs):
    """The output if finite; None if ValueError (a named rejection); fails on anything else."""
    try:
        value = function(*args, **kwargs)
    except ValueError as error:
        assert str(error).split(":")[0], "the ValueError must name the argument"
        return None
    arrays = value if isinstance(value, tuple) else (value,)
    for array in arrays:
        assert np.all(np.isfinite(array)), f"{function.__name__} gave {array} for {args}"
    return value


def _finite_or_error_naming(names, function, *args, **kwargs):
    """The output if finite; None for a ValueError whose message starts with one of ``names``."""
    try:
        value = function(*args, **kwargs)
    except ValueError as error:
        assert str(error).split(":")[0].split("[")[0] in names, str(error)
        return None
    assert np.all(np.isfinite(value)), f"{function.__name__} gave {value} for {args}"
    return value


WRENCH_ARGUMENTS = {
    "rho",
    "omega_hat",
    "dipole_strength",
    "radius",
    "conductivity",
    "frequency_hz",
}


@pytest.mark.slow
@pytest.mark.parametrize(
    ("model", "key"),
    [(wrench_model, "wrench_model"), (physics_model, "physics_model"), (exact, "exact")],
    ids=["empirical", "physics", "exact"],
)
def test_sphere_wrench_is_finite_or_a_named_error_for_any_input(model, key):
    @_settings(key)
    @given(
        rho=_vector(any_float),
        omega=_vector(any_float),
        m=any_float,
        r=any_float,
        sigma=any_float,
        f=any_float,
    )
    def check(rho, omega, m, r, sigma, f):
        _finite_or_error_naming(
            WRENCH_ARGUMENTS, model.sphere_wrench, rho, omega, m, r, sigma, frequency_hz=f
        )

    check()


def _batch(element):
    return st.lists(element, min_size=BATCH, max_size=BATCH)


# The in-range model tests' inputs: a batch each of directions, axes, dipoles, radii,
# conductivities and frequencies, cut to the models' documented ranges by ``_in_range_inputs``.
_given_in_range_batches = given(
    directions=_batch(direction_and_scale),
    omegas=_batch(unit_axis),
    ms=_batch(dipole),
    rs=_batch(radius),
    sigmas=_batch(conductivity),
    fs=_batch(frequency),
)


def _in_range_inputs(directions, omegas, ms, rs, sigmas, fs):
    axes = np.array([a for a, _ in directions])
    ratios = np.array([ratio for _, ratio in directions])
    r = np.array(rs)
    rho = axes / np.linalg.norm(axes, axis=1, keepdims=True) * (ratios * r)[:, None]
    keep = np.linalg.norm(rho, axis=1) <= 1e3
    return (
        rho[keep],
        np.array(omegas)[keep],
        np.array(ms)[keep],
        r[keep],
        np.array(sigmas)[keep],
        np.array(fs)[keep],
    )


@pytest.mark.slow
@_settings("wrench_in_range")
@_given_in_range_batches
def test_the_empirical_model_in_range_is_finite_with_its_jacobians(
    directions, omegas, ms, rs, sigmas, fs
):
    rho, omega, m, r, sigma, f = _in_range_inputs(directions, omegas, ms, rs, sigmas, fs)
    wrench = wrench_model.sphere_wrench(rho, omega, m, r, sigma, frequency_hz=f)
    assert np.all(np.isfinite(wrench))
    _, control = wrench_model.sphere_wrench_control_jacobian(
        rho, *wrench_model.angles_from_omega_hat(omega), m, r, sigma, frequency_hz=f
    )
    _, parameters = wrench_model.sphere_wrench_parameter_jacobian(
        rho, omega, m, r, sigma, frequency_hz=f
    )
    assert np.all(np.isfinite(control)) and np.all(np.isfinite(parameters))


@pytest.mark.slow
@_settings("physics_in_range")
@_given_in_range_batches
def test_the_physics_model_in_range_is_finite(directions, omegas, ms, rs, sigmas, fs):
    rho, omega, m, r, sigma, f = _in_range_inputs(directions, omegas, ms, rs, sigmas, fs)
    wrench = physics_model.sphere_wrench(rho, omega, m, r, sigma, frequency_hz=f)
    assert np.all(np.isfinite(wrench))


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
@_settings("canonical")
@given(m=any_float, distance=any_float, r=any_float, sigma=any_float, f=any_float)
def test_canonical_magnitudes_are_finite_and_nonnegative_or_a_named_error(m, distance, r, sigma, f):
    for model in (wrench_model, physics_model):
        value = _finite_or_named_error(
            model.canonical_magnitudes, m, distance, r, sigma, frequency_hz=f
        )
        if value is not None:
            assert np.all(value >= 0.0)


SOURCES = tank_layout().positions


@pytest.mark.slow
@_settings("inverse")
@given(
    offset=_vector(st.one_of(st.floats(-0.08, 0.08), any_float)),
    desired=_vector(st.one_of(_log_uniform(1e-9, 1e-2).map(float), any_float), 6),
    weights=_vector(st.one_of(st.sampled_from([0.0, 1.0, 100.0]), any_float), 6),
    r=st.one_of(st.sampled_from([0.005, 0.02, 0.04]), any_float),
    max_dipole=st.one_of(st.sampled_from([1.0, 40.0]), any_float),
    acceleration=st.booleans(),
)
def test_the_inverse_solver_is_finite_within_its_dipole_limit_or_a_named_error(
    offset, desired, weights, r, max_dipole, acceleration
):
    position = np.asarray(offset, dtype=float) * [1.0, 1.0, 0.0]
    policy = "inverse_dynamics" if acceleration else "wrench"
    model = _call(inverse.InverseModel, SOURCES, weights, policy=policy, max_dipole=max_dipole)
    if model is None:
        return
    mass = np.full(6, 0.5) if acceleration else None
    result = _call(inverse.solve, model, position, desired, r, 5.8e7, mass)
    if result is None:
        return
    for name in ("dipole_strength", "psi", "xi", "omega_hat", "cost", "wrench", "target_cost"):
        assert np.all(np.isfinite(getattr(result, name))), name
    assert 0.0 <= result.dipole_strength <= max_dipole * (1 + 1e-12)
    assert 0 <= result.source_index < len(SOURCES)


def _call(function, *args, **kwargs):
    try:
        return function(*args, **kwargs)
    except ValueError as error:
        assert str(error).split(":")[0]
        return None


LIMITS = OmnimagnetLimits()
LAYOUT = tank_layout()


@pytest.mark.slow
@_settings("drive")
@given(command=_vector(any_float, 6), time=any_float, source=st.integers(-2, 5))
def test_the_driver_never_exceeds_a_limit_for_any_command(command, time, source):
    command = np.asarray(command)
    if source >= 0:
        command[0] = source  # often a real source, so the limits are exercised
        command[4] = 1.0
        if math.isfinite(time):
            command[5] = time
    dipoles, currents = omnimagnet.drive_outputs(command, time, LAYOUT, LIMITS, 0.5)
    assert np.all(np.isfinite(dipoles)) and np.all(np.isfinite(currents))
    dipoles = dipoles.reshape(-1, 5)
    assert np.count_nonzero(dipoles[:, 0]) <= 1
    for k, (m, *axis, _f) in enumerate(dipoles):
        if m > 0.0:
            cap = omnimagnet.max_dipole_strength(axis, LAYOUT.orientations[k], LIMITS)
            assert m <= cap * (1 + 1e-12) and m <= LIMITS.max_dipole
    per_source = currents.reshape(-1, 3)
    assert np.all(np.abs(per_source) <= LIMITS.max_coil_current * (1 + 1e-12))
    assert np.all(np.abs(per_source).sum(axis=1) <= LIMITS.max_supply_current * (1 + 1e-12))


@pytest.mark.slow
@_settings("sanitize")
@given(values=_vector(st.one_of(any_float, st.floats(0.0, 1e7)), 20))
def test_received_dipole_commands_are_clipped_to_the_rig(values):
    safe, unchanged = lcm_messages.sanitize_dipole_commands(values, LAYOUT, LIMITS)
    assert np.all(np.isfinite(safe))
    for k, (m, *axis, f) in enumerate(safe.reshape(-1, 5)):
        assert m >= 0.0
        if m > 0.0:
            cap = omnimagnet.max_dipole_strength(axis, LAYOUT.orientations[k], LIMITS, f)
            assert m <= cap * (1 + 1e-12) and m <= LIMITS.max_dipole
            assert np.linalg.norm(axis) == pytest.approx(1.0)
    if not np.all(np.isfinite(values)):
        assert not unchanged


def _image_message(draw):
    message = lcmt_image()
    message.width = draw(st.sampled_from([0, 1, 7, 64, -3, 1 << 20]))
    message.height = draw(st.sampled_from([0, 1, 5, 48, -1, 1 << 20]))
    message.row_stride = draw(st.sampled_from([0, 1, 64, 192, -5, 10**6]))
    message.pixel_format = draw(
        st.sampled_from(
            [
                lcmt_image.PIXEL_FORMAT_GRAY,
                lcmt_image.PIXEL_FORMAT_BGR,
                lcmt_image.PIXEL_FORMAT_RGBA,
                99,
            ]
        )
    )
    message.channel_type = draw(
        st.sampled_from([lcmt_image.CHANNEL_TYPE_UINT8, lcmt_image.CHANNEL_TYPE_FLOAT32])
    )
    message.compression_method = draw(st.sampled_from([0, 1, 2, 3, 77]))
    data = draw(st.binary(max_size=4096))
    if draw(st.booleans()) and message.compression_method == lcmt_image.COMPRESSION_METHOD_ZLIB:
        data = zlib.compress(data)
    message.data = data
    message.size = draw(st.sampled_from([len(data), 0, len(data) + 7]))
    return message


@pytest.mark.slow
@_settings("image")
@given(st.data())
def test_any_image_message_decodes_to_a_grey_frame_or_a_value_error(data):
    message = _image_message(data.draw)
    try:
        frame = lcm_messages.unpack_grey_image(message)
    except ValueError:
        return
    if frame is not None:
        assert frame.dtype == np.uint8 and frame.shape == (message.height, message.width)


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
@_settings("signal")
@given(values=st.lists(any_float, max_size=30), dim=st.integers(-3, 30))
def test_any_signal_message_unpacks_to_a_finite_vector_or_a_value_error(values, dim):
    message = lcmt_drake_signal()
    message.dim = dim
    message.val = values
    vector = _call(lcm_messages.unpack_signal, message, 20)
    if vector is not None:
        assert vector.shape == (20,) and np.all(np.isfinite(vector))


@pytest.mark.slow
@_settings("tracker")
@given(
    outliers=st.lists(st.tuples(st.integers(0, 59), _vector(any_float)), max_size=2),
    mode=st.sampled_from(["planar", "6dof"]),
)
def test_the_tracker_estimate_stays_finite_and_near_the_truth_with_outliers(outliers, mode):
    """60 samples of a body moving at 1 mm/s, up to two of them replaced by anything (1e6 m,
    NaN, Inf...): the estimate is finite and within 2 mm of the truth."""
    settings_ = tracking.TrackerSettings(
        mode=mode, window_duration=10.0, capacity=64, position_noise_std=2e-4
    )
    window = tracking.empty_window(64)
    rng = np.random.default_rng(1)
    wild = dict(outliers)
    for k in range(60):
        measurement = np.zeros(9)
        measurement[0], measurement[1] = 0.1 * k, 1.0
        measurement[2:5] = [0.01 + 1e-4 * k, -0.02, 0.0] + rng.normal(0.0, 2e-4, 3) * [1, 1, 0]
        measurement[5] = 1.0
        if k in wild:
            measurement[2:5] = wild[k]
        window, _ = tracking.append_measurement(window, measurement)
    estimate = tracking.estimate_state(window, 5.9, settings_)
    pose, velocity = estimate
    assert np.all(np.isfinite(pose)) and np.all(np.isfinite(velocity))
    truth = [0.01 + 1e-4 * 59, -0.02]
    assert np.linalg.norm(pose[:2] - truth) < 2e-3


@pytest.mark.slow
@_settings("limits")
@given(values=_vector(any_float, 8))
def test_omnimagnet_limits_are_positive_and_finite_or_rejected(values):
    names = [
        "max_dipole",
        "frequency_hz",
        "max_coil_current",
        "max_supply_current",
        "max_voltage",
        "dipole_per_current",
        "coil_resistance_ohm",
        "coil_inductance_h",
    ]
    try:
        limits = OmnimagnetLimits(**dict(zip(names, values, strict=True)))
    except ValueError as error:
        assert str(error).split(":")[0] in names
        return
    for name in names:
        value = getattr(limits, name)
        assert math.isfinite(value) and value > 0.0
    cap = omnimagnet.max_dipole_strength([0.0, 0.0, 1.0], np.eye(3), limits)
    assert math.isfinite(cap) and 0.0 <= cap <= limits.max_dipole


def test_the_issue_examples_are_named_errors():
    with pytest.raises(ValueError, match="max_dipole"):
        OmnimagnetLimits(max_dipole=math.nan)
    with pytest.raises(ValueError, match="dipole_strength"):
        wrench_model.sphere_wrench([0.1, 0, 0], [0, 0, 1], 1e154, 0.02, 5.8e7)
    with pytest.raises(ValueError, match="rho"):
        physics_model.sphere_wrench([1e62, 0, 0], [0, 0, 1], 40.0, 0.02, 5.8e7)
    with pytest.raises(ValueError, match="desired"):
        inverse.solve(
            inverse.InverseModel(SOURCES, np.ones(6)), np.zeros(3), np.full(6, 1e154), 0.02, 5.8e7
        )


def test_the_issue_examples_of_frames_and_tracker_outliers():
    from eddy_drake.sensing.vision import ArucoMarker, MarkerPoseEstimator, top_down_camera

    estimator = MarkerPoseEstimator(top_down_camera(0.5), ArucoMarker())
    with pytest.raises(ValueError, match="image: expected uint8"):
        estimator.estimate(np.zeros((480, 640), np.float32))
    assert estimator.estimate(np.zeros((480, 640, 3), np.uint8)) is None  # colour: converted
    settings_ = tracking.TrackerSettings(window_duration=5.0, capacity=64, position_noise_std=2e-4)
    window = tracking.empty_window(64)
    for k in range(40):
        measurement = np.array([0.1 * k, 1.0, 0.01, -0.02, 0.0, 1.0, 0.0, 0.0, 0.0])
        if k == 20:
            measurement[2] = 1e6  # one outlier of 1e6 m
        window, _ = tracking.append_measurement(window, measurement)
    pose, velocity = tracking.estimate_state(window, 3.9, settings_)
    np.testing.assert_allclose(pose[:2], [0.01, -0.02], atol=1e-9)
    np.testing.assert_allclose(velocity, 0.0, atol=1e-9)


# --- the exact sphere and the superposition models -----------------------------------------------


@_settings("axis_scale")
@given(axis=unit_axis, exponent=st.floats(-10.0, 300.0), model=st.sampled_from([0, 1, 2]))
def test_a_rotation_axis_of_any_size_gives_the_wrench_of_its_direction(axis, exponent, model):
    """omega_hat is a direction: scaled by 1e-10 ... 1e300 the wrench is the unit axis's (before,
    |axis|^2 overflowed from 1e154 on and the axis became zero: NaN, or a wrong finite wrench)."""
    function = [wrench_model, physics_model, exact][model].sphere_wrench
    direction = np.asarray(axis) / np.linalg.norm(axis)
    rho, arguments = [0.03, -0.04, 0.1], (30.0, 0.02, 5.8e7)
    scaled = function(rho, direction * 10.0**exponent, *arguments)
    np.testing.assert_allclose(scaled, function(rho, direction, *arguments), rtol=1e-12, atol=0)


@_settings("near_surface")
@given(gap=_log_uniform(1e-12, 1e-1), spin=st.booleans(), which=st.sampled_from([0, 1, 2]))
def test_a_source_at_the_sphere_surface_is_a_named_error_or_finite(gap, spin, which):
    """A source at rho = (1 + gap) r, gap down to 1e-12: finite, or a ValueError naming the
    position argument (before: a RuntimeError after a long series, or for a spinning sphere
    weights of (2L + 1)(L + 1) complex numbers, gigabytes)."""
    radius = 0.02
    source = np.array([[0.0, 0.0, radius * (1.0 + gap)]])
    omega = [0.0, 0.0, 3.0] if spin else None
    if which == 0:
        _finite_or_error_naming(
            {"rho"}, exact.sphere_wrench, source[0], [1, 0, 0], 1.0, radius, 5.8e7
        )
    elif which == 1:
        matrices = _finite_or_error_naming(
            {"source_positions"},
            exact.phasor_wrench_matrices,
            np.zeros(3),
            source,
            radius,
            5.8e7,
            angular_velocity=omega,
        )
        if matrices is not None:
            assert matrices.shape == (6, 3, 3)
    else:
        _finite_or_error_naming(
            {"points", "source_positions"},
            exact.induced_field,
            [[0.0, radius * 2.0, 0.0]],
            np.zeros(3),
            source,
            [[1.0, -1.0j, 0.0]],
            radius,
            5.8e7,
            angular_velocity=omega,
        )


@pytest.mark.slow
@_settings("superposition")
@given(
    position=_vector(st.one_of(st.floats(-0.08, 0.08), any_float)),
    phasor=_vector(any_float, 6),
    r=st.one_of(st.sampled_from([0.005, 0.02]), any_float),
    sigma=st.one_of(st.just(5.8e7), any_float),
    f=st.one_of(st.just(15.0), any_float),
    name=st.sampled_from(sorted(superposition.MODELS)),
)
def test_the_superposition_models_are_finite_or_a_named_error(position, phasor, r, sigma, f, name):
    names = {"source_positions", "radius", "conductivity", "frequency_hz", "sphere_position"}
    try:
        model = superposition.make_model(name, SOURCES, r, sigma, frequency_hz=f)
    except ValueError as error:
        assert str(error).split(":")[0] in names, str(error)
        return
    matrices = _finite_or_error_naming(names, model.wrench_matrices, position)
    if matrices is None:
        return
    np.testing.assert_allclose(matrices, np.conj(np.swapaxes(matrices, -1, -2)))  # Hermitian
    one_source = np.zeros(3 * len(SOURCES), dtype=complex)
    one_source[:3] = np.asarray(phasor[:3]) + 1j * np.asarray(phasor[3:])
    if np.all(np.isfinite(one_source)) and np.max(np.abs(one_source)) <= MAX_DIPOLE_STRENGTH:
        wrench = superposition.quadratic_wrench(matrices, one_source)
        assert np.all(np.isfinite(wrench))


PHASOR_ARGUMENTS = {
    "sphere_position",
    "source_positions",
    "dipole_phasors",
    "points",
    "radius",
    "conductivity",
    "frequency_hz",
    "angular_velocity",
}


@pytest.mark.slow
@_settings("phasors")
@given(
    centre=_vector(st.one_of(st.floats(-0.05, 0.05), any_float)),
    source=_vector(st.one_of(st.sampled_from([0.1, -0.2, 0.0]), any_float)),
    phasor=_vector(st.one_of(st.floats(-40.0, 40.0), any_float), 6),
    r=st.one_of(st.sampled_from([0.005, 0.02]), any_float),
    sigma=st.one_of(st.just(5.8e7), any_float),
    f=st.one_of(st.just(15.0), any_float),
    spin=st.one_of(st.none(), _vector(st.one_of(st.floats(-10.0, 10.0), any_float))),
    which=st.sampled_from([0, 1]),
)
def test_the_exact_phasor_entry_points_are_finite_or_a_named_error(
    centre, source, phasor, r, sigma, f, spin, which
):
    phasors = [np.asarray(phasor[:3]) + 1j * np.asarray(phasor[3:])]
    if which == 0:
        entry_point, leading = exact.sphere_wrench_from_phasors, ()
    else:  # the field at a point 5 cm above the centre
        entry_point = exact.induced_field
        leading = ([np.asarray(centre, dtype=float) + [0.0, 0.0, 0.05]],)
    _finite_or_error_naming(
        PHASOR_ARGUMENTS,
        entry_point,
        *leading,
        centre,
        [source],
        phasors,
        r,
        sigma,
        frequency_hz=f,
        angular_velocity=spin,
    )


def test_a_huge_axis_a_grazing_source_and_bad_phasors_are_right_or_named():
    """A rotation axis of size 1e300 gives the unit axis's wrench (it was NaN), and a radius that
    almost reaches the source is a ValueError naming rho at once (it was a RuntimeError after
    the whole series)."""
    unit = exact.sphere_wrench([0, 0, 0.1], [1.0, 0, 0], 1.0, 0.02, 5.8e7)
    huge = exact.sphere_wrench([0, 0, 0.1], [1e300, 0, 0], 1.0, 0.02, 5.8e7)
    assert np.all(np.isfinite(unit)) and np.any(unit != 0.0)
    np.testing.assert_allclose(huge, unit, rtol=1e-12)
    with pytest.raises(ValueError, match="rho: a source at rho / r = 1.0000000"):
        exact.sphere_wrench([0, 0, 0.02 * (1 + 1e-9)], [1.0, 0, 0], 1.0, 0.02, 5.8e7)
    sources, centre = [[0.0, 0.0, 0.1]], np.zeros(3)
    for phasors in ([[math.nan, 0.0, 0.0]], [[1e200, 0.0, 0.0]]):  # NaN out, or |M|^2 overflowing
        with pytest.raises(ValueError, match="dipole_phasors"):
            exact.induced_field([[0.0, 0.0, 0.05]], centre, sources, phasors, 0.02, 5.8e7)
        with pytest.raises(ValueError, match="dipole_phasors"):
            exact.sphere_wrench_from_phasors(centre, sources, phasors, 0.02, 5.8e7)
    with pytest.raises(ValueError, match="conductivity"):
        exact.phasor_wrench_matrices(centre, sources, 0.02, 1e300)
    with pytest.raises(ValueError, match="source_positions: a source at rho / r = 1.005"):
        exact.phasor_wrench_matrices(
            centre, [[0, 0, 0.0201]], 0.02, 5.8e7, angular_velocity=[0, 0, 1]
        )
