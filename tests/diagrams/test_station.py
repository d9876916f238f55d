"""The station: the same ports in simulation and on the rig, the default context at the scenario's
start, user systems and loggers from plain Python, and Drake's Monte Carlo tools on the loop."""

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import MonteCarloSimulation, RandomSimulation, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from eddy_drake.common import layouts
from eddy_drake.diagrams.control_stack import add_control_stack, connect_control_stack
from eddy_drake.diagrams.rig_interface import IN_PROCESS_LCM_URL
from eddy_drake.diagrams.station import RIG_ONLY_PORTS, SIMULATION_ONLY_PORTS, MakeEddyStation
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario

CAMERA = "sensing: {sensor: !ArucoCamera {}}"


def _port_names(system):
    inputs = {system.get_input_port(i).get_name() for i in range(system.num_input_ports())}
    outputs = {system.get_output_port(i).get_name() for i in range(system.num_output_ports())}
    return inputs, outputs


def test_simulation_and_rig_stations_export_the_same_ports():
    scenario = load_scenario("square_copper_tank", scenario_text=CAMERA)
    sim_in, sim_out = _port_names(MakeEddyStation(scenario))
    rig_in, rig_out = _port_names(
        MakeEddyStation(scenario, hardware=True, lcm=DrakeLcm(IN_PROCESS_LCM_URL))
    )
    assert sim_in == rig_in == {"dipole_commands", "coil_currents"}
    shared = {
        "measured_pose",
        "camera_image",
        "camera_image_time",
        "applied_dipole_commands",
        "applied_coil_currents",
    }
    assert sim_out == shared | set(SIMULATION_ONLY_PORTS)
    assert rig_out == shared | set(RIG_ONLY_PORTS)


def test_port_sizes_follow_the_layouts():
    scenario = load_scenario("regulate_6dof_3_sources")
    station = MakeEddyStation(scenario)
    assert station.GetInputPort("dipole_commands").size() == layouts.DIPOLE_COMMAND_WIDTH * 3
    assert station.GetInputPort("coil_currents").size() == 9
    assert station.GetOutputPort("measured_pose").size() == layouts.MEASUREMENT_SIZE
    assert station.GetOutputPort("true_state").size() == layouts.STATE_SIZE
    # The noisy-pose stand-in has no camera; asking for one renders it.
    assert not station.HasOutputPort("camera_image")
    assert MakeEddyStation(scenario, render_camera=True).HasOutputPort("camera_image")


def test_rig_arguments_without_hardware_are_an_error():
    with pytest.raises(ValueError, match="camera_source"):
        MakeEddyStation(load_scenario("square_copper_tank"), camera_source=0)
    # The rig has no geometry to draw: an error, not a silently ignored view.
    from eddy_drake.diagrams.visualization import new_meshcat

    with pytest.raises(ValueError, match="meshcat"):
        MakeEddyStation(
            load_scenario("square_copper_tank"),
            new_meshcat(),
            hardware=True,
            lcm=DrakeLcm(IN_PROCESS_LCM_URL),
        )


@pytest.mark.parametrize(
    "name, text",
    [
        ("square_copper_tank", "trajectory: {skip_approach: true}"),
        ("regulate_6dof_4_sources", ""),
    ],
)
def test_the_default_context_is_the_scenario_start(name, text):
    scenario = load_scenario(name, scenario_text=text or None)
    station = MakeEddyStation(scenario)
    context = station.CreateDefaultContext()
    state = station.GetOutputPort("true_state").Eval(context)
    start = scenario_build.initial_pose(scenario)
    assert np.linalg.norm(start[0:3]) > 0.01  # a start away from the origin: a real test
    np.testing.assert_allclose(state[layouts.POSITION], start[0:3], atol=1e-12)
    # q and -q are the same rotation.
    assert abs(abs(np.dot(state[layouts.QUATERNION], start[3:7])) - 1.0) < 1e-12
    np.testing.assert_array_equal(state[layouts.VELOCITY], np.zeros(6))


def _closed_loop(scenario):
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeEddyStation(scenario))
    stack = add_control_stack(builder, scenario)
    connect_control_stack(builder, station, stack)
    return builder, station, stack


def test_a_user_adds_loggers_and_systems_from_python():
    scenario = load_scenario("square_copper_tank")
    builder, station, stack = _closed_loop(scenario)
    true_log = LogVectorOutput(station.GetOutputPort("true_state"), builder, 0.5)
    applied_log = LogVectorOutput(station.GetOutputPort("applied_dipole_commands"), builder, 0.5)
    measured_log = LogVectorOutput(station.GetOutputPort("measured_pose"), builder, 0.5)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(10.0)
    context = simulator.get_context()
    true_states = true_log.FindLog(context).data().T
    applied = applied_log.FindLog(context).data().T
    measured = measured_log.FindLog(context).data().T
    assert len(true_states) == 21
    np.testing.assert_allclose(true_states[0, 0:3], scenario_build.initial_pose(scenario)[0:3])
    # The controller commands one source at a time (§4) and it reaches the station.
    strengths = applied[:, 0 :: layouts.DIPOLE_COMMAND_WIDTH]
    assert np.all(np.count_nonzero(strengths, axis=1) <= 1) and strengths.max() > 0.0
    valid = layouts.is_valid(measured[:, layouts.MEASUREMENT_VALID])
    error = measured[valid][:, layouts.MEASUREMENT_POSITION] - true_states[valid, 0:3]
    assert np.abs(error).max() < 10 * scenario.sensing.sensor.position_noise_m


def test_an_open_loop_user_command_pushes_the_object_away_from_the_source():
    """A user's own command source in place of the stack: a field rotating about the vertical
    from the source at (-h, -h) pushes the sphere at the tank centre away from it (Eq. 2-5: the
    radial force of a rotating dipole is repulsive)."""
    scenario = load_scenario("square_copper_tank")
    count = scenario_build.source_layout(scenario).count
    command = np.zeros(layouts.DIPOLE_COMMAND_WIDTH * count)
    command[0:5] = [scenario.sources.max_dipole, 0.0, 0.0, 1.0, scenario.sources.frequency_hz]
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeEddyStation(scenario))
    source = builder.AddNamedSystem("my_command", ConstantVectorSource(command))
    builder.Connect(source.get_output_port(), station.GetInputPort("dipole_commands"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(20.0)
    state = station.GetOutputPort("true_state").Eval(
        station.GetMyContextFromRoot(simulator.get_context())
    )
    away = -scenario_build.source_layout(scenario).positions[0, 0:2]
    moved = state[0:2] - scenario_build.initial_pose(scenario)[0:2]
    assert np.dot(moved, away) / np.linalg.norm(away) > 1e-5


def _final_position_error(system, context):
    """The true position's distance to the reference, m (a RandomSimulation output)."""
    station = system.GetSubsystemByName("station")
    reference = system.GetSubsystemByName("reference_trajectory")
    state = station.GetOutputPort("true_state").Eval(station.GetMyContextFromRoot(context))
    desired = reference.GetOutputPort("desired_state").Eval(reference.GetMyContextFromRoot(context))
    return float(np.linalg.norm(state[0:3] - desired[0:3]))


def test_random_and_monte_carlo_simulation_run_on_the_closed_loop():
    """Drake's own tools, unchanged: the loop starts at the scenario's pose in every sample, the
    sensor noise is drawn from the generator, and a sample is reproducible from its seed."""
    scenario = load_scenario(
        "square_copper_tank", scenario_text="trajectory: {skip_approach: true}"
    )

    def make_simulator(generator):
        builder, _, _ = _closed_loop(scenario)
        return Simulator(builder.Build())

    output = _final_position_error
    # At t = 0 every sample is at the scenario's start (the default context is the scenario's).
    starts = MonteCarloSimulation(make_simulator, output, 0.0, 2, RandomGenerator(1))
    assert [r.output for r in starts] == [0.0, 0.0]
    results = MonteCarloSimulation(make_simulator, output, 15.0, 3, RandomGenerator(7))
    outputs = [r.output for r in results]
    assert len(set(outputs)) == 3  # independent noise in each sample
    # Inside the tank and near the reference while the tracker's 20 s window fills.
    assert max(outputs) < 0.03
    again = RandomSimulation(make_simulator, output, 15.0, results[1].generator_snapshot)
    assert again == outputs[1]


def test_the_meshcat_server_listens_on_loopback_only():
    psutil = pytest.importorskip("psutil")
    from eddy_drake.diagrams.visualization import new_meshcat

    meshcat = new_meshcat()
    port = int(meshcat.port())
    (address,) = [
        c.laddr.ip
        for c in psutil.Process().net_connections(kind="tcp")
        if c.status == psutil.CONN_LISTEN and c.laddr.port == port
    ]
    assert address == "127.0.0.1" and meshcat.web_url().startswith("http://127.0.0.1:")
