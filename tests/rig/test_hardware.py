"""The hardware diagram: LCM message layouts, structure, the loop closed over memq:// against the rig
emulator, the camera interlock, and a video file as the camera.

Only ``memq://`` (in-process) LCM is used: nothing leaves the process.
"""

import numpy as np
import pytest
from drake import lcmt_drake_signal, lcmt_image
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from eddy_drake.diagrams import control_stack, simulation
from eddy_drake.diagrams.hardware_diagram import make_hardware
from eddy_drake.diagrams.replay import record_simulated_video
from eddy_drake.diagrams.rig_emulator import initialise, make_hardware_in_the_loop, simulator_for
from eddy_drake.diagrams.rig_interface import (
    EDDY_CAMERA_IMAGE,
    EDDY_COIL_CURRENTS,
    EDDY_DIPOLE_COMMANDS,
    IN_PROCESS_LCM_URL,
    LcmChannels,
    scenario_camera,
    scenario_marker,
)
from eddy_drake.rig import lcm_messages
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.sensing.vision import MarkerRenderer

STACK_SYSTEMS = [
    "reference_trajectory",
    "pose_tracker",
    "wrench_inverse_controller",
    "adaptive_estimator",
    "omnimagnet_driver",
]
# 2 cm east, 1.5 cm south of where the square task starts (its centre): 25 mm off the reference.
START_OFFSET = np.array([0.02, -0.015])


PUBLISH_OFFSET_S = 1e-3  # eddy_drake.diagrams.hardware_diagram / rig_emulator: publishers run 1 ms after the update


@pytest.fixture(scope="module")
def scenario():
    """The shipped tank scenario on the rig: its camera rate, control period and watchdog."""
    return load_scenario("square_copper_tank", scenario_text="sensing: {sensor: !ArucoCamera {}}")


@pytest.fixture(scope="module")
def regulation_scenario():
    """The same rig, but the square stretched so far (240000 s) that over a minute its reference
    stays at the tank centre (it moves 0.6 um): a pure regulation task from the start offset."""
    return load_scenario(
        "square_copper_tank",
        scenario_text="sensing: {sensor: !ArucoCamera {}}\ntrajectory: {duration_s: 240000.0}",
    )


def _published_count(duration, period, offset=PUBLISH_OFFSET_S):
    """Periodic publishes at k period + offset <= duration, k = 0, 1, ..."""
    return int(np.floor((duration - offset) / period)) + 1


def _memq():
    return DrakeLcm(IN_PROCESS_LCM_URL)


# --- message layouts -----------------------------------------------------------------------------


@pytest.mark.parametrize("compression", ["none", "zlib", "png"])
def test_lossless_image_messages_round_trip_exactly(compression):
    frame = np.random.default_rng(3).integers(0, 256, (48, 64), dtype=np.uint8)
    message = lcm_messages.pack_grey_image(frame, time_s=1.25, sequence=7, compression=compression)
    decoded = lcmt_image.decode(message.encode())  # through the wire format
    assert decoded.header.utime == 1_250_000 and decoded.header.seq == 7
    assert (decoded.width, decoded.height) == (64, 48)
    np.testing.assert_array_equal(lcm_messages.unpack_grey_image(decoded), frame)


def test_colour_frames_become_grey_with_the_luma_weights():
    message = lcmt_image()
    message.width, message.height = 2, 1
    message.row_stride = 6
    message.pixel_format = lcmt_image.PIXEL_FORMAT_BGR
    message.channel_type = lcmt_image.CHANNEL_TYPE_UINT8
    message.compression_method = lcmt_image.COMPRESSION_METHOD_NOT_COMPRESSED
    message.data = bytes([10, 200, 50, 255, 255, 255])  # (B, G, R) pixels
    message.size = 6
    # 0.299 R + 0.587 G + 0.114 B = 14.95 + 117.4 + 1.14 = 133.49 -> 133; white stays 255.
    np.testing.assert_array_equal(lcm_messages.unpack_grey_image(message), [[133, 255]])


def test_an_empty_image_message_means_no_frame_and_bad_sizes_are_named():
    assert lcm_messages.unpack_grey_image(lcmt_image()) is None
    with pytest.raises(ValueError, match="image"):
        lcm_messages.pack_grey_image(np.zeros((4, 4, 3), np.uint8), time_s=0.0)
    truncated = lcm_messages.pack_grey_image(np.zeros((4, 4), np.uint8), time_s=0.0)
    truncated.data = truncated.data[:10]
    truncated.size = 10
    with pytest.raises(ValueError, match="message.data"):
        lcm_messages.unpack_grey_image(truncated)


def test_signal_messages_name_every_entry_and_check_the_size():
    names = lcm_messages.dipole_command_coordinates(2)
    assert len(names) == 10
    assert names[:5] == [
        "source0_dipole_strength",
        "source0_axis_x",
        "source0_axis_y",
        "source0_axis_z",
        "source0_frequency_hz",
    ]
    assert lcm_messages.coil_current_coordinates(2)[3] == "source1_coil_x"
    values = np.arange(10.0)
    message = lcmt_drake_signal.decode(lcm_messages.pack_signal(values, names, time_s=0.2).encode())
    assert message.timestamp == 200_000
    np.testing.assert_array_equal(lcm_messages.unpack_signal(message, 10), values)
    assert lcm_messages.unpack_signal(lcmt_drake_signal(), 10) is None
    with pytest.raises(ValueError, match="message.dim"):
        lcm_messages.unpack_signal(message, 15)
    with pytest.raises(ValueError, match="coordinates"):
        lcm_messages.pack_signal(values, names[:9], time_s=0.0)


# --- structure -----------------------------------------------------------------------------------


def test_hardware_diagram_has_the_stack_and_the_ports_but_no_plant(scenario):
    hardware = make_hardware(scenario, lcm=_memq())
    diagram = hardware.diagram
    assert diagram.get_name() == "hardware_square_copper_tank"
    for name in STACK_SYSTEMS + ["station"]:
        assert diagram.HasSubsystemNamed(name), name
    # The rig's side lives in the station, behind the ports a simulated station has too.
    station = hardware.station
    for name in [
        "lcm_interface",
        "camera_image_subscriber",
        "camera_image_receiver",
        "aruco_pose_sensor",
        "camera_interlock",
        "dipole_commands_to_lcm",
        "dipole_commands_publisher",
        "coil_currents_to_lcm",
        "coil_currents_publisher",
    ]:
        assert station.HasSubsystemNamed(name), name
    for name in ["plant", "eddy_wrench_plant", "tank_drag", "true_state"]:
        assert not station.HasSubsystemNamed(name), name
    # Every system is named (Drake's default names are the address, "drake/...").
    for system in [diagram, station]:
        assert all(not s.get_name().startswith("drake/") for s in system.GetSystems())


def test_simulation_and_hardware_use_the_same_add_control_stack(scenario, monkeypatch):
    original = control_stack.add_control_stack
    # make_simulation imported the very same function object.
    assert simulation.add_control_stack is original
    calls = []

    def spy(builder, scenario_arg):
        calls.append(scenario_arg)
        return original(builder, scenario_arg)

    monkeypatch.setattr(control_stack, "add_control_stack", spy)
    hardware = make_hardware(scenario, lcm=_memq())
    assert calls == [scenario]
    # The simulation's own pose sensing (the noisy stand-in) does not change the stack.
    sim = simulation.make_simulation(load_scenario("square_copper_tank"))
    for name in STACK_SYSTEMS:
        in_sim = sim.diagram.GetSubsystemByName(name)
        in_hardware = hardware.diagram.GetSubsystemByName(name)
        assert type(in_sim) is type(in_hardware)
        assert in_sim.num_input_ports() == in_hardware.num_input_ports()
        assert in_sim.num_output_ports() == in_hardware.num_output_ports()


def test_hardware_in_the_loop_nests_both_diagrams_on_one_lcm_pump(scenario):
    hil = make_hardware_in_the_loop(scenario)
    assert hil.lcm.get_lcm_url() == IN_PROCESS_LCM_URL
    for name in ["lcm_interface", "hardware", "rig_emulator"]:
        assert hil.diagram.HasSubsystemNamed(name)
    assert not hil.hardware.diagram.HasSubsystemNamed("lcm_interface")
    assert not hil.emulator.diagram.HasSubsystemNamed("lcm_interface")
    assert hil.emulator.diagram.HasSubsystemNamed("station")
    for name in ["plant", "eddy_wrench_plant", "tank_drag", "aruco_camera"]:
        assert hil.emulator.station.HasSubsystemNamed(name)


# --- closed loop over LCM ------------------------------------------------------------------------


@pytest.mark.slow
def test_the_loop_closes_over_lcm_and_drives_the_object_to_the_reference(regulation_scenario):
    """60 s with the object starting 25 mm off the reference; the camera is the emulator's
    rendered frames, the field the emulator's response to the commands published over LCM."""
    scenario = regulation_scenario
    channels = LcmChannels().prefixed("TEST_")
    hil = make_hardware_in_the_loop(scenario, channels=channels)
    counts = {channels.camera_image: 0, channels.dipole_commands: 0, channels.coil_currents: 0}
    dipole_messages = []

    def counter(channel):
        def handler(data):
            counts[channel] += 1
            if channel == channels.dipole_commands:
                dipole_messages.append(lcmt_drake_signal.decode(data))

        return handler

    for channel in counts:
        hil.lcm.Subscribe(channel, counter(channel))
    simulator = simulator_for(hil.diagram, scenario)
    pose = scenario_build.initial_pose(scenario)
    pose[0:2] += START_OFFSET
    initialise(simulator, hil.emulator, scenario, pose)
    duration = 60.0
    simulator.AdvanceTo(duration)
    hil.lcm.HandleSubscriptions(0)  # the messages of the last step
    context = simulator.get_context()

    # Messages flow at the scheduled rates: a frame per camera period, a command and a coil
    # current sample per control period (at 10 Hz and 5 Hz: 600 and 300 in 60 s).
    frame_period = 1.0 / scenario.sensing.rate_hz
    commands = _published_count(duration, scenario.controller.period_s)
    assert counts[channels.camera_image] == _published_count(duration, frame_period)
    assert counts[channels.dipole_commands] == commands
    assert counts[channels.coil_currents] == commands
    strengths = np.array([np.reshape(m.val, (-1, 5))[:, 0] for m in dipole_messages])
    assert strengths.shape == (commands, 4)
    assert np.all(strengths <= scenario.sources.max_dipole + 1e-9)
    assert np.count_nonzero(strengths.max(axis=1)) > 0.5 * commands  # the field is on, mostly
    assert np.all(np.count_nonzero(strengths, axis=1) <= 1)  # one source at a time

    true_log = hil.emulator.loggers["true_state"].FindLog(context)
    desired_log = hil.hardware.loggers["desired_state"].FindLog(context)
    estimated_log = hil.hardware.loggers["estimated_state"].FindLog(context)
    np.testing.assert_allclose(true_log.sample_times(), desired_log.sample_times())
    error = np.linalg.norm(true_log.data()[0:2] - desired_log.data()[0:2], axis=0)
    times = true_log.sample_times()
    assert error[0] == pytest.approx(np.hypot(0.02, 0.015), abs=1e-6)  # 25 mm
    at = [error[np.argmin(np.abs(times - t))] for t in (20.0, 40.0, 60.0)]
    # The error shrinks: under half at 20 s, under a fifth at 60 s (measured 8.5, 2.2, 1.8 mm).
    assert at[0] < 0.5 * error[0] and at[1] < at[0]
    assert at[2] < 0.2 * error[0]
    # The camera + tracker estimate follows the true pose (measured: median 0.4 mm, max 2.1 mm).
    late = times > 2.0
    estimate_error = np.linalg.norm(estimated_log.data()[0:2] - true_log.data()[0:2], axis=0)
    assert np.median(estimate_error[late]) < 1e-3
    assert np.max(estimate_error[late]) < 4e-3
    fresh = hil.hardware.loggers["camera_fresh"].FindLog(context)
    assert np.all(fresh.data()[0, fresh.sample_times() > 1.0] == 1.0)


def _received_strengths(messages):
    return np.array(
        [[m.timestamp * 1e-6, np.max(np.reshape(m.val, (-1, 5))[:, 0])] for m in messages]
    )


def test_no_camera_frames_means_no_field_on_the_rig(scenario):
    """Frames published by hand from 1 s to 4 s only: the rig is sent zero dipoles before the first
    frame and again once the newest detection is older than the 0.5 s timeout."""
    lcm = _memq()
    hardware = make_hardware(scenario, lcm=lcm)
    received = []
    lcm.Subscribe(
        EDDY_DIPOLE_COMMANDS, lambda data: received.append(lcmt_drake_signal.decode(data))
    )
    simulator = Simulator(hardware.diagram)
    simulator.Initialize()
    renderer = MarkerRenderer(scenario_camera(scenario), scenario_marker(scenario), noise_std=2.0)
    pose = scenario_build.initial_pose(scenario)
    pose[0:2] += START_OFFSET  # off the reference, so the controller asks for a field
    period = 1.0 / scenario.sensing.rate_hz
    simulator.AdvanceTo(1.0)
    last_frame = 0.0
    for k in range(round(1.0 / period), round(4.0 / period)):
        last_frame = k * period
        frame = renderer.render(pose, np.random.default_rng(k))
        message = lcm_messages.pack_grey_image(frame, time_s=last_frame, sequence=k)
        lcm.Publish(EDDY_CAMERA_IMAGE, message.encode())
        simulator.AdvanceTo(last_frame + 0.5 * period)
    # Long enough for six command messages after the latest possible zero, at any control period.
    end = last_frame + 2 * period + scenario.sources.watchdog_timeout_s
    end += 7 * scenario.controller.period_s
    simulator.AdvanceTo(end)
    lcm.HandleSubscriptions(0)
    strengths = _received_strengths(received)
    assert len(strengths) == _published_count(end, scenario.controller.period_s)
    assert np.all(strengths[strengths[:, 0] < 1.0, 1] == 0.0)
    # The first frame (1 s) is polled, processed and recorded by the interlock within 3 periods.
    first_field = 1.0 + 3 * period + scenario.controller.period_s
    during = (strengths[:, 0] > first_field) & (strengths[:, 0] < last_frame)
    assert np.all(strengths[during, 1] > 0.0)
    # Latest possible zero: the last frame + its two frame periods to reach the interlock + 0.5 s.
    after = strengths[:, 0] > last_frame + 2 * period + scenario.sources.watchdog_timeout_s
    assert after.sum() >= 6 and np.all(strengths[after, 1] == 0.0)


def test_a_video_file_can_be_the_camera(scenario, tmp_path):
    """A 20-frame video of a static marker played as the camera, a frame per camera period: the
    measurements match the pose, and once the file ends the interlock cuts the field."""
    frames = 20
    period = 1.0 / scenario.sensing.rate_hz
    pose = scenario_build.initial_pose(scenario)
    pose[0:2] += START_OFFSET
    video = record_simulated_video(
        tmp_path / "static.avi",
        np.tile(pose, (frames, 1)),
        frame_rate_hz=scenario.sensing.rate_hz,
        scenario=scenario,
    )
    lcm = _memq()
    hardware = make_hardware(scenario, lcm=lcm, camera_source=video)
    assert hardware.station.HasSubsystemNamed("video_capture_source")
    assert not hardware.station.HasSubsystemNamed("camera_image_subscriber")
    received = []
    lcm.Subscribe(EDDY_COIL_CURRENTS, lambda data: received.append(lcmt_drake_signal.decode(data)))
    simulator = Simulator(hardware.diagram)
    simulator.Initialize()
    simulator.AdvanceTo(5.5 * period)
    context = simulator.get_context()
    source_context = hardware.camera.GetMyContextFromRoot(context)
    assert hardware.camera.frames_grabbed(source_context) == 6  # at 0, T, ..., 5 T
    measurement = hardware.pose_sensor.GetOutputPort("measured_pose").Eval(
        hardware.pose_sensor.GetMyContextFromRoot(context)
    )
    assert measurement[1] == 1.0
    np.testing.assert_allclose(measurement[2:4], pose[0:2], atol=1e-3)
    last_frame = (frames - 1) * period
    # The last frame reaches the interlock two periods later; then the timeout runs out.
    field_off_by = last_frame + 2 * period + scenario.sources.watchdog_timeout_s
    end = field_off_by + 2 * scenario.controller.period_s + 0.5 * period
    simulator.AdvanceTo(end)
    lcm.HandleSubscriptions(0)
    grabs = int(np.floor(end / period)) + 1
    assert hardware.camera.frames_grabbed(source_context) == frames
    assert hardware.camera.failed_reads(source_context) == grabs - frames
    currents = np.array([np.max(np.abs(m.val)) for m in received])
    stamps = np.array([m.timestamp * 1e-6 for m in received])
    assert np.any(currents[(stamps > 0.5) & (stamps < last_frame)] > 0.0)
    assert np.any(stamps > field_off_by) and np.all(currents[stamps > field_off_by] == 0.0)


def test_a_camera_that_cannot_be_opened_is_named(scenario, tmp_path):
    with pytest.raises(ValueError, match="source"):
        make_hardware(scenario, lcm=_memq(), camera_source=tmp_path / "missing.avi")
    empty = tmp_path / "not_a_video.avi"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="source"):
        make_hardware(scenario, lcm=_memq(), camera_source=empty)
