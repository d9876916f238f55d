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
``diagrams.control_stack.add_control_stack``.  Hardware I/O lives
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

from pydrake.lcm import DrakeLcm, DrakeLcmInterface
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from diagrams import control_stack
from diagrams.rig_interface import LcmChannels
from diagrams.station import DEFAULT_PUBLISH_OFFSET_S, MakeEddyStation
from eddy_drake.config import Scenario, load_scenario
from systems.aruco_pose_sensor import ArucoPoseSensor
from systems.camera_interlock import CameraInterlock
from systems.lcm_image_receiver import LcmImageReceiver
from systems.video_capture_source import VideoCaptureSource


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
        scenario: the same scenario a simulation runs; the ``sensing`` block gives the camera
            (height, focal length, frame rate) and the marker side.
        lcm: the LCM bus; default ``DrakeLcm()`` (the ``LCM_DEFAULT_URL``, the rig's network).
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
        ),
    )
    # Looked up on the module at call time, so a test can spy on it.
    stack = control_stack.add_control_stack(builder, scenario)
    control_stack.connect_control_stack(builder, station, stack)

    loggers = {}
    for name, port in [
        ("measured_pose", station.GetOutputPort("measured_pose")),
        ("estimated_state", stack.tracker.GetOutputPort("estimated_state")),
        ("desired_state", stack.reference.GetOutputPort("desired_state")),
        ("command", stack.controller.GetOutputPort("command")),
        ("object_parameters", stack.estimator.GetOutputPort("object_parameters")),
        ("camera_fresh", station.GetOutputPort("camera_fresh")),
    ]:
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
        "--lcm-url", default=None, help="LCM URL (default: LCM_DEFAULT_URL, or LCM's default)"
    )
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
    lcm = DrakeLcm(args.lcm_url) if args.lcm_url else DrakeLcm()
    hardware = make_hardware(
        scenario,
        lcm=lcm,
        camera_source=camera,
        channels=LcmChannels().prefixed(args.channel_prefix),
    )
    started = time.perf_counter()
    run_hardware(hardware, args.duration)
    print(f"ran {args.duration:.1f} s in {time.perf_counter() - started:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
