"""WrenchPlantBase: what the two eddy-current wrench plants share (the world's truth on one body).

``EddyWrenchPlant`` (one rotating dipole per source, Eq. 1 / the exact sphere) and
``PhasorWrenchPlant`` (every source's phasor superposed, the paper's §6) both read the body's pose
from the MultibodyPlant, optionally its spin, mask the sources that failed, and zero the
out-of-plane components for the planar tank.  What differs is the dipole input and the wrench
numerics: a subclass declares its inputs (in the order of its port list) and passes its wrench
function to ``_declare_wrench_output``.  Stateless, direct feedthrough, as ``SpatialForceSource``.

With a servicer (``servicer_index``: the sources ride on a second free body, in orbit) the wrench is
taken in the servicer's frame, where the sources sit at their mounting positions: the body's pose
seen from the servicer (``_body_pose``), the command's world-frame vectors turned into that frame
(``_in_source_frame``), the result turned back (``eddy_drake.physics.reaction``); and the output
list holds a second force, the reaction on the servicer about its origin
(``reaction.reaction_wrench``: -f and -(tau_B + (p_B - p_S) x f)).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce

from eddy_drake.physics import reaction
from eddy_drake.systems.spatial_force_source import SpatialForceSource


class WrenchPlantBase(SpatialForceSource):
    """The base of the wrench plants: the eddy-current wrench of n sources on one body.

    Input ports:
        body_poses: abstract list of RigidTransform (the plant's, by BodyIndex), m.
        body_spatial_velocities (when the subclass declares it): abstract list of SpatialVelocity
            (m/s, rad/s).
    Output ports:
        spatial_forces: abstract list of one ExternallyAppliedSpatialForce (N, N m; world frame,
            at the body origin), and with a servicer a second one: the reaction on the servicer,
            at its origin.

    Args:
        body_index: the body's BodyIndex in the plant.
        source_count: n, the number of sources.
        planar: zero fz, tau_x, tau_y (the tank's PlanarJoint ignores them anyway; this only keeps
            logs honest).
        failed_sources: (n,) mask of sources that produce no field whatever they are commanded.
        servicer_index: the BodyIndex of the servicer that carries the sources (their positions
            are then in its frame, and it feels the reaction), or None: sources fixed in the world.
    """

    def __init__(
        self, body_index, source_count: int, planar: bool, failed_sources, servicer_index=None
    ):
        super().__init__(body_index)
        self._servicer_index = None if servicer_index is None else int(servicer_index)
        if servicer_index is not None:
            if planar:
                raise ValueError("servicer_index: a servicer is a free body; the tank is planar")
            self._reaction = ExternallyAppliedSpatialForce()
            self._reaction.body_index = servicer_index
            self._reaction.p_BoBq_B = np.zeros(3)
            self._forces = [self._force, self._reaction]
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
        """The body's pose in the sources' frame: the world's, or the servicer's."""
        poses = self._poses.Eval(context)
        pose = poses[int(self._body_index)]
        if self._servicer_index is None:
            return pose
        return poses[self._servicer_index].InvertAndCompose(pose)

    def _servicer_rotation(self, context) -> np.ndarray:
        """world_R_servicer (3, 3)."""
        return self._poses.Eval(context)[self._servicer_index].rotation().matrix()

    def _in_source_frame(self, context, vectors):
        """World-frame vectors (..., 3) (dipole axes, phasors, spin) in the sources' frame."""
        if self._servicer_index is None:
            return vectors
        return reaction.vectors_in_frame(self._servicer_rotation(context), vectors)

    def _body_spin(self, context):
        """The body's angular velocity (3,), rad/s, world frame."""
        return self._velocities.Eval(context)[int(self._body_index)].rotational()

    def _declare_wrench_output(self, wrench, prerequisites):
        """Declares ``spatial_forces`` from ``wrench(context) -> [f; tau]`` (planar-zeroed here)."""

        def in_plane(context):
            value = wrench(context)
            if self._servicer_index is not None:
                value = reaction.wrench_in_world(self._servicer_rotation(context), value)
            if self._planar:
                value[2:5] = 0.0
            return value

        self._declare_spatial_forces_output(in_plane, prerequisites)

    def _calc_spatial_forces(self, context, output):
        wrench = self._wrench(context)
        self._force.F_Bq_W = SpatialForce(tau=wrench[3:], f=wrench[:3])
        if self._servicer_index is not None:
            poses = self._poses.Eval(context)
            opposite = reaction.reaction_wrench(
                wrench,
                poses[int(self._body_index)].translation(),
                poses[self._servicer_index].translation(),
            )
            self._reaction.F_Bq_W = SpatialForce(tau=opposite[3:], f=opposite[:3])
        output.set_value(self._forces)
