"""``estimator.model: tensor`` with ``controller.object_model: tensor``: the scenario options, the
wiring, and a short closed loop.

Independent checks: the options' errors name the field; the unseeded prior is the isotropic tensor
of the configured sphere (``physics_model.polarizability``) and that sphere's Eq. 19 mass; the
seeded prior is the library object's own mass; a closed loop in the tank on a copper sphere keeps
valid commands and moves the response from its prior.
"""

import numpy as np
import pytest

from eddy_drake.common import layouts
from eddy_drake.diagrams.simulation import run_simulation
from eddy_drake.physics import object_library, tensor_response
from eddy_drake.physics.objects import RAFT_MASS_MATRIX_DIAGONAL
from eddy_drake.physics.physics_model import polarizability
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import dump_scenario, load_scenario
from eddy_drake.scenario.schema import ScenarioError

TENSOR = (
    "controller: {object_model: tensor}\n"
    "estimator: {enabled: true, model: tensor, initial_radius: 0.015, start_time_s: 5.0}\n"
)


def test_defaults_are_the_sphere_and_the_tensor_round_trips():
    scenario = load_scenario("square_copper_tank")
    assert scenario.estimator.model == "sphere" and scenario.estimator.tensor_order == 1
    tensor = load_scenario("square_copper_tank", scenario_text=TENSOR)
    assert load_scenario(scenario_text=dump_scenario(tensor)) == tensor


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("controller: {object_model: tensor}", r"controller\.object_model.*estimator\.model"),
        ("estimator: {model: tensor}", r"controller\.object_model.*estimator\.model"),
        ("estimator: {model: ellipsoid}", r"estimator\.model"),
        ("estimator: {tensor_order: 3}", r"estimator\.tensor_order"),
        ([TENSOR, "controller: {model: discrete}"], r"controller\.model"),
        (
            [TENSOR, "controller: {object_shape: !Library {name: aluminum_box}}"],
            r"controller\.object_shape",
        ),
    ],
)
def test_the_options_refuse_naming_the_field(text, field):
    with pytest.raises(ScenarioError, match=field):
        load_scenario("square_copper_tank", scenario_text=text)


def test_the_unseeded_prior_is_the_configured_sphere():
    scenario = load_scenario("square_copper_tank", scenario_text=TENSOR)
    theta, mass = scenario_build.tensor_prior(scenario)
    alpha = polarizability(0.015, 5.8e7, scenario.sources.frequency_hz)
    matrix = tensor_response.response_matrix(theta, 1)
    np.testing.assert_allclose(matrix, np.conj(alpha) / 0.02**3 * np.eye(3), rtol=1e-12)
    sphere_mass = 4.0 / 3.0 * np.pi * 0.015**3 * 8940.0
    np.testing.assert_allclose(mass[0], sphere_mass, rtol=1e-12)
    np.testing.assert_allclose(mass[1:], 0.4 * sphere_mass * 0.015**2, rtol=1e-12)
    spec = scenario_build.tensor_spec(scenario)
    np.testing.assert_allclose(spec.added_mass_diagonal, RAFT_MASS_MATRIX_DIAGONAL)


@pytest.mark.slow
def test_the_seeded_prior_is_the_library_objects_mass():
    text = [
        TENSOR,
        "object: {shape: !Library {name: aluminum_box}, truth_model: exact, in_raft: false}\n"
        "estimator: {seed: shape}\ntank: {object_clearance: 0.057}\ntrajectory: {half_size: 0.035}",
    ]
    scenario = load_scenario("square_copper_tank", scenario_text=text)
    theta, mass = scenario_build.tensor_prior(scenario)
    diagonal = object_library.library_object("aluminum_box").mass_matrix_diagonal
    np.testing.assert_allclose(mass, diagonal[[0, 3, 4, 5]])
    assert theta.shape == (12,) and np.any(theta != 0.0)


def test_a_short_closed_loop_keeps_valid_commands_and_identifies():
    scenario = load_scenario(
        "square_copper_tank", scenario_text=[TENSOR, "simulation: {duration_s: 60.0}"]
    )
    run = run_simulation(scenario)
    assert run.completed
    estimator = run.sim.stack.estimator
    context = estimator.GetMyContextFromRoot(run.context)
    values = estimator.GetOutputPort("tensor_parameters").Eval(context)
    assert np.all(np.isfinite(values))
    spec = estimator.spec
    # The response moved from its prior; the mass is held there (estimate_mass off).
    assert np.any(values[layouts.tensor_theta(12)] != spec.prior_theta)
    np.testing.assert_array_equal(values[layouts.tensor_mass(12)], spec.prior_mass)
    assert np.isfinite(estimator.GetOutputPort("information").Eval(context)[0])
    assert len(run.sim.stack.controller.solve_times_ms()) > 100  # 2 Hz, valid commands
