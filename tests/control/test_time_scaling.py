"""Saturation-aware time scaling (§6): the same path, never ahead of the nominal timing, slower while
the command saturates.  Independent numbers: the closed-form first-order response, finite
differences of the output, and the nominal trajectory sampled on its own clock."""

import json
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from eddy_drake.common.layouts import COMMAND_DIPOLE, COMMAND_SIZE, COMMAND_VALID
from eddy_drake.control.trajectories import (
    TimeScalingOptions,
    square_task,
    time_scaled_state,
    time_scaling_rate,
)
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError
from eddy_drake.systems.reference_trajectory import TimeScaledReferenceSource

MAX_DIPOLE = 40.0
PERIOD = 0.5


def command(dipole: float, valid: float = 1.0) -> np.ndarray:
    value = np.zeros(COMMAND_SIZE)
    value[COMMAND_DIPOLE] = dipole
    value[COMMAND_VALID] = valid
    return value


def test_rate_follows_the_first_order_response_and_stays_in_bounds():
    options = TimeScalingOptions(min_rate=0.2, slow_down_s=10.0, speed_up_s=30.0)
    rate = 1.0
    for k in range(1, 41):
        rate = time_scaling_rate(rate, True, PERIOD, options)
        expected = 0.2 + 0.8 * math.exp(-k * PERIOD / 10.0)
        assert rate == pytest.approx(expected, rel=1e-12)
    low = rate
    for k in range(1, 41):
        rate = time_scaling_rate(rate, False, PERIOD, options)
        assert rate == pytest.approx(1.0 - (1.0 - low) * math.exp(-k * PERIOD / 30.0), rel=1e-12)
    # A very long period jumps to the target, never past it.
    assert time_scaling_rate(1.0, True, 1e6, options) == pytest.approx(0.2)
    assert time_scaling_rate(0.2, False, 1e6, options) == pytest.approx(1.0)


@pytest.mark.parametrize("field,value", [("min_rate", 1.0), ("min_rate", -0.1), ("slow_down_s", 0)])
def test_bad_options_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        TimeScalingOptions(**{field: value})


def test_scaled_state_is_the_nominal_pose_with_scaled_derivatives():
    task = square_task(edge_time=40.0, turn_time=10.0, approach_time=30.0)
    tau, rate = 47.3, 0.37
    scaled = time_scaled_state(task, tau, rate)
    nominal = task.evaluate(tau)
    np.testing.assert_array_equal(scaled[:7], nominal[:7])
    # d/dt of the pose along tau = tau0 + rate t: central differences of the nominal pose.
    h = 1e-4
    ahead = task.evaluate(tau + rate * h)
    behind = task.evaluate(tau - rate * h)
    np.testing.assert_allclose(scaled[7:10], (ahead[:3] - behind[:3]) / (2 * h), atol=1e-9)
    second = (ahead[:3] - 2 * nominal[:3] + behind[:3]) / h**2
    np.testing.assert_allclose(scaled[13:16], second, atol=1e-6)


def simulate_reference(commands, *, duration=60.0, options=None):
    """The time-scaled source alone, fed ``commands(t)`` piecewise; returns (t, desired, clock)."""
    task = square_task(edge_time=40.0, turn_time=10.0, approach_time=30.0)
    builder = DiagramBuilder()
    source = builder.AddSystem(
        TimeScaledReferenceSource(
            task,
            options or TimeScalingOptions(min_rate=0.1, slow_down_s=5.0, speed_up_s=10.0),
            period_s=PERIOD,
            max_dipole=MAX_DIPOLE,
        )
    )
    desired_log = LogVectorOutput(source.GetOutputPort("desired_state"), builder, 0.1)
    clock_log = LogVectorOutput(source.GetOutputPort("reference_time"), builder, 0.1)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    port = source.GetInputPort("command")
    sub = source.GetMyMutableContextFromRoot(context)
    step = 1.0
    t = 0.0
    while t < duration - 1e-9:
        port.FixValue(sub, commands(t))
        t += step
        simulator.AdvanceTo(t)
    desired = desired_log.FindLog(context).data().T
    clock = clock_log.FindLog(context).data().T
    times = desired_log.FindLog(context).sample_times()
    return task, times, desired, clock


def distance_to_path(task, points):
    """Distance to the polyline through the waypoints (the rest-to-rest square is straight)."""
    a, b = task.positions[:-1], task.positions[1:]
    span = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", span, span), 1e-300)
    result = []
    for p in points:
        u = np.clip(np.einsum("ij,ij->i", p - a, span) / length2, 0.0, 1.0)
        result.append(np.min(np.linalg.norm(a + u[:, None] * span - p, axis=1)))
    return np.array(result)


def test_unsaturated_reference_is_the_nominal_one():
    task, times, desired, clock = simulate_reference(lambda t: command(10.0))
    np.testing.assert_allclose(clock[:, 0], times, atol=1e-9)
    np.testing.assert_allclose(clock[:, 1], 1.0)
    np.testing.assert_allclose(desired, task.evaluate_many(times), atol=1e-9)


def test_saturation_slows_the_clock_on_the_same_path_never_ahead():
    # Saturated for 20 s, then free, then saturated again, then an invalid (zero-field) command.
    def schedule(t):
        if t < 20.0:
            return command(MAX_DIPOLE)
        if t < 40.0:
            return command(12.0)
        if t < 50.0:
            return command(MAX_DIPOLE)
        return command(MAX_DIPOLE, valid=0.0)

    task, times, desired, clock = simulate_reference(schedule, duration=70.0)
    tau, rate = clock[:, 0], clock[:, 1]
    assert np.all(np.diff(tau) >= -1e-12)  # monotone along the path
    assert np.all(tau <= times + 1e-9)  # never ahead of the nominal timing
    assert np.all((rate >= 0.1 - 1e-12) & (rate <= 1.0 + 1e-12))
    assert rate[np.searchsorted(times, 19.9)] < 0.2  # slowed while saturated
    assert rate[np.searchsorted(times, 39.9)] > 0.8  # caught up to (nearly) nominal speed after
    assert rate[np.searchsorted(times, 49.9)] < rate[np.searchsorted(times, 40.1)]
    assert rate[-1] > rate[np.searchsorted(times, 50.1)]  # an invalid command is not saturation
    assert times[-1] - tau[-1] > 15.0  # the delay is real and kept (no running ahead to catch up)
    # The same set of points: every reference position lies on the nominal path ...
    assert np.max(distance_to_path(task, desired[:, :3])) < 1e-12
    # ... and is the nominal pose at the reference's own time.
    np.testing.assert_allclose(desired[:, :7], task.evaluate_many(tau)[:, :7], atol=1e-12)
    # The output's velocity is the derivative of its position in t (between rate updates).
    held = np.diff(rate) == 0.0
    finite = np.diff(desired[:, :3], axis=0) / np.diff(times)[:, None]
    mid = 0.5 * (desired[1:, 7:10] + desired[:-1, 7:10])
    assert held.sum() > 100
    np.testing.assert_allclose(finite[held], mid[held], atol=2e-6)


def test_scenario_knob_wires_the_time_scaled_reference():
    from eddy_drake.diagrams.simulation import run_simulation
    from eddy_drake.runs.summary import collect_logs

    overrides = {
        "trajectory": {"duration_s": 200.0},
        "simulation": {"duration_s": 60.0},
        "controller": {"time_scaling": {"enabled": True, "min_rate": 0.2}},
    }
    scenario = load_scenario("square_copper_tank", scenario_text=json.dumps(overrides))
    logs = collect_logs(run_simulation(scenario))
    tau, rate = logs["reference_time"].T
    assert np.all(tau <= logs["time"] + 1e-9) and np.all(np.diff(tau) >= 0.0)
    assert np.all((rate >= 0.2 - 1e-12) & (rate <= 1.0))
    with pytest.raises(ScenarioError, match="controller.time_scaling: needs actuation"):
        load_scenario(
            "square_copper_tank",
            scenario_text=json.dumps(
                {"controller": {"actuation": "superposition", "time_scaling": {"enabled": True}}}
            ),
        )
    with pytest.raises(ScenarioError, match="controller.time_scaling.min_rate"):
        load_scenario(
            "square_copper_tank",
            scenario_text=json.dumps({"controller": {"time_scaling": {"min_rate": 1.5}}}),
        )
