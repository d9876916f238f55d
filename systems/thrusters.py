"""Thrusters: the servicer's gas thrusters as an applied spatial force, with delta-V and propellant.

The numerics are ``eddy_drake.physics.thrusters`` (per-axis limits, the minimum impulse bit, mdot =
F / (Isp g0) summed over the thrusters, d(dV)/dt = |f| / m).  This system is the thin adapter:

* the commanded body-frame wrench is sampled every ``period_s`` (a periodic discrete update, as the
  valves of a real thruster set are commanded) and what the thrusters can deliver held in discrete
  state;
* the delivered wrench goes to the plant as one ExternallyAppliedSpatialForce on the servicer, its
  force applied at the centre of mass (the thrusters push through it) and turned into the world
  frame by the servicer's pose;
* delta-V and the propellant used are continuous state, integrated by the simulator.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.physics.thrusters import ThrusterModel, delta_v_rate


class Thrusters(LeafSystem):
    """The servicer's thrusters.

    Input ports:
        thruster_command (6): the commanded [f (3) N, tau (3) N m] in the servicer's body frame.
        body_poses: abstract list of RigidTransform (the plant's, by BodyIndex), m.
    Output ports:
        spatial_forces: abstract one-element list of ExternallyAppliedSpatialForce on the servicer
            (world frame, the force at its centre of mass).
        applied_wrench (6): the delivered [f; tau], body frame (after limits and impulse bit).
        delta_v (1): the translational delta-V delivered since t = 0, m/s.
        propellant_used (1): kg.
    """

    def __init__(
        self,
        servicer_index,
        model: ThrusterModel,
        *,
        mass: float,
        center_of_mass,
        period_s: float,
        offset_s: float = 0.0,
    ):
        """Args:
        servicer_index: the servicer's BodyIndex in the plant.
        model: the thruster set (limits, torque arm, Isp, minimum impulse bit).
        mass: the servicer's mass, kg (for delta-V).
        center_of_mass: (3,) the servicer's centre of mass in its frame, m.
        period_s: the command's sampling period, s (the impulse bit's period).
        offset_s: the first sample's time, s.
        """
        super().__init__()
        if not period_s > 0.0:
            raise ValueError(f"period_s: must be > 0 (got {period_s!r})")
        if not mass > 0.0:
            raise ValueError(f"mass: must be > 0 (got {mass!r})")
        self._model = model
        self._mass = float(mass)
        self._period = float(period_s)
        self._command = self.DeclareVectorInputPort("thruster_command", 6)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self._index = int(servicer_index)
        self._delivered_index = self.DeclareDiscreteState(BasicVector(np.zeros(6)))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, float(offset_s), self._sample)
        # [delta-V m/s, propellant kg]
        self.DeclareContinuousState(2)
        # A cache, not state: overwritten before every use (as SpatialForceSource's).
        self._force = ExternallyAppliedSpatialForce()
        self._force.body_index = servicer_index
        self._force.p_BoBq_B = np.asarray(center_of_mass, dtype=float).reshape(3)
        self._forces = [self._force]
        held = {self.discrete_state_ticket(self._delivered_index)}
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc=held | {self._poses.ticket()},
        )
        self.DeclareStateOutputPort("applied_wrench", self._delivered_index)
        self.DeclareVectorOutputPort(
            "delta_v", 1, self._calc_delta_v, prerequisites_of_calc={self.xc_ticket()}
        )
        self.DeclareVectorOutputPort(
            "propellant_used", 1, self._calc_propellant, prerequisites_of_calc={self.xc_ticket()}
        )

    def _sample(self, context, discrete_state):
        command = self._command.Eval(context)
        delivered = self._model.delivered_wrench(command, self._period)
        discrete_state.get_mutable_vector(self._delivered_index).SetFromVector(delivered)

    def _delivered(self, context) -> np.ndarray:
        return context.get_discrete_state(self._delivered_index).CopyToVector()

    def DoCalcTimeDerivatives(self, context, derivatives):  # noqa: N802 (Drake's override)
        delivered = self._delivered(context)
        derivatives.get_mutable_vector().SetFromVector(
            [delta_v_rate(delivered, self._mass), self._model.propellant_rate(delivered)]
        )

    def _calc_spatial_forces(self, context, output):
        delivered = self._delivered(context)
        rotation = self._poses.Eval(context)[self._index].rotation().matrix()
        self._force.F_Bq_W = SpatialForce(tau=rotation @ delivered[3:], f=rotation @ delivered[:3])
        output.set_value(self._forces)

    def _calc_delta_v(self, context, output):
        output.SetAtIndex(0, context.get_continuous_state_vector().GetAtIndex(0))

    def _calc_propellant(self, context, output):
        output.SetAtIndex(0, context.get_continuous_state_vector().GetAtIndex(1))
