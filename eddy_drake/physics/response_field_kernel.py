"""Compiled (numba) kernel of ``response_wrench``: the sources' unit point-dipole fields at the fit points.

For Q fit points x_q (body frame), n sources at s_i (body frame) and world_R_body R, the field at
x_q of a unit world-frame dipole along world axis w at source i, seen in the body frame, is

    G[3q + a, 3i + w] = sum_c (3 d_a d_c / r^5 - delta_ac / r^3) R[w, c],   d = x_q - s_i, r = |d|,

(the body moment of a world moment M is R^T M; the factor mu0 / 4 pi is the caller's): the matrix
whose product with the response's projector is the fit's C (``response_wrench``'s docstring).
``unit_fields`` writes its body-frame part G_body (the sum without R); the caller applies R to the
projection's columns, C_i = (P G_body)_i R^T, which is the same product in a cheaper order.
From C and the products T_k C (T_k = Re F_k + Im F_k), ``source_blocks`` forms each source's
diagonal block H_ii,k = R [1/2 (sym Z - j antisym Z)], Z = C_i^T (T_k C)_i, and
``source_rotating_forms`` its rotating-dipole quadratic tr S I - S and linear term -2 a (A x = a x x)
directly.  Written as scalar loops (no numpy array expressions) for a short compile; ``cache=True``.
"""

from __future__ import annotations

import numba
import numpy as np

from eddy_drake.physics.fem_kernels import dipole_terms


@numba.njit(cache=True, error_model="numpy")
def unit_fields(points, body_sources, out):
    """G_body (3Q, 3n) into ``out`` (float64 or float32): the field at x_q of a unit dipole along
    body axis c at source i, 3 d_a d_c / r^5 - delta_ac / r^3 (symmetric in a, c); points (Q, 3),
    body_sources (n, 3).  G = G_body blockdiag(R^T): the caller turns the projection P G_body's
    columns instead (3 x 3 per source, not per point)."""
    for i in range(body_sources.shape[0]):
        for q in range(points.shape[0]):
            dx, dy, dz, inv_r3, three = dipole_terms(
                points[q, 0],
                points[q, 1],
                points[q, 2],
                body_sources[i, 0],
                body_sources[i, 1],
                body_sources[i, 2],
            )
            xx = three * dx * dx - inv_r3
            yy = three * dy * dy - inv_r3
            zz = three * dz * dz - inv_r3
            xy = three * dx * dy
            xz = three * dx * dz
            yz = three * dy * dz
            row = 3 * q
            column = 3 * i
            out[row, column] = xx
            out[row, column + 1] = xy
            out[row, column + 2] = xz
            out[row + 1, column] = xy
            out[row + 1, column + 1] = yy
            out[row + 1, column + 2] = yz
            out[row + 2, column] = xz
            out[row + 2, column + 1] = yz
            out[row + 2, column + 2] = zz


@numba.njit(cache=True)
def _source_body_forms(coefficients, products, i, symmetric, antisymmetric):
    """Re Hb_ii and Im Hb_ii (6, 3, 3) of source i from Z_k = C_i^T (T_k C)_i:
    Hb = 1/2 (sym Z - j antisym Z) (``response_wrench`` docstring)."""
    modes = coefficients.shape[0]
    for k in range(6):
        for a in range(3):
            for b in range(3):
                z = 0.0
                for m in range(modes):
                    z += coefficients[m, 3 * i + a] * products[k, m, 3 * i + b]
                symmetric[k, a, b] = 0.25 * z
                antisymmetric[k, a, b] = -0.25 * z
        for a in range(3):
            for b in range(a, 3):
                # Z's entries hold 1/4 z_ab; sym and antisym parts from the (a, b), (b, a) pair.
                zab = symmetric[k, a, b]
                zba = symmetric[k, b, a]
                symmetric[k, a, b] = zab + zba
                symmetric[k, b, a] = zab + zba
                antisymmetric[k, a, b] = -(zab - zba)
                antisymmetric[k, b, a] = zab - zba


@numba.njit(cache=True)
def _to_world(rotation, body, world):
    """world[3g + r] = sum_j R[r, j] body[3g + j] for the force (g = 0) and torque (g = 1) rows
    of (6, ...) arrays: the world frame's components of body-frame vectors of forms."""
    for group in range(2):
        for row in range(3):
            world[3 * group + row] = (
                rotation[row, 0] * body[3 * group]
                + rotation[row, 1] * body[3 * group + 1]
                + rotation[row, 2] * body[3 * group + 2]
            )


@numba.njit(cache=True)
def source_blocks(coefficients, products, rotation, out):
    """H_ii (n, 6, 3, 3) complex world-frame blocks into ``out``: coefficients C (K, 3n), products
    T C (6, K, 3n) (``ResponseWrenchModel``), rotation (3, 3) world_R_body."""
    symmetric = np.empty((6, 3, 3))
    antisymmetric = np.empty((6, 3, 3))
    world_real = np.empty((6, 3, 3))
    world_imag = np.empty((6, 3, 3))
    for i in range(out.shape[0]):
        _source_body_forms(coefficients, products, i, symmetric, antisymmetric)
        _to_world(rotation, symmetric, world_real)
        _to_world(rotation, antisymmetric, world_imag)
        out[i] = world_real + 1j * world_imag


@numba.njit(cache=True)
def source_rotating_forms(coefficients, products, rotation, quadratic, linear):
    """``response_wrench.rotating_forms`` of ``source_blocks``: quadratic (n, 6, 3, 3) tr S I - S,
    linear (n, 6, 3) -2 a (A x = a x x), world frame, into the outputs."""
    symmetric = np.empty((6, 3, 3))
    antisymmetric = np.empty((6, 3, 3))
    body_quadratic = np.empty((6, 3, 3))
    body_linear = np.empty((6, 3))
    for i in range(quadratic.shape[0]):
        _source_body_forms(coefficients, products, i, symmetric, antisymmetric)
        for k in range(6):
            trace = symmetric[k, 0, 0] + symmetric[k, 1, 1] + symmetric[k, 2, 2]
            body_quadratic[k] = -symmetric[k]
            for a in range(3):
                body_quadratic[k, a, a] += trace
                # The axial vector (A_21, A_02, A_10).
                body_linear[k, a] = -2.0 * antisymmetric[k, (a + 2) % 3, (a + 1) % 3]
        _to_world(rotation, body_quadratic, quadratic[i])
        _to_world(rotation, body_linear, linear[i])
