"""Reference trajectories of §3.4 and §5.1: cubic splines between waypoints with per-segment times.

§3.4: "we generate a cubic spline between a series of waypoints and hand-tune the time allotted to
each segment"; a PD controller then turns the reference pose, velocity and acceleration into the
requested wrench (Eq. 17) or acceleration (Eq. 18).  ``PoseTrajectory.evaluate`` returns exactly the
``desired_state`` layout of ``eddy_drake.common.layouts`` (19): [p (3), q (4), v (3), world omega (3),
a (3), world alpha (3)].

Interpolation (the choice, and why):

* ``"rest_to_rest"`` (default): every segment is its own clamped cubic, p(t) = p_i + s(u) (p_i+1 -
  p_i) with the cubic time scaling s(u) = 3 u^2 - 2 u^3, u = (t - t_i) / T_i, so the velocity is
  zero at every waypoint.  The square task needs this: it stops at each corner, turns in place and
  then drives along the edge, so two consecutive waypoints share a position.  A single spline
  through all waypoints would not stop there (even with clamped ends it has nonzero velocity at the
  interior waypoints and overshoots around the repeated positions), and the object would drift
  during the "in place" turn.  The acceleration jumps at the waypoints, which a PD loop tolerates.
* ``"spline"``: one ``scipy.interpolate.CubicSpline`` through all positions with
  ``bc_type="clamped"`` (zero velocity at the first and last waypoint only), C2 in between; for
  paths without repeated positions, at the cost of overshoot near sharp corners.

Orientation is always piecewise: on segment i, q(t) = exp(s(u) r_i) q_i with r_i the world-frame
rotation vector of q_i+1 conj(q_i) (the shortest rotation, angle <= pi), i.e. a slerp with the same
cubic time scaling.  The rotation axis is fixed on a segment, so the world angular velocity is
exactly s'(u) r_i / T_i and the angular acceleration s''(u) r_i / T_i^2, consistent with the
quaternion path.  Waypoint quaternions are re-signed to be sign-continuous (q and -q are the same
orientation) so the reference quaternion never jumps sign.

Before the first waypoint and after the last the trajectory holds the end pose at rest.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from eddy_drake.common.layouts import (
    DESIRED_ACCELERATION,
    DESIRED_STATE_SIZE,
    DESIRED_VELOCITY,
    FLAG_THRESHOLD,
    IDENTITY_QUATERNION,
    POSITION,
    QUATERNION,
)
from eddy_drake.common.rotations import (
    quaternion_conjugate,
    quaternion_from_rotation_vector,
    quaternion_from_yaw,
    quaternion_multiply,
    rotation_vector_from_quaternion,
)
from eddy_drake.common.validation import as_finite_array, as_nonnegative_array, as_positive_array

INTERPOLATIONS = ("rest_to_rest", "spline")

# Blocks of the desired_state layout (the pose block shares the state layout's first 7 entries).
_LINEAR_VELOCITY = slice(DESIRED_VELOCITY.start, DESIRED_VELOCITY.start + 3)
_ANGULAR_VELOCITY = slice(DESIRED_VELOCITY.start + 3, DESIRED_VELOCITY.stop)
_LINEAR_ACCELERATION = slice(DESIRED_ACCELERATION.start, DESIRED_ACCELERATION.start + 3)
_ANGULAR_ACCELERATION = slice(DESIRED_ACCELERATION.start + 3, DESIRED_ACCELERATION.stop)

SQUARE_TASK_DURATION = 2400.0
"""Length (s) of the paper's square-trajectory trials (Fig. 11: "the 2400 s trials")."""

BLOCK_U_DURATION = 72.0 * 60.0
"""Length (s) of the block-U trial of Fig. 1 ("position over time (72 min)")."""

# The block U outline in letter units: x and y in [-1, 1], counter-clockwise, starting at the top
# left corner of the left arm's serif.  Arms 0.5 wide, the bowl 0.5 thick, the outward serifs 0.2
# wide and 0.25 tall (the University of Utah's block U has flared caps on both arms).  Twelve
# vertices; the trace closes by returning to the first one.
BLOCK_U_OUTLINE = np.array(
    [
        [-1.0, 1.0],
        [-1.0, 0.75],
        [-0.8, 0.75],
        [-0.8, -1.0],
        [0.8, -1.0],
        [0.8, 0.75],
        [1.0, 0.75],
        [1.0, 1.0],
        [0.3, 1.0],
        [0.3, -0.5],
        [-0.3, -0.5],
        [-0.3, 1.0],
    ]
)


def _cubic_time_scaling(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s(u) = 3u^2 - 2u^3 and its first two u-derivatives: rest-to-rest from 0 to 1."""
    return 3.0 * u**2 - 2.0 * u**3, 6.0 * u * (1.0 - u), 6.0 - 12.0 * u


class PoseTrajectory:
    """A 6-DOF reference through pose waypoints (see the module docstring for the interpolation).

    Args:
        times: (k,) strictly increasing waypoint times, s.  k = 1 gives a constant pose (a setpoint).
        positions: (k, 3) waypoint positions, m.
        quaternions: (k, 4) waypoint orientations [w, x, y, z]; normalised here.
        interpolation: ``"rest_to_rest"`` (default) or ``"spline"`` for the positions.

    Raises:
        ValueError: naming ``times``, ``positions``, ``quaternions`` or ``interpolation`` when a shape
            is wrong, a value is NaN/Inf, the times do not increase, or a quaternion is zero.
    """

    def __init__(self, times, positions, quaternions, interpolation: str = "rest_to_rest"):
        times = as_finite_array("times", times)
        if times.ndim != 1 or times.size == 0:
            raise ValueError(f"times: expected shape (k,) with k >= 1, got {times.shape}")
        if np.any(np.diff(times) <= 0.0):
            raise ValueError(f"times: must be strictly increasing (got {times})")
        count = times.size
        positions = as_finite_array("positions", positions)
        if positions.shape != (count, 3):
            raise ValueError(f"positions: expected shape ({count}, 3), got {positions.shape}")
        quaternions = as_finite_array("quaternions", quaternions)
        if quaternions.shape != (count, 4):
            raise ValueError(f"quaternions: expected shape ({count}, 4), got {quaternions.shape}")
        norms = np.linalg.norm(quaternions, axis=-1, keepdims=True)
        if np.any(norms < 1e-9):
            raise ValueError(
                f"quaternions: a zero quaternion is not an orientation ({quaternions})"
            )
        if interpolation not in INTERPOLATIONS:
            raise ValueError(
                f"interpolation: must be one of {INTERPOLATIONS}, got {interpolation!r}"
            )

        quaternions = quaternions / norms
        # Sign-continuous waypoints: start with w >= 0, then each one on the side of its predecessor,
        # so exp(r_i) q_i lands on q_i+1 itself and the reference never flips sign.
        if quaternions[0, 0] < 0.0:
            quaternions[0] = -quaternions[0]
        for index in range(1, count):
            if np.dot(quaternions[index], quaternions[index - 1]) < 0.0:
                quaternions[index] = -quaternions[index]

        self._times = times
        self._positions = positions
        self._quaternions = quaternions
        self._interpolation = interpolation
        self._durations = np.diff(times)
        self._position_steps = np.diff(positions, axis=0)
        self._rotation_steps = rotation_vector_from_quaternion(
            quaternion_multiply(quaternions[1:], quaternion_conjugate(quaternions[:-1]))
        )
        self._spline = (
            CubicSpline(times, positions, axis=0, bc_type="clamped")
            if interpolation == "spline" and count >= 2
            else None
        )
        # Python lists for the scalar path of evaluate().
        self._time_list = times.tolist()
        self._duration_list = self._durations.tolist()
        self._position_list = positions.tolist()
        self._quaternion_list = quaternions.tolist()
        self._position_step_list = self._position_steps.tolist()
        self._rotation_step_list = self._rotation_steps.tolist()

    @property
    def start_time(self) -> float:
        return float(self._times[0])

    @property
    def end_time(self) -> float:
        return float(self._times[-1])

    @property
    def duration(self) -> float:
        return self.end_time - self.start_time

    @property
    def times(self) -> np.ndarray:
        """Waypoint times (k,) (a copy)."""
        return self._times.copy()

    @property
    def positions(self) -> np.ndarray:
        """Waypoint positions (k, 3) (a copy)."""
        return self._positions.copy()

    @property
    def quaternions(self) -> np.ndarray:
        """Waypoint quaternions (k, 4), unit and sign-continuous (a copy)."""
        return self._quaternions.copy()

    @property
    def interpolation(self) -> str:
        return self._interpolation

    def evaluate(self, t: float) -> np.ndarray:
        """``desired_state`` (19,) at time ``t``: [p, q, v, omega_world, a, alpha_world].

        The same numbers as ``evaluate_many`` (to rounding) in scalar arithmetic: this is called
        by the reference source on every evaluation, where numpy's per-call overhead dominates.
        """
        t = float(t)
        times = self._time_list
        if len(times) == 1 or t < times[0] or t >= times[-1]:
            end = 0 if len(times) == 1 or t < times[0] else -1
            result = np.zeros(DESIRED_STATE_SIZE)
            result[POSITION] = self._positions[end]
            result[QUATERNION] = self._quaternions[end]
            return result
        if self._spline is not None:
            return self.evaluate_many(np.array([t]))[0]
        segment = bisect.bisect_right(times, t) - 1
        duration = self._duration_list[segment]
        u = (t - times[segment]) / duration
        s = u * u * (3.0 - 2.0 * u)
        ds_dt = 6.0 * u * (1.0 - u) / duration
        d2s_dt2 = (6.0 - 12.0 * u) / (duration * duration)
        px, py, pz = self._position_list[segment]
        dx, dy, dz = self._position_step_list[segment]
        rx, ry, rz = self._rotation_step_list[segment]
        w1, x1, y1, z1 = self._quaternion_list[segment]
        # exp(s r) (as quaternion_from_rotation_vector), then times q_i (Hamilton product).
        half_angle = 0.5 * s * math.sqrt(rx * rx + ry * ry + rz * rz)
        w0 = math.cos(half_angle)
        k = s * (math.sin(half_angle) / (2.0 * half_angle) if half_angle > 1e-12 else 0.5)
        x0, y0, z0 = k * rx, k * ry, k * rz
        return np.array(
            [
                px + s * dx,
                py + s * dy,
                pz + s * dz,
                w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
                w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
                w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
                w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1,
                ds_dt * dx,
                ds_dt * dy,
                ds_dt * dz,
                ds_dt * rx,
                ds_dt * ry,
                ds_dt * rz,
                d2s_dt2 * dx,
                d2s_dt2 * dy,
                d2s_dt2 * dz,
                d2s_dt2 * rx,
                d2s_dt2 * ry,
                d2s_dt2 * rz,
            ]
        )

    def evaluate_many(self, times) -> np.ndarray:
        """``desired_state`` rows (N, 19) at the times (N,) (any order)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        result = np.zeros((times.size, DESIRED_STATE_SIZE))
        if self._times.size == 1:
            result[:, POSITION] = self._positions[0]
            result[:, QUATERNION] = self._quaternions[0]
            return result

        last_segment = self._durations.size - 1
        segment = np.clip(np.searchsorted(self._times, times, side="right") - 1, 0, last_segment)
        duration = self._durations[segment]
        moving = (times >= self._times[0]) & (times < self._times[-1])
        # Outside the span, u = 0 on the first segment or 1 on the last: the end poses, at rest.
        u = np.clip((times - self._times[segment]) / duration, 0.0, 1.0)
        s, ds_du, d2s_du2 = _cubic_time_scaling(u)
        ds_dt = np.where(moving, ds_du / duration, 0.0)[:, None]
        d2s_dt2 = np.where(moving, d2s_du2 / duration**2, 0.0)[:, None]

        if self._spline is None:
            step = self._position_steps[segment]
            result[:, POSITION] = self._positions[segment] + s[:, None] * step
            result[:, _LINEAR_VELOCITY] = ds_dt * step
            result[:, _LINEAR_ACCELERATION] = d2s_dt2 * step
        else:
            clipped = np.clip(times, self._times[0], self._times[-1])
            result[:, POSITION] = self._spline(clipped)
            result[:, _LINEAR_VELOCITY] = np.where(moving[:, None], self._spline(clipped, 1), 0.0)
            result[:, _LINEAR_ACCELERATION] = np.where(
                moving[:, None], self._spline(clipped, 2), 0.0
            )

        rotation = self._rotation_steps[segment]
        result[:, QUATERNION] = quaternion_multiply(
            quaternion_from_rotation_vector(s[:, None] * rotation), self._quaternions[segment]
        )
        result[:, _ANGULAR_VELOCITY] = ds_dt * rotation
        result[:, _ANGULAR_ACCELERATION] = d2s_dt2 * rotation
        return result


def trajectory_from_waypoints(
    positions,
    segment_durations,
    quaternions=None,
    *,
    yaws=None,
    start_time: float = 0.0,
    interpolation: str = "rest_to_rest",
) -> PoseTrajectory:
    """A ``PoseTrajectory`` from waypoints and the time allotted to each segment (§3.4).

    Args:
        positions: (k, 3) waypoint positions, m (or (k, 2): planar, z = 0).
        segment_durations: (k - 1,) time per segment, s, each > 0; a scalar applies to every segment.
        quaternions: (k, 4) orientations [w, x, y, z]; give this or ``yaws`` or neither (identity).
        yaws: (k,) headings about world z, rad (planar tasks); exclusive with ``quaternions``.
        start_time: time of the first waypoint, s.
        interpolation: ``"rest_to_rest"`` or ``"spline"`` (module docstring).

    Raises:
        ValueError: naming the field with a bad shape, a NaN, or a nonpositive duration.
    """
    positions = as_finite_array("positions", positions)
    if positions.ndim != 2 or positions.shape[1] not in (2, 3) or positions.shape[0] == 0:
        raise ValueError(f"positions: expected shape (k, 3) or (k, 2), got {positions.shape}")
    if positions.shape[1] == 2:
        positions = np.column_stack([positions, np.zeros(len(positions))])
    count = positions.shape[0]
    durations = as_positive_array("segment_durations", segment_durations)
    if durations.ndim == 0:
        durations = np.full(count - 1, float(durations))
    if durations.shape != (count - 1,):
        raise ValueError(
            f"segment_durations: expected a scalar or shape ({count - 1},), got {durations.shape}"
        )
    start_time = float(as_finite_array("start_time", start_time))
    if quaternions is not None and yaws is not None:
        raise ValueError("quaternions, yaws: give at most one of them")
    if yaws is not None:
        yaws = as_finite_array("yaws", yaws)
        if yaws.shape != (count,):
            raise ValueError(f"yaws: expected shape ({count},), got {yaws.shape}")
        quaternions = quaternion_from_yaw(yaws)
    elif quaternions is None:
        quaternions = np.tile(IDENTITY_QUATERNION, (count, 1))
    times = start_time + np.concatenate([[0.0], np.cumsum(durations)])
    return PoseTrajectory(times, positions, quaternions, interpolation)


def square_task(
    center: Sequence[float] = (0.0, 0.0),
    half_size: float = 0.05,
    edge_time: float = 450.0,
    turn_time: float = 60.0,
    approach_time: float = 360.0,
    z: float = 0.0,
    start_yaw: float = 0.0,
    start_time: float = 0.0,
) -> PoseTrajectory:
    """The square-drawing task of §5.1 (from Pham et al. 2021), planar (rotation about z only).

    Start at the centre of the axis-aligned square with heading ``start_yaw``; move out to the
    lower-left corner (holding that heading); then draw the square counter-clockwise (east, north,
    west, south edges).  At each corner the object turns in place (``turn_time``) to point along the
    next edge, i.e. toward the next corner, and holds that heading while it drives the edge
    (``edge_time``).  It ends, at rest, back at the lower-left corner heading south.  Every segment is
    rest-to-rest, so the object stops at each corner.

    The headings are 0, pi/2, pi, 3 pi/2 (unwrapped): each corner is a +90 degree (counter-clockwise)
    turn; the first one, from ``start_yaw`` to 0, is a pause when ``start_yaw`` = 0.

    Defaults total ``SQUARE_TASK_DURATION`` = 2400 s, the paper's trial length: 360 s approach +
    4 x 60 s turns + 4 x 450 s edges.  The 0.1 m edges then peak at 3.3e-4 m/s (1.5 x length / time)
    and 3.0e-6 m/s^2, the turns at 0.039 rad/s and 2.6e-3 rad/s^2: for the 0.45 kg raft with its
    6.7e-4 kg m^2 yaw inertia that asks ~1.4e-6 N and ~1.8e-6 N m plus drag (Eq. 24), well inside the
    tank rig's ~1.9e-4 N / 1.2e-5 N m at the centre (docs: Choices); the paper does not give its timing.

    Raises:
        ValueError: naming a nonpositive size or time, or a center that is not (x, y).
    """
    center = as_finite_array("center", center)
    if center.shape != (2,):
        raise ValueError(f"center: expected (x, y), got shape {center.shape}")
    half_size = float(as_positive_array("half_size", half_size))
    for name, value in (
        ("edge_time", edge_time),
        ("turn_time", turn_time),
        ("approach_time", approach_time),
    ):
        as_positive_array(name, value)
    z = float(as_finite_array("z", z))
    start_yaw = float(as_finite_array("start_yaw", start_yaw))

    corners = center + half_size * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    headings = np.array([0.0, 0.5, 1.0, 1.5]) * np.pi  # heading of the edge leaving each corner
    planar = [center, corners[0]]
    yaws = [start_yaw, start_yaw]
    durations = [approach_time]
    for edge in range(4):
        # Turn in place at the corner, then drive to the next corner with that heading.
        planar += [corners[edge], corners[(edge + 1) % 4]]
        yaws += [headings[edge], headings[edge]]
        durations += [turn_time, edge_time]
    positions = np.column_stack([np.array(planar), np.full(len(planar), z)])
    return trajectory_from_waypoints(
        positions, np.array(durations, dtype=float), yaws=np.array(yaws), start_time=start_time
    )


def block_u_task(
    center: Sequence[float] = (0.0, 0.0),
    scale: float = 0.05,
    segment_time: float | None = None,
    *,
    yaw: float = 0.0,
    z: float = 0.0,
    time_by_length: bool = True,
    start_time: float = 0.0,
) -> PoseTrajectory:
    """The University of Utah "block U" of Figs. 1 and 20, traced at a fixed orientation.

    The outline is ``BLOCK_U_OUTLINE`` (12 vertices, letter units in [-1, 1]^2) scaled by ``scale``
    (the letter's half-width, m) about ``center``; the object starts at ``center`` (in the gap
    between the arms), moves to the top-left serif corner, traces the outline counter-clockwise and
    closes at that corner: 13 rest-to-rest segments, 14 waypoints, heading ``yaw`` throughout.

    Args:
        center: (x, y) of the letter's centre, m.
        scale: half-width and half-height of the letter, m.
        segment_time: mean time per segment, s; None gives ``BLOCK_U_DURATION`` (72 min, Fig. 1) in
            all.
        yaw: the fixed heading, rad.
        z: height of the plane, m.
        time_by_length: share the total time in proportion to segment length (the same peak speed
            on every segment, default) instead of ``segment_time`` for each segment.
        start_time: time of the first waypoint, s.
    """
    center = as_finite_array("center", center)
    if center.shape != (2,):
        raise ValueError(f"center: expected (x, y), got shape {center.shape}")
    scale = float(as_positive_array("scale", scale))
    yaw = float(as_finite_array("yaw", yaw))
    z = float(as_finite_array("z", z))
    planar = center + scale * np.vstack([[0.0, 0.0], BLOCK_U_OUTLINE, BLOCK_U_OUTLINE[:1]])
    segment_count = len(planar) - 1
    if segment_time is None:
        segment_time = BLOCK_U_DURATION / segment_count
    segment_time = float(as_positive_array("segment_time", segment_time))
    if time_by_length:
        lengths = np.linalg.norm(np.diff(planar, axis=0), axis=1)
        durations = segment_time * segment_count * lengths / lengths.sum()
    else:
        durations = np.full(segment_count, segment_time)
    positions = np.column_stack([planar, np.full(len(planar), z)])
    return trajectory_from_waypoints(
        positions, durations, yaws=np.full(len(planar), yaw), start_time=start_time
    )


def regulation_task(
    initial_pose7,
    final_pose7=None,
    duration: float = 60.0,
    start_time: float = 0.0,
) -> PoseTrajectory:
    """A rest-to-rest 6-DOF move from ``initial_pose7`` to ``final_pose7`` (§5.2, §5.6).

    Poses are [x, y, z, qw, qx, qy, qz]; ``final_pose7`` defaults to the workspace frame (identity at
    the origin).  The path is a straight line with the cubic time scaling and the shortest rotation
    with the same scaling.  ``duration`` = 0 gives a pure setpoint: the final pose from the start
    (a step, as when a PD loop is simply told to go to the origin).
    """
    initial = as_finite_array("initial_pose7", initial_pose7)
    if initial.shape != (7,):
        raise ValueError(f"initial_pose7: expected [x, y, z, qw, qx, qy, qz], got {initial.shape}")
    if final_pose7 is None:
        final = np.concatenate([np.zeros(3), IDENTITY_QUATERNION])
    else:
        final = as_finite_array("final_pose7", final_pose7)
        if final.shape != (7,):
            raise ValueError(f"final_pose7: expected [x, y, z, qw, qx, qy, qz], got {final.shape}")
    duration = float(as_nonnegative_array("duration", duration))
    start_time = float(as_finite_array("start_time", start_time))
    for name, pose in (("initial_pose7", initial), ("final_pose7", final)):
        if np.linalg.norm(pose[3:7]) < 1e-9:
            raise ValueError(f"{name}: the quaternion (entries 3:7) is zero")
    if duration == 0.0:
        return PoseTrajectory([start_time], final[None, :3], final[None, 3:7])
    return PoseTrajectory(
        [start_time, start_time + duration],
        np.vstack([initial[:3], final[:3]]),
        np.vstack([initial[3:7], final[3:7]]),
    )


# ---------------------------------------------------------------------------------------------
# Saturation-aware time scaling (§6: "the reference slows while the commanded wrench saturates").
# ---------------------------------------------------------------------------------------------


class TimeScalingOptions:
    """How the reference's clock rate s_dot reacts to saturation (``time_scaling_rate``).

    The reference is the nominal trajectory evaluated at its own time tau, with d tau / dt = s_dot
    in [min_rate, 1]: the same geometric path, never ahead of the nominal timing (tau <= t).

    Args:
        min_rate: floor on s_dot (> 0 guarantees progress when the saturation never clears).
        slow_down_s: time constant of s_dot towards ``min_rate`` while the command saturates, s.
        speed_up_s: time constant of s_dot back towards 1 while it does not, s.

    Raises:
        ValueError: naming the field when min_rate is outside [0, 1) or a time constant <= 0.
    """

    def __init__(self, min_rate: float = 0.1, slow_down_s: float = 10.0, speed_up_s: float = 30.0):
        min_rate = float(as_finite_array("min_rate", min_rate))
        if not 0.0 <= min_rate < 1.0:
            raise ValueError(f"min_rate: must be in [0, 1) (got {min_rate!r})")
        self.min_rate = min_rate
        self.slow_down_s = float(as_positive_array("slow_down_s", slow_down_s))
        self.speed_up_s = float(as_positive_array("speed_up_s", speed_up_s))

    def __repr__(self) -> str:
        return (
            f"TimeScalingOptions(min_rate={self.min_rate}, slow_down_s={self.slow_down_s}, "
            f"speed_up_s={self.speed_up_s})"
        )


def time_scaling_rate(
    rate: float, saturated: bool, period_s: float, options: TimeScalingOptions
) -> float:
    """The clock rate s_dot after one period: a first-order approach to ``min_rate`` while the
    command saturates and to 1 while it does not (exact discretisation, so any period is stable);
    always within [min_rate, 1]."""
    target, time_constant = (
        (options.min_rate, options.slow_down_s) if saturated else (1.0, options.speed_up_s)
    )
    blend = -math.expm1(-float(period_s) / time_constant)
    rate = float(rate) + blend * (target - float(rate))
    return min(max(rate, options.min_rate), 1.0)


def time_scaled_state(trajectory: PoseTrajectory, tau: float, rate: float) -> np.ndarray:
    """``desired_state`` (19,) of ``trajectory`` at its own time ``tau`` advancing at ``rate``.

    Pose: the nominal pose at tau (the same path).  With tau = tau_k + rate (t - t_k) on a period,
    d/dt = rate d/dtau, so the velocities scale by rate and the accelerations by rate^2 (rate is
    held over the period, so no d rate / dt term).
    """
    desired = trajectory.evaluate(tau)
    desired[DESIRED_VELOCITY] *= rate
    desired[DESIRED_ACCELERATION] *= rate * rate
    return desired


# ---------------------------------------------------------------------------------------------
# Persistent excitation (§6): a small dither on the reference while the information is poor.
# ---------------------------------------------------------------------------------------------


def with_dither(
    desired_state,
    elapsed: float,
    *,
    amplitude_m: float,
    angle_rad: float,
    period_s: float,
    planar: bool,
) -> np.ndarray:
    """``desired_state`` (19,) plus the dither ``elapsed`` seconds into it (consistent derivatives).

    Position: a circle through the reference point, A (sin wt, 1 - cos wt, 0) with w = 2 pi / period
    (in 6-DOF also z = A/2 sin 2wt); orientation: a yaw theta = angle sin wt applied in the world
    frame, q' = q_z(theta) q, so omega' = theta_dot z + R_z omega and
    alpha' = theta_ddot z + R_z alpha + theta_dot z x (R_z omega).  Zero offset (not zero velocity)
    at every whole turn.
    """
    desired = np.array(desired_state, dtype=float)
    w = 2.0 * math.pi / float(period_s)
    sine, cosine = math.sin(w * elapsed), math.cos(w * elapsed)
    a = float(amplitude_m)
    desired[POSITION] += a * np.array([sine, 1.0 - cosine, 0.0])
    desired[_LINEAR_VELOCITY] += a * w * np.array([cosine, sine, 0.0])
    desired[_LINEAR_ACCELERATION] += a * w * w * np.array([-sine, cosine, 0.0])
    if not planar:
        desired[2] += 0.5 * a * math.sin(2.0 * w * elapsed)
        desired[_LINEAR_VELOCITY.start + 2] += a * w * math.cos(2.0 * w * elapsed)
        desired[_LINEAR_ACCELERATION.start + 2] -= 2.0 * a * w * w * math.sin(2.0 * w * elapsed)
    theta = float(angle_rad) * sine
    theta_dot = float(angle_rad) * w * cosine
    theta_ddot = -float(angle_rad) * w * w * sine
    turn = quaternion_from_yaw(theta)
    desired[QUATERNION] = quaternion_multiply(turn, desired[QUATERNION])
    z_axis = np.array([0.0, 0.0, 1.0])
    omega = _rotate_about_z(desired[_ANGULAR_VELOCITY], theta)
    desired[_ANGULAR_ACCELERATION] = (
        theta_ddot * z_axis
        + _rotate_about_z(desired[_ANGULAR_ACCELERATION], theta)
        + theta_dot * np.cross(z_axis, omega)
    )
    desired[_ANGULAR_VELOCITY] = theta_dot * z_axis + omega
    return desired


def _rotate_about_z(vector, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    x, y, z = vector
    return np.array([c * x - s * y, s * x + c * y, z])


def excitation_switch(
    state, time: float, smallest: float, *, threshold: float, recover_factor: float, period_s: float
) -> np.ndarray:
    """The dither's on/off state [active, start, stop] after a look at the information at ``time``.

    Off -> on when ``smallest`` (the information's smallest relative eigenvalue) < threshold:
    start = time, stop = inf.  On: once smallest > recover_factor x threshold, stop is set to the end
    of the current turn (start + k period), so the reference is back on its path when the dither
    ends; a relapse below the threshold before then cancels the stop; at time >= stop, off.  A NaN
    (no usable batch yet, or no estimator) counts as no information: below any threshold.
    """
    active, start, stop = (float(v) for v in state)
    if active > FLAG_THRESHOLD and time >= stop:
        return np.array([0.0, start, math.inf])
    if math.isnan(smallest):
        smallest = -math.inf
    if active < FLAG_THRESHOLD:
        if smallest < threshold:
            return np.array([1.0, float(time), math.inf])
        return np.array([0.0, start, math.inf])
    if math.isinf(stop) and smallest > recover_factor * threshold:
        turns = math.ceil((time - start) / period_s - 1e-9)
        return np.array([1.0, start, start + max(turns, 1) * period_s])
    if math.isfinite(stop) and smallest < threshold:
        return np.array([1.0, start, math.inf])
    return np.array([active, start, stop])
