"""ReactionPredictor: the field's reaction on the servicer, predicted from the command.

The station keeping's feed-forward (``eddy_drake.control.station_keeping``, allocation): the driver's
limited ``dipole_commands`` (what the station applies), the debris's estimate and the servicer's
navigation, through the controller's own model of the object (``station_keeping.CommandedWrenchModel``
built from the controller's arguments: the equivalent sphere, a known shape's response or the
identified tensor) and its one-source actuation (``station_keeping.predicted_reaction``: the wrench
on the debris in the servicer frame, its opposite about the servicer's centre of mass, body frame).
The sphere is the estimator's current (r, sigma) when ``object_parameters`` is connected (the
controller's input of that name: the adaptive estimate from its configured or shape-seeded start),
else the (r, sigma) given; the tensor is the ``tensor_parameters`` estimate.  Stateless, direct
feedthrough (a model, as the wrench plants); the station keeping samples it at its own period.  An
input that is not finite, or a prediction that is not, predicts no reaction (the feedback alone).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common import layouts, rotations
from eddy_drake.common.layouts import PARAMETER_SIZE, STATE_SIZE
from eddy_drake.control.station_keeping import CommandedWrenchModel, predicted_reaction


class ReactionPredictor(LeafSystem):
    """The predicted reaction on the servicer.

    Input ports:
        dipole_commands (5 n): per source [m A m^2, omega_hat (3) world frame, frequency Hz].
        debris_state (13): the debris's estimated state, world frame.
        servicer_state (13): the servicer's [p, q, v, omega], world frame.
        object_parameters (2, optional): the estimator's (r, sigma) of the sphere model.
        tensor_parameters (P + 4, object_model "tensor" only): the identified response and mass.
    Output ports:
        predicted_reaction (6): [f (3) N, tau (3) N m] about the centre of mass, body frame.
    """

    def __init__(
        self,
        mounts,
        center_of_mass,
        *,
        radius: float,
        conductivity: float,
        coefficients: str,
        object_model: str = "sphere",
        object_response=None,
        tensor_order: int = 1,
    ):
        """Args: the mounts (n, 3) in the servicer frame and its centre of mass (3,), m; the
        sphere's (r, sigma) while ``object_parameters`` is unconnected; the controller's
        ``coefficients``, ``object_model``, ``object_response`` and ``tensor_order``
        (``WrenchInverseController``)."""
        super().__init__()
        self._center = np.asarray(center_of_mass, dtype=float).reshape(3)
        self._model = CommandedWrenchModel(
            mounts,
            coefficients=coefficients,
            object_model=object_model,
            object_response=object_response,
            tensor_order=tensor_order,
        )
        self._sphere = (float(radius), float(conductivity))
        count = len(self._model.mounts)
        self._commands = self.DeclareVectorInputPort(
            "dipole_commands", layouts.DIPOLE_COMMAND_WIDTH * count
        )
        self._debris = self.DeclareVectorInputPort("debris_state", STATE_SIZE)
        self._servicer = self.DeclareVectorInputPort("servicer_state", STATE_SIZE)
        self._parameters = self.DeclareVectorInputPort("object_parameters", PARAMETER_SIZE)
        self._tensor = None
        theta_count = self._model.tensor_parameter_count
        if theta_count is not None:
            self._tensor = self.DeclareVectorInputPort(
                "tensor_parameters", layouts.tensor_parameters_size(theta_count)
            )
        self.DeclareVectorOutputPort("predicted_reaction", BasicVector(6), self._calc)

    def _calc(self, context, output):
        debris = self._debris.Eval(context)
        servicer = self._servicer.Eval(context)
        commands = self._commands.Eval(context)
        sphere = (
            self._parameters.Eval(context)
            if self._parameters.HasValue(context)
            else np.asarray(self._sphere)
        )
        theta = None
        if self._tensor is not None:
            theta_count = self._model.tensor_parameter_count
            theta = self._tensor.Eval(context)[layouts.tensor_theta(theta_count)]
        inputs = [debris, servicer, commands, sphere] + ([] if theta is None else [theta])
        servicer_norm = np.linalg.norm(servicer[layouts.QUATERNION])
        debris_norm = np.linalg.norm(debris[layouts.QUATERNION])
        finite = all(np.all(np.isfinite(v)) for v in inputs)
        if not (finite and servicer_norm > 0.0 and debris_norm > 0.0):
            output.SetFromVector(np.zeros(6))
            return
        try:
            value = predicted_reaction(
                self._model,
                commands.reshape(-1, layouts.DIPOLE_COMMAND_WIDTH),
                debris[layouts.POSITION],
                rotations.quaternion_to_matrix(debris[layouts.QUATERNION] / debris_norm),
                servicer[layouts.POSITION],
                rotations.quaternion_to_matrix(servicer[layouts.QUATERNION] / servicer_norm),
                self._center,
                sphere=tuple(sphere),
                theta=theta,
            )
        except ValueError:  # the debris estimate inside a source: no prediction, the feedback
            value = np.zeros(6)
        output.SetFromVector(value if np.all(np.isfinite(value)) else np.zeros(6))
