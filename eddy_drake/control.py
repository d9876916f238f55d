"""PD feedback on the reference trajectory (§3.4) feeding the Eq. 17 / Eq. 18 policies.

The PD law acts on pose error: a = a_ref + Kp e + Kd e_dot, with the orientation error the world-frame
rotation vector from the actual to the desired orientation and the desired angular velocity included
(the paper's §1 notes that its conference version wrongly set it to zero).  The wrench policy
(Eq. 17) needs a wrench, so it scales the same law by a nominal mass matrix (for the tank the paper
keeps the raft out of the wrench policy; the nominal mass is a tuning choice).  The inverse-dynamics
policy (Eq. 18) passes the acceleration on with the mass matrix of Eq. 19 plus the raft's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eddy_drake import rotations
from eddy_drake.layouts import (
    ANGULAR_VELOCITY,
    DESIRED_ACCELERATION,
    DESIRED_POSE,
    DESIRED_VELOCITY,
    LINEAR_VELOCITY,
    POSITION,
    QUATERNION,
)

#: Components a planar (3-DOF tank) controller acts on: fx, fy, tau_z.
PLANAR_MASK = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1.0])


@dataclass(frozen=True)
class PdGains:
    position_stiffness: float  # 1/s^2
    position_damping: float  # 1/s
    orientation_stiffness: float  # 1/s^2
    orientation_damping: float  # 1/s


def pose_errors(state, desired_state) -> tuple[np.ndarray, np.ndarray]:
    """(pose error (6), velocity error (6)): [position, rotation vector], [linear, angular]."""
    state = np.asarray(state, dtype=float)
    desired = np.asarray(desired_state, dtype=float)
    desired_pose = desired[DESIRED_POSE]
    desired_velocity = desired[DESIRED_VELOCITY]
    pose_error = np.concatenate(
        [
            desired_pose[0:3] - state[POSITION],
            rotations.orientation_error(desired_pose[3:7], state[QUATERNION]),
        ]
    )
    velocity_error = np.concatenate(
        [
            desired_velocity[0:3] - state[LINEAR_VELOCITY],
            desired_velocity[3:6] - state[ANGULAR_VELOCITY],
        ]
    )
    return pose_error, velocity_error


#: ``orientation_mode`` values of ``pd_acceleration``.
ORIENTATION_MODES = ("track", "detumble")


def pd_acceleration(
    state, desired_state, gains: PdGains, planar: bool, orientation_mode: str = "track"
) -> np.ndarray:
    """Desired spatial acceleration (6) = feedforward + PD; planar zeroes z, roll and pitch.

    ``orientation_mode`` "track" (default) applies the PD law to the whole pose.  "detumble" (§6:
    a position regulator plus a torque that opposes the angular velocity) keeps the linear part and
    replaces the angular part by -orientation_damping * omega: no orientation target, no
    orientation stiffness and no angular feedforward.
    """
    pose_error, velocity_error = pose_errors(state, desired_state)
    stiffness = np.repeat([gains.position_stiffness, gains.orientation_stiffness], 3)
    damping = np.repeat([gains.position_damping, gains.orientation_damping], 3)
    feedforward = np.asarray(desired_state, dtype=float)[DESIRED_ACCELERATION]
    acceleration = feedforward + stiffness * pose_error + damping * velocity_error
    if orientation_mode == "detumble":
        omega = np.asarray(state, dtype=float)[ANGULAR_VELOCITY]
        acceleration[3:6] = -gains.orientation_damping * omega
    elif orientation_mode != "track":
        raise ValueError(
            f"orientation_mode: must be one of {list(ORIENTATION_MODES)} (got {orientation_mode!r})"
        )
    return acceleration * PLANAR_MASK if planar else acceleration


def task_weights(
    policy: str,
    planar: bool,
    force_weight: float,
    torque_weight: float,
    angular_acceleration_weight: float,
) -> np.ndarray:
    """Diagonal of Q for Eq. 17 (wrench) or Eq. 18 (accelerations); planar keeps fx, fy, tau_z."""
    rotational = torque_weight if policy == "wrench" else angular_acceleration_weight
    weights = np.repeat([force_weight, rotational], 3).astype(float)
    return weights * PLANAR_MASK if planar else weights
