"""The shipped scenarios of each shape kind (cylinder, open box, square frame, an assembly with a
rotated part) in the tank with the adaptive estimator: their responses ship (no FEM run), the
estimator starts at the sphere of the conductor's volume, and a few simulated seconds from a pose
off a held reference move the object toward it."""

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import Simulator

from eddy_drake.diagrams.simulation import make_simulation, set_initial_conditions
from eddy_drake.physics import fem, object_library, shapes
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario

SHAPE_SCENARIOS = {
    "square_cylinder_tank": "cylinder",
    "square_open_box_tank": "open_box",
    "square_frame_tank": "square_frame",
    "square_crossed_bars_tank": "union",
    "mesh_bracket_tank": "mesh",
}


@pytest.fixture(autouse=True)
def empty_cache(monkeypatch, tmp_path):
    """A user cache that must stay empty: the shipped responses serve every run, none computed."""
    monkeypatch.setenv("EDDY_DRAKE_FEM_CACHE", str(tmp_path))
    yield
    assert list(tmp_path.iterdir()) == [], "a shipped scenario's response was computed"


@pytest.mark.parametrize("name", sorted(SHAPE_SCENARIOS))
def test_each_shape_scenario_ships_its_response_and_starts_at_its_volume_sphere(name):
    scenario = load_scenario(name)
    shape, sigma = scenario_build.world_conductor(scenario)
    assert shape["kind"] == SHAPE_SCENARIOS[name]
    assert fem.is_shipped(shape, sigma, scenario.sources.frequency_hz)
    assert scenario.estimator.enabled and scenario.dof == 3
    radius = object_library.equal_volume_radius(shapes.volume(scenario.object.to_shape_spec()))
    assert scenario.estimator.initial_radius == pytest.approx(radius, rel=1e-3)


#: Also moved: the hollow sphere (the exact world's closed form, no FEM).
MOVING_SCENARIOS = sorted(SHAPE_SCENARIOS) + ["square_hollow_sphere_tank"]


def test_the_hollow_sphere_and_the_6dof_frame_scenarios():
    hollow = load_scenario("square_hollow_sphere_tank")
    assert scenario_build.world_conductor(hollow) is None  # analytic: nothing to compute
    (sphere,) = scenario_build.rigid_object(hollow).spheres
    assert (sphere.radius, sphere.inner_radius) == (0.025, 0.023)
    shell = 4.0 / 3.0 * np.pi * (0.025**3 - 0.023**3)
    assert hollow.estimator.initial_radius == pytest.approx(
        (3 * shell / (4 * np.pi)) ** (1 / 3), rel=1e-3
    )
    frame = load_scenario("regulate_6dof_frame")
    shape, sigma = scenario_build.world_conductor(frame)
    assert frame.dof == 6 and len(scenario_build.source_layout(frame).positions) == 6
    assert shape["kind"] == "square_frame" and fem.is_shipped(shape, sigma, 15.0)


def test_the_6dof_frame_follows_its_reference_for_20_seconds():
    """The frame in 6-DOF on its own response model: no FitError from the world, the run
    completes, and the position stays within a centimetre of the moving reference."""
    from eddy_drake.diagrams.simulation import run_simulation
    from eddy_drake.runs.summary import collect_logs, summarize

    scenario = load_scenario("regulate_6dof_frame", scenario_text="simulation: {duration_s: 20.0}")
    run = run_simulation(scenario)
    summary = summarize(scenario, run, collect_logs(run))
    assert summary["completed"] and summary["duration_s"] == pytest.approx(20.0)
    assert summary["max_position_error_m"] < 0.01


@pytest.mark.parametrize("name", MOVING_SCENARIOS)
def test_a_few_seconds_move_each_shape_toward_a_held_reference(name):
    scenario = load_scenario(name, scenario_text="trajectory: {duration_s: 1.0e6}")
    sim = make_simulation(scenario)
    simulator = Simulator(sim.diagram)
    context = simulator.get_mutable_context()
    sim.diagram.SetRandomContext(context, RandomGenerator(scenario.simulation.seed))
    start = scenario_build.initial_pose(scenario)
    offset = np.array([0.015, -0.015, 0.0])  # 21 mm off the reference, which stays at the centre
    start[0:3] += offset
    set_initial_conditions(sim, context, scenario, pose=start)
    simulator.Initialize()
    simulator.AdvanceTo(10.0)  # the world raises FitError on a field it cannot fit: none here
    plant_context = sim.plant.GetMyContextFromRoot(context)
    position = sim.plant.EvalBodyPoseInWorld(
        plant_context, sim.plant.get_body(sim.body_index)
    ).translation()
    moved = position - start[0:3]
    toward = -offset / np.linalg.norm(offset)
    # Pushed toward the centre: at least 0.5 mm along it, and more along it than across it.
    assert moved @ toward > 5e-4
    assert moved @ toward > np.linalg.norm(moved - (moved @ toward) * toward)
    assert np.linalg.norm(position[0:2]) < np.linalg.norm(start[0:2])
