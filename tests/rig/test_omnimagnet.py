"""Omnimagnet driver core: rotation basis, currents by hand, every limit, adversarial inputs."""

import numpy as np
import pytest

from eddy_drake.common import layouts
from eddy_drake.common.rotations import quaternion_to_matrix
from eddy_drake.physics.phase_reference import PHASE_POLE, rotation_plane_basis
from eddy_drake.physics.sources import OmnimagnetLimits, SourceLayout, tank_layout
from eddy_drake.rig.omnimagnet import (
    coil_amplitude_limit,
    coil_current_amplitudes,
    coil_currents,
    coil_impedance,
    drive_outputs,
    limited_dipole_strength,
    max_dipole_strength,
    rotating_dipole,
    supply_current_peak,
)

ALPHA = 7.00


def random_unit_vectors(rng, count):
    vectors = rng.standard_normal((count, 3))
    return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)


def random_rotations(rng, count):
    quaternions = rng.standard_normal((count, 4))
    return quaternion_to_matrix(quaternions / np.linalg.norm(quaternions, axis=1, keepdims=True))


def rotation_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# --- the rotation basis -------------------------------------------------------------------------


def test_basis_is_orthonormal_and_right_handed_everywhere():
    rng = np.random.default_rng(1)
    axes = np.vstack(
        [
            random_unit_vectors(rng, 500),
            np.eye(3),
            -np.eye(3),
            [PHASE_POLE, -PHASE_POLE],  # the pole and the singular axis itself
            [-PHASE_POLE + 1e-8 * np.array([1.0, 0.0, 0.0])],
        ]
    )
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    u, v = rotation_plane_basis(axes)
    assert np.allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-12)
    assert np.allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    assert np.allclose(np.sum(u * axes, axis=1), 0.0, atol=1e-12)
    assert np.allclose(np.sum(u * v, axis=1), 0.0, atol=1e-12)
    assert np.allclose(np.cross(u, v), axes, atol=1e-12)


def great_circle(start, end, count):
    """Unit vectors along the shorter great circle from start to end (both unit)."""
    angle = np.arccos(np.clip(start @ end, -1.0, 1.0))
    weights = np.linspace(0.0, 1.0, count)[:, None]
    return (np.sin((1 - weights) * angle) * start + np.sin(weights * angle) * end) / np.sin(angle)


@pytest.mark.parametrize(
    "start, end",
    [
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        ([1.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
        ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0]),
        ([0.0, -1.0, 0.0], [-1.0, 0.0, 0.0]),
        ([1.0, 1.0, 1.0], [-1.0, -1.0, 1.0]),
    ],
)
def test_u_is_continuous_along_paths_through_the_commanded_axes(start, end):
    start = np.asarray(start) / np.linalg.norm(start)
    end = np.asarray(end) / np.linalg.norm(end)
    path = great_circle(start, end, 4001)
    assert np.min(np.linalg.norm(path + PHASE_POLE, axis=1)) > 0.2  # the paths avoid -a
    u, _ = rotation_plane_basis(path)
    step_u = np.linalg.norm(np.diff(u, axis=0), axis=1)
    step_axis = np.linalg.norm(np.diff(path, axis=0), axis=1)
    # Lipschitz along the path: no jump (a jump would be a step of ~1 against axis steps ~4e-4).
    assert np.max(step_u / step_axis) < 12.0


def test_u_is_the_reference_at_the_pole():
    u, v = rotation_plane_basis(PHASE_POLE)
    assert np.allclose(u, np.array([3.0, -2.0, 0.0]) / np.sqrt(13.0))
    assert np.allclose(v, np.cross(PHASE_POLE, u))


def test_dipole_rotates_right_handed_at_the_frequency():
    rng = np.random.default_rng(2)
    for axis in random_unit_vectors(rng, 20):
        times = np.array([0.01, 0.0101])
        m0, m1 = rotating_dipole(40.0, axis, 15.0, times)
        assert np.isclose(np.linalg.norm(m0), 40.0)
        assert np.isclose(m0 @ axis, 0.0, atol=1e-12)
        # m0 x m1 points along +axis (right-handed), angle 2 pi f dt.
        cross = np.cross(m0, m1)
        assert cross @ axis > 0.0
        angle = np.arctan2(np.linalg.norm(cross), m0 @ m1)
        assert np.isclose(angle, 2 * np.pi * 15.0 * 1e-4, rtol=1e-6)
        # One full period later the dipole is back.
        assert np.allclose(rotating_dipole(40.0, axis, 15.0, 0.01 + 1.0 / 15.0), m0, atol=1e-9)


# --- currents and caps by hand ------------------------------------------------------------------


def test_coil_currents_by_hand_for_a_rotated_magnet():
    # Magnet turned 90 deg about z: its x coil points along world y, its y coil along world -x.
    rotation = rotation_z(np.pi / 2)
    assert np.allclose(coil_currents([7.0, 0.0, 0.0], rotation, ALPHA), [0.0, -1.0, 0.0])
    assert np.allclose(coil_currents([0.0, 14.0, 0.0], rotation, ALPHA), [2.0, 0.0, 0.0])
    assert np.allclose(coil_currents([0.0, 0.0, -3.5], rotation, ALPHA), [0.0, 0.0, -0.5])


def test_axis_aligned_rotation_uses_two_coils_with_full_amplitude():
    # omega_hat = z, magnet aligned with the world: m(t) stays in the xy plane, the z coil is idle,
    # and the x and y coils carry sinusoids of amplitude m / alpha = 40 / 7 A, 90 deg apart.
    times = np.linspace(0.0, 1.0 / 15.0, 400)
    currents = coil_currents(rotating_dipole(40.0, [0.0, 0.0, 1.0], 15.0, times), np.eye(3), ALPHA)
    assert np.allclose(currents[:, 2], 0.0, atol=1e-12)
    assert np.allclose(np.hypot(currents[:, 0], currents[:, 1]), 40.0 / 7.0)
    amplitudes = coil_current_amplitudes(40.0, [0.0, 0.0, 1.0], np.eye(3), ALPHA)
    assert np.allclose(amplitudes, [40.0 / 7.0, 40.0 / 7.0, 0.0])
    # Supply: |cos| + |sin| peaks at sqrt(2).
    assert np.isclose(
        supply_current_peak(40.0, [0.0, 0.0, 1.0], np.eye(3), ALPHA), 40.0 / 7 * np.sqrt(2)
    )


def test_voltage_cap_by_hand():
    limits = OmnimagnetLimits(
        max_dipole=1000.0,
        max_coil_current=100.0,
        max_supply_current=1000.0,
        coil_resistance_ohm=3.0,
        coil_inductance_h=0.14,
    )
    # |Z| = sqrt(3^2 + (2 pi 15 0.14)^2) = sqrt(9 + 13.19469^2) = 13.53144 ohm; 80 V / |Z| = 5.91216 A.
    assert np.isclose(coil_impedance(limits, 15.0), 13.53144, rtol=1e-6)
    assert np.isclose(coil_amplitude_limit(limits, 15.0), 5.91216, rtol=1e-5)
    # About z with an aligned magnet the x and y coils carry m / alpha: m <= 7 * 5.91216 = 41.385.
    assert np.isclose(max_dipole_strength([0, 0, 1.0], np.eye(3), limits), 41.3851, rtol=1e-5)
    # At 5 Hz: |Z| = sqrt(9 + 4.39823^2) = 5.32406, 80 / 5.32406 = 15.0261 A -> m <= 105.18.
    assert np.isclose(
        max_dipole_strength([0, 0, 1.0], np.eye(3), limits, frequency_hz=5.0), 105.183, rtol=1e-4
    )
    # The cap falls with frequency (the induction's low-pass effect of §3.1).
    frequencies = np.array([1.0, 5.0, 15.0, 30.0, 60.0])
    caps = [max_dipole_strength([0, 0, 1.0], np.eye(3), limits, f) for f in frequencies]
    assert np.all(np.diff(caps) < 0)


def test_supply_and_coil_caps_by_hand():
    rotation = np.eye(3)
    # Supply only (5 A): about z the peak of |i_x| + |i_y| is sqrt(2) m / alpha -> m = 35 / sqrt(2).
    supply_limited = OmnimagnetLimits(
        max_dipole=1000.0, max_coil_current=100.0, max_supply_current=5.0, max_voltage=1e6
    )
    assert np.isclose(max_dipole_strength([0, 0, 1.0], rotation, supply_limited), 35.0 / np.sqrt(2))
    # Coil only (3 A): about z both active coils carry m / alpha -> m = 21.
    coil_limited = OmnimagnetLimits(
        max_dipole=1000.0, max_coil_current=3.0, max_supply_current=1e6, max_voltage=1e6
    )
    assert np.isclose(max_dipole_strength([0, 0, 1.0], rotation, coil_limited), 21.0)
    # m_max binds with the defaults (40 A m^2 is below every hardware cap at 15 Hz).
    assert max_dipole_strength([0.0, 0.6, 0.8], rotation, OmnimagnetLimits()) == 40.0


def test_supply_peak_closed_form_matches_dense_sampling():
    rng = np.random.default_rng(3)
    axes = random_unit_vectors(rng, 50)
    rotations = random_rotations(rng, 50)
    closed_form = supply_current_peak(10.0, axes, rotations, ALPHA)
    phases = np.linspace(0.0, 2.0 * np.pi, 20001)
    for axis, rotation, expected in zip(axes, rotations, closed_form, strict=True):
        u, v = rotation_plane_basis(axis)
        dipoles = 10.0 * (np.cos(phases)[:, None] * u + np.sin(phases)[:, None] * v)
        sampled = np.max(np.sum(np.abs(dipoles @ rotation), axis=1)) / ALPHA
        assert sampled <= expected + 1e-12
        assert np.isclose(sampled, expected, rtol=1e-6)


# --- never over a limit -------------------------------------------------------------------------

TIGHT = OmnimagnetLimits(
    max_dipole=60.0,
    frequency_hz=15.0,
    max_coil_current=5.0,
    max_supply_current=7.0,
    max_voltage=60.0,
    coil_resistance_ohm=3.0,
    coil_inductance_h=0.14,
)


def peak_currents_over_a_period(dipole_commands, layout, limits, start_time):
    """Dense check of the instantaneous currents over one full rotation, per source."""
    times = start_time + np.linspace(0.0, 1.0 / limits.frequency_hz, 721)
    blocks = dipole_commands.reshape(layout.count, layouts.DIPOLE_COMMAND_WIDTH)
    peaks = []
    for block, rotation in zip(blocks, layout.orientations, strict=True):
        if block[0] == 0.0:
            peaks.append((0.0, 0.0, 0.0))
            continue
        currents = coil_currents(
            rotating_dipole(block[0], block[1:4], block[4], times),
            rotation,
            limits.dipole_per_current,
        )
        amplitude = np.max(np.abs(currents), axis=0)
        peaks.append(
            (np.max(amplitude), np.max(np.sum(np.abs(currents), axis=1)), np.max(amplitude))
        )
    return np.array(peaks)


def test_random_and_adversarial_commands_never_exceed_a_limit():
    rng = np.random.default_rng(4)
    layout = SourceLayout("rotated", rng.uniform(-0.2, 0.2, (3, 3)), random_rotations(rng, 3))
    impedance = coil_impedance(TIGHT, TIGHT.frequency_hz)
    special = [np.nan, np.inf, -np.inf, -5.0, 0.0, 1e300, 1e-300, 60.0, 1e6]
    for trial in range(400):
        strength = special[trial % len(special)] if trial < 90 else rng.uniform(0.0, 500.0)
        psi = rng.uniform(-4.0, 7.0) if trial % 7 else np.nan
        xi = rng.uniform(-10.0, 10.0)
        time = rng.uniform(0.0, 100.0)
        command = np.array([trial % 3, strength, psi, xi, 1.0, time - 0.01])
        dipoles, currents = drive_outputs(command, time, layout, TIGHT, 0.5)
        assert np.all(np.isfinite(dipoles)) and np.all(np.isfinite(currents))
        per_source = currents.reshape(3, 3)
        assert np.all(np.abs(per_source) <= TIGHT.max_coil_current)
        assert np.all(np.sum(np.abs(per_source), axis=1) <= TIGHT.max_supply_current)
        assert np.all(dipoles.reshape(3, 5)[:, 0] <= TIGHT.max_dipole)
        assert np.all(dipoles.reshape(3, 5)[:, 0] >= 0.0)
        peaks = peak_currents_over_a_period(dipoles, layout, TIGHT, time)
        assert np.all(peaks[:, 0] <= TIGHT.max_coil_current * (1 + 1e-9))
        assert np.all(peaks[:, 1] <= TIGHT.max_supply_current * (1 + 1e-9))
        assert np.all(peaks[:, 2] * impedance <= TIGHT.max_voltage * (1 + 1e-9))
        if not np.isfinite(strength) or strength <= 0.0 or not np.isfinite(psi):
            assert not np.any(dipoles) and not np.any(currents)


def test_every_limit_is_reached_by_some_huge_command():
    # With a huge request the cap is tight: some limit is met with equality (up to 1e-8).
    rng = np.random.default_rng(5)
    impedance = coil_impedance(TIGHT, TIGHT.frequency_hz)
    binding = set()
    for axis, rotation in zip(
        random_unit_vectors(rng, 200), random_rotations(rng, 200), strict=True
    ):
        strength = limited_dipole_strength(1e9, axis, rotation, TIGHT)
        amplitudes = coil_current_amplitudes(strength, axis, rotation, ALPHA)
        ratios = {
            "coil": np.max(amplitudes) / TIGHT.max_coil_current,
            "voltage": np.max(amplitudes) * impedance / TIGHT.max_voltage,
            "supply": supply_current_peak(strength, axis, rotation, ALPHA)
            / TIGHT.max_supply_current,
            "m_max": strength / TIGHT.max_dipole,
        }
        assert max(ratios.values()) <= 1.0 + 1e-12
        assert max(ratios.values()) > 1.0 - 1e-8
        binding.add(max(ratios, key=ratios.get))
    assert {"voltage", "supply"} <= binding


def test_bad_axis_or_strength_gives_zero():
    for axis in ([0.0, 0.0, 0.0], [np.nan, 0.0, 1.0], [np.inf, 0.0, 0.0]):
        assert limited_dipole_strength(10.0, axis, np.eye(3), TIGHT) == 0.0
    for strength in (np.nan, np.inf, -1.0, 0.0):
        assert limited_dipole_strength(strength, [0, 0, 1.0], np.eye(3), TIGHT) == 0.0
    assert limited_dipole_strength(12.0, [0, 0, 2.0], np.eye(3), TIGHT) == 12.0


# --- the drive outputs and the watchdog ---------------------------------------------------------


def test_only_the_commanded_source_is_driven():
    layout = tank_layout()
    limits = OmnimagnetLimits()
    command = np.array([2.0, 30.0, np.pi / 2, 0.0, 1.0, 10.0])  # axis +x (Eq. 8)
    dipoles, currents = drive_outputs(command, 10.05, layout, limits, 0.5)
    blocks = dipoles.reshape(4, 5)
    assert np.allclose(blocks[2], [30.0, 1.0, 0.0, 0.0, 15.0], atol=1e-12)
    assert not np.any(np.delete(blocks, 2, axis=0))
    per_source = currents.reshape(4, 3)
    assert not np.any(np.delete(per_source, 2, axis=0))
    # About +x with an aligned magnet: the x coil is idle, |(i_y, i_z)| = 30 / 7.
    assert np.isclose(per_source[2, 0], 0.0, atol=1e-12)
    assert np.isclose(np.linalg.norm(per_source[2]), 30.0 / 7.0)
    expected = rotating_dipole(30.0, [1.0, 0.0, 0.0], 15.0, 10.05) / 7.0
    assert np.allclose(per_source[2], expected)


@pytest.mark.parametrize(
    "command, time",
    [
        ([1, 30.0, 0.5, 0.5, 0.0, 1.0], 1.1),  # invalid flag
        ([1, 30.0, 0.5, 0.5, 1.0, 1.0], 1.6),  # stale: 0.6 s old, timeout 0.5 s
        ([1, 30.0, 0.5, 0.5, 1.0, 2.0], 1.0),  # stamped 1 s in the future
        ([4, 30.0, 0.5, 0.5, 1.0, 1.0], 1.1),  # no source 4 in a 4-source layout
        ([-1, 30.0, 0.5, 0.5, 1.0, 1.0], 1.1),
        ([1.4, 30.0, 0.5, 0.5, 1.0, 1.0], 1.1),  # not an index
        ([np.nan, 30.0, 0.5, 0.5, 1.0, 1.0], 1.1),
        ([1, 30.0, 0.5, 0.5, 1.0, np.nan], 1.1),
        ([1, 30.0, 0.5, 0.5, np.inf, 1.0], 1.1),
    ],
)
def test_watchdog_and_invalid_commands_give_zero(command, time):
    dipoles, currents = drive_outputs(
        np.array(command), time, tank_layout(), OmnimagnetLimits(), 0.5
    )
    assert dipoles.shape == (20,) and currents.shape == (12,)
    assert not np.any(dipoles) and not np.any(currents)


def test_fresh_command_at_the_timeout_edge_is_accepted():
    command = np.array([0, 30.0, 0.5, 0.5, 1.0, 1.0])
    dipoles, _ = drive_outputs(command, 1.5, tank_layout(), OmnimagnetLimits(), 0.5)
    assert dipoles[0] == 30.0
