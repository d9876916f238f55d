"""Sources that move (the paper's §6): the servicer's pose chosen online for authority along the task.

The paper names "time-varying [magnet configurations] as part of the controller".  On a servicer
every source rides on one rigid body, so the configuration has 6 numbers, the servicer's pose
(p_S, R_S): the world positions of the sources mounted at s_i are

    x_i = p_S + R_S s_i.

Every planning period the planner maximises the placement tool's objective
(``eddy_drake.control.placement``: the worst-case authority J over path points and wrench
directions, relative to a reference layout's) over the next stretch of the task: the path points
are the debris's estimate and the reference's upcoming positions, the directions every force
(``placement.cube_directions``) and, when the task needs torque, every torque.  The reference
R_g is the sources' own worst case with the debris at the centre of their mounts
(``nominal_references``), so J = 1 is the authority of a debris held at the cage's centre.  The
candidates are bounded:

    |p_S' - p_S|_inf <= step_m,   |r' - r|_inf <= step_rad                (per update),
    r_min <= |p_S' + R_S' c - p_B| <= r_max                                (the standoff range),

with r the rotation vector of R_S, c the mounts' centroid (the cage's centre) and p_B the debris
estimate; a pose with a source closer than 1.5 r to a path point (the far-field limit of the
models, as the placement tool's clearance) scores -inf.  The search is a compass (pattern) search in the 6 pose coordinates
from two starts, the current pose and the pose translated toward the path's centre (clipped to the
step): each round tries +-h along each coordinate, moves to the best improvement, halves h when
none improves; the best pose seen is returned, and the current pose is kept unless a candidate is
strictly better (no motion for nothing).  J is nonsmooth (a minimum of maxima), hence derivative
free; the optimum is local.  One objective in one place: the score is ``placement.score`` of a
``placement.PlacementProblem``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from eddy_drake.common import rotations
from eddy_drake.common.options import OneSourceModel
from eddy_drake.control import authority, placement
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ, DEFAULT_MAX_DIPOLE


@dataclass(frozen=True)
class PoseBounds:
    """The planner's limits: per update and the standoff range (module docstring)."""

    step_m: float  # largest move per update along each world axis, m
    step_rad: float  # largest turn per update about each axis (rotation-vector components), rad
    min_standoff_m: float  # r_min: the servicer origin's smallest distance from the debris, m
    max_standoff_m: float  # r_max, m

    def __post_init__(self):
        for name in ("step_m", "step_rad", "min_standoff_m", "max_standoff_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: must be a finite number >= 0 (got {value})")
        if self.max_standoff_m < self.min_standoff_m:
            raise ValueError(
                f"max_standoff_m: must be >= min_standoff_m ({self.min_standoff_m}), "
                f"got {self.max_standoff_m}"
            )


@dataclass(frozen=True)
class AuthorityTask:
    """The authority model of the planner: the sphere, the sources and the directions."""

    mounts: np.ndarray  # (n, 3) the sources' positions in the servicer frame, m
    radius: float  # the debris's (equivalent) sphere radius, m
    conductivity: float  # S/m
    max_dipole: float = DEFAULT_MAX_DIPOLE
    frequency_hz: float = DEFAULT_FREQUENCY_HZ
    model: OneSourceModel = "dipole_order"
    torque: bool = False  # the task needs torque too (every +-tau axis is a direction)


def source_positions(position, rotation_vector, mounts) -> np.ndarray:
    """x_i = p_S + R_S s_i (n, 3) of a servicer pose (position, rotation vector)."""
    rotation = rotations.quaternion_to_matrix(
        rotations.quaternion_from_rotation_vector(np.asarray(rotation_vector, dtype=float))
    )
    return np.asarray(position, dtype=float) + np.asarray(mounts, dtype=float) @ rotation.T


#: The models' far-field limit: a source nearer than this many radii to a path point is refused.
CLEARANCE_RADII = 1.5


def problem(task: AuthorityTask, path, reference_positions) -> placement.PlacementProblem:
    """The placement problem over ``path`` (k, 3), relative to the layout ``reference_positions``."""
    return placement.PlacementProblem(
        path=np.asarray(path, dtype=float).reshape(-1, 3),
        force_directions=placement.cube_directions(),
        torque_directions=(
            authority.torque_directions("6dof") if task.torque else np.zeros((0, 6))
        ),
        mount=None,  # the planner's bounds are its own (PoseBounds); the score needs no mount
        count=len(task.mounts),
        default_positions=np.asarray(reference_positions, dtype=float),
        radius=task.radius,
        conductivity=task.conductivity,
        max_dipole=task.max_dipole,
        frequency_hz=task.frequency_hz,
        model=task.model,
    )


def nominal_references(task: AuthorityTask) -> np.ndarray:
    """R_g: the mounted sources' worst case per direction group with the debris at their centre."""
    mounts = np.asarray(task.mounts, dtype=float)
    return problem(task, mounts.mean(axis=0, keepdims=True), mounts).references()


def pose_score(task: AuthorityTask, pose, path, references) -> float:
    """J of a servicer pose (6,) over ``path`` (k, 3) relative to ``references`` (module
    docstring); -inf when a source is within the clearance of a path point."""
    return _pose_score(problem(task, path, task.mounts), task, pose, references)


def _pose_score(placement_problem, task: AuthorityTask, pose, references) -> float:
    """``pose_score`` over the path of ``placement_problem`` (built once per plan: the score
    reads its path and directions, not its default layout, when ``references`` are given)."""
    pose = np.asarray(pose, dtype=float)
    positions = source_positions(pose[:3], pose[3:], task.mounts)
    path = placement_problem.path
    gaps = np.linalg.norm(path[:, None, :] - positions[None, :, :], axis=-1)
    if gaps.min() <= CLEARANCE_RADII * task.radius:
        return -math.inf
    return placement.score(placement_problem, positions, references)


def _within(pose, current, debris, centroid, bounds: PoseBounds) -> np.ndarray:
    """The pose clipped into the step box around ``current`` and the standoff shell at ``debris``.

    The standoff is enforced by moving the position radially from the debris (then re-clipped to
    the step box, so a pose can stay outside the shell only when one step cannot reach it).
    """
    pose = np.asarray(pose, dtype=float).copy()
    pose[:3] = np.clip(pose[:3], current[:3] - bounds.step_m, current[:3] + bounds.step_m)
    pose[3:] = np.clip(pose[3:], current[3:] - bounds.step_rad, current[3:] + bounds.step_rad)
    centre = source_positions(pose[:3], pose[3:], centroid[None, :])[0]
    offset = centre - debris
    distance = float(np.linalg.norm(offset))
    target = min(max(distance, bounds.min_standoff_m), bounds.max_standoff_m)
    if distance != target:
        direction = offset / distance if distance > 0.0 else np.array([1.0, 0.0, 0.0])
        pose[:3] += debris + target * direction - centre
        pose[:3] = np.clip(pose[:3], current[:3] - bounds.step_m, current[:3] + bounds.step_m)
    return pose


def plan_pose(
    task: AuthorityTask,
    current_pose,
    debris_position,
    upcoming,
    bounds: PoseBounds,
    *,
    references=None,
    rounds: int = 4,
) -> tuple[np.ndarray, float]:
    """The next servicer pose (6: position m, rotation vector rad) and its score J (module docstring).

    Args:
        task: the authority model.
        current_pose: (6,) the servicer's pose now, [p_S, rotation vector of R_S].
        debris_position: (3,) the debris's estimate, m.
        upcoming: (k, 3) the reference's positions over the planning horizon, m.
        bounds: the step and standoff limits.
        references: R_g (``nominal_references``; computed when None).
        rounds: compass-search rounds per start (each tries the 12 coordinate moves).

    Returns (pose, J): the current pose and its J unless a candidate beats it.
    """
    current = np.asarray(current_pose, dtype=float).reshape(6)
    debris = np.asarray(debris_position, dtype=float).reshape(3)
    path = np.vstack([debris, np.asarray(upcoming, dtype=float).reshape(-1, 3)])
    mounts = np.asarray(task.mounts, dtype=float)
    centroid = mounts.mean(axis=0)
    references = nominal_references(task) if references is None else references
    placement_problem = problem(task, path, mounts)

    def score(pose):
        return _pose_score(placement_problem, task, pose, references)

    best_pose, best = current, score(current)
    toward = current.copy()
    toward[:3] += path.mean(axis=0) - source_positions(current[:3], current[3:], centroid[None])[0]
    starts = ((current, best), (_within(toward, current, debris, centroid, bounds), None))
    for start, start_value in starts:  # the current pose scored once
        pose, value = start, score(start) if start_value is None else start_value
        steps = np.r_[np.full(3, bounds.step_m), np.full(3, bounds.step_rad)] / 2.0
        for _ in range(int(rounds)):
            trials = []
            for j in np.flatnonzero(steps > 0.0):
                for sign in (1.0, -1.0):
                    trial = pose.copy()
                    trial[j] += sign * steps[j]
                    trial = _within(trial, current, debris, centroid, bounds)
                    trials.append((score(trial), trial))
            top = max(trials, key=lambda item: item[0], default=(-math.inf, pose))
            if top[0] > value:
                value, pose = top
            else:
                steps = steps / 2.0
        if value > best:
            best_pose, best = pose, value
    return best_pose, float(best)
