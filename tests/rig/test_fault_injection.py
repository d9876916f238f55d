"""Reliability, fault injection in the closed loop (the simulation's station and control stack, with
faults wired between them): a source dying mid-trial, 20 % dropped frames, 2 mm position noise,
100 ms latency, and all four at once.

The task: regulate the copper sphere in the tank to the centre from 25 mm off (the square task
stretched to 240000 s, so its reference stays at the centre), 90 s.  The tolerances are stated per
test; the measured values (seed 0) are in the comments.  ~10 s in all.
"""

import time

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import DiscreteTimeDelay, LogVectorOutput

from eddy_drake.common import layouts
from eddy_drake.diagrams.control_stack import add_control_stack
from eddy_drake.diagrams.rig_emulator import simulator_for
from eddy_drake.diagrams.simulation import (
    SimulationDiagram,
    set_initial_conditions,
    station_handles,
)
from eddy_drake.diagrams.station import MakeEddyStation
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario

DURATION = 90.0


class SourceDeath(LeafSystem):
    """Passes a per-source vector (``width`` entries per source) and zeroes source ``source``'s
    entries from time ``at`` on: the coil or its amplifier dies; the controller is not told."""

    def __init__(self, count, width, source, at):
        super().__init__()
        self._in = self.DeclareVectorInputPort("in", width * count)
        self._w, self._k, self._at = width, source, at
        self.DeclareVectorOutputPort(
            "out",
            width * count,
            self._calc,
            prerequisites_of_calc={self._in.ticket(), self.time_ticket()},
        )

    def _calc(self, context, output):
        v = self._in.Eval(context).copy()
        if context.get_time() >= self._at:
            v[self._k * self._w : (self._k + 1) * self._w] = 0.0
        output.SetFromVector(v)


def run(text, duration=DURATION, offset=(0.02, -0.015), fail=None, latency=0.0):
    """(times, position error, commands, estimate error, wall s, dipole log) of one trial."""
    base = "trajectory: {duration_s: 240000.0}\n"
    sc = load_scenario("square_copper_tank", scenario_text=base + text)
    b = DiagramBuilder()
    station = b.AddNamedSystem("station", MakeEddyStation(sc))
    plant, body_index, planar_joint = station_handles(station)
    stack = add_control_stack(b, sc)
    n = scenario_build.source_layout(sc).count
    pose_out = station.GetOutputPort("measured_pose")
    if latency > 0:
        period = 1.0 / sc.sensing.rate_hz
        d = b.AddSystem(
            DiscreteTimeDelay(period, int(round(latency / period)), layouts.MEASUREMENT_SIZE)
        )
        b.Connect(pose_out, d.get_input_port())
        pose_out = d.get_output_port()
    b.Connect(pose_out, stack.measured_pose_input)
    dip, cur = stack.dipole_commands_output, stack.coil_currents_output
    if fail is not None:
        k, at = fail
        dd = b.AddSystem(SourceDeath(n, 5, k, at))
        b.Connect(dip, dd.get_input_port())
        dip = dd.get_output_port()
        cd = b.AddSystem(SourceDeath(n, 3, k, at))
        b.Connect(cur, cd.get_input_port())
        cur = cd.get_output_port()
    b.Connect(dip, station.GetInputPort("dipole_commands"))
    b.Connect(cur, station.GetInputPort("coil_currents"))
    ports = [
        ("true", station.GetOutputPort("true_state")),
        ("desired", stack.reference.GetOutputPort("desired_state")),
        ("command", stack.controller.GetOutputPort("command")),
        ("estimate", stack.tracker.GetOutputPort("estimated_state")),
        ("dipoles", dip),
    ]
    logs = {name: LogVectorOutput(port, b, 1.0) for name, port in ports}
    diagram = b.Build()
    sim = SimulationDiagram(diagram, plant, body_index, stack, {}, planar_joint, station=station)
    simulator = simulator_for(diagram, sc)
    ctx = simulator.get_mutable_context()
    diagram.SetRandomContext(ctx, RandomGenerator(sc.simulation.seed))
    pose = scenario_build.initial_pose(sc)
    pose[0:2] += offset
    set_initial_conditions(sim, ctx, sc, pose=pose)
    simulator.Initialize()
    t0 = time.perf_counter()
    simulator.AdvanceTo(duration)
    data = {name: log.FindLog(ctx).data() for name, log in logs.items()}
    times = logs["true"].FindLog(ctx).sample_times()
    err = np.linalg.norm(data["true"][0:2] - data["desired"][0:2], axis=0)
    est = np.linalg.norm(data["estimate"][0:2] - data["true"][0:2], axis=0)
    return times, err, data["command"], est, time.perf_counter() - t0, data["dipoles"]


def _at(times, values, t):
    return values[np.argmin(np.abs(times - t))]


def _common_checks(times, err, command, est):
    assert np.all(np.isfinite(err)) and np.all(np.isfinite(est))
    assert np.mean(command[layouts.COMMAND_VALID]) > 0.9  # the loop keeps commanding
    assert err[0] == pytest.approx(0.025, abs=1e-3)


def test_nominal_baseline():
    times, err, command, est, _, _ = run("")
    _common_checks(times, err, command, est)
    assert _at(times, err, 90.0) < 3e-3  # measured 0.3 mm


def test_twenty_percent_dropped_frames():
    times, err, command, est, _, _ = run("sensing: {sensor: {dropout_probability: 0.2}}")
    _common_checks(times, err, command, est)
    assert _at(times, err, 90.0) < 3e-3  # measured 0.8 mm
    assert est[5:].max() < 3e-3  # estimate vs truth, measured max 1.4 mm


def test_two_millimetre_position_noise():
    noise = "sensing: {sensor: {position_noise_m: 0.002}}"
    times, err, command, est, _, _ = run(noise)
    _common_checks(times, err, command, est)
    assert _at(times, err, 90.0) < 5e-3  # measured 1.2 mm
    assert np.median(est[5:]) < 2e-3  # the tracker smooths 2 mm noise: measured median 1.3 mm


def test_one_hundred_milliseconds_of_latency():
    times, err, command, est, _, _ = run("", latency=0.1)
    _common_checks(times, err, command, est)
    assert _at(times, err, 90.0) < 3e-3  # measured 1.0 mm


@pytest.mark.parametrize("source", [0, 2])
def test_a_source_dying_mid_trial_gives_no_field_and_a_bounded_error(source):
    """Source dies at 20 s and the controller is not told: its field is zero from then on, the
    loop keeps commanding (finite, valid), and the object never strays beyond 30 mm of the
    centre (it started 25 mm off).  Convergence is not promised: with source 0 dead the unaware
    controller keeps asking it and the error grows back (measured 17.6 mm at 90 s; with source 2,
    1.9 mm); analysis/beyond/faults.py measures the known-failure case."""
    times, err, command, est, _, dipoles = run("", fail=(source, 20.0))
    _common_checks(times, err, command, est)
    dead = dipoles.reshape(4, 5, -1)[source]
    assert np.all(dead[:, times > 20.0] == 0.0)
    assert err.max() < 0.030  # measured 25.3 mm (the start)


def test_all_four_faults_at_once_stay_bounded():
    text = "sensing: {sensor: {dropout_probability: 0.2, position_noise_m: 0.002}}"
    times, err, command, est, _, _ = run(text, fail=(2, 20.0), latency=0.1)
    _common_checks(times, err, command, est)
    assert err.max() < 0.030  # measured 26.6 mm
    assert est[5:].max() < 6e-3  # measured 4.1 mm
