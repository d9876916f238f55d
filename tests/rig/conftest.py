"""Fixtures of the rig tests."""

import pytest
from pydrake.systems.analysis import Simulator

from eddy_drake.diagrams.rig_emulator import make_rig_emulator
from eddy_drake.diagrams.simulation import set_initial_conditions


@pytest.fixture
def start_emulator():
    """A function (scenario, lcm) -> (emulator, simulator, context): the rig emulator on ``lcm``,
    its simulator initialised at the scenario's initial conditions."""

    def start(scenario, lcm):
        emulator = make_rig_emulator(scenario, lcm=lcm)
        simulator = Simulator(emulator.diagram)
        context = simulator.get_mutable_context()
        set_initial_conditions(emulator, context, scenario)
        simulator.Initialize()
        return emulator, simulator, context

    return start
