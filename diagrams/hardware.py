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

``run_hardware`` advances the diagram in real time; ``python -m eddy_drake.diagrams.hardware --help`` runs it
against a rig.  ``eddy_drake.diagrams.rig_emulator`` is the far side of the same channels, for tests.

Fail safe (issue 9; when in doubt, zero field):
* every frame is validated where it enters (``LcmImageReceiver``, ``VideoCaptureSource``): a bad,
  mis-stamped or frozen frame is dropped and counted, never raised out of ``AdvanceTo``; the
  ``CameraInterlock`` zeroes the outputs once the newest valid detection is ``camera_timeout_s``
  old, and for any non-finite command;
* every way ``run_hardware`` ends (the duration reached, an exception, SIGINT, SIGTERM, SIGHUP)
  publishes zero dipole commands and zero coil currents first (``publish_zero_commands``): a
  signal sets a flag that the Simulator's monitor turns into a clean termination, and a
  ``finally`` publishes the zeros.  Only SIGKILL or a power cut can skip that; the rig's own
  watchdog (the emulator's ``command_timeout_s``) covers those;
* a status line on stderr (every ``status_period_s`` and at the end) reports the frames received,
  dropped, rejected (time stamp) and frozen, and the interlock's state;
* ``record_commands``: every message seen on the two command channels, including the final
  zeros, is appended to a JSON-lines file and fsynced (what the SIGTERM test reads: tests use
  ``memq://`` only, so the test process cannot listen to a subprocess's bus).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from drake import lcmt_drake_signal
from pydrake.lcm import DrakeLcm, DrakeLcmInterface
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.lcm import (
    LcmInterfaceSystem,
    LcmPublisherSystem,
    LcmSubscriberSystem,
)
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from eddy_drake.diagrams import control_stack
from eddy_drake.diagrams.rig_interface import IN_PROCESS_LCM_URL, LcmChannels, scenario_lcm
from eddy_drake.diagrams.station import DEFAULT_PUBLISH_OFFSET_S, MakeEddyStation
from eddy_drake.rig import lcm_messages
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import Scenario, ScenarioError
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


STOP_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


@dataclass
class HardwareRun:
    simulator: Simulator
    stopped_by_signal: int | None
    status: dict


def publish_zero_commands(hardware: HardwareDiagram, time_s: float = 0.0) -> None:
    """Publishes zero dipole commands and zero coil currents on the rig's channels, now."""
    count = hardware.stack.driver.layout.count
    outgoing = [
        (hardware.channels.dipole_commands, lcm_messages.dipole_command_coordinates(count)),
        (hardware.channels.coil_currents, lcm_messages.coil_current_coordinates(count)),
    ]
    if hardware.dipole_phasor_publisher is not None:
        outgoing.append(
            (hardware.channels.dipole_phasors, lcm_messages.dipole_phasor_coordinates(count))
        )
    for channel, coordinates in outgoing:
        message = lcm_messages.pack_signal(
            np.zeros(len(coordinates)), coordinates, time_s=time_s if math.isfinite(time_s) else 0.0
        )
        hardware.lcm.Publish(channel, message.encode())


class CommandRecorder:
    """Appends every message on the command channels to a JSON-lines file, fsynced per line:
    {"channel", "timestamp_us", "val"}.  Subscribes on the hardware's own bus, so it records what
    was published (a memq:// bus delivers a process's messages to itself)."""

    def __init__(self, lcm: DrakeLcmInterface, channels: LcmChannels, path: str | os.PathLike):
        self._file = open(path, "w", encoding="utf-8")  # a log stream, not a result file
        self._lcm = lcm
        for channel in (channels.dipole_commands, channels.coil_currents, channels.dipole_phasors):
            lcm.Subscribe(channel, lambda data, channel=channel: self._write(channel, data))

    def _write(self, channel: str, data: bytes) -> None:
        message = lcmt_drake_signal.decode(data)
        record = {"channel": channel, "timestamp_us": message.timestamp, "val": list(message.val)}
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def drain(self) -> None:
        """Records what is still queued (the final zeros)."""
        for _ in range(3):
            self._lcm.HandleSubscriptions(10)

    def close(self) -> None:
        self._file.close()


def hardware_status(hardware: HardwareDiagram, root_context) -> dict:
    """Frames by outcome (received, dropped, rejected, frozen, ...) and the interlock's state."""
    camera_context = hardware.camera.GetMyContextFromRoot(root_context)
    interlock_context = hardware.interlock.GetMyContextFromRoot(root_context)
    fresh = hardware.interlock.GetOutputPort("camera_fresh").Eval(interlock_context)[0] > 0.5
    return {
        "time_s": root_context.get_time(),
        "frames": hardware.camera.counts(camera_context),
        "field_allowed": bool(fresh),
    }


def format_status(status: dict) -> str:
    frames = ", ".join(f"{count} {name}" for name, count in status["frames"].items())
    interlock = "field allowed" if status["field_allowed"] else "ZERO (no fresh valid detection)"
    return f"hardware t={status['time_s']:.1f} s: frames {frames}; interlock {interlock}"


@contextlib.contextmanager
def _stop_on_signals(flag: dict):
    """Turns SIGINT/SIGTERM/SIGHUP into flag["signal"] (main thread only; restored on exit)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}

    def handler(number, frame):
        flag["signal"] = number

    for number in STOP_SIGNALS:
        previous[number] = signal.signal(number, handler)
    try:
        yield
    finally:
        for number, old in previous.items():
            signal.signal(number, old)


def run_hardware(
    hardware: HardwareDiagram,
    duration_s: float,
    *,
    realtime_rate: float = 1.0,
    simulator: Simulator | None = None,
    status_period_s: float | None = 5.0,
    record_commands: str | os.PathLike | None = None,
    initialise=None,
) -> HardwareRun:
    """Advances the hardware diagram for ``duration_s`` at ``realtime_rate`` (1: the wall clock;
    0: as fast as possible), and publishes zero commands however it ends (module docstring).

    Args:
        simulator: a Simulator of a diagram that contains ``hardware.diagram`` (the
            hardware-in-the-loop diagram); default: one of ``hardware.diagram``.
        status_period_s: the status line's period in diagram time (None: only at the end).
        record_commands: a JSON-lines file for every command message (see ``CommandRecorder``).
        initialise: called with the simulator instead of ``simulator.Initialize()``.

    Returns:
        a ``HardwareRun``: the simulator, the signal that stopped the run (None: the duration was
        reached) and the final status.
    """
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ValueError(f"duration_s: must be finite and > 0 (got {duration_s})")
    recorder = (
        CommandRecorder(hardware.lcm, hardware.channels, record_commands)
        if (record_commands is not None)
        else None
    )
    simulator = simulator if simulator is not None else Simulator(hardware.diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    flag = {"signal": None}
    next_status = [status_period_s if status_period_s else math.inf]

    def monitor(root_context):
        if status_period_s and root_context.get_time() >= next_status[0]:
            print(format_status(hardware_status(hardware, root_context)), file=sys.stderr)
            next_status[0] += status_period_s
        if flag["signal"] is not None:
            return EventStatus.ReachedTermination(
                hardware.diagram, f"stopped by signal {flag['signal']}"
            )
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    try:
        with _stop_on_signals(flag):
            if initialise is not None:
                initialise(simulator)
            else:
                simulator.Initialize()
            if flag["signal"] is None:
                simulator.AdvanceTo(duration_s)
    finally:
        publish_zero_commands(hardware, simulator.get_context().get_time())
        if recorder is not None:
            recorder.drain()
            recorder.close()
    status = hardware_status(hardware, simulator.get_context())
    print(format_status(status), file=sys.stderr)
    return HardwareRun(simulator, flag["signal"], status)


def _error(message: str) -> int:
    print(f"python -m eddy_drake.diagrams.hardware: {message}", file=sys.stderr)
    return 2


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eddy_drake.diagrams.hardware",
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
    parser.add_argument(
        "--realtime-rate", type=float, default=1.0, help="1: the wall clock; 0: as fast as possible"
    )
    parser.add_argument(
        "--status-period", type=float, default=5.0, help="s between status lines on stderr"
    )
    parser.add_argument(
        "--record-commands",
        default=None,
        help="also append every command message to this JSON-lines file (fsynced)",
    )
    parser.add_argument(
        "--one-source-rig",
        action="store_true",
        help="superposition only: the rig takes one source at a time (rotating commands); a "
        "phasor command that is not one rotating source is sent as zero field",
    )
    parser.add_argument(
        "--rig-emulator",
        action="store_true",
        help="run against the rig emulator in this process, on memq:// (a dry run)",
    )
    args = parser.parse_args(argv)
    for name in ("duration", "realtime_rate", "status_period"):
        value = getattr(args, name)
        if not (math.isfinite(value) and (value > 0.0 or (name == "realtime_rate" and value == 0))):
            return _error(f"--{name.replace('_', '-')}: must be a finite number > 0 (got {value})")
    if args.record_commands is not None:
        parent = Path(args.record_commands).resolve().parent
        if not parent.is_dir() or Path(args.record_commands).is_dir():
            return _error(f"--record-commands: cannot write {args.record_commands!r}")
    try:
        scenario = load_scenario(args.scenario, scenario_text=args.scenario_text)
    except ScenarioError as error:
        return _error(str(error))
    camera = args.camera
    if camera is not None and camera.isdigit():
        camera = int(camera)
    channels = LcmChannels().prefixed(args.channel_prefix)
    if args.rig_emulator and camera is not None:
        return _error("--rig-emulator: runs on memq:// with the emulator's camera (no --camera)")
    # The bus is the scenario's lcm_buses.default, Drake's DrakeLcmParams (e.g. --scenario-text
    # "lcm_buses: {default: {lcm_url: 'udpm://239.255.76.67:7667?ttl=0'}}"); "": LCM's default.
    try:
        lcm = DrakeLcm(IN_PROCESS_LCM_URL) if args.rig_emulator else scenario_lcm(scenario)
    except ValueError as error:
        return _error(str(error))
    simulator = initialise = None
    try:
        if args.rig_emulator:
            from eddy_drake.diagrams import rig_emulator

            hil = rig_emulator.make_hardware_in_the_loop(
                scenario,
                lcm=lcm,
                channels=channels,
                rig_takes_phasors=not args.one_source_rig,
            )
            hardware = hil.hardware
            simulator = rig_emulator.simulator_for(hil.diagram, scenario)

            def initialise(sim):
                rig_emulator.initialise(sim, hil.emulator, scenario)
        else:
            hardware = make_hardware(
                scenario,
                lcm=lcm,
                camera_source=camera,
                channels=channels,
                rig_takes_phasors=not args.one_source_rig,
            )
    except ValueError as error:
        return _error(str(error))
    started = time.perf_counter()
    run = run_hardware(
        hardware,
        args.duration,
        realtime_rate=args.realtime_rate,
        simulator=simulator,
        status_period_s=args.status_period,
        record_commands=args.record_commands,
        initialise=initialise,
    )
    print(
        f"ran {run.simulator.get_context().get_time():.1f} s in "
        f"{time.perf_counter() - started:.1f} s; published zero commands",
        file=sys.stderr,
    )
    if run.stopped_by_signal is not None:
        return 128 + int(run.stopped_by_signal)
    return 0


if __name__ == "__main__":
    sys.exit(main())
