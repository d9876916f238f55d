"""ArucoCamera, ArucoPoseSensor, PoseTracker and OmnimagnetDriver as Drake systems."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import ImageGrey8U

from eddy_drake.common import layouts
from eddy_drake.common.rotations import quaternion_from_yaw, yaw_from_quaternion
from eddy_drake.physics.sources import OmnimagnetLimits, tank_layout
from eddy_drake.systems.aruco_camera import ArucoCamera
from eddy_drake.systems.aruco_pose_sensor import ArucoPoseSensor
from eddy_drake.systems.omnimagnet_driver import OmnimagnetDriver
from eddy_drake.systems.pose_tracker import PoseTracker


def plant_with_a_raft(builder):
    plant = builder.AddNamedSystem("plant", MultibodyPlant(0.0))
    raft = plant.AddRigidBody(
        "raft", SpatialInertia(0.45, np.zeros(3), UnitInertia.SolidSphere(0.05))
    )
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    return plant, raft


def camera_chain(planar=True):
    builder = DiagramBuilder()
    plant, raft = plant_with_a_raft(builder)
    camera = builder.AddNamedSystem("camera", ArucoCamera(raft.index(), seed=1))
    sensor = builder.AddNamedSystem("sensor", ArucoPoseSensor())
    tracker = builder.AddNamedSystem(
        "tracker", PoseTracker(planar=planar, position_noise_m=1e-3, orientation_noise_rad=0.01)
    )
    builder.Connect(plant.get_body_poses_output_port(), camera.GetInputPort("body_poses"))
    builder.Connect(camera.GetOutputPort("image"), sensor.GetInputPort("image"))
    builder.Connect(camera.GetOutputPort("image_time"), sensor.GetInputPort("image_time"))
    builder.Connect(sensor.GetOutputPort("measured_pose"), tracker.GetInputPort("measured_pose"))
    diagram = builder.Build()
    return diagram, plant, raft, camera, sensor, tracker


# --- ports --------------------------------------------------------------------------------------


def test_ports_exist_with_the_right_sizes():
    camera = ArucoCamera(0)
    assert camera.GetInputPort("body_poses").get_data_type().name == "kAbstractValued"
    context = camera.CreateDefaultContext()
    camera.GetInputPort("body_poses").FixValue(context, [RigidTransform()])
    image = camera.GetOutputPort("image").Eval(context)
    assert isinstance(image, ImageGrey8U) and (image.width(), image.height()) == (640, 480)
    assert camera.GetOutputPort("image_time").size() == 1

    sensor = ArucoPoseSensor()
    assert sensor.GetOutputPort("measured_pose").size() == layouts.MEASUREMENT_SIZE
    assert sensor.GetInputPort("image_time").size() == 1

    tracker = PoseTracker()
    assert tracker.GetInputPort("measured_pose").size() == layouts.MEASUREMENT_SIZE
    assert tracker.GetOutputPort("estimated_state").size() == layouts.STATE_SIZE

    driver = OmnimagnetDriver(tank_layout(), OmnimagnetLimits())
    assert driver.GetInputPort("command").size() == layouts.COMMAND_SIZE
    assert driver.GetOutputPort("dipole_commands").size() == 4 * layouts.DIPOLE_COMMAND_WIDTH
    assert driver.GetOutputPort("coil_currents").size() == 12


def test_feedthrough_only_where_declared():
    driver = OmnimagnetDriver(tank_layout())
    assert driver.HasDirectFeedthrough(0, 0) and driver.HasDirectFeedthrough(0, 1)
    # Sample-and-hold systems never feed through.
    assert not ArucoPoseSensor().HasAnyDirectFeedthrough()
    assert not PoseTracker().HasAnyDirectFeedthrough()
    assert not ArucoCamera(0).HasAnyDirectFeedthrough()


# --- the measurement chain ----------------------------------------------------------------------


@pytest.mark.parametrize("planar", [True, False])
def test_chain_on_a_fixed_pose_returns_that_pose(planar):
    diagram, plant, raft, camera, sensor, tracker = camera_chain(planar)
    context = diagram.CreateDefaultContext()
    yaw = 0.7
    position = [0.05, -0.03, 0.0]
    plant.SetFreeBodyPose(
        plant.GetMyContextFromRoot(context), raft, RigidTransform(RollPitchYaw(0, 0, yaw), position)
    )
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(1.01)  # between frames: the last events were at 1.0 s
    measured = sensor.GetOutputPort("measured_pose").Eval(sensor.GetMyContextFromRoot(context))
    assert measured[layouts.MEASUREMENT_VALID] == 1.0
    # Camera and sensor tick together; Drake applies the camera's unrestricted update before the
    # discrete ones, so the sensor has processed the frame captured at this very tick.
    assert np.isclose(measured[layouts.MEASUREMENT_TIME], 1.0)
    state = tracker.GetOutputPort("estimated_state").Eval(tracker.GetMyContextFromRoot(context))
    assert np.linalg.norm(state[layouts.POSITION] - position) < 3e-3
    yaw_error = np.angle(np.exp(1j * (yaw_from_quaternion(state[layouts.QUATERNION]) - yaw)))
    assert np.degrees(abs(yaw_error)) < 1.0
    assert np.linalg.norm(state[layouts.LINEAR_VELOCITY]) < 2e-3
    assert np.linalg.norm(state[layouts.ANGULAR_VELOCITY]) < 2e-2


def test_chain_reports_a_miss_out_of_view_and_the_tracker_holds():
    diagram, plant, raft, camera, sensor, tracker = camera_chain()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    plant.SetFreeBodyPose(plant_context, raft, RigidTransform([0.02, 0.01, 0.0]))
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.5)
    held = tracker.GetOutputPort("estimated_state").Eval(tracker.GetMyContextFromRoot(context))
    plant.SetFreeBodyPose(plant_context, raft, RigidTransform([1.0, 0.0, 0.0]))  # out of view
    simulator.AdvanceTo(1.0)
    measured = sensor.GetOutputPort("measured_pose").Eval(sensor.GetMyContextFromRoot(context))
    assert measured[layouts.MEASUREMENT_VALID] == 0.0
    state = tracker.GetOutputPort("estimated_state").Eval(tracker.GetMyContextFromRoot(context))
    assert np.linalg.norm(state[layouts.POSITION] - held[layouts.POSITION]) < 1e-3


def test_camera_frames_are_deterministic_per_seed():
    images = []
    for seed in (3, 3, 4):
        camera = ArucoCamera(0, seed=seed)
        context = camera.CreateDefaultContext()
        camera.GetInputPort("body_poses").FixValue(context, [RigidTransform([0.01, 0.0, 0.0])])
        simulator = Simulator(camera, context)
        simulator.AdvanceTo(0.11)  # between frames: the last one was captured at 0.1 s
        images.append(camera.GetOutputPort("image").Eval(context).data.copy())
        assert np.isclose(camera.GetOutputPort("image_time").Eval(context)[0], 0.1)
    assert np.array_equal(images[0], images[1])
    assert not np.array_equal(images[0], images[2])


# --- the tracker alone ---------------------------------------------------------------------------


def test_tracker_adds_each_new_measurement_once_and_tracks_a_ramp():
    tracker = PoseTracker(period_s=0.05, window=60)
    context = tracker.CreateDefaultContext()
    port = tracker.GetInputPort("measured_pose")
    # Before any measurement: the initial pose at rest.
    assert np.allclose(
        tracker.GetOutputPort("estimated_state").Eval(context), [0, 0, 0, 1] + [0] * 9
    )
    simulator = Simulator(tracker, context)
    for k in range(40):
        time = 0.05 * k
        measurement = np.concatenate(
            [[time, 1.0, 0.01 * time, 0.02, 0.0], quaternion_from_yaw(0.1 * time)]
        )
        port.FixValue(context, measurement)
        simulator.AdvanceTo(time + 0.025)  # one update per measurement
        simulator.AdvanceTo(time + 0.049)  # no update: the same measurement is not added twice
    window = context.get_discrete_state(0).value().reshape(60, 9)
    assert np.sum(window[:, layouts.MEASUREMENT_VALID]) == 40
    state = tracker.GetOutputPort("estimated_state").Eval(context)
    assert np.allclose(state[layouts.LINEAR_VELOCITY], [0.01, 0.0, 0.0], atol=1e-8)
    assert np.allclose(state[layouts.ANGULAR_VELOCITY], [0.0, 0.0, 0.1], atol=1e-8)
    # Evaluated at the last update (t = 1.95 s), extrapolated from the newest sample (1.95 s).
    assert np.isclose(state[0], 0.01 * 1.95, atol=1e-9)


# --- the driver ---------------------------------------------------------------------------------


def test_driver_outputs_and_watchdog_in_a_context():
    layout = tank_layout()
    driver = OmnimagnetDriver(layout, OmnimagnetLimits(), watchdog_timeout_s=0.3)
    context = driver.CreateDefaultContext()
    command = np.array([3.0, 100.0, 0.0, 0.0, 1.0, 2.0])  # axis +z, m capped to 40
    driver.GetInputPort("command").FixValue(context, command)
    context.SetTime(2.1)
    dipoles = driver.GetOutputPort("dipole_commands").Eval(context).reshape(4, 5)
    assert np.allclose(dipoles[3], [40.0, 0.0, 0.0, 1.0, 15.0])
    assert not np.any(dipoles[:3])
    currents = driver.GetOutputPort("coil_currents").Eval(context).reshape(4, 3)
    assert np.isclose(np.linalg.norm(currents[3]), 40.0 / 7.0) and currents[3, 2] == 0.0
    # The phase turns with time: a quarter period later the currents are rotated by 90 deg.
    context.SetTime(2.1 + 0.25 / 15.0)
    later = driver.GetOutputPort("coil_currents").Eval(context).reshape(4, 3)
    assert np.allclose(later[3], np.cross([0.0, 0.0, 1.0], currents[3]))
    context.SetTime(2.35)  # 0.35 s after the command: stale
    assert not np.any(driver.GetOutputPort("dipole_commands").Eval(context))
    assert not np.any(driver.GetOutputPort("coil_currents").Eval(context))
    driver.GetInputPort("command").FixValue(context, [3.0, 30.0, 0.0, 0.0, 0.0, 2.35])  # invalid
    assert not np.any(driver.GetOutputPort("coil_currents").Eval(context))


def test_the_systems_render_and_measure_through_the_scenario_s_lens():
    # ArucoCamera renders with the scenario's distortion, ArucoPoseSensor undistorts with it; a
    # sensor assuming an ideal lens is cm off there.
    from eddy_drake.scenario import build as scenario_build
    from eddy_drake.scenario.loading import load_scenario

    lens = load_scenario(
        "square_copper_tank",
        scenario_text="sensing: {sensor: !ArucoCamera {intrinsics: "
        "{distortion: [-0.25, 0.08, 0.001, -0.0005, 0.0]}}}",
    )
    camera_model = scenario_build.pinhole_camera(lens)
    ideal_model = scenario_build.pinhole_camera(load_scenario())
    builder = DiagramBuilder()
    plant, raft = plant_with_a_raft(builder)
    camera = builder.AddNamedSystem("camera", ArucoCamera(raft.index(), camera_model, seed=1))
    sensors = {
        name: builder.AddNamedSystem(name, ArucoPoseSensor(model))
        for name, model in (("knows", camera_model), ("ideal", ideal_model))
    }
    builder.Connect(plant.get_body_poses_output_port(), camera.GetInputPort("body_poses"))
    for sensor in sensors.values():
        builder.Connect(camera.GetOutputPort("image"), sensor.GetInputPort("image"))
        builder.Connect(camera.GetOutputPort("image_time"), sensor.GetInputPort("image_time"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    position = [0.13, -0.08, 0.0]
    plant.SetFreeBodyPose(
        plant.GetMyContextFromRoot(context), raft, RigidTransform(RollPitchYaw(0, 0, 0.3), position)
    )
    Simulator(diagram, context).AdvanceTo(0.01)
    errors = {}
    for name, sensor in sensors.items():
        measured = sensor.GetOutputPort("measured_pose").Eval(sensor.GetMyContextFromRoot(context))
        assert measured[layouts.MEASUREMENT_VALID] == 1.0
        errors[name] = np.linalg.norm(measured[layouts.MEASUREMENT_POSITION] - position)
    assert errors["knows"] < 1e-3 and errors["ideal"] > 5e-3
