"""Compiled evaluation of an FEM response (``fem.Response``): the world's wrench per object-source
pair in one pass.

The same arithmetic as ``Response.wrench_and_residual`` (module docstring of ``fem``): the point
dipoles' field B = mu0 / (4 pi) [3 d (m . d) / |d|^5 - m / |d|^3] at the fit points (body frame),
its mode coefficients d = U^T b (U the modes sampled at the points, orthonormal columns), the fit's
relative residual sqrt(|b|^2 - |d|^2) / |b|, and the time-averaged wrench
w_i = 1/2 Re sum_kl d_k F_ikl conj(d_l) turned to the world frame, fused so that no (Q, 3) or
(S, Q, 3) temporaries are made: the numpy path's cost is its temporaries and calls, not its
arithmetic.  ``rotating_phasor`` is ``fem.phasors_from_rotating`` for one source.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_FIELD_CONSTANT = 1e-7  # mu0 / (4 pi), T m / A


@numba.njit(cache=True)
def rotating_phasor(omega_hat, dipole_strength, out):
    """M = m (u - j v) (``fem.phasors_from_rotating``: the same u, v) into ``out`` (3,) complex."""
    norm = math.sqrt(omega_hat[0] ** 2 + omega_hat[1] ** 2 + omega_hat[2] ** 2)
    wx, wy, wz = omega_hat[0] / norm, omega_hat[1] / norm, omega_hat[2] / norm
    if abs(wx) < 0.9:  # helper x: u = x cross w
        ux, uy, uz = 0.0, -wz, wy
    else:  # helper y: u = y cross w
        ux, uy, uz = wz, 0.0, -wx
    length = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / length, uy / length, uz / length
    vx, vy, vz = wy * uz - wz * uy, wz * ux - wx * uz, wx * uy - wy * ux
    out[0] = dipole_strength * complex(ux, -vx)
    out[1] = dipole_strength * complex(uy, -vy)
    out[2] = dipole_strength * complex(uz, -vz)


@numba.njit(cache=True, fastmath=True)
def response_wrench(
    position,
    rotation,
    sources,
    phasors,
    points,
    modes_at_points,
    forms_real,
    forms_imag,
    floor,
    out,
):
    """World-frame [f, tau about the body origin] into ``out`` (6,); returns (the fit residual,
    the nearest source's distance from the body origin).

    A source closer to the origin than ``floor`` (m) is moved out radially to it (0: none is).

    position (3,), rotation (3, 3) world_R_body, sources (S, 3) world positions, phasors (S, 3)
    complex world dipole phasors, points (Q, 3) the fit points (body frame), modes_at_points
    (3Q, K) U (row 3q + i: component i at point q), forms_real / forms_imag (6, K, K) the real
    (symmetric) and imaginary (antisymmetric) parts A, B of the Hermitian forms [F; T].  With
    d = x + j y, Re(d^T (A + j B) conj(d)) = x^T A x + y^T A y + 2 x^T B y: real arithmetic only.
    """
    count = sources.shape[0]
    body_sources = np.empty((count, 3))
    moments_real = np.empty((count, 3))
    moments_imag = np.empty((count, 3))
    nearest = np.inf
    for s in range(count):
        lx = sources[s, 0] - position[0]
        ly = sources[s, 1] - position[1]
        lz = sources[s, 2] - position[2]
        distance = math.sqrt(lx * lx + ly * ly + lz * lz)
        nearest = min(nearest, distance)
        stretch = floor / max(distance, 1e-12 * floor) if distance < floor else 1.0
        world_lever = (lx * stretch, ly * stretch, lz * stretch)
        for j in range(3):
            lever = 0.0
            real = 0.0
            imag = 0.0
            for i in range(3):
                lever += world_lever[i] * rotation[i, j]
                real += phasors[s, i].real * rotation[i, j]
                imag += phasors[s, i].imag * rotation[i, j]
            body_sources[s, j] = lever
            moments_real[s, j] = real
            moments_imag[s, j] = imag
    modes = modes_at_points.shape[1]
    x = np.zeros(modes)
    y = np.zeros(modes)
    total = 0.0
    field_real = np.empty(3)
    field_imag = np.empty(3)
    for q in range(points.shape[0]):
        field_real[:] = 0.0
        field_imag[:] = 0.0
        for s in range(count):
            dx = points[q, 0] - body_sources[s, 0]
            dy = points[q, 1] - body_sources[s, 1]
            dz = points[q, 2] - body_sources[s, 2]
            r2 = dx * dx + dy * dy + dz * dz
            inv_r3 = _FIELD_CONSTANT / (r2 * math.sqrt(r2))
            scale = 3.0 * inv_r3 / r2
            for part, field in ((moments_real, field_real), (moments_imag, field_imag)):
                md = (part[s, 0] * dx + part[s, 1] * dy + part[s, 2] * dz) * scale
                field[0] += dx * md - part[s, 0] * inv_r3
                field[1] += dy * md - part[s, 1] * inv_r3
                field[2] += dz * md - part[s, 2] * inv_r3
        for i in range(3):
            fr = field_real[i]
            fi = field_imag[i]
            total += fr * fr + fi * fi
            row = 3 * q + i
            for k in range(modes):
                u = modes_at_points[row, k]
                x[k] += u * fr
                y[k] += u * fi
    fitted = 0.0
    for k in range(modes):
        fitted += x[k] * x[k] + y[k] * y[k]
    residual = math.sqrt(max(total - fitted, 0.0) / total) if total > 0.0 else 0.0
    body = np.zeros(6)
    for i in range(6):
        acc = 0.0
        for k in range(modes):
            ax = 0.0
            ay = 0.0
            by = 0.0
            for m in range(modes):
                a = forms_real[i, k, m]
                ax += a * x[m]
                ay += a * y[m]
                by += forms_imag[i, k, m] * y[m]
            acc += x[k] * (ax + 2.0 * by) + y[k] * ay
        body[i] = 0.5 * acc
    for i in range(3):
        force = 0.0
        torque = 0.0
        for j in range(3):
            force += rotation[i, j] * body[j]
            torque += rotation[i, j] * body[3 + j]
        out[i] = force
        out[3 + i] = torque
    return residual, nearest
