"""The simulated identification data the estimation tests share (``test_identification.simulate``:
a sphere integrated under random commands with the public ``sphere_wrench``)."""

import pytest
from test_identification import simulate


@pytest.fixture(scope="module")
def space_data():
    """50 samples of the 6-DOF sphere between six sources (seed 1)."""
    return simulate(1, 50, planar=False)


@pytest.fixture(scope="module")
def tank_data():
    """50 samples of the sphere on the tank's raft (seed 2)."""
    return simulate(2, 50, planar=True)
