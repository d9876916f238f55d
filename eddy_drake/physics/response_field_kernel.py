"""Compiled (numba) kernel of ``response_wrench``: the sources' unit point-dipole fields at the fit points.

For Q fit points x_q (body frame), n sources at s_i (body frame) and world_R_body R, the field at
x_q of a unit world-frame dipole along world axis w at source i, seen in the body frame, is

    G[3q + a, 3i + w] = sum_c (3 d_a d_c / r^5 - delta_ac / r^3) R[w, c],   d = x_q - s_i, r = |d|,

(the body moment of a world moment M is R^T M; the factor mu0 / 4 pi is the caller's): the matrix
whose product with the response's projector is the fit's C (``response_wrench``'s docstring).
Written as scalar loops (no numpy array expressions) for a short compile; ``cache=True``.
"""

from __future__ import annotations

import numba

from eddy_drake.physics.fem_kernels import dipole_terms


@numba.njit(cache=True, error_model="numpy")
def unit_fields(points, body_sources, rotation, out):
    """G (3Q, 3n) into ``out`` (float64 or float32): points (Q, 3), body_sources (n, 3),
    rotation (3, 3) world_R_body."""
    for i in range(body_sources.shape[0]):
        for q in range(points.shape[0]):
            dx, dy, dz, inv_r3, three = dipole_terms(points, q, body_sources, i)
            d = (dx, dy, dz)
            for a in range(3):
                # Row a of the body-frame dipole kernel, contracted with R^T's columns.
                k0 = three * d[a] * dx
                k1 = three * d[a] * dy
                k2 = three * d[a] * dz
                if a == 0:
                    k0 -= inv_r3
                elif a == 1:
                    k1 -= inv_r3
                else:
                    k2 -= inv_r3
                for w in range(3):
                    out[3 * q + a, 3 * i + w] = (
                        k0 * rotation[w, 0] + k1 * rotation[w, 1] + k2 * rotation[w, 2]
                    )
