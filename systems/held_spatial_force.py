"""HeldSpatialForceSource: the shared base of the force systems (EddyWrenchPlant, TankDrag).

One body, one ExternallyAppliedSpatialForce at its origin, world frame.  A subclass passes its
wrench function ``(context) -> [f (3), tau (3)]`` to ``_declare_spatial_forces_output``.  With ``update_period_s`` the wrench is sampled
periodically (and at initialization) into discrete state and held (zero-order hold), so that the
integrator sees a piecewise-constant force; without it the wrench is computed at every evaluation.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem


class HeldSpatialForceSource(LeafSystem):
    def __init__(self, body_index):
        super().__init__()
        self._body_index = body_index
        # One force object and list reused for every evaluation (PERF_NOTES: ~30% cheaper than
        # rebuilding them); a cache, not state: it is overwritten before every use.
        self._force = ExternallyAppliedSpatialForce()
        self._force.body_index = body_index
        self._force.p_BoBq_B = np.zeros(3)
        self._forces = [self._force]
        self._held = None

    def _declare_spatial_forces_output(
        self, wrench, direct_prerequisites, update_period_s: float | None, update_offset_s: float
    ):
        """Declares ``spatial_forces``; call once the subclass's input ports exist.

        Args:
            wrench: (context) -> [f (3), tau (3)] on the body about its origin, world frame.
            direct_prerequisites: tickets the wrench depends on (used without a hold).
            update_period_s, update_offset_s: the zero-order hold (None: no hold).
        """
        self._wrench = wrench
        if update_period_s is None:
            prerequisites = set(direct_prerequisites)
        else:
            self._held = self.DeclareDiscreteState(6)
            self.DeclarePeriodicDiscreteUpdateEvent(
                update_period_s, update_offset_s, self._sample_wrench
            )
            self.DeclareInitializationDiscreteUpdateEvent(self._sample_wrench)
            prerequisites = {self.discrete_state_ticket(self._held)}
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc=prerequisites,
        )

    def _sample_wrench(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._held).SetFromVector(self._wrench(context))

    def _calc_spatial_forces(self, context, output):
        if self._held is None:
            wrench = self._wrench(context)
        else:
            wrench = context.get_discrete_state(self._held).value()
        self._force.F_Bq_W = SpatialForce(tau=wrench[3:], f=wrench[:3])
        output.set_value(self._forces)
