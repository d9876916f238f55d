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
own model of the object (``CommandedWrenchModel``) and of the wrench it commands, turned into its
opposite (``predicted_reaction``).  The field's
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
from eddy_drake.common.options import ObjectModel, choices
from eddy_drake.control import authority
from eddy_drake.physics import reaction, response_wrench
from eddy_drake.physics.tensor_response import TensorResponseModel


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


class CommandedWrenchModel:
    """The controller's model of the wrench its one-source commands put on the object.

    The object model of ``systems.wrench_inverse_controller`` (``object_model`` and its
    arguments are the controller's), for the commands applied one source at a time, each source
    on its own (Eqs. 17-18's actuation), summed over the active sources (m > 0):

    * ``sphere``: m^2 g_i(omega_hat) of the sphere (r, sigma) given at each call (the
      estimator's estimate), Eqs. 1-16 of ``coefficients`` or the exact sphere
      (``authority.one_source_wrench``), at each command's frequency (the controller's
      ``motion_induced`` spin shift of that frequency is not applied here);
    * ``response``: m^2 (w^T Q_i w + b_i . w) of the known shape's rotating forms at the pose
      (``ResponseWrenchModel.rotating_forms``; the response's frequency);
    * ``tensor``: the same forms of the identified response ``theta`` given at each call
      (``TensorResponseModel.source_blocks``, ``response_wrench.rotating_forms``).

    Args:
        mounts: (n, 3) the sources' positions, m (in the frame the poses are given in).
        coefficients: the sphere's one-source model (a ``CoefficientSet`` or ``exact``).
        object_model: ``ObjectModel``.
        object_response: the known shape's ``fem.Response`` (``response`` only).
        tensor_order: the identified response's order (``tensor`` only).
    """

    def __init__(
        self,
        mounts,
        *,
        coefficients: str,
        object_model: str = "sphere",
        object_response=None,
        tensor_order: int = 1,
    ):
        if object_model not in choices(ObjectModel):
            raise ValueError(
                f"object_model: must be one of {list(choices(ObjectModel))} (got {object_model!r})"
            )
        self.mounts = np.asarray(mounts, dtype=float).reshape(-1, 3)
        self.coefficients = coefficients
        self.object_model = object_model
        self._response = None
        self._tensor = None
        if object_model == "response":
            if object_response is None:
                raise ValueError("object_response: object_model 'response' needs the response")
            self._response = response_wrench.ResponseWrenchModel(object_response, self.mounts)
        elif object_model == "tensor":
            self._tensor = TensorResponseModel(self.mounts, tensor_order)

    @property
    def tensor_parameter_count(self) -> int | None:
        """theta's length (``tensor`` only; else None)."""
        return None if self._tensor is None else self._tensor.parameter_count

    def wrench(self, position, rotation, dipole_rows, *, sphere=None, theta=None) -> np.ndarray:
        """[f (3) N, tau (3) N m] (6,) on the object at ``position`` (3,), ``rotation`` (3, 3)
        (R_B in the mounts' frame), torque about its origin, of ``dipole_rows`` (n, 5) per source
        [m A m^2, omega_hat (3), frequency Hz] in the mounts' frame; ``sphere`` the (r, sigma)
        of ``sphere``, ``theta`` the response of ``tensor``."""
        rows = np.asarray(dipole_rows, dtype=float).reshape(-1, 5)
        active = np.flatnonzero(rows[:, 0] > 0.0)
        total = np.zeros(6)
        if len(active) == 0:
            return total
        if self.object_model == "sphere":
            radius, conductivity = sphere
            for frequency in np.unique(rows[active, 4]):
                chosen = active[rows[active, 4] == frequency]
                unit = authority.one_source_wrench(
                    self.coefficients,
                    np.asarray(position, dtype=float) - self.mounts[chosen],
                    rows[chosen, 1:4],
                    radius,
                    conductivity,
                    float(frequency),
                )
                total += np.square(rows[chosen, 0]) @ unit
            return total
        if self._response is not None:
            quadratic, linear = self._response.rotating_forms(position, rotation)
        else:
            blocks = self._tensor.source_blocks(position, rotation, theta)
            quadratic, linear = response_wrench.rotating_forms(blocks)
        axes = rows[active, 1:4] / np.linalg.norm(rows[active, 1:4], axis=1, keepdims=True)
        per_source = np.einsum("kcij,ki,kj->kc", quadratic[active], axes, axes) + np.einsum(
            "kci,ki->kc", linear[active], axes
        )
        return np.square(rows[active, 0]) @ per_source


def predicted_reaction(
    model: CommandedWrenchModel,
    dipole_rows,
    debris_position,
    debris_rotation,
    servicer_position,
    servicer_rotation,
    center_of_mass,
    *,
    sphere=None,
    theta=None,
) -> np.ndarray:
    """The reaction the commanded dipoles put on the servicer, predicted by the controller's model:
    [f (3) N, tau (3) N m] about its centre of mass, body frame (the thrusters' frame).

    The wrench on the debris (``model``, the mounts in the servicer frame) at its pose seen from
    the servicer (``reaction.pose_in_frame``: p_SB = R_S^T (p_B - p_S), R_SB = R_S^T R_B), the
    axes turned in by R_S^T; the reaction is its opposite about the servicer's origin
    (``reaction.reaction_wrench``, in the servicer frame), moved to the centre of mass c:
    tau_c = tau_S - c x f_S.

    Args:
        model: the controller's object model (``CommandedWrenchModel``).
        dipole_rows: (n, 5) per source [m A m^2, omega_hat (3) world frame, frequency Hz].
        debris_position, debris_rotation: p_B (3,) and R_B (3, 3), world (the rotation matters
            to the ``response`` and ``tensor`` models only).
        servicer_position, servicer_rotation: p_S, R_S.
        center_of_mass: c (3,) in the servicer frame, m.
        sphere, theta: the model's (r, sigma) or response (``CommandedWrenchModel.wrench``).
    """
    rotation = np.asarray(servicer_rotation, dtype=float)
    seen, seen_rotation = reaction.pose_in_frame(
        servicer_position, rotation, debris_position, debris_rotation
    )
    rows = np.array(dipole_rows, dtype=float).reshape(-1, 5)
    rows[:, 1:4] = reaction.vectors_in_frame(rotation, rows[:, 1:4])
    on_debris = model.wrench(seen, seen_rotation, rows, sphere=sphere, theta=theta)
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
