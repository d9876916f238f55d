"""Compiled evaluation of an FEM response (``fem.Response``): the world's wrench per object-source
pair in one pass.

The same arithmetic as ``Response.wrench_and_residual`` (module docstring of ``fem``): the point
dipoles' field B = mu0 / (4 pi) [3 d (m . d) / |d|^5 - m / |d|^3] at the fit points (body frame),
its mode coefficients d = U^T b (U the modes sampled at the points, orthonormal columns), the fit's
relative residual sqrt(|b|^2 - |d|^2) / |b|, and the time-averaged wrench
w_i = 1/2 Re sum_kl d_k F_ikl conj(d_l) turned to the world frame, fused so that no (Q, 3) or
(S, Q, 3) temporaries are made.  ``rotating_phasor`` is ``fem.phasors_from_rotating`` for one
source.

The forms enter as one real matrix each, T_i = Re F_i + Im F_i: with F = A + j B (A symmetric,
B antisymmetric, F Hermitian) and d = x + j y,

    Re(d^T F conj(d)) = x^T A x + y^T A y + 2 x^T B y = x^T T (x + y) + y^T T (y - x),

since x^T B x = y^T B y = 0 and x^T B y = -y^T B x: two multiply-adds per entry of one K x K
matrix (instead of three over two), no triangle to split (the loops stay vectorisable).  The
projection d = U^T b and the products T x, T y read their matrix row by row, four rows at a
time (each vector entry loaded once for four rows).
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
    projector,
    forms,
    floor,
    out,
):
    """World-frame [f, tau about the body origin] into ``out`` (6,); returns (the fit residual,
    the nearest source's distance from the body origin).

    A source closer to the origin than ``floor`` (m) is moved out radially to it (0: none is).

    position (3,), rotation (3, 3) world_R_body, sources (S, 3) world positions, phasors (S, 3)
    complex world dipole phasors, points (Q, 3) the fit points (body frame), projector (K, 3Q)
    U^T (column 3q + i: component i at point q), forms (6, K, K) T_i = Re F_i + Im F_i of the
    Hermitian forms [F; T] (module docstring).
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
    field_real, field_imag, total = _dipole_field(points, body_sources, moments_real, moments_imag)
    modes = projector.shape[0]
    x = np.empty(modes)
    y = np.empty(modes)
    _project(projector, field_real, field_imag, x, y)
    fitted = 0.0
    for k in range(modes):
        fitted += x[k] * x[k] + y[k] * y[k]
    residual = math.sqrt(max(total - fitted, 0.0) / total) if total > 0.0 else 0.0
    body = np.empty(6)
    form_x = np.empty(modes)
    form_y = np.empty(modes)
    for i in range(6):
        body[i] = 0.5 * _form(forms[i], x, y, form_x, form_y)
    for i in range(3):
        force = 0.0
        torque = 0.0
        for j in range(3):
            force += rotation[i, j] * body[j]
            torque += rotation[i, j] * body[3 + j]
        out[i] = force
        out[3 + i] = torque
    return residual, nearest


@numba.njit(cache=True)
def commands_wrench(
    position,
    rotation,
    source_positions,
    commands,
    frequency,
    points,
    projector,
    forms,
    floor,
    limit,
    out,
):
    """The world's wrench of the rotating sources at ``frequency`` added into ``out`` (6,), one
    source at a time: every active source (``commands`` (S, 5) rows [m, omega_hat, f_hz], m > 0)
    whose f_hz equals ``frequency``, its phasor (``rotating_phasor``) through ``response_wrench``
    (sources nearer than ``floor`` moved out to it).

    Returns (the last evaluated source's fit residual, its distance from the body origin); at the
    first source whose residual exceeds ``limit`` it stops, that source's wrench not added.
    (``next_frequency`` gives the frequencies to call it with.)
    """
    phasor = np.empty((1, 3), dtype=np.complex128)
    single = np.empty(6)
    residual = 0.0
    nearest = np.inf
    for s in range(commands.shape[0]):
        if not commands[s, 0] > 0.0 or commands[s, 4] != frequency:
            continue
        rotating_phasor(commands[s, 1:4], commands[s, 0], phasor[0])
        residual, nearest = response_wrench(
            position,
            rotation,
            source_positions[s : s + 1],
            phasor,
            points,
            projector,
            forms,
            floor,
            single,
        )
        if residual > limit:
            break
        for i in range(6):
            out[i] += single[i]
    return residual, nearest


@numba.njit(cache=True)
def next_frequency(commands, below):
    """(found, f): the least frequency above ``below`` of the active sources (``commands``
    rows [m, omega_hat, f_hz], m > 0), or the first active one that is not a positive finite
    number (the caller's checks name it); (False, 0.0) when there is none."""
    found = False
    least = 0.0
    for s in range(commands.shape[0]):
        if not commands[s, 0] > 0.0:
            continue
        frequency = commands[s, 4]
        if not (frequency > 0.0 and frequency < np.inf):
            return True, frequency
        if frequency > below and (not found or frequency < least):
            found = True
            least = frequency
    return found, least


@numba.njit(cache=True)
def dipole_terms(points, q, sources, s):
    """(d = x_q - s_s (3 scalars), 1 / |d|^3, 3 / |d|^5): the point dipole's kernel
    3 d (m . d) / |d|^5 - m / |d|^3 at fit point q of source s."""
    dx = points[q, 0] - sources[s, 0]
    dy = points[q, 1] - sources[s, 1]
    dz = points[q, 2] - sources[s, 2]
    r2 = dx * dx + dy * dy + dz * dz
    inv_r3 = 1.0 / (r2 * math.sqrt(r2))
    return dx, dy, dz, inv_r3, 3.0 * inv_r3 / r2


@numba.njit(cache=True, fastmath=True)
def _dipole_field(points, body_sources, moments_real, moments_imag):
    """(Re b (3Q,), Im b (3Q,), |b|^2) of the dipoles at ``body_sources`` at the fit points."""
    field_real = np.zeros(3 * points.shape[0])
    field_imag = np.zeros(3 * points.shape[0])
    for q in range(points.shape[0]):
        for s in range(body_sources.shape[0]):
            dx, dy, dz, inv_r3, scale = dipole_terms(points, q, body_sources, s)
            inv_r3 *= _FIELD_CONSTANT
            scale *= _FIELD_CONSTANT
            for moments, field in ((moments_real, field_real), (moments_imag, field_imag)):
                md = (moments[s, 0] * dx + moments[s, 1] * dy + moments[s, 2] * dz) * scale
                field[3 * q] += dx * md - moments[s, 0] * inv_r3
                field[3 * q + 1] += dy * md - moments[s, 1] * inv_r3
                field[3 * q + 2] += dz * md - moments[s, 2] * inv_r3
    total = 0.0
    for p in range(field_real.shape[0]):
        total += field_real[p] * field_real[p] + field_imag[p] * field_imag[p]
    return field_real, field_imag, total


@numba.njit(cache=True, fastmath=True)
def _project(projector, field_real, field_imag, x, y):
    """x = U^T Re b, y = U^T Im b: four rows of U^T per pass over the field (also T x, T y of
    a form)."""
    modes = projector.shape[0]
    rows = projector.shape[1]
    blocked = modes - modes % 4
    for k in range(0, blocked, 4):
        x0 = 0.0
        y0 = 0.0
        x1 = 0.0
        y1 = 0.0
        x2 = 0.0
        y2 = 0.0
        x3 = 0.0
        y3 = 0.0
        for p in range(rows):
            fr = field_real[p]
            fi = field_imag[p]
            u = projector[k, p]
            x0 += u * fr
            y0 += u * fi
            u = projector[k + 1, p]
            x1 += u * fr
            y1 += u * fi
            u = projector[k + 2, p]
            x2 += u * fr
            y2 += u * fi
            u = projector[k + 3, p]
            x3 += u * fr
            y3 += u * fi
        x[k] = x0
        y[k] = y0
        x[k + 1] = x1
        y[k + 1] = y1
        x[k + 2] = x2
        y[k + 2] = y2
        x[k + 3] = x3
        y[k + 3] = y3
    for k in range(blocked, modes):
        sx = 0.0
        sy = 0.0
        for p in range(rows):
            sx += projector[k, p] * field_real[p]
            sy += projector[k, p] * field_imag[p]
        x[k] = sx
        y[k] = sy


@numba.njit(cache=True, fastmath=True)
def _form(form, x, y, form_x, form_y):
    """Re(d^T F conj(d)) = x^T T (x + y) + y^T T (y - x) for T (K, K) (module docstring);
    ``form_x``, ``form_y`` (K,) take T x and T y."""
    _project(form, x, y, form_x, form_y)
    acc = 0.0
    for k in range(x.shape[0]):
        acc += x[k] * (form_x[k] + form_y[k]) + y[k] * (form_y[k] - form_x[k])
    return acc
