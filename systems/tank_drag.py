"""TankDrag: the water's drag on the raft, Eq. 24, as an applied spatial force (3-DOF tank only).

With ``update_period_s`` the drag is sampled from the velocity and held (zero-order hold), like the
EddyWrenchPlant's wrench, so the integrator sees a piecewise-constant force.  Holding a damping
force is stable for periods below 2 M / a (~110 s for the raft) and accurate when the velocity
changes little over a period (the tank's accelerations, <= 5e-4 m/s^2, change it by <= 5e-5 m/s
in 0.1 s, i.e. a drag change below 1e-6 N).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialVelocity

from eddy_drake.dynamics import PAPER_DRAG, DragCoefficients, drag_wrench
from systems.held_spatial_force import HeldSpatialForceSource


class TankDrag(HeldSpatialForceSource):
    """Input ``body_spatial_velocities``; output ``spatial_forces`` (planar components only)."""

    def __init__(
        self,
        body_index,
        coefficients: DragCoefficients = PAPER_DRAG,
        update_period_s: float | None = None,
        update_offset_s: float = 0.0,
    ):
        super().__init__(body_index)
        self._body_index = body_index
        self._coefficients = coefficients
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()])
        )
        self._declare_spatial_forces_output(
            self._drag, {self._velocities.ticket()}, update_period_s, update_offset_s
        )

    def _drag(self, context):
        velocity = self._velocities.Eval(context)[int(self._body_index)]
        planar = np.zeros(6)
        planar[0:2] = velocity.translational()[0:2]
        planar[5] = velocity.rotational()[2]
        return drag_wrench(planar, self._coefficients)
