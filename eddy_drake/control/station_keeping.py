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

**Allocation** (§6: "station keeping using the magnetic field sources").  The reaction of the
field on the servicer is known from the command (``eddy_drake.physics.reaction``): the controller's
own model of the wrench it commands, turned into its opposite (``predicted_reaction``).  The field's
authority goes to the task (the object controller's cost is unchanged); the station keeping takes
the predicted reaction R as a known force on the servicer, m a = T + R, and splits
(``allocated_thrust``): ``cancel`` fires T = W - R, so the servicer moves as the PD asks, and
``assist`` lets the reaction do the part of W it pushes the same way (the thrusters never fire
more than the PD alone).  In ``relative`` and ``planned`` modes the field's pull between the
bodies then moves the servicer toward its target for free whenever it points there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eddy_drake.common import rotations
from eddy_drake.physics import reaction, wrench_model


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


def predicted_reaction(
    mounts,
    dipole_rows,
    debris_position,
    servicer_position,
    servicer_rotation,
    center_of_mass,
    *,
    radius: float,
    conductivity: float,
    coefficients: str,
) -> np.ndarray:
    """The reaction the commanded dipoles put on the servicer, predicted by the controller's model:
    [f (3) N, tau (3) N m] about its centre of mass, body frame (the thrusters' frame).

    The wrench on the debris of each source i with m_i > 0 (Eqs. 1-16 of the chosen coefficient set,
    or the exact sphere) at rho_i = p_SB - s_i in the servicer frame (``reaction.pose_in_frame``,
    the axis turned in by R_S^T), summed; the reaction is its opposite about the servicer's origin
    (``reaction.reaction_wrench``, in the servicer frame), moved to the centre of mass c:
    tau_c = tau_S - c x f_S.

    Args:
        mounts: (n, 3) the sources' positions in the servicer frame, m.
        dipole_rows: (n, 5) per source [m A m^2, omega_hat (3) world frame, frequency Hz].
        debris_position: p_B (3,), world, m.  servicer_position, servicer_rotation: p_S, R_S.
        center_of_mass: c (3,) in the servicer frame, m.
        radius, conductivity, coefficients: the controller's sphere and its one-source model
            (a Table 1 set, ``physics_fit``, or ``exact``).
    """
    rotation = np.asarray(servicer_rotation, dtype=float)
    seen, _ = reaction.pose_in_frame(servicer_position, rotation, debris_position)
    rows = np.asarray(dipole_rows, dtype=float).reshape(-1, 5)
    on_debris = np.zeros(6)
    for index in np.flatnonzero(rows[:, 0] > 0.0):
        rho = seen - np.asarray(mounts, dtype=float)[index]
        axis = reaction.vectors_in_frame(rotation, rows[index, 1:4])
        strength, frequency = rows[index, 0], rows[index, 4]
        if coefficients == "exact":
            from eddy_drake.physics import exact  # numba-compiled; only when asked

            on_debris += exact.sphere_wrench(
                rho, axis, strength, radius, conductivity, frequency_hz=frequency
            )
        else:
            on_debris += wrench_model.sphere_wrench(
                rho,
                axis,
                strength,
                radius,
                conductivity,
                frequency_hz=frequency,
                coefficients=coefficients,
            )
    opposite = reaction.reaction_wrench(on_debris, seen, np.zeros(3))
    center = np.asarray(center_of_mass, dtype=float)
    return np.concatenate([opposite[:3], opposite[3:] - np.cross(center, opposite[:3])])


def allocated_thrust(pd_wrench, reaction_wrench, allocation: str) -> np.ndarray:
    """The thrusters' share of the station keeping (module docstring, allocation), body frame.

    ``none``: T = W (the PD's wrench; the reaction is left to the feedback).  ``cancel``:
    T = W - R (the predicted reaction cancelled as it acts).  ``assist``: per component, the
    reaction counts where it pushes the way W asks, T_k = W_k - clip(R_k, [0, W_k]) (the thrusters
    fire less, never more, than the PD alone; an opposing reaction is left to the feedback).

    >>> allocated_thrust([2.0, -2.0, 1.0], [1.0, 1.0, 3.0], "assist").tolist()
    [1.0, -2.0, 0.0]
    """
    wrench = np.asarray(pd_wrench, dtype=float)
    predicted = np.asarray(reaction_wrench, dtype=float)
    if allocation == "none":
        return wrench
    if allocation == "cancel":
        return wrench - predicted
    if allocation == "assist":
        low, high = np.minimum(wrench, 0.0), np.maximum(wrench, 0.0)
        return wrench - np.clip(predicted, low, high)
    raise ValueError(f"allocation: expected none, cancel or assist (got {allocation!r})")
