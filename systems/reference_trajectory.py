"""ReferenceTrajectorySource: the desired pose, velocity and acceleration of §3.4 (cubic splines).

Named so as not to clash with pydrake's TrajectorySource.  Output ``desired_state`` (19, layouts.py)
depends on time only; the spline itself is ``eddy_drake.trajectories.PoseTrajectory``.
"""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem

from eddy_drake.layouts import DESIRED_STATE_SIZE


class ReferenceTrajectorySource(LeafSystem):
    """The reference trajectory as a vector source (Drake's TrajectorySource with our layout).

    Output ports:
        desired_state (19): [pose (7: m, quaternion w x y z), velocity (6: m/s, rad/s),
            acceleration (6: m/s^2, rad/s^2)], world frame
    """

    def __init__(self, trajectory):
        """``trajectory`` has ``evaluate(t) -> (19,)`` (an ``eddy_drake.trajectories.PoseTrajectory``)."""
        super().__init__()
        self._trajectory = trajectory
        self.DeclareVectorOutputPort(
            "desired_state",
            DESIRED_STATE_SIZE,
            self._calc_desired_state,
            prerequisites_of_calc={self.time_ticket()},
        )

    @property
    def trajectory(self):
        return self._trajectory

    def _calc_desired_state(self, context, output):
        output.SetFromVector(self._trajectory.evaluate(context.get_time()))
