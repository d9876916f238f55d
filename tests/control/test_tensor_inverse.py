"""The inverse on the identified anisotropic response (``control.tensor_inverse``).

Independent references: a desired wrench made by a command the model can produce (a source, an
axis and a strength below m_max, evaluated through the basis ``TensorResponseModel.wrench``, not
the forms the solver uses) is met at zero cost one source at a time; the isotropic tensor's
one-source commands give the dipole-order sphere's wrench (``superposition.DipoleOrderModel``); the
superposed command's modelled wrench is its phasors' wrench through the basis.
"""

import numpy as np
import pytest

from eddy_drake.common import rotations
from eddy_drake.control.inverse import InverseModel
from eddy_drake.control.tensor_inverse import TensorInverse
from eddy_drake.physics import tensor_response
from eddy_drake.physics.physics_model import polarizability
from eddy_drake.physics.sources import tank_layout
from eddy_drake.physics.superposition import DipoleOrderModel, quadratic_wrench, rotating_phasor

SOURCES = tank_layout().positions
WEIGHTS = np.array([1.0, 1.0, 1.0, 100.0, 100.0, 100.0])
POSITION = np.array([0.01, -0.015, 0.0])


def _theta(order, seed):
    """An anisotropic response: the copper sphere's, stretched and given off-diagonal terms."""
    alpha = polarizability(0.02, 5.8e7, 15.0)
    matrix = np.zeros((tensor_response.JET_SIZES[order],) * 2, dtype=complex)
    matrix[:3, :3] = np.conj(alpha) / tensor_response.LENGTH_SCALE**3 * np.diag([1.5, 0.7, 1.0])
    rng = np.random.default_rng(seed)
    noise = (
        0.2
        * abs(matrix[2, 2])
        * (rng.normal(size=matrix.shape) + 1j * rng.normal(size=matrix.shape))
    )
    matrix += noise + noise.T
    return tensor_response.parameters_of_matrix(matrix)


def _rotation(seed):
    q = np.random.default_rng(seed).normal(size=4)
    return rotations.quaternion_to_matrix(q / np.linalg.norm(q))


@pytest.mark.parametrize("order", tensor_response.ORDERS)
def test_a_reachable_wrench_is_met_one_source_at_a_time(order):
    model = InverseModel(SOURCES, WEIGHTS, max_dipole=60.0, frequency_hz=15.0)
    inverse = TensorInverse(model, order)
    theta, rotation = _theta(order, 1), _rotation(2)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    phasors = np.zeros((len(SOURCES), 3), dtype=complex)
    phasors[2] = rotating_phasor(35.0, axis)
    desired = inverse.wrench_model.wrench(POSITION, rotation, phasors.reshape(-1), theta)
    result = inverse.one_source(POSITION, rotation, theta, desired)
    assert result.cost <= 1e-10 * result.target_cost
    assert not result.saturated
    # The command's wrench through the basis (not the solver's forms) is the desired one.
    command = np.zeros((len(SOURCES), 3), dtype=complex)
    command[result.source_index] = rotating_phasor(result.dipole_strength, result.omega_hat)
    got = inverse.wrench_model.wrench(POSITION, rotation, command.reshape(-1), theta)
    np.testing.assert_allclose(got, desired, rtol=1e-5, atol=1e-8 * np.abs(desired).max())


def test_isotropic_tensor_commands_act_as_the_dipole_order_sphere():
    alpha = polarizability(0.02, 5.8e7, 15.0)
    theta = tensor_response.sphere_parameters(alpha)
    model = InverseModel(SOURCES, WEIGHTS, max_dipole=60.0, frequency_hz=15.0)
    result = TensorInverse(model, 1).one_source(
        POSITION, _rotation(4), theta, np.array([1e-5, -2e-5, 0.0, 0.0, 0.0, 1e-7])
    )
    sphere = DipoleOrderModel(SOURCES, 0.02, 5.8e7, 15.0)
    command = np.zeros((len(SOURCES), 3), dtype=complex)
    command[result.source_index] = rotating_phasor(result.dipole_strength, result.omega_hat)
    expected = quadratic_wrench(sphere.wrench_matrices(POSITION), command.reshape(-1))
    np.testing.assert_allclose(result.wrench, expected, rtol=1e-8, atol=1e-12)


def test_superposed_command_wrench_is_its_phasors_wrench():
    model = InverseModel(SOURCES, WEIGHTS, max_dipole=60.0, frequency_hz=15.0)
    inverse = TensorInverse(model, 1)
    theta, rotation = _theta(1, 5), _rotation(6)
    desired = np.array([2e-5, 1e-5, 0.0, 0.0, 0.0, 2e-7])
    result = inverse.superposed(POSITION, rotation, theta, desired)
    got = inverse.wrench_model.wrench(POSITION, rotation, result.phasors.reshape(-1), theta)
    np.testing.assert_allclose(got, result.wrench, rtol=1e-6, atol=1e-9 * np.abs(got).max())
    # Better than doing nothing.
    assert result.cost < result.target_cost
