"""Objects (Eq. 19, raft, composites), source layouts, drag (Eq. 24): against hand computation."""

import itertools
import math

import numpy as np
import pytest

from eddy_drake.physics import dynamics, objects, sources


def test_sphere_mass_matrix_matches_eq_19_by_hand():
    r, gamma = 0.02, 8940.0
    mass = 4.0 / 3.0 * math.pi * 0.02**3 * 8940.0  # 0.29958 kg
    inertia = 8.0 / 15.0 * math.pi * 0.02**5 * 8940.0  # = 2/5 m r^2
    diagonal = objects.sphere_mass_matrix_diagonal(r, gamma)
    np.testing.assert_allclose(diagonal, [mass] * 3 + [inertia] * 3, rtol=1e-12)
    assert inertia == pytest.approx(0.4 * mass * r * r)
    np.testing.assert_allclose(objects.sphere_mass_matrix(r, gamma), np.diag(diagonal))


def test_mass_matrix_derivative_by_finite_difference():
    r, h = 0.013, 1e-7
    fd = (
        objects.sphere_mass_matrix_diagonal(r + h, 2700.0)
        - objects.sphere_mass_matrix_diagonal(r - h, 2700.0)
    ) / (2 * h)
    np.testing.assert_allclose(
        objects.sphere_mass_matrix_diagonal_derivative(r, 2700.0), fd, rtol=1e-6
    )


@pytest.mark.parametrize("bad", [0.0, -0.01, float("nan"), float("inf")])
def test_bad_radius_is_named(bad):
    with pytest.raises(ValueError, match="radius"):
        objects.sphere_mass_matrix(bad, 8940.0)
    with pytest.raises(ValueError, match="radius"):
        objects.Sphere(bad, 5.8e7, 8940.0)


def test_unknown_material_lists_the_known_ones():
    with pytest.raises(ValueError, match="copper"):
        objects.material("unobtainium")
    assert objects.material("aluminium") is objects.MATERIALS["aluminum"]
    assert objects.MATERIALS["copper"].conductivity == 5.8e7
    assert objects.MATERIALS["copper"].density == 8940.0


def test_raft_mass_is_the_papers():
    np.testing.assert_array_equal(
        objects.RAFT_MASS_MATRIX_DIAGONAL, [0.15, 0.15, 0.15, 3.7e-4, 3.7e-4, 6.7e-4]
    )
    sphere = objects.single_sphere("copper", 0.02).with_added_mass(
        objects.RAFT_MASS_MATRIX_DIAGONAL
    )
    assert sphere.mass_matrix_diagonal[0] == pytest.approx(0.15 + 0.29958, rel=1e-4)


def test_composite_uses_parallel_axis_theorem():
    # Two 10 mm copper spheres at +-0.03 m on x: I_yy = 2 (2/5 m r^2 + m d^2), I_xx = 2 (2/5 m r^2).
    a = objects.Sphere.of("copper", 0.01, (0.03, 0.0, 0.0))
    b = objects.Sphere.of("copper", 0.01, (-0.03, 0.0, 0.0))
    m = 4.0 / 3.0 * math.pi * 1e-6 * 8940.0
    own = 0.4 * m * 1e-4
    body = objects.RigidObject("pair", (a, b))
    np.testing.assert_allclose(
        body.mass_matrix_diagonal,
        [2 * m] * 3 + [2 * own, 2 * (own + m * 9e-4), 2 * (own + m * 9e-4)],
        rtol=1e-12,
    )


def test_cuboid_has_solid_cuboid_inertia_and_a_lattice_of_spheres():
    body = objects.cuboid_of_spheres("copper", (0.02, 0.04, 0.06), spheres_per_side=2)
    mass = 8940.0 * 0.02 * 0.04 * 0.06
    assert len(body.spheres) == 8
    assert body.mass_matrix_diagonal[0] == pytest.approx(mass)
    assert body.mass_matrix_diagonal[3] == pytest.approx(mass / 12 * (0.04**2 + 0.06**2))
    offsets = body.offsets
    np.testing.assert_allclose(offsets.mean(axis=0), 0.0, atol=1e-15)
    assert all(s.radius == pytest.approx(0.005) for s in body.spheres)


def test_tank_layout_is_symmetric_below_the_surface():
    layout = sources.tank_layout(0.1, -0.08)
    assert layout.count == 4
    np.testing.assert_allclose(layout.positions.sum(axis=0), [0.0, 0.0, -0.32])
    assert np.all(layout.positions[:, 2] == -0.08)
    np.testing.assert_allclose(np.abs(layout.positions[:, :2]), 0.1)


@pytest.mark.parametrize("count", [2, 3, 4, 5, 6])
def test_equidistant_layouts_are_equidistant_and_maximally_separated(count):
    layout = sources.equidistant_layout(count, 0.12)
    np.testing.assert_allclose(np.linalg.norm(layout.positions, axis=1), 0.12)
    directions = layout.positions / 0.12
    min_angle = min(
        math.degrees(math.acos(np.clip(a @ b, -1, 1)))
        for a, b in itertools.combinations(directions, 2)
    )
    # Known optima of the Tammes problem: 180, 120, 109.47, 90, 90 degrees.
    expected = {2: 180.0, 3: 120.0, 4: 109.4712, 5: 90.0, 6: 90.0}[count]
    assert min_angle == pytest.approx(expected, abs=1e-3)


def test_equidistant_layout_rejects_unsupported_counts():
    with pytest.raises(ValueError, match="count"):
        sources.equidistant_layout(7)


def test_drag_matches_eq_24_by_hand():
    v = np.array([0.003, -0.004, 0.0, 0.0, 0.0, 0.2])  # |v| = 5 mm/s, |w| = 0.2 rad/s
    a, b, c, d = 8.12e-3, 1.13e-5, 2.15, 1.90e-4
    expected_force = -(a + c * 0.005) * v[:3]
    expected_torque = -(b + d * 0.2) * v[3:]
    np.testing.assert_allclose(
        dynamics.drag_wrench(v), np.concatenate([expected_force, expected_torque]), rtol=1e-12
    )
    assert np.all(dynamics.drag_wrench(np.zeros(6)) == 0.0)


def test_drag_jacobian_by_finite_difference():
    v = np.array([0.003, -0.004, 0.001, 0.05, -0.02, 0.2])
    h = 1e-8
    fd = np.stack(
        [
            (dynamics.drag_wrench(v + h * e) - dynamics.drag_wrench(v - h * e)) / (2 * h)
            for e in np.eye(6)
        ],
        axis=1,
    )
    np.testing.assert_allclose(dynamics.drag_wrench_jacobian(v), fd, rtol=1e-6, atol=1e-12)
