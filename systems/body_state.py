"""BodyStateReporter: one body's pose and spatial velocity from a MultibodyPlant as a 13-vector.

A simulation-only "cheat" port (the true state), used for logging and by the noisy pose sensor; on
the rig the state comes from the camera and the PoseTracker instead.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.framework import LeafSystem

from eddy_drake.common import layouts
from eddy_drake.common.layouts import STATE_SIZE


class BodyStateReporter(LeafSystem):
    """One body's state from the plant's outputs.

    Input ports:
        body_poses: abstract list of RigidTransform (the plant's, by BodyIndex), m.
        body_spatial_velocities: abstract list of SpatialVelocity, m/s and rad/s.
    Output ports:
        state (13): [p (3) m, q (4) w x y z, v (3) m/s, omega (3) rad/s], world frame.
    """

    def __init__(self, body_index):
        super().__init__()
        self._body_index = int(body_index)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()])
        )
        self.DeclareVectorOutputPort(
            "state",
            STATE_SIZE,
            self._calc_state,
            prerequisites_of_calc={
                self._poses.ticket(),
                self._velocities.ticket(),
            },
        )

    def _calc_state(self, context, output):
        pose = self._poses.Eval(context)[self._body_index]
        velocity = self._velocities.Eval(context)[self._body_index]
        state = np.empty(STATE_SIZE)
        state[layouts.POSITION] = pose.translation()
        state[layouts.QUATERNION] = pose.rotation().ToQuaternion().wxyz()
        state[layouts.LINEAR_VELOCITY] = velocity.translational()
        state[layouts.ANGULAR_VELOCITY] = velocity.rotational()
        output.SetFromVector(state)
