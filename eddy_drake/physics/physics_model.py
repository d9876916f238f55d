"""First-principles far-field check of Eq. 1: a conducting sphere in a rotating point-dipole field.

The paper's wrench model (Eq. 1 with Table 1, extended by Eqs. 2-16) is an empirical fit to FEA and
experiments.  This module computes the same wrench from Maxwell's equations in the limit where the
sphere is small compared with its distance to the source, so that it sees the dipole's field and
field gradient at its centre:

* Complex magnetic polarizability of a conducting, nonmagnetic sphere of radius a in a uniform field
  oscillating as e^{-i w t} (Landau & Lifshitz, Electrodynamics of Continuous Media, §59)::

      alpha = -2 pi a^3 [1 - 3/(ka)^2 + (3/(ka)) cot(ka)],   k = (1 + i)/delta,
      delta = sqrt(2 / (mu0 sigma w)),  w = 2 pi f,

  in SI form: the induced moment is M = (alpha / mu0) B.  Im alpha > 0 is the Joule loss in this
  convention; Re alpha < 0 (diamagnetic screening), -> -2 pi a^3 for a perfect conductor, and
  alpha ~ i (2 pi / 15) mu0 sigma w a^5 at low frequency.
* The rotating dipole m(t) = m (u cos wt + v sin wt), with (u, v, omega_hat) right-handed, produces at
  the sphere centre B(t) = B1 cos wt + B2 sin wt = Re[(B1 + i B2) e^{-i w t}], where B1 and B2 are the
  static fields of the dipoles m u and m v (analytic point-dipole field and gradient).
* Time averages over one period (M_c = alpha B_c / mu0, <Re a e^{-iwt} Re b e^{-iwt}> = Re(a b*)/2)::

      tau = <M x B>          = (Im alpha / mu0) B1 x B2
      f   = <(M . grad) B>   = (Re alpha / (4 mu0)) grad(|B1|^2 + |B2|^2)
                               + (Im alpha / (2 mu0)) sum_j (B1_j grad B2_j - B2_j grad B1_j)

The result has the paper's Fig. 2 signs: on the rotation axis the sphere is repelled and twisted with
the dipole (tau along +omega_hat); in the equatorial plane it is repelled, pushed along
omega_hat x rho_hat and twisted against the dipole (tau along -omega_hat).  Its theta dependence is
exactly that of Eqs. 2 and 4-7 (see ``canonical_magnitudes``); unlike Eq. 3 it predicts
f_theta = f_rho(90) sin(2 theta) / 10, towards the axis for theta < 90 deg.  It keeps only the
sphere's induced dipole, whose neglected higher multipoles are smaller by about (r/rho)^2, so it is
a far-field reference (rho >> r); it is not valid in the near field rho < ~1.5 r.
"""

from __future__ import annotations

import numpy as np
from scipy.special import bernoulli

from eddy_drake.common.validation import LENGTH_RANGE, as_positive_array, check_magnitude
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ
from eddy_drake.physics.sphere_dipole import (
    MU0,
    _checked_parameters,
    _validated_inputs,
    perpendicular_basis,
)

# Below this |ka| the closed form loses digits to cancellation (1 - 3/z^2 + 3/z^2 - 1 + ...), so the
# Taylor series is used instead; it converges for |z| < pi and 20 terms reach ~(1/pi)^40 there.
_SERIES_RADIUS = 1.0
_SERIES_TERMS = 20


def _series_coefficients(n_terms: int) -> np.ndarray:
    """Coefficients c_n of g(z) = 1 - 3/z^2 + (3/z) cot z = sum_{n>=1} c_n z^(2n).

    From cot z = sum_{n>=0} (-1)^n 2^(2n) B_2n z^(2n-1) / (2n)!: the n = 0 and n = 1 terms cancel
    1 - 3/z^2, leaving c_n = 3 (-1)^(n+1) 2^(2n+2) B_(2n+2) / (2n+2)!  (c_1 = -1/15, c_2 = -2/315).
    """
    bernoulli_numbers = bernoulli(2 * n_terms + 2)
    coefficients = np.empty(n_terms)
    factorial = 2.0  # (2n+2)! for n = 0
    for n in range(1, n_terms + 1):
        factorial *= (2 * n + 1) * (2 * n + 2)
        coefficients[n - 1] = (
            3.0 * (-1.0) ** (n + 1) * 4.0 ** (n + 1) * bernoulli_numbers[2 * n + 2] / factorial
        )
    return coefficients


_G_SERIES = _series_coefficients(_SERIES_TERMS)


def _cot_upper_half_plane(z: np.ndarray) -> np.ndarray:
    """cot z for Im z >= 0 without overflow: -i (1 + w)/(1 - w) with w = e^{2iz}, |w| <= 1.

    cos z / sin z overflows to inf/inf = NaN once Im z exceeds ~710 (a / delta > 710, e.g. copper at
    a few MHz); here w just underflows to 0 and cot z -> -i, its exact limit.
    """
    w = np.exp(2j * z)
    return -1j * (1.0 + w) / (1.0 - w)


def screening_function(ka) -> np.ndarray:
    """g(ka) = 1 - 3/(ka)^2 + (3/(ka)) cot(ka) for complex ka with Im(ka) >= 0, vectorised.

    alpha = -2 pi a^3 g(ka).  Uses the Taylor series for |ka| < 1 and the overflow-free cot beyond.
    """
    z = np.asarray(ka, dtype=complex)
    small = np.abs(z) < _SERIES_RADIUS
    z_small = np.where(small, z, 0.0)
    z_squared = z_small * z_small
    series = np.zeros_like(z_small)
    for coefficient in _G_SERIES[::-1]:  # Horner in z^2
        series = (series + coefficient) * z_squared
    # Evaluated only where |z| >= 1 (elsewhere a harmless placeholder 1), so no division by 0.
    z_large = np.where(small, 1.0, z)
    closed_form = 1.0 - 3.0 / (z_large * z_large) + 3.0 / z_large * _cot_upper_half_plane(z_large)
    return np.where(small, series, closed_form)


def skin_depth(conductivity, frequency_hz) -> np.ndarray:
    """delta = sqrt(2 / (mu0 sigma w)) with w = 2 pi f, m."""
    return np.sqrt(2.0 / (MU0 * np.asarray(conductivity) * 2.0 * np.pi * np.asarray(frequency_hz)))


def polarizability_unchecked(radius, conductivity, frequency_hz) -> np.ndarray:
    """``polarizability`` without validation (positive, finite, broadcastable inputs assumed)."""
    radius = np.asarray(radius, dtype=float)
    ka = (1.0 + 1.0j) * radius / skin_depth(conductivity, frequency_hz)
    return -2.0 * np.pi * radius**3 * screening_function(ka)


def polarizability(radius, conductivity, frequency_hz) -> np.ndarray:
    """Complex magnetic polarizability alpha (m^3) of a conducting sphere, e^{-i w t} convention.

    The induced moment is M = alpha B / mu0 for a uniform field B e^{-i w t} (w = 2 pi f).

    Args:
        radius: sphere radius a, m.
        conductivity: sigma, S/m.
        frequency_hz: f, Hz (the same "omega in Hz" as Eq. 1).

    Returns:
        Complex array of the broadcast shape; Re < 0 (screening), Im > 0 (loss).

    Raises:
        ValueError: naming the argument, for non-finite or non-positive values.
    """
    _, radius, conductivity, frequency_hz = _checked_parameters(
        0.0, radius, conductivity, frequency_hz
    )
    return polarizability_unchecked(radius, conductivity, frequency_hz)


def dipole_field_and_gradient(moment, position) -> tuple[np.ndarray, np.ndarray]:
    """Static point-dipole field B (..., 3) and its gradient G (..., 3, 3), G[k, j] = d B_j / d x_k.

    B = mu0/(4 pi) [3 (m.x) x / |x|^5 - m / |x|^3]; G is symmetric (the field is curl- and
    divergence-free away from the dipole).  Preconditions: position nonzero.
    """
    moment = np.asarray(moment, dtype=float)
    x = np.asarray(position, dtype=float)
    distance = np.linalg.norm(x, axis=-1)[..., None]
    m_dot_x = np.sum(moment * x, axis=-1)[..., None]
    scale = MU0 / (4.0 * np.pi)
    field = scale * (3.0 * m_dot_x * x / distance**5 - moment / distance**3)
    eye = np.eye(3)
    m_dot_x = m_dot_x[..., None]
    r5 = distance[..., None] ** 5
    gradient = scale * (
        3.0
        * (
            moment[..., :, None] * x[..., None, :]
            + x[..., :, None] * moment[..., None, :]
            + m_dot_x * eye
        )
        / r5
        - 15.0 * m_dot_x * x[..., :, None] * x[..., None, :] / (r5 * distance[..., None] ** 2)
    )
    return field, gradient


def rotating_dipole_field(rho, omega_hat, dipole_strength):
    """Quadrature fields (B1, G1, B2, G2) of the rotating dipole at displacement rho.

    B(t) = B1 cos wt + B2 sin wt, with B1, B2 the fields of m u and m v, (u, v, omega_hat) right-handed.
    The time averages do not depend on which u is chosen (another u is a shift of the time origin).
    """
    u, v = perpendicular_basis(omega_hat)
    m = np.asarray(dipole_strength, dtype=float)[..., None]
    field_1, gradient_1 = dipole_field_and_gradient(m * u, rho)
    field_2, gradient_2 = dipole_field_and_gradient(m * v, rho)
    return field_1, gradient_1, field_2, gradient_2


def wrench_from_fields(alpha, field_1, gradient_1, field_2, gradient_2) -> np.ndarray:
    """Time-averaged [f; tau] (..., 6) on an induced dipole M = alpha B_c / mu0, B_c = B1 + i B2."""
    alpha = np.asarray(alpha)[..., None]
    torque = alpha.imag / MU0 * np.cross(field_1, field_2)
    # grad(|B1|^2 + |B2|^2) / 4 = (G1 B1 + G2 B2) / 2 ;  sum_j B1_j grad B2_j = G2 B1
    g1_b1 = np.einsum("...kj,...j->...k", gradient_1, field_1)
    g2_b2 = np.einsum("...kj,...j->...k", gradient_2, field_2)
    g2_b1 = np.einsum("...kj,...j->...k", gradient_2, field_1)
    g1_b2 = np.einsum("...kj,...j->...k", gradient_1, field_2)
    force = (alpha.real * (g1_b1 + g2_b2) + alpha.imag * (g2_b1 - g1_b2)) / (2.0 * MU0)
    return np.concatenate(np.broadcast_arrays(force, torque), axis=-1)


def sphere_wrench(
    rho,
    omega_hat,
    dipole_strength,
    radius,
    conductivity,
    *,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
) -> np.ndarray:
    """Far-field first-principles wrench on a sphere from one rotating dipole, broadcasting.

    Same conventions as ``wrench_model.sphere_wrench``.

    Args:
        rho: (..., 3) displacement from the source centre to the sphere centre, m.
        omega_hat: (..., 3) rotation axis of the dipole (normalised here); the dipole turns
            right-handedly about it.
        dipole_strength: m, A m^2 (>= 0).
        radius: sphere radius r, m.
        conductivity: sigma, S/m.
        frequency_hz: rotation frequency f, Hz.

    Returns:
        (..., 6) [fx, fy, fz, tau_x, tau_y, tau_z] (N, N m) at the sphere centre, in the frame of rho.

    Raises:
        ValueError: naming the argument, for non-finite, non-positive (m: negative) values, a zero
            axis, or a sphere centre not outside the source (|rho| <= r).
    """
    rho, omega_hat, m, radius, conductivity, frequency_hz = _validated_inputs(
        rho, omega_hat, dipole_strength, radius, conductivity, frequency_hz
    )
    alpha = polarizability_unchecked(radius, conductivity, frequency_hz)
    rho, omega_hat = np.broadcast_arrays(rho, omega_hat)
    # The wrench is m^2 times a function of direction: evaluate the unit dipole, scale exactly.
    fields = rotating_dipole_field(rho, omega_hat, 1.0)
    unit_wrench = wrench_from_fields(alpha, *fields)
    return np.square(m)[..., None] * unit_wrench


def canonical_magnitudes(
    dipole_strength, distance, radius, conductivity, *, frequency_hz=DEFAULT_FREQUENCY_HZ
):
    """The five Table 1 quantities predicted by the physics model, (..., 5) in ``COMPONENTS`` order.

    Closed forms of ``sphere_wrench`` at the canonical positions, with b = mu0 m / (4 pi rho^3) the
    on-axis field of the dipole.  At distance rho and polar angle theta the rotating dipole has
    (|B1|^2 + |B2|^2) / 2 = b^2 (1 + 1.5 sin^2 theta), which falls off as rho^-6, and
    B1 x B2 = b^2 (cos theta i_rho + 2 sin theta i_theta); the Im(alpha) part of the force has no
    radial component (B1 and B2 scale alike with rho), and its phi component follows from the energy
    balance omega_hat . (tau + rho x f) = Im(alpha) (|B1|^2 + |B2|^2) / (2 mu0).  Hence

        f_rho(0)  = -3   Re(alpha) b^2 / (mu0 rho)     tau_rho(0)    =     Im(alpha) b^2 / mu0
        f_rho(90) = -7.5 Re(alpha) b^2 / (mu0 rho)     f_phi(90)     = 4.5 Im(alpha) b^2 / (mu0 rho)
                                                       tau_theta(90) = 2   Im(alpha) b^2 / mu0

    All five are positive (Re alpha < 0 < Im alpha): the Fig. 2 directions.  The same model gives
    Eqs. 2, 4, 5 and 6 exactly in theta, tau_phi = 0, and f_theta = 0.75 Re(alpha) b^2 sin(2 theta)
    / (mu0 rho) (towards the axis in the upper half), which Eq. 3 neglects.
    """
    dipole_strength, radius, conductivity, frequency_hz = _checked_parameters(
        dipole_strength, radius, conductivity, frequency_hz
    )
    distance = as_positive_array("distance", distance)
    check_magnitude("distance", distance, LENGTH_RANGE[1], LENGTH_RANGE[0])
    alpha = polarizability_unchecked(radius, conductivity, frequency_hz)
    field_squared = np.square(MU0 * dipole_strength / (4.0 * np.pi * distance**3))
    force_scale = field_squared / (MU0 * distance)
    torque_scale = field_squared / MU0
    return np.stack(
        np.broadcast_arrays(
            -3.0 * alpha.real * force_scale,
            alpha.imag * torque_scale,
            -7.5 * alpha.real * force_scale,
            4.5 * alpha.imag * force_scale,
            2.0 * alpha.imag * torque_scale,
        ),
        axis=-1,
    )
