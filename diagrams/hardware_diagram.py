"""``make_hardware(scenario)``: the rig's station (``MakeEddyStation(..., hardware=True)``) and the
simulation's control stack, unchanged, on its ports.

Inside the station:
    camera frames (cv2.VideoCapture, or lcmt_image on EDDY_CAMERA_IMAGE)
        -> ArucoPoseSensor (ArUco detection + solvePnP, §5.1) -> measured_pose
        -> add_control_stack(...)   [the very function make_simulation calls]
        -> OmnimagnetDriver's dipole_commands (5 n) and coil_currents (3 n)
        -> CameraInterlock (zero when no valid frame for camera_timeout_s)
        -> lcmt_drake_signal on EDDY_DIPOLE_COMMANDS / EDDY_COIL_CURRENTS

The simulated station's MultibodyPlant, EddyWrenchPlant and TankDrag are replaced by these
systems behind the same station ports; everything outside the station is
``eddy_drake.diagrams.control_stack.add_control_stack``.  Hardware I/O lives
only in dedicated systems: ``VideoCaptureSource`` (camera or video file), the LCM subscriber,
publishers and the ``LcmInterfaceSystem`` that pumps the bus.  Channels and message layouts:
``diagrams/rig_interface.py``, ``eddy_drake/rig/lcm_messages.py``.

Timing: the publishers run at the control period, offset by ``publish_offset_s`` (1 ms) so that each
message carries the command computed at that period's start (a publish at the same instant as the
controller's update would see the previous command: Drake handles publishes before the next step's
updates).  The coil currents are an instantaneous sample of the rotating field's currents for
monitoring; the rig's current loop synthesises the 15 Hz rotation from the dipole command.

Superposition (``controller.actuation: superposition``, §6): the phasor driver's ``dipole_phasors``
(6 n) pass the same interlock and go out on EDDY_DIPOLE_PHASORS (``lcm_messages``: per source
Re M, Im M); the one-source channel then carries zeros.  A rig that takes one source at a time
(``rig_takes_phasors=False``, ``--one-source-rig``) is sent the phasor command as a rotating
command on EDDY_DIPOLE_COMMANDS when it is one (one circular source), else zero field.

``hardware_run.run_hardware`` advances the diagram in real time; ``python -m
eddy_drake.diagrams.hardware --help`` runs it against a rig.  ``eddy_drake.diagrams.rig_emulator`` is
the far side of the same channels, for tests.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from pydrake.lcm import DrakeLcm, DrakeLcmInterface
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.lcm import (
    LcmInterfaceSystem,
    LcmPublisherSystem,
    LcmSubscriberSystem,
)
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from eddy_drake.diagrams import control_stack
from eddy_drake.diagrams.rig_interface import LcmChannels
from eddy_drake.diagrams.station import DEFAULT_PUBLISH_OFFSET_S, MakeEddyStation
from eddy_drake.scenario.schema import Scenario
from eddy_drake.systems.aruco_pose_sensor import ArucoPoseSensor
from eddy_drake.systems.camera_interlock import CameraInterlock
from eddy_drake.systems.lcm_image_receiver import LcmImageReceiver
from eddy_drake.systems.video_capture_source import VideoCaptureSource


@dataclass
class HardwareDiagram:
    """The built hardware diagram and handles to its systems (see the module docstring)."""

    diagram: Diagram
    stack: control_stack.ControlStack
    lcm: DrakeLcmInterface
    channels: LcmChannels
    camera: VideoCaptureSource | LcmImageReceiver
    image_subscriber: LcmSubscriberSystem | None
    pose_sensor: ArucoPoseSensor
    interlock: CameraInterlock
    dipole_command_publisher: LcmPublisherSystem
    coil_current_publisher: LcmPublisherSystem
    lcm_interface: LcmInterfaceSystem | None
    loggers: dict[str, VectorLogSink] = field(default_factory=dict)
    station: Diagram | None = None
    dipole_phasor_publisher: LcmPublisherSystem | None = None


def make_hardware(
    scenario: Scenario,
    *,
    lcm: DrakeLcmInterface | None = None,
    camera_source: int | str | os.PathLike | None = None,
    channels: LcmChannels | None = None,
    camera_timeout_s: float | None = None,
    image_time_stamp: str = "arrival",
    publish_offset_s: float = DEFAULT_PUBLISH_OFFSET_S,
    add_lcm_interface: bool = True,
    rig_takes_phasors: bool = True,
) -> HardwareDiagram:
    """Builds the hardware diagram of ``scenario``.

    Args:
        scenario: the same scenario a simulation runs; ``sensing`` gives the frame rate and the
            camera (``sensing.sensor``, an ``!ArucoCamera``: height, intrinsics, marker).
        lcm: the LCM bus; default: the scenario's ``lcm_buses["default"]`` (Drake's
            ``ApplyLcmBusConfig``; its ``lcm_url: ""`` is ``LCM_DEFAULT_URL``, the rig's network).
            Tests pass ``DrakeLcm("memq://")``.
        camera_source: None: frames arrive as ``lcmt_image`` on ``channels.camera_image``; an int:
            a camera device index; a path: a video file (played one frame per frame period).
        channels: LCM channel names (default ``LcmChannels()``).
        camera_timeout_s: the interlock's limit on the age of the newest valid marker detection
            (default: ``scenario.sources.watchdog_timeout_s``).
        image_time_stamp: LCM frames only: "arrival" (the diagram's clock, any sender) or "header"
            (the sender's capture time; only when the sender runs on this diagram's clock).
        publish_offset_s: offset of the LCM publishers after each control update.
        add_lcm_interface: add an ``LcmInterfaceSystem`` that pumps ``lcm`` while the diagram is
            simulated.  False when the diagram is a subsystem of one that already pumps ``lcm``.
        rig_takes_phasors: superposition only: False for a rig that takes one source at a time
            (module docstring).

    Raises:
        ValueError: if ``camera_source`` cannot be opened or an argument is out of range.
    """
    channels = channels if channels is not None else LcmChannels()
    lcm = lcm if lcm is not None else DrakeLcm()
    builder = DiagramBuilder()
    station = builder.AddNamedSystem(
        "station",
        MakeEddyStation(
            scenario,
            hardware=True,
            lcm=lcm,
            camera_source=camera_source,
            channels=channels,
            camera_timeout_s=camera_timeout_s,
            image_time_stamp=image_time_stamp,
            publish_offset_s=publish_offset_s,
            add_lcm_interface=add_lcm_interface,
            rig_takes_phasors=rig_takes_phasors,
        ),
    )
    # Looked up on the module at call time, so a test can spy on it.
    stack = control_stack.add_control_stack(builder, scenario)
    control_stack.connect_control_stack(builder, station, stack)

    loggers = {}
    for name, port in [
        ("measured_pose", station.GetOutputPort("measured_pose")),
        ("estimated_state", stack.tracker.GetOutputPort("estimated_state")),
        ("desired_state", stack.desired_state_output),
        ("reference_time", stack.reference.GetOutputPort("reference_time")),
        ("object_density", stack.estimator.GetOutputPort("object_density")),
        ("information", stack.estimator.GetOutputPort("information")),
        ("command", stack.controller.GetOutputPort("command")),
        ("object_parameters", stack.estimator.GetOutputPort("object_parameters")),
        ("camera_fresh", station.GetOutputPort("camera_fresh")),
    ]:
        loggers[name] = LogVectorOutput(port, builder, scenario.simulation.log_period_s)
        loggers[name].set_name(f"log_{name}")
    if stack.phasor_driver is not None:
        name = "phasor_command"
        port = stack.controller.GetOutputPort(name)
        loggers[name] = LogVectorOutput(port, builder, scenario.simulation.log_period_s)
        loggers[name].set_name(f"log_{name}")
    diagram = builder.Build()
    diagram.set_name(f"hardware_{scenario.name}")

    def part(name):
        return station.GetSubsystemByName(name) if station.HasSubsystemNamed(name) else None

    return HardwareDiagram(
        diagram=diagram,
        stack=stack,
        lcm=lcm,
        channels=channels,
        camera=part("camera_image_receiver") or part("video_capture_source"),
        image_subscriber=part("camera_image_subscriber"),
        pose_sensor=part("aruco_pose_sensor"),
        interlock=part("camera_interlock"),
        dipole_command_publisher=part("dipole_commands_publisher"),
        coil_current_publisher=part("coil_currents_publisher"),
        lcm_interface=part("lcm_interface"),
        loggers=loggers,
        station=station,
        dipole_phasor_publisher=part("dipole_phasors_publisher"),
    )
