"""The coil power term on the known-shape path: a positive weight spends less coil power.

Independent numbers: the coil power of the commanded phasors from the drive's own current mapping
(``phasor_drive.coil_power``), and the tracking cost recomputed in the FEM world; the weighted
command trades a larger residual for less power, the unweighted one the opposite.
"""

import numpy as np
from pydrake.systems.analysis import Simulator

from eddy_drake.common import layouts
from eddy_drake.control.feedback import PdGains
from eddy_drake.physics import fem, object_library
from eddy_drake.physics.sources import OmnimagnetLimits, tank_layout
from eddy_drake.rig import phasor_drive
from eddy_drake.systems.wrench_inverse_controller import WrenchInverseController

FRAME = "aluminum_structure"
WEIGHTS = np.r_[np.ones(3), np.full(3, 100.0)]
NOMINAL = np.r_[np.full(3, 0.45), np.full(3, 7.2e-4)]


def _command(world, power_weight, position):
    system = WrenchInverseController(
        tank_layout().positions,
        policy="wrench",
        model="continuous",
        gains=PdGains(0.01, 0.2, 0.01, 0.2),
        weights=WEIGHTS,
        period_s=0.5,
        max_dipole=60.0,
        frequency_hz=15.0,
        coefficients="experiment",
        density=8940.0,
        nominal_mass_diagonal=NOMINAL,
        actuation="superposition",
        power_weight=power_weight,
        object_model="response",
        object_response=world.response_at(15.0),
        known_mass_diagonal=object_library.library_object(FRAME).mass_matrix_diagonal,
    )
    context = system.CreateDefaultContext()
    state = np.zeros(13)
    state[:3], state[3] = position, 1.0
    desired = np.zeros(19)
    desired[3] = 1.0
    system.GetInputPort("estimated_state").FixValue(context, state)
    system.GetInputPort("desired_state").FixValue(context, desired)
    system.GetInputPort("object_parameters").FixValue(context, [1e-3, 1.0])
    Simulator(system, context).AdvanceTo(0.1)
    command = system.GetOutputPort("phasor_command").Eval(context)
    assert command[layouts.phasor_command_valid(4)] == 1.0
    return layouts.unpack_phasors(command[:24])


def test_a_power_weight_spends_less_coil_power_on_the_known_shape():
    world = fem.WorldObject(*fem.library_conductor(FRAME), name=FRAME)
    position = np.array([-0.02, 0.035, 0.0])
    sources = tank_layout().positions
    orientations = np.repeat(np.eye(3)[None], len(sources), axis=0)
    target = NOMINAL * np.r_[-0.01 * position, np.zeros(3)]
    results = {}
    for weight in (0.0, 1.0):
        phasors = _command(world, weight, position)
        power = phasor_drive.coil_power(phasors, orientations, OmnimagnetLimits()).sum()
        wrench = world.wrench(position, np.eye(3), sources, phasors, 15.0)
        residual = np.sqrt(WEIGHTS) * (target - wrench)
        results[weight] = (power, residual @ residual)
    (power_0, cost_0), (power_1, cost_1) = results[0.0], results[1.0]
    assert power_1 < power_0
    assert cost_1 >= cost_0 * (1.0 - 1e-6)  # the power is bought with tracking, not for free
