"""The rig emulator: the far side of the hardware diagram's LCM channels, and both in one process.

``make_rig_emulator(scenario, lcm=...)``: the simulated station (``MakeEddyStation``, the very world
``make_simulation`` runs: MultibodyPlant body, EddyWrenchPlant with the scenario's truth model,
TankDrag in the tank, the rendered ``ArucoCamera``) plus LCM adapters: the dipole commands
(``lcmt_drake_signal`` on EDDY_DIPOLE_COMMANDS) go into the station's ``dipole_commands`` port and
its ``camera_image`` goes out as ``lcmt_image`` on EDDY_CAMERA_IMAGE.  Before the first command
arrives the field is zero.

Like the rig, the emulator protects itself: a received command is clipped to the rig's
limits (``lcm_messages.sanitize_dipole_commands``: the driver's own per-axis cap, so 1e6 A m^2
becomes the cap); a command that does not unpack (wrong size, NaN, Inf) is dropped, counted and
gives zero field; and its own watchdog zeroes the field once no new command has arrived for
``command_timeout_s`` (default: one control period plus the scenario's watchdog timeout) on its
own clock.

Superposition (``controller.actuation: superposition``): the emulator also takes every source's
phasor (6 n on EDDY_DIPOLE_PHASORS) into the station's ``dipole_phasors`` port, with the same
protection: each source scaled into the rig's limits (``lcm_messages.sanitize_dipole_phasors``),
a bad message dropped and counted (zero field), and the same watchdog.  ``rig_takes_phasors=False``
emulates a rig that takes one source at a time: no phasor channel, and a world driven one source
at a time.

``make_hardware_in_the_loop(scenario)``: the hardware diagram (``eddy_drake.diagrams.hardware_diagram``) and the
emulator as two subsystems of one top-level diagram, on one ``DrakeLcm("memq://")`` pumped by a
single ``LcmInterfaceSystem``.  One Simulator advances both, so message delivery is deterministic:
a message published at time t (a publish event, at the end of the step that reaches t) is dispatched
when the Simulator next asks for the next update time, and the subscriber takes it in with an
unrestricted update at that same t.  No threads, no wall clock, no network.

Latency chain (camera frame period T): the emulator renders at kT and publishes at kT + 1 ms;
the hardware's receiver takes the frame in at its (k+1)T poll, stamped on arrival; the pose sensor
processes it at (k+2)T.  The dipole command computed at a control update reaches the emulator's
field 1 ms later.
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
from dataclasses import dataclass, field

import numpy as np
from drake import lcmt_drake_signal, lcmt_image
from pydrake.lcm import DrakeLcm, DrakeLcmInterface
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from eddy_drake.diagrams.control_stack import add_loggers
from eddy_drake.diagrams.hardware_diagram import HardwareDiagram, make_hardware
from eddy_drake.diagrams.rig_interface import (
    IN_PROCESS_LCM_URL,
    LcmChannels,
    scenario_camera,
    scenario_lcm,
)
from eddy_drake.diagrams.simulation import set_initial_conditions, station_handles
from eddy_drake.diagrams.station import DEFAULT_PUBLISH_OFFSET_S, MakeEddyStation
from eddy_drake.rig import lcm_messages
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.checks import check_pose
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import Scenario
from eddy_drake.systems.aruco_camera import ArucoCamera
from eddy_drake.systems.image_to_lcm_image import ImageToLcmImage
from eddy_drake.systems.lcm_signal_to_vector import LcmSignalToVector
from eddy_drake.systems.untrusted_lcm_subscriber import make_untrusted_subscriber


@dataclass
class RigEmulatorDiagram:
    """The emulator and its systems.  ``plant``, ``body_index`` and ``planar_joint`` are what
    ``eddy_drake.diagrams.simulation.set_initial_conditions`` needs."""

    diagram: Diagram
    plant: object
    body_index: object
    planar_joint: object
    camera: ArucoCamera
    dipole_command_subscriber: LcmSubscriberSystem
    dipole_command_receiver: LcmSignalToVector
    image_publisher: LcmPublisherSystem
    lcm_interface: LcmInterfaceSystem | None
    loggers: dict[str, VectorLogSink] = field(default_factory=dict)
    station: Diagram | None = None
    dipole_phasor_receiver: LcmSignalToVector | None = None


def make_rig_emulator(
    scenario: Scenario,
    *,
    lcm: DrakeLcmInterface,
    channels: LcmChannels | None = None,
    image_compression: str = "none",
    publish_offset_s: float = DEFAULT_PUBLISH_OFFSET_S,
    add_lcm_interface: bool = True,
    command_timeout_s: float | None = None,
    meshcat=None,
    rig_takes_phasors: bool = True,
) -> RigEmulatorDiagram:
    """Builds the emulator of the rig of ``scenario`` (see the module docstring).

    Args:
        scenario: the world (object, sources, tank, truth model) and the camera (``sensing``:
            height, focal length, frame rate, image noise, marker side; noise seeded by
            ``simulation.seed``).
        lcm: the bus shared with the hardware diagram.
        channels: LCM channel names (default ``LcmChannels()``).
        image_compression: "none", "zlib", "png" or "jpeg" for the published frames.
        publish_offset_s: the image publisher's offset after each camera frame (so that it sends
            the frame just rendered); less than the frame period.
        add_lcm_interface: add an ``LcmInterfaceSystem`` pumping ``lcm`` (False inside a diagram
            that already has one).
        command_timeout_s: the emulator's watchdog: no new command for this long (s) zeroes the
            field (default: ``controller.period_s + sources.watchdog_timeout_s``).
        meshcat: draw the emulated world in this Meshcat (as ``hardware_sim``'s visualisation).
        rig_takes_phasors: superposition only: False emulates a rig that takes one source at a
            time (module docstring).
    """
    channels = channels if channels is not None else LcmChannels()
    sensing = scenario.sensing
    frame_period = 1.0 / sensing.rate_hz
    if not 0.0 < publish_offset_s < frame_period:
        raise ValueError(
            f"publish_offset_s: must be in (0, the frame period {frame_period:.4f} s) "
            f"(got {publish_offset_s})"
        )
    layout = scenario_build.source_layout(scenario)
    source_count = layout.count
    limits = scenario_build.omnimagnet_limits(scenario)
    # The station renders the scenario's !ArucoCamera (the default one for a !NoisyPose scenario).
    camera_model = scenario_camera(scenario_build.with_camera(scenario))
    if command_timeout_s is None:
        command_timeout_s = scenario.controller.period_s + scenario.sources.watchdog_timeout_s

    superposed = scenario.controller.actuation == "superposition" and rig_takes_phasors
    world = _rig_world(scenario, rig_takes_phasors)
    builder = DiagramBuilder()
    lcm_interface = None
    if add_lcm_interface:
        lcm_interface = builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    station = builder.AddNamedSystem("station", MakeEddyStation(world, meshcat, render_camera=True))
    plant, body_index, planar_joint = station_handles(station)

    subscriber, receiver = _add_command_receiver(
        builder,
        "dipole_command",
        channels.dipole_commands,
        lcm,
        LcmSignalToVector(
            lcm_messages.dipole_command_size(source_count),
            sanitize=lambda values: lcm_messages.sanitize_dipole_commands(values, layout, limits),
            timeout_s=command_timeout_s,
            period_s=frame_period,
        ),
    )
    builder.Connect(receiver.GetOutputPort("signal"), station.GetInputPort("dipole_commands"))
    phasor_receiver = None
    if superposed:
        _, phasor_receiver = _add_command_receiver(
            builder,
            "dipole_phasor",
            channels.dipole_phasors,
            lcm,
            LcmSignalToVector(
                lcm_messages.dipole_phasor_size(source_count),
                sanitize=lambda values: lcm_messages.sanitize_dipole_phasors(
                    values, layout, limits
                ),
                timeout_s=command_timeout_s,
                period_s=frame_period,
            ),
        )
        builder.Connect(
            phasor_receiver.GetOutputPort("signal"), station.GetInputPort("dipole_phasors")
        )
    _add_zero_coil_currents(builder, station, source_count)

    publisher = _add_image_publisher(
        builder,
        station,
        camera_model,
        channels.camera_image,
        lcm,
        frame_period,
        image_compression,
        publish_offset_s,
    )

    loggers = _add_loggers(builder, station, scenario, superposed)
    diagram = builder.Build()
    diagram.set_name(f"rig_emulator_{scenario.name}")
    return RigEmulatorDiagram(
        diagram=diagram,
        plant=plant,
        body_index=body_index,
        planar_joint=planar_joint,
        camera=station.GetSubsystemByName("aruco_camera"),
        dipole_command_subscriber=subscriber,
        dipole_command_receiver=receiver,
        image_publisher=publisher,
        lcm_interface=lcm_interface,
        loggers=loggers,
        station=station,
        dipole_phasor_receiver=phasor_receiver,
    )


def _rig_world(scenario: Scenario, rig_takes_phasors: bool) -> Scenario:
    """The scenario of the emulated world: a rig that takes one source at a time is driven one
    source at a time, whatever the controller does."""
    world = scenario
    if scenario.controller.actuation == "superposition" and not rig_takes_phasors:
        world = copy.deepcopy(scenario)
        world.controller.actuation = "one_at_a_time"  # the rig's world: one source at a time
    return world


def _add_zero_coil_currents(builder, station, source_count: int) -> None:
    # The rig does not report its coil currents back; the emulator's are zero.
    no_currents = builder.AddNamedSystem(
        "coil_currents_zero", ConstantVectorSource(np.zeros(3 * source_count))
    )
    builder.Connect(no_currents.get_output_port(), station.GetInputPort("coil_currents"))


def _add_loggers(builder, station, scenario: Scenario, superposed: bool) -> dict:
    """Loggers of the emulated world: the true state and the commands it applied."""
    ports = [
        ("true_state", station.GetOutputPort("true_state")),
        ("dipole_commands", station.GetOutputPort("applied_dipole_commands")),
    ]
    if superposed:
        ports.append(("dipole_phasors", station.GetOutputPort("applied_dipole_phasors")))
    return add_loggers(builder, ports, scenario.simulation.log_period_s)


def _add_command_receiver(builder, name: str, channel: str, lcm, receiver_system):
    """The subscriber of one command channel (untrusted bytes) and its receiver, ``name``_subscriber
    and ``name``_receiver, connected; returns both."""
    subscriber = builder.AddNamedSystem(
        f"{name}_subscriber", make_untrusted_subscriber(channel, lcmt_drake_signal, lcm)
    )
    receiver = builder.AddNamedSystem(f"{name}_receiver", receiver_system)
    builder.Connect(subscriber.get_output_port(), receiver.GetInputPort("message"))
    return subscriber, receiver


def _add_image_publisher(
    builder, station, camera_model, channel, lcm, frame_period, compression, publish_offset_s
):
    """The station's rendered frames as ``lcmt_image`` on ``channel``, once per frame."""
    to_message = builder.AddNamedSystem(
        "image_to_lcm",
        ImageToLcmImage(
            camera_model.width,
            camera_model.height,
            frame_period_s=frame_period,
            compression=compression,
        ),
    )
    builder.Connect(station.GetOutputPort("camera_image"), to_message.GetInputPort("image"))
    builder.Connect(
        station.GetOutputPort("camera_image_time"), to_message.GetInputPort("image_time")
    )
    publisher = builder.AddNamedSystem(
        "camera_image_publisher",
        LcmPublisherSystem.Make(
            channel,
            lcmt_image,
            lcm,
            publish_period=frame_period,
            publish_offset=publish_offset_s,
        ),
    )
    builder.Connect(to_message.GetOutputPort("lcmt_image"), publisher.get_input_port())
    return publisher


@dataclass
class HardwareInTheLoop:
    diagram: Diagram
    hardware: HardwareDiagram
    emulator: RigEmulatorDiagram
    lcm: DrakeLcmInterface
    lcm_interface: LcmInterfaceSystem


def make_hardware_in_the_loop(
    scenario: Scenario,
    *,
    lcm: DrakeLcmInterface | None = None,
    channels: LcmChannels | None = None,
    rig_takes_phasors: bool = True,
    **hardware_options,
) -> HardwareInTheLoop:
    """The hardware diagram and the rig emulator in one diagram on one in-process LCM.

    Args:
        scenario: as for ``make_hardware`` and ``make_rig_emulator``.
        lcm: default ``DrakeLcm("memq://")``.  Pass only an in-process URL: a network bus would
            also carry (and deliver to this process) other processes' traffic.
        channels: LCM channel names (default ``LcmChannels()``).
        rig_takes_phasors: superposition only: False for a rig that takes one source at a time.
        hardware_options: further keyword arguments of ``make_hardware`` (e.g. camera_timeout_s).
    """
    lcm = lcm if lcm is not None else DrakeLcm(IN_PROCESS_LCM_URL)
    channels = channels if channels is not None else LcmChannels()
    hardware = make_hardware(
        scenario,
        lcm=lcm,
        channels=channels,
        add_lcm_interface=False,
        rig_takes_phasors=rig_takes_phasors,
        **hardware_options,
    )
    emulator = make_rig_emulator(
        scenario,
        lcm=lcm,
        channels=channels,
        add_lcm_interface=False,
        rig_takes_phasors=rig_takes_phasors,
    )
    builder = DiagramBuilder()
    lcm_interface = builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    builder.AddNamedSystem("hardware", hardware.diagram)
    builder.AddNamedSystem("rig_emulator", emulator.diagram)
    diagram = builder.Build()
    diagram.set_name(f"hardware_in_the_loop_{scenario.name}")
    return HardwareInTheLoop(diagram, hardware, emulator, lcm, lcm_interface)


def simulator_for(diagram: Diagram, scenario: Scenario, *, realtime_rate: float = 0.0) -> Simulator:
    """A Simulator configured by ``scenario.simulator_config``, at ``realtime_rate``."""
    simulator = Simulator(diagram)
    config = copy.deepcopy(scenario.simulator_config)
    config.target_realtime_rate = realtime_rate
    ApplySimulatorConfig(config, simulator)
    return simulator


def initialise(
    simulator: Simulator,
    emulator: RigEmulatorDiagram,
    scenario: Scenario,
    initial_pose=None,
) -> None:
    """Puts the emulated object at ``initial_pose`` (default: the scenario's) and initialises."""
    context = simulator.get_mutable_context()
    set_initial_conditions(emulator, context, scenario, pose=initial_pose)
    simulator.Initialize()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eddy_drake.diagrams.rig_emulator",
        description="Emulate the rig on an LCM bus for a separate hardware process.",
    )
    parser.add_argument("scenario")
    parser.add_argument("--scenario-text", default=None)
    parser.add_argument("--duration", type=float, required=True, help="s of wall-clock time")
    parser.add_argument("--channel-prefix", default="")
    parser.add_argument("--image-compression", default="none")
    parser.add_argument(
        "--offset", type=float, nargs=2, default=(0.0, 0.0), help="initial x, y offset, m"
    )
    args = parser.parse_args(argv)

    def error(message: str) -> int:
        print(f"python -m eddy_drake.diagrams.rig_emulator: {message}", file=sys.stderr)
        return 2

    if not (math.isfinite(args.duration) and args.duration > 0.0):
        return error(f"--duration: must be a finite number of seconds > 0 (got {args.duration})")
    if not all(math.isfinite(v) for v in args.offset):
        return error(f"--offset: must be finite (got {list(args.offset)})")
    if args.image_compression not in lcm_messages.IMAGE_COMPRESSIONS:
        return error(
            f"--image-compression: must be one of {sorted(lcm_messages.IMAGE_COMPRESSIONS)} "
            f"(got {args.image_compression!r})"
        )
    try:
        scenario = load_scenario(args.scenario, scenario_text=args.scenario_text)
        pose = scenario_build.initial_pose(scenario)
        pose[0:2] += np.asarray(args.offset)
        # The start must be a pose the scenario's own checks accept (inside the walls).
        check_pose(scenario, pose, f"--offset {args.offset[0]:g} {args.offset[1]:g}")
        lcm = scenario_lcm(scenario)
        emulator = make_rig_emulator(
            scenario,
            lcm=lcm,
            channels=LcmChannels().prefixed(args.channel_prefix),
            image_compression=args.image_compression,
        )
    except ValueError as problem:  # ScenarioError, a bad URL or option: named in the message
        return error(str(problem))
    simulator = simulator_for(emulator.diagram, scenario, realtime_rate=1.0)
    initialise(simulator, emulator, scenario, pose)
    simulator.AdvanceTo(args.duration)
    receiver = emulator.dipole_command_receiver
    counts = receiver.counts(receiver.GetMyContextFromRoot(simulator.get_context()))
    print(
        "rig emulator: commands " + ", ".join(f"{n} {name}" for name, n in counts.items()),
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
