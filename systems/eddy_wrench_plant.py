"""EddyWrenchPlant: the eddy-current wrench the dipole fields put on the object (the world's truth).

Inputs ``body_poses`` and ``body_spatial_velocities`` from the MultibodyPlant and the driver's
``dipole_commands`` (5 n, layouts.py); output ``spatial_forces`` (a list of
ExternallyAppliedSpatialForce) for ``plant.get_applied_spatial_force_input_port()``, as Drake's
wing.cc does.  Stateless, direct feedthrough; the numerics are ``eddy_drake.physics.world``.  The
station samples and holds it with a ``ZeroOrderHold`` (``simulation.wrench_update_period_s``).
The velocities are an input: the exact world with ``motion_induced`` feeds the body's angular
velocity to each sphere's response (the paper's §6: rotation raises the braking torque;
``eddy_drake.physics.exact``); the quasistatic models ignore it.  With a servicer the sources
ride on it and it feels the reaction (``WrenchPlantBase``, ``eddy_drake.physics.reaction``).
"""

from __future__ import annotations

from eddy_drake.common.layouts import DIPOLE_COMMAND_WIDTH
from eddy_drake.physics.world import ObjectWrenchModel
from eddy_drake.systems.wrench_plant_base import WrenchPlantBase


class EddyWrenchPlant(WrenchPlantBase):
    """The eddy-current wrench on one body.

    Input ports:
        body_poses, body_spatial_velocities: as ``WrenchPlantBase``; the spin enters the exact
            world's response (``ObjectWrenchModel.motion_induced``), else it is unused.
        dipole_commands (5 n): per source [m A m^2, omega_hat (3), frequency Hz].
    Output ports:
        spatial_forces: as ``WrenchPlantBase``, the wrench of the commanded rotating dipoles (and
            its reaction on the servicer, when there is one).
    """

    def __init__(
        self,
        body_index,
        wrench_model: ObjectWrenchModel,
        planar: bool = False,
        failed_sources=None,
        servicer_index=None,
    ):
        """Args:
        body_index: the object's BodyIndex in the plant.
        wrench_model: the object's spheres, the sources and the truth model (with a servicer,
            the sources' positions in its frame).
        planar, failed_sources, servicer_index: as ``WrenchPlantBase`` (a failed source is a
            fault the controller may or may not know about).
        """
        count = len(wrench_model.source_positions)
        super().__init__(body_index, count, planar, failed_sources, servicer_index)
        self._model = wrench_model
        self._declare_body_poses_input()
        self._declare_body_velocities_input()
        self._commands = self.DeclareVectorInputPort(
            "dipole_commands", DIPOLE_COMMAND_WIDTH * count
        )
        tickets = {self._poses.ticket(), self._commands.ticket()}
        if wrench_model.motion_induced:
            tickets.add(self._velocities.ticket())
        self._declare_wrench_output(self._object_wrench, tickets)

    def _object_wrench(self, context):
        pose = self._body_pose(context)
        commands = self._commands.Eval(context).reshape(-1, DIPOLE_COMMAND_WIDTH) * self._working
        spin = self._body_spin(context) if self._model.motion_induced else None
        if self._servicer_index is not None:  # the axes and the spin in the servicer's frame
            commands[:, 1:4] = self._in_source_frame(context, commands[:, 1:4])
            spin = None if spin is None else self._in_source_frame(context, spin)
        return self._model.wrench(
            pose.translation(), pose.rotation().matrix(), commands, angular_velocity=spin
        )
