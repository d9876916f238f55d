"""The tensor identification (``estimation.tensor_identification``, ``TensorEstimator``) on
trajectories simulated here, independently of the estimator's code path: a tank raft carrying an
anisotropic body (a chosen tensor, not a sphere), with drag, pushed by random held commands; and the same in free flight (no drag).

* With drag the response and the mass are identified (the drag sets the scale).
* Without drag only the response over the mass is: theta / m matches, theta alone need not.
* The system files each interval with the command that drove it, refuses invalid commands, and with
  ``enabled=False`` outputs its prior; the same commands as superposed phasors give the same estimate.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from eddy_drake.common import layouts, rotations
from eddy_drake.common.layouts import STATE_SIZE
from eddy_drake.estimation import tensor_identification as ti
from eddy_drake.physics import tensor_response
from eddy_drake.physics.dynamics import PAPER_DRAG, drag_wrench
from eddy_drake.physics.objects import RAFT_MASS_MATRIX_DIAGONAL
from eddy_drake.physics.physics_model import polarizability
from eddy_drake.physics.sources import tank_layout
from eddy_drake.physics.superposition import rotating_phasor
from eddy_drake.physics.wrench_model import angles_from_omega_hat, omega_hat_from_angles
from eddy_drake.systems.tensor_estimator import TensorEstimator

PERIOD = 0.1
SOURCES = tank_layout().positions
PLANAR = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1.0])
TRUE_MASS = np.array([0.3, 2e-4, 2e-4, 3e-4])  # m, I_x, I_y, I_z of the body alone
WEIGHTS = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1e-3]) / 1e-4**2


def true_theta():
    """A body that is not a sphere: the copper sphere's tensor, stretched along body x and
    turned about z, with an off-diagonal loss term."""
    alpha = polarizability(0.03, 5.8e7, 20.0)
    matrix = np.conj(alpha) / tensor_response.LENGTH_SCALE**3 * np.diag([1.6, 0.8, 1.0])
    matrix[0, 1] = matrix[1, 0] = 0.3 * matrix[2, 2] * (1 + 0.5j)
    return tensor_response.parameters_of_matrix(matrix)


def simulate(seed, samples, drag):
    """(states (K, 13), commands (K, 6)): commands[k] computed at t_k, held over [t_k, t_k+1).

    One explicit Euler step per period: the discretisation the estimator assumes (the wrench
    and the drag at the start of the interval), so the data hold no model error and the
    identification must be exact up to the prior's pull."""
    rng = np.random.default_rng(seed)
    model = tensor_response.TensorResponseModel(SOURCES, 1)
    theta = true_theta()
    added = RAFT_MASS_MATRIX_DIAGONAL if drag else np.zeros(6)
    mass = added + ti.mass_diagonal(TRUE_MASS)
    position, yaw, velocity = np.array([0.004, -0.006, 0.0]), 0.3, np.zeros(6)
    states, commands = [], []
    axes = rng.normal(size=(samples, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    sources = rng.integers(len(SOURCES), size=samples)
    draws = zip(sources, axes, rng.uniform(20.0, 40.0, samples), strict=True)
    for k, (source, axis, dipole) in enumerate(draws):
        state = np.zeros(STATE_SIZE)
        state[0:3], state[7:13] = position, velocity
        state[3:7] = rotations.quaternion_from_yaw(yaw)
        states.append(state)
        psi, xi = angles_from_omega_hat(axis)
        commands.append([source, dipole, psi, xi, 1.0, k * PERIOD])
        phasors = np.zeros((len(SOURCES), 3), dtype=complex)
        phasors[source] = rotating_phasor(dipole, axis)
        rotation = rotations.quaternion_to_matrix(rotations.quaternion_from_yaw(yaw))
        wrench = model.wrench(position, rotation, phasors.reshape(-1), theta)
        if drag:
            wrench = wrench + drag_wrench(velocity, PAPER_DRAG)
        position = position + PERIOD * velocity[:3]
        yaw += PERIOD * velocity[5]
        velocity = velocity + PERIOD * PLANAR * wrench / mass
    return np.array(states), np.array(commands)


def make_spec(drag, prior_weight=1e-3, horizon=1, estimate_mass=True, prior_mass=None):
    alpha = polarizability(0.02, 5.8e7, 20.0)
    return ti.TensorSpec(
        order=1,
        prior_theta=tensor_response.sphere_parameters(alpha),
        prior_mass=np.array([0.2, 1e-4, 1e-4, 1e-4]) if prior_mass is None else prior_mass,
        added_mass_diagonal=RAFT_MASS_MATRIX_DIAGONAL if drag else np.zeros(6),
        drag=PAPER_DRAG if drag else None,
        weights=WEIGHTS,
        prior_weight=prior_weight,
        mass_prior_weight=prior_weight,
        memory_samples=1e6,
        acceleration_horizon=horizon,
        estimate_mass=estimate_mass,
    )


def replay(estimator, states, commands, command_of=None):
    """Sample k (the state at t_k, the command computed at t_{k-1}) to the update at t_k; returns
    the final ``tensor_parameters`` and the context."""
    simulator = Simulator(estimator)
    context = simulator.get_mutable_context()
    for k in range(len(states)):
        estimator.GetInputPort("estimated_state").FixValue(context, states[k])
        command = commands[k - 1] if k > 0 else commands[0]
        if command_of is not None:
            command = command_of(k, command)
        estimator.GetInputPort("command").FixValue(context, command)
        if k == 0:
            simulator.Initialize()
        simulator.AdvanceTo((k + 1) * PERIOD)
    return estimator.GetOutputPort("tensor_parameters").Eval(context).copy(), context


def _theta_error(theta, expected):
    """The largest error relative to the largest entry (entries near zero have no relative
    error of their own)."""
    return np.max(np.abs(theta - expected)) / np.max(np.abs(expected))


@pytest.fixture(scope="module")
def tank_run():
    return simulate(1, 400, drag=True)


@pytest.mark.slow
def test_with_drag_the_response_and_the_mass_are_identified(tank_run):
    states, commands = tank_run
    spec = make_spec(drag=True)
    estimator = TensorEstimator(SOURCES, spec, period_s=PERIOD)
    parameters, _ = replay(estimator, states, commands)
    theta = parameters[layouts.tensor_theta(spec.theta_count)]
    mass = parameters[layouts.tensor_mass(spec.theta_count)]
    # What the tank excites: every entry that moves x, y or yaw (not all of a 3-D tensor).
    assert abs(mass[0] - TRUE_MASS[0]) < 5e-3 * TRUE_MASS[0]
    assert abs(mass[3] - TRUE_MASS[3]) < 5e-3 * TRUE_MASS[3]
    # I_x, I_y are never excited in the plane: they stay at the prior.
    np.testing.assert_allclose(mass[1:3], spec.prior_mass[1:3], rtol=1e-3)
    model = tensor_response.TensorResponseModel(SOURCES, 1)
    # The planar wrench of the identified tensor matches the true one at new configurations.
    held_out_states, held_out_commands = simulate(2, 40, drag=True)
    for state, command in zip(held_out_states, held_out_commands, strict=True):
        rotation = rotations.quaternion_to_matrix(state[3:7])
        phasors = np.zeros((len(SOURCES), 3), dtype=complex)
        axis = omega_hat_from_angles(command[2], command[3])
        phasors[int(command[0])] = rotating_phasor(command[1], axis)
        true = model.wrench(state[:3], rotation, phasors.reshape(-1), true_theta()) * PLANAR
        fitted = model.wrench(state[:3], rotation, phasors.reshape(-1), theta) * PLANAR
        assert np.linalg.norm(fitted - true) < 5e-3 * np.linalg.norm(true)


@pytest.mark.slow
def test_with_the_mass_held_the_response_is_identified(tank_run):
    states, commands = tank_run
    spec = make_spec(drag=True, estimate_mass=False, prior_mass=TRUE_MASS)
    parameters, _ = replay(TensorEstimator(SOURCES, spec, period_s=PERIOD), states, commands)
    np.testing.assert_array_equal(parameters[layouts.tensor_mass(12)], TRUE_MASS)
    # The planar part of theta: every direction the tank's rows see, to the prior's pull.
    model = tensor_response.TensorResponseModel(SOURCES, 1)
    state, command = states[-1], commands[-1]
    phasors = np.zeros((len(SOURCES), 3), dtype=complex)
    phasors[int(command[0])] = rotating_phasor(command[1], omega_hat_from_angles(*command[2:4]))
    rotation = rotations.quaternion_to_matrix(state[3:7])
    true = model.wrench(state[:3], rotation, phasors.reshape(-1), true_theta()) * PLANAR
    theta = parameters[layouts.tensor_theta(12)]
    fitted = model.wrench(state[:3], rotation, phasors.reshape(-1), theta) * PLANAR
    assert np.linalg.norm(fitted - true) < 5e-3 * np.linalg.norm(true)


def test_without_drag_only_the_response_over_the_mass_is_identified():
    states, commands = simulate(3, 300, drag=False)
    spec = make_spec(drag=False, prior_weight=1e-6)
    parameters, _ = replay(TensorEstimator(SOURCES, spec, period_s=PERIOD), states, commands)
    theta = parameters[layouts.tensor_theta(spec.theta_count)]
    mass = parameters[layouts.tensor_mass(spec.theta_count)]
    # The ratio is right to the fit's accuracy; the scale is the prior's, not the truth's.
    ratio, true_ratio = theta / mass[0], true_theta() / TRUE_MASS[0]
    assert _theta_error(ratio, true_ratio) < 1e-6
    assert abs(mass[0] - TRUE_MASS[0]) > 0.1 * TRUE_MASS[0]


def test_horizon_samples_identify_too(tank_run):
    states, commands = tank_run
    spec = make_spec(drag=True, horizon=5)
    parameters, _ = replay(TensorEstimator(SOURCES, spec, period_s=PERIOD), states, commands)
    mass = parameters[layouts.tensor_mass(spec.theta_count)]
    assert abs(mass[0] - TRUE_MASS[0]) < 5e-3 * TRUE_MASS[0]


def test_invalid_or_stale_commands_leave_the_prior(tank_run):
    states, commands = tank_run
    spec = make_spec(drag=True)

    def invalid(k, command):
        command = np.array(command)
        command[layouts.COMMAND_VALID] = 0.0
        return command

    def stale(k, command):  # stamped two periods back: not the command of this interval
        command = np.array(command)
        command[layouts.COMMAND_TIME] -= PERIOD
        return command

    for change in (invalid, stale):
        estimator = TensorEstimator(SOURCES, spec, period_s=PERIOD)
        parameters, context = replay(estimator, states[:60], commands[:60], change)
        np.testing.assert_array_equal(parameters, spec.prior)
        information = estimator.GetOutputPort("information").Eval(context)
        assert np.isnan(information).all()


def test_disabled_estimator_outputs_its_prior_and_constants(tank_run):
    states, commands = tank_run
    spec = make_spec(drag=True)
    estimator = TensorEstimator(
        SOURCES,
        spec,
        period_s=PERIOD,
        enabled=False,
        sphere_parameters=(0.01, 3e7),
        density=2700,
    )
    parameters, context = replay(estimator, states[:20], commands[:20])
    np.testing.assert_array_equal(parameters, spec.prior)
    np.testing.assert_array_equal(
        estimator.GetOutputPort("object_parameters").Eval(context), [0.01, 3e7]
    )
    assert estimator.GetOutputPort("object_density").Eval(context)[0] == 2700


def test_information_rises_with_excitation(tank_run):
    states, commands = tank_run
    spec = make_spec(drag=True)
    estimator = TensorEstimator(SOURCES, spec, period_s=PERIOD)
    _, strong = replay(estimator, states[:80], commands[:80])

    def weak(k, command):
        command = np.array(command)
        command[layouts.COMMAND_DIPOLE] *= 0.1
        return command

    faint_estimator = TensorEstimator(SOURCES, spec, period_s=PERIOD)
    _, faint = replay(faint_estimator, states[:80], commands[:80], weak)
    # The data are the same motion explained by a 100x weaker wrench basis: in relative units the
    # information of the faint commands is lower.
    first = estimator.GetOutputPort("information").Eval(strong)
    second = faint_estimator.GetOutputPort("information").Eval(faint)
    assert first[0] > 0.0 and second[1] < first[1]


def test_spec_errors_name_the_field():
    with pytest.raises(ValueError, match="prior_theta"):
        ti.TensorSpec(order=1, prior_theta=np.zeros(5), prior_mass=np.ones(4))
    with pytest.raises(ValueError, match="prior_mass"):
        ti.TensorSpec(order=1, prior_theta=np.zeros(12), prior_mass=[1.0, 0.0, 1.0, 1.0])


@pytest.mark.slow
def test_superposed_commands_identify_as_one_source_ones(tank_run):
    """The same run fed as ``phasor_command`` (each one-source command as its phasors): the
    estimate is the one-source estimate to rounding (the basis sees the same phasors)."""
    states, commands = tank_run
    spec = make_spec(drag=True)
    one_source, _ = replay(TensorEstimator(SOURCES, spec, period_s=PERIOD), states, commands)
    estimator = TensorEstimator(SOURCES, spec, period_s=PERIOD, phasor_sources=True)
    simulator = Simulator(estimator)
    context = simulator.get_mutable_context()
    count = len(SOURCES)
    for k in range(len(states)):
        command = commands[k - 1] if k > 0 else commands[0]
        phasors = np.zeros((count, 3), dtype=complex)
        axis = omega_hat_from_angles(command[2], command[3])
        phasors[int(command[0])] = rotating_phasor(command[1], axis)
        vector = np.zeros(layouts.phasor_command_size(count))
        vector[: layouts.PHASOR_WIDTH * count] = layouts.pack_phasors(phasors)
        vector[layouts.phasor_command_valid(count)] = 1.0
        vector[layouts.phasor_command_time(count)] = command[5]
        estimator.GetInputPort("estimated_state").FixValue(context, states[k])
        estimator.GetInputPort("command").FixValue(context, np.zeros(layouts.COMMAND_SIZE))
        estimator.GetInputPort("phasor_command").FixValue(context, vector)
        if k == 0:
            simulator.Initialize()
        simulator.AdvanceTo((k + 1) * PERIOD)
    superposed = estimator.GetOutputPort("tensor_parameters").Eval(context)
    np.testing.assert_allclose(superposed, one_source, rtol=1e-9, atol=1e-12)
