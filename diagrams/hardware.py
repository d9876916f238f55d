"""``make_hardware(scenario)``: the simulation's control stack, unchanged, wired to the rig's ports.

    camera frames (cv2.VideoCapture, or lcmt_image on EDDY_CAMERA_IMAGE)
        -> ArucoPoseSensor (ArUco detection + solvePnP, §5.1) -> measured_pose
        -> add_control_stack(...)   [the very function make_simulation calls]
        -> OmnimagnetDriver's dipole_commands (5 n) and coil_currents (3 n)
        -> CameraInterlock (zero when no valid frame for camera_timeout_s)
        -> lcmt_drake_signal on EDDY_DIPOLE_COMMANDS / EDDY_COIL_CURRENTS

The MultibodyPlant, EddyWrenchPlant and TankDrag of ``make_simulation`` are replaced by these
ports; everything between them is ``diagrams.control_stack.add_control_stack``.  Hardware I/O lives
only in dedicated systems: ``VideoCaptureSource`` (camera or video file), the LCM subscriber,
publishers and the ``LcmInterfaceSystem`` that pumps the bus.  Channels and message layouts:
``diagrams/rig_interface.py``, ``eddy_drake/lcm_messages.py``.

Timing: the publishers run at the control period, offset by ``publish_offset_s`` (1 ms) so that each
message carries the command computed at that period's start (a publish at the same instant as the
controller's update would see the previous command: Drake handles publishes before the next step's
updates).  The coil currents are an instantaneous sample of the rotating field's currents for
monitoring; the rig's current loop synthesises the 15 Hz rotation from the dipole command.

``run_hardware`` advances the diagram in real time; ``python -m diagrams.hardware --help`` runs it
against a rig.  ``diagrams.rig_emulator`` is the far side of the same channels, for tests.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass, field

from drake import lcmt_drake_signal, lcmt_image
from pydrake.lcm import DrakeLcm, DrakeLcmInterface
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.lcm import (
    ApplyLcmBusConfig,
    LcmInterfaceSystem,
    LcmPublisherSystem,
    LcmSubscriberSystem,
)
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from diagrams import control_stack
from diagrams.rig_interface import LcmChannels, scenario_camera, scenario_marker
from eddy_drake import lcm_messages, scenario_build
from eddy_drake.config import Scenario, load_scenario
from systems.aruco_pose_sensor import ArucoPoseSensor
from systems.camera_interlock import CameraInterlock
from systems.lcm_image_receiver import LcmImageReceiver
from systems.vector_to_lcm_signal import VectorToLcmSignal
from systems.video_capture_source import VideoCaptureSource

DEFAULT_PUBLISH_OFFSET_S = 1e-3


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

    Raises:
        ValueError: if ``camera_source`` cannot be opened or an argument is out of range.
    """
    channels = channels if channels is not None else LcmChannels()
    sensing = scenario.sensing
    frame_period = 1.0 / sensing.rate_hz
    camera_model = scenario_camera(scenario, "the rig's pose sensor")
    source_count = scenario_build.source_layout(scenario).count
    timeout = scenario.sources.watchdog_timeout_s if camera_timeout_s is None else camera_timeout_s
    if not 0.0 < publish_offset_s < scenario.controller.period_s:
        raise ValueError(
            f"publish_offset_s: must be in (0, controller.period_s = "
            f"{scenario.controller.period_s}) (got {publish_offset_s})"
        )

    builder = DiagramBuilder()
    lcm_interface = None
    if lcm is None and add_lcm_interface:
        # The scenario's buses, each pumped by an LcmInterfaceSystem (which is the bus).
        lcm = lcm_interface = ApplyLcmBusConfig(scenario.lcm_buses, builder).Find(
            "make_hardware", "default"
        )
    elif lcm is None:
        lcm = DrakeLcm(scenario.lcm_buses["default"])
    elif add_lcm_interface:
        lcm_interface = builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))

    image_subscriber = None
    if camera_source is None:
        image_subscriber = builder.AddNamedSystem(
            "camera_image_subscriber",
            LcmSubscriberSystem.Make(channels.camera_image, lcmt_image, lcm),
        )
        camera = builder.AddNamedSystem(
            "camera_image_receiver",
            LcmImageReceiver(
                camera_model.width,
                camera_model.height,
                period_s=frame_period,
                time_stamp=image_time_stamp,
            ),
        )
        builder.Connect(image_subscriber.get_output_port(), camera.GetInputPort("lcmt_image"))
    else:
        camera = builder.AddNamedSystem(
            "video_capture_source",
            VideoCaptureSource(
                camera_source, camera_model.width, camera_model.height, period_s=frame_period
            ),
        )
    pose_sensor = builder.AddNamedSystem(
        "aruco_pose_sensor",
        ArucoPoseSensor(camera_model, scenario_marker(scenario), period_s=frame_period),
    )
    builder.Connect(camera.GetOutputPort("image"), pose_sensor.GetInputPort("image"))
    builder.Connect(camera.GetOutputPort("image_time"), pose_sensor.GetInputPort("image_time"))

    # Looked up on the module at call time, so a test can spy on it.
    stack = control_stack.add_control_stack(builder, scenario)
    builder.Connect(pose_sensor.GetOutputPort("measured_pose"), stack.measured_pose_input)

    interlock = builder.AddNamedSystem(
        "camera_interlock", CameraInterlock(source_count, timeout, period_s=frame_period)
    )
    builder.Connect(
        pose_sensor.GetOutputPort("measured_pose"), interlock.GetInputPort("measured_pose")
    )
    builder.Connect(stack.dipole_commands_output, interlock.GetInputPort("dipole_commands"))
    builder.Connect(stack.coil_currents_output, interlock.GetInputPort("coil_currents"))

    publishers = {}
    for name, coordinates, channel in [
        (
            "dipole_commands",
            lcm_messages.dipole_command_coordinates(source_count),
            channels.dipole_commands,
        ),
        (
            "coil_currents",
            lcm_messages.coil_current_coordinates(source_count),
            channels.coil_currents,
        ),
    ]:
        to_message = builder.AddNamedSystem(f"{name}_to_lcm", VectorToLcmSignal(coordinates))
        publisher = builder.AddNamedSystem(
            f"{name}_publisher",
            LcmPublisherSystem.Make(
                channel,
                lcmt_drake_signal,
                lcm,
                publish_period=scenario.controller.period_s,
                publish_offset=publish_offset_s,
            ),
        )
        builder.Connect(interlock.GetOutputPort(name), to_message.GetInputPort("signal"))
        builder.Connect(to_message.GetOutputPort("message"), publisher.get_input_port())
        publishers[name] = publisher

    loggers = {}
    for name, port in [
        ("measured_pose", pose_sensor.GetOutputPort("measured_pose")),
        ("estimated_state", stack.tracker.GetOutputPort("estimated_state")),
        ("desired_state", stack.reference.GetOutputPort("desired_state")),
        ("command", stack.controller.GetOutputPort("command")),
        ("object_parameters", stack.estimator.GetOutputPort("object_parameters")),
        ("camera_fresh", interlock.GetOutputPort("camera_fresh")),
    ]:
        loggers[name] = LogVectorOutput(port, builder, scenario.simulation.log_period_s)
        loggers[name].set_name(f"log_{name}")
    diagram = builder.Build()
    diagram.set_name(f"hardware_{scenario.name}")
    return HardwareDiagram(
        diagram=diagram,
        stack=stack,
        lcm=lcm,
        channels=channels,
        camera=camera,
        image_subscriber=image_subscriber,
        pose_sensor=pose_sensor,
        interlock=interlock,
        dipole_command_publisher=publishers["dipole_commands"],
        coil_current_publisher=publishers["coil_currents"],
        lcm_interface=lcm_interface,
        loggers=loggers,
    )


def run_hardware(
    hardware: HardwareDiagram, duration_s: float, *, realtime_rate: float = 1.0
) -> Simulator:
    """Advances the hardware diagram for ``duration_s`` at ``realtime_rate`` (1: the wall clock)."""
    simulator = Simulator(hardware.diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    simulator.Initialize()
    simulator.AdvanceTo(duration_s)
    return simulator


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m diagrams.hardware",
        description="Run the control stack against the rig over LCM (see notes/hardware.md).",
    )
    parser.add_argument("scenario", help="a YAML file, or the name of a shipped scenario")
    parser.add_argument("--scenario-text", default=None)
    parser.add_argument("--duration", type=float, required=True, help="s of wall-clock time")
    parser.add_argument(
        "--camera",
        default=None,
        help="a camera device index or a video file; default: frames on the LCM image channel",
    )
    parser.add_argument("--channel-prefix", default="", help="prefix on every channel name")
    args = parser.parse_args(argv)
    scenario = load_scenario(args.scenario, scenario_text=args.scenario_text)
    camera = args.camera
    if camera is not None and camera.isdigit():
        camera = int(camera)
    # The bus is the scenario's lcm_buses.default (e.g. --scenario-text
    # "lcm_buses: {default: {lcm_url: 'udpm://239.255.76.67:7667?ttl=0'}}").
    hardware = make_hardware(
        scenario,
        camera_source=camera,
        channels=LcmChannels().prefixed(args.channel_prefix),
    )
    started = time.perf_counter()
    run_hardware(hardware, args.duration)
    print(f"ran {args.duration:.1f} s in {time.perf_counter() - started:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
