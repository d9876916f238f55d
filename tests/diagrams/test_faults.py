"""Faults: a failed source gives no wrench; a controller told of it never uses it; camera bursts.

The wrench of a working source is computed by hand with ``wrench_model.sphere_wrench``; the closed
loops are short (<= 60 s of the copper-sphere square task).
"""

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import Simulator

from eddy_drake.common.layouts import COMMAND_SOURCE, COMMAND_VALID, is_valid
from eddy_drake.diagrams.simulation import make_simulation, run_simulation, set_initial_conditions
from eddy_drake.physics import objects, wrench_model
from eddy_drake.physics.world import ObjectWrenchModel
from eddy_drake.runs.summary import collect_logs
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError
from eddy_drake.systems.eddy_wrench_plant import EddyWrenchPlant

SOURCES = np.array([[0.1, 0.1, -0.08], [-0.1, 0.1, -0.08], [-0.1, -0.1, -0.08]])
BODY = BodyIndex(1)


def _wrench(plant, context, commands, position):
    plant.GetInputPort("body_poses").FixValue(
        context, AbstractValue.Make([RigidTransform(), RigidTransform(position)])
    )
    plant.GetInputPort("body_spatial_velocities").FixValue(
        context, AbstractValue.Make([SpatialVelocity(), SpatialVelocity()])
    )
    plant.GetInputPort("dipole_commands").FixValue(context, commands)
    (force,) = plant.GetOutputPort("spatial_forces").Eval(context)
    return np.concatenate([force.F_Bq_W.translational(), force.F_Bq_W.rotational()])


def test_failed_source_produces_no_wrench_whatever_it_is_commanded():
    body = objects.single_sphere("copper", 0.02)
    plant = EddyWrenchPlant(
        BODY, ObjectWrenchModel(body, SOURCES, "fea"), failed_sources=[False, True, False]
    )
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(7)
    position = np.array([0.02, -0.01, 0.0])
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        strength = rng.uniform(1.0, 40.0)
        failed_only = np.zeros(15)
        failed_only[5:10] = [strength, *axis, 15.0]
        np.testing.assert_array_equal(_wrench(plant, context, failed_only, position), 0.0)
        # With a working source on as well, the world feels exactly that source.
        both = failed_only.copy()
        both[10:15] = [strength, *axis, 15.0]
        expected = wrench_model.sphere_wrench(position - SOURCES[2], axis, strength, 0.02, 5.8e7)
        np.testing.assert_allclose(_wrench(plant, context, both, position), expected, rtol=1e-12)


def _commanded_sources(text, duration_s=40.0):
    scenario = load_scenario(
        "square_copper_tank",
        scenario_text=text + f"\nsimulation: {{duration_s: {duration_s}, log_period_s: 0.5}}",
    )
    logs = collect_logs(run_simulation(scenario))
    command = logs["command"]
    valid = is_valid(command[:, COMMAND_VALID])
    return command[valid, COMMAND_SOURCE].astype(int)


def test_controller_that_knows_never_commands_the_failed_source():
    # Unaware, the controller does pick source 2 (its commands ignore the fault) ...
    unaware = _commanded_sources("sources: {failed: [2], controller_knows_failures: false}")
    assert np.any(unaware == 2)
    # ... told of the failure, it never does, and it still commands the others.
    knows = _commanded_sources("sources: {failed: [2], controller_knows_failures: true}")
    assert knows.size > 50 and not np.any(knows == 2)
    assert set(knows) <= {0, 1, 3}


def test_camera_burst_trips_the_stale_pose_interlock_and_recovers():
    scenario = load_scenario(
        "square_copper_tank",
        scenario_text="sensing: {sensor: {dropout_burst_start_s: 10.0,"
        " dropout_burst_duration_s: 15.0, dropout_burst_probability: 1.0}}",
    )
    sim = make_simulation(scenario)
    simulator = Simulator(sim.diagram)
    context = simulator.get_mutable_context()
    sim.diagram.SetRandomContext(context, RandomGenerator(0))
    set_initial_conditions(sim, context, scenario)
    simulator.Initialize()
    tracker = sim.stack.tracker
    driver = sim.stack.driver
    controller = sim.stack.controller

    def outputs():
        estimate = tracker.GetOutputPort("estimated_state").Eval(
            tracker.GetMyContextFromRoot(context)
        )
        command = controller.GetOutputPort("command").Eval(controller.GetMyContextFromRoot(context))
        dipoles = driver.GetOutputPort("dipole_commands").Eval(driver.GetMyContextFromRoot(context))
        return estimate, command, dipoles

    simulator.AdvanceTo(9.9)
    estimate, command, dipoles = outputs()
    assert np.all(np.isfinite(estimate)) and command[COMMAND_VALID] == 1.0
    assert np.any(dipoles != 0.0)
    # Blind for 15 s: after the 1 s stale timeout (and the next control tick) the estimate is NaN,
    # the command invalid and the driver's field zero, for as long as the burst lasts.
    for t in (12.0, 18.0, 24.9):
        simulator.AdvanceTo(t)
        estimate, command, dipoles = outputs()
        assert np.all(np.isnan(estimate)), t
        assert command[COMMAND_VALID] == 0.0, t
        np.testing.assert_array_equal(dipoles, 0.0)
    # The camera is back at 25 s: the next fit and control tick restore the field.
    simulator.AdvanceTo(27.0)
    estimate, command, dipoles = outputs()
    assert np.all(np.isfinite(estimate)) and command[COMMAND_VALID] == 1.0
    assert np.any(dipoles != 0.0)


def test_burst_settings_are_validated():
    with pytest.raises(ScenarioError, match="dropout_burst_probability"):
        load_scenario(
            "square_copper_tank", scenario_text="sensing: {sensor: {dropout_burst_probability: 2}}"
        )
    # A burst is a !NoisyPose fault; the camera has no such field.
    with pytest.raises(ScenarioError, match=r"sensing\.sensor\.dropout_burst_duration_s"):
        load_scenario(
            "square_copper_tank",
            scenario_text="sensing: {sensor: !ArucoCamera {dropout_burst_duration_s: 5.0}}",
        )
