"""PoseTracker: online smoothing of pose measurements into a state estimate (§5.1).

Input ``measured_pose`` (9, layouts.py); output ``estimated_state`` (13: [pose7, v world, omega
world]).  A periodic discrete update appends the measurement to a window of samples (only when it
is valid and its time stamp is newer than the newest sample, so a held or missed frame is never
added twice) and evaluates ``eddy_drake.sensing.tracking.estimate_state`` at the present time: FITPACK
cubic smoothing splines by default, planar (x, y, yaw) or 6-DOF.  The window (a ``window`` x 9
array, flattened), the estimate and, with ``warm_start``, the last fit's spline knots (each fit
continues from them: ``eddy_drake.sensing.tracking``) live in discrete state, so the estimate is a function
of the state alone; it is held between updates.  Until the first sample arrives the output is
``initial_pose`` at rest.

Run it at the sensor's rate (or faster): it sees only the latest measurement at each update, so a
tracker at 10 Hz behind a 30 Hz camera uses one frame in three.  Or give ``ingest_period_s`` (the
sensor's period): a cheap event then appends every measurement at that rate and the fit runs only
every ``period_s`` (the controller's period), which is where the estimate is used.

Stale measurements: with ``stale_timeout_s``, once the newest valid sample is older than that (or no
sample has arrived by then) the estimate becomes NaN.  The controller turns a NaN state into an
invalid command, and the driver turns that into a zero field: losing the camera stops the magnets
instead of driving on a frozen pose.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common import layouts
from eddy_drake.common.options import TrackerMethod
from eddy_drake.common.validation import as_finite_array, as_positive_array
from eddy_drake.sensing.tracking import (
    TrackerSettings,
    append_in_place,
    empty_knots,
    empty_window,
    estimate_state,
    newest_time,
    state_vector,
)


class PoseTracker(LeafSystem):
    """Sliding-window smoothing-spline pose and velocity estimator.

    Input ports:
        measured_pose (9): [capture time s, valid (1.0 / 0.0), p (3) m, q (4) w x y z]
    Output ports:
        estimated_state (13): [p (3) m, q (4) w x y z, v (3) m/s, omega (3) rad/s], world frame

    Args:
        period_s: update period (the sensor's frame period, see the module docstring).
        window: capacity of the window in samples.
        planar: True for the 3-DOF tank (x, y, yaw; z = 0), False for 6-DOF.
        position_noise_m: measurement noise of a position coordinate (sets the smoothing).
        orientation_noise_rad: measurement noise of an angle (sets the smoothing).
        initial_pose: pose7 output before the first measurement (default: origin, identity).
        method: one of ``eddy_drake.sensing.tracking.METHODS`` ("spline" default).
        window_duration_s: samples older than this before the newest one are not fitted.
        smoothing_margin: FITPACK smoothing s = m + margin sqrt(2 m) (see tracking.py).
        max_extrapolation_s: longest extrapolation from the newest sample to the present.
        ingest_period_s: if given, measurements are appended at this rate and fitted at period_s.
        stale_timeout_s: if given, a NaN estimate once the newest sample is older than this.
        warm_start: each spline fit continues from the previous fit's knots (kept in discrete
            state) instead of searching them from none (``eddy_drake.sensing.tracking``).
        ingest_offset_s, fit_offset_s: phases of the two events (place the ingest just after the
            sensor's sample and the fit just before the controller's tick).
    """

    def __init__(
        self,
        period_s: float = 1.0 / 30.0,
        window: int = 90,
        planar: bool = True,
        position_noise_m: float = 1e-3,
        orientation_noise_rad: float = 0.01,
        initial_pose=None,
        *,
        method: TrackerMethod = "spline",
        window_duration_s: float = 3.0,
        smoothing_margin: float = 1.0,
        max_extrapolation_s: float = 0.2,
        ingest_period_s: float | None = None,
        stale_timeout_s: float | None = None,
        ingest_offset_s: float = 0.0,
        fit_offset_s: float = 0.0,
        warm_start: bool = False,
    ):
        super().__init__()
        period_s = float(as_positive_array("period_s", period_s))
        self._settings = TrackerSettings(
            mode="planar" if planar else "6dof",
            method=method,
            window_duration=window_duration_s,
            capacity=window,
            position_noise_std=position_noise_m,
            angle_noise_std=orientation_noise_rad,
            smoothing_margin=smoothing_margin,
            max_extrapolation=max_extrapolation_s,
            warm_start=bool(warm_start),
        )
        if initial_pose is None:
            initial_pose = np.concatenate([np.zeros(3), layouts.IDENTITY_QUATERNION])
        initial_pose = as_finite_array("initial_pose", initial_pose).reshape(7)
        norm = np.linalg.norm(initial_pose[3:])
        if norm < 1e-9:
            raise ValueError("initial_pose: the quaternion must be nonzero")
        initial_pose = np.concatenate([initial_pose[:3], initial_pose[3:] / norm])
        self._measured_pose = self.DeclareVectorInputPort("measured_pose", layouts.MEASUREMENT_SIZE)
        self._window_index = self.DeclareDiscreteState(
            BasicVector(empty_window(self._settings.capacity).reshape(-1))
        )
        self._state_index = self.DeclareDiscreteState(
            BasicVector(state_vector(initial_pose, np.zeros(6)))
        )
        self._knots_index = None
        if self._settings.warm_start:
            self._knots_index = self.DeclareDiscreteState(
                BasicVector(empty_knots(self._settings.capacity))
            )
        self._stale_timeout = None if stale_timeout_s is None else float(stale_timeout_s)
        if ingest_period_s is not None:
            ingest_period_s = float(as_positive_array("ingest_period_s", ingest_period_s))
            self.DeclarePeriodicDiscreteUpdateEvent(ingest_period_s, ingest_offset_s, self._ingest)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, fit_offset_s, self._update)
        self.DeclareStateOutputPort("estimated_state", self._state_index)

    @property
    def settings(self) -> TrackerSettings:
        return self._settings

    def _appended_window(self, discrete_state, context):
        """The window in ``discrete_state`` (Drake pre-fills it with the present values) as a
        (capacity, 9) view, the present measurement appended in place: no copies of the window
        at every frame."""
        buffer = discrete_state.get_mutable_vector(int(self._window_index)).get_mutable_value()
        window = buffer.reshape(self._settings.capacity, layouts.MEASUREMENT_SIZE)
        append_in_place(window, self._measured_pose.Eval(context))
        return window

    def _ingest(self, context, discrete_state):
        self._appended_window(discrete_state, context)

    def _update(self, context, discrete_state):
        # Appending here too is idempotent (time stamps) and includes a sample that arrives at the
        # same instant as the fit.
        window = self._appended_window(discrete_state, context)
        now = context.get_time()
        if self._stale_timeout is not None and now - newest_time(window) > self._stale_timeout:
            if now > self._stale_timeout or np.isfinite(newest_time(window)):
                discrete_state.set_value(
                    int(self._state_index), np.full(layouts.STATE_SIZE, np.nan)
                )
                return
        knots = None
        if self._knots_index is not None:  # Drake pre-fills it with the last fit's knots
            knots = discrete_state.get_mutable_vector(int(self._knots_index)).get_mutable_value()
        estimate = estimate_state(window, now, self._settings, knots)
        if estimate is not None:
            discrete_state.set_value(int(self._state_index), state_vector(*estimate))
