"""The fixed direction grid that seeds the one-source searches over a rotation axis (Eqs. 17-18).

One source rotating about the unit axis w gives the wrench g(w) = w^T Q w + b . w on a known
response (``response_inverse``) and on any superposition model's diagonal block
(``superposition_inverse.one_at_a_time``); ``response_kernels.solve`` evaluates its cost on this
grid, seeds at the grid's local minima and polishes.  The grid is a Fibonacci lattice, each point
with its nearest neighbours (for recognising local minima) and its features
phi(w) = (w0^2, w1^2, w2^2, w0 w1, w0 w2, w1 w2, w0, w1, w2), so g_k(w) = phi(w) . c_k is one
matrix product over the grid.
"""

from __future__ import annotations

import numpy as np

from eddy_drake.control.inverse import fibonacci_sphere

#: Directions of the seeding grid (Fibonacci lattice, mean spacing ~0.16 rad).
GRID_DIRECTIONS = 512
#: Each grid point's neighbours for recognising the grid's local minima.
NEIGHBOURS = 8


def grid_features(grid) -> np.ndarray:
    """phi(w) (G, 9) of unit directions ``grid`` (G, 3): g_jk(w) = phi(w) . c_jk (``response_kernels`` step 1)."""
    w = np.asarray(grid, dtype=float)
    x, y, z = w[:, 0], w[:, 1], w[:, 2]
    return np.ascontiguousarray(
        np.column_stack([x * x, y * y, z * z, x * y, x * z, y * z, x, y, z])
    )


def _grid() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    grid = fibonacci_sphere(GRID_DIRECTIONS)
    neighbours = np.argsort(-(grid @ grid.T), axis=1)[:, 1 : NEIGHBOURS + 1]
    return (
        np.ascontiguousarray(grid),
        grid_features(grid),
        np.ascontiguousarray(neighbours.astype(np.int64)),
    )


#: The grid (G, 3), its features (G, 9) and each point's neighbours (G, NEIGHBOURS).
GRID, GRID_FEATURES, GRID_NEIGHBOURS = _grid()
