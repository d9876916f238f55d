"""AdaptiveEstimator in a Simulator: bounds, the disabled baseline, determinism, invalid commands,
and convergence toward a predictive fit on a trajectory of a known sphere."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from eddy_drake.common.layouts import COMMAND_SIZE, STATE_SIZE
from eddy_drake.estimation.buffers import data_from_buffer
from eddy_drake.estimation.data import IdentificationData, ModelSpec
from eddy_drake.estimation.losses import acceleration_loss, prepare_batch
from eddy_drake.estimation.online import OnlineOptions
from eddy_drake.physics.dynamics import PAPER_DRAG, drag_wrench
from eddy_drake.physics.objects import RAFT_MASS_MATRIX_DIAGONAL
from eddy_drake.physics.sources import tank_layout
from eddy_drake.physics.wrench_model import angles_from_omega_hat, sphere_wrench
from eddy_drake.systems.adaptive_estimator import (
    ACCEPTED_STEPS,
    LAST_LOSS,
    SAMPLE_COUNT,
    AdaptiveEstimator,
)

PERIOD = 0.1
SOURCES = tank_layout().positions
TRUE_RADIUS = 0.02
TRUE_CONDUCTIVITY = 5.8e7
PLANAR = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1.0])


def tank_spec():
    return ModelSpec(
        density=8940.0,
        added_mass_diagonal=RAFT_MASS_MATRIX_DIAGONAL,
        drag=PAPER_DRAG,
        weights=np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1e-3]),
    )


def make_estimator(enabled=True, initial=(0.01, 5.8e7), options=None):
    return AdaptiveEstimator(
        SOURCES,
        tank_spec(),
        options or OnlineOptions(),
        initial,
        period_s=PERIOD,
        batch_size=25,
        enabled=enabled,
    )


def state_vector(position, velocity):
    state = np.zeros(STATE_SIZE)
    state[0:3] = position
    state[3] = 1.0
    state[7:13] = velocity
    return state


def command_vector(source, dipole, axis, valid, stamp):
    psi, xi = angles_from_omega_hat(axis)
    return np.array([source, dipole, psi, xi, float(valid), stamp])


def tank_trajectory(seed, samples, substeps=20):
    """The tank: r = 0.02 m copper in the raft, drag, random held commands.

    Returns (states (K, 13), commands (K, 6), axes (K, 3)); commands[k] is what the controller
    computed at t_k and held during [t_k, t_k+1), about the unit axis axes[k].
    """
    rng = np.random.default_rng(seed)
    mass = RAFT_MASS_MATRIX_DIAGONAL + np.repeat(
        [4 / 3 * np.pi * TRUE_RADIUS**3 * 8940.0, 0.4 * 4 / 3 * np.pi * TRUE_RADIUS**5 * 8940.0], 3
    )
    position = np.array([0.004, -0.006, 0.0])
    velocity = np.zeros(6)
    states, commands, axes = [], [], []
    for k in range(samples):
        source = int(rng.integers(len(SOURCES)))
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        dipole = rng.uniform(20.0, 40.0)
        states.append(state_vector(position, velocity))
        commands.append(command_vector(source, dipole, axis, True, k * PERIOD))
        axes.append(axis)
        for _ in range(substeps):
            wrench = sphere_wrench(
                position - SOURCES[source], axis, dipole, TRUE_RADIUS, TRUE_CONDUCTIVITY
            )
            wrench = wrench + drag_wrench(velocity, PAPER_DRAG)
            velocity = velocity + PERIOD / substeps * PLANAR * wrench / mass
            position = position + PERIOD / substeps * velocity[:3]
    return np.array(states), np.array(commands), np.array(axes)


def replay(estimator, states, commands):
    """Feeds sample k (state at t_k, and the command the controller computed at t_{k-1}, as a
    sample-and-hold controller updated at the same instants would show it) to the update at t_k.

    Returns the parameter output after every update, (K, 2), and the final context.
    """
    simulator = Simulator(estimator)
    context = simulator.get_mutable_context()
    state_port = estimator.GetInputPort("estimated_state")
    command_port = estimator.GetInputPort("command")
    output = estimator.GetOutputPort("object_parameters")
    history = []
    for k in range(len(states)):
        state_port.FixValue(context, states[k])
        command_port.FixValue(context, commands[k - 1] if k > 0 else commands[0])
        if k == 0:
            simulator.Initialize()  # handles the event at t = 0
        simulator.AdvanceTo((k + 1) * PERIOD)  # handles the event at t_k (the one at t_k+1 waits)
        history.append(output.Eval(context).copy())
    return np.array(history), context


def fixed_inputs_run(estimator, duration, command):
    simulator = Simulator(estimator)
    context = simulator.get_mutable_context()
    estimator.GetInputPort("estimated_state").FixValue(
        context, state_vector([0.01, -0.02, 0.0], [1e-4, 0.0, 0.0, 0.0, 0.0, 1e-3])
    )
    estimator.GetInputPort("command").FixValue(context, command)
    simulator.AdvanceTo(duration)
    return estimator.GetOutputPort("object_parameters").Eval(context).copy(), context


def test_ports_and_their_prerequisites():
    estimator = make_estimator()
    assert estimator.GetInputPort("estimated_state").size() == STATE_SIZE
    assert estimator.GetInputPort("command").size() == COMMAND_SIZE
    assert estimator.GetOutputPort("object_parameters").size() == 2
    # a state output port: no direct feedthrough from either input
    assert not estimator.HasAnyDirectFeedthrough()


def test_with_fixed_inputs_the_output_stays_in_the_bounds():
    # a constant state under a constant command: the data say "no acceleration" although the
    # command pushes, which drives the fit out of the box; without the prior it must stop on a face
    command = command_vector(0, 40.0, [0.0, 0.0, 1.0], True, 0.0)
    for options, duration in [
        (OnlineOptions(), 3.0),
        (OnlineOptions(use_prior=False), 30.0),
    ]:
        parameters, _ = fixed_inputs_run(make_estimator(options=options), duration, command)
        assert 0.001 <= parameters[0] <= 0.1
        assert 2e6 <= parameters[1] <= 8e7
    assert parameters[1] == pytest.approx(2e6, rel=1e-12)  # on the lower face, not beyond
    estimator = make_estimator()
    history, _ = replay(
        estimator, [state_vector([0.01, -0.02, 0.0], np.zeros(6))] * 40, [command] * 40
    )
    assert np.all(history[:, 0] >= 0.001) and np.all(history[:, 0] <= 0.1)
    assert np.all(history[:, 1] >= 2e6) and np.all(history[:, 1] <= 8e7)


def test_disabled_estimator_outputs_its_initial_parameters():
    estimator = make_estimator(enabled=False, initial=(0.02, 5.8e7))
    states, commands, axes = tank_trajectory(7, 30)
    history, _ = replay(estimator, states, commands)
    np.testing.assert_array_equal(history, np.tile([0.02, 5.8e7], (30, 1)))


def test_two_runs_are_identical():
    states, commands, axes = tank_trajectory(8, 40)
    first, _ = replay(make_estimator(), states, commands)
    second, _ = replay(make_estimator(), states, commands)
    np.testing.assert_array_equal(first, second)
    assert np.any(first[-1] != first[0])


def test_invalid_commands_do_not_change_the_parameters():
    states, commands, axes = tank_trajectory(9, 30)
    invalid = commands.copy()
    invalid[:, 4] = 0.0  # the controller flagged every command invalid
    estimator = make_estimator()
    history, context = replay(estimator, states, invalid)
    np.testing.assert_array_equal(history, np.tile([0.01, 5.8e7], (30, 1)))
    assert estimator.optimizer_state(context)[ACCEPTED_STEPS] == 0
    assert np.isnan(estimator.optimizer_state(context)[LAST_LOSS])
    # unknown source indices and NaN states are skipped as well
    unknown = commands.copy()
    unknown[:, 0] = 7.0
    history, _ = replay(make_estimator(), states, unknown)
    np.testing.assert_array_equal(history[-1], [0.01, 5.8e7])
    nan_states = states.copy()
    nan_states[:, 7] = np.nan
    history, _ = replay(make_estimator(), nan_states, commands)
    np.testing.assert_array_equal(history[-1], [0.01, 5.8e7])


def test_the_buffer_pairs_each_interval_with_the_command_that_drove_it():
    states, commands, axes = tank_trajectory(10, 6)
    estimator = make_estimator()
    _, context = replay(estimator, states, commands)
    rows = estimator.sample_buffer(context)[-6:]
    data = data_from_buffer(rows, PERIOD)
    np.testing.assert_allclose(data.positions, states[:, 0:3])
    np.testing.assert_allclose(data.velocities, states[:, 7:13])
    # row k holds commands[k] (computed at t_k, read by the estimator at t_k+1)
    np.testing.assert_allclose(data.dipole_strengths[:-1], commands[:-1, 1])
    np.testing.assert_allclose(
        data.source_positions[:-1], SOURCES[commands[:-1, 0].astype(int)], atol=0
    )
    np.testing.assert_array_equal(data.command_valid, [True] * 5 + [False])
    assert estimator.optimizer_state(context)[SAMPLE_COUNT] == 6


@pytest.mark.slow
@pytest.mark.parametrize("method", ["gradient", "momentum"])
def test_on_a_known_sphere_the_parameters_move_toward_a_predictive_fit(method):
    states, commands, axes = tank_trajectory(11, 150)
    spec = tank_spec()
    estimator = make_estimator(options=OnlineOptions(method=method))
    history, _ = replay(estimator, states, commands)
    data = IdentificationData(
        states[:, 0:3],
        states[:, 7:13],
        SOURCES[commands[:, 0].astype(int)],
        axes,
        commands[:, 1],
        np.ones(len(states), bool),
        PERIOD,
    )
    batch = prepare_batch(data, spec)
    energy = np.sum(spec.weights * batch.accelerations**2)

    def error(params):
        return np.sqrt(acceleration_loss(params, batch, spec).value / energy)

    assert error([TRUE_RADIUS, TRUE_CONDUCTIVITY]) < 1e-3
    assert error(history[0]) > 0.5  # r = 0.01 m: the initial model explains little
    assert error(history[-1]) < 0.05
    assert abs(history[-1, 0] - TRUE_RADIUS) < abs(history[0, 0] - TRUE_RADIUS) / 5


def test_configuration_errors_name_the_argument():
    with pytest.raises(ValueError, match="initial_parameters"):
        make_estimator(initial=(0.5, 5.8e7))
    with pytest.raises(ValueError, match="period_s"):
        AdaptiveEstimator(SOURCES, tank_spec(), OnlineOptions(), (0.01, 5.8e7), period_s=0.0)
    with pytest.raises(ValueError, match="batch_size"):
        AdaptiveEstimator(
            SOURCES, tank_spec(), OnlineOptions(), (0.01, 5.8e7), period_s=0.1, batch_size=0
        )
