"""``controller.power_weight`` reaches the superposed solve for every object model (sphere, known
response, identified tensor) through the controller's one path into ``superposition_inverse``.

Independent numbers: each model's own forms H_k at the pose (built here from the physics modules,
not taken from the controller) solved directly with and without the weight; the coil power of
the commanded phasors from the drive's current mapping (``phasor_drive.coil_power``); on the known
shape the tracking cost recomputed in the FEM world (the weighted command buys its lower power
with tracking).
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from eddy_drake.common import layouts
from eddy_drake.control import superposition_inverse as si
from eddy_drake.control.feedback import PdGains
from eddy_drake.physics import fem, object_library, superposition
from eddy_drake.physics.response_wrench import ResponseWrenchModel
from eddy_drake.physics.sources import OmnimagnetLimits, equidistant_layout
from eddy_drake.physics.tensor_response import TensorResponseModel
from eddy_drake.rig import phasor_drive
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.systems.wrench_inverse_controller import WrenchInverseController

SOURCES = equidistant_layout(4, 0.1).positions
WEIGHTS = np.r_[np.ones(3), np.full(3, 100.0)]
NOMINAL = np.r_[np.full(3, 0.3), np.full(3, 4.8e-5)]
POSITION = np.array([0.012, -0.008, 0.005])
RADIUS, COPPER = 0.02, 5.8e7
FRAME = "aluminum_structure"
LIMITS = OmnimagnetLimits(max_dipole=40.0, frequency_hz=15.0)


def _tensor_prior():
    text = (
        "controller: {object_model: tensor}\n"
        "estimator: {enabled: true, model: tensor, initial_radius: 0.02, start_time_s: 5.0}\n"
    )
    return scenario_build.tensor_prior(load_scenario("square_copper_tank", scenario_text=text))


def _frame_response():
    return fem.WorldObject(*fem.library_conductor(FRAME), name=FRAME).response_at(15.0)


def _forms_and_options(object_model):
    """(H_k from the model itself, the controller's keyword arguments, its tensor input)."""
    if object_model == "sphere":
        model = superposition.make_model("exact", SOURCES, RADIUS, COPPER, frequency_hz=15.0)
        return model.wrench_matrices(POSITION), {}, None
    if object_model == "response":
        response = _frame_response()
        model = ResponseWrenchModel(response, SOURCES, single_precision=True)
        options = {
            "object_response": response,
            "known_mass_diagonal": object_library.library_object(FRAME).mass_matrix_diagonal,
        }
        return model.wrench_matrices(POSITION, np.eye(3)), options, None
    theta, mass = _tensor_prior()
    matrices = TensorResponseModel(SOURCES, 1).wrench_matrices(POSITION, np.eye(3), theta)
    return matrices, {"tensor_order": 1}, np.r_[theta, mass]


def _command(object_model, power_weight, options, tensor):
    system = WrenchInverseController(
        SOURCES,
        policy="wrench",
        model="continuous",
        gains=PdGains(0.01, 0.2, 0.01, 0.2),
        weights=WEIGHTS,
        period_s=0.5,
        max_dipole=LIMITS.max_dipole,
        frequency_hz=15.0,
        coefficients="experiment",
        density=8940.0,
        nominal_mass_diagonal=NOMINAL,
        actuation="superposition",
        power_weight=power_weight,
        object_model=object_model,
        **options,
    )
    context = system.CreateDefaultContext()
    state = np.zeros(13)
    state[:3], state[3] = POSITION, 1.0
    desired = np.zeros(19)
    desired[3] = 1.0
    system.GetInputPort("estimated_state").FixValue(context, state)
    system.GetInputPort("desired_state").FixValue(context, desired)
    system.GetInputPort("object_parameters").FixValue(context, [RADIUS, COPPER])
    if tensor is not None:
        system.GetInputPort("tensor_parameters").FixValue(context, tensor)
    Simulator(system, context).AdvanceTo(0.1)
    command = system.GetOutputPort("phasor_command").Eval(context)
    assert command[layouts.phasor_command_valid(len(SOURCES))] == 1.0
    return layouts.unpack_phasors(command[: layouts.PHASOR_WIDTH * len(SOURCES)])


@pytest.mark.parametrize("object_model", ["sphere", "response", "tensor"])
def test_every_object_model_honours_the_power_weight(object_model):
    matrices, options, tensor = _forms_and_options(object_model)
    target = NOMINAL * np.r_[-0.01 * POSITION, np.zeros(3)]  # the PD's wrench at rest, aligned
    orientations = np.repeat(np.eye(3)[None], len(SOURCES), axis=0)
    powers = {}
    for weight in (0.0, 1.0):
        phasors = _command(object_model, weight, options, tensor)
        direct = si.solve(si.prepare(matrices, target, WEIGHTS, limits=LIMITS, power_weight=weight))
        # The same solve: the phasors up to the common phase (compare their wrench and power).
        np.testing.assert_allclose(
            superposition.quadratic_wrench(matrices, phasors.reshape(-1)),
            direct.wrench,
            rtol=1e-5,
            atol=1e-6 * np.abs(direct.wrench).max(),
        )
        powers[weight] = phasor_drive.coil_power(phasors, orientations, LIMITS).sum()
        assert powers[weight] == pytest.approx(direct.power, rel=1e-5)
    assert powers[1.0] < 0.9 * powers[0.0]


def test_the_known_shapes_lower_power_is_bought_with_tracking_in_the_fem_world():
    _, options, _ = _forms_and_options("response")
    world = fem.WorldObject(*fem.library_conductor(FRAME), name=FRAME)
    target = NOMINAL * np.r_[-0.01 * POSITION, np.zeros(3)]
    orientations = np.repeat(np.eye(3)[None], len(SOURCES), axis=0)
    results = {}
    for weight in (0.0, 1.0):
        phasors = _command("response", weight, options, None)
        power = phasor_drive.coil_power(phasors, orientations, LIMITS).sum()
        wrench = world.wrench(POSITION, np.eye(3), SOURCES, phasors, 15.0)
        residual = np.sqrt(WEIGHTS) * (target - wrench)
        results[weight] = (power, residual @ residual)
    (power_0, cost_0), (power_1, cost_1) = results[0.0], results[1.0]
    assert power_1 < power_0
    assert cost_1 >= cost_0 * (1.0 - 1e-6)  # the power is bought with tracking, not for free
