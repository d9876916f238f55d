"""Empirical eddy-current wrench on a conductive sphere near a rotating dipole.

Implements, with the paper's numbering (Tabor et al.):

* Eq. 1 and Table 1: the canonical-position magnitudes of Pham et al. (2021),
  ``(c0 X)^(c1 X^c2) 10^c3 mu0 m^2 / ((rho/r)^c4 r^c5)`` with ``X = sigma mu0 omega r^2`` (omega in Hz),
  computed in log space so that it is finite for small X and exactly zero at m = 0.
* Eqs. 2-7: the continuous-in-position components over the polar angle theta (Eq. 9).
* Eqs. 8-16: the world-frame force and torque.  With ``c = cos(theta) = omega_hat . rho_hat`` and the
  identities ``sin(theta) i_phi = omega_hat x rho_hat`` and ``sin(theta) i_theta = c rho_hat - omega_hat``,
  Eqs. 2-16 collapse to a form with no division by sin(theta)::

      f   = (F90 - (F90 - F0) c^2) rho_hat + Fphi (omega_hat x rho_hat)
      tau = (T0 + Ttheta) c rho_hat - Ttheta omega_hat

  where F0 = f_rho(0 deg), T0 = tau_rho(0 deg), F90 = f_rho(90 deg), Fphi = f_phi(90 deg) and
  Ttheta = tau_theta(90 deg) are the Eq. 1 magnitudes.  The axis-aligned cases (Eqs. 11-12) are the
  c = +-1 values of the same polynomial, so they are exact and continuous with their neighbourhood.
  The wrench is linear in the five magnitudes: ``w = B(rho_hat, omega_hat) @ M``, and every magnitude is
  proportional to m^2, which is what the inverse solver exploits.
* Analytic derivatives with respect to the controls (m, psi, xi) of Eq. 8 and to the object
  parameters (r, sigma).
* The Pham-2021 discrete restriction: theta in {0, 90, 180} degrees (the baseline controller).

Sign conventions (the paper's Fig. 2): with every Table 1 magnitude positive, the sphere on the
rotation axis is repelled and twisted with the dipole's sense of rotation; in the equatorial plane it
is repelled, pushed along +i_phi (the way the field pattern sweeps) and twisted against the dipole's
sense of rotation (i_theta = -omega_hat at 90 deg).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from eddy_drake.common.options import CoefficientSet, Table1Set, choices
from eddy_drake.common.validation import (
    LENGTH_RANGE,
    as_finite_array,
    as_positive_array,
    as_vectors,
    check_magnitude,
)
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ
from eddy_drake.physics.sphere_dipole import (
    COMPONENTS,
    MU0,
    _checked_parameters,
    _validated_inputs,
    perpendicular_basis,
)

LN10 = np.log(10.0)


@dataclass(frozen=True)
class CanonicalCoefficients:
    """Table 1 rows for one coefficient set: arrays of shape (5,) in ``COMPONENTS`` order."""

    name: str
    c0: np.ndarray
    c1: np.ndarray
    c2: np.ndarray
    c3: np.ndarray
    c4: np.ndarray
    c5: np.ndarray

    def row(self, component: str) -> tuple[float, ...]:
        k = COMPONENTS.index(component)
        return tuple(float(c[k]) for c in (self.c0, self.c1, self.c2, self.c3, self.c4, self.c5))


def _table(name: str, rows: list[tuple[float, ...]]) -> CanonicalCoefficients:
    columns = np.array(rows, dtype=float).T
    return CanonicalCoefficients(name, *(np.ascontiguousarray(c) for c in columns))


#: Table 1 of the paper (Pham et al. 2021 recast in spherical coordinates).
#: Rows: f_rho(0), tau_rho(0), f_rho(90), f_phi(90), tau_theta(90); columns c0..c5.
TABLE_1: dict[Table1Set, CanonicalCoefficients] = {
    "fea": _table(
        "fea",
        [
            (430.0, 2.95, -0.101, -9.26, 7.0, 4.0),
            (6840.0, 3.00, -0.0986, -13.2, 6.0, 3.0),
            (266.0, 2.60, -0.101, -7.65, 7.0, 4.0),
            (6040.0, 3.45, -0.102, -14.3, 7.0, 4.0),
            (8100.0, 3.60, -0.0985, -15.7, 6.0, 3.0),
        ],
    ),
    "experiment": _table(
        "experiment",
        [
            (467.0, 2.81, -0.0969, -9.75, 7.0, 4.0),
            (6900.0, 3.35, -0.0990, -14.9, 6.0, 3.0),
            (282.0, 3.20, -0.0980, -9.41, 7.0, 4.0),
            (5870.0, 3.49, -0.0973, -14.6, 7.0, 4.0),
            (8000.0, 3.40, -0.0928, -15.0, 6.0, 3.0),
        ],
    ),
}

# exp() of anything above this overflows float64; clipping keeps 0 * magnitude from becoming NaN.
_MAX_LOG_MAGNITUDE = 700.0
# X = sigma mu0 omega r^2 below this is treated as this (the magnitude is ~exp(-1e5) there anyway).
_MIN_SKIN_PARAMETER = 1e-300


#: X range of the ``physics_fit`` set: the tank's 2 cm spheres (titanium X = 0.018 ... copper 0.44)
#: with margin.  Eq. 1's form cannot follow physics over decades (it tends to 0 faster than X^2
#: below, and rises without bound above), so a wider range fits the tank's objects worse.
PHYSICS_FIT_SKIN_RANGE = (0.01, 3.0)
#: Every name ``coefficient_set`` accepts: Table 1's two sets and Eq. 1 fitted to physics.
COEFFICIENT_SETS = choices(CoefficientSet)


@functools.cache
def physics_fit_coefficients() -> CanonicalCoefficients:
    """Eq. 1's c0..c3 fitted (least squares in log magnitude) to the dipole-order physics model.

    The physics model's canonical magnitudes scale exactly as (rho/r)^-7 r^-4 (forces) and
    (rho/r)^-6 r^-3 (torques), Table 1's c4 and c5, so they depend on X alone after that scaling;
    c0..c3 of each component are fitted to ln of the scaled magnitude over 61 log-spaced X in
    ``PHYSICS_FIT_SKIN_RANGE``, starting from the experiment set.  A controller or estimator with
    this set is "matched" to a physical world in the way the paper's models are to theirs.
    """
    from scipy.optimize import least_squares

    from eddy_drake.physics import physics_model  # imports this module

    radius, frequency, ratio = 0.02, DEFAULT_FREQUENCY_HZ, 5.0
    skin = np.geomspace(*PHYSICS_FIT_SKIN_RANGE, 61)
    physics = physics_model.canonical_magnitudes(
        1.0, ratio * radius, radius, skin / (MU0 * frequency * radius**2), frequency_hz=frequency
    )
    start = TABLE_1["experiment"]
    rows = []
    for k in range(len(COMPONENTS)):
        c4, c5 = float(start.c4[k]), float(start.c5[k])
        target = np.log(physics[:, k] / MU0) + c4 * np.log(ratio) + c5 * np.log(radius)

        def residual(p, target=target):
            return p[1] * skin ** p[2] * np.log(p[0] * skin) + p[3] * LN10 - target

        guess = np.array([start.c0[k], start.c1[k], start.c2[k], start.c3[k]])
        fit = least_squares(residual, guess, x_scale=np.abs(guess))
        rows.append((*fit.x, c4, c5))
    return _table("physics_fit", rows)


def coefficient_set(coefficients: CoefficientSet | CanonicalCoefficients) -> CanonicalCoefficients:
    """Looks up a set by name (Table 1's "fea" or "experiment", or "physics_fit",
    ``physics_fit_coefficients``); ValueError names the field."""
    if isinstance(coefficients, CanonicalCoefficients):
        return coefficients
    if coefficients == "physics_fit":
        return physics_fit_coefficients()
    try:
        return TABLE_1[coefficients]
    except (KeyError, TypeError):
        raise ValueError(
            f"coefficients: must be one of {sorted(COEFFICIENT_SETS)} (got {coefficients!r})"
        ) from None


def skin_parameter(radius, conductivity, frequency_hz):
    """X = sigma mu0 omega r^2 of Eq. 1 (omega in Hz, as in the paper)."""
    return conductivity * MU0 * frequency_hz * np.square(radius)


# ---------------------------------------------------------------------------------------------
# Eq. 1: canonical magnitudes (hot path: no validation).
# ---------------------------------------------------------------------------------------------


def log_magnitude_offsets(
    radius, conductivity, frequency_hz, table: CanonicalCoefficients, derivative: bool = True
):
    """Eq. 1's log magnitudes split off the distance: log m(d) = offset - c4 ln d.

    Returns (offset (..., 5), d log m / d ln X (..., 5)), the second None unless ``derivative``;
    the solver caches the offset per sphere.
    """
    if (
        isinstance(radius, float)
        and isinstance(conductivity, float)
        and isinstance(frequency_hz, float)
    ) or (np.ndim(radius) == 0 and np.ndim(conductivity) == 0 and np.ndim(frequency_hz) == 0):
        # One sphere (the controller and the estimator, every step): its two logs in plain floats.
        radius = float(radius)
        skin = float(conductivity) * MU0 * float(frequency_hz) * radius * radius
        log_radius, log_x = math.log(radius), math.log(max(skin, _MIN_SKIN_PARAMETER))
    else:
        log_radius = np.log(radius)[..., None]
        log_x = np.log(
            np.maximum(skin_parameter(radius, conductivity, frequency_hz), _MIN_SKIN_PARAMETER)
        )[..., None]
    log_c0, c3_ln10, c4_minus_c5 = _table_constants(table)
    x_pow_c2 = np.exp(table.c2 * log_x)
    log_c0_x = log_c0 + log_x
    offset = table.c1 * x_pow_c2 * log_c0_x + c3_ln10 + _LOG_MU0 + c4_minus_c5 * log_radius
    if not derivative:
        return offset, None
    # d/dlnX of c1 X^c2 ln(c0 X) = c1 X^c2 (c2 ln(c0 X) + 1)
    return offset, table.c1 * x_pow_c2 * (table.c2 * log_c0_x + 1.0)


_LOG_MU0 = np.log(MU0)
_TABLE_CONSTANTS: dict[int, tuple] = {}


def _table_constants(table: CanonicalCoefficients) -> tuple:
    """ln c0, c3 ln 10 and c4 - c5 of a set (the same numbers as computed in place, once)."""
    entry = _TABLE_CONSTANTS.get(id(table))
    if entry is None or entry[0] is not table:
        if len(_TABLE_CONSTANTS) >= 64:
            _TABLE_CONSTANTS.clear()
        entry = (table, (np.log(table.c0), table.c3 * LN10, table.c4 - table.c5))
        _TABLE_CONSTANTS[id(table)] = entry
    return entry[1]


def magnitudes_from_log_offsets(offset, distance, table: CanonicalCoefficients) -> np.ndarray:
    """exp(offset - c4 ln d) for one sphere's offset (5,), capped as ``log_canonical_magnitudes``:
    shape (len(d), 5)."""
    log_magnitude = offset - table.c4 * np.log(distance)[:, None]
    return np.exp(np.minimum(log_magnitude, _MAX_LOG_MAGNITUDE))


def log_canonical_magnitudes(
    distance, radius, conductivity, frequency_hz, table: CanonicalCoefficients
):
    """Core of Eq. 1 in log space; see ``canonical_magnitudes_per_dipole_squared``."""
    offset, dlog_dlogx = log_magnitude_offsets(radius, conductivity, frequency_hz, table)
    log_magnitude = offset - table.c4 * np.log(distance)[..., None]
    return np.minimum(log_magnitude, _MAX_LOG_MAGNITUDE), dlog_dlogx


def canonical_magnitudes_per_dipole_squared(
    distance, radius, conductivity, frequency_hz, coefficients: CanonicalCoefficients
) -> np.ndarray:
    """The five Eq. 1 magnitudes for m = 1 A m^2, shape (..., 5), in ``COMPONENTS`` order.

    Multiply by m^2 for a dipole of strength m.  Preconditions (not checked): positive, finite
    inputs that broadcast together; ``coefficients`` a ``CanonicalCoefficients``.
    """
    log_magnitude, _ = log_canonical_magnitudes(
        distance, radius, conductivity, frequency_hz, coefficients
    )
    return np.exp(log_magnitude)


def canonical_magnitudes(
    dipole_strength,
    distance,
    radius,
    conductivity,
    *,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    coefficients: CoefficientSet | CanonicalCoefficients = "fea",
) -> np.ndarray:
    """Eq. 1 for all five Table 1 rows, validated, shape (..., 5) in ``COMPONENTS`` order (N, N m)."""
    table = coefficient_set(coefficients)
    dipole_strength, radius, conductivity, frequency_hz = _checked_parameters(
        dipole_strength, radius, conductivity, frequency_hz
    )
    distance = as_positive_array("distance", distance)
    check_magnitude("distance", distance, LENGTH_RANGE[1], LENGTH_RANGE[0])
    per_m2 = canonical_magnitudes_per_dipole_squared(
        distance, radius, conductivity, frequency_hz, table
    )
    return np.square(dipole_strength)[..., None] * per_m2


# ---------------------------------------------------------------------------------------------
# Eqs. 2-16: the continuous-in-position model.
# ---------------------------------------------------------------------------------------------


def omega_hat_from_angles(psi, xi) -> np.ndarray:
    """Eq. 8: rotation axis from polar angle psi (from +z) and azimuth xi (about z, from +x)."""
    if np.ndim(psi) == 0 and np.ndim(xi) == 0:  # one axis (every control step): plain floats
        sin_psi = math.sin(float(psi))
        return np.array(
            [sin_psi * math.cos(float(xi)), sin_psi * math.sin(float(xi)), math.cos(float(psi))]
        )
    psi = np.asarray(psi, dtype=float)
    xi = np.asarray(xi, dtype=float)
    sin_psi = np.sin(psi)
    return np.stack([sin_psi * np.cos(xi), sin_psi * np.sin(xi), np.cos(psi)], axis=-1)


def angles_from_omega_hat(omega_hat) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of Eq. 8: (psi in [0, pi], xi in [-pi, pi]) of a (not necessarily unit) axis."""
    omega_hat = np.asarray(omega_hat, dtype=float)
    planar = np.hypot(omega_hat[..., 0], omega_hat[..., 1])
    return np.arctan2(planar, omega_hat[..., 2]), np.arctan2(omega_hat[..., 1], omega_hat[..., 0])


def spherical_components(theta, magnitudes) -> np.ndarray:
    """Eqs. 2-7: (f_rho, f_theta, f_phi, tau_rho, tau_theta, tau_phi) at polar angle theta.

    ``magnitudes`` (..., 5) are the Eq. 1 values in ``COMPONENTS`` order; theta broadcasts against
    their leading axes.
    """
    theta = np.asarray(theta, dtype=float)
    m = np.asarray(magnitudes, dtype=float)
    f0, t0, f90, fphi, ttheta = (m[..., k] for k in range(5))
    f_rho = -0.5 * (f90 - f0) * np.cos(2.0 * theta) + 0.5 * (f90 + f0)  # Eq. 2
    f_theta = np.zeros_like(f_rho)  # Eq. 3
    f_phi = fphi * np.sin(theta)  # Eq. 4
    tau_rho = t0 * np.cos(theta)  # Eq. 5
    tau_theta = ttheta * np.sin(theta)  # Eq. 6
    tau_phi = np.zeros_like(f_rho)  # Eq. 7
    return np.stack([f_rho, f_theta, f_phi, tau_rho, tau_theta, tau_phi], axis=-1)


def cross(a, b):
    """a x b over the last axis; explicit components are faster than np.cross on small arrays."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def wrench_basis(rho_hat, omega_hat) -> np.ndarray:
    """B of ``w = B @ M``: the wrench per unit of each canonical magnitude, shape (..., 6, 5).

    Preconditions (not checked): ``rho_hat`` and ``omega_hat`` unit 3-vectors (broadcastable).
    Columns: F0 -> c^2 rho_hat;  T0 -> c rho_hat (torque);  F90 -> (1 - c^2) rho_hat;
    Fphi -> omega_hat x rho_hat;  Ttheta -> c rho_hat - omega_hat (torque).
    """
    rho_hat, omega_hat = np.broadcast_arrays(
        np.asarray(rho_hat, dtype=float), np.asarray(omega_hat, dtype=float)
    )
    from eddy_drake.physics.wrench_kernels import wrench_basis_rows  # numba, on first use only

    basis = np.empty(rho_hat.shape[:-1] + (6, 5))
    wrench_basis_rows(
        np.ascontiguousarray(rho_hat.reshape(-1, 3)),
        np.ascontiguousarray(omega_hat.reshape(-1, 3)),
        basis.reshape(-1, 6, 5),
    )
    return basis


def wrench_from_magnitudes(rho_hat, omega_hat, magnitudes) -> np.ndarray:
    """Eqs. 2-16 in world frame: [f; tau] (..., 6) from unit rho_hat, unit omega_hat, Eq. 1 values.

    Preconditions (not checked): unit vectors; ``magnitudes`` (..., 5) in ``COMPONENTS`` order.
    """
    rho_hat = np.asarray(rho_hat, dtype=float)
    omega_hat = np.asarray(omega_hat, dtype=float)
    m = np.asarray(magnitudes, dtype=float)
    cos_theta = np.sum(rho_hat * omega_hat, axis=-1, keepdims=True)
    f0, t0, f90, fphi, ttheta = (m[..., k : k + 1] for k in range(5))
    force = (f90 - (f90 - f0) * cos_theta**2) * rho_hat + fphi * cross(omega_hat, rho_hat)
    torque = (t0 + ttheta) * cos_theta * rho_hat - ttheta * omega_hat
    return np.concatenate(np.broadcast_arrays(force, torque), axis=-1)


def _unit_and_norm(rho):
    distance = np.linalg.norm(rho, axis=-1)
    return rho / distance[..., None], distance


def sphere_wrench(
    rho,
    omega_hat,
    dipole_strength,
    radius,
    conductivity,
    *,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    coefficients: CoefficientSet | CanonicalCoefficients = "fea",
) -> np.ndarray:
    """Eddy-current wrench on a sphere from one rotating dipole (Eqs. 1-16), broadcasting.

    Args:
        rho: (..., 3) displacement from the source centre to the sphere centre, m.
        omega_hat: (..., 3) rotation axis of the dipole (normalised here).
        dipole_strength: m, A m^2 (>= 0).
        radius: sphere radius r, m.
        conductivity: sigma, S/m.
        frequency_hz: rotation frequency omega, Hz (as in Eq. 1).
        coefficients: "fea" or "experiment" (Table 1).

    Returns:
        (..., 6) [fx, fy, fz, tau_x, tau_y, tau_z] (N, N m) at the sphere centre, in the frame of rho.

    Raises:
        ValueError: naming the argument, for non-finite, non-positive (m: negative) values, a zero
            axis, or a sphere centre not outside the source (|rho| <= r).
    """
    table = coefficient_set(coefficients)
    rho, omega_hat, m, radius, conductivity, frequency_hz = _validated_inputs(
        rho, omega_hat, dipole_strength, radius, conductivity, frequency_hz
    )
    rho_hat, distance = _unit_and_norm(rho)
    per_m2 = canonical_magnitudes_per_dipole_squared(
        distance, radius, conductivity, frequency_hz, table
    )
    return np.square(m)[..., None] * wrench_from_magnitudes(rho_hat, omega_hat, per_m2)


# ---------------------------------------------------------------------------------------------
# Derivatives.
# ---------------------------------------------------------------------------------------------


def _cross_matrix(v):
    """[v]x with [v]x a = v x a, shape (..., 3, 3)."""
    zero = np.zeros_like(v[..., 0])
    return np.stack(
        [
            np.stack([zero, -v[..., 2], v[..., 1]], axis=-1),
            np.stack([v[..., 2], zero, -v[..., 0]], axis=-1),
            np.stack([-v[..., 1], v[..., 0], zero], axis=-1),
        ],
        axis=-2,
    )


def wrench_axis_jacobian(rho_hat, omega_hat, magnitudes) -> np.ndarray:
    """d w / d omega_hat (..., 6, 3) of ``wrench_from_magnitudes`` with rho and M held fixed.

    df/domega = -2 (F90 - F0) c rho rho^T - Fphi [rho]x ;  dtau/domega = (T0 + Ttheta) rho rho^T - Ttheta I
    """
    rho_hat = np.asarray(rho_hat, dtype=float)
    omega_hat = np.asarray(omega_hat, dtype=float)
    m = np.asarray(magnitudes, dtype=float)
    cos_theta = np.sum(rho_hat * omega_hat, axis=-1)[..., None, None]
    f0, t0, f90, fphi, ttheta = (m[..., k, None, None] for k in range(5))
    outer = rho_hat[..., :, None] * rho_hat[..., None, :]
    force_jac = -2.0 * (f90 - f0) * cos_theta * outer - fphi * _cross_matrix(rho_hat)
    torque_jac = (t0 + ttheta) * outer - ttheta * np.eye(3)
    return np.concatenate(np.broadcast_arrays(force_jac, torque_jac), axis=-2)


def omega_hat_angle_jacobian(psi, xi) -> np.ndarray:
    """d omega_hat / d(psi, xi) of Eq. 8, shape (..., 3, 2)."""
    psi = np.asarray(psi, dtype=float)
    xi = np.asarray(xi, dtype=float)
    sp, cp, sx, cx = np.sin(psi), np.cos(psi), np.sin(xi), np.cos(xi)
    d_psi = np.stack([cp * cx, cp * sx, -sp], axis=-1)
    d_xi = np.stack([-sp * sx, sp * cx, np.zeros_like(sp)], axis=-1)
    return np.stack([d_psi, d_xi], axis=-1)


def sphere_wrench_control_jacobian(
    rho,
    dipole_strength,
    psi,
    xi,
    radius,
    conductivity,
    *,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    coefficients: CoefficientSet | CanonicalCoefficients = "fea",
) -> tuple[np.ndarray, np.ndarray]:
    """Wrench and its Jacobian with respect to the controls (m, psi, xi) of Eq. 8.

    Returns:
        (wrench (..., 6), jacobian (..., 6, 3)) with columns d/dm, d/dpsi, d/dxi.
    """
    table = coefficient_set(coefficients)
    psi = as_finite_array("psi", psi)
    xi = as_finite_array("xi", xi)
    omega_hat = omega_hat_from_angles(psi, xi)
    rho, omega_hat, m, radius, conductivity, frequency_hz = _validated_inputs(
        rho, omega_hat, dipole_strength, radius, conductivity, frequency_hz
    )
    rho_hat, distance = _unit_and_norm(rho)
    per_m2 = canonical_magnitudes_per_dipole_squared(
        distance, radius, conductivity, frequency_hz, table
    )
    unit_wrench = wrench_from_magnitudes(rho_hat, omega_hat, per_m2)
    m2 = np.square(m)[..., None]
    wrench = m2 * unit_wrench
    d_axis = wrench_axis_jacobian(rho_hat, omega_hat, per_m2) @ omega_hat_angle_jacobian(psi, xi)
    d_m = 2.0 * np.asarray(m)[..., None] * unit_wrench
    d_angles = m2[..., None] * d_axis
    leading = np.broadcast_shapes(d_m.shape[:-1], d_angles.shape[:-2])
    jacobian = np.concatenate(
        [
            np.broadcast_to(d_m[..., None], leading + (6, 1)),
            np.broadcast_to(d_angles, leading + (6, 2)),
        ],
        axis=-1,
    )
    return wrench, jacobian


def sphere_wrench_parameter_jacobian(
    rho,
    omega_hat,
    dipole_strength,
    radius,
    conductivity,
    *,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    coefficients: CoefficientSet | CanonicalCoefficients = "fea",
) -> tuple[np.ndarray, np.ndarray]:
    """Wrench and its Jacobian with respect to the object parameters (r, sigma).

    From Eq. 1 in log space: dlnM/dlnr = 2 G + c4 - c5 and dlnM/dlnsigma = G with
    G = c1 X^c2 (c2 ln(c0 X) + 1), and w = B(rho_hat, omega_hat) @ M.

    Returns:
        (wrench (..., 6), jacobian (..., 6, 2)) with columns d/dr (N/m, N) and d/dsigma.
    """
    table = coefficient_set(coefficients)
    rho, omega_hat, m, radius, conductivity, frequency_hz = _validated_inputs(
        rho, omega_hat, dipole_strength, radius, conductivity, frequency_hz
    )
    return parameter_jacobian_unchecked(
        rho, omega_hat, m, radius, conductivity, frequency_hz, table
    )


def parameter_jacobian_unchecked(rho, omega_hat, m, radius, conductivity, frequency_hz, table):
    """Hot-path version of ``sphere_wrench_parameter_jacobian`` (no validation, unit omega_hat)."""
    rho_hat, distance = _unit_and_norm(np.asarray(rho, dtype=float))
    log_magnitude, dlog_dlogx = log_canonical_magnitudes(
        distance, radius, conductivity, frequency_hz, table
    )
    m2 = np.square(np.asarray(m, dtype=float))[..., None]
    magnitudes = m2 * np.exp(log_magnitude)
    radius = np.asarray(radius, dtype=float)[..., None]
    conductivity = np.asarray(conductivity, dtype=float)[..., None]
    d_radius = magnitudes * (2.0 * dlog_dlogx + table.c4 - table.c5) / radius
    d_conductivity = magnitudes * dlog_dlogx / conductivity
    basis = wrench_basis(rho_hat, omega_hat)
    wrench = np.einsum("...ij,...j->...i", basis, magnitudes)
    jacobian = np.stack(
        [
            np.einsum("...ij,...j->...i", basis, d_radius),
            np.einsum("...ij,...j->...i", basis, d_conductivity),
        ],
        axis=-1,
    )
    return wrench, jacobian


# ---------------------------------------------------------------------------------------------
# The Pham-2021 discrete-position model (baseline).
# ---------------------------------------------------------------------------------------------

#: Canonical polar angles of Pham et al. (2021), in the order used by ``discrete_omega_hat``.
DISCRETE_THETAS_DEG = (0.0, 90.0, 180.0)


def discrete_omega_hat(rho, mode, azimuth=0.0) -> np.ndarray:
    """Rotation axis that puts the sphere at a canonical position of Pham et al. (2021).

    Args:
        rho: (..., 3) source-to-sphere displacement.
        mode: 0 (theta = 0: omega_hat = rho_hat), 1 (theta = 90 deg: omega_hat in the plane
            orthogonal to rho at angle ``azimuth``), 2 (theta = 180 deg: omega_hat = -rho_hat).
        azimuth: angle in that plane for mode 1, rad, measured from ``perpendicular_basis``'s e1.
    """
    rho = np.asarray(rho, dtype=float)
    rho_hat = rho / np.linalg.norm(rho, axis=-1, keepdims=True)
    mode = np.asarray(mode)
    e1, e2 = perpendicular_basis(rho_hat)
    azimuth = np.asarray(azimuth, dtype=float)[..., None]
    in_plane = np.cos(azimuth) * e1 + np.sin(azimuth) * e2
    on_axis = np.where((mode == 2)[..., None], -rho_hat, rho_hat)
    return np.where((mode == 1)[..., None], in_plane, on_axis)


def sphere_wrench_discrete(
    rho,
    mode,
    azimuth,
    dipole_strength,
    radius,
    conductivity,
    *,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    coefficients: CoefficientSet | CanonicalCoefficients = "fea",
) -> np.ndarray:
    """Wrench of the Pham-2021 model: ``sphere_wrench`` with theta restricted to 0, 90 or 180 deg.

    At these angles the continuous model reduces exactly to Pham et al.'s canonical-position model
    (Eqs. 11-12 on the axis; f_rho, f_phi and tau_theta at 90 degrees), so the baseline differs from
    the continuous policy only in the axes it may choose.
    """
    mode = np.asarray(mode)
    if not np.all(np.isin(mode, (0, 1, 2))):
        raise ValueError(f"mode: must be 0 (theta 0), 1 (theta 90) or 2 (theta 180); got {mode!r}")
    rho = as_vectors("rho", rho)
    omega_hat = discrete_omega_hat(rho, mode, as_finite_array("azimuth", azimuth))
    return sphere_wrench(
        rho,
        omega_hat,
        dipole_strength,
        radius,
        conductivity,
        frequency_hz=frequency_hz,
        coefficients=coefficients,
    )
