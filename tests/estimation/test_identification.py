"""Identification (Eqs. 19-25) against hand-computed losses, finite differences, simulated motion.

The data are generated here by integrating a sphere under random commands with the public,
validated ``sphere_wrench`` (semi-implicit Euler at 5 ms, sampled at a 0.1 s control period), so the
identification's factored wrench is checked against the model itself, not against its own output.
"""

import dataclasses

import numpy as np
import pytest

from eddy_drake.estimation.batch import batch_identify
from eddy_drake.estimation.buffers import data_from_buffer, empty_sample_buffer, record_sample
from eddy_drake.estimation.data import IdentificationData, ModelSpec, from_scaled, to_scaled
from eddy_drake.estimation.losses import (
    acceleration_loss,
    objective,
    prepare_batch,
    prior_loss,
    unit_magnitudes,
    wrench_loss,
)
from eddy_drake.estimation.online import OnlineOptions, online_step
from eddy_drake.physics.dynamics import PAPER_DRAG, drag_wrench
from eddy_drake.physics.objects import RAFT_MASS_MATRIX_DIAGONAL, sphere_mass_matrix_diagonal
from eddy_drake.physics.sources import equidistant_layout, tank_layout
from eddy_drake.physics.wrench_model import parameter_jacobian_unchecked, sphere_wrench

TRUE_RADIUS = 0.02
TRUE_CONDUCTIVITY = 5.8e7  # copper
COPPER_DENSITY = 8940.0
PERIOD = 0.1
PLANAR_MASK = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1.0])  # the tank: x, y, yaw move
PLANAR_WEIGHTS = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1e-3])
SPATIAL_WEIGHTS = np.array([1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3])


def simulate(seed, samples, *, planar, substeps=20, velocity_noise=0.0):
    """A sphere (r = 0.02 m copper) under random held commands; IdentificationData at 10 Hz.

    Planar: the tank (4 sources below, raft, Eq. 24 drag, only x, y, yaw move).  Otherwise 6-DOF
    in free space between six sources at 0.12 m (an octahedron).
    """
    rng = np.random.default_rng(seed)
    if planar:
        sources = tank_layout().positions
        mass = sphere_mass_matrix_diagonal(TRUE_RADIUS, COPPER_DENSITY) + RAFT_MASS_MATRIX_DIAGONAL
        mask = PLANAR_MASK
    else:
        sources = equidistant_layout(6, 0.12).positions
        mass = sphere_mass_matrix_diagonal(TRUE_RADIUS, COPPER_DENSITY)
        mask = np.ones(6)
    position = np.zeros(3)
    position[:2] = rng.uniform(-0.01, 0.01, 2)
    velocity = np.zeros(6)
    h = PERIOD / substeps
    rows = []
    for _ in range(samples):
        source = sources[rng.integers(len(sources))]
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        dipole = rng.uniform(20.0, 40.0)
        rows.append((position.copy(), velocity.copy(), source, axis, dipole))
        for _ in range(substeps):
            wrench = sphere_wrench(position - source, axis, dipole, TRUE_RADIUS, TRUE_CONDUCTIVITY)
            if planar:
                wrench = wrench + drag_wrench(velocity, PAPER_DRAG)
            velocity = velocity + h * mask * wrench / mass
            position = position + h * velocity[:3]
    positions, velocities, source_positions, axes, dipoles = (
        np.array(c) for c in zip(*rows, strict=True)
    )
    if velocity_noise:
        scale = np.array([1.0, 1.0, 1.0, 100.0, 100.0, 100.0]) * (mask if planar else 1.0)
        velocities = velocities + velocity_noise * scale * rng.normal(size=velocities.shape)
    return IdentificationData(
        positions, velocities, source_positions, axes, dipoles, np.ones(samples, bool), PERIOD
    )


def tank_spec(**overrides):
    settings = dict(
        density=COPPER_DENSITY,
        added_mass_diagonal=RAFT_MASS_MATRIX_DIAGONAL,
        drag=PAPER_DRAG,
        weights=PLANAR_WEIGHTS,
    )
    settings.update(overrides)
    return ModelSpec(**settings)


def space_spec(**overrides):
    settings = dict(density=COPPER_DENSITY, weights=SPATIAL_WEIGHTS)
    settings.update(overrides)
    return ModelSpec(**settings)


def hand_residuals(params, data, spec, loss):
    """Eq. 20 / 21 residuals sample by sample with the public validated model, (P, 6)."""
    radius, conductivity = params
    sphere_mass = 4.0 / 3.0 * np.pi * radius**3 * spec.density
    sphere_inertia = 0.4 * sphere_mass * radius**2  # solid sphere, 2/5 m r^2
    mass = spec.added_mass_diagonal + np.repeat([sphere_mass, sphere_inertia], 3)
    residuals = []
    for k in range(data.size - 1):
        if not (data.valid[k] and data.valid[k + 1] and data.command_valid[k]):
            continue
        acceleration = (data.velocities[k + 1] - data.velocities[k]) / data.dt
        wrench = sphere_wrench(
            data.positions[k] - data.source_positions[k],
            data.omega_hats[k],
            data.dipole_strengths[k],
            radius,
            conductivity,
            frequency_hz=spec.frequency_hz,
            coefficients=spec.coefficients,
        )
        if spec.drag is not None:
            wrench = wrench + drag_wrench(data.velocities[k], spec.drag)
        if loss == "acceleration":
            residuals.append(acceleration - wrench / mass)
        else:
            residuals.append(mass * acceleration - wrench)
    return np.array(residuals).reshape(-1, 6)


def hand_loss(params, data, spec, loss):
    residuals = hand_residuals(params, data, spec, loss)
    return float(np.sum(spec.weights * residuals**2))


LOSS_FUNCTIONS = {"acceleration": acceleration_loss, "wrench": wrench_loss}


# ---------------------------------------------------------------------------------------------
# Losses and derivatives.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("loss", ["acceleration", "wrench"])
@pytest.mark.parametrize("world", ["space", "tank"])
def test_losses_match_a_sample_by_sample_hand_computation(loss, world, space_data, tank_data):
    data, spec = (space_data, space_spec()) if world == "space" else (tank_data, tank_spec())
    for params in ([0.02, 5.8e7], [0.007, 3e6], [0.08, 7.9e7]):
        expected = hand_loss(params, data, spec, loss)
        assert LOSS_FUNCTIONS[loss](params, data, spec).value == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize("params", [(0.02, 5.8e7), (0.003, 2.5e6), (0.09, 7.5e7)])
def test_unit_magnitudes_and_their_derivatives_match_the_models_parameter_jacobian(params):
    """At unit distance (rho_hat = e3) the model's wrench exposes each magnitude: omega_hat = e3
    gives (0, 0, F0, 0, 0, T0) and omega_hat = e1 gives (0, -Fphi, F90, -Ttheta, 0, 0)."""
    spec = space_spec(coefficients="experiment", frequency_hz=12.0)
    wrench, jacobian = parameter_jacobian_unchecked(
        np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]),
        np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
        1.0,
        params[0],
        params[1],
        12.0,
        spec.table,
    )
    rows, components, signs = [0, 0, 1, 1, 1], [2, 5, 2, 1, 3], np.array([1, 1, 1, -1, -1])
    values, d_values = unit_magnitudes(to_scaled(params), spec, derivatives=True)
    np.testing.assert_allclose(values, signs * wrench[rows, components], rtol=1e-12)
    expected = signs[:, None] * jacobian[rows, components] * np.array([1.0, 1e9])  # d/d(1e-9 sigma)
    np.testing.assert_allclose(d_values, expected, rtol=1e-10)


def test_prior_is_the_squared_distance_in_scaled_variables():
    spec = space_spec(prior_center=(0.05, 4e7))
    # (0.02 - 0.05)^2 + (0.058 - 0.040)^2 = 9e-4 + 3.24e-4
    evaluation = prior_loss([0.02, 5.8e7], spec)
    assert evaluation.value == pytest.approx(1.224e-3, rel=1e-12)
    np.testing.assert_allclose(evaluation.gradient, [2 * (0.02 - 0.05), 2 * (0.058 - 0.04)])
    np.testing.assert_allclose(evaluation.hessian, 2 * np.eye(2))
    # default: the middle of the paper's box, (0.0505 m, 4.1e7 S/m)
    np.testing.assert_allclose(space_spec().prior_center, (0.0505, 4.1e7))


def central_difference(function, z, step=1e-7):
    gradient = np.zeros(2)
    for j in range(2):
        offset = np.zeros(2)
        offset[j] = step
        gradient[j] = (function(z + offset) - function(z - offset)) / (2 * step)
    return gradient


@pytest.mark.parametrize("loss", ["acceleration", "wrench"])
@pytest.mark.parametrize("world", ["space", "tank"])
@pytest.mark.parametrize("params", [(0.015, 4e7), (0.03, 1e7), (0.004, 7e7)])
def test_gradients_match_finite_differences(loss, world, params, space_data, tank_data):
    data, spec = (space_data, space_spec()) if world == "space" else (tank_data, tank_spec())
    batch = prepare_batch(data, spec)
    z = to_scaled(params)
    function = LOSS_FUNCTIONS[loss]
    analytic = function(params, batch, spec).gradient
    numeric = central_difference(lambda zz: function(from_scaled(zz), batch, spec).value, z)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-9 * np.abs(numeric).max())


@pytest.mark.parametrize("loss", ["acceleration", "wrench"])
def test_gauss_newton_hessian_is_two_jt_q_j_of_the_hand_residuals(loss, tank_data):
    spec = tank_spec()
    params = np.array([0.015, 4e7])
    z = to_scaled(params)
    step = 1e-7
    jacobian = np.stack(
        [
            (
                hand_residuals(from_scaled(z + e), tank_data, spec, loss)
                - hand_residuals(from_scaled(z - e), tank_data, spec, loss)
            ).reshape(-1)
            / (2 * step)
            for e in np.eye(2) * step
        ],
        axis=-1,
    )
    weights = np.tile(spec.weights, len(jacobian) // 6)
    expected = 2 * jacobian.T @ (weights[:, None] * jacobian)
    hessian = LOSS_FUNCTIONS[loss](params, tank_data, spec).hessian
    np.testing.assert_allclose(hessian, expected, rtol=1e-5)


def test_objective_adds_the_weighted_prior_and_its_gradient(space_data):
    spec = space_spec()
    params = [0.015, 4e7]
    data_part = acceleration_loss(params, space_data, spec)
    prior = prior_loss(params, spec)
    total = objective(params, space_data, spec, prior_weight=0.3)
    assert total.value == pytest.approx(data_part.value + 0.3 * prior.value, rel=1e-12)
    np.testing.assert_allclose(total.gradient, data_part.gradient + 0.3 * prior.gradient)
    numeric = central_difference(
        lambda zz: objective(from_scaled(zz), space_data, spec, prior_weight=0.3).value,
        to_scaled(params),
    )
    np.testing.assert_allclose(total.gradient, numeric, rtol=1e-5)


def test_an_empty_batch_has_zero_loss(space_data):
    spec = space_spec()
    data = dataclasses.replace(space_data, valid=np.zeros(space_data.size, bool))
    evaluation = acceleration_loss([0.02, 5.8e7], data, spec)
    assert evaluation.value == 0.0
    np.testing.assert_array_equal(evaluation.gradient, 0.0)


def test_wrench_loss_prefers_a_vanishing_sphere_while_acceleration_loss_does_not():
    """§5.3 / Fig. 7: on the same data, L_w falls toward r -> 0 (its global minimum, since both w
    and M vanish) and its gradient points there below the true radius; L_a rises toward r -> 0
    and has its minimum at the true radius (sigma known)."""
    data = simulate(3, 40, planar=False, velocity_noise=1e-5)
    spec = space_spec()
    batch = prepare_batch(data, spec)
    radii = np.array([0.001, 0.002, 0.005, 0.01, 0.015, 0.02, 0.025, 0.03, 0.05, 0.1])
    l_a = np.array([acceleration_loss([r, 5.8e7], batch, spec).value for r in radii])
    l_w = np.array([wrench_loss([r, 5.8e7], batch, spec).value for r in radii])
    true_index = 5
    assert radii[np.argmin(l_a)] == TRUE_RADIUS
    assert np.all(np.diff(l_a[: true_index + 1]) < 0.0)  # L_a falls all the way to the truth
    assert l_a[0] > 100 * l_a[true_index]
    assert l_w[0] < l_w[true_index]  # the degenerate global minimum of L_w
    assert np.argmin(l_w) == 0
    below = radii[radii < 0.015]
    slopes = [wrench_loss([r, 5.8e7], batch, spec).gradient[0] for r in below]
    assert np.all(np.array(slopes) > 0.0)  # descent on L_w drives r to 0 from anywhere below


# ---------------------------------------------------------------------------------------------
# Batch identification (Eq. 22).
# ---------------------------------------------------------------------------------------------


def prediction_error(params, data, spec):
    """Q-weighted RMS of the acceleration residual relative to the observed accelerations."""
    batch = prepare_batch(data, spec)
    loss = acceleration_loss(params, batch, spec).value
    return np.sqrt(loss / np.sum(spec.weights * batch.accelerations**2))


def test_batch_identification_predicts_the_observed_accelerations_in_space(space_data):
    spec = space_spec()
    truth_error = prediction_error([TRUE_RADIUS, TRUE_CONDUCTIVITY], space_data, spec)
    # the truth is imperfect only because the object moves within a period (Eq. 20 uses x[k])
    assert truth_error < 1e-2
    for start in ([0.01, 5.8e7], [0.05, 2e7], [0.09, 7e7], [0.002, 3e6]):
        result = batch_identify(space_data, spec, start)
        assert result.converged
        assert prediction_error(result.params, space_data, spec) <= truth_error * (1 + 1e-6)
        # in 6-DOF all six components pin both parameters
        assert result.radius == pytest.approx(TRUE_RADIUS, rel=5e-3)
        assert result.conductivity == pytest.approx(TRUE_CONDUCTIVITY, rel=5e-2)
        np.testing.assert_allclose(result.history[0, :2], start)
        assert np.all(np.diff(result.history[:, 2]) <= 0.0)  # monotone descent


def test_batch_identification_in_the_tank_predicts_and_finds_r_when_sigma_is_known(tank_data):
    spec = tank_spec()
    truth_error = prediction_error([TRUE_RADIUS, TRUE_CONDUCTIVITY], tank_data, spec)
    results = [
        batch_identify(tank_data, spec, start)
        for start in ([0.01, 5.8e7], [0.002, 3e6], [0.03, 7.9e7])
    ]
    assert all(r.converged for r in results)
    # the paper's start (§5.5) reaches a fit as predictive as the truth; other starts may stop in
    # another basin (several parameter sets are nearly equivalent in 3-DOF), so: the best of them
    assert prediction_error(results[0].params, tank_data, spec) <= truth_error * (1 + 1e-6)
    best = min(results, key=lambda r: r.loss)
    assert prediction_error(best.params, tank_data, spec) <= truth_error * (1 + 1e-6)
    known_sigma = tank_spec(conductivity_bounds=(5.8e7 * (1 - 1e-9), 5.8e7 * (1 + 1e-9)))
    result = batch_identify(tank_data, known_sigma, [0.01, 5.8e7])
    assert result.radius == pytest.approx(TRUE_RADIUS, rel=1e-3)


def test_batch_identification_never_leaves_the_bounds(space_data):
    # the true r = 0.02 lies above this box: the optimum is on its upper face
    spec = space_spec(radius_bounds=(0.001, 0.015))
    result = batch_identify(space_data, spec, [0.015, 5.8e7])
    assert np.all(result.history[:, 0] <= 0.015)
    assert np.all(result.history[:, 0] >= 0.001)
    assert np.all(result.history[:, 1] >= 2e6) and np.all(result.history[:, 1] <= 8e7)
    assert result.radius == 0.015
    # and the lower face of sigma, pushed outward by data of a better conductor than allowed
    spec = space_spec(conductivity_bounds=(2e6, 1e7), radius_bounds=(0.0199, 0.0201))
    result = batch_identify(space_data, spec, [0.02, 1e7])
    assert np.all(result.history[:, 1] <= 1e7)
    assert result.conductivity == pytest.approx(1e7, rel=1e-12)


def test_the_prior_pulls_batch_identification_toward_its_centre(tank_data):
    spec = tank_spec(prior_center=(0.05, 4e7))
    plain = batch_identify(tank_data, spec, [0.02, 5.8e7])
    weight = 100.0  # far heavier than the data (L_a ~ 1e-6 here)
    strong = batch_identify(tank_data, spec, [0.02, 5.8e7], use_prior=True, prior_weight=weight)
    np.testing.assert_allclose(strong.params, (0.05, 4e7), rtol=1e-3)
    assert abs(plain.radius - 0.05) > abs(strong.radius - 0.05)
    # the optimum is stationary: the data's pull balances the prior's, g_data = -2 w (z - z_p)
    data_gradient = acceleration_loss(strong.params, tank_data, spec).gradient
    offset = to_scaled(strong.params) - to_scaled((0.05, 4e7))
    np.testing.assert_allclose(data_gradient, -2.0 * weight * offset, rtol=1e-3)


@pytest.mark.parametrize("corruption", [1e6, np.nan, np.inf])
def test_invalid_samples_are_skipped(corruption, tank_data):
    spec = tank_spec()
    valid = np.ones(tank_data.size, bool)
    valid[17] = False
    command_valid = np.ones(tank_data.size, bool)
    command_valid[30] = False  # the pair (30, 31) had no known command

    def with_sample_17(value):
        velocities = tank_data.velocities.copy()
        positions = tank_data.positions.copy()
        velocities[17] = value
        positions[17] = value
        dipoles = tank_data.dipole_strengths.copy()
        dipoles[30] = value
        return IdentificationData(
            positions,
            velocities,
            tank_data.source_positions,
            tank_data.omega_hats,
            dipoles,
            valid,
            PERIOD,
            command_valid,
        )

    clean, corrupted = with_sample_17(tank_data.velocities[17, 0]), with_sample_17(corruption)
    # pairs (16, 17), (17, 18) and (30, 31) are out: 49 - 3 = 46 remain
    assert len(corrupted.usable_pairs()) == 46
    assert 16 not in corrupted.usable_pairs() and 17 not in corrupted.usable_pairs()
    expected = hand_loss([0.015, 4e7], clean, spec, "acceleration")
    assert acceleration_loss([0.015, 4e7], corrupted, spec).value == pytest.approx(expected)
    clean_result = batch_identify(clean, spec, [0.01, 5.8e7])
    corrupted_result = batch_identify(corrupted, spec, [0.01, 5.8e7])
    np.testing.assert_array_equal(clean_result.history, corrupted_result.history)


# ---------------------------------------------------------------------------------------------
# The online update (Eq. 23).
# ---------------------------------------------------------------------------------------------


def test_online_step_is_deterministic_and_pure(tank_data):
    spec = tank_spec()
    batch = tank_data.latest(25)
    params = np.array([0.01, 5.8e7])
    momentum = np.array([1e-4, -2e-4])
    first = online_step(params, momentum, batch, spec, OnlineOptions())
    second = online_step(params, momentum, batch, spec, OnlineOptions())
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    assert first[2] == second[2]
    np.testing.assert_array_equal(params, [0.01, 5.8e7])  # inputs untouched
    np.testing.assert_array_equal(momentum, [1e-4, -2e-4])


# The default (momentum, no prior) in the fast tier, the other three in the full suite.
@pytest.mark.parametrize(
    ("use_prior", "method"),
    [
        (False, "momentum"),
        pytest.param(False, "gradient", marks=pytest.mark.slow),
        pytest.param(True, "momentum", marks=pytest.mark.slow),
        pytest.param(True, "gradient", marks=pytest.mark.slow),
    ],
)
@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
def test_online_steps_from_r_001_descend_and_approach_a_predictive_fit(method, use_prior):
    data = simulate(4, 160, planar=True)
    spec = tank_spec()
    options = OnlineOptions(method=method, use_prior=use_prior)
    params = np.array([0.01, 5.8e7])  # the paper's initialisation (§5.5)
    momentum = np.zeros(2)
    initial_error = prediction_error(params, data, spec)
    truth_error = prediction_error([TRUE_RADIUS, TRUE_CONDUCTIVITY], data, spec)
    weight = spec.prior_weight if use_prior else 0.0
    for k in range(26, data.size + 1):
        window = IdentificationData(
            data.positions[k - 26 : k],
            data.velocities[k - 26 : k],
            data.source_positions[k - 26 : k],
            data.omega_hats[k - 26 : k],
            data.dipole_strengths[k - 26 : k],
            data.valid[k - 26 : k],
            PERIOD,
        )
        before = objective(params, window, spec, prior_weight=weight).value
        params, momentum, info = online_step(params, momentum, window, spec, options)
        after = objective(params, window, spec, prior_weight=weight).value
        assert info.pairs == 25
        assert info.loss_before == pytest.approx(before, rel=1e-12)
        assert after <= before  # every accepted step satisfies Armijo on its mini-batch
        assert spec.lower[0] <= params[0] <= spec.upper[0]
    final_error = prediction_error(params, data, spec)
    assert initial_error > 0.5  # r = 0.01 m predicts a fraction of the motion
    assert final_error < 0.05 and final_error < 0.05 * initial_error
    assert truth_error < 1e-3
    assert abs(params[0] - TRUE_RADIUS) < 0.1 * TRUE_RADIUS


def test_online_step_stays_in_the_bounds_when_pushed_outward(space_data):
    spec = space_spec(radius_bounds=(0.001, 0.015))  # the data want r = 0.02
    params = np.array([0.015, 5.8e7])
    momentum = np.array([0.01, 0.0])  # momentum pushing out of the box as well
    options = OnlineOptions(method="momentum", use_prior=False)
    for _ in range(5):
        params, momentum, _ = online_step(params, momentum, space_data.latest(25), spec, options)
        assert 0.001 <= params[0] <= 0.015
        assert 2e6 <= params[1] <= 8e7


def test_online_step_without_usable_pairs_changes_nothing(space_data):
    spec = space_spec()
    blind = dataclasses.replace(
        space_data,
        command_valid=np.zeros(space_data.size, bool),  # no command known
    )
    params, momentum, info = online_step([0.01, 5.8e7], [1e-3, 0.0], blind, spec, OnlineOptions())
    np.testing.assert_array_equal(params, [0.01, 5.8e7])
    np.testing.assert_array_equal(momentum, [1e-3, 0.0])
    assert info.pairs == 0


# ---------------------------------------------------------------------------------------------
# The estimator's buffer and its command alignment.
# ---------------------------------------------------------------------------------------------


def record(buffer, time, previous_time, command_time, dipole, *, valid=True, velocity_x=0.0):
    return record_sample(
        buffer,
        time=time,
        previous_time=previous_time,
        position=[time, 0.0, 0.0],
        velocity=[velocity_x, 0, 0, 0, 0, 0],
        command_source_position=[0.1, 0.1, -0.08],
        command_omega_hat=[0.0, 0.0, 1.0],
        command_dipole=dipole,
        command_valid=valid,
        command_time=command_time,
        tolerance=1e-6,
    )


def test_a_held_command_stamped_at_the_previous_sample_belongs_to_the_previous_row():
    # Drake's simultaneous updates: at t_k the estimator sees the command computed at t_{k-1}
    buffer = empty_sample_buffer(4)
    buffer = record(buffer, 0.0, np.nan, 0.0, 11.0)  # the command computed now acts from now
    buffer = record(buffer, 0.1, 0.0, 0.0, 11.0)  # read again, still stamped 0.0: confirmed
    buffer = record(buffer, 0.2, 0.1, 0.1, 22.0)  # stamped 0.1: it acted during [0.1, 0.2)
    data = data_from_buffer(buffer, PERIOD)
    np.testing.assert_allclose(data.positions[1:, 0], [0.0, 0.1, 0.2])
    np.testing.assert_allclose(data.dipole_strengths[1:], [11.0, 22.0, 0.0])
    np.testing.assert_array_equal(data.command_valid, [False, True, True, False])
    np.testing.assert_array_equal(data.valid, [False, True, True, True])
    np.testing.assert_array_equal(data.usable_pairs(), [1, 2])


def test_a_fresh_command_belongs_to_the_new_row_and_a_mid_period_change_voids_the_pair():
    buffer = empty_sample_buffer(4)
    buffer = record(buffer, 0.0, np.nan, 0.0, 11.0)
    buffer = record(buffer, 0.1, 0.0, 0.1, 22.0)  # feedthrough controller: stamped now
    buffer = record(buffer, 0.2, 0.1, 0.15, 33.0)  # changed at 0.15, inside [0.1, 0.2)
    data = data_from_buffer(buffer, PERIOD)
    np.testing.assert_allclose(data.dipole_strengths[1:2], [11.0])
    np.testing.assert_array_equal(data.command_valid, [False, True, False, False])
    np.testing.assert_array_equal(data.usable_pairs(), [1])
    buffer = record(buffer, 0.3, 0.2, 0.15, 33.0)  # 0.15 <= 0.2: it held over [0.2, 0.3)
    data = data_from_buffer(buffer, PERIOD)
    np.testing.assert_array_equal(data.command_valid, [True, False, True, False])
    assert data.dipole_strengths[2] == 33.0


def test_invalid_commands_and_nan_states_are_marked_invalid():
    buffer = empty_sample_buffer(3)
    buffer = record(buffer, 0.0, np.nan, 0.0, 11.0, valid=False)
    buffer = record(buffer, 0.1, 0.0, 0.0, 11.0, valid=False, velocity_x=np.nan)
    buffer = record(buffer, 0.2, 0.1, 0.1, np.nan)
    data = data_from_buffer(buffer, PERIOD)
    np.testing.assert_array_equal(data.valid, [True, False, True])
    np.testing.assert_array_equal(data.command_valid, [False, False, False])
    assert np.all(np.isfinite(buffer))  # garbage never enters the buffer
    assert len(data.usable_pairs()) == 0


# ---------------------------------------------------------------------------------------------
# Configuration errors.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("settings", "name"),
    [
        (dict(loss="torque"), "loss"),
        (dict(weights=np.zeros(6)), "weights"),
        (dict(radius_bounds=(0.1, 0.001)), "radius_bounds"),
        (dict(prior_center=(0.5, 4e7)), "prior_center"),
        (dict(prior_weight=-1.0), "prior_weight"),
        (dict(added_mass_diagonal=np.ones(3)), "added_mass_diagonal"),
        (dict(coefficients="table2"), "coefficients"),
    ],
)
def test_model_spec_errors_name_the_field(settings, name):
    with pytest.raises(ValueError, match=name):
        ModelSpec(**settings)


def test_other_errors_name_the_argument(space_data):
    with pytest.raises(ValueError, match="params"):
        acceleration_loss([0.2, 5.8e7], space_data, space_spec())
    with pytest.raises(ValueError, match="velocities"):
        IdentificationData(
            np.zeros((4, 3)),
            np.zeros((3, 6)),
            np.zeros((4, 3)),
            np.ones((4, 3)),
            np.ones(4),
            np.ones(4, bool),
            0.1,
        )
    with pytest.raises(ValueError, match="method"):
        OnlineOptions(method="adam")
    with pytest.raises(ValueError, match="momentum"):
        OnlineOptions(momentum=1.0)
