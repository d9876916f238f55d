"""The spinning sphere and the near field of ``eddy_drake.physics.exact`` against independent numbers.

Independent numbers: the closed-form torque on a sphere spinning in a static uniform field
(Landau-Lifshitz §59's screening function in elementary functions), the torque of a uniform
rotating field on a sphere at rest, the Joule loss summed from the applied potential's spherical
harmonic coefficients (projected here with scipy's Y_lm) against the work of the sources and the
mechanical power -tau . Omega, and rotation covariance.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import sph_harm_y

from eddy_drake.physics import exact

MU0 = 4e-7 * np.pi
RADIUS = 0.02
COPPER = 5.8e7
CENTRE = np.zeros(3)


def _chi1_closed_form(angular_frequency: float) -> complex:
    """chi_1 = (1 - 3 / z^2 + 3 cot(z) / z) / 2, z = (1 - j) a / delta (e^{+j w t})."""
    delta = np.sqrt(2.0 / (MU0 * COPPER * angular_frequency))
    z = (1.0 - 1.0j) * RADIUS / delta
    return 0.5 * (1.0 - 3.0 / z**2 + 3.0 / (np.tan(z) * z))


def _uniform_pair(field_direction, strength_t, distance):
    """Two equal dipoles at +-distance along field_direction: a uniform field at the centre up to
    (a / distance)^2 (the pair's potential is odd, so no degree-2 term)."""
    axis = np.asarray(field_direction, dtype=float) / np.linalg.norm(field_direction)
    moment = strength_t * 4.0 * np.pi * distance**3 / (4.0 * MU0)  # each gives B0 / 2 on axis
    return np.array([distance * axis, -distance * axis]), axis * moment


def _dipole_field(points, sources, moments):
    total = np.zeros(points.shape, dtype=complex)
    for s, m in zip(sources, moments, strict=True):
        d = points - s
        r = np.linalg.norm(d, axis=-1, keepdims=True)
        total += MU0 / (4 * np.pi) * (3 * d * (d @ m)[..., None] / r**5 - m / r**3)
    return total


@pytest.mark.parametrize("spin_rate", [3.0, 80.0, 900.0])
def test_static_uniform_field_torque_matches_closed_form(spin_rate):
    sources, moment = _uniform_pair([1.0, 0.2, 0.0], 0.01, 50 * RADIUS)
    moments = np.array([moment, moment], dtype=complex)
    axis = np.array([0.3, -0.4, 1.0]) / np.linalg.norm([0.3, -0.4, 1.0])
    spin = spin_rate * axis
    w = exact.sphere_wrench_from_phasors(
        CENTRE, sources, moments, RADIUS, COPPER, frequency_hz=0.0, angular_velocity=spin
    )
    field = _dipole_field(CENTRE[None], sources, moments.real)[0].real
    perpendicular = field - (field @ axis) * axis
    # The induced dipole is static in the world: the perpendicular field, seen turning at -Omega
    # in the body, induced with chi_1(Omega) (in phase) and -Im chi_1 along axis x B_perp (lag).
    chi = _chi1_closed_form(spin_rate)
    induced = -(4 * np.pi * RADIUS**3 / MU0) * (
        chi.real * perpendicular - chi.imag * np.cross(axis, perpendicular)
    )
    expected = np.cross(induced, field)
    np.testing.assert_allclose(w[3:], expected, rtol=1e-5, atol=1e-9 * np.abs(expected).max())
    # along the spin: the braking torque -(4 pi a^3 / mu0) |B_perp|^2 Im chi_1(Omega)
    braking = -(4 * np.pi * RADIUS**3 / MU0) * (perpendicular @ perpendicular) * chi.imag
    assert w[3:] @ axis == pytest.approx(braking, rel=1e-5)
    assert np.abs(w[:3]).max() < 1e-6 * np.abs(expected).max()  # no force in a uniform field


def test_static_field_on_spinning_sphere_equals_rotating_field_on_sphere_at_rest():
    spin_rate = 40.0
    sources, moment = _uniform_pair([1.0, 0.0, 0.0], 0.01, 50 * RADIUS)
    static = exact.sphere_wrench_from_phasors(
        CENTRE,
        sources,
        np.array([moment, moment], dtype=complex),
        RADIUS,
        COPPER,
        frequency_hz=0.0,
        angular_velocity=[0.0, 0.0, spin_rate],
    )
    # At rest: a field of the same strength turning about -z at the spin rate, from two dipoles
    # on the axis at +-d turning about -z (each gives -mu0 m / (4 pi d^3) at the centre).
    axial, _ = _uniform_pair([0.0, 0.0, 1.0], 0.01, 50 * RADIUS)
    turning = exact.rotating_phasor(2 * np.linalg.norm(moment), [0.0, 0.0, -1.0])
    at_rest = exact.sphere_wrench_from_phasors(
        CENTRE,
        axial,
        np.array([turning, turning]) * np.exp(1j * 0.3),
        RADIUS,
        COPPER,
        frequency_hz=spin_rate / (2 * np.pi),
    )
    np.testing.assert_allclose(static[3:], at_rest[3:], rtol=1e-5, atol=1e-12)
    assert static[5] < 0.0  # it brakes the spin


def _near_sources():
    sources = np.array([[0.03, 0.01, -0.01], [-0.02, 0.025, 0.015]])
    phasors = np.array(
        [
            exact.rotating_phasor(40.0, [0, 0, 1]),
            exact.rotating_phasor(30.0, [1, 1, 0]) * np.exp(0.7j),
        ]
    )
    return sources, phasors


def test_zero_spin_equals_the_sphere_at_rest():
    sources, phasors = _near_sources()
    at_rest = exact.sphere_wrench_from_phasors(CENTRE, sources, phasors, RADIUS, COPPER)
    for spin in ([0.0, 0.0, 0.0], [0.0, 1e-9, 0.0]):
        spinning = exact.sphere_wrench_from_phasors(
            CENTRE, sources, phasors, RADIUS, COPPER, angular_velocity=spin
        )
        np.testing.assert_allclose(spinning, at_rest, rtol=1e-9, atol=1e-10 * np.abs(at_rest).max())
    # and no field at rest in the body, no wrench: a static field on a sphere at rest
    static = exact.sphere_wrench_from_phasors(
        CENTRE, sources, phasors.real, RADIUS, COPPER, frequency_hz=0.0, angular_velocity=[0, 0, 0]
    )
    np.testing.assert_array_equal(static, np.zeros(6))


def _coefficients(sources, moments, max_degree, radius):
    """A_lm (orthonormal Y_lm about z) of psi = sum M . d / (4 pi |d|^3), B = -mu0 grad psi."""
    n_theta = max_degree + 8
    x, weights = np.polynomial.legendre.leggauss(n_theta)
    theta = np.arccos(x)
    phi = 2 * np.pi * np.arange(2 * n_theta + 2) / (2 * n_theta + 2)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    w = np.repeat(weights[:, None], phi.size, axis=1) * 2 * np.pi / phi.size
    points = radius * np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1)
    psi = np.zeros(t.shape, dtype=complex)
    for s, m in zip(sources, moments, strict=True):
        d = points - s
        psi += (d @ m) / (4 * np.pi * np.linalg.norm(d, axis=-1) ** 3)
    degrees = np.concatenate([np.full(2 * l + 1, l) for l in range(1, max_degree + 1)])
    orders = np.concatenate([np.arange(-l, l + 1) for l in range(1, max_degree + 1)])
    harmonics = sph_harm_y(degrees[:, None], orders[:, None], t.ravel()[None], p.ravel()[None])
    values = np.conj(harmonics) @ (w * psi).ravel() / radius ** degrees.astype(float)
    return dict(zip(zip(degrees.tolist(), orders.tolist(), strict=True), values, strict=True))


def _joule_loss(coefficients, frequency_hz, spin_rate):
    """sum_lm 1/2 |w'| mu0 (2l+1) a^(2l+1) |A_lm|^2 Im chi_l(|w'|), w' = w + m Omega (Poynting
    flux into a sphere at rest in its own frame); a static field pairs m with -m: twice that."""
    total = 0.0
    for (l, m), a_lm in coefficients.items():
        shifted = 2 * np.pi * frequency_hz + m * spin_rate
        if abs(shifted) < 1e-12:
            continue
        chi = exact.response_factors(l, RADIUS, COPPER, abs(shifted) / (2 * np.pi))[l]
        scale = 0.5 * abs(shifted) * MU0 * (2 * l + 1) * RADIUS ** (2 * l + 1)
        total += scale * abs(a_lm) ** 2 * chi.imag
    return 2.0 * total if frequency_hz == 0.0 else total


@pytest.mark.slow
@pytest.mark.parametrize("spin_rate", [5.0, 60.0, -200.0])
def test_energy_balance_joule_loss_is_source_work_plus_mechanical_power(spin_rate):
    sources, phasors = _near_sources()
    frequency_hz = 15.0
    spin = np.array([0.0, 0.0, spin_rate])
    w = exact.sphere_wrench_from_phasors(
        CENTRE, sources, phasors, RADIUS, COPPER, angular_velocity=spin
    )
    field = exact.induced_field(
        sources, CENTRE, sources, phasors, RADIUS, COPPER, angular_velocity=spin
    )
    # the drivers' power against the back-field: <m . dB_ind/dt> = 1/2 Re(j w M^* . B_ind)
    source_work = 0.5 * np.real(1j * 2 * np.pi * frequency_hz * np.sum(np.conj(phasors) * field))
    mechanical = -w[3:] @ spin
    joule = _joule_loss(_coefficients(sources, phasors, 24, 0.015), frequency_hz, spin_rate)
    assert source_work + mechanical == pytest.approx(joule, rel=1e-8)
    assert mechanical != pytest.approx(0.0, abs=1e-3 * joule)  # the spin term is really there


def test_energy_balance_static_field_all_loss_is_braking():
    sources, phasors = _near_sources()
    moments = phasors.real
    spin = np.array([0.0, 0.0, 30.0])
    w = exact.sphere_wrench_from_phasors(
        CENTRE, sources, moments, RADIUS, COPPER, frequency_hz=0.0, angular_velocity=spin
    )
    joule = _joule_loss(_coefficients(sources, moments, 24, 0.015), 0.0, 30.0)
    assert -w[3:] @ spin == pytest.approx(joule, rel=1e-8)


def test_co_rotating_uniform_field_induces_nothing():
    spin_rate = 2 * np.pi * 15.0
    sources, moment = _uniform_pair([0.0, 0.0, 1.0], 0.01, 50 * RADIUS)  # on the axis
    turning = exact.rotating_phasor(np.linalg.norm(moment), [0.0, 0.0, 1.0])
    phasors = np.array([turning, turning])
    at_rest = exact.sphere_wrench_from_phasors(CENTRE, sources, phasors, RADIUS, COPPER)
    synchronous = exact.sphere_wrench_from_phasors(
        CENTRE, sources, phasors, RADIUS, COPPER, angular_velocity=[0.0, 0.0, spin_rate]
    )
    assert np.abs(synchronous).max() < 1e-5 * np.abs(at_rest).max()


def test_spinning_wrench_is_rotation_covariant():
    sources, phasors = _near_sources()
    spin = np.array([3.0, -20.0, 7.0])
    angle, axis = 0.9, np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rotation = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    w = exact.sphere_wrench_from_phasors(
        CENTRE, sources, phasors, RADIUS, COPPER, angular_velocity=spin
    )
    turned = exact.sphere_wrench_from_phasors(
        CENTRE,
        sources @ rotation.T,
        phasors @ rotation.T,
        RADIUS,
        COPPER,
        angular_velocity=rotation @ spin,
    )
    np.testing.assert_allclose(turned[:3], rotation @ w[:3], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(turned[3:], rotation @ w[3:], rtol=1e-9, atol=1e-12)


def test_world_evaluator_matches_the_public_function():
    evaluator = exact.RotatingSourceEvaluator([0.02, 0.015], [5.8e7, 3.5e7])
    rho = np.array([[0.1, 0.02, 0.0], [0.05, -0.04, 0.03]])
    axis = np.array([0.0, 0.6, 0.8])
    spin = np.array([1.0, 2.0, -3.0])
    ours = evaluator.wrenches(rho, axis, 40.0, 15.0, spin)
    for n in range(2):
        reference = exact.sphere_wrench_from_phasors(
            CENTRE,
            -rho[n : n + 1],
            exact.rotating_phasor(40.0, axis)[None],
            evaluator.radii[n],
            evaluator.conductivities[n],
            angular_velocity=spin,
        )
        np.testing.assert_allclose(
            ours[n], reference, rtol=1e-8, atol=1e-9 * np.abs(reference).max()
        )
    np.testing.assert_allclose(
        evaluator.wrenches(rho, axis, 40.0, 15.0, np.zeros(3)),
        evaluator.wrenches(rho, axis, 40.0, 15.0),
        rtol=1e-12,
    )


# ---------------------------------------------------------------------------------------------
# Near field (the paper's §6: closer than 1.5 r)


def test_near_field_wrench_converges_with_order_and_is_finite():
    rho = np.array([1.05 * RADIUS, 0.0, 0.0])
    axis = np.array([0.0, 0.0, 1.0])
    best = exact.sphere_wrench(rho, axis, 40.0, RADIUS, COPPER, tolerance=1e-12)
    assert np.all(np.isfinite(best))
    far = exact.sphere_wrench(3.0 * rho, axis, 40.0, RADIUS, COPPER)
    assert np.abs(best[:3]).max() > 10 * np.abs(far[:3]).max()  # the near field is stronger
    errors = [
        np.abs(exact.sphere_wrench(rho, axis, 40.0, RADIUS, COPPER, degree=d) - best).max()
        for d in (10, 40, 160, 640)
    ]
    assert all(b < 0.5 * a for a, b in zip(errors, errors[1:], strict=False))
    assert errors[-1] < 1e-8 * np.abs(best).max()
    # the series converges like q^l, q = (r / rho)^2
    q = (RADIUS / 1.05 / RADIUS) ** 2
    assert errors[2] / errors[1] < 50 * q**120
    # the spinning sphere's series converges there as well
    spinning = [
        exact.sphere_wrench_from_phasors(
            CENTRE,
            -rho[None],
            exact.rotating_phasor(40.0, axis)[None],
            RADIUS,
            COPPER,
            angular_velocity=[0.0, 3.0, 0.0],
            degree=d,
        )
        for d in (60, 120, 240)
    ]
    assert np.all(np.isfinite(spinning))
    assert np.abs(spinning[2] - spinning[1]).max() < 0.1 * np.abs(spinning[1] - spinning[0]).max()


def test_world_evaluator_slow_spin_expansion_matches_the_turned_kernels():
    evaluator = exact.RotatingSourceEvaluator([0.02], [5.8e7])
    axis = np.array([0.0, 0.6, 0.8])
    for rho in (np.array([[0.1, 0.1, 0.08]]), np.array([[0.03, 0.0, 0.04]])):
        spin = np.array([0.2, -0.3, 1.0]) * 0.01  # L |Omega| / w < SLOW_SPIN: the expansion
        rest = evaluator.wrenches(rho, axis, 40.0, 15.0)[0]
        ours = evaluator.wrenches(rho, axis, 40.0, 15.0, spin)[0]
        reference = exact.sphere_wrench_from_phasors(
            CENTRE,
            -rho,
            exact.rotating_phasor(40.0, axis)[None],
            0.02,
            5.8e7,
            angular_velocity=spin,
            tolerance=1e-12,
        )
        effect = reference - rest
        assert np.abs(effect).max() > 1e-6 * np.abs(rest).max()
        np.testing.assert_allclose(ours - rest, effect, rtol=1e-5, atol=1e-5 * np.abs(effect).max())


def test_object_wrench_model_feeds_the_spin_only_when_asked():
    from eddy_drake.physics.objects import single_sphere
    from eddy_drake.physics.world import ObjectWrenchModel

    sphere = single_sphere("copper", 0.02)
    sources = np.array([[0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])
    commands = np.array([40.0, 0.0, 0.0, 1.0, 15.0, 0.0, 0.0, 0.0, 1.0, 15.0])
    spin = np.array([0.0, 2.0, 3.0])
    spinning = ObjectWrenchModel(sphere, sources, "exact", motion_induced=True)
    at_rest = ObjectWrenchModel(sphere, sources, "exact", motion_induced=False)
    w_spin = spinning.wrench(CENTRE, np.eye(3), commands, angular_velocity=spin)
    w_rest = at_rest.wrench(CENTRE, np.eye(3), commands, angular_velocity=spin)
    np.testing.assert_allclose(w_rest, at_rest.wrench(CENTRE, np.eye(3), commands), rtol=1e-14)
    reference = exact.sphere_wrench_from_phasors(
        CENTRE,
        sources[:1],
        exact.rotating_phasor(40.0, [0.0, 0.0, 1.0])[None],
        0.02,
        5.8e7,
        angular_velocity=spin,
    )
    np.testing.assert_allclose(w_spin, reference, rtol=1e-8, atol=1e-9 * np.abs(reference).max())
    assert np.abs(w_spin - w_rest).max() > 1e-3 * np.abs(w_rest).max()
    # the quasistatic truths have no spin response
    assert not ObjectWrenchModel(sphere, sources, "fea", motion_induced=True).motion_induced


def test_phasor_plant_feeds_the_body_spin_to_the_exact_spheres():
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform
    from pydrake.multibody.math import SpatialVelocity
    from pydrake.multibody.tree import BodyIndex

    from eddy_drake.common import layouts
    from eddy_drake.physics.objects import single_sphere
    from eddy_drake.physics.world import ObjectWrenchModel
    from eddy_drake.systems.phasor_wrench_plant import PhasorWrenchPlant

    sources, phasors = _near_sources()
    spin = np.array([1.0, -2.0, 4.0])
    position = np.array([0.004, -0.002, 0.001])
    model = ObjectWrenchModel(single_sphere("copper", 0.02), sources, "exact", motion_induced=True)
    plant = PhasorWrenchPlant(BodyIndex(1), model, frequency_hz=15.0)
    context = plant.CreateDefaultContext()
    plant.GetInputPort("body_poses").FixValue(
        context, AbstractValue.Make([RigidTransform(), RigidTransform(position)])
    )
    plant.GetInputPort("body_spatial_velocities").FixValue(
        context, AbstractValue.Make([SpatialVelocity(), SpatialVelocity(spin, np.zeros(3))])
    )
    plant.GetInputPort("dipole_phasors").FixValue(context, layouts.pack_phasors(phasors))
    (force,) = plant.GetOutputPort("spatial_forces").Eval(context)
    ours = np.concatenate([force.F_Bq_W.translational(), force.F_Bq_W.rotational()])
    expected = exact.sphere_wrench_from_phasors(
        position, sources, phasors, RADIUS, COPPER, angular_velocity=spin
    )
    np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
    at_rest = ObjectWrenchModel(single_sphere("copper", 0.02), sources, "exact")
    assert not PhasorWrenchPlant(BodyIndex(1), at_rest, frequency_hz=15.0).HasInputPort(
        "body_spatial_velocities"
    )


def test_detumble_fast_helpers_against_closed_forms():
    from analysis.beyond import detumble_fast

    times = np.linspace(0.0, 10.0, 41)
    decay = 3.0 * np.exp(-0.5 * times)
    assert detumble_fast.crossing_time(times, decay) == pytest.approx(np.log(10) / 0.5, rel=1e-12)
    ratios = detumble_fast.braking_torque_ratios([0.0, 2.0, 5.0])
    assert ratios["exact_spinning_over_at_rest"][0] == pytest.approx(1.0, rel=1e-8)
    # the field turning against the spin is seen at w + Omega: more braking (Im chi rises here)
    assert 1.0 < ratios["exact_spinning_over_at_rest"][1] < ratios["exact_spinning_over_at_rest"][2]
    assert ratios["perpendicular_field_braking_over_counter_rotating_at_rest"][2] > 0.0
