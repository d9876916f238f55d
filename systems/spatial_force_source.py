"""SpatialForceSource: the shared base of the force systems (the wrench plants, TankDrag).

One body, one ExternallyAppliedSpatialForce at its origin, world frame, as Drake's wing.cc: a
subclass passes its wrench function ``(context) -> [f (3), tau (3)]`` and the tickets it depends on
to ``_declare_spatial_forces_output``.  Stateless and direct feedthrough: the sample-and-hold of
the world's wrench (``simulation.wrench_update_period_s``) is Drake's own ``ZeroOrderHold`` on the
multiplexed forces, in the station (``diagrams/station.py``).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem


class SpatialForceSource(LeafSystem):
    """The base of the force systems.

    Output ports:
        spatial_forces: abstract one-element list of ExternallyAppliedSpatialForce on
            ``body_index`` (N and N m, world frame, applied at the body origin).
    """

    def __init__(self, body_index):
        super().__init__()
        self._body_index = body_index
        # One force object and list reused for every evaluation (cheaper than rebuilding them
        # at every integrator step); a cache, not state: it is overwritten before every use.
        self._force = ExternallyAppliedSpatialForce()
        self._force.body_index = body_index
        self._force.p_BoBq_B = np.zeros(3)
        self._forces = [self._force]

    def _declare_spatial_forces_output(self, wrench, prerequisites):
        """Declares ``spatial_forces``; call once the subclass's input ports exist.

        Args:
            wrench: (context) -> [f (3), tau (3)] on the body about its origin, world frame.
            prerequisites: the tickets the wrench depends on.
        """
        self._wrench = wrench
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc=set(prerequisites),
        )

    def _calc_spatial_forces(self, context, output):
        wrench = self._wrench(context)
        self._force.F_Bq_W = SpatialForce(tau=wrench[3:], f=wrench[:3])
        output.set_value(self._forces)
