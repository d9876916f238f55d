"""PhasorWrenchPlant: the wrench of every source's dipole phasor at once on the object (the truth).

Inputs ``body_poses`` (from the MultibodyPlant) and the phasor driver's ``dipole_phasors`` (6 n,
layouts.py), optionally also ``dipole_commands`` (5 n: one-source rotating commands, each turned
into its phasor ``superposition.rotating_phasor`` and added to the same source's phasor, so a
station that superposes serves both drivers); output ``spatial_forces`` (one
ExternallyAppliedSpatialForce at the body origin, world frame).  The wrench is w_k = Re(M^H H_k M)
of either

* a sphere model of ``eddy_drake.physics.superposition`` (``wrench_matrices(position)``: the dipole-order
  model or the exact sphere), at the body's position; or
* an ``eddy_drake.physics.world.ObjectWrenchModel`` (``phasor_wrench``: the exact spheres, the
  FEM objects, or the dipole-order spheres), at the body's pose.

Rotating commands at a frequency other than the common one do not interfere with it on average
(the cross terms of two frequencies average to zero), so their wrench is added separately.
Stateless, direct feedthrough of the pose and the inputs (a sample-and-hold is the station's
``ZeroOrderHold``, as for ``EddyWrenchPlant``).  With a servicer the phasors are taken in its
frame and it feels the reaction (``WrenchPlantBase``).
"""

from __future__ import annotations

import numpy as np

from eddy_drake.common import layouts
from eddy_drake.physics import superposition as sp
from eddy_drake.systems.wrench_plant_base import WrenchPlantBase


class PhasorWrenchPlant(WrenchPlantBase):
    """The superposed eddy-current wrench of every source's phasor on one body.

    Input ports:
        body_poses: as ``WrenchPlantBase``.
        dipole_phasors (6 n): per source [Re M (3), Im M (3)], A m^2 (the phasor driver's output).
        dipole_commands (5 n, only with ``rotating_input``): per source [m A m^2, omega_hat (3),
            frequency Hz].
        body_spatial_velocities (only for an ``ObjectWrenchModel`` with ``motion_induced``): as
            ``WrenchPlantBase``; the spin enters the exact spheres' response.
    Output ports:
        spatial_forces: as ``WrenchPlantBase``, the wrench of the superposed fields.
    """

    def __init__(
        self,
        body_index,
        model,
        planar: bool = False,
        *,
        frequency_hz: float | None = None,
        rotating_input: bool = False,
        failed_sources=None,
        servicer_index=None,
    ):
        """Args:
        body_index: the body's BodyIndex in the plant.
        model: a superposition sphere model (``wrench_matrices``, ``source_count``,
            ``frequency_hz``) or an ``ObjectWrenchModel`` (``phasor_wrench``).
        planar, failed_sources, servicer_index: as ``WrenchPlantBase`` (with a servicer, the
            model's sources are at their positions in its frame).
        frequency_hz: the common frequency (required for an ``ObjectWrenchModel``).
        rotating_input: also declare ``dipole_commands`` (see the module docstring).
        """
        is_object = hasattr(model, "phasor_wrench")
        if is_object:
            if frequency_hz is None:
                raise ValueError("frequency_hz: required with an ObjectWrenchModel")
            count = len(model.source_positions)
        else:
            count = model.source_count
            frequency_hz = model.frequency_hz if frequency_hz is None else frequency_hz
        super().__init__(body_index, count, planar, failed_sources, servicer_index)
        self._model = model
        self._object = is_object
        self._count = count
        self._frequency = float(frequency_hz)
        self._declare_body_poses_input()
        self._phasors = self.DeclareVectorInputPort("dipole_phasors", layouts.PHASOR_WIDTH * count)
        tickets = {self._poses.ticket(), self._phasors.ticket()}
        if self._object and model.motion_induced:
            tickets.add(self._declare_body_velocities_input().ticket())
        self._commands = None
        if rotating_input:
            self._commands = self.DeclareVectorInputPort(
                "dipole_commands", layouts.DIPOLE_COMMAND_WIDTH * count
            )
            tickets.add(self._commands.ticket())
        self._declare_wrench_output(self._phasor_wrench, tickets)

    def _superposed_wrench(self, pose, phasors, frequency_hz, spin=None):
        if not np.any(phasors):
            return np.zeros(6)
        if self._object:
            return self._model.phasor_wrench(
                pose.translation(), pose.rotation().matrix(), phasors, frequency_hz, spin
            )
        matrices = self._model.wrench_matrices(pose.translation())
        return sp.quadratic_wrench(matrices, sp.stack(phasors))

    def _phasor_wrench(self, context):
        pose = self._body_pose(context)
        phasors = layouts.unpack_phasors(self._phasors.Eval(context))
        others = {}
        if self._commands is not None:
            commands = self._commands.Eval(context).reshape(-1, layouts.DIPOLE_COMMAND_WIDTH)
            for k, (strength, ox, oy, oz, frequency) in enumerate(commands):
                if not strength > 0.0:
                    continue
                rotating = sp.rotating_phasor(strength, [ox, oy, oz])
                if abs(frequency - self._frequency) <= 1e-9 * self._frequency:
                    phasors[k] = phasors[k] + rotating
                else:
                    group = others.setdefault(float(frequency), np.zeros_like(phasors))
                    group[k] = rotating
        phasors = self._in_source_frame(context, phasors * self._working)
        spin = None if self._velocities is None else self._body_spin(context)
        if spin is not None:
            spin = self._in_source_frame(context, spin)
        wrench = self._superposed_wrench(pose, phasors, self._frequency, spin)
        for frequency, group in others.items():
            group = self._in_source_frame(context, group * self._working)
            wrench = wrench + self._superposed_wrench(pose, group, frequency, spin)
        return wrench
