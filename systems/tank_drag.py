"""TankDrag: the water's drag on the raft, Eq. 24, as an applied spatial force (3-DOF tank only)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from eddy_drake.dynamics import PAPER_DRAG, DragCoefficients, drag_wrench


class TankDrag(LeafSystem):
    """Input ``body_spatial_velocities``; output ``spatial_forces`` (planar components only)."""

    def __init__(self, body_index, coefficients: DragCoefficients = PAPER_DRAG):
        super().__init__()
        self._body_index = body_index
        self._coefficients = coefficients
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()])
        )
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc={self._velocities.ticket()},
        )

    def _calc_spatial_forces(self, context, output):
        velocity = self._velocities.Eval(context)[int(self._body_index)]
        planar = np.zeros(6)
        planar[0:2] = velocity.translational()[0:2]
        planar[5] = velocity.rotational()[2]
        wrench = drag_wrench(planar, self._coefficients)
        force = output.get_mutable_value()[0]
        force.body_index = self._body_index
        force.p_BoBq_B = [0.0, 0.0, 0.0]
        force.F_Bq_W = SpatialForce(tau=wrench[3:], f=wrench[:3])
