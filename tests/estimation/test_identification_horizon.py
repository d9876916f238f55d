"""ModelSpec.acceleration_horizon (windows of n pairs in Eqs. 20-21) and the estimator's warm-up.

With horizon n, every run of n consecutive usable pairs k..k+n-1 is one sample: the observed
acceleration (v[k+n] - v[k]) / (n dt) against the mean of the n per-pair predictions
M^-1 (w(x[j]) + drag(v[j])).  The expected values here are computed sample by sample with the
public, validated ``sphere_wrench`` and ``drag_wrench`` and the solid-sphere mass written out, on
hand-built data; the windows are listed by hand.  ``AdaptiveEstimator(start_time_s=...)`` must
record samples but leave the parameters untouched before ``start_time_s``.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from eddy_drake.common.layouts import STATE_SIZE
from eddy_drake.estimation.data import IdentificationData, ModelSpec, from_scaled, to_scaled
from eddy_drake.estimation.losses import acceleration_loss, prepare_batch, wrench_loss
from eddy_drake.estimation.online import OnlineOptions, online_step
from eddy_drake.physics.dynamics import PAPER_DRAG, drag_wrench
from eddy_drake.physics.objects import RAFT_MASS_MATRIX_DIAGONAL
from eddy_drake.physics.sources import tank_layout
from eddy_drake.physics.wrench_model import angles_from_omega_hat, sphere_wrench
from eddy_drake.systems.adaptive_estimator import SAMPLE_COUNT, AdaptiveEstimator

DT = 0.5
DENSITY = 8940.0
SOURCES = tank_layout().positions
WEIGHTS = np.array([1.0, 2.0, 0.5, 3.0, 1.5, 0.7])  # all six, unequal, so no component hides
PARAMS = (0.02, 5.8e7)


def hand_data(samples=16, seed=3):
    """Arbitrary states and commands (the losses do not need them to obey the dynamics)."""
    rng = np.random.default_rng(seed)
    positions = np.column_stack(
        [rng.uniform(-0.04, 0.04, samples), rng.uniform(-0.04, 0.04, samples), np.zeros(samples)]
    )
    velocities = np.column_stack(
        [rng.normal(0, 1e-3, (samples, 3)), rng.normal(0, 1e-2, (samples, 3))]
    )
    axes = rng.normal(size=(samples, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return IdentificationData(
        positions,
        velocities,
        SOURCES[rng.integers(len(SOURCES), size=samples)],
        axes,
        rng.uniform(10.0, 40.0, samples),
        np.ones(samples, bool),
        DT,
    )


def spec(horizon, loss="acceleration"):
    return ModelSpec(
        density=DENSITY,
        added_mass_diagonal=RAFT_MASS_MATRIX_DIAGONAL,
        drag=PAPER_DRAG,
        weights=WEIGHTS,
        loss=loss,
        acceleration_horizon=horizon,
    )


def hand_mass(radius):
    mass = 4.0 / 3.0 * np.pi * radius**3 * DENSITY
    return RAFT_MASS_MATRIX_DIAGONAL + np.repeat([mass, 0.4 * mass * radius**2], 3)


def hand_force(data, k, params):
    """w(x[k], lambda, eta[k]) + drag(v[k]) for pair k, with the public model."""
    wrench = sphere_wrench(
        data.positions[k] - data.source_positions[k],
        data.omega_hats[k],
        data.dipole_strengths[k],
        *params,
    )
    return wrench + drag_wrench(data.velocities[k], PAPER_DRAG)


def hand_loss(data, params, horizon, starts, loss="acceleration"):
    """Sum over the windows starting at ``starts`` of the horizon-n residual, Q-weighted."""
    mass = hand_mass(params[0])
    total = 0.0
    for k in starts:
        observed = (data.velocities[k + horizon] - data.velocities[k]) / (horizon * DT)
        forces = np.array([hand_force(data, j, params) for j in range(k, k + horizon)])
        if loss == "acceleration":
            residual = observed - np.mean(forces / mass, axis=0)
        else:
            residual = mass * observed - np.mean(forces, axis=0)
        total += float(np.sum(WEIGHTS * residual**2))
    return total


@pytest.mark.parametrize("horizon", [2, 3, 5])
def test_window_accelerations_are_the_long_differences(horizon):
    data = hand_data()
    batch = prepare_batch(data, spec(horizon))
    starts = range(data.size - horizon)  # every sample valid: windows start at 0 .. K-1-n
    expected = [
        (data.velocities[k + horizon] - data.velocities[k]) / (horizon * DT) for k in starts
    ]
    assert batch.count == len(starts)
    np.testing.assert_allclose(batch.accelerations, expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("loss", ["acceleration", "wrench"])
@pytest.mark.parametrize("horizon", [2, 4])
def test_window_prediction_is_the_mean_of_the_per_pair_predictions(horizon, loss):
    data = hand_data()
    starts = range(data.size - horizon)
    function = acceleration_loss if loss == "acceleration" else wrench_loss
    for params in [PARAMS, (0.013, 2.1e7)]:
        value = function(params, data, spec(horizon, loss)).value
        assert value == pytest.approx(hand_loss(data, params, horizon, starts, loss), rel=1e-9)
    # The test can tell the mean of the predictions from the prediction at the window's start.
    mass = hand_mass(PARAMS[0])
    start_only = sum(
        float(
            np.sum(
                WEIGHTS
                * (
                    (data.velocities[k + horizon] - data.velocities[k]) / (horizon * DT)
                    - hand_force(data, k, PARAMS) / mass
                )
                ** 2
            )
        )
        for k in starts
    )
    mean_loss = hand_loss(data, PARAMS, horizon, starts)
    assert abs(start_only - mean_loss) > 1e-3 * mean_loss


def test_windows_never_straddle_an_unusable_pair():
    data = hand_data(samples=16)
    positions = data.positions.copy()
    positions[6] = np.nan  # state 6 unusable: pairs (5, 6) and (6, 7) drop out
    dipoles = data.dipole_strengths.copy()
    dipoles[11] = np.inf  # garbage in an invalid command: pair (11, 12) drops out
    command_valid = np.ones(16, bool)
    command_valid[11] = False
    broken = IdentificationData(
        positions,
        data.velocities,
        data.source_positions,
        data.omega_hats,
        dipoles,
        data.valid,
        DT,
        command_valid,
    )
    # Usable pairs: 0-4, 7-10, 12-14.  Runs of 3: starting at 0, 1, 2 | 7, 8 | 12.
    starts = [0, 1, 2, 7, 8, 12]
    batch = prepare_batch(broken, spec(3))
    assert batch.count == len(starts)
    expected = [(data.velocities[k + 3] - data.velocities[k]) / (3 * DT) for k in starts]
    np.testing.assert_allclose(batch.accelerations, expected, rtol=1e-12, atol=1e-15)
    value = acceleration_loss(PARAMS, broken, spec(3)).value
    assert np.isfinite(value)
    assert value == pytest.approx(hand_loss(broken, PARAMS, 3, starts), rel=1e-9)
    # A run of 5 exists only in 0-4: one window.
    assert prepare_batch(broken, spec(5)).count == 1


def test_a_horizon_longer_than_every_run_gives_an_empty_batch_and_no_step():
    data = hand_data(samples=8)
    valid = np.ones(8, bool)
    valid[4] = False  # runs of usable pairs: 0-2 and 5-6
    data = IdentificationData(
        data.positions,
        data.velocities,
        data.source_positions,
        data.omega_hats,
        data.dipole_strengths,
        valid,
        DT,
    )
    assert prepare_batch(data, spec(4)).count == 0
    assert acceleration_loss(PARAMS, data, spec(4)).value == 0.0
    params, momentum, info = online_step(
        np.array(PARAMS), np.zeros(2), data, spec(4), OnlineOptions()
    )
    np.testing.assert_array_equal(params, PARAMS)
    assert info.pairs == 0


def test_horizon_one_is_eq_20_as_written():
    data = hand_data()
    pairs = range(data.size - 1)
    for one in [
        spec(1),
        ModelSpec(
            density=DENSITY,
            added_mass_diagonal=RAFT_MASS_MATRIX_DIAGONAL,
            drag=PAPER_DRAG,
            weights=WEIGHTS,
        ),
    ]:
        assert one.acceleration_horizon == 1
        batch = prepare_batch(data, one)
        np.testing.assert_allclose(
            batch.accelerations, np.diff(data.velocities, axis=0) / DT, rtol=1e-12, atol=1e-15
        )
        mass = hand_mass(PARAMS[0])
        eq_20 = sum(
            float(
                np.sum(
                    WEIGHTS
                    * (
                        (data.velocities[k + 1] - data.velocities[k]) / DT
                        - hand_force(data, k, PARAMS) / mass
                    )
                    ** 2
                )
            )
            for k in pairs
        )
        assert acceleration_loss(PARAMS, data, one).value == pytest.approx(eq_20, rel=1e-9)


def test_horizon_gradient_matches_finite_differences():
    data = hand_data()
    horizon_spec = spec(3)
    z = to_scaled(PARAMS)
    gradient = acceleration_loss(PARAMS, data, horizon_spec).gradient
    step = 1e-7
    numeric = []
    for i in range(2):
        offset = np.zeros(2)
        offset[i] = step
        plus = acceleration_loss(from_scaled(z + offset), data, horizon_spec).value
        minus = acceleration_loss(from_scaled(z - offset), data, horizon_spec).value
        numeric.append((plus - minus) / (2 * step))
    np.testing.assert_allclose(gradient, numeric, rtol=1e-5)


def test_a_horizon_below_one_is_rejected_by_name():
    with pytest.raises(ValueError, match="acceleration_horizon"):
        ModelSpec(acceleration_horizon=0)


# ---------------------------------------------------------------------------------------------
# AdaptiveEstimator(start_time_s=...): the warm-up.
# ---------------------------------------------------------------------------------------------

PERIOD = 0.1
PLANAR = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1.0])


def tank_motion(samples, seed=5, substeps=10):
    """The copper sphere (r = 0.02 m) in the raft with drag under random held commands at 10 Hz.

    Returns (states (K, 13), commands (K, 6)); commands[k] is computed at t_k, held over
    [t_k, t_k+1).
    """
    rng = np.random.default_rng(seed)
    mass = hand_mass(0.02)
    position = np.array([0.005, -0.004, 0.0])
    velocity = np.zeros(6)
    states, commands = [], []
    for k in range(samples):
        source = int(rng.integers(len(SOURCES)))
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        dipole = rng.uniform(25.0, 40.0)
        state = np.zeros(STATE_SIZE)
        state[0:3], state[3], state[7:13] = position, 1.0, velocity
        states.append(state)
        psi, xi = angles_from_omega_hat(axis)
        commands.append([source, dipole, psi, xi, 1.0, k * PERIOD])
        for _ in range(substeps):
            force = sphere_wrench(position - SOURCES[source], axis, dipole, 0.02, 5.8e7)
            force = force + drag_wrench(velocity, PAPER_DRAG)
            velocity = velocity + PERIOD / substeps * PLANAR * force / mass
            position = position + PERIOD / substeps * velocity[:3]
    return np.array(states), np.array(commands)


def replay_with_counts(estimator, states, commands):
    """Update k reads state k and the command computed at t_{k-1} (a sample-and-hold controller
    updated at the same instants).  Returns the parameters and sample counts after each update."""
    simulator = Simulator(estimator)
    context = simulator.get_mutable_context()
    history, counts = [], []
    for k in range(len(states)):
        estimator.GetInputPort("estimated_state").FixValue(context, states[k])
        estimator.GetInputPort("command").FixValue(context, commands[max(k - 1, 0)])
        if k == 0:
            simulator.Initialize()
        simulator.AdvanceTo((k + 1) * PERIOD)  # the update at t_k runs, the one at t_k+1 waits
        history.append(estimator.GetOutputPort("object_parameters").Eval(context).copy())
        counts.append(estimator.optimizer_state(context)[SAMPLE_COUNT])
    return np.array(history), np.array(counts)


def warm_up_estimator(start_time_s, horizon=2, batch_size=8):
    tank = ModelSpec(
        density=DENSITY,
        added_mass_diagonal=RAFT_MASS_MATRIX_DIAGONAL,
        drag=PAPER_DRAG,
        weights=np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1e-3]),
        acceleration_horizon=horizon,
    )
    return AdaptiveEstimator(
        SOURCES,
        tank,
        OnlineOptions(use_prior=False),
        (0.01, 5.8e7),
        period_s=PERIOD,
        batch_size=batch_size,
        start_time_s=start_time_s,
    )


def test_no_parameter_step_before_the_start_time_and_steps_after():
    states, commands = tank_motion(30)
    start = 1.55  # between the updates at 1.5 s and 1.6 s
    history, counts = replay_with_counts(warm_up_estimator(start), states, commands)
    times = PERIOD * np.arange(len(states))
    before = times < start
    np.testing.assert_array_equal(history[before], np.tile([0.01, 5.8e7], (before.sum(), 1)))
    assert np.any(history[~before] != [0.01, 5.8e7])
    # The warm-up still records samples: the buffer (batch_size + horizon = 10 rows) is full
    # before the first step.
    np.testing.assert_array_equal(counts[:10], np.arange(1, 11))
    assert np.all(counts[before][9:] == 10)
    # Without the warm-up the same data move the parameters before 1.55 s: the check above bites.
    early, _ = replay_with_counts(warm_up_estimator(0.0), states, commands)
    assert np.any(early[before] != [0.01, 5.8e7])
