"""Station keeping of the servicer: a PD law on its pose, as a body-frame wrench for its thrusters.

The paper's §6 leaves the reaction on the field sources to "some combination of station keeping
using the magnetic field sources ... and additional use of consumable gas thrusters".  Here the
thrusters do it.  With the servicer's origin at p, velocity v, attitude q, angular velocity omega
(world frame) and a target (p*, v*, q*, omega* = 0), the commanded accelerations are

    a     = K_p (p* - p) + K_d (v* - v),
    alpha = K_q e(q*, q) - K_w omega,      e = the rotation vector of q* conj(q),

the same PD form as the object's controller (``eddy_drake.control.feedback``), and the wrench
that gives them, in the servicer's body frame for the thrusters (R = world_R_servicer, I_B the
inertia about the centre of mass):

    f_B   = m R^T a,
    tau_B = I_B R^T alpha + (R^T omega) x I_B (R^T omega)    (the gyroscopic term cancelled).

Targets (``StationKeepingMode``): ``inertial`` holds the initial pose (p* = p_0, v* = 0);
``relative`` holds the standoff s = p_0 - p_debris(0) from the debris, p* = p_debris + s and
v* = v_debris (the debris's estimate), with the attitude held inertially (a tumbling debris must
not drag the servicer's attitude along); ``planned`` follows the online placement's target
(p*, v*, q*: ``eddy_drake.control.online_placement``, sources that move).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eddy_drake.common import rotations


@dataclass(frozen=True)
class StationKeepingGains:
    position_stiffness: float  # K_p, 1/s^2
    position_damping: float  # K_d, 1/s
    orientation_stiffness: float  # K_q, 1/s^2
    orientation_damping: float  # K_w, 1/s


def station_keeping_wrench(
    position,
    quaternion,
    velocity,
    angular_velocity,
    target_position,
    target_velocity,
    target_quaternion,
    gains: StationKeepingGains,
    mass: float,
    inertia_body,
) -> np.ndarray:
    """The body-frame [f (3) N, tau (3) N m] of the PD law (module docstring).

    Args:
        position, velocity: the servicer origin's p (3,) m and v (3,) m/s, world frame.
        quaternion: its attitude q [w, x, y, z] (world_R_servicer).
        angular_velocity: omega (3,) rad/s, world frame.
        target_position, target_velocity: p* and v*, world frame.
        target_quaternion: q*.
        gains: the PD gains.
        mass: m, kg.
        inertia_body: I_B (3, 3) about the centre of mass, body axes, kg m^2.
    """
    rotation = rotations.quaternion_to_matrix(np.asarray(quaternion, dtype=float))
    acceleration = gains.position_stiffness * (
        np.asarray(target_position, dtype=float) - np.asarray(position, dtype=float)
    ) + gains.position_damping * (
        np.asarray(target_velocity, dtype=float) - np.asarray(velocity, dtype=float)
    )
    omega = np.asarray(angular_velocity, dtype=float)
    error = rotations.orientation_error(
        np.asarray(target_quaternion, dtype=float), np.asarray(quaternion, dtype=float)
    )
    alpha = gains.orientation_stiffness * error - gains.orientation_damping * omega
    inertia = np.asarray(inertia_body, dtype=float)
    omega_body = rotation.T @ omega
    torque = inertia @ (rotation.T @ alpha) + np.cross(omega_body, inertia @ omega_body)
    return np.concatenate([mass * (rotation.T @ acceleration), torque])
