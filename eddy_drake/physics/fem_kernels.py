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
projection d = U^T b and the products T x, T y (the six T_i stacked, one pass) read their
matrix row by row, four rows at a time (each vector entry loaded once for four rows).  The
evaluation's cost is the streaming of U^T and T once per source: they may be stored in float32
(``fem.Response.compiled_arrays`` does), and then the field is rounded to float32 and the
products U^T b, T x, T y are summed in float32 lanes; |b|^2, |d|^2 (the residual) and the
quadratic forms' final sums stay float64.  The fit points and U^T's columns are component-major
so that the field's loop runs with unit stride.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from eddy_drake.common.layouts import DIPOLE_COMMAND_WIDTH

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
    complex world dipole phasors, points (3, Q) the fit points (body frame), projector (K, 3Q)
    U^T (column i Q + q: component i at point q), forms (6K, K) the stacked
    T_i = Re F_i + Im F_i of the Hermitian forms [F; T] (module docstring); the projector and the
    forms float64 or float32 (``fem.Response.compiled_arrays``; module docstring).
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
    field_real = np.empty(3 * points.shape[1], dtype=projector.dtype)
    field_imag = np.empty(3 * points.shape[1], dtype=projector.dtype)
    total = _dipole_field(points, body_sources, moments_real, moments_imag, field_real, field_imag)
    modes = projector.shape[0]
    x = np.empty(modes, dtype=projector.dtype)
    y = np.empty(modes, dtype=projector.dtype)
    _rows_times(projector, field_real, field_imag, x, y)
    fitted = 0.0
    for k in range(modes):
        fitted += float(x[k]) * float(x[k]) + float(y[k]) * float(y[k])
    residual = math.sqrt(max(total - fitted, 0.0) / total) if total > 0.0 else 0.0
    # T x and T y of all six forms in one pass over their stacked rows.
    form_x = np.empty(6 * modes, dtype=forms.dtype)
    form_y = np.empty(6 * modes, dtype=forms.dtype)
    _rows_times(forms, x, y, form_x, form_y)
    body = np.empty(6)
    for i in range(6):
        acc = 0.0
        for k in range(modes):
            tx = float(form_x[i * modes + k])
            ty = float(form_y[i * modes + k])
            acc += float(x[k]) * (tx + ty) + float(y[k]) * (ty - tx)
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
    source at a time: every active source (``commands`` (S * 5,) rows [m, omega_hat, f_hz],
    m > 0) whose f_hz equals ``frequency``, its phasor (``rotating_phasor``) through
    ``response_wrench`` (sources nearer than ``floor`` moved out to it).

    Returns (the last evaluated source's fit residual, its distance from the body origin, and
    ``next_frequency(commands, frequency)``: whether another frequency follows, and which); at
    the first source whose residual exceeds ``limit`` it stops, that source's wrench not added.
    """
    rows = commands.reshape(-1, DIPOLE_COMMAND_WIDTH)
    phasor = np.empty((1, 3), dtype=np.complex128)
    single = np.empty(6)
    residual = 0.0
    nearest = np.inf
    for s in range(rows.shape[0]):
        if not rows[s, 0] > 0.0 or rows[s, 4] != frequency:
            continue
        rotating_phasor(rows[s, 1:4], rows[s, 0], phasor[0])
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
    found, following = next_frequency(commands, frequency)
    return residual, nearest, found, following


@numba.njit(cache=True)
def next_frequency(commands, below):
    """(found, f): the least frequency above ``below`` of the active sources (``commands``
    (S * 5,) or (S, 5) rows [m, omega_hat, f_hz], m > 0), or the first active one that is not a
    positive finite number (the caller's checks name it); (False, 0.0) when there is none."""
    commands = commands.reshape(-1, DIPOLE_COMMAND_WIDTH)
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


@numba.njit(cache=True, error_model="numpy")
def dipole_terms(x, y, z, sx, sy, sz):
    """(d = x - s (3 scalars), 1 / |d|^3, 3 / |d|^5): the point dipole's kernel
    3 d (m . d) / |d|^5 - m / |d|^3 at the point (x, y, z) of a source at (sx, sy, sz)."""
    dx = x - sx
    dy = y - sy
    dz = z - sz
    r2 = dx * dx + dy * dy + dz * dz
    inv_r3 = 1.0 / (r2 * math.sqrt(r2))
    return dx, dy, dz, inv_r3, 3.0 * inv_r3 / r2


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def _dipole_field(points, body_sources, moments_real, moments_imag, field_real, field_imag):
    """Re b and Im b (3Q,) of the dipoles at ``body_sources`` at the fit points ``points``
    (3, Q) into ``field_real``, ``field_imag`` (component-major: b[c Q + q] is component c at
    point q; float64 or float32); returns |b|^2 (summed in float64)."""
    count = points.shape[1]
    field_real[:] = 0.0
    field_imag[:] = 0.0
    for s in range(body_sources.shape[0]):
        _add_dipole_field(
            points[0],
            points[1],
            points[2],
            body_sources[s],
            moments_real[s],
            moments_imag[s],
            field_real[:count],
            field_real[count : 2 * count],
            field_real[2 * count :],
            field_imag[:count],
            field_imag[count : 2 * count],
            field_imag[2 * count :],
        )
    total = 0.0
    for p in range(field_real.shape[0]):
        total += float(field_real[p]) ** 2 + float(field_imag[p]) ** 2
    return total


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def _add_dipole_field(px, py, pz, source, real, imag, bx, by, bz, cx, cy, cz):
    """Adds one dipole's field at the points (px, py, pz) to (bx, by, bz) (moment ``real``) and
    (cx, cy, cz) (moment ``imag``): one unit-stride pass (it vectorises)."""
    sx, sy, sz = source[0], source[1], source[2]
    rx, ry, rz = real[0], real[1], real[2]
    ix, iy, iz = imag[0], imag[1], imag[2]
    for q in range(px.shape[0]):
        dx, dy, dz, inv_r3, scale = dipole_terms(px[q], py[q], pz[q], sx, sy, sz)
        inv_r3 *= _FIELD_CONSTANT
        scale *= _FIELD_CONSTANT
        md = (rx * dx + ry * dy + rz * dz) * scale
        bx[q] += dx * md - rx * inv_r3
        by[q] += dy * md - ry * inv_r3
        bz[q] += dz * md - rz * inv_r3
        md = (ix * dx + iy * dy + iz * dz) * scale
        cx[q] += dx * md - ix * inv_r3
        cy[q] += dy * md - iy * inv_r3
        cz[q] += dz * md - iz * inv_r3


@numba.njit(cache=True, fastmath=True)
def _rows_times(matrix, first, second, first_out, second_out):
    """first_out = M first, second_out = M second: four rows of M per pass over the vectors
    (each vector entry loaded once for four rows, eight independent sums), the sums in the
    matrix's precision, their lanes reassociated."""
    rows = matrix.shape[0]
    columns = matrix.shape[1]
    blocked = rows - rows % 4
    zero = np.float32(0.0)  # float32 sums for float32 operands (numba widens a 0.0 literal)
    for k in range(0, blocked, 4):
        a0 = zero
        b0 = zero
        a1 = zero
        b1 = zero
        a2 = zero
        b2 = zero
        a3 = zero
        b3 = zero
        for p in range(columns):
            f = first[p]
            g = second[p]
            u = matrix[k, p]
            a0 += u * f
            b0 += u * g
            u = matrix[k + 1, p]
            a1 += u * f
            b1 += u * g
            u = matrix[k + 2, p]
            a2 += u * f
            b2 += u * g
            u = matrix[k + 3, p]
            a3 += u * f
            b3 += u * g
        first_out[k] = a0
        second_out[k] = b0
        first_out[k + 1] = a1
        second_out[k + 1] = b1
        first_out[k + 2] = a2
        second_out[k + 2] = b2
        first_out[k + 3] = a3
        second_out[k + 3] = b3
    for k in range(blocked, rows):
        a = zero
        b = zero
        for p in range(columns):
            u = matrix[k, p]
            a += u * first[p]
            b += u * second[p]
        first_out[k] = a
        second_out[k] = b
