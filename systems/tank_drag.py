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
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from eddy_drake.dynamics import PAPER_DRAG, DragCoefficients, drag_wrench


class TankDrag(LeafSystem):
    """Input ``body_spatial_velocities``; output ``spatial_forces`` (planar components only)."""

    def __init__(
        self,
        body_index,
        coefficients: DragCoefficients = PAPER_DRAG,
        update_period_s: float | None = None,
        update_offset_s: float = 0.0,
    ):
        super().__init__()
        self._body_index = body_index
        self._coefficients = coefficients
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()])
        )
        # One force object and list reused for every evaluation (PERF_NOTES: ~30% cheaper than
        # rebuilding them); a cache, not state: it is overwritten before every use.
        self._force = ExternallyAppliedSpatialForce()
        self._force.body_index = body_index
        self._force.p_BoBq_B = np.zeros(3)
        self._forces = [self._force]
        if update_period_s is None:
            self._held = None
            prerequisites = {self._velocities.ticket()}
        else:
            self._held = self.DeclareDiscreteState(6)
            self.DeclarePeriodicDiscreteUpdateEvent(
                update_period_s, update_offset_s, self._sample_drag
            )
            self.DeclareInitializationDiscreteUpdateEvent(self._sample_drag)
            prerequisites = {self.discrete_state_ticket(self._held)}
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc=prerequisites,
        )

    def _drag(self, context):
        velocity = self._velocities.Eval(context)[int(self._body_index)]
        planar = np.zeros(6)
        planar[0:2] = velocity.translational()[0:2]
        planar[5] = velocity.rotational()[2]
        return drag_wrench(planar, self._coefficients)

    def _sample_drag(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._held).SetFromVector(self._drag(context))

    def _calc_spatial_forces(self, context, output):
        if self._held is None:
            wrench = self._drag(context)
        else:
            wrench = context.get_discrete_state(self._held).value()
        self._force.F_Bq_W = SpatialForce(tau=wrench[3:], f=wrench[:3])
        output.set_value(self._forces)
