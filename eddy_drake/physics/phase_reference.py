"""The phase reference of a rotating dipole: (u, v) with m(t) = m (u cos 2 pi f t + v sin 2 pi f t)
(Eq. 8's rotation about omega_hat, u x v = omega_hat).

The phase reference u must be a function of omega_hat alone (the driver is stateless), continuous,
and perpendicular to omega_hat.  No continuous choice exists on the whole sphere (hairy-ball
theorem), so the best is one singular axis.  We take u as the parallel transport of a fixed unit
vector b (perpendicular to a pole a) along the great circle from a to omega_hat:

    u = b - (omega_hat . b) (a + omega_hat) / (1 + a . omega_hat),

which is the minimal rotation taking a to omega_hat applied to b.  It is smooth (analytic)
everywhere except omega_hat = -a, and its sensitivity grows only like 1 / |omega_hat + a| near that
point.  The pole a = (2, 3, 6) / 7 is deliberately oblique so that the singular axis -a is none of
the axes that symmetric layouts and Pham-2021's canonical modes command (+-x, +-y, +-z, body
diagonals).  Within 1e-6 of -a (where 1 + a . omega_hat vanishes) the Gram-Schmidt projection of b
keeps u well defined; u jumps there whatever we do, and only a command path through that one axis
sees the jump (a jump of u is a jump of the rotation's phase, i.e. a step in the coil currents).

The drivers (``rig.omnimagnet``, ``rig.phasor_drive``) and the phasors of superposed commands
(``physics.superposition``) share it, so a phasor and the currents that make it agree.
"""

from __future__ import annotations

import numpy as np

PHASE_POLE = np.array([2.0, 3.0, 6.0]) / 7.0
"""a: the pole of the phase-reference construction (its antipode is the singular axis)."""
PHASE_REFERENCE = np.array([3.0, -2.0, 0.0]) / np.sqrt(13.0)
"""b: perpendicular to ``PHASE_POLE``; u = b when omega_hat = a."""


def rotation_plane_basis(omega_hat, pole=PHASE_POLE, reference=PHASE_REFERENCE):
    """Orthonormal (u, v) spanning the plane perpendicular to omega_hat, with u x v = omega_hat.

    Args:
        omega_hat: unit rotation axes (..., 3) (assumed unit; hot path).
        pole, reference: the construction's a and b (unit, perpendicular).

    Returns:
        (u, v), each (..., 3); u is continuous (smooth) in omega_hat except at omega_hat = -pole.
    """
    omega_hat = np.asarray(omega_hat, dtype=float)
    pole = np.asarray(pole, dtype=float)
    reference = np.asarray(reference, dtype=float)
    along = np.sum(omega_hat * reference, axis=-1, keepdims=True)
    denominator = 1.0 + np.sum(omega_hat * pole, axis=-1, keepdims=True)
    near_singular = denominator < 1e-6
    transported = reference - along * (pole + omega_hat) / np.where(near_singular, 1.0, denominator)
    projected = reference - along * omega_hat  # Gram-Schmidt fallback next to the singular axis
    u = np.where(near_singular, projected, transported)
    # Re-orthogonalise and normalise: removes rounding drift (u is exactly unit in exact arithmetic).
    u = u - np.sum(u * omega_hat, axis=-1, keepdims=True) * omega_hat
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    # omega_hat x u written out: np.cross has a large fixed cost on small arrays, and this runs per
    # command.
    v = np.stack(
        [
            omega_hat[..., 1] * u[..., 2] - omega_hat[..., 2] * u[..., 1],
            omega_hat[..., 2] * u[..., 0] - omega_hat[..., 0] * u[..., 2],
            omega_hat[..., 0] * u[..., 1] - omega_hat[..., 1] * u[..., 0],
        ],
        axis=-1,
    )
    return u, v
