"""ServicerPlanner: the servicer's pose as a control input, chosen online for authority (§6).

A slow sample-and-hold LeafSystem: every ``period_s`` it runs
``eddy_drake.control.online_placement.plan_pose`` over the next stretch of the reference (the
debris's estimate and the reference's positions over ``horizon_s``, at the reference's own time)
and stores the next servicer pose target, one bounded step from the previous target, for the
station keeping (``StationKeeping`` in ``planned`` mode).  The target's velocity is the step over
the period, a feed-forward so the station keeping does not lag a moving target.

Fail safe: a debris estimate or reference time that is not finite holds the previous target with
zero velocity (the servicer stays where it was told to be, and brakes to it) and logs a NaN
score (no plan was made).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common import layouts, rotations
from eddy_drake.common.layouts import STATE_SIZE
from eddy_drake.control import online_placement
from eddy_drake.control.trajectories import PoseTrajectory

#: The target's layout: [p* (3) m, q* (4) w x y z, v* (3) m/s], world frame.
TARGET_SIZE = 10
TARGET_POSITION, TARGET_QUATERNION, TARGET_VELOCITY = slice(0, 3), slice(3, 7), slice(7, 10)


class ServicerPlanner(LeafSystem):
    """The online placement of the servicer's pose.

    Input ports:
        debris_state (13): the debris's estimated state, world frame.
        reference_time (2): [tau s, s_dot], the reference's own time (``ReferenceTrajectorySource``).
    Output ports:
        servicer_target (10): [p* (3) m, q* (4), v* (3) m/s], world frame.
        planner_score (1): J of the target (``online_placement``; NaN before the first plan and
            while a non-finite input holds the target).
    """

    def __init__(
        self,
        trajectory: PoseTrajectory,
        task: online_placement.AuthorityTask,
        bounds: online_placement.PoseBounds,
        *,
        period_s: float,
        horizon_s: float,
        horizon_points: int,
        initial_pose,
    ):
        """Args:
        trajectory: the task's reference.
        task, bounds: the authority model and the pose limits (``online_placement``).
        period_s: the planning period, s.
        horizon_s, horizon_points: the stretch of the reference planned over, s, and its samples.
        initial_pose: (7,) the servicer's pose at t = 0 [p, q] (the first target).
        """
        super().__init__()
        if not (period_s > 0.0 and horizon_s >= 0.0 and int(horizon_points) >= 1):
            raise ValueError(
                f"period_s > 0, horizon_s >= 0, horizon_points >= 1 (got {period_s}, "
                f"{horizon_s}, {horizon_points})"
            )
        self._trajectory = trajectory
        self._task = task
        self._bounds = bounds
        self._period = float(period_s)
        self._offsets = np.linspace(horizon_s / horizon_points, horizon_s, int(horizon_points))
        self._references = online_placement.nominal_references(task)
        start = np.asarray(initial_pose, dtype=float).reshape(7)
        self._debris = self.DeclareVectorInputPort("debris_state", STATE_SIZE)
        self._time = self.DeclareVectorInputPort("reference_time", 2)
        initial = np.r_[start[:3], start[3:7] / np.linalg.norm(start[3:7]), np.zeros(3)]
        self._target_index = self.DeclareDiscreteState(BasicVector(initial))
        self._score_index = self.DeclareDiscreteState(BasicVector([np.nan]))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareStateOutputPort("servicer_target", self._target_index)
        self.DeclareStateOutputPort("planner_score", self._score_index)

    def _update(self, context, discrete_state):
        previous = context.get_discrete_state(self._target_index).CopyToVector()
        debris = self._debris.Eval(context)
        tau = float(self._time.Eval(context)[0])
        held = previous.copy()
        held[TARGET_VELOCITY] = 0.0
        if not (np.all(np.isfinite(debris)) and np.isfinite(tau)):
            discrete_state.set_value(self._target_index, held)
            discrete_state.set_value(self._score_index, np.array([np.nan]))
            return
        upcoming = self._trajectory.evaluate_many(tau + self._offsets)[:, layouts.POSITION]
        current = np.r_[
            previous[TARGET_POSITION],
            rotations.rotation_vector_from_quaternion(previous[TARGET_QUATERNION]),
        ]
        pose, score = online_placement.plan_pose(
            self._task,
            current,
            debris[layouts.POSITION],
            upcoming,
            self._bounds,
            references=self._references,
        )
        target = np.r_[
            pose[:3],
            rotations.quaternion_from_rotation_vector(pose[3:]),
            (pose[:3] - current[:3]) / self._period,
        ]
        discrete_state.set_value(self._target_index, target)
        discrete_state.set_value(self._score_index, np.array([score]))
