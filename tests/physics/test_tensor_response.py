"""The identified anisotropic response: the sphere's limit, reciprocity's layout, rotation
covariance and finite differences (independent of the model's own derivative maps)."""

from __future__ import annotations

import numpy as np
import pytest

from eddy_drake.common import rotations
from eddy_drake.physics import tensor_response as tr
from eddy_drake.physics.physics_model import dipole_field_and_gradient, polarizability
from eddy_drake.physics.superposition import (
    DipoleOrderModel,
    polarizability_basis,
    quadratic_wrench,
)

SOURCES = np.array([[0.2, 0.0, -0.05], [-0.15, 0.12, 0.0], [0.03, -0.18, 0.1]])
POSITION = np.array([0.01, -0.02, 0.015])


def _rotation(seed):
    q = np.random.default_rng(seed).standard_normal(4)
    return rotations.quaternion_to_matrix(q / np.linalg.norm(q))


def _phasors(seed):
    count = len(SOURCES)
    rng = np.random.default_rng(seed)
    return rng.standard_normal(3 * count) + 1j * rng.standard_normal(3 * count)


def _random_theta(order, seed, real=False):
    theta = np.random.default_rng(seed).standard_normal(tr.parameter_count(order))
    if real:
        theta[theta.size // 2 :] = 0.0
    return theta


def test_derivatives_of_inverse_distance_match_finite_differences():
    x = np.array([[0.13, -0.07, 0.05]])
    second, third, fourth = tr.inverse_distance_derivatives(x)
    # Order 2 against the closed form of grad grad (1/r) = (3 x x^T - r^2 I) / r^5.
    r = np.linalg.norm(x)
    assert np.allclose(second[0], (3 * np.outer(x[0], x[0]) - r**2 * np.eye(3)) / r**5)
    step = 1e-6
    for k in range(3):
        shift = step * np.eye(3)[k]
        plus, minus = (
            tr.inverse_distance_derivatives(x + shift),
            tr.inverse_distance_derivatives(x - shift),
        )
        assert np.allclose((plus[0] - minus[0]) / (2 * step), third[0][k], rtol=1e-6)
        assert np.allclose((plus[1] - minus[1]) / (2 * step), fourth[0][k], rtol=1e-6)
    for tensor in (second, third, fourth):  # harmonic: every trace vanishes
        assert abs(np.einsum("nii...->n...", tensor)).max() < 1e-9 * abs(tensor).max()


def test_traceless_basis_is_orthonormal_symmetric_and_traceless():
    basis = tr.TRACELESS_BASIS
    assert np.allclose(np.einsum("lij,mij->lm", basis, basis), np.eye(5))
    assert np.allclose(basis, np.swapaxes(basis, 1, 2))
    assert np.allclose(np.trace(basis, axis1=1, axis2=2), 0.0)


def test_jet_is_the_point_dipole_field_in_the_body_frame():
    model = tr.TensorResponseModel(SOURCES, order=1)
    rotation = _rotation(3)
    jet = model.jet(POSITION, rotation)
    phasors = _phasors(4).real
    field, gradient = dipole_field_and_gradient(phasors.reshape(-1, 3), POSITION - SOURCES)
    assert np.allclose(jet.coefficients @ phasors, rotation.T @ field.sum(axis=0))
    body_gradient = rotation.T @ gradient.sum(axis=0) @ rotation
    assert np.allclose(jet.pairing[:3] @ phasors, tr.LENGTH_SCALE * body_gradient)


@pytest.mark.parametrize("order", tr.ORDERS)
def test_isotropic_dipole_tensor_is_the_dipole_order_sphere(order):
    alpha = polarizability(0.012, 3.5e7, 20.0)
    theta = tr.sphere_parameters(alpha, order)
    model = tr.TensorResponseModel(SOURCES, order=order)
    sphere = DipoleOrderModel(SOURCES, 0.012, 3.5e7, 20.0)
    expected = sphere.wrench_matrices(POSITION)
    for seed in range(3):  # isotropic: any orientation
        forms = model.wrench_matrices(POSITION, _rotation(seed), theta)
        assert np.allclose(forms, expected, rtol=1e-10, atol=1e-12 * abs(expected).max())
    phasors = _phasors(7)
    # The basis against the polarizability basis of the same phasors.
    basis = polarizability_basis(SOURCES, POSITION[None], phasors.reshape(1, -1, 3))[0]
    wrench = basis @ np.array([alpha.real, alpha.imag])
    mine = model.wrench(POSITION, _rotation(5), phasors, theta)
    assert np.allclose(mine, wrench, rtol=1e-10, atol=1e-12 * abs(wrench).max())


@pytest.mark.parametrize("order", tr.ORDERS)
def test_forms_and_basis_give_the_same_wrench(order):
    model = tr.TensorResponseModel(SOURCES, order=order)
    theta = _random_theta(order, 11)
    rotation = _rotation(12)
    phasors = _phasors(13)
    forms = model.wrench_matrices(POSITION, rotation, theta)
    assert np.allclose(forms, np.conj(np.swapaxes(forms, -1, -2)))
    from_forms = quadratic_wrench(forms, phasors)
    from_basis = model.wrench(POSITION, rotation, phasors, theta)
    assert np.allclose(from_basis, from_forms, rtol=1e-10, atol=1e-12 * abs(from_forms).max())
    # Each source's diagonal block: that source alone.
    blocks = model.source_blocks(POSITION, rotation, theta)
    alone = np.zeros_like(phasors)
    alone[3:6] = phasors[3:6]
    assert np.allclose(quadratic_wrench(blocks[1], phasors[3:6]), quadratic_wrench(forms, alone))
    # Built alone, the blocks are the full forms' diagonal blocks (the full matrices' formula).
    columns = 3 * np.arange(model.source_count)[:, None] + np.arange(3)
    diagonal = np.stack([forms[:, c][:, :, c] for c in columns])
    scale = np.abs(diagonal).max()
    np.testing.assert_allclose(blocks, diagonal, rtol=1e-12, atol=1e-14 * scale)


@pytest.mark.parametrize("order", tr.ORDERS)
def test_rotating_the_whole_scene_rotates_the_wrench(order):
    model = tr.TensorResponseModel(SOURCES, order=order)
    theta = _random_theta(order, 21)
    rotation, turn = _rotation(22), _rotation(23)
    phasors = _phasors(24)
    wrench = model.wrench(POSITION, rotation, phasors, theta)
    turned_model = tr.TensorResponseModel(SOURCES @ turn.T, order=order)
    turned_phasors = (phasors.reshape(-1, 3) @ turn.T).reshape(-1)
    turned = turned_model.wrench(turn @ POSITION, turn @ rotation, turned_phasors, theta)
    assert np.allclose(turned[:3], turn @ wrench[:3], rtol=1e-9, atol=1e-12 * abs(wrench).max())
    assert np.allclose(turned[3:], turn @ wrench[3:], rtol=1e-9, atol=1e-12 * abs(wrench).max())


def _energy(model, position, rotation, phasors, theta):
    """U = (ell^3 / mu0) 1/4 c~^H R~ c~ for a real symmetric R~ (the lossless response)."""
    c = model.jet(position, rotation).coefficients @ phasors
    matrix = tr.response_matrix(theta, model.order)
    return 0.25 * tr.LENGTH_SCALE**3 / tr.MU0 * np.real(np.conj(c) @ matrix @ c)


@pytest.mark.parametrize("order", tr.ORDERS)
def test_lossless_wrench_is_the_gradient_of_the_energy(order):
    """For a real symmetric response the force is dU/dx and the torque dU/dphi (module docstring):
    finite differences of the jet alone, independent of the model's D_k and L_k."""
    model = tr.TensorResponseModel(SOURCES, order=order)
    theta = _random_theta(order, 31, real=True)
    rotation = _rotation(32)
    phasors = _phasors(33)
    wrench = model.wrench(POSITION, rotation, phasors, theta)
    step = 1e-6
    force = np.zeros(3)
    torque = np.zeros(3)
    for k in range(3):
        shift = step * np.eye(3)[k]
        plus = _energy(model, POSITION + shift, rotation, phasors, theta)
        minus = _energy(model, POSITION - shift, rotation, phasors, theta)
        force[k] = (plus - minus) / (2 * step)
        turn = rotations.quaternion_to_matrix(
            rotations.quaternion_from_rotation_vector(step * np.eye(3)[k])
        )
        plus = _energy(model, POSITION, turn @ rotation, phasors, theta)
        minus = _energy(model, POSITION, turn.T @ rotation, phasors, theta)
        torque[k] = (plus - minus) / (2 * step)  # world axis k
    scale = abs(wrench).max()
    assert np.allclose(wrench[:3], force, rtol=1e-5, atol=1e-6 * scale)
    assert np.allclose(wrench[3:], torque, rtol=1e-5, atol=1e-6 * scale)


def test_parameters_round_trip_and_counts():
    assert [tr.parameter_count(order) for order in tr.ORDERS] == [12, 72]
    assert tr.parameter_count(1, symmetric=False) == 18
    theta = _random_theta(2, 41)
    matrix = tr.response_matrix(theta, 2)
    assert np.allclose(matrix, matrix.T)
    assert np.allclose(tr.parameters_of_matrix(matrix), theta)
    with pytest.raises(ValueError, match="order"):
        tr.TensorResponseModel(SOURCES, order=3)
    with pytest.raises(ValueError, match="theta"):
        tr.response_matrix(np.zeros(5), 1)


def test_full_matrix_with_a_symmetric_value_is_the_symmetric_model():
    theta = _random_theta(1, 51)
    matrix = tr.response_matrix(theta, 1)
    full = tr.TensorResponseModel(SOURCES, order=1, symmetric=False)
    symmetric = tr.TensorResponseModel(SOURCES, order=1)
    rotation, phasors = _rotation(52), _phasors(53)
    assert np.allclose(
        full.wrench(POSITION, rotation, phasors, tr.parameters_of_matrix(matrix, symmetric=False)),
        symmetric.wrench(POSITION, rotation, phasors, theta),
    )
