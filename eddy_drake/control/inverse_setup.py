"""The compiled set-up of one ``inverse.solve_command`` call (the controller's, every period).

The same quantities as ``inverse._unchecked_arguments``, in one pass into buffers the model
keeps: rho_hat and |rho| per usable source, y = Q^1/2 w (Eq. 17/18) and, for Eq. 18 with a
diagonal M, A = Q^1/2 M^-1 (the same correctly rounded operations in the same order, so the same
numbers).  numpy's per-call overhead on these few numbers was much of the call's cost around the
solver.  Eq. 1's magnitudes stay with ``wrench_model.magnitudes_from_log_offsets``: numpy's exp
differs from the C library's in the last bit in a few percent of arguments, and the solver's
stopping test turns such a bit into a visibly different command (a relative 1e-7 in m).  Kept apart from ``inverse`` so that
importing it (and its ahead-of-time solver) does not import numba; tests/common/test_fast_paths.py checks
the result against ``inverse.solve``.
"""

from __future__ import annotations

import math

import numba


@numba.njit(cache=True, error_model="numpy")  # x / 0 gives inf, as numpy (then rejected)
def command_arguments(
    x,
    y,
    z,
    usable_positions,
    radius,
    desired,
    weights_sqrt,
    mass_diagonal,
    rho_hat,
    distances,
    target,
    transform,
):
    """Fills rho_hat (k, 3), distances (k), target (6) and, when ``mass_diagonal`` has 6
    entries, the diagonal of transform (6, 6) (its other entries are left alone: zero).

    Returns False where a source lies inside the sphere (|rho| <= radius) or a mass entry is
    not in (0, inf): the caller then lets ``inverse.solve`` raise its error.
    """
    usable = True
    if mass_diagonal.shape[0] == 6:
        for i in range(6):
            mass = mass_diagonal[i]
            if not (0.0 < mass < math.inf):
                usable = False
            transform[i, i] = weights_sqrt[i] / mass
    for i in range(6):
        target[i] = weights_sqrt[i] * desired[i]
    for source in range(usable_positions.shape[0]):
        dx = x - usable_positions[source, 0]
        dy = y - usable_positions[source, 1]
        dz = z - usable_positions[source, 2]
        distance = math.sqrt(dx * dx + dy * dy + dz * dz)
        if not distance > radius:
            usable = False
        rho_hat[source, 0] = dx / distance
        rho_hat[source, 1] = dy / distance
        rho_hat[source, 2] = dz / distance
        distances[source] = distance
    return usable
