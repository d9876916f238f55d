"""analysis.beyond.servicer's own momentum (from the logged states, not Drake's) on hand cases."""

import numpy as np

from analysis.beyond import servicer
from eddy_drake.scenario.loading import load_scenario


def _state(position, velocity, omega, rotation_vector=(0.0, 0.0, 0.0)):
    from eddy_drake.common import rotations

    state = np.zeros(13)
    state[0:3], state[7:10], state[10:13] = position, velocity, omega
    state[3:7] = rotations.quaternion_from_rotation_vector(np.asarray(rotation_vector, float))
    return state[None, :]


def test_total_momentum_by_hand():
    scenario = load_scenario(
        "servicer_detumble",
        scenario_text="servicer: {mass: 2.0, inertia: [0.1, 0.2, 0.3], center_of_mass: [0, 0, 0]}",
    )
    debris = _state([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    # The servicer at (1, 0, 0) moving along y at 1 m/s, spinning at 2 rad/s about its z axis,
    # turned 90 degrees about x (its z axis is the world's -y): L = m p x v + R I R^T omega.
    turned = _state([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -2.0, 0.0], (np.pi / 2, 0.0, 0.0))
    linear, angular = servicer.total_momentum(scenario, debris, turned)
    np.testing.assert_allclose(linear[0], [0.0, 2.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(angular[0], [0.0, -0.3 * 2.0, 2.0], atol=1e-15)


def test_an_offset_centre_of_mass_moves_with_the_spin():
    scenario = load_scenario(
        "servicer_detumble",
        scenario_text="servicer: {mass: 3.0, inertia: [0.1, 0.1, 0.1], center_of_mass: [0.5, 0, 0]}",
    )
    debris = _state([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    # Spinning at 1 rad/s about z with the origin at rest: the centre of mass at (0.5, 0, 0) moves
    # at (0, 0.5, 0); L = m (0.5 x) x (0.5 y) + 0.1 z = (0.75 + 0.1) z.
    spinning = _state([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    linear, angular = servicer.total_momentum(scenario, debris, spinning)
    np.testing.assert_allclose(linear[0], [0.0, 1.5, 0.0], atol=1e-15)
    np.testing.assert_allclose(angular[0], [0.0, 0.0, 0.85], atol=1e-15)
