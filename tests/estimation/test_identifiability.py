"""§6 identifiability: the density as a third parameter, the information of the loss, and the
persistent-excitation dither.  Independent numbers: sample-by-sample hand losses with the public
wrench model, central differences, J^T W J from a finite-difference Jacobian of those residuals,
and finite differences of the dithered reference."""

import json
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from test_adaptive_estimator import SOURCES, replay, tank_trajectory
from test_identification import (
    COPPER_DENSITY,
    TRUE_CONDUCTIVITY,
    TRUE_RADIUS,
    hand_residuals,
    simulate,
    space_spec,
    tank_spec,
)

from eddy_drake.common.rotations import (
    quaternion_from_yaw,
    quaternion_multiply,
    yaw_from_quaternion,
)
from eddy_drake.control.trajectories import excitation_switch, square_task, with_dither
from eddy_drake.estimation.batch import batch_identify
from eddy_drake.estimation.buffers import data_from_buffer
from eddy_drake.estimation.data import IdentificationData, ModelSpec, from_scaled, to_scaled
from eddy_drake.estimation.information import information
from eddy_drake.estimation.losses import acceleration_loss, objective
from eddy_drake.estimation.online import OnlineOptions
from eddy_drake.systems.adaptive_estimator import (
    INFORMATION_CONDITION,
    INFORMATION_RELATIVE_STD,
    INFORMATION_SMALLEST,
    AdaptiveEstimator,
)

DENSITY_BOUNDS = (2000.0, 20000.0)


# What the tests' specs carry over from the base spec (the rest keeps ModelSpec's defaults).
SPEC_FIELDS = ("frequency_hz", "coefficients", "added_mass_diagonal", "drag", "weights", "loss")


def with_density(spec, **overrides):
    """``spec``'s model with gamma identified in ``DENSITY_BOUNDS`` (and ``overrides``)."""
    return ModelSpec(
        **{
            **{f: getattr(spec, f) for f in SPEC_FIELDS},
            "density": spec.density,
            "density_bounds": DENSITY_BOUNDS,
            **overrides,
        }
    )


def with_fixed_density(spec, density):
    """``spec``'s model with gamma fixed at ``density`` (two parameters, r and sigma)."""
    return ModelSpec(**{f: getattr(spec, f) for f in SPEC_FIELDS}, density=density)


def hand_residuals3(params, data, spec, loss):
    radius, conductivity, density = params
    return hand_residuals((radius, conductivity), data, with_fixed_density(spec, density), loss)


@pytest.mark.parametrize("loss", ["acceleration", "wrench"])
@pytest.mark.parametrize("world", ["space", "tank"])
def test_three_parameter_loss_gradient_and_information(loss, world, space_data, tank_data):
    data, base = (space_data, space_spec()) if world == "space" else (tank_data, tank_spec())
    spec = with_density(base, loss=loss)
    params = np.array([0.023, 4.1e7, 6100.0])
    residuals = hand_residuals3(params, data, spec, loss)
    evaluation = objective(params, data, spec)
    assert evaluation.value == pytest.approx(np.sum(spec.weights * residuals**2), rel=1e-10)
    # Central differences in the scaled variables.
    z = to_scaled(params)
    jacobian = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1e-6 * z[k]
        plus = hand_residuals3(from_scaled(z + e), data, spec, loss)
        minus = hand_residuals3(from_scaled(z - e), data, spec, loss)
        jacobian.append(((plus - minus) / (2 * e[k])).reshape(-1))
    jacobian = np.array(jacobian).T  # (P * 6, 3)
    weights = np.tile(spec.weights, len(residuals))
    gradient = 2.0 * jacobian.T @ (weights * residuals.reshape(-1))
    np.testing.assert_allclose(
        evaluation.gradient, gradient, rtol=1e-5, atol=1e-12 * abs(gradient).max()
    )
    expected = jacobian.T @ (weights[:, None] * jacobian)
    info = information(params, data, spec)
    np.testing.assert_allclose(info.matrix, expected, rtol=1e-5, atol=1e-9 * abs(expected).max())
    np.testing.assert_allclose(
        info.relative,
        np.outer(z, z) * expected,
        rtol=1e-5,
        atol=1e-9 * abs(expected).max() * z.max() ** 2,
    )
    np.testing.assert_allclose(info.eigenvalues, np.linalg.eigvalsh(info.relative))
    np.testing.assert_allclose(info.relative_std, np.sqrt(np.diag(np.linalg.inv(info.relative))))
    # With gamma fixed at 6100 the information is the (r, sigma) block of the three-parameter one.
    block = information(params[:2], data, with_fixed_density(spec, 6100.0)).matrix
    np.testing.assert_allclose(block, info.matrix[:2, :2], rtol=1e-10)


def test_density_is_identified_in_free_space(space_data):
    """Free space has no added mass: the force/torque ratio separates gamma from (r, sigma)."""
    spec = with_density(space_spec())
    result = batch_identify(space_data, spec, (0.03, 4e7, 5000.0))
    assert result.density is not None and result.params.shape == (3,)
    np.testing.assert_allclose(
        result.params, (TRUE_RADIUS, TRUE_CONDUCTIVITY, COPPER_DENSITY), rtol=5e-3
    )  # the data's own integration error (semi-implicit Euler) limits the fit to ~0.2 %


def test_information_accepts_a_bound_to_rounding(space_data):
    spec = with_density(space_spec())
    upper = from_scaled(spec.upper) * (1.0 + 1e-15)
    assert np.isfinite(information(upper, space_data, spec).smallest)
    with pytest.raises(ValueError, match="params"):
        information(from_scaled(spec.upper) * 1.01, space_data, spec)


def test_spec_validates_the_density_fields():
    with pytest.raises(ValueError, match="prior_density"):
        ModelSpec(density_bounds=(2000.0, 20000.0), prior_density=30000.0)
    with pytest.raises(ValueError, match="prior_density"):
        ModelSpec(prior_density=5000.0)
    with pytest.raises(ValueError, match="density_bounds"):
        ModelSpec(density_bounds=(5000.0, 3000.0))
    spec = ModelSpec(density_bounds=(2000.0, 20000.0))
    assert spec.parameter_count == 3
    with pytest.raises(ValueError, match=r"\(r, sigma, gamma\)"):
        acceleration_loss((0.02, 5.8e7), simulate(3, 5, planar=False), spec)


def test_information_scales_with_the_fourth_power_of_the_dipole_and_adds_over_batches(
    space_data,
):
    """No drag in free space: w ~ m^2 (Eq. 1), so J ~ m^2 and J^T W J ~ m^4; and the information
    of two batches is the sum of theirs."""
    spec = with_density(space_spec())
    params = (0.02, 5.8e7, 8940.0)
    base = information(params, space_data, spec)

    def scaled(data, factor):
        return IdentificationData(
            data.positions,
            data.velocities,
            data.source_positions,
            data.omega_hats,
            factor * data.dipole_strengths,
            data.valid,
            data.dt,
        )

    np.testing.assert_allclose(
        information(params, scaled(space_data, 2.0), spec).matrix,
        16.0 * base.matrix,
        rtol=1e-10,
    )
    first = information(params, space_data.latest(20), spec).matrix
    head = IdentificationData(
        *(
            getattr(space_data, f)[: space_data.size - 20]
            for f in (
                "positions",
                "velocities",
                "source_positions",
                "omega_hats",
                "dipole_strengths",
                "valid",
            )
        ),
        space_data.dt,
    )
    second = information(params, head, spec).matrix
    np.testing.assert_allclose(first + second, base.matrix, rtol=1e-10)


@pytest.mark.slow
def test_estimator_adapts_the_density_and_reports_information():
    states, commands, _ = tank_trajectory(4, 120)
    spec = with_density(tank_spec())
    estimator = AdaptiveEstimator(
        SOURCES, spec, OnlineOptions(use_prior=False), (0.015, 5e7), period_s=0.1
    )
    history, context = replay(estimator, states, commands)
    density = estimator.GetOutputPort("object_density").Eval(context)[0]
    assert density != COPPER_DENSITY and DENSITY_BOUNDS[0] <= density <= DENSITY_BOUNDS[1]
    info = estimator.GetOutputPort("information").Eval(context)
    assert np.isfinite(info[INFORMATION_SMALLEST]) and info[INFORMATION_SMALLEST] > 0.0
    assert info[INFORMATION_CONDITION] >= 1.0
    assert np.all(np.isfinite(info[INFORMATION_RELATIVE_STD]))
    # The same number as the core's information on the estimator's own buffer.
    buffer = estimator.sample_buffer(context)
    params = np.append(history[-1], density)
    expected = information(params, data_from_buffer(buffer, 0.1), estimator.spec)
    assert info[INFORMATION_SMALLEST] == pytest.approx(expected.smallest, rel=1e-9)
    # Fixed density: the output is the spec's and the density's standard error is NaN.
    fixed = AdaptiveEstimator(SOURCES, tank_spec(), OnlineOptions(), (0.015, 5e7), period_s=0.1)
    _, fixed_context = replay(fixed, states[:40], commands[:40])
    assert fixed.GetOutputPort("object_density").Eval(fixed_context)[0] == COPPER_DENSITY
    assert np.isnan(fixed.GetOutputPort("information").Eval(fixed_context)[5])
    with pytest.raises(ValueError, match="initial_parameters"):
        AdaptiveEstimator(SOURCES, spec, OnlineOptions(), (0.015, 5e7, 1e5), period_s=0.1)


def test_controller_uses_the_density_input():
    from eddy_drake.common.layouts import DESIRED_STATE_SIZE, STATE_SIZE
    from eddy_drake.control.feedback import PdGains
    from eddy_drake.systems.wrench_inverse_controller import WrenchInverseController

    def command(density, connect):
        controller = WrenchInverseController(
            SOURCES,
            policy="inverse_dynamics",
            model="continuous",
            gains=PdGains(0.01, 0.2, 0.01, 0.2),
            weights=np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1e-3]),
            period_s=0.5,
            max_dipole=40.0,
            frequency_hz=15.0,
            coefficients="experiment",
            density=density if not connect else 8940.0,
            planar=True,
        )
        context = controller.CreateDefaultContext()
        state = np.zeros(STATE_SIZE)
        state[3] = 1.0
        desired = np.zeros(DESIRED_STATE_SIZE)
        desired[0:2] = (0.003, -0.002)
        desired[3] = 1.0
        controller.GetInputPort("estimated_state").FixValue(context, state)
        controller.GetInputPort("desired_state").FixValue(context, desired)
        controller.GetInputPort("object_parameters").FixValue(context, [0.02, 5.8e7])
        if connect:
            controller.GetInputPort("object_density").FixValue(context, [density])
        Simulator(controller, context).AdvanceTo(0.1)  # the periodic update at t = 0
        result = controller.GetOutputPort("command").Eval(context).copy()
        assert result[4] == 1.0  # valid
        return result[:4]

    np.testing.assert_allclose(command(3000.0, True), command(3000.0, False))
    assert not np.allclose(command(3000.0, True), command(8940.0, False))


# ---------------------------------------------------------------------------------------------
# The dither.
# ---------------------------------------------------------------------------------------------

DITHER = dict(amplitude_m=0.003, angle_rad=0.1, period_s=60.0)


@pytest.mark.parametrize("planar", [True, False])
def test_dither_derivatives_match_finite_differences(planar):
    task = square_task(edge_time=40.0, turn_time=10.0, approach_time=30.0)
    t0, h = 83.0, 1e-3  # during the first corner turn: the reference itself rotates

    def dithered(t):
        return with_dither(task.evaluate(t), t - 50.0, planar=planar, **DITHER)

    now, ahead, behind = dithered(t0), dithered(t0 + h), dithered(t0 - h)
    np.testing.assert_allclose(now[7:10], (ahead[:3] - behind[:3]) / (2 * h), atol=1e-9)
    np.testing.assert_allclose(now[13:16], (ahead[7:10] - behind[7:10]) / (2 * h), atol=1e-9)
    # World angular velocity from the quaternion: 2 dq/dt conj(q).
    dq = (ahead[3:7] - behind[3:7]) / (2 * h)
    omega = 2.0 * quaternion_multiply(dq, now[3:7] * np.array([1, -1, -1, -1]))[1:]
    np.testing.assert_allclose(now[10:13], omega, atol=1e-8)
    np.testing.assert_allclose(now[16:19], (ahead[10:13] - behind[10:13]) / (2 * h), atol=1e-8)
    # Bounded: the offset is within the circle of diameter 2 A (and A/2 in z), the yaw within angle.
    offset = now[:3] - task.evaluate(t0)[:3]
    assert np.linalg.norm(offset[:2]) <= 2 * DITHER["amplitude_m"] + 1e-12
    assert abs(offset[2]) <= (0.0 if planar else 0.5 * DITHER["amplitude_m"]) + 1e-12
    yaw = yaw_from_quaternion(now[3:7]) - yaw_from_quaternion(task.evaluate(t0)[3:7])
    assert abs(yaw) <= DITHER["angle_rad"] + 1e-12


def test_dither_returns_to_the_reference_at_every_whole_turn():
    desired = square_task().evaluate(500.0)
    for turns in (1, 2, 5):
        out = with_dither(desired, turns * 60.0, planar=True, **DITHER)
        np.testing.assert_allclose(out[:3], desired[:3], atol=1e-15)
        assert abs(np.dot(out[3:7], desired[3:7])) == pytest.approx(1.0, abs=1e-15)
    q = quaternion_from_yaw(0.3)
    assert yaw_from_quaternion(q) == pytest.approx(0.3)


def test_excitation_switch_turns_on_below_and_off_at_the_end_of_a_turn():
    kw = dict(threshold=1.0, recover_factor=4.0, period_s=60.0)
    off = np.array([0.0, 0.0, math.inf])
    np.testing.assert_array_equal(excitation_switch(off, 3.0, np.nan, **kw), [1.0, 3.0, math.inf])
    assert excitation_switch(off, 10.0, 2.0, **kw)[0] == 0.0
    on = excitation_switch(off, 10.0, 0.5, **kw)
    np.testing.assert_array_equal(on, [1.0, 10.0, math.inf])
    still = excitation_switch(on, 40.0, 3.0, **kw)  # between threshold and 4x: no change
    np.testing.assert_array_equal(still, on)
    stopping = excitation_switch(on, 95.0, 5.0, **kw)  # recovered during the 2nd turn
    np.testing.assert_array_equal(stopping, [1.0, 10.0, 130.0])
    np.testing.assert_array_equal(excitation_switch(stopping, 100.0, 0.5, **kw), on)  # relapse
    assert excitation_switch(stopping, 130.0, 5.0, **kw)[0] == 0.0


@pytest.mark.slow
def test_scenario_knobs_run_density_and_excitation():
    from eddy_drake.diagrams.simulation import run_simulation
    from eddy_drake.runs.summary import collect_logs
    from eddy_drake.scenario.loading import load_scenario
    from eddy_drake.scenario.schema import ScenarioError

    overrides = {
        "simulation": {"duration_s": 60.0},
        "estimator": {
            "enabled": True,
            "start_time_s": 5.0,
            "estimate_density": True,
            "excitation": {"enabled": True, "threshold": 1e30},
        },
    }
    scenario = load_scenario("square_copper_tank", scenario_text=json.dumps(overrides))
    run = run_simulation(scenario)
    logs = collect_logs(run)
    active = logs["excitation_active"][:, 0]
    assert active[logs["time"] > 0.0].min() == 1.0  # no information yet counts as poor
    nominal = run.sim.stack.reference.trajectory.evaluate_many(logs["time"])
    offset = np.linalg.norm(logs["desired_state"][:, :2] - nominal[:, :2], axis=1)
    assert 0.0 < offset.max() <= 2 * 0.003 + 1e-9
    assert np.isfinite(logs["information"][-1, 0])
    assert logs["object_density"][-1, 0] != 8940.0
    bad = {"estimator": {"estimate_density": True, "density": 30000.0}}
    with pytest.raises(ScenarioError, match="estimator.density"):
        load_scenario("square_copper_tank", scenario_text=json.dumps(bad))
    bad = {"estimator": {"excitation": {"amplitude_m": 0.5}}}
    with pytest.raises(ScenarioError, match="estimator.excitation.amplitude_m"):
        load_scenario("square_copper_tank", scenario_text=json.dumps(bad))
