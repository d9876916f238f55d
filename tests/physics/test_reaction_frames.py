"""A wrench turned into and out of the servicer's frame, by hand: a quarter turn about z."""

import numpy as np

from eddy_drake.physics import reaction

QUARTER_ABOUT_Z = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def test_a_world_wrench_seen_from_a_quarter_turned_servicer():
    # The servicer's x axis is the world's y and its y the world's -x: a world force along x is
    # along the servicer's -y, a world torque along y along the servicer's x.
    in_frame = reaction.wrench_in_frame(QUARTER_ABOUT_Z, [1.0, 0.0, 0.0, 0.0, 2.0, 3.0])
    np.testing.assert_array_equal(in_frame, [0.0, -1.0, 0.0, 2.0, 0.0, 3.0])
    back = reaction.wrench_in_world(QUARTER_ABOUT_Z, in_frame)
    np.testing.assert_array_equal(back, [1.0, 0.0, 0.0, 0.0, 2.0, 3.0])
    assert in_frame.shape == (6,) and back.shape == (6,)
