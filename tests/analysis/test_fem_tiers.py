"""The two smaller representations ``bench_fem_tiers`` measures, against independent numbers: the
nested modes' tiers against a least-squares fit at the lower degree, the harmonic expansion against
the dipole's own field."""

import numpy as np
import pytest

from analysis.benchmarks import bench_fem_tiers
from eddy_drake.physics import fem


@pytest.fixture(scope="module")
def cuboid():
    shape, conductivity = fem.library_conductor("copper_cuboid")
    return fem.response(shape, conductivity, degree=fem.world_degree(shape))


def _pair():
    source = np.array([0.07, -0.05, -0.08])
    phasor = fem.phasors_from_rotating([0.3, -0.5, 1.0], 40.0)[0]
    return source, phasor


def test_the_full_degree_tier_is_the_world_s_wrench_and_residual(cuboid):
    nested = bench_fem_tiers.NestedResponse(cuboid)
    source, phasor = _pair()
    wrench, residual = nested.tier(cuboid.degree, nested.field(source, phasor))
    world, world_residual = cuboid.body_wrench(source[None], phasor[None])
    assert np.abs(wrench - world).max() <= 1e-10 * np.abs(world).max()
    # The world's residual has a floor from its modes' orthonormality; the nested one does not.
    assert residual <= world_residual + 1e-4


def test_a_lower_tier_is_the_lower_degree_least_squares_fit(cuboid):
    nested = bench_fem_tiers.NestedResponse(cuboid)
    source, phasor = _pair()
    _, residual = nested.tier(4, nested.field(source, phasor))
    # Independent: least squares of the sampled field on the degree-4 basis fields.
    basis = fem.basis_fields(cuboid.fit_points, 4, cuboid.scale)
    basis = basis.transpose(0, 2, 1).reshape(-1, fem.basis_size(4))
    field, _ = fem.dipole_fields(cuboid.fit_points, source[None], phasor[None])
    values = field.reshape(-1)
    fit = basis @ np.linalg.lstsq(basis, values, rcond=None)[0]
    expected = np.linalg.norm(values - fit) / np.linalg.norm(values)
    assert residual == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("distance", [0.12, 0.3])
def test_the_harmonic_expansion_converges_to_the_dipole_field(distance):
    scale = 0.05
    points = np.random.default_rng(0).uniform(-0.03, 0.03, (50, 3))
    source = distance * np.array([0.6, -0.48, 0.64])
    phasor = fem.phasors_from_rotating([1.0, 0.2, -0.3], 40.0)[0]
    field, _ = fem.dipole_fields(points, source[None], phasor[None])
    errors = []
    for degree in (4, 8, 12):
        c = bench_fem_tiers.harmonic_coefficients(source, phasor, degree, scale)
        expanded = np.einsum("pla,l->pa", fem.basis_fields(points, degree, scale), c)
        errors.append(np.abs(expanded - field).max() / np.abs(field).max())
    # Geometric convergence at the ratio (largest point radius) / (source distance): the first
    # field term a degree-12 expansion leaves out is of order ratio^12 (times a slowly growing
    # factor of the degree).
    ratio = np.linalg.norm(points, axis=1).max() / distance
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] <= 20 * ratio**12
