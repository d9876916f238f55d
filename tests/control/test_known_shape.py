"""``controller.object_model: response``: the scenario option, the controller on a known shape.

Independent checks: the option's errors name the field; the known shape's conductor and mass are
the library's (``fem.library_conductor``, ``object_library.library_object``); the controller's
command, driven into the FEM world itself (``fem.WorldObject.wrench`` of the rotating dipole, or of
the superposed phasors), reproduces the cost the controller reports and beats doing nothing.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from eddy_drake.common import layouts, rotations
from eddy_drake.control.feedback import PdGains
from eddy_drake.diagrams.simulation import run_simulation
from eddy_drake.physics import fem, object_library
from eddy_drake.physics.sources import tank_layout
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import dump_scenario, load_scenario
from eddy_drake.scenario.schema import ScenarioError
from eddy_drake.systems.wrench_inverse_controller import WrenchInverseController

FRAME = "aluminum_structure"
KNOWN = (
    "object: {shape: !Library {name: aluminum_structure}, truth_model: exact}\n"
    "controller: {object_model: response}\n"
    "estimator: {enabled: false}\n"
)


def test_default_is_the_sphere_model_and_round_trips():
    scenario = load_scenario("square_copper_tank")
    assert scenario.controller.object_model == "sphere"
    assert scenario.controller.object_shape is None
    assert load_scenario(scenario_text=dump_scenario(scenario)) == scenario


def test_an_unknown_object_model_is_refused_naming_the_field():
    with pytest.raises(ScenarioError, match=r"controller\.object_model.*polyhedron"):
        load_scenario("square_copper_tank", scenario_text="controller: {object_model: polyhedron}")


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        ("estimator: {enabled: true}", r"estimator\.enabled"),
        ("controller: {model: discrete}", r"controller\.model"),
        ("controller: {motion_induced: true}", r"controller\.motion_induced"),
        (
            "controller: {object_shape: !Library {name: aluminum_box_uncalibrated}}",
            r"controller\.object_shape.*isolated spheres",
        ),
    ],
)
def test_the_response_model_refuses_what_it_cannot_use(extra, field):
    with pytest.raises(ScenarioError, match=field):
        load_scenario("square_copper_tank", scenario_text=[KNOWN, extra])


def test_an_object_shape_needs_the_response_model():
    text = "controller: {object_shape: !Library {name: aluminum_box}}"
    with pytest.raises(ScenarioError, match=r"controller\.object_shape.*object_model"):
        load_scenario("square_copper_tank", scenario_text=text)


def test_the_known_shape_is_the_scenarios_object_or_the_given_one():
    scenario = load_scenario("square_copper_tank", scenario_text=KNOWN)
    shape, conductivity = scenario_build.controller_conductor(scenario)
    expected_shape, expected_conductivity = fem.library_conductor(FRAME)
    assert shape == expected_shape and conductivity == expected_conductivity
    np.testing.assert_array_equal(
        scenario_build.known_mass_diagonal(scenario),
        object_library.library_object(FRAME).mass_matrix_diagonal,
    )
    other = load_scenario(
        "square_copper_tank",
        scenario_text=[KNOWN, "controller: {object_shape: !Library {name: aluminum_box}}"],
    )
    assert scenario_build.controller_conductor(other) == fem.library_conductor("aluminum_box")
    assert load_scenario(scenario_text=dump_scenario(other)) == other


def controller(actuation, policy="wrench"):
    world = fem.WorldObject(*fem.library_conductor(FRAME), name=FRAME)
    system = WrenchInverseController(
        tank_layout().positions,
        policy=policy,
        model="continuous",
        gains=PdGains(0.01, 0.2, 0.01, 0.2),
        weights=np.r_[np.ones(3), np.full(3, 100.0)],
        period_s=0.5,
        max_dipole=60.0,
        frequency_hz=15.0,
        coefficients="experiment",
        density=8940.0,
        nominal_mass_diagonal=np.r_[np.full(3, 0.45), np.full(3, 7.2e-4)],
        actuation=actuation,
        object_model="response",
        object_response=world.response_at(15.0),
        known_mass_diagonal=object_library.library_object(FRAME).mass_matrix_diagonal,
    )
    return system, world


def step(system, position, quaternion):
    context = system.CreateDefaultContext()
    state = np.zeros(13)
    state[:3] = position
    state[3:7] = quaternion
    desired = np.zeros(19)
    desired[3] = 1.0
    system.GetInputPort("estimated_state").FixValue(context, state)
    system.GetInputPort("desired_state").FixValue(context, desired)
    # Nonsense sphere parameters: the known shape does not read them.
    system.GetInputPort("object_parameters").FixValue(context, [1e-3, 1.0])
    Simulator(system, context).AdvanceTo(0.1)  # the periodic update at t = 0
    return context


@pytest.mark.parametrize("policy", ["wrench", "inverse_dynamics"])
def test_one_source_command_has_the_cost_it_reports_in_the_fem_world(policy):
    system, world = controller("one_at_a_time", policy)
    position = np.array([0.03, -0.02, 0.0])
    quaternion = np.array([np.cos(0.2), 0.0, 0.0, np.sin(0.2)])
    context = step(system, position, quaternion)
    command = system.GetOutputPort("command").Eval(context)
    assert command[layouts.COMMAND_VALID] == 1.0
    source = int(command[layouts.COMMAND_SOURCE])
    psi, xi = command[2], command[3]
    axis = np.array([np.sin(psi) * np.cos(xi), np.sin(psi) * np.sin(xi), np.cos(psi)])
    phasor = fem.phasors_from_rotating(axis, command[layouts.COMMAND_DIPOLE])
    rotation = rotations.quaternion_to_matrix(quaternion)
    sources = tank_layout().positions
    wrench = world.wrench(position, rotation, sources[source : source + 1], phasor, 15.0)
    # The PD target at rest: stiffness x (-position), no orientation error but the yaw.
    acceleration = np.r_[-0.01 * position, -0.01 * np.array([0.0, 0.0, 0.4])]
    weights = np.r_[np.ones(3), np.full(3, 100.0)]
    if policy == "wrench":
        wanted = np.r_[np.full(3, 0.45), np.full(3, 7.2e-4)] * acceleration
        applied = wrench
    else:
        wanted = acceleration
        applied = wrench / object_library.library_object(FRAME).mass_matrix_diagonal
    residual = np.sqrt(weights) * (wanted - applied)
    cost = system.GetOutputPort("solver_cost").Eval(context)[0]
    assert residual @ residual == pytest.approx(cost, rel=1e-6)
    assert cost < np.sum((np.sqrt(weights) * wanted) ** 2)  # better than no field


def test_superposed_command_has_the_cost_it_reports_in_the_fem_world():
    system, world = controller("superposition")
    position = np.array([-0.02, 0.035, 0.0])
    quaternion = np.array([1.0, 0.0, 0.0, 0.0])
    context = step(system, position, quaternion)
    command = system.GetOutputPort("phasor_command").Eval(context)
    assert command[layouts.phasor_command_valid(4)] == 1.0
    assert system.GetOutputPort("command").Eval(context)[layouts.COMMAND_VALID] == 0.0
    phasors = layouts.unpack_phasors(command[:24])
    wrench = world.wrench(position, np.eye(3), tank_layout().positions, phasors, 15.0)
    weights = np.r_[np.ones(3), np.full(3, 100.0)]
    target = np.r_[np.full(3, 0.45), np.full(3, 7.2e-4)] * np.r_[-0.01 * position, np.zeros(3)]
    residual = np.sqrt(weights) * (target - wrench)
    cost = system.GetOutputPort("solver_cost").Eval(context)[0]
    assert residual @ residual == pytest.approx(cost, rel=1e-6)
    assert cost < np.sum((np.sqrt(weights) * target) ** 2)


IRON_BOX = (
    "object: {shape: !Library {name: aluminum_box_iron_40g}, truth_model: exact, in_raft: false}\n"
    "tank: {object_clearance: 0.057}\n"
    "trajectory: !Square {half_size: 0.035}\n"
    "simulation: {duration_s: 30.0, seed: 0}\n"
)
MODELS = {
    # The paper's adaptive start (r = 1 cm, copper), and the known shape.
    "sphere": "estimator: {enabled: true, initial_radius: 0.01, initial_conductivity: 5.8e7, "
    "density: 8940.0, use_prior: true}",
    "response": "estimator: {enabled: false}\ncontroller: {object_model: response}",
}


@pytest.mark.slow  # two closed loops on the FEM world (tens of seconds)
def test_the_iron_box_completes_with_its_response_and_not_with_the_sphere():
    # The 40 g iron's pull toward the active source: the sphere model loses the box to the wall
    # within seconds, the known shape's response (the magnetisation force in it) holds it.
    outcomes = {}
    for model, text in MODELS.items():
        scenario = load_scenario("square_copper_tank", scenario_text=[IRON_BOX, text])
        run = run_simulation(scenario)
        logs = {name: log.FindLog(run.context).data().T for name, log in run.sim.loggers.items()}
        error = np.linalg.norm(logs["true_state"][:, :3] - logs["desired_state"][:, :3], axis=1)
        outcomes[model] = (run.completed, error.max())
    assert not outcomes["sphere"][0]
    assert outcomes["response"][0] and outcomes["response"][1] < 0.02
