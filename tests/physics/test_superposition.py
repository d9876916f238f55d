"""Superposition core: the phasor wrench as a quadratic form, the phasor limits, the phasor driver.

Independent references:

* One rotating source: ``physics_model.sphere_wrench`` (itself checked against a brute-force
  time-domain average in test_physics_model.py).
* Several sources at once: a brute-force time-domain average written here: the fields of all
  sources summed at each sampled instant (point-dipole formula written here), the induced moment as
  the causal response [Re(alpha) B(t) + Im(alpha) B(t - T/4)] / mu0 (e^{-iwt} polarizability of
  Landau-Lifshitz), torque <M x B>, force <(M . grad) B> by central differences.
* Superposition is not additivity: the wrench of several sources is not the sum of their wrenches.
* Limits: peaks over the cycle by dense sampling of the time functions; one rotating source against
  ``omnimagnet.max_dipole_strength`` (the one-source driver's closed forms).
"""

import math

import numpy as np
import pytest

from eddy_drake.common import layouts
from eddy_drake.physics import physics_model
from eddy_drake.physics import superposition as sp
from eddy_drake.physics.sources import (
    OmnimagnetLimits,
    SourceLayout,
    equidistant_layout,
    tank_layout,
)
from eddy_drake.rig import omnimagnet, phasor_drive

MU0 = 4e-7 * math.pi
COPPER = 5.8e7
LIMITS = OmnimagnetLimits()


def dipole_field(moment, x):
    moment = np.asarray(moment, dtype=float)
    r = np.linalg.norm(x)
    return MU0 / (4 * math.pi) * (3 * np.dot(moment, x) * x / r**5 - moment / r**3)


def total_field(sources, phasors, point, phase):
    return sum(
        dipole_field(np.real(m * np.exp(1j * phase)), point - p)
        for p, m in zip(sources, phasors, strict=True)
    )


def brute_force_wrench(sources, phasors, sphere, alpha, samples=48, step=1e-6):
    force = np.zeros(3)
    torque = np.zeros(3)
    for phase in 2 * math.pi * np.arange(samples) / samples:
        b_now = total_field(sources, phasors, sphere, phase)
        # alpha is the e^{-iwt} polarizability; the lag of a quarter period is the lossy part.
        b_lag = total_field(sources, phasors, sphere, phase - math.pi / 2)
        moment = (alpha.real * b_now + alpha.imag * b_lag) / MU0
        torque += np.cross(moment, b_now)
        for k in range(3):
            dx = np.zeros(3)
            dx[k] = step
            b_plus = total_field(sources, phasors, sphere + dx, phase)
            b_minus = total_field(sources, phasors, sphere - dx, phase)
            force[k] += moment @ (b_plus - b_minus) / (2 * step)
    return np.r_[force, torque] / samples


def random_phasors(rng, count, scale=30.0):
    return scale * (rng.normal(size=(count, 3)) + 1j * rng.normal(size=(count, 3)))


# ---------------------------------------------------------------------------------------------
# The quadratic form.
# ---------------------------------------------------------------------------------------------


def test_matrices_are_hermitian_and_one_rotating_source_is_the_physics_model():
    rng = np.random.default_rng(1)
    sources = rng.normal(size=(4, 3)) * 0.2
    sphere = np.array([0.01, -0.02, 0.015])
    model = sp.DipoleOrderModel(sources, 0.02, COPPER)
    matrices = model.wrench_matrices(sphere)
    assert matrices.shape == (6, 12, 12)
    np.testing.assert_allclose(matrices, np.conj(np.swapaxes(matrices, 1, 2)), atol=0)
    for index in range(4):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        phasors = np.zeros((4, 3), complex)
        phasors[index] = sp.rotating_phasor(33.0, axis)
        got = sp.quadratic_wrench(matrices, sp.stack(phasors))
        want = physics_model.sphere_wrench(sphere - sources[index], axis, 33.0, 0.02, COPPER)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("seed", [0, 1])
def test_several_elliptical_sources_match_a_time_domain_average(seed):
    rng = np.random.default_rng(seed)
    sources = equidistant_layout(3, 0.12).positions
    sphere = rng.normal(size=3) * 0.01
    radius, frequency = 0.015, 15.0
    phasors = random_phasors(rng, 3)
    alpha = complex(physics_model.polarizability(radius, COPPER, frequency))
    want = brute_force_wrench(sources, phasors, sphere, alpha)
    model = sp.DipoleOrderModel(sources, radius, COPPER, frequency)
    got = sp.quadratic_wrench(model.wrench_matrices(sphere), sp.stack(phasors))
    np.testing.assert_allclose(got[:3], want[:3], rtol=1e-5, atol=1e-6 * np.abs(want[:3]).max())
    np.testing.assert_allclose(got[3:], want[3:], rtol=1e-9, atol=1e-9 * np.abs(want[3:]).max())
    # The cross terms matter: the wrench of all three is not the sum of each one's wrench.
    alone = sum(
        sp.quadratic_wrench(
            model.wrench_matrices(sphere),
            sp.stack(np.where(np.arange(3)[:, None] == i, phasors, 0)),
        )
        for i in range(3)
    )
    assert np.abs(alone - got).max() > 0.05 * np.abs(got).max()


def test_common_phase_shift_and_real_form():
    rng = np.random.default_rng(3)
    model = sp.DipoleOrderModel(tank_layout().positions, 0.02, COPPER)
    matrices = model.wrench_matrices([0.01, 0.02, 0.0])
    m = sp.stack(random_phasors(rng, 4))
    w = sp.quadratic_wrench(matrices, m)
    np.testing.assert_allclose(sp.quadratic_wrench(matrices, m * np.exp(0.7j)), w, rtol=1e-12)
    x = np.r_[m.real, m.imag]
    real = sp.real_form(matrices)
    np.testing.assert_allclose(np.einsum("a,kab,b->k", x, real, x), w, rtol=1e-10)


def test_model_validation_names_the_argument():
    with pytest.raises(ValueError, match="radius"):
        sp.DipoleOrderModel([[0, 0, 0.1]], -1.0, COPPER)
    with pytest.raises(ValueError, match="source_positions"):
        sp.DipoleOrderModel([[0, 0]], 0.02, COPPER)
    model = sp.DipoleOrderModel([[0, 0, 0.1]], 0.02, COPPER)
    with pytest.raises(ValueError, match="sphere_position"):
        model.wrench_matrices([0, 0, 0.09])
    with pytest.raises(ValueError, match="model"):
        sp.make_model("nope", [[0, 0, 0.1]], 0.02, COPPER)


# ---------------------------------------------------------------------------------------------
# Limits.
# ---------------------------------------------------------------------------------------------


def sampled_peaks(phasors, orientations, samples=20000):
    phases = np.exp(1j * 2 * math.pi * np.arange(samples) / samples)
    dipoles = np.real(phasors[:, None, :] * phases[None, :, None])  # (n, t, 3)
    currents = np.einsum("nji,ntj->nti", orientations, dipoles) / LIMITS.dipole_per_current
    return (
        np.abs(currents).max(axis=1),
        np.abs(currents).sum(axis=2).max(axis=1),
        np.linalg.norm(dipoles, axis=2).max(axis=1),
    )


def random_rotations(rng, count):
    q, _ = np.linalg.qr(rng.normal(size=(count, 3, 3)))
    return q * np.sign(np.linalg.det(q))[:, None, None]


def test_exact_peaks_match_dense_sampling():
    rng = np.random.default_rng(5)
    orientations = random_rotations(rng, 6)
    phasors = random_phasors(rng, 6)
    currents = phasor_drive.coil_current_phasors(phasors, orientations, LIMITS.dipole_per_current)
    coil, supply, dipole = sampled_peaks(phasors, orientations)
    np.testing.assert_allclose(phasor_drive.coil_peaks(currents), coil, rtol=1e-6)
    np.testing.assert_allclose(phasor_drive.supply_peaks(currents), supply, rtol=1e-6)
    np.testing.assert_allclose(phasor_drive.dipole_peaks(phasors), dipole, rtol=1e-6)


def test_rotating_phasor_limit_is_the_one_source_drivers_cap():
    rng = np.random.default_rng(6)
    orientations = random_rotations(rng, 20)
    axes = rng.normal(size=(20, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    for limits in (LIMITS, OmnimagnetLimits(max_dipole=80.0), OmnimagnetLimits(max_dipole=200.0)):
        cap = omnimagnet.max_dipole_strength(axes, orientations, limits)
        scale = phasor_drive.source_limit_scale(sp.rotating_phasor(1.0, axes), orientations, limits)
        np.testing.assert_allclose(scale, cap, rtol=1e-8)  # the driver keeps 1e-9 margin


def test_limited_phasors_keep_shape_and_every_limit():
    rng = np.random.default_rng(7)
    orientations = random_rotations(rng, 5)
    for limits in (LIMITS, OmnimagnetLimits(max_dipole=200.0)):
        phasors = random_phasors(rng, 5, scale=60.0)
        phasors[0] *= 1e-3  # this one is within the limits and stays as it is
        limited = phasor_drive.limit_phasors(phasors, orientations, limits)
        np.testing.assert_array_equal(limited[0], phasors[0])
        ratio = limited / phasors
        np.testing.assert_allclose(ratio.imag, 0, atol=1e-15)
        np.testing.assert_allclose(ratio.real, np.repeat(ratio.real[:, :1], 3, axis=1), rtol=1e-12)
        coil, supply, dipole = sampled_peaks(limited, orientations)
        amplitude = omnimagnet.coil_amplitude_limit(limits, limits.frequency_hz)
        assert np.all(coil <= amplitude * (1 + 1e-12))
        assert np.all(supply <= limits.max_supply_current * (1 + 1e-12))
        assert np.all(dipole <= limits.max_dipole * (1 + 1e-12))
        # Each scaled source reaches one of its limits (within the safety factor).
        reached = np.maximum.reduce(
            [
                coil.max(axis=1) / amplitude,
                supply / limits.max_supply_current,
                dipole / limits.max_dipole,
            ]
        )
        assert np.all(reached[1:] > 1 - 1e-6)
    assert phasor_drive.dipole_cap_is_binding(LIMITS)
    assert not phasor_drive.dipole_cap_is_binding(OmnimagnetLimits(max_dipole=200.0))
    assert phasor_drive.effective_dipole_cap(LIMITS) == LIMITS.max_dipole


def test_non_finite_source_is_zeroed():
    phasors = np.array([[1.0, np.nan, 0], [1.0, 2.0, 3.0j]])
    limited = phasor_drive.limit_phasors(phasors, np.stack([np.eye(3)] * 2), LIMITS)
    np.testing.assert_array_equal(limited[0], 0)
    np.testing.assert_array_equal(limited[1], phasors[1])


def test_rotating_command_round_trip_and_rejection():
    axis = np.array([0.3, -0.4, 0.5])
    phasors = np.zeros((3, 3), complex)
    phasors[1] = sp.rotating_phasor(25.0, axis)
    index, strength, got_axis = phasor_drive.as_rotating_command(phasors)
    assert index == 1 and abs(strength - 25.0) < 1e-12
    np.testing.assert_allclose(got_axis, axis / np.linalg.norm(axis), atol=1e-12)
    elliptical = phasors.copy()
    elliptical[1] = elliptical[1].real + 0.5j * elliptical[1].imag
    assert phasor_drive.as_rotating_command(elliptical) is None
    two = phasors.copy()
    two[0] = sp.rotating_phasor(5.0, [0, 0, 1])
    assert phasor_drive.as_rotating_command(two) is None


# ---------------------------------------------------------------------------------------------
# The phasor driver.
# ---------------------------------------------------------------------------------------------


def phasor_command(phasors, valid=1.0, stamp=0.0):
    return np.r_[layouts.pack_phasors(phasors), valid, stamp]


def test_rotating_phasor_drives_exactly_the_one_source_currents():
    rng = np.random.default_rng(8)
    layout = SourceLayout("rotated", equidistant_layout(4).positions, random_rotations(rng, 4))
    axis = np.array([0.2, 0.9, -0.3])
    axis /= np.linalg.norm(axis)
    psi, xi = math.acos(axis[2]), math.atan2(axis[1], axis[0])
    for strength in (12.0, 90.0):  # under and over the cap
        for time in (0.0, 0.013, 0.21):
            command = np.array([2, strength, psi, xi, 1.0, 0.0])
            _, want = omnimagnet.drive_outputs(command, time, layout, LIMITS, 0.5)
            phasors = np.zeros((4, 3), complex)
            phasors[2] = sp.rotating_phasor(strength, axis)
            _, got = phasor_drive.drive_phasor_outputs(
                phasor_command(phasors), time, layout, LIMITS, 0.5
            )
            np.testing.assert_allclose(got, want, atol=1e-9)


@pytest.mark.parametrize(
    "valid, stamp, poison",
    [(0.0, 0.0, False), (1.0, 0.6, False), (1.0, -0.6, False), (1.0, 0.0, True)],
)
def test_phasor_watchdog_and_invalid_give_zero(valid, stamp, poison):
    rng = np.random.default_rng(9)
    layout = tank_layout()
    command = phasor_command(random_phasors(rng, 4), valid, stamp)
    if poison:
        command[5] = np.inf
    phasors, currents = phasor_drive.drive_phasor_outputs(command, 0.0, layout, LIMITS, 0.5)
    np.testing.assert_array_equal(phasors, 0)
    np.testing.assert_array_equal(currents, 0)


def test_dipole_order_matches_the_exact_world_in_the_far_field():
    # The dipole-order model keeps only the sphere's induced dipole; the neglected multipoles are
    # smaller by (r / rho)^2, so the difference must fall ~4x per doubling of the distance.
    sources = np.array([[0.0, 0.0, -1.0], [0.8, 0.3, 0.1], [-0.5, 0.7, 0.4]])
    rng = np.random.default_rng(11)
    phasors = sp.stack(random_phasors(rng, 3))
    errors = []
    for scale in (0.2, 0.4):
        positions = sources * scale
        dipole = sp.DipoleOrderModel(positions, 0.01, COPPER).wrench_matrices(np.zeros(3))
        exact = sp.make_model("exact", positions, 0.01, COPPER).wrench_matrices(np.zeros(3))
        np.testing.assert_allclose(
            exact, np.conj(np.swapaxes(exact, 1, 2)), atol=1e-14 * np.abs(exact).max()
        )
        want = sp.quadratic_wrench(exact, phasors)
        errors.append(
            np.abs(sp.quadratic_wrench(dipole, phasors) - want).max() / np.abs(want).max()
        )
    assert errors[1] < 2e-3
    assert 2.5 < errors[0] / errors[1] < 6.0
