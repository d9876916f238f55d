"""WrenchPlantBase: what the two eddy-current wrench plants share (the world's truth on one body).

``EddyWrenchPlant`` (one rotating dipole per source, Eq. 1 / the exact sphere) and
``PhasorWrenchPlant`` (every source's phasor superposed, the paper's §6) both read the body's pose
from the MultibodyPlant, optionally its spin, mask the sources that failed, and zero the
out-of-plane components for the planar tank.  What differs is the dipole input and the wrench
numerics: a subclass declares its inputs (in the order of its port list) and passes its wrench
function to ``_declare_wrench_output``.  Stateless, direct feedthrough, as ``SpatialForceSource``.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity

from eddy_drake.systems.spatial_force_source import SpatialForceSource


class WrenchPlantBase(SpatialForceSource):
    """The base of the wrench plants: the eddy-current wrench of n sources on one body.

    Input ports:
        body_poses: abstract list of RigidTransform (the plant's, by BodyIndex), m.
        body_spatial_velocities (when the subclass declares it): abstract list of SpatialVelocity
            (m/s, rad/s).
    Output ports:
        spatial_forces: abstract list of one ExternallyAppliedSpatialForce (N, N m; world frame,
            at the body origin).

    Args:
        body_index: the body's BodyIndex in the plant.
        source_count: n, the number of sources.
        planar: zero fz, tau_x, tau_y (the tank's PlanarJoint ignores them anyway; this only keeps
            logs honest).
        failed_sources: (n,) mask of sources that produce no field whatever they are commanded.
    """

    def __init__(self, body_index, source_count: int, planar: bool, failed_sources):
        super().__init__(body_index)
        self._planar = planar
        # A (n, 1) column of ones and zeros, multiplied into each source's row of the commands.
        self._working = np.ones((source_count, 1))
        if failed_sources is not None:
            self._working[np.asarray(failed_sources, dtype=bool)] = 0.0
        self._velocities = None

    def _declare_body_poses_input(self):
        """Declares ``body_poses`` (``self._poses``); a subclass calls it in its port order."""
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        return self._poses

    def _declare_body_velocities_input(self):
        """Declares ``body_spatial_velocities`` (``self._velocities``, else None)."""
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()])
        )
        return self._velocities

    def _body_pose(self, context) -> RigidTransform:
        return self._poses.Eval(context)[int(self._body_index)]

    def _body_spin(self, context):
        """The body's angular velocity (3,), rad/s, world frame."""
        return self._velocities.Eval(context)[int(self._body_index)].rotational()

    def _declare_wrench_output(self, wrench, prerequisites):
        """Declares ``spatial_forces`` from ``wrench(context) -> [f; tau]`` (planar-zeroed here)."""

        def in_plane(context):
            value = wrench(context)
            if self._planar:
                value[2:5] = 0.0
            return value

        self._declare_spatial_forces_output(in_plane, prerequisites)
