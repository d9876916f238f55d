"""analysis/authority.py: the one-at-a-time authority against Eq. 1's canonical closed form of the
physics model, and superposition never below one at a time (it contains every one-source command)."""

import numpy as np

from analysis import authority
from eddy_drake import physics_model
from eddy_drake import superposition as sp


def test_one_at_a_time_push_is_the_equatorial_closed_form():
    source = np.array([[0.0, 0.0, -0.1]])
    direction = np.zeros((1, 6))
    direction[0, 2] = 1.0  # away from the source: the largest push is f_rho(90) (Fig. 2)
    got = authority.one_at_a_time(source, np.zeros(3), direction)[0]
    magnitudes = physics_model.canonical_magnitudes(
        authority.LIMITS.max_dipole, 0.1, authority.RADIUS, authority.CONDUCTIVITY
    )
    assert abs(got / magnitudes[2] - 1) < 2e-3


def test_superposition_authority_contains_one_at_a_time():
    rng = np.random.default_rng(0)
    layout_positions = np.array([[0.1, 0, 0], [-0.1, 0, 0], [0, 0.1, 0.02]])
    sphere = np.array([0.01, -0.005, 0.0])
    model = sp.DipoleOrderModel(layout_positions, authority.RADIUS, authority.CONDUCTIVITY)
    force, torque = authority.directions_for("6dof")
    directions = np.vstack([force[::3], torque[::2]])
    one = authority.one_at_a_time(layout_positions, sphere, directions)
    sup = authority.superposition_authority(
        model.wrench_matrices(sphere), directions, authority.seed_maker(rng)
    )
    assert np.all(sup >= one * (1 - 1e-3))
    assert np.any(sup > 1.5 * one)
