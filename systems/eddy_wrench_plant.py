"""EddyWrenchPlant: the eddy-current wrench the dipole fields put on the object (the world's truth).

Inputs ``body_poses`` and ``body_spatial_velocities`` from the MultibodyPlant and the driver's
``dipole_commands`` (5 n, layouts.py); output ``spatial_forces`` (a list of
ExternallyAppliedSpatialForce) for ``plant.get_applied_spatial_force_input_port()``, as Drake's
wing.cc does.  Stateless, direct feedthrough; the numerics are ``eddy_drake.object_wrench``.
The velocities are an input (unused by the quasistatic model of Eqs. 1-16) so that a motion-dependent
model (the paper's §6, Allen et al. 2024) can be dropped in without rewiring.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity

from eddy_drake.layouts import DIPOLE_COMMAND_WIDTH
from eddy_drake.object_wrench import ObjectWrenchModel
from systems.held_spatial_force import HeldSpatialForceSource


class EddyWrenchPlant(HeldSpatialForceSource):
    def __init__(
        self,
        body_index,
        wrench_model: ObjectWrenchModel,
        planar: bool = False,
        failed_sources=None,
        update_period_s: float | None = None,
        update_offset_s: float = 0.0,
    ):
        """Args:
        body_index: the object's BodyIndex in the plant.
        wrench_model: the object's spheres, the sources and the truth model.
        planar: zero the out-of-plane components (fz, tau_x, tau_y); the PlanarJoint ignores them
            anyway, this only keeps logs honest.
        failed_sources: boolean mask (n,) of sources that produce no field whatever they are
            commanded (a fault the controller may or may not know about).
        update_period_s: None evaluates the wrench at every integrator step (exact).  A period
            samples it from the pose and the commands and holds it (zero-order hold): the
            integrator then sees a piecewise-constant force and takes long steps.  The wrench
            changes by ~c4 |dx| / rho over a period (c4 = 7): at the tank's 0.2 mm/s and 0.1 s that
            is 0.01 % per period, far below the model's own uncertainty.
        update_offset_s: phase of the samples (place them just after the controller's ticks, so a
            new command acts at once rather than one period late).
        """
        super().__init__(body_index)
        self._model = wrench_model
        self._planar = planar
        self._body_index = body_index
        count = len(wrench_model.source_positions)
        self._working = np.ones((count, 1))
        if failed_sources is not None:
            self._working[np.asarray(failed_sources, dtype=bool)] = 0.0
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()])
        )
        self._commands = self.DeclareVectorInputPort(
            "dipole_commands", DIPOLE_COMMAND_WIDTH * count
        )
        self._declare_spatial_forces_output(
            self._object_wrench,
            {self._poses.ticket(), self._commands.ticket()},
            update_period_s,
            update_offset_s,
        )

    def _object_wrench(self, context):
        pose = self._poses.Eval(context)[int(self._body_index)]
        commands = self._commands.Eval(context).reshape(-1, DIPOLE_COMMAND_WIDTH) * self._working
        wrench = self._model.wrench(pose.translation(), pose.rotation().matrix(), commands)
        if self._planar:
            wrench[2:5] = 0.0
        return wrench
