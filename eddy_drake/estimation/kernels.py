"""Compiled kernels (numba) of the identification's losses: Eq. 1 at unit distance, Eq. 19,
Eqs. 20-21 summed over a batch, Eq. 25, and the preparation of a batch.

Why this is fast: Eq. 1 depends on the distance only through the factor (rho/r)^-c4, so each of the
five canonical magnitudes of sample k factors as ``m_k^2 d_k^-c4_j E_j(r, sigma)`` where E_j is the
magnitude at unit distance and unit dipole.  The wrench is therefore ``w_k = G_k @ E(lambda)`` with
a parameter-free (6, 5) matrix G_k (the Eqs. 2-16 basis scaled by m^2 d^-c4) built once per batch
(``_prepare_rows``).  A loss evaluation costs one Eq. 1 call on five numbers plus a (P, 6, 5)
product, whatever the batch (``_unit_loss``, ``_unit_objective``).  E and dE/dlambda come from the
model's own log-space Eq. 1, so the identification cannot drift from the simulator's wrench model
(the tests check both against ``parameter_jacobian_unchecked``).  Eq. 1 and Eq. 19 of one sphere are
compiled copies of ``wrench_model``'s and ``objects``' formulas, checked against them in
tests/common/test_fast_paths.py.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from eddy_drake.estimation.data import DENSITY_SCALE, SIGMA_SCALE, _usable_pair_indices
from eddy_drake.physics import wrench_model
from eddy_drake.physics.dynamics import _drag_rows
from eddy_drake.physics.objects import sphere_mass_diagonal_one
from eddy_drake.physics.sphere_dipole import MU0
from eddy_drake.physics.wrench_kernels import wrench_basis_rows


@numba.njit(cache=True)
def _horizon_starts(pairs, horizon, out):
    """Windows of ``horizon`` consecutive pairs with no dropped pair inside: their first indices
    into ``pairs`` into out; returns their count."""
    count = 0
    for s in range(pairs.shape[0] - horizon + 1):
        if pairs[s + horizon - 1] - pairs[s] == horizon - 1:
            out[count] = s
            count += 1
    return count


@numba.njit(cache=True)
def _prepare_rows(
    positions,
    velocities,
    sources,
    axes,
    dipoles,
    valid,
    command_valid,
    finite_extra,
    dt,
    settings,
    arrays,
):
    """``prepare_batch`` of one-source commands into ``arrays`` (``losses._batch_arrays``: scratch
    pairs of K - 1 indices, basis (>= P, 6, 5), accelerations and drag (>= P, 6)); returns P, the
    rows filled.  ``settings``: ``losses._row_settings`` of the spec (c4, drag, horizon)."""
    c4, drag_parameters, horizon = settings
    pairs, basis, accelerations, drag = arrays
    count = _usable_pair_indices(
        positions, velocities, sources, axes, dipoles, valid, command_valid, finite_extra, pairs
    )
    _pair_rows(
        positions, velocities, sources, axes, dipoles, pairs[:count], c4, dt, basis, accelerations
    )
    for p in range(count):
        if drag_parameters[0] > 0.0:
            k = pairs[p]
            _drag_rows(
                velocities[k : k + 1],
                drag_parameters[1],
                drag_parameters[2],
                drag_parameters[3],
                drag_parameters[4],
                drag[p : p + 1],
            )
        else:
            drag[p, :] = 0.0
    if horizon <= 1 or count == 0:
        return count
    # In place: window s reads rows starts[s] >= s onwards and is written to row s.
    starts = np.empty(count, dtype=np.int64)
    windows = _horizon_starts(pairs[:count], horizon, starts)
    flat_basis = basis.reshape(basis.shape[0], -1)
    _window_means(flat_basis, starts[:windows], horizon, flat_basis)
    _window_means(accelerations, starts[:windows], horizon, accelerations)
    _window_means(drag, starts[:windows], horizon, drag)
    return windows


@numba.njit(cache=True)
def _window_means(values, starts, horizon, out):
    """out[s] = mean of values[starts[s] : starts[s] + horizon] (rows of (P, m)); out may be
    values itself (row s is written after every window reading it)."""
    for s in range(starts.shape[0]):
        for c in range(values.shape[1]):
            total = 0.0
            for k in range(starts[s], starts[s] + horizon):
                total += values[k, c]
            out[s, c] = total / horizon


@numba.njit(cache=True)
def _pair_rows(positions, velocities, sources, axes, dipoles, pairs, c4, dt, basis, accelerations):
    """Per usable pair k: Eq. 2-16's basis (``wrench_model._wrench_basis_rows``) times m^2 d^-c4
    (Eq. 1's distance and dipole part) into basis (P, 6, 5), and (v[k+1] - v[k]) / dt into
    accelerations (P, 6)."""
    rho_hat = np.empty((1, 3))
    omega_hat = np.empty((1, 3))
    row = np.empty((1, 6, 5))
    for p in range(pairs.shape[0]):
        k = pairs[p]
        squared_distance = 0.0
        squared_axis = 0.0
        for a in range(3):
            rho_hat[0, a] = positions[k, a] - sources[k, a]
            squared_distance += rho_hat[0, a] * rho_hat[0, a]
            squared_axis += axes[k, a] * axes[k, a]
        distance, axis_norm = math.sqrt(squared_distance), math.sqrt(squared_axis)
        for a in range(3):
            rho_hat[0, a] /= distance
            omega_hat[0, a] = axes[k, a] / axis_norm
        wrench_basis_rows(rho_hat, omega_hat, row)
        log_inverse_distance = -0.5 * math.log(squared_distance)
        for j in range(5):
            scale = dipoles[k] * dipoles[k] * math.exp(log_inverse_distance * c4[j])
            for i in range(6):
                basis[p, i, j] = row[0, i, j] * scale
        for i in range(6):
            accelerations[p, i] = (velocities[k + 1, i] - velocities[k, i]) / dt


_LOG_MU0 = float(np.log(MU0))


_LN10 = float(wrench_model.LN10)


_MU0 = float(MU0)


_MIN_SKIN_PARAMETER = wrench_model._MIN_SKIN_PARAMETER


_MAX_LOG_MAGNITUDE = wrench_model._MAX_LOG_MAGNITUDE


@numba.njit(cache=True)
def _unit_log_magnitudes_one(radius, conductivity, frequency_hz, rows, log_out, dlog_out):
    """``wrench_model.log_canonical_magnitudes(1.0, radius, conductivity, frequency_hz, table)``
    of one sphere, compiled, into log_out (5,) and dlog_out (5,); ``rows`` from
    ``data._unit_log_magnitude_rows``.  The formula of ``wrench_model.log_magnitude_offsets`` (a
    scalar fast path here because wrench_model stays free of numba; tests/common/test_fast_paths.py
    checks that they agree)."""
    skin = conductivity * _MU0 * frequency_hz * radius * radius
    log_radius, log_x = math.log(radius), math.log(max(skin, _MIN_SKIN_PARAMETER))
    for j in range(5):
        x_pow_c2 = math.exp(rows[2, j] * log_x)
        log_c0_x = rows[0, j] + log_x
        offset = (
            rows[1, j] * x_pow_c2 * log_c0_x
            + rows[3, j] * _LN10
            + _LOG_MU0
            + (rows[4, j] - rows[5, j]) * log_radius
        )
        log_out[j] = min(offset, _MAX_LOG_MAGNITUDE)  # ln d = 0 at unit distance
        dlog_out[j] = rows[1, j] * x_pow_c2 * (rows[2, j] * log_c0_x + 1.0)


@numba.njit(cache=True)
def _unit_magnitudes_into(z, rows, frequency_hz, values, d_values):
    """``unit_magnitudes`` into values (5,) and d_values (5, n) (zeros in the gamma column: the
    wrench does not depend on it); rows: ``_unit_log_magnitude_rows``."""
    radius = z[0]
    log_values, dlog_dlogx = np.empty(5), np.empty(5)
    # The model's log-space core returns dlnE/dlnX alongside lnE, which the public functions only
    # expose through the per-sample Jacobian (slower here).
    _unit_log_magnitudes_one(radius, z[1] / SIGMA_SCALE, frequency_hz, rows, log_values, dlog_dlogx)
    for j in range(5):
        values[j] = math.exp(log_values[j])
        d_values[j, 0] = values[j] * (2.0 * dlog_dlogx[j] + rows[4, j] - rows[5, j]) / radius
        d_values[j, 1] = values[j] * dlog_dlogx[j] / z[1]  # d/d(sigma * 1e-9)
        for c in range(2, d_values.shape[1]):
            d_values[j, c] = 0.0


@numba.njit(cache=True)
def _mass_diagonal(z, added_mass, fixed_density, mass, d_mass):
    """Eq. 19's M(lambda) (6,) with the added mass, and d M / d z (n, 6) into the outputs: r (row
    0) and, with n == 3, gamma (row 2; M_sphere is linear in gamma)."""
    n = z.shape[0]
    density = z[2] / DENSITY_SCALE if n == 3 else fixed_density
    sphere, d_sphere = np.empty(6), np.empty(6)
    sphere_mass_diagonal_one(z[0], density, sphere, d_sphere)
    d_mass[:] = 0.0
    for i in range(6):
        mass[i] = added_mass[i] + sphere[i]
        d_mass[0, i] = d_sphere[i]
    if n == 3:  # d M / d(gamma * 1e-5) = M_sphere(r, 1) / 1e-5
        sphere_mass_diagonal_one(z[0], 1.0, sphere, d_sphere)
        for i in range(6):
            d_mass[2, i] = sphere[i] / DENSITY_SCALE


@numba.njit(cache=True)
def _unit_loss(z, fit, sphere, derivatives, gradient, hessian):
    """``_evaluate`` of a one-source batch in one compiled call: the value, and with
    ``derivatives`` the gradient and Gauss-Newton Hessian into the outputs.  ``fit``:
    ``losses._fit_inputs``; ``sphere``: ``losses._sphere_inputs``."""
    added_mass, fixed_density, rows, frequency_hz = sphere
    n = z.shape[0]
    magnitudes, d_magnitudes = np.empty(5), np.empty((5, n))
    _unit_magnitudes_into(z, rows, frequency_hz, magnitudes, d_magnitudes)
    mass, d_mass = np.empty(6), np.empty((n, 6))
    _mass_diagonal(z, added_mass, fixed_density, mass, d_mass)
    if not derivatives:
        return _loss_value(fit, magnitudes, mass)
    return _loss_derivatives(fit, magnitudes, d_magnitudes, mass, d_mass, gradient, hessian)


@numba.njit(cache=True)
def _residual_row(fit, magnitudes, mass, p, residual, total):
    """residual (6,) of pair p (Eq. 20: a - (w + drag) / M; Eq. 21: M a - (w + drag)) and
    total (6,) = w + drag, with w = basis[p] @ magnitudes."""
    basis, accelerations, drag, _, acceleration_loss = fit
    for i in range(6):
        wrench = 0.0
        for j in range(basis.shape[2]):
            wrench += basis[p, i, j] * magnitudes[j]
        total[i] = wrench + drag[p, i]
        if acceleration_loss:
            residual[i] = accelerations[p, i] - total[i] / mass[i]
        else:
            residual[i] = mass[i] * accelerations[p, i] - total[i]


@numba.njit(cache=True)
def _loss_value(fit, magnitudes, mass):
    """sum_p residual_p^T W residual_p (``_residual_row``)."""
    basis, _, _, weights, _ = fit
    residual = np.empty(6)
    total = np.empty(6)
    value = 0.0
    for p in range(basis.shape[0]):
        _residual_row(fit, magnitudes, mass, p, residual, total)
        for i in range(6):
            value += weights[i] * residual[i] * residual[i]
    return value


@numba.njit(cache=True)
def _loss_derivatives(fit, magnitudes, d_magnitudes, mass, d_mass, gradient, hessian):
    """The loss, its gradient (n,) and Gauss-Newton Hessian (n, n) w.r.t. z into the outputs:
    d residual / d z = -(basis @ dE/dz) (/ M) plus the mass's own dependence (d_mass (n, 6), rows
    of zeros for the parameters M does not depend on)."""
    basis, accelerations, _, weights, acceleration_loss = fit
    n = gradient.shape[0]
    residual = np.empty(6)
    total = np.empty(6)
    d_residual = np.empty((6, n))
    gradient[:] = 0.0
    hessian[:] = 0.0
    value = 0.0
    for p in range(basis.shape[0]):
        _residual_row(fit, magnitudes, mass, p, residual, total)
        for i in range(6):
            for c in range(n):
                d_wrench = 0.0
                for j in range(basis.shape[2]):
                    d_wrench += basis[p, i, j] * d_magnitudes[j, c]
                if acceleration_loss:
                    d_residual[i, c] = -d_wrench / mass[i] + total[i] * d_mass[c, i] / (
                        mass[i] * mass[i]
                    )
                else:
                    d_residual[i, c] = -d_wrench + accelerations[p, i] * d_mass[c, i]
            weighted = weights[i] * residual[i]
            value += weighted * residual[i]
            for c in range(n):
                gradient[c] += 2.0 * weighted * d_residual[i, c]
                for d in range(n):
                    hessian[c, d] += 2.0 * weights[i] * d_residual[i, c] * d_residual[i, d]
    return value


@numba.njit(cache=True)
def _prior_value(z, center, weight):
    """weight ||z - z_p||^2 (Eq. 25, scaled variables)."""
    total = 0.0
    for i in range(z.shape[0]):
        total += (z[i] - center[i]) * (z[i] - center[i])
    return weight * total


@numba.njit(cache=True)
def _add_prior(z, center, weight, value, gradient, hessian):
    """Adds weight times Eq. 25 to the gradient and Hessian in place; returns value plus it."""
    for i in range(z.shape[0]):
        gradient[i] += 2.0 * weight * (z[i] - center[i])
        hessian[i, i] += 2.0 * weight
    return value + _prior_value(z, center, weight)


@numba.njit(cache=True)
def _unit_objective(z, fit, sphere, center, prior_weight, gradient, hessian, data_hessian):
    """``_objective_terms`` of a one-source batch: the data loss (``_unit_loss``) plus the prior."""
    # np.bool_: a literal True would be a second specialisation (numba types literals apart).
    value = _unit_loss(z, fit, sphere, np.bool_(True), gradient, data_hessian)
    hessian[:, :] = data_hessian
    return _add_prior(z, center, prior_weight, value, gradient, hessian)
