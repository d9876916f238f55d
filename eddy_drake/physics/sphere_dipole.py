"""What every wrench model of a conducting sphere near a rotating dipole shares (Eqs. 1-16).

mu0 (the paper's value); the five canonical magnitudes of Eq. 1 (Table 1's rows) in the order every
array of them uses; the inputs of a sphere of radius r and conductivity sigma at rho from a dipole of
strength m rotating at f Hz about omega_hat (Eq. 8), checked against ``validation``'s ranges with a
ValueError naming the argument; and the frame (u, v) perpendicular to an axis.  ``wrench_model``
(Eq. 1), its compiled kernels (``wrench_kernels``), ``physics_model`` (the dipole-order physics) and
``exact`` build on it, so that none of them imports another for these.
"""

from __future__ import annotations

import numpy as np

from eddy_drake.common.validation import (
    CONDUCTIVITY_RANGE,
    FREQUENCY_RANGE,
    LENGTH_RANGE,
    MAX_DIPOLE_STRENGTH,
    as_nonnegative_array,
    as_positive_array,
    as_unit_vectors,
    check_magnitude,
    check_vector_lengths,
)

MU0 = 4e-7 * np.pi  # permeability of free space, N/A^2 (the paper's value)

#: Order of the five canonical magnitudes in every array of them (Table 1 rows).
COMPONENTS = ("f_rho_0", "tau_rho_0", "f_rho_90", "f_phi_90", "tau_theta_90")
F_RHO_0, TAU_RHO_0, F_RHO_90, F_PHI_90, TAU_THETA_90 = range(5)


def _checked_parameters(dipole_strength, radius, conductivity, frequency_hz):
    """The scalar inputs, finite and within ``validation``'s ranges (else ValueError naming them)."""
    dipole_strength = as_nonnegative_array("dipole_strength", dipole_strength)
    check_magnitude("dipole_strength", dipole_strength, MAX_DIPOLE_STRENGTH)
    radius = as_positive_array("radius", radius)
    check_magnitude("radius", radius, LENGTH_RANGE[1], LENGTH_RANGE[0])
    conductivity = as_positive_array("conductivity", conductivity)
    check_magnitude("conductivity", conductivity, CONDUCTIVITY_RANGE[1], CONDUCTIVITY_RANGE[0])
    frequency_hz = as_positive_array("frequency_hz", frequency_hz)
    check_magnitude("frequency_hz", frequency_hz, FREQUENCY_RANGE[1], FREQUENCY_RANGE[0])
    return dipole_strength, radius, conductivity, frequency_hz


def _validated_inputs(rho, omega_hat, dipole_strength, radius, conductivity, frequency_hz):
    rho = check_vector_lengths("rho", rho, None, LENGTH_RANGE[1])
    omega_hat = as_unit_vectors("omega_hat", omega_hat)
    dipole_strength, radius, conductivity, frequency_hz = _checked_parameters(
        dipole_strength, radius, conductivity, frequency_hz
    )
    distance = np.linalg.norm(rho, axis=-1)
    if np.any(distance <= 0.0):
        raise ValueError("rho: the sphere centre coincides with the source (distance 0)")
    if np.any(
        distance <= np.broadcast_to(radius, np.broadcast_shapes(distance.shape, radius.shape))
    ):
        raise ValueError(
            "rho: the source lies inside the sphere (distance <= radius); the model needs rho > r "
            "and is trustworthy only for rho > 1.5 r"
        )
    return rho, omega_hat, dipole_strength, radius, conductivity, frequency_hz


def perpendicular_basis(rho_hat) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (e1, e2) with (e1, e2, rho_hat) right-handed and orthonormal.

    e1 is built from whichever world axis is least aligned with rho_hat, so the basis is well
    conditioned for every direction (it jumps where the chosen axis changes, which is harmless here:
    the 90-degree mode sweeps the whole circle).
    """
    rho_hat = np.asarray(rho_hat, dtype=float)
    helper_axis = np.zeros(rho_hat.shape)
    least = np.argmin(np.abs(rho_hat), axis=-1)
    np.put_along_axis(helper_axis, least[..., None], 1.0, axis=-1)
    e1 = np.cross(helper_axis, rho_hat)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(rho_hat, e1)
    return e1, e2
