"""ReferenceTrajectorySource: the desired pose, velocity and acceleration of §3.4 (cubic splines);
TimeScaledReferenceSource: the same path on a clock that slows while the command saturates (§6).

Named so as not to clash with pydrake's TrajectorySource.  Output ``desired_state`` (19, layouts.py);
the spline itself is ``eddy_drake.control.trajectories.PoseTrajectory``.  Both also output
``reference_time`` (2: [tau, s_dot]), the reference's own time and clock rate (t and 1 for the
fixed-speed source), so the logs of both look alike.

The time-scaled source keeps [tau_k, s_dot_k, t_k] in discrete state and, once per control period,
reads the controller's ``command``: when it is valid with the dipole at ``max_dipole`` (saturated)
s_dot decays towards ``min_rate``, otherwise it recovers towards 1
(``eddy_drake.control.trajectories.time_scaling_rate``); between updates tau = tau_k + s_dot_k (t - t_k) and
the output is ``trajectories.time_scaled_state``.  tau never decreases and never exceeds t.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common.layouts import (
    COMMAND_DIPOLE,
    COMMAND_SIZE,
    COMMAND_VALID,
    DESIRED_STATE_SIZE,
    is_valid,
)
from eddy_drake.control import trajectories

#: A command counts as saturated at m >= (1 - this) m_max (as ``metrics.saturation_fraction``).
SATURATION_TOLERANCE = 1e-6
REFERENCE_TIME_SIZE = 2  # [tau, s_dot]


class ReferenceTrajectorySource(LeafSystem):
    """The reference trajectory as a vector source (Drake's TrajectorySource with our layout).

    Output ports:
        desired_state (19): [pose (7: m, quaternion w x y z), velocity (6: m/s, rad/s),
            acceleration (6: m/s^2, rad/s^2)], world frame
        reference_time (2): [tau = t s, s_dot = 1]
    """

    def __init__(self, trajectory):
        """``trajectory`` has ``evaluate(t) -> (19,)`` (an ``eddy_drake.control.trajectories.PoseTrajectory``)."""
        super().__init__()
        self._trajectory = trajectory
        self.DeclareVectorOutputPort(
            "desired_state",
            DESIRED_STATE_SIZE,
            self._calc_desired_state,
            prerequisites_of_calc={self.time_ticket()},
        )
        self.DeclareVectorOutputPort(
            "reference_time",
            REFERENCE_TIME_SIZE,
            lambda context, output: output.SetFromVector([context.get_time(), 1.0]),
            prerequisites_of_calc={self.time_ticket()},
        )

    @property
    def trajectory(self):
        return self._trajectory

    def _calc_desired_state(self, context, output):
        output.SetFromVector(self._trajectory.evaluate(context.get_time()))


class TimeScaledReferenceSource(LeafSystem):
    """The reference on a saturation-aware clock (module docstring).

    Input ports:
        command (6): the controller's [source, m, psi, xi, valid, time] (layouts.py)
    Output ports:
        desired_state (19): as ``ReferenceTrajectorySource``, at tau, velocities x s_dot,
            accelerations x s_dot^2
        reference_time (2): [tau s, s_dot]
    """

    def __init__(
        self,
        trajectory: trajectories.PoseTrajectory,
        options: trajectories.TimeScalingOptions,
        *,
        period_s: float,
        max_dipole: float,
    ):
        """Args:
        trajectory: the nominal path and timing.
        options: the clock's reaction to saturation.
        period_s: update period (the controller's, so every command is seen once).
        max_dipole: the sources' m_max, A m^2 (saturated: m at this bound).
        """
        super().__init__()
        if not period_s > 0.0 or not max_dipole > 0.0:
            raise ValueError(
                f"period_s, max_dipole: must be > 0 (got {period_s!r}, {max_dipole!r})"
            )
        self._trajectory = trajectory
        self._options = options
        self._period = float(period_s)
        self._threshold = (1.0 - SATURATION_TOLERANCE) * float(max_dipole)
        self._command = self.DeclareVectorInputPort("command", COMMAND_SIZE)
        # [tau_k, s_dot_k, t_k]: the clock starts with the trajectory's own start, at full speed.
        self._clock = self.DeclareDiscreteState(BasicVector([0.0, 1.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "desired_state",
            DESIRED_STATE_SIZE,
            self._calc_desired_state,
            prerequisites_of_calc={self.time_ticket(), self.xd_ticket()},
        )
        self.DeclareVectorOutputPort(
            "reference_time",
            REFERENCE_TIME_SIZE,
            self._calc_reference_time,
            prerequisites_of_calc={self.time_ticket(), self.xd_ticket()},
        )

    @property
    def trajectory(self):
        return self._trajectory

    def _tau(self, context) -> tuple[float, float]:
        tau, rate, stamp = context.get_discrete_state(self._clock).get_value()
        return tau + rate * max(context.get_time() - stamp, 0.0), rate

    def _update(self, context, discrete_state):
        tau, rate = self._tau(context)
        command = self._command.Eval(context)
        saturated = bool(
            is_valid(command[COMMAND_VALID]) and command[COMMAND_DIPOLE] >= self._threshold
        )
        rate = trajectories.time_scaling_rate(rate, saturated, self._period, self._options)
        discrete_state.get_mutable_vector(self._clock).SetFromVector(
            [min(tau, context.get_time()), rate, context.get_time()]
        )

    def _calc_desired_state(self, context, output):
        tau, rate = self._tau(context)
        output.SetFromVector(trajectories.time_scaled_state(self._trajectory, tau, rate))

    def _calc_reference_time(self, context, output):
        output.SetFromVector(np.array(self._tau(context)))
