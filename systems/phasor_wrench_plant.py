"""PhasorWrenchPlant: the wrench of every source's dipole phasor at once on a sphere (the truth).

Inputs ``body_poses`` (from the MultibodyPlant) and the phasor driver's ``dipole_phasors`` (6 n,
layouts.py); output ``spatial_forces`` (one ExternallyAppliedSpatialForce at the body origin, world
frame) with the wrench w_k = Re(M^H H_k M) of a superposition model
(``eddy_drake.superposition``: the dipole-order model or the exact world) at the body's position.
Stateless, direct feedthrough of the pose and the phasors (a sample-and-hold is the station's
``ZeroOrderHold``, as for ``EddyWrenchPlant``).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform

from eddy_drake import layouts
from eddy_drake import superposition as sp
from systems.spatial_force_source import SpatialForceSource


class PhasorWrenchPlant(SpatialForceSource):
    """The superposed eddy-current wrench of every source's phasor on one sphere.

    Input ports:
        body_poses: abstract list of RigidTransform (the plant's, by BodyIndex), m.
        dipole_phasors (6 n): per source [Re M (3), Im M (3)], A m^2 (the phasor driver's output).
    Output ports:
        spatial_forces: abstract list of one ExternallyAppliedSpatialForce (N, N m; world frame,
            at the body origin).
    """

    def __init__(
        self,
        body_index,
        model,
        planar: bool = False,
    ):
        """Args:
        body_index: the sphere's BodyIndex in the plant.
        model: a superposition model (``wrench_matrices(position)``, ``source_count``).
        planar: zero fz, tau_x, tau_y (the tank's PlanarJoint ignores them anyway).
        """
        super().__init__(body_index)
        self._model = model
        self._planar = planar
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self._phasors = self.DeclareVectorInputPort(
            "dipole_phasors", layouts.PHASOR_WIDTH * model.source_count
        )
        self._declare_spatial_forces_output(
            self._phasor_wrench, {self._poses.ticket(), self._phasors.ticket()}
        )

    def _phasor_wrench(self, context):
        pose = self._poses.Eval(context)[int(self._body_index)]
        phasors = layouts.unpack_phasors(self._phasors.Eval(context))
        if not np.any(phasors):
            return np.zeros(6)
        matrices = self._model.wrench_matrices(pose.translation())
        wrench = sp.quadratic_wrench(matrices, sp.stack(phasors))
        if self._planar:
            wrench[2:5] = 0.0
        return wrench
