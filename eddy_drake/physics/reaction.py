"""The servicer that carries the sources: the debris seen from it, and the reaction it feels.

In orbit the sources are mounted on a free body, the servicer S (the paper's §6: "the reaction
force-torque on our field-generation system could be nontrivial to compensate for").  Two results
make the servicer's world exact with the fixed-source wrench models unchanged:

1. **The field's wrench is the same in any rigid frame.**  Every truth model (the exact sphere,
   the FEM responses, the Table 1 fits, the dipole-order model) is built from the relative
   position rho = p_B - p_i, the dipole axis and the body's rotation, and commutes with rotations.
   So the wrench of sources at body-frame positions s_i on a servicer at (p_S, R_S) on a debris at
   (p_B, R_B) is the wrench of sources *fixed* at s_i on a debris at the pose seen from S,

       p_SB = R_S^T (p_B - p_S),        R_SB = R_S^T R_B,

   with every world-frame vector of the command (dipole axes, phasors, the debris's spin) turned
   into S by R_S^T (``vectors_in_frame``), and the resulting [f; tau] turned back by R_S
   (``wrench_in_world``).

2. **Action and reaction.**  The quasi-static field stores no momentum, so the wrench on the
   sources is exactly opposite to the wrench on the debris about any common point.  With
   [f; tau_B] on the debris about its origin p_B (world frame), the reaction on the servicer about
   its origin p_S is (``reaction_wrench``)

       f_S   = -f,
       tau_S = -(tau_B + (p_B - p_S) x f),

   the torque on the coils included.  Then the total force is zero and the total torque about any
   point P is tau_B + (p_B - P) x f + tau_S + (p_S - P) x f_S = 0: servicer and debris together
   conserve linear and angular momentum (tests/systems/test_servicer.py checks it in a closed-loop
   detumble from the MultibodyPlant's own momentum).

3. **The controller's model in the servicer's frame.**  By (1) a controller that knows the sources
   at their mounting positions s_i solves the same inverse problem in S: the debris estimate seen
   from S (``pose_in_frame``), the desired world-frame [f; tau] (or acceleration) turned by R_S^T
   (``wrench_in_frame``), and the chosen dipole axis (Eq. 8's psi, xi: ``axis_angles_in_world``)
   or phasors (``vectors_in_world``) turned back by R_S for the world-frame command.
"""

from __future__ import annotations

import numpy as np

from eddy_drake.physics.wrench_model import angles_from_omega_hat, omega_hat_from_angles


def vectors_in_frame(servicer_rotation, vectors) -> np.ndarray:
    """World-frame vectors (..., 3), real or complex, expressed in the servicer frame: R_S^T v."""
    return np.asarray(vectors) @ np.asarray(servicer_rotation, dtype=float)


def vectors_in_world(servicer_rotation, vectors) -> np.ndarray:
    """Servicer-frame vectors (..., 3), real or complex, expressed in the world frame: R_S v."""
    return np.asarray(vectors) @ np.asarray(servicer_rotation, dtype=float).T


def pose_in_frame(servicer_position, servicer_rotation, body_position, body_rotation=None):
    """The body's pose seen from the servicer (identity 1.): (p_SB, R_SB or None).

    p_SB = R_S^T (p_B - p_S), R_SB = R_S^T R_B (None when ``body_rotation`` is None).

    >>> quarter = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # 90 deg about z
    >>> pose_in_frame([1.0, 0.0, 0.0], quarter, [1.0, 2.0, 0.0])[0].tolist()
    [2.0, 0.0, 0.0]
    """
    rotation = np.asarray(servicer_rotation, dtype=float)
    offset = np.asarray(body_position, dtype=float) - np.asarray(servicer_position, dtype=float)
    body_in_frame = None if body_rotation is None else rotation.T @ np.asarray(body_rotation)
    return rotation.T @ offset, body_in_frame


def wrench_in_frame(servicer_rotation, wrench_in_world_frame) -> np.ndarray:
    """[f; tau] (6,) (or an acceleration [a; alpha]) in the world frame, turned into the servicer
    frame by R_S^T (the inverse of ``wrench_in_world``): ``vectors_in_frame`` of its two halves."""
    halves = np.asarray(wrench_in_world_frame, dtype=float).reshape(2, 3)
    return vectors_in_frame(servicer_rotation, halves).reshape(6)


def axis_angles_in_world(servicer_rotation, psi: float, xi: float) -> tuple[float, float]:
    """Eq. 8's (psi, xi) of a servicer-frame dipole axis, of the same axis in the world frame."""
    axis = np.asarray(servicer_rotation, dtype=float) @ omega_hat_from_angles(psi, xi)
    world_psi, world_xi = angles_from_omega_hat(axis)
    return float(world_psi), float(world_xi)


def wrench_in_world(servicer_rotation, wrench_in_servicer) -> np.ndarray:
    """[f; tau] (6,) expressed in the servicer frame, turned into the world frame by R_S.

    The torque stays about the same point (the debris origin): only its components change
    (``vectors_in_world`` of its two halves)."""
    halves = np.asarray(wrench_in_servicer, dtype=float).reshape(2, 3)
    return vectors_in_world(servicer_rotation, halves).reshape(6)


def reaction_wrench(wrench_on_body, body_position, servicer_position) -> np.ndarray:
    """The reaction [f_S; tau_S] (6,) on the servicer about its origin, world frame.

    f_S = -f and tau_S = -(tau_B + (p_B - p_S) x f) (module docstring, 2.).

    Args:
        wrench_on_body: [f; tau_B] (6,) on the debris about its origin p_B, world frame.
        body_position: p_B (3,), m.
        servicer_position: p_S (3,), m.

    >>> reaction_wrench([1.0, 0, 0, 0, 0, 0.5], [0.0, 2.0, 0.0], [0.0, 0.0, 0.0]).tolist()
    [-1.0, -0.0, -0.0, -0.0, -0.0, 1.5]
    """
    wrench = np.asarray(wrench_on_body, dtype=float)
    lever = np.asarray(body_position, dtype=float) - np.asarray(servicer_position, dtype=float)
    force = wrench[:3]
    return -np.concatenate([force, wrench[3:] + np.cross(lever, force)])
