"""The tensor seed (``shape_seed.fit_tensor``) against independent numbers.

* Wrenches of the dipole-order sphere (``superposition.DipoleOrderModel``'s forms, another code
  path): the order-1 fit is the isotropic tensor conj(alpha) / ell^3 I with a zero residual.
* Wrenches of a chosen anisotropic tensor (order 2) over a spatial workspace are fitted back.
* The exact sphere (``physics.exact``, the full multipole response) is fitted better at order 2
  (its quadrupole response is in the model) than at order 1.
"""

import numpy as np
import pytest

from eddy_drake.estimation import shape_seed
from eddy_drake.physics import exact, fem, sources, tensor_response
from eddy_drake.physics.physics_model import polarizability
from eddy_drake.physics.superposition import DipoleOrderModel, quadratic_wrench

FREQUENCY_HZ = 20.0


@pytest.fixture(scope="module")
def spatial_configurations():
    workspace = shape_seed.Workspace(
        sources.tank_layout().positions, [-0.05, -0.05, -0.01], [0.05, 0.05, 0.01], planar=False
    )
    return shape_seed.sample_configurations(workspace, 150)


def _dipole_order_wrenches(configurations, radius, conductivity):
    phasors = fem.phasors_from_rotating(configurations.omega_hats, shape_seed.SAMPLE_DIPOLE)
    wrenches = []
    for i in range(configurations.count):
        model = DipoleOrderModel(configurations.sources[i : i + 1], radius, conductivity, 20.0)
        forms = model.wrench_matrices(configurations.positions[i])
        wrenches.append(quadratic_wrench(forms, phasors[i]))
    return np.array(wrenches)


def test_dipole_order_sphere_is_the_isotropic_tensor(spatial_configurations):
    radius, conductivity = 0.015, 3.5e7
    wrenches = _dipole_order_wrenches(spatial_configurations, radius, conductivity)
    seed = shape_seed.fit_tensor(spatial_configurations, wrenches, order=1)
    expected = tensor_response.sphere_parameters(polarizability(radius, conductivity, FREQUENCY_HZ))
    np.testing.assert_allclose(seed.theta, expected, atol=1e-8 * np.abs(expected).max())
    assert seed.residual.max() < 1e-8
    assert seed.rank == 12 and seed.samples == spatial_configurations.count


def test_anisotropic_tensor_is_fitted_back(spatial_configurations):
    theta = np.random.default_rng(5).standard_normal(tensor_response.parameter_count(2))
    basis = shape_seed.tensor_basis(spatial_configurations, 2)
    wrenches = np.einsum("pkj,j->pk", basis, theta)
    seed = shape_seed.fit_tensor(spatial_configurations, wrenches, order=2)
    assert seed.rank == 72
    np.testing.assert_allclose(seed.theta, theta, atol=1e-6)
    assert seed.residual.max() < 1e-8


def test_exact_sphere_fits_better_at_order_two(spatial_configurations):
    configurations = spatial_configurations
    wrenches = exact.sphere_wrench(
        configurations.positions - configurations.sources,
        configurations.omega_hats,
        shape_seed.SAMPLE_DIPOLE,
        0.03,
        5.8e7,
    )
    first = shape_seed.fit_tensor(configurations, wrenches, order=1)
    second = shape_seed.fit_tensor(configurations, wrenches, order=2)
    assert np.all(second.residual < first.residual)


def test_all_zero_wrenches_are_refused(spatial_configurations):
    with pytest.raises(ValueError, match="all zero"):
        shape_seed.fit_tensor(spatial_configurations, np.zeros((spatial_configurations.count, 6)))


def test_the_tensor_cache_stores_and_reloads(tmp_path, monkeypatch):
    workspace = shape_seed.Workspace(
        sources.tank_layout().positions, [-0.06, -0.06, 0.0], [0.06, 0.06, 0.0], planar=True
    )
    shape, conductivity = fem.library_conductor("copper_cuboid")
    options = shape_seed.SeedOptions(count=40)
    arguments = dict(options=options, order=1, cache_dir=tmp_path)
    first = shape_seed.cached_tensor_seed(shape, conductivity, workspace, **arguments)
    assert len(list(tmp_path.glob("*.npz"))) == 1

    def no_fem(*args, **kwargs):
        raise AssertionError("the cached seed was recomputed")

    with monkeypatch.context() as patch:  # a stored seed needs no FEM evaluation
        patch.setattr(shape_seed, "fem_samples", no_fem)
        again = shape_seed.cached_tensor_seed(shape, conductivity, workspace, **arguments)
    np.testing.assert_array_equal(again.theta, first.theta)
    assert (again.order, again.rank, again.samples) == (first.order, first.rank, first.samples)
    # Another order, another key and file.
    second = shape_seed.cached_tensor_seed(
        shape, conductivity, workspace, options, 2, cache_dir=tmp_path
    )
    assert second.order == 2 and len(list(tmp_path.glob("*.npz"))) == 2


def test_cli_prints_the_tensor(tmp_path, monkeypatch, capsys):
    from eddy_drake.cli import main as cli

    monkeypatch.setenv("EDDY_DRAKE_SEED_CACHE", str(tmp_path))
    assert cli.main(["seed", "copper_cuboid", "--order", "1"]) == 0
    out = capsys.readouterr().out
    assert "tensor (order 1, 12 unknowns, 12 determined)" in out
    assert "R~_11 (body frame" in out
    # The cuboid conducts and screens: the induced dipole's diagonal is negative in its real part.
    rows = [line for line in out.splitlines() if line.startswith("  ") and "j" in line]
    assert len(rows) == 3
    values = [[complex(v) for v in row.split()] for row in rows]
    assert all(values[i][i].real < 0.0 for i in range(3))


def test_superposed_commands_of_the_dipole_order_sphere_are_the_isotropic_tensor():
    # Every source's phasor at once (``fit_tensor_basis`` on ``TensorResponseModel.basis``): the
    # dipole-order sphere's forms (another code path) give the same isotropic tensor.
    rng = np.random.default_rng(7)
    radius, conductivity = 0.015, 3.5e7
    positions = sources.tank_layout().positions
    model = tensor_response.TensorResponseModel(positions, 1)
    bases, wrenches = [], []
    for _ in range(60):
        position = np.r_[rng.uniform(-0.04, 0.04, 2), rng.uniform(-0.01, 0.01)]
        phasors = rng.standard_normal((4, 3)) + 1j * rng.standard_normal((4, 3))
        forms = DipoleOrderModel(positions, radius, conductivity, FREQUENCY_HZ).wrench_matrices(
            position
        )
        wrenches.append(quadratic_wrench(forms, phasors.reshape(-1)))
        bases.append(model.basis(position, np.eye(3), phasors))
    seed = shape_seed.fit_tensor_basis(np.array(bases), np.array(wrenches), order=1)
    expected = tensor_response.sphere_parameters(polarizability(radius, conductivity, FREQUENCY_HZ))
    np.testing.assert_allclose(seed.theta, expected, atol=1e-8 * np.abs(expected).max())
    assert seed.residual.max() < 1e-8 and seed.samples == 60
