"""eddy_drake/control/authority.py: one-at-a-time authority against Eq. 1's canonical closed forms and a
dense brute-force grid, the trust-region maximum against brute force, and superposition never below
one at a time (it contains every one-source command)."""

import numpy as np
import pytest

from eddy_drake.control import authority
from eddy_drake.control.inverse import fibonacci_sphere
from eddy_drake.physics import physics_model, wrench_model
from eddy_drake.physics import superposition as sp

RADIUS, CONDUCTIVITY, M_MAX = 0.02, 5.8e7, 40.0
KW = {"radius": RADIUS, "conductivity": CONDUCTIVITY, "max_dipole": M_MAX}


def _away_and_about():
    """Force along +z (away from a source below) and torque about +z, (2, 6)."""
    directions = np.zeros((2, 6))
    directions[0, 2] = directions[1, 5] = 1.0
    return directions


def test_one_at_a_time_push_is_the_equatorial_closed_form():
    source = np.array([[0.0, 0.0, -0.1]])
    direction = np.zeros((1, 6))
    direction[0, 2] = 1.0  # away from the source: the largest push is f_rho(90) (Fig. 2)
    got = authority.one_at_a_time(source, np.zeros(3), direction, **KW)[0]
    magnitudes = physics_model.canonical_magnitudes(M_MAX, 0.1, RADIUS, CONDUCTIVITY)
    assert abs(got / magnitudes[2] - 1) < 2e-3


@pytest.mark.parametrize("coefficients", ["fea", "experiment"])
def test_exact_axis_maximum_is_table_1s_canonical_magnitudes(coefficients):
    """Straight above a source: the largest push away is max(F0, F90) (Eq. 2 between its ends),
    the largest twist about rho is T0 (Eq. 5 at theta = 0; Eq. 6's tau_theta is perpendicular)."""
    source = np.array([[0.0, 0.0, -0.1]])
    got = authority.one_at_a_time_exact(
        source, np.zeros(3), _away_and_about(), model=coefficients, **KW
    )
    f0, t0, f90, _, _ = wrench_model.canonical_magnitudes(
        M_MAX, 0.1, RADIUS, CONDUCTIVITY, coefficients=coefficients
    )
    np.testing.assert_allclose(got, [max(f0, f90), t0], rtol=1e-9)


def test_sphere_maximum_against_brute_force():
    rng = np.random.default_rng(3)
    axes = fibonacci_sphere(200_000)
    for trial in range(8):
        q = rng.normal(size=(3, 3))
        q = q + q.T
        b = rng.normal(size=3) * (trial % 3)  # b = 0 every third trial: the pure eigenvalue case
        exact = authority.sphere_maximum(q, b, 0.5)
        brute = (np.einsum("ai,ij,aj->a", axes, q, axes) + axes @ b).max() + 0.5
        assert brute <= exact + 1e-12
        assert exact - brute < 1e-4 * (1 + abs(exact))


@pytest.mark.slow
def test_sphere_maximum_hard_case():
    """b orthogonal to the top eigenvector with |b| small: the maximiser is not unique (l = q_max)."""
    q = np.diag([1.0, 0.0, -1.0])
    b = np.array([0.0, 0.2, 0.0])
    # max x^2 + 0.2 y - z^2 on the sphere: y = 0.1, x^2 = 0.99 -> 0.99 + 0.02 = 1.01
    assert abs(authority.sphere_maximum(q, b) - 1.01) < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("model", authority.ONE_SOURCE_MODELS)
def test_exact_axis_maximum_bounds_the_grid(model):
    rng = np.random.default_rng(1)
    sources = np.array([[0.1, 0.1, -0.08], [-0.1, 0.1, -0.08], [-0.1, -0.1, -0.08]])
    spheres = rng.uniform(-0.05, 0.05, (4, 3))
    force, torque = authority.wrench_directions("6dof")
    directions = np.vstack([force[::2], torque])
    grid = authority.one_at_a_time(sources, spheres, directions, model=model, **KW)
    exact = authority.one_at_a_time_exact(sources, spheres, directions, model=model, **KW)
    assert grid.shape == exact.shape == (4, len(directions))
    scale = np.abs(exact).max(axis=1, keepdims=True)
    assert np.all(grid <= exact + 1e-9 * scale)
    assert np.all(exact - grid <= 5e-3 * scale)  # 2000 axes: within a fraction of a percent


@pytest.mark.slow
def test_superposition_authority_contains_one_at_a_time():
    rng = np.random.default_rng(0)
    layout_positions = np.array([[0.1, 0, 0], [-0.1, 0, 0], [0, 0.1, 0.02]])
    sphere = np.array([0.01, -0.005, 0.0])
    model = sp.DipoleOrderModel(layout_positions, RADIUS, CONDUCTIVITY)
    force, torque = authority.wrench_directions("6dof")
    directions = np.vstack([force[::3], torque[::2]])
    one = authority.one_at_a_time(layout_positions, sphere, directions, **KW)
    sup = authority.superposition_authority(
        model.wrench_matrices(sphere), directions, authority.seed_maker(rng), max_dipole=M_MAX
    )
    assert np.all(sup >= one * (1 - 1e-3))
    assert np.any(sup > 1.5 * one)


def test_errors_name_the_argument():
    with pytest.raises(ValueError, match="model"):
        authority.one_at_a_time_exact(np.zeros((1, 3)), np.ones(3), np.eye(6), model="x", **KW)
    with pytest.raises(ValueError, match="setting"):
        authority.torque_directions("tank3")
    with pytest.raises(ValueError, match="spheres"):
        authority.one_at_a_time(np.zeros((1, 3)), np.ones(2), np.eye(6), **KW)


def test_superposition_lower_bound_is_a_feasible_commands_wrench():
    """The bound is the wrench of a phasor command within the cap: rebuild that command from the
    eigenvector, check its peak dipole over the cycle, and its e . w by the model's quadratic form."""
    positions = np.array([[0.1, 0, 0], [-0.1, 0, 0], [0, 0.1, 0.02]])
    sphere = np.array([0.01, -0.005, 0.0])
    matrices = sp.DipoleOrderModel(positions, RADIUS, CONDUCTIVITY).wrench_matrices(sphere)
    force, torque = authority.wrench_directions("6dof")
    directions = np.vstack([force[::3], torque[::2]])
    bound = authority.superposition_lower_bound(matrices, directions, max_dipole=M_MAX)
    real = np.einsum("dk,kab->dab", directions, authority._real_block_form(matrices))
    times = np.linspace(0, 1, 721)[:, None]
    for e, form, value in zip(directions, real, bound, strict=True):
        x = np.linalg.eigh(form)[1][:, -1].reshape(3, 2, 3)
        phasors = x[:, 0] + 1j * x[:, 1]
        dipoles = np.real(phasors[None] * np.exp(2j * np.pi * times)[..., None])  # (t, n, 3)
        phasors *= M_MAX / np.linalg.norm(dipoles, axis=-1).max()
        wrench = sp.quadratic_wrench(matrices, phasors.reshape(-1))
        assert e @ wrench == pytest.approx(value, rel=1e-4)
    one = authority.one_at_a_time_exact(positions, sphere, directions, **KW)
    assert np.any(bound > one)  # coherent fields beat one source somewhere
