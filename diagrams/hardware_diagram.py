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

from dataclasses import dataclass, field

from pydrake.lcm import DrakeLcm, DrakeLcmInterface
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.lcm import (
    LcmInterfaceSystem,
    LcmPublisherSystem,
    LcmSubscriberSystem,
)
from pydrake.systems.primitives import VectorLogSink

from eddy_drake.diagrams import control_stack
from eddy_drake.diagrams.rig_interface import LcmChannels
from eddy_drake.diagrams.station import MakeEddyStation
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
    channels: LcmChannels | None = None,
    **station_options,
) -> HardwareDiagram:
    """Builds the hardware diagram of ``scenario``.

    Args:
        scenario: the same scenario a simulation runs; ``sensing`` gives the frame rate and the
            camera (``sensing.sensor``, an ``!ArucoCamera``: height, intrinsics, marker).
        lcm: the LCM bus; default ``DrakeLcm()`` (``LCM_DEFAULT_URL``, the rig's network).
            Tests pass ``DrakeLcm("memq://")``.
        channels: LCM channel names (default ``LcmChannels()``).
        station_options: the rig station's other keyword arguments, passed to
            ``MakeEddyStation(scenario, hardware=True, ...)`` and documented there:
            ``camera_source`` (None: frames as ``lcmt_image`` on ``channels.camera_image``; a
            device index; a video file), ``camera_timeout_s``, ``image_time_stamp``,
            ``publish_offset_s``, ``add_lcm_interface`` and ``rig_takes_phasors`` (module
            docstring).

    Raises:
        ValueError: if ``camera_source`` cannot be opened or an argument is out of range.
    """
    channels = channels if channels is not None else LcmChannels()
    lcm = lcm if lcm is not None else DrakeLcm()
    builder = DiagramBuilder()
    station = builder.AddNamedSystem(
        "station",
        MakeEddyStation(scenario, hardware=True, lcm=lcm, channels=channels, **station_options),
    )
    # Looked up on the module at call time, so a test can spy on it.
    stack = control_stack.add_control_stack(builder, scenario)
    control_stack.connect_control_stack(builder, station, stack)

    ports = [("measured_pose", station.GetOutputPort("measured_pose"))]
    ports += control_stack.stack_log_ports(stack)
    ports += [
        ("object_parameters", stack.estimator.GetOutputPort("object_parameters")),
        ("camera_fresh", station.GetOutputPort("camera_fresh")),
    ]
    if stack.phasor_driver is not None:
        ports.append(("phasor_command", stack.controller.GetOutputPort("phasor_command")))
    loggers = control_stack.add_loggers(builder, ports, scenario.simulation.log_period_s)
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
