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

from eddy_drake.common import rotations
from eddy_drake.common.layouts import (
    ANGULAR_VELOCITY,
    DESIRED_ACCELERATION,
    DESIRED_POSE,
    DESIRED_VELOCITY,
    LINEAR_VELOCITY,
    POSITION,
    QUATERNION,
)
from eddy_drake.common.options import OrientationMode, Policy, choices

#: Components a planar (3-DOF tank) controller acts on: fx, fy, tau_z.
PLANAR_MASK = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1.0])
_PLANAR_MASK_FLOATS = PLANAR_MASK.tolist()


@dataclass(frozen=True)
class PdGains:
    position_stiffness: float  # 1/s^2
    position_damping: float  # 1/s
    orientation_stiffness: float  # 1/s^2
    orientation_damping: float  # 1/s


def _floats(vector) -> list[float]:
    return np.asarray(vector, dtype=float).tolist()


def _pose_errors_floats(state: list, desired: list) -> tuple[list, list]:
    # Plain floats: one state per control period, where numpy's per-call overhead on 3- and
    # 6-vectors was most of the cost.
    pose = desired[DESIRED_POSE]
    velocity = desired[DESIRED_VELOCITY]
    position = state[POSITION]
    pose_error = [pose[0] - position[0], pose[1] - position[1], pose[2] - position[2]]
    pose_error.extend(rotations.orientation_error_floats(pose[3:7], state[QUATERNION]))
    actual = state[LINEAR_VELOCITY] + state[ANGULAR_VELOCITY]
    velocity_error = [
        desired_v - actual_v for desired_v, actual_v in zip(velocity, actual, strict=True)
    ]
    return pose_error, velocity_error


#: ``orientation_mode`` values of ``pd_acceleration``.
ORIENTATION_MODES = choices(OrientationMode)


def pd_acceleration(
    state, desired_state, gains: PdGains, planar: bool, orientation_mode: OrientationMode = "track"
) -> np.ndarray:
    """Desired spatial acceleration (6) = feedforward + PD; planar zeroes z, roll and pitch.

    ``orientation_mode`` "track" (default) applies the PD law to the whole pose.  "detumble" (§6:
    a position regulator plus a torque that opposes the angular velocity) keeps the linear part and
    replaces the angular part by -orientation_damping * omega: no orientation target, no
    orientation stiffness and no angular feedforward.
    """
    return np.array(
        pd_acceleration_floats(
            _floats(state), _floats(desired_state), gains, planar, orientation_mode
        )
    )


def pd_acceleration_floats(
    state: list,
    desired_state: list,
    gains: PdGains,
    planar: bool,
    orientation_mode: OrientationMode = "track",
) -> list[float]:
    """``pd_acceleration`` on lists of floats (13 and 19), returning a list (6): the controller's
    form (it has its inputs as floats already)."""
    pose_error, velocity_error = _pose_errors_floats(state, desired_state)
    feedforward = desired_state[DESIRED_ACCELERATION]
    kp, kd = gains.position_stiffness, gains.position_damping
    acceleration = [feedforward[i] + kp * pose_error[i] + kd * velocity_error[i] for i in range(3)]
    if orientation_mode == "track":
        kp, kd = gains.orientation_stiffness, gains.orientation_damping
        acceleration.extend(
            feedforward[i] + kp * pose_error[i] + kd * velocity_error[i] for i in range(3, 6)
        )
    elif orientation_mode == "detumble":
        damping = -gains.orientation_damping
        acceleration.extend(damping * omega for omega in state[ANGULAR_VELOCITY])
    else:
        raise ValueError(
            f"orientation_mode: must be one of {list(ORIENTATION_MODES)} (got {orientation_mode!r})"
        )
    if planar:  # a * 0.0 keeps the sign of zero, as the mask's product did
        return [a * mask for a, mask in zip(acceleration, _PLANAR_MASK_FLOATS, strict=True)]
    return acceleration


def task_weights(
    policy: Policy,
    planar: bool,
    force_weight: float,
    torque_weight: float,
    angular_acceleration_weight: float,
) -> np.ndarray:
    """Diagonal of Q for Eq. 17 (wrench) or Eq. 18 (accelerations); planar keeps fx, fy, tau_z."""
    rotational = torque_weight if policy == "wrench" else angular_acceleration_weight
    weights = np.repeat([force_weight, rotational], 3).astype(float)
    return weights * PLANAR_MASK if planar else weights
