"""The exact sphere (eddy_drake.physics.exact) against independent numbers.

Independent of the module's own formulas: the Landau-Lifshitz polarizability (physics_model) at
degree 1 and in the far field; the response factors re-derived by matching the interior Helmholtz
solution (scipy's spherical Bessel functions) to the exterior potential; the Maxwell stress
integrated over a sphere around the conductor with the sources' exact point-dipole field; finite
differences of the induced field; the Joule loss integrated over the interior solution against the
work the rotating field does (omega . torque about the source); symmetry.
"""

import numpy as np
import pytest
from scipy.special import sph_harm_y, spherical_jn

from eddy_drake.physics import exact, physics_model
from eddy_drake.physics.sphere_dipole import MU0, perpendicular_basis

RADIUS = 0.02
COPPER = 5.8e7
ALUMINIUM = 2.5e7
RNG = np.random.default_rng(7)


def _random_unit(count=None):
    v = RNG.normal(size=(3,) if count is None else (count, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _source_field(points, sources, phasors):
    """Phasor B of point dipoles (linear in the moment, so real and imaginary parts separately)."""
    total = np.zeros(points.shape, dtype=complex)
    for x, moment in zip(sources, phasors, strict=True):
        real, _ = physics_model.dipole_field_and_gradient(moment.real, points - x)
        imag, _ = physics_model.dipole_field_and_gradient(moment.imag, points - x)
        total += real + 1j * imag
    return total


def _sphere_quadrature(n_theta, n_phi):
    cos_t, weights = np.polynomial.legendre.leggauss(n_theta)
    phi = np.arange(n_phi) * 2.0 * np.pi / n_phi
    ct, ph = np.meshgrid(cos_t, phi, indexing="ij")
    st = np.sqrt(1.0 - ct**2)
    normals = np.stack([st * np.cos(ph), st * np.sin(ph), ct], axis=-1).reshape(-1, 3)
    w = (weights[:, None] * np.full(n_phi, 2.0 * np.pi / n_phi)[None, :]).reshape(-1)
    return normals, w, np.arccos(ct).reshape(-1), ph.reshape(-1)


def _maxwell_stress_wrench(centre, sources, phasors, conductivity, surface_radius, n=100):
    """Time-averaged wrench from <T> n = Re[B (B* . n) - |B|^2 n / 2] / (2 mu0) on |x - c| = b."""
    normals, weights, _, _ = _sphere_quadrature(n, 2 * n)
    points = centre + surface_radius * normals
    field = _source_field(points, sources, phasors) + exact.induced_field(
        points, centre, sources, phasors, RADIUS, conductivity, tolerance=1e-13
    )
    b_dot_n = np.einsum("pi,pi->p", np.conj(field), normals)
    b_squared = np.einsum("pi,pi->p", field, np.conj(field))
    traction = (field * b_dot_n[:, None] - 0.5 * b_squared[:, None] * normals).real / (2 * MU0)
    area = weights * surface_radius**2
    force = (area[:, None] * traction).sum(axis=0)
    torque = (area[:, None] * np.cross(surface_radius * normals, traction)).sum(axis=0)
    return np.concatenate([force, torque])


# ---------------------------------------------------------------------------------------------
# Response factors.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("frequency_hz", [1e-3, 1.0, 15.0, 300.0, 1e5])
def test_degree_one_response_is_the_landau_lifshitz_polarizability(frequency_hz):
    chi = exact.response_factors(1, RADIUS, COPPER, frequency_hz)
    alpha = physics_model.polarizability(RADIUS, COPPER, frequency_hz)  # e^{-i w t}
    # induced moment alpha H = -4 pi a^3 chi_1 H, conjugated between the two time conventions
    np.testing.assert_allclose(chi[1], np.conj(-alpha / (4 * np.pi * RADIUS**3)), rtol=1e-10)


def test_response_factors_limits():
    degrees = np.arange(1, 9)
    perfect = exact.response_factors(8, RADIUS, COPPER, 1e12)[1:]
    np.testing.assert_allclose(perfect.real, degrees / (degrees + 1.0), rtol=1e-4)
    low = exact.response_factors(8, RADIUS, COPPER, 1e-4)[1:]
    omega = 2 * np.pi * 1e-4
    expected = (
        1j
        * degrees
        / (degrees + 1.0)
        * MU0
        * COPPER
        * omega
        * RADIUS**2
        / ((2 * degrees + 1) * (2 * degrees + 3))
    )
    np.testing.assert_allclose(low, expected, rtol=1e-5)
    assert np.all(exact.response_factors(8, RADIUS, COPPER, 15.0)[1:].imag > 0)  # loss


@pytest.mark.parametrize("frequency_hz", [0.5, 15.0, 200.0, 5000.0])
def test_response_factors_match_the_interior_solution(frequency_hz):
    """Continuity of B_r and B_tangential at r = a between curl curl (r j_l(kr) Y) and psi."""
    chi = exact.response_factors(10, RADIUS, COPPER, frequency_hz)
    ka = complex(exact.wavenumber_radius(RADIUS, COPPER, frequency_hz))
    for l in range(1, 11):
        j = spherical_jn(l, ka)
        dj = spherical_jn(l, ka, derivative=True)
        # unknowns c = C / (mu0 A a^l) and chi:  l(l+1) j c - (l+1) chi = -l ;  (j + ka j') c + chi = -1
        matrix = np.array([[l * (l + 1) * j, -(l + 1)], [j + ka * dj, 1.0]])
        _, chi_matched = np.linalg.solve(matrix, np.array([-l, -1.0], dtype=complex))
        np.testing.assert_allclose(chi[l], chi_matched, rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# Against the dipole-order model.
# ---------------------------------------------------------------------------------------------


def test_degree_one_is_physics_model_with_broadcasting():
    rho = _random_unit(20) * RNG.uniform(1.2, 8.0, size=(20, 1)) * RADIUS
    axis = _random_unit(20)
    strength = RNG.uniform(0.0, 40.0, size=20)
    conductivity = RNG.uniform(2e6, 6e7, size=20)
    ours = exact.sphere_wrench(rho, axis, strength, RADIUS, conductivity, degree=1)
    theirs = physics_model.sphere_wrench(rho, axis, strength, RADIUS, conductivity)
    scale = np.abs(theirs).max(axis=-1, keepdims=True)
    np.testing.assert_allclose(ours / scale, theirs / scale, atol=1e-12)
    # shapes broadcast as in wrench_model: one axis for many positions, a scalar strength
    grid = exact.sphere_wrench(rho.reshape(4, 5, 3), [0, 0, 1], 40.0, RADIUS, COPPER)
    assert grid.shape == (4, 5, 6)
    np.testing.assert_allclose(
        grid.reshape(20, 6), exact.sphere_wrench(rho, [0, 0, 1], 40.0, RADIUS, COPPER), rtol=1e-13
    )


def test_far_field_meets_physics_model_at_the_rate_of_the_next_multipole():
    axis = np.array([0.3, -0.2, 1.0])
    direction = _random_unit()
    errors = []
    for ratio in (10.0, 20.0, 40.0):
        rho = direction * ratio * RADIUS
        ours = exact.sphere_wrench(rho, axis, 40.0, RADIUS, COPPER)
        theirs = physics_model.sphere_wrench(rho, axis, 40.0, RADIUS, COPPER)
        errors.append(np.abs(ours - theirs).max() / np.abs(theirs).max())
    assert errors[-1] < 2e-3
    # the neglected degree-2 terms are smaller by (r / rho)^2: halving r/rho quarters the error
    assert 3.0 < errors[0] / errors[1] < 5.0 and 3.0 < errors[1] / errors[2] < 5.0


# ---------------------------------------------------------------------------------------------
# The wrench against the Maxwell stress, finite differences and energy.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("ratio", [5.0, 2.0, 1.4])
def test_wrench_equals_maxwell_stress_on_a_surrounding_sphere(ratio):
    centre = np.array([0.01, -0.02, 0.03])
    rho = _random_unit() * ratio * RADIUS
    axis = _random_unit()
    phasor = exact.rotating_phasor(40.0, axis)[None]
    ours = exact.sphere_wrench(rho, axis, 40.0, RADIUS, COPPER)
    stress = _maxwell_stress_wrench(
        centre, (centre - rho)[None], phasor, COPPER, 0.5 * (1.0 + ratio) * RADIUS, n=130
    )
    np.testing.assert_allclose(ours, stress, atol=2e-6 * np.abs(ours).max())


def test_several_sources_equal_maxwell_stress():
    centre = np.array([0.0, 0.01, 0.0])
    sources = centre + np.array([[0.1, 0.0, 0.0], [0.0, 0.07, 0.05], [-0.03, -0.04, 0.0]])
    phasors = np.stack(
        [
            exact.rotating_phasor(40.0, [0, 0, 1]),
            exact.rotating_phasor(30.0, [1, 1, 0]) * np.exp(0.7j),
            np.array([5.0, -3.0j, 2.0 + 1.0j]),  # an arbitrary elliptical phasor
        ]
    )
    ours = exact.sphere_wrench_from_phasors(centre, sources, phasors, RADIUS, ALUMINIUM)
    stress = _maxwell_stress_wrench(centre, sources, phasors, ALUMINIUM, 0.035, n=90)
    np.testing.assert_allclose(ours, stress, atol=1e-8 * np.abs(ours).max())


def test_force_on_the_sources_by_finite_differences_of_the_induced_field():
    """f = -sum_j <grad(m_j . B_ind)(x_j)> (Newton's third law), gradient by central differences."""
    centre = np.zeros(3)
    sources = np.array([[0.05, 0.01, -0.02], [-0.01, 0.06, 0.03]])
    phasors = np.stack(
        [exact.rotating_phasor(40.0, [0, 1, 1]), exact.rotating_phasor(20.0, [1, 0, 0])]
    )
    step = 1e-6
    force = np.zeros(3)
    torque = np.zeros(3)
    for x, moment in zip(sources, phasors, strict=True):

        def energy(point, moment=moment):
            field = exact.induced_field(point[None], centre, sources, phasors, RADIUS, COPPER)[0]
            return 0.5 * np.real(np.conj(moment) @ field)

        grad = np.array(
            [(energy(x + step * e) - energy(x - step * e)) / (2 * step) for e in np.eye(3)]
        )
        field = exact.induced_field(x[None], centre, sources, phasors, RADIUS, COPPER)[0]
        force -= grad
        torque -= np.cross(x, grad) + 0.5 * np.real(np.cross(np.conj(moment), field))
    ours = exact.sphere_wrench_from_phasors(centre, sources, phasors, RADIUS, COPPER)
    np.testing.assert_allclose(
        ours, np.concatenate([force, torque]), atol=1e-6 * np.abs(ours).max()
    )


def _joule_loss_from_the_interior(rho, axis, strength, conductivity, frequency_hz, degree=14):
    """(sigma/2) int |E|^2 dV of the interior solution, the source expanded numerically on r = a."""
    normals, weights, theta, phi = _sphere_quadrature(48, 96)
    points = RADIUS * normals
    source = -rho
    moment = exact.rotating_phasor(strength, axis)
    offset = points - source
    potential = offset @ moment / (4 * np.pi * np.linalg.norm(offset, axis=-1) ** 3)
    ka = complex(exact.wavenumber_radius(RADIUS, conductivity, frequency_hz))
    k = ka / RADIUS
    omega = 2 * np.pi * frequency_hz
    radial_nodes, radial_weights = np.polynomial.legendre.leggauss(60)
    radii = 0.5 * RADIUS * (radial_nodes + 1.0)
    loss = 0.0
    for l in range(1, degree + 1):
        j = spherical_jn(l, ka)
        dj = spherical_jn(l, ka, derivative=True)
        matrix = np.array([[l * (l + 1) * j, -(l + 1)], [j + ka * dj, 1.0]])
        c_unit, _ = np.linalg.solve(matrix, np.array([-l, -1.0], dtype=complex))
        radial = (
            0.5
            * RADIUS
            * np.sum(radial_weights * np.abs(spherical_jn(l, k * radii)) ** 2 * radii**2)
        )
        for m in range(-l, l + 1):
            harmonic = sph_harm_y(l, m, theta, phi)
            a_al = np.sum(weights * potential * np.conj(harmonic))  # A_lm a^l
            c = c_unit * MU0 * a_al  # C = c (mu0 A a^l)
            loss += 0.5 * conductivity * omega**2 * abs(c) ** 2 * l * (l + 1) * radial
    return loss


@pytest.mark.parametrize(
    ("ratio", "conductivity", "frequency_hz"), [(3.0, COPPER, 15.0), (2.5, ALUMINIUM, 60.0)]
)
def test_energy_balance_joule_loss_equals_the_work_of_the_rotating_field(
    ratio, conductivity, frequency_hz
):
    """omega omega_hat . (tau + rho x f) (the torque about the source) = the Joule loss."""
    rho = _random_unit() * ratio * RADIUS
    axis = _random_unit()
    w = exact.sphere_wrench(rho, axis, 40.0, RADIUS, conductivity, frequency_hz=frequency_hz)
    work = 2 * np.pi * frequency_hz * axis @ (w[3:] + np.cross(rho, w[:3]))
    loss = _joule_loss_from_the_interior(rho, axis, 40.0, conductivity, frequency_hz)
    np.testing.assert_allclose(work, loss, rtol=1e-6)


# ---------------------------------------------------------------------------------------------
# Symmetry, near field, convergence.
# ---------------------------------------------------------------------------------------------


def test_on_axis_rotation_gives_no_lateral_force_and_an_axial_torque():
    axis = _random_unit()
    for ratio in (1.3, 3.0):
        for sign in (1.0, -1.0):
            rho = sign * axis * ratio * RADIUS
            w = exact.sphere_wrench(rho, axis, 40.0, RADIUS, COPPER)
            scale = np.abs(w).max()
            np.testing.assert_allclose(np.cross(w[:3], axis), 0.0, atol=1e-12 * scale)
            np.testing.assert_allclose(np.cross(w[3:], axis), 0.0, atol=1e-12 * scale)
            assert w[:3] @ rho > 0.0  # repelled
            assert w[3:] @ axis > 0.0  # dragged along with the field


def test_equatorial_wrench_structure_and_mirror_symmetry():
    rho_hat = _random_unit()
    e1, e2 = perpendicular_basis(rho_hat)
    axis = e1
    rho = rho_hat * 2.0 * RADIUS
    w = exact.sphere_wrench(rho, axis, 40.0, RADIUS, COPPER)
    scale = np.abs(w).max()
    # force in the plane of rho_hat and omega_hat x rho_hat; torque along omega_hat only
    assert abs(w[:3] @ axis) < 1e-12 * scale
    np.testing.assert_allclose(np.cross(w[3:], axis), 0.0, atol=1e-12 * scale)
    assert w[:3] @ rho_hat > 0 and w[:3] @ np.cross(axis, rho_hat) > 0 and w[3:] @ axis < 0
    # reversing the sense of rotation mirrors the lossy part: f_phi and tau flip, f_rho does not
    reverse = exact.sphere_wrench(rho, -axis, 40.0, RADIUS, COPPER)
    np.testing.assert_allclose(reverse[:3] @ rho_hat, w[:3] @ rho_hat, rtol=1e-12)
    np.testing.assert_allclose(reverse[3:], -w[3:], atol=1e-12 * scale)


def test_rotating_the_configuration_rotates_the_wrench():
    from scipy.spatial.transform import Rotation

    rotation = Rotation.random(random_state=3).as_matrix()
    rho = np.array([0.02, -0.03, 0.035])
    axis = np.array([0.1, 0.7, -0.2])
    w = exact.sphere_wrench(rho, axis, 30.0, RADIUS, COPPER)
    turned = exact.sphere_wrench(rotation @ rho, rotation @ axis, 30.0, RADIUS, COPPER)
    np.testing.assert_allclose(turned[:3], rotation @ w[:3], atol=1e-12 * np.abs(w).max())
    np.testing.assert_allclose(turned[3:], rotation @ w[3:], atol=1e-12 * np.abs(w).max())


@pytest.mark.parametrize("ratio", [1.02, 1.1, 1.3, 1.5])
def test_near_field_is_finite_and_converges_with_degree(ratio):
    rho = _random_unit() * ratio * RADIUS
    axis = _random_unit()
    best = exact.sphere_wrench(rho, axis, 40.0, RADIUS, COPPER, tolerance=1e-13)
    assert np.all(np.isfinite(best))
    scale = np.abs(best).max()
    coarse = exact.sphere_wrench(rho, axis, 40.0, RADIUS, COPPER, tolerance=1e-6)
    assert np.abs(coarse - best).max() < 1e-5 * scale
    # fixed truncations converge geometrically towards it
    errors = [
        np.abs(exact.sphere_wrench(rho, axis, 40.0, RADIUS, COPPER, degree=d) - best).max()
        for d in (4, 8, 16, 32)
    ]
    assert all(later < earlier for earlier, later in zip(errors, errors[1:], strict=False))
    # the dipole-order model under-predicts the near-field repulsion (§2.1)
    dipole = physics_model.sphere_wrench(rho, axis, 40.0, RADIUS, COPPER)
    assert best[:3] @ rho > dipole[:3] @ rho > 0.0


# ---------------------------------------------------------------------------------------------
# The phasor API.
# ---------------------------------------------------------------------------------------------


def test_phasor_api_matches_the_rotating_command_and_is_a_hermitian_quadratic_form():
    centre = np.array([0.02, 0.0, -0.01])
    rho = np.array([0.05, 0.02, -0.03])
    axis = np.array([0.0, 0.6, 0.8])
    single = exact.sphere_wrench(rho, axis, 25.0, RADIUS, COPPER)
    from_phasors = exact.sphere_wrench_from_phasors(
        centre, (centre - rho)[None], exact.rotating_phasor(25.0, axis)[None], RADIUS, COPPER
    )
    np.testing.assert_allclose(from_phasors, single, rtol=1e-12, atol=1e-15)

    sources = centre + np.array([[0.1, 0.0, 0.0], [0.0, -0.08, 0.02]])
    matrices = exact.phasor_wrench_matrices(centre, sources, RADIUS, COPPER)
    assert matrices.shape == (6, 6, 6)
    np.testing.assert_allclose(matrices, np.conj(np.swapaxes(matrices, -1, -2)), atol=0)
    phasors = RNG.normal(size=(2, 3)) + 1j * RNG.normal(size=(2, 3))
    w = exact.sphere_wrench_from_phasors(centre, sources, phasors, RADIUS, COPPER)
    stacked = phasors.reshape(-1)
    np.testing.assert_allclose(w, np.einsum("i,kij,j->k", stacked.conj(), matrices, stacked).real)
    # quadratic: a common phase does nothing, a factor 2 quadruples
    np.testing.assert_allclose(
        exact.sphere_wrench_from_phasors(centre, sources, 2j * phasors, RADIUS, COPPER), 4 * w
    )
    # the wrench of both sources is not the sum of each alone (the cross terms)
    alone = sum(
        exact.sphere_wrench_from_phasors(
            centre, sources[k : k + 1], phasors[k : k + 1], RADIUS, COPPER
        )
        for k in range(2)
    )
    assert np.abs(w - alone).max() > 1e-3 * np.abs(w).max()


def test_argument_errors_name_the_field():
    with pytest.raises(ValueError, match="rho"):
        exact.sphere_wrench([0.01, 0, 0], [0, 0, 1], 40.0, RADIUS, COPPER)
    with pytest.raises(ValueError, match="omega_hat"):
        exact.sphere_wrench([0.1, 0, 0], [0, 0, 0], 40.0, RADIUS, COPPER)
    with pytest.raises(ValueError, match="dipole_strength"):
        exact.sphere_wrench([0.1, 0, 0], [0, 0, 1], -1.0, RADIUS, COPPER)
    with pytest.raises(ValueError, match="conductivity"):
        exact.sphere_wrench([0.1, 0, 0], [0, 0, 1], 1.0, RADIUS, 0.0)
    with pytest.raises(ValueError, match="tolerance"):
        exact.sphere_wrench([0.1, 0, 0], [0, 0, 1], 1.0, RADIUS, COPPER, tolerance=0.0)
    with pytest.raises(ValueError, match=r"source_positions\[1\]"):
        exact.phasor_wrench_matrices([0, 0, 0], [[0.1, 0, 0], [0.01, 0, 0]], RADIUS, COPPER)
    with pytest.raises(ValueError, match="dipole_phasors"):
        exact.sphere_wrench_from_phasors([0, 0, 0], [[0.1, 0, 0]], np.ones((2, 3)), RADIUS, COPPER)


def test_world_evaluator_equals_sphere_wrench_and_grows_its_table_in_the_near_field():
    radii = np.array([0.02, 0.01, 0.015])
    conductivities = np.array([COPPER, ALUMINIUM, COPPER])
    evaluator = exact.RotatingSourceEvaluator(radii, conductivities, degree=4)
    axis = np.array([0.0, 0.6, 0.8])
    for ratio in (4.0, 1.05):  # the second needs far more than 4 degrees
        rho = _random_unit(3) * ratio * radii[:, None]
        ours = evaluator.wrenches(rho, axis, 30.0, 15.0)
        reference = exact.sphere_wrench(rho, axis, 30.0, radii, conductivities)
        np.testing.assert_allclose(ours, reference, rtol=1e-7, atol=1e-9 * np.abs(reference).max())


def test_world_truth_exact_sums_isolated_spheres_about_the_body_origin():
    from eddy_drake.physics.objects import RigidObject, Sphere
    from eddy_drake.physics.world import ObjectWrenchModel

    spheres = (
        Sphere.of("copper", 0.02, (0.03, 0.0, 0.0)),
        Sphere.of("aluminum", 0.015, (-0.02, 0.025, 0.01)),
    )
    body = RigidObject("pair", spheres)
    sources = np.array([[0.1, 0.1, -0.08], [-0.1, 0.05, -0.08]])
    model = ObjectWrenchModel(body, sources, "exact")
    position = np.array([0.01, -0.02, 0.0])
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    axis = np.array([0.3, 0.4, 0.5])
    commands = np.concatenate([[35.0, *axis, 15.0], [0.0, 0.0, 0.0, 1.0, 15.0]])
    ours = model.wrench(position, rotation, commands)
    expected = np.zeros(6)
    for sphere in spheres:
        lever = rotation @ np.asarray(sphere.offset)
        w = exact.sphere_wrench(
            position + lever - sources[0], axis, 35.0, sphere.radius, sphere.conductivity
        )
        expected += np.concatenate([w[:3], w[3:] + np.cross(lever, w[:3])])
    np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_perfect_conductor_force_is_the_gradient_of_the_coenergy_and_feels_no_torque():
    """Lossless limit (a >> delta): f = d<W'>/dc with W' = (1/2) sum_j m_j . B_ind(x_j) at fixed
    source currents (central differences in the sphere position), and a sphere twists not at all."""
    frequency = 1e12  # a / delta ~ 3e5: Im chi_l / Re chi_l ~ 1e-5
    sources = np.array([[0.05, 0.01, -0.02], [-0.01, 0.045, 0.03]])
    phasors = np.stack(
        [exact.rotating_phasor(40.0, [0, 1, 1]), exact.rotating_phasor(20.0, [1, 0, 0])]
    )

    def coenergy(centre):
        field = exact.induced_field(
            sources, centre, sources, phasors, RADIUS, COPPER, frequency_hz=frequency
        )
        return 0.25 * np.real(np.sum(np.conj(phasors) * field))

    centre = np.array([0.002, -0.001, 0.0])
    step = 1e-6
    gradient = np.array(
        [
            (coenergy(centre + step * e) - coenergy(centre - step * e)) / (2 * step)
            for e in np.eye(3)
        ]
    )
    w = exact.sphere_wrench_from_phasors(
        centre, sources, phasors, RADIUS, COPPER, frequency_hz=frequency
    )
    np.testing.assert_allclose(w[:3], gradient, rtol=1e-4, atol=1e-6 * np.abs(gradient).max())
    assert np.abs(w[3:]).max() < 1e-4 * RADIUS * np.abs(w[:3]).max()
