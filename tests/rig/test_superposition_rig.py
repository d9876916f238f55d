"""The rig path of superposition: the phasor LCM message, the emulator's protection, and
how a rig that takes one source at a time is served.  ``memq://`` (in-process) LCM only.

Independent checks: the published phasors keep every limit over the cycle (the peaks written out
here from the phasors, not the driver's code); a circular single-source phasor reaches a
one-source rig as the rotating command whose phasor (``superposition.rotating_phasor``) it is;
anything the rig cannot produce, or cannot trust, is zero field.
"""

import numpy as np
import pytest
from drake import lcmt_drake_signal
from pydrake.lcm import DrakeLcm

from eddy_drake.common import layouts
from eddy_drake.diagrams.rig_emulator import (
    initialise,
    make_hardware_in_the_loop,
    simulator_for,
)
from eddy_drake.diagrams.rig_interface import EDDY_DIPOLE_PHASORS, IN_PROCESS_LCM_URL, LcmChannels
from eddy_drake.physics import superposition as sp
from eddy_drake.rig import lcm_messages
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.systems.phasor_to_rotating_command import rotating_command_for

TEXT = """
sensing: {sensor: !ArucoCamera {}}
controller: {actuation: superposition}
trajectory: {duration_s: 240000.0}
"""


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("square_copper_tank", scenario_text=TEXT)


def peaks(phasors):
    m = np.asarray(phasors)
    return np.sqrt(0.5 * (np.sum(np.abs(m) ** 2, axis=-1) + np.abs(np.sum(m * m, axis=-1))))


def test_phasor_message_names_every_entry():
    names = lcm_messages.dipole_phasor_coordinates(2)
    assert names[:6] == [f"source0_{p}_{c}" for p in ("re", "im") for c in "xyz"]
    assert len(names) == lcm_messages.dipole_phasor_size(2) == 12


def test_hardware_in_the_loop_sends_every_phasor_over_lcm_within_limits(scenario):
    channels = LcmChannels().prefixed("SUP_")
    hil = make_hardware_in_the_loop(scenario, channels=channels)
    received = {channels.dipole_phasors: [], channels.dipole_commands: []}
    for channel, store in received.items():
        hil.lcm.Subscribe(
            channel, lambda data, store=store: store.append(lcmt_drake_signal.decode(data))
        )
    simulator = simulator_for(hil.diagram, scenario)
    pose = scenario_build.initial_pose(scenario)
    pose[0:2] += [0.02, -0.015]
    initialise(simulator, hil.emulator, scenario, pose)
    simulator.AdvanceTo(6.0)
    hil.lcm.HandleSubscriptions(0)
    phasor_messages = received[channels.dipole_phasors]
    assert len(phasor_messages) >= 10
    assert list(phasor_messages[0].coord) == lcm_messages.dipole_phasor_coordinates(4)
    values = np.array([layouts.unpack_phasors(m.val) for m in phasor_messages])
    limits = scenario_build.omnimagnet_limits(scenario)
    assert peaks(values).max() <= limits.max_dipole * (1 + 1e-9)
    assert np.count_nonzero(peaks(values[-5:]) > 1.0) >= 2  # several sources at once
    # The one-source channel carries zero field; the emulator's world got the phasors.
    assert all(not np.any(m.val) for m in received[channels.dipole_commands])
    context = simulator.get_context()
    receiver = hil.emulator.dipole_phasor_receiver
    counts = receiver.counts(receiver.GetMyContextFromRoot(context))
    assert counts["received"] >= 10 and counts["dropped"] == 0
    applied = hil.emulator.loggers["dipole_phasors"].FindLog(context).data().T
    assert np.abs(applied[-1]).max() > 1.0


def test_the_emulator_scales_drops_and_times_out_phasor_commands(scenario, start_emulator):
    lcm = DrakeLcm(IN_PROCESS_LCM_URL)
    emulator, simulator, context = start_emulator(scenario, lcm)
    receiver = emulator.dipole_phasor_receiver
    receiver_context = receiver.GetMyContextFromRoot(context)
    limits = scenario_build.omnimagnet_limits(scenario)
    period = 1.0 / scenario.sensing.rate_hz

    def send(values):
        now = simulator.get_context().get_time()
        coordinates = [f"c{k}" for k in range(np.size(values))]
        message = lcm_messages.pack_signal(values, coordinates, time_s=now)
        lcm.Publish(EDDY_DIPOLE_PHASORS, message.encode())
        simulator.AdvanceTo(now + 1.2 * period)
        return layouts.unpack_phasors(receiver.GetOutputPort("signal").Eval(receiver_context))

    phasors = np.zeros((4, 3), complex)
    phasors[0] = sp.rotating_phasor(10.0, [0, 0, 1])
    phasors[2] = [3.0 + 1j, -2.0, 1j]
    ordinary = layouts.pack_phasors(phasors)
    np.testing.assert_allclose(layouts.pack_phasors(send(ordinary)), ordinary)
    huge = layouts.pack_phasors(1e4 * phasors)
    applied = send(huge)
    assert peaks(applied).max() <= limits.max_dipole * (1 + 1e-9)
    assert peaks(applied[0]) > 0.9 * limits.max_dipole  # scaled, not zeroed, shape kept
    np.testing.assert_allclose(
        applied[2] / np.abs(applied[2]).max(), phasors[2] / 3.1623, atol=0.01
    )
    bad = ordinary.copy()
    bad[4] = np.nan
    for garbage in (bad, np.ones(7)):
        assert not np.any(send(garbage))
    counts = receiver.counts(receiver_context)
    assert counts == {"received": 1, "dropped": 2, "clipped": 1}
    sent_at = simulator.get_context().get_time()
    assert np.any(send(ordinary))
    timeout = scenario.controller.period_s + scenario.sources.watchdog_timeout_s
    simulator.AdvanceTo(sent_at + timeout + period + 1e-3)
    assert not np.any(receiver.GetOutputPort("signal").Eval(receiver_context))


def test_a_one_source_rig_gets_a_rotating_command_only_when_the_phasors_are_one():
    commands = np.zeros(20)
    commands[5:10] = [12.0, 0, 0, 1, 15.0]
    zero = np.zeros(24)
    np.testing.assert_array_equal(rotating_command_for(zero, commands, 15.0), commands)
    axis = np.array([0.2, -0.6, 0.5]) / np.linalg.norm([0.2, -0.6, 0.5])
    one = np.zeros((4, 3), complex)
    one[3] = sp.rotating_phasor(25.0, axis)
    served = rotating_command_for(layouts.pack_phasors(one), commands, 15.0).reshape(4, 5)
    np.testing.assert_allclose(served[3], [25.0, *axis, 15.0], atol=1e-12)
    assert not np.any(served[:3])
    two = one.copy()
    two[0] = sp.rotating_phasor(5.0, [1, 0, 0])
    elliptical = one.copy()
    elliptical[3] = [1.0, 2j, 0.0]
    nan = layouts.pack_phasors(one)
    nan[0] = np.nan
    for phasors in (layouts.pack_phasors(two), layouts.pack_phasors(elliptical), nan):
        assert not np.any(rotating_command_for(phasors, commands, 15.0))


def test_a_one_source_rig_over_lcm_gets_no_phasor_channel(scenario):
    channels = LcmChannels().prefixed("ONE_")
    hil = make_hardware_in_the_loop(scenario, channels=channels, rig_takes_phasors=False)
    seen = {channels.dipole_phasors: 0, channels.dipole_commands: []}

    def on_phasors(data):
        seen[channels.dipole_phasors] += 1

    hil.lcm.Subscribe(channels.dipole_phasors, on_phasors)
    hil.lcm.Subscribe(
        channels.dipole_commands,
        lambda data: seen[channels.dipole_commands].append(lcmt_drake_signal.decode(data)),
    )
    assert hil.emulator.dipole_phasor_receiver is None
    simulator = simulator_for(hil.diagram, scenario)
    initialise(simulator, hil.emulator, scenario)
    simulator.AdvanceTo(3.0)
    hil.lcm.HandleSubscriptions(0)
    assert seen[channels.dipole_phasors] == 0
    messages = seen[channels.dipole_commands]
    assert len(messages) >= 5
    for message in messages:  # zero, or one source rotating within the cap
        rows = np.reshape(message.val, (-1, 5))
        assert np.count_nonzero(rows[:, 0]) <= 1
        assert rows[:, 0].max() <= scenario.sources.max_dipole + 1e-9
