"""The simulated camera path of ``make_simulation``: ArucoCamera -> ArucoPoseSensor.

Selected by ``sensing: {sensor: !ArucoCamera {...}}``: the marker is rendered at the object's true
pose (OpenCV, the sensor's intrinsics and image size, image noise from the scenario) and detected (ArucoDetector, sub-pixel corners, solvePnP
IPPE_SQUARE), so the control stack sees what it would see on the rig.  The camera and marker come
from ``diagrams.rig_interface`` so the simulated and the rig's cameras are the same object.
"""

from __future__ import annotations

from pydrake.systems.framework import DiagramBuilder, OutputPort

from diagrams.rig_interface import scenario_camera, scenario_marker
from eddy_drake import scenario_build
from eddy_drake.config import Scenario
from systems.aruco_camera import ArucoCamera
from systems.aruco_pose_sensor import ArucoPoseSensor

# The detector samples just after each frame (so it processes the frame of this instant, not the
# previous one) and before the tracker ingests (diagrams/control_stack.py: 1e-4 s).
_DETECTION_DELAY_S = 5e-5


def add_simulated_camera(builder: DiagramBuilder, scenario: Scenario, plant, body) -> OutputPort:
    """Adds the camera and the pose sensor; returns the ``measured_pose`` output port."""
    sensing = scenario.sensing
    sensor = scenario_build.camera_sensor(scenario)
    camera_model = scenario_camera(scenario)
    marker = scenario_marker(scenario)
    camera = builder.AddNamedSystem(
        "aruco_camera",
        ArucoCamera(
            body.index(),
            camera_model,
            marker,
            frame_rate_hz=sensing.rate_hz,
            noise_std=sensor.image_noise_std,
            seed=scenario.simulation.seed,
        ),
    )
    sensor = builder.AddNamedSystem(
        "aruco_pose_sensor",
        ArucoPoseSensor(
            camera_model,
            marker,
            period_s=1.0 / sensing.rate_hz,
            offset_s=_DETECTION_DELAY_S,
        ),
    )
    builder.Connect(plant.get_body_poses_output_port(), camera.GetInputPort("body_poses"))
    builder.Connect(camera.GetOutputPort("image"), sensor.GetInputPort("image"))
    builder.Connect(camera.GetOutputPort("image_time"), sensor.GetInputPort("image_time"))
    return sensor.GetOutputPort("measured_pose")
