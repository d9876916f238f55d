"""StationKeeping: the servicer's pose held by its thrusters (``eddy_drake.control.station_keeping``).

Sample and hold, as the object's controller: every ``period_s`` a periodic discrete update reads the
servicer's state and the debris's estimate and stores the body-frame wrench command; no
feedthrough.  The servicer's state is its own navigation, taken as exact here (the station's
``servicer_state``); the debris's is the control stack's tracker estimate, as the object's
controller sees it.  In ``relative`` mode a debris estimate that is not finite holds the servicer
inertially instead (the safe choice: it does not chase a bad estimate).  In ``planned`` mode the
target pose and velocity come from ``servicer_target`` (``ServicerPlanner``: the sources moved for
authority); a target that is not finite holds the servicer still where it is (zero velocity, its
current attitude).  A servicer state that is not finite (or whose quaternion is zero) commands
zero thrust: the law has nothing to act on, and a NaN must not reach the thrusters.

Allocation (``allocation``, ``eddy_drake.control.station_keeping.allocated_thrust``): with
``predicted_reaction`` connected (``ReactionPredictor``) the thrust is the PD's wrench less the
reaction's share (``cancel`` or ``assist``); ``none`` or unconnected: the PD's wrench.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common import layouts
from eddy_drake.common.layouts import STATE_SIZE
from eddy_drake.common.options import StationKeepingAllocation, StationKeepingMode, choices
from eddy_drake.control.station_keeping import (
    StationKeepingGains,
    allocated_thrust,
    station_keeping_wrench,
)
from eddy_drake.systems.servicer_planner import (
    TARGET_POSITION,
    TARGET_QUATERNION,
    TARGET_SIZE,
    TARGET_VELOCITY,
)


class StationKeeping(LeafSystem):
    """The servicer's station-keeping PD law.

    Input ports:
        servicer_state (13): the servicer's [p, q, v, omega], world frame.
        debris_state (13): the debris's estimated state, world frame (used in ``relative`` mode).
        servicer_target (10): [p* (3), q* (4), v* (3)], world frame (used in ``planned`` mode).
        predicted_reaction (6, optional): the field's reaction about the centre of mass, body frame.
    Output ports:
        thruster_command (6): [f (3) N, tau (3) N m], servicer body frame.
    """

    def __init__(
        self,
        mode: StationKeepingMode,
        gains: StationKeepingGains,
        *,
        mass: float,
        inertia_body,
        period_s: float,
        standoff,
        home_position=(0.0, 0.0, 0.0),
        home_quaternion=(1.0, 0.0, 0.0, 0.0),
        allocation: StationKeepingAllocation = "none",
    ):
        """Args:
        mode: ``relative`` (hold the standoff from the debris) or ``inertial`` (hold home).
        gains: the PD gains (accelerations per unit error).
        mass, inertia_body: the servicer's mass (kg) and inertia about its centre of mass
            (3, 3), body axes, kg m^2.
        period_s: the command period, s (the thrusters').
        standoff: (3,) the servicer's offset from the debris to hold in ``relative`` mode, m.
        home_position, home_quaternion: the pose held in ``inertial`` mode (and its attitude in
            both modes).
        allocation: the thrust's share against the predicted reaction (module docstring).
        """
        super().__init__()
        if mode not in choices(StationKeepingMode):
            raise ValueError(f"mode: must be one of {choices(StationKeepingMode)} (got {mode!r})")
        self._mode = mode
        if allocation not in choices(StationKeepingAllocation):
            raise ValueError(
                f"allocation: must be one of {choices(StationKeepingAllocation)} (got {allocation!r})"
            )
        self._allocation = allocation
        self._gains = gains
        self._mass = float(mass)
        self._inertia = np.asarray(inertia_body, dtype=float).reshape(3, 3)
        self._standoff = np.asarray(standoff, dtype=float).reshape(3)
        self._home = np.asarray(home_position, dtype=float).reshape(3)
        self._home_quaternion = np.asarray(home_quaternion, dtype=float).reshape(4)
        self._servicer = self.DeclareVectorInputPort("servicer_state", STATE_SIZE)
        self._debris = self.DeclareVectorInputPort("debris_state", STATE_SIZE)
        self._planned = self.DeclareVectorInputPort("servicer_target", TARGET_SIZE)
        self._reaction = self.DeclareVectorInputPort("predicted_reaction", 6)
        command = self.DeclareDiscreteState(BasicVector(np.zeros(6)))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period_s), 0.0, self._update)
        self.DeclareStateOutputPort("thruster_command", command)

    def _target(self, context, state):
        """(p*, v*, q*) of the mode (module docstring)."""
        if self._mode == "planned":
            target = self._planned.Eval(context)
            norm = np.linalg.norm(target[TARGET_QUATERNION])
            if np.all(np.isfinite(target)) and norm > 0.0:
                return (
                    target[TARGET_POSITION],
                    target[TARGET_VELOCITY],
                    target[TARGET_QUATERNION] / norm,
                )
            return state[layouts.POSITION], np.zeros(3), state[layouts.QUATERNION]
        if self._mode == "relative":
            debris = self._debris.Eval(context)
            if np.all(np.isfinite(debris)):
                return (
                    debris[layouts.POSITION] + self._standoff,
                    debris[layouts.LINEAR_VELOCITY],
                    self._home_quaternion,
                )
        return self._home, np.zeros(3), self._home_quaternion

    def _update(self, context, discrete_state):
        state = self._servicer.Eval(context)
        if not (np.all(np.isfinite(state)) and np.linalg.norm(state[layouts.QUATERNION]) > 0.0):
            discrete_state.get_mutable_vector(0).SetFromVector(np.zeros(6))
            return
        target_position, target_velocity, target_quaternion = self._target(context, state)
        wrench = station_keeping_wrench(
            state[layouts.POSITION],
            state[layouts.QUATERNION],
            state[layouts.LINEAR_VELOCITY],
            state[layouts.ANGULAR_VELOCITY],
            target_position,
            target_velocity,
            target_quaternion,
            self._gains,
            self._mass,
            self._inertia,
        )
        if self._allocation != "none" and self._reaction.HasValue(context):
            wrench = allocated_thrust(wrench, self._reaction.Eval(context), self._allocation)
        discrete_state.get_mutable_vector(0).SetFromVector(wrench)
