"""The shape seed (``estimation.shape_seed``) against independent numbers.

* Wrenches made by the sphere model itself at a chosen (r, sigma): the fit returns that (r, sigma)
  with a zero residual (the loss is Eq. 21 with the wrench as the drag's negative).
* The exact sphere (``physics.exact``, the multipole solution): the fit returns the sphere's own
  radius and conductivity within what the Table 1 FEA set's fit of Eq. 1 to a sphere allows: that
  set misses the exact sphere's wrench by several percent in force and more in torque over the
  tank's workspace, which moves the fitted r and sigma by a few percent (measured in the docs'
  shape-seed section); the tolerances (5 % in r, 10 % in sigma) hold that with a margin and are
  far tighter than the spread of the library's seeds.
* The frame (``aluminum_structure``, the FEM world's shipped response) is fitted far worse than
  the sphere: its residual is larger in every component.
* ``prior_weight`` against a hand-computed Cramer-Rao value; the cache returns the stored seed
  without recomputing and recomputes a corrupted file.
"""

import numpy as np
import pytest

from eddy_drake.estimation import shape_seed
from eddy_drake.estimation.information import information_from_hessian
from eddy_drake.physics import exact, fem, sources, wrench_model


@pytest.fixture(scope="module")
def tank_workspace():
    return shape_seed.Workspace(
        sources.tank_layout().positions, [-0.06, -0.06, 0.0], [0.06, 0.06, 0.0], planar=True
    )


@pytest.fixture(scope="module")
def configurations(tank_workspace):
    return shape_seed.sample_configurations(tank_workspace)


def _exact_sphere(configurations, radius, conductivity):
    return exact.sphere_wrench(
        configurations.positions - configurations.sources,
        configurations.omega_hats,
        shape_seed.SAMPLE_DIPOLE,
        radius,
        conductivity,
    )


def test_sampling_is_deterministic_and_inside_the_workspace(tank_workspace):
    first = shape_seed.sample_configurations(tank_workspace, 50, seed=3)
    second = shape_seed.sample_configurations(tank_workspace, 50, seed=3)
    np.testing.assert_array_equal(first.positions, second.positions)
    assert np.all(first.positions[:, :2] >= -0.06) and np.all(first.positions[:, :2] <= 0.06)
    np.testing.assert_array_equal(first.positions[:, 2], 0.0)
    np.testing.assert_allclose(np.linalg.norm(first.omega_hats, axis=1), 1.0)
    # Planar: rotations about z only.
    np.testing.assert_allclose(first.rotations[:, 2, 2], 1.0)
    assert {tuple(s) for s in first.sources} <= {tuple(s) for s in tank_workspace.source_positions}


@pytest.mark.parametrize("truth", [(0.015, 2.0e7), (0.03, 5.8e7)])
def test_sphere_model_wrenches_give_back_their_parameters(configurations, truth):
    radius, conductivity = truth
    wrenches = wrench_model.sphere_wrench(
        configurations.positions - configurations.sources,
        configurations.omega_hats,
        shape_seed.SAMPLE_DIPOLE,
        radius,
        conductivity,
        coefficients="fea",
    )
    seed = shape_seed.fit_sphere(
        configurations, wrenches, coefficients="fea", starts=[(0.05, 4.1e7)]
    )
    assert seed.radius == pytest.approx(radius, rel=1e-6)
    assert seed.conductivity == pytest.approx(conductivity, rel=1e-5)
    assert np.all(seed.residual < 1e-6)
    assert shape_seed.prior_weight(seed) == shape_seed.MAX_PRIOR_WEIGHT


@pytest.mark.parametrize("truth", [(0.0254, 5.8e7), (0.02, 3.5e7)])
def test_the_exact_sphere_seeds_its_own_radius_and_conductivity(configurations, truth):
    radius, conductivity = truth
    wrenches = _exact_sphere(configurations, radius, conductivity)
    seed = shape_seed.fit_sphere(
        configurations, wrenches, coefficients="fea", starts=[(0.05, 4.1e7), (0.01, 1e7)]
    )
    assert seed.converged
    assert seed.radius == pytest.approx(radius, rel=0.05)
    assert seed.conductivity == pytest.approx(conductivity, rel=0.10)


def test_the_frame_fits_worse_than_the_sphere(tank_workspace, configurations):
    sphere = shape_seed.fit_sphere(
        configurations,
        _exact_sphere(configurations, 0.0254, 5.8e7),
        coefficients="fea",
        starts=[(0.05, 4.1e7)],
    )
    shape, conductivity = fem.library_conductor("aluminum_structure")
    options = shape_seed.SeedOptions(count=120)
    frame = shape_seed.shape_seed(shape, conductivity, tank_workspace, options)
    assert frame.samples == 120  # the tank's workspace keeps the frame clear of the sources
    assert np.all(frame.residual > sphere.residual)
    assert shape_seed.prior_weight(frame) < shape_seed.prior_weight(sphere)


def test_prior_weight_is_the_single_configuration_cramer_rao_bound():
    # J^T Q J = diag(4, 1) over N = 100 samples, residual 0.1 in every component:
    # variances 0.1^2 * 100 * (1/4, 1) = (0.25, 1); the weight is 1 / 1.
    z = np.array([0.02, 0.05])
    seed = shape_seed.ShapeSeed(
        0.02,
        5e7,
        np.full(6, 0.1),
        information_from_hessian(z, 2.0 * np.diag([4.0, 1.0])),
        100,
        True,
    )
    assert shape_seed.prior_weight(seed) == pytest.approx(1.0)
    singular = shape_seed.ShapeSeed(
        0.02, 5e7, np.full(6, 0.1), information_from_hessian(z, np.zeros((2, 2))), 100, True
    )
    assert shape_seed.prior_weight(singular) == 0.0


def test_the_cache_stores_verifies_and_recomputes(tmp_path, tank_workspace, monkeypatch):
    shape, conductivity = fem.library_conductor("copper_cuboid")
    options = shape_seed.SeedOptions(count=30)
    arguments = dict(options=options, cache_dir=tmp_path)
    first = shape_seed.cached_shape_seed(shape, conductivity, tank_workspace, **arguments)
    (path,) = tmp_path.glob("*.npz")
    calls = []
    real = shape_seed.shape_seed
    monkeypatch.setattr(shape_seed, "shape_seed", lambda *a, **k: calls.append(1) or real(*a, **k))
    again = shape_seed.cached_shape_seed(shape, conductivity, tank_workspace, **arguments)
    assert calls == []
    np.testing.assert_array_equal(again.params, first.params)
    np.testing.assert_array_equal(again.residual, first.residual)
    np.testing.assert_allclose(again.information.matrix, first.information.matrix)
    path.write_bytes(path.read_bytes()[:100])  # truncated: fails verification
    recomputed = shape_seed.cached_shape_seed(shape, conductivity, tank_workspace, **arguments)
    assert calls == [1]
    np.testing.assert_array_equal(recomputed.params, first.params)
    # Another input, another key.
    other = shape_seed.seed_key(shape, 2 * conductivity, tank_workspace, options)
    assert f"{other}.npz" != path.name
