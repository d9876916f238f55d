"""The closed loop as a product: 3-DOF tank and 6-DOF microgravity, walls, ports, the CLI.

Margins are physical: the object starts 15-25 mm off its reference and must be brought to within a
fraction of that by the controller; nothing compares the code with a stored run of itself.
"""

import json

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import Simulator

from eddy_drake.cli import main as cli
from eddy_drake.common.layouts import COMMAND_SIZE, DESIRED_STATE_SIZE, STATE_SIZE
from eddy_drake.diagrams.simulation import make_simulation, run_simulation, set_initial_conditions
from eddy_drake.runs import metrics
from eddy_drake.runs.summary import collect_logs, summarize
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError


def _position_error_after(scenario, offset, duration):
    """Closed loop from the scenario's initial pose moved by ``offset``; (initial, final) error."""
    sim = make_simulation(scenario)
    simulator = Simulator(sim.diagram)
    context = simulator.get_mutable_context()
    sim.diagram.SetRandomContext(context, RandomGenerator(scenario.simulation.seed))
    from eddy_drake.scenario import build as scenario_build

    start = scenario_build.initial_pose(scenario)
    start[0:3] += offset
    set_initial_conditions(sim, context, scenario, pose=start)
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    plant_context = sim.plant.GetMyContextFromRoot(context)
    body = sim.plant.get_body(sim.body_index)
    final = sim.plant.EvalBodyPoseInWorld(plant_context, body).translation()
    desired = sim.stack.reference.GetOutputPort("desired_state").Eval(
        sim.stack.reference.GetMyContextFromRoot(context)
    )
    return float(np.linalg.norm(offset)), float(np.linalg.norm(final - desired[0:3]))


def test_tank_loop_pulls_the_raft_onto_the_reference():
    # Hold the reference at the centre (a very slow square), start 20 mm off in x and y.
    scenario = load_scenario("square_copper_tank", scenario_text="trajectory: {duration_s: 1.0e6}")
    initial, final = _position_error_after(scenario, np.array([0.014, -0.014, 0.0]), 150.0)
    assert initial == pytest.approx(0.0198, abs=1e-4)
    assert final < 0.25 * initial


@pytest.mark.slow
def test_six_dof_loop_regulates_to_the_workspace_frame():
    scenario = load_scenario(
        "regulate_6dof_4_sources",
        scenario_text="estimator: {enabled: false, initial_radius: 0.02}\n"
        "trajectory: {duration_s: 0.0}",
    )
    # The regulate scenario already starts off the origin; add nothing more.  The world (exact
    # sphere) pushes about half as hard at rho / r = 5 as the controller's Table 1 model expects,
    # so the PD closes more slowly than against a Table 1 world (1.8 mm at 300 s there, 5.9 mm
    # here; 1.1 mm at 450 s).
    initial, final = _position_error_after(scenario, np.zeros(3), 450.0)
    start = np.asarray(scenario.trajectory.initial_position)
    assert np.linalg.norm(start) > 0.02
    assert final < 0.2 * np.linalg.norm(start)
    del initial


def test_run_summary_has_every_documented_key_and_sane_values():
    scenario = load_scenario("square_copper_tank")
    run = run_simulation(scenario, duration_s=60.0)
    logs = collect_logs(run)
    summary = summarize(scenario, run, logs)
    for key in [
        "scenario",
        "dof",
        "duration_s",
        "completed",
        "failure_reason",
        "mean_position_error_m",
        "max_position_error_m",
        "mean_orientation_error_rad",
        "saturation_fraction",
        "final_parameters",
        "wall_time_s",
        "real_time_factor",
        "solve_ms_median",
    ]:
        assert key in summary
    assert summary["completed"] and summary["failure_reason"] is None
    assert summary["duration_s"] == pytest.approx(60.0)
    assert 0.0 <= summary["saturation_fraction"] <= 1.0
    # The object starts on the reference and the first minute is slow: millimetres, not centimetres.
    assert summary["max_position_error_m"] < 0.01
    assert logs["true_state"].shape[1] == STATE_SIZE
    assert logs["desired_state"].shape[1] == DESIRED_STATE_SIZE
    assert logs["command"].shape[1] == COMMAND_SIZE
    # Truth is planar: z, roll and pitch stay zero in the tank.
    np.testing.assert_allclose(logs["true_state"][:, 2], 0.0, atol=1e-12)


@pytest.mark.slow
def test_hitting_a_wall_ends_the_trial_as_a_failure_with_the_reason():
    # A tank so small that the square's first corner is outside it.  Loading refuses that path
    # (scenario.checks); the run's own wall monitor is the backstop for a scenario built in code.
    text = "tank: {half_width_x: 0.06, half_width_y: 0.06, object_clearance: 0.04}"
    with pytest.raises(ScenarioError, match="beyond the walls' limit"):
        load_scenario("square_copper_tank", scenario_text=text)
    scenario = load_scenario("square_copper_tank")
    scenario.tank.half_width_x = scenario.tank.half_width_y = 0.06
    run = run_simulation(scenario, duration_s=600.0)
    assert not run.completed
    assert "wall" in run.failure_reason
    assert run.end_time < 600.0


def test_the_world_and_the_controller_use_different_models_by_default():
    scenario = load_scenario("square_copper_tank")
    assert scenario.object.truth_model != scenario.controller.coefficients


def test_ports_follow_the_design():
    sim = make_simulation(load_scenario("square_copper_tank"))
    stack = sim.stack
    assert stack.reference.GetOutputPort("desired_state").size() == DESIRED_STATE_SIZE
    assert stack.tracker.GetInputPort("measured_pose").size() == 9
    assert stack.tracker.GetOutputPort("estimated_state").size() == STATE_SIZE
    for name in ("estimated_state", "desired_state", "object_parameters"):
        assert stack.controller.HasInputPort(name)
    assert stack.controller.GetOutputPort("command").size() == COMMAND_SIZE
    assert stack.controller.HasOutputPort("solver_cost")
    assert stack.estimator.GetOutputPort("object_parameters").size() == 2
    assert stack.driver.GetOutputPort("dipole_commands").size() == 5 * 4
    assert stack.driver.GetOutputPort("coil_currents").size() == 3 * 4
    assert sim.diagram.HasSubsystemNamed("station")
    for name in ("plant", "eddy_wrench_plant", "tank_drag", "noisy_pose_sensor", "true_state"):
        assert sim.station.HasSubsystemNamed(name)


@pytest.mark.slow
def test_cli_simulate_writes_the_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    code = cli.main(
        [
            "simulate",
            "square_copper_tank",
            "--scenario-text",
            "controller: {policy: wrench}",
            "--duration",
            "30",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == "square_copper_tank" and summary["dof"] == 3
    for name in ("log.npz", "trajectory.png", "errors.png"):
        assert (out / name).stat().st_size > 0
    log = np.load(out / "log.npz")
    assert log["time"][-1] == pytest.approx(30.0)
    errors = metrics.position_error(log["true_state"][:, :3], log["desired_state"][:, :3])
    assert summary["max_position_error_m"] == pytest.approx(errors.max())


def test_cli_names_a_bad_field(tmp_path, capsys):
    code = cli.main(
        [
            "simulate",
            "square_copper_tank",
            "--scenario-text",
            "controller: {polcy: wrench}",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 2
    assert "controller.polcy" in capsys.readouterr().err


def test_cli_diagram_writes_the_graph(tmp_path):
    out = tmp_path / "diagram.dot"
    assert cli.main(["diagram", "regulate_6dof_2_sources", "--out", str(out)]) == 0
    text = out.read_text()
    assert "wrench_inverse_controller" in text and "eddy_wrench_plant" in text


def test_diagram_layers_put_the_loop_in_order_and_break_only_feedback_edges():
    from eddy_drake.diagrams.diagram_plot import diagram_edges, layers

    diagram = make_simulation(load_scenario("square_copper_tank")).diagram
    names = [system.get_name() for system in diagram.GetSystems()]
    layer, back = layers(names, diagram_edges(diagram))
    # The station (added first) is where the search starts: the loop reads from its measurement.
    chain = ["station", "pose_tracker", "wrench_inverse_controller", "omnimagnet_driver"]
    assert [layer[n] for n in chain] == sorted(layer[n] for n in chain)
    assert len(set(layer[n] for n in chain)) == len(chain)
    # Removing the back edges leaves no cycle: every remaining edge goes to a later layer.
    for source, _, sink, _ in diagram_edges(diagram):
        if (source, sink) not in back:
            assert layer[sink] > layer[source]


@pytest.mark.slow
def test_cli_diagram_renders_an_image_without_graphviz(tmp_path):
    out = tmp_path / "diagram.png"
    assert cli.main(["diagram", "square_copper_tank", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
