"""TankDrag: the water's drag on the raft, Eq. 24, as an applied spatial force (3-DOF tank only).

Stateless, direct feedthrough.  The station samples and holds it with the EddyWrenchPlant's wrench
(one ``ZeroOrderHold`` on both): holding a damping force is stable for periods below 2 M / a
(~110 s for the raft) and accurate when the velocity changes little over a period.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialVelocity

from eddy_drake.physics.dynamics import PAPER_DRAG, DragCoefficients, drag_wrench
from eddy_drake.systems.spatial_force_source import SpatialForceSource


class TankDrag(SpatialForceSource):
    """Eq. 24 drag on one body.

    Input ports:
        body_spatial_velocities: abstract list of SpatialVelocity (m/s, rad/s), by BodyIndex.
    Output ports:
        spatial_forces: abstract list of one ExternallyAppliedSpatialForce (N, N m; world frame,
            at the body origin; only f_x, f_y and tau_z are nonzero).
    """

    def __init__(self, body_index, coefficients: DragCoefficients = PAPER_DRAG):
        super().__init__(body_index)
        self._body_index = body_index
        self._coefficients = coefficients
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()])
        )
        self._declare_spatial_forces_output(self._drag, {self._velocities.ticket()})

    def _drag(self, context):
        # Eq. 24 of the planar velocity (its one-velocity path is plain floats: this runs at every
        # wrench sample); SpatialVelocity's coefficients are [w, v], Eq. 24's order [v, w].
        velocity = self._velocities.Eval(context)[int(self._body_index)].get_coeffs()
        planar = np.array([velocity[3], velocity[4], 0.0, 0.0, 0.0, velocity[2]])
        return drag_wrench(planar, self._coefficients)
