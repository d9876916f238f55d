"""ReactionPredictor: the field's reaction on the servicer, predicted from the command.

The station keeping's feed-forward (``eddy_drake.control.station_keeping``, allocation): the driver's
limited ``dipole_commands`` (what the station applies), the debris's estimate and the servicer's
navigation, through the controller's own one-source model (``station_keeping.predicted_reaction``:
the wrench on the debris in the servicer frame, its opposite about the servicer's centre of mass,
body frame).  Stateless, direct feedthrough (a model, as the wrench plants); the station keeping
samples it at its own period.  A state that is not finite predicts no reaction (the feedback alone).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common import layouts, rotations
from eddy_drake.common.layouts import STATE_SIZE
from eddy_drake.control.station_keeping import predicted_reaction


class ReactionPredictor(LeafSystem):
    """The predicted reaction on the servicer.

    Input ports:
        dipole_commands (5 n): per source [m A m^2, omega_hat (3) world frame, frequency Hz].
        debris_state (13): the debris's estimated state, world frame.
        servicer_state (13): the servicer's [p, q, v, omega], world frame.
    Output ports:
        predicted_reaction (6): [f (3) N, tau (3) N m] about the centre of mass, body frame.
    """

    def __init__(
        self, mounts, center_of_mass, *, radius: float, conductivity: float, coefficients: str
    ):
        super().__init__()
        self._mounts = np.asarray(mounts, dtype=float).reshape(-1, 3)
        self._center = np.asarray(center_of_mass, dtype=float).reshape(3)
        self._model = {
            "radius": float(radius),
            "conductivity": float(conductivity),
            "coefficients": coefficients,
        }
        count = len(self._mounts)
        self._commands = self.DeclareVectorInputPort(
            "dipole_commands", layouts.DIPOLE_COMMAND_WIDTH * count
        )
        self._debris = self.DeclareVectorInputPort("debris_state", STATE_SIZE)
        self._servicer = self.DeclareVectorInputPort("servicer_state", STATE_SIZE)
        self.DeclareVectorOutputPort("predicted_reaction", BasicVector(6), self._calc)

    def _calc(self, context, output):
        debris = self._debris.Eval(context)
        servicer = self._servicer.Eval(context)
        commands = self._commands.Eval(context)
        quaternion = servicer[layouts.QUATERNION]
        norm = np.linalg.norm(quaternion)
        finite = all(np.all(np.isfinite(v)) for v in (debris, servicer, commands))
        if not (finite and norm > 0.0):
            output.SetFromVector(np.zeros(6))
            return
        try:
            value = predicted_reaction(
                self._mounts,
                commands.reshape(-1, layouts.DIPOLE_COMMAND_WIDTH),
                debris[layouts.POSITION],
                servicer[layouts.POSITION],
                rotations.quaternion_to_matrix(quaternion / norm),
                self._center,
                **self._model,
            )
        except ValueError:  # the debris estimate inside a source: no prediction, the feedback
            value = np.zeros(6)
        output.SetFromVector(value)
