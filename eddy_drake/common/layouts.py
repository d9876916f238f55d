"""Vector layouts shared by every port of the control stack (one place, so sim and rig agree).

All vectors are plain float arrays; these index maps name their entries.  Quaternions are
[w, x, y, z] (Drake's order), world frame; angular velocity is expressed in the world frame.

``state`` (13): [x, y, z, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz]
    ``estimated_state`` of the PoseTracker; the 3-DOF tank uses the same layout with z = 0 and the
    rotation about z only.
``desired_state`` (19): [pose (7), velocity (6), acceleration (6)] from the reference trajectory.
``pose_measurement`` (9): [time, valid, x, y, z, qw, qx, qy, qz] from a pose sensor or camera;
    ``time`` is the capture time, ``valid`` is 1.0 for a detection and 0.0 for a miss (the pose
    entries of a miss are meaningless).
``command`` (6): [source_index, dipole_strength, psi, xi, valid, time] from the controller; psi and
    xi are Eq. 8's angles of the rotation axis; ``time`` is when it was computed (the driver's watchdog).
``dipole_commands`` (5 n): per source [m, omega_hat_x, omega_hat_y, omega_hat_z, frequency_hz].
``object_parameters`` (2): [radius, conductivity].
``phasor_command`` (6 n + 2): per source [Re M_x, Re M_y, Re M_z, Im M_x, Im M_y, Im M_z] (the
    dipole phasor of ``eddy_drake.rig.phasor_drive``, A m^2, world frame), then [valid, time]; every
    source at once (superposition, §6).
``dipole_phasors`` (6 n): the driver's limited phasors, per source the same 6 entries.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.containers import namedview

POSITION = slice(0, 3)
QUATERNION = slice(3, 7)
POSE = slice(0, 7)
LINEAR_VELOCITY = slice(7, 10)
ANGULAR_VELOCITY = slice(10, 13)
VELOCITY = slice(7, 13)
STATE_SIZE = 13

DESIRED_POSE = slice(0, 7)
DESIRED_VELOCITY = slice(7, 13)
DESIRED_ACCELERATION = slice(13, 19)
DESIRED_STATE_SIZE = 19

MEASUREMENT_TIME = 0
MEASUREMENT_VALID = 1
MEASUREMENT_POSITION = slice(2, 5)
MEASUREMENT_QUATERNION = slice(5, 9)
MEASUREMENT_POSE = slice(2, 9)
MEASUREMENT_SIZE = 9

COMMAND_SOURCE = 0
COMMAND_DIPOLE = 1
COMMAND_PSI = 2
COMMAND_XI = 3
COMMAND_VALID = 4
COMMAND_TIME = 5
COMMAND_SIZE = 6

DIPOLE_COMMAND_WIDTH = 5  # m, omega_hat (3), frequency_hz

PARAMETER_RADIUS = 0
PARAMETER_CONDUCTIVITY = 1
PARAMETER_SIZE = 2

IDENTITY_QUATERNION = np.array([1.0, 0.0, 0.0, 0.0])

#: Flags (``valid`` of a measurement or a command, ``active`` of a dither) are written as 1.0 or
#: 0.0 into float vectors; a flag is set above this threshold (halfway, so rounding cannot flip it).
FLAG_THRESHOLD = 0.5


def is_valid(flag):
    """Whether a flag entry is set (elementwise on arrays); NaN is not.

    Compiled kernels compare with ``FLAG_THRESHOLD`` directly (numba cannot call this).
    """
    return flag > FLAG_THRESHOLD


# Named views (Drake's ``namedview``) of the same layouts: ``StateView(vector).qw`` reads and
# writes entry 3 of ``vector`` in place.  The slices above address blocks, the views single
# entries; tests/common/test_layouts.py checks that both describe the same layout.
_POSE_FIELDS = ["x", "y", "z", "qw", "qx", "qy", "qz"]
StateView = namedview("StateView", _POSE_FIELDS + ["vx", "vy", "vz", "wx", "wy", "wz"])
DesiredStateView = namedview(
    "DesiredStateView",
    _POSE_FIELDS
    + ["vx", "vy", "vz", "wx", "wy", "wz", "ax", "ay", "az", "alpha_x", "alpha_y", "alpha_z"],
)
PoseMeasurementView = namedview("PoseMeasurementView", ["time", "valid", *_POSE_FIELDS])
CommandView = namedview(
    "CommandView", ["source_index", "dipole_strength", "psi", "xi", "valid", "time"]
)
DipoleCommandView = namedview(
    "DipoleCommandView", ["dipole_strength", "axis_x", "axis_y", "axis_z", "frequency_hz"]
)
ParametersView = namedview("ParametersView", ["radius", "conductivity"])


def dipole_command_views(vector) -> list:
    """One ``DipoleCommandView`` per source of a ``dipole_commands`` vector (views, in place)."""
    array = np.asarray(vector)
    return [
        DipoleCommandView(array[k : k + DIPOLE_COMMAND_WIDTH])
        for k in range(0, len(array), DIPOLE_COMMAND_WIDTH)
    ]


PHASOR_WIDTH = 6  # per source: Re M (3), Im M (3)


def phasor_command_size(count: int) -> int:
    """Length of a ``phasor_command`` for ``count`` sources: 6 n phasor entries, valid, time."""
    return PHASOR_WIDTH * count + 2


def phasor_command_valid(count: int) -> int:
    """Index of the ``valid`` flag of a ``phasor_command``."""
    return PHASOR_WIDTH * count


def phasor_command_time(count: int) -> int:
    """Index of the time stamp of a ``phasor_command``."""
    return PHASOR_WIDTH * count + 1


def pack_phasors(phasors) -> np.ndarray:
    """(n, 3) complex -> (6 n,) [Re M_i, Im M_i] per source."""
    m = np.asarray(phasors, dtype=complex).reshape(-1, 3)
    return np.concatenate((m.real, m.imag), axis=1).reshape(-1)


def unpack_phasors(vector) -> np.ndarray:
    """(6 n,) -> (n, 3) complex; the inverse of ``pack_phasors``."""
    entries = np.asarray(vector, dtype=float).reshape(-1, PHASOR_WIDTH)
    return entries[:, :3] + 1j * entries[:, 3:]


# ``tensor_parameters`` of the tensor estimator (``systems.tensor_estimator``): the response's
# theta (P, ``physics.tensor_response`` layout), then mu = (m, I_x, I_y, I_z), kg and kg m^2.
TENSOR_MASS_WIDTH = 4


def tensor_parameters_size(theta_count: int) -> int:
    """Length of ``tensor_parameters`` for a response of ``theta_count`` unknowns."""
    return theta_count + TENSOR_MASS_WIDTH


def tensor_theta(theta_count: int) -> slice:
    """The response's theta in ``tensor_parameters``."""
    return slice(0, theta_count)


def tensor_mass(theta_count: int) -> slice:
    """mu = (m, I_x, I_y, I_z) in ``tensor_parameters``."""
    return slice(theta_count, theta_count + TENSOR_MASS_WIDTH)
