"""The compiled (numba) kernel of the Eqs. 17-18 solver; ``eddy_drake.control.inverse`` is its only caller.

``eddy_drake.control.inverse`` documents the problem and the algorithm (its module docstring); this module
is the one implementation of it.  Per source i the scaled cost is

    f(s, v) = 1 - 2 s h_i . phi(v) + s^2 phi(v)^T H_i phi(v),   phi(v) = (u1, u2, c, c^2, 1),

with s = m^2 / m_max^2 and v the rotation axis in the source's frame (rho_hat = e3).  ``solve``
builds the frames, K_i, h_i and H_i of one call and then, for ``mode`` CONTINUOUS (Eqs. 17-18) or
DISCRETE (the Pham-2021 restriction theta in {0, 90, 180} degrees), runs

1. the cost of every source on the fixed grid (s in closed form, clipped to [0, 1]); the best grid
   point per source, and a second seed at least ``separation_cos`` away that is a local minimum of
   the grid within ``second_seed_margin`` of the best grid value of all sources;
2. the best point of a stencil pattern around every seed;
3. Newton on the sphere, each candidate along the steps of its reduced cost and of its saturated
   piece f(1, v), a line search over lengths 0, 1, 1/2, ..., 1/16 of both, two convergence tests
   (|g|^2 / (2 lambda) with the previous curvature, then the Newton model's predicted decrease)
   and a "nothing moves" exit;

and returns the winning command with its wrench and cost.  Mode BUILD only builds (for
``inverse.prepare``).

Written for a short compile as much as for speed: one entry point with an explicit signature
(nothing else is specialised), scalar loops, and no numpy array expressions, slicing assignments
or array methods, whose implementations numba would compile too.  ``cache=True`` stores the machine
code next to this file (``__pycache__``) or, where that is not writable, in numba's user-wide cache
(``NUMBA_CACHE_DIR`` overrides both).

Preconditions (checked by ``eddy_drake.control.inverse``): finite float64 inputs of the documented shapes,
C-contiguous; grids of unit vectors with matching tangents.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types

_TINY = 1e-300
_MAX_STEP = 0.3
_CONVERGED_DECREASE = 1e-7
_IRRELEVANT_MARGIN = 0.1
_ITERATIONS = 6
_TRIAL_LENGTHS = 6  # 0, 1, 1/2, 1/4, 1/8, 1/16 of a step

#: ``solve`` modes.
BUILD, CONTINUOUS, DISCRETE = 0, 1, 2

# error_model="numpy": no ZeroDivisionError branches (every division is guarded or provably
# nonzero), which is less code to compile and to run.
_OPTIONS = dict(cache=True, error_model="numpy")


@numba.njit(**_OPTIONS)
def _cost(stacked, j, x, y, z, floor):
    """Reduced cost f and optimal s of source j at the unit local direction (x, y, z); with
    ``floor`` 1 the saturated piece f(1, v) instead (s floored at ``floor``)."""
    c2 = z * z
    p = stacked[j, 0, 0] * x + stacked[j, 0, 1] * y + stacked[j, 0, 2] * z
    p += stacked[j, 0, 3] * c2 + stacked[j, 0, 4]
    q = 0.0
    phi = (x, y, z, c2, 1.0)
    for a in range(5):
        row = stacked[j, 1 + a, 0] * x + stacked[j, 1 + a, 1] * y + stacked[j, 1 + a, 2] * z
        row += stacked[j, 1 + a, 3] * c2 + stacked[j, 1 + a, 4]
        q += phi[a] * row
    s = max(min(max(p / (q + _TINY), 0.0), 1.0), floor)
    return 1.0 + s * (s * q - 2.0 * p), s


@numba.njit(inline="always", **_OPTIONS)
def _first_minimum(values, j):
    """Index of the first smallest entry of row j of ``values``."""
    best = 0
    for g in range(1, values.shape[1]):
        if values[j, g] < values[j, best]:
            best = g
    return best


# fastmath (reassociation; the inputs are finite) lets the loop over the grid vectorise.
@numba.njit(cache=True, error_model="numpy", fastmath=True)
def _grid_costs(stacked, features_t, pairs_t, grid_f, grid_s):
    """f and s (k, G) of every source on a fixed grid, into ``grid_f`` and ``grid_s``, given the
    grid's features (5, G) and pair products phi_a phi_b, a <= b, (15, G) (transposed so that the
    loop over G vectorises)."""
    count = stacked.shape[0]
    points = features_t.shape[1]
    quadratic = np.empty(15)
    for j in range(count):
        column = 0
        for a in range(5):
            for b in range(a, 5):
                quadratic[column] = (1.0 if a == b else 2.0) * stacked[j, 1 + a, b]
                column += 1
        l0, l1, l2 = stacked[j, 0, 0], stacked[j, 0, 1], stacked[j, 0, 2]
        l3, l4 = stacked[j, 0, 3], stacked[j, 0, 4]
        for g in range(points):
            p = l0 * features_t[0, g] + l1 * features_t[1, g] + l2 * features_t[2, g]
            p += l3 * features_t[3, g] + l4 * features_t[4, g]
            q = 0.0
            for a in range(15):
                q += quadratic[a] * pairs_t[a, g]
            s = p / (q + _TINY)
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            grid_f[j, g] = 1.0 + s * (s * q - 2.0 * p)
            grid_s[j, g] = s


@numba.njit(**_OPTIONS)
def _move_to_best_trials(stacked, owners, trials, v, f, s):
    """Moves each candidate i to the best of its trial points ``trials[i]`` (T, 3) projected onto
    the unit sphere (the first on a tie), in place in v (N, 3), with its reduced cost and optimal s
    in ``f``, ``s`` (N,)."""
    for i in range(trials.shape[0]):
        best_f = np.inf
        best_s = 0.0
        bx = by = bz = 0.0
        for t in range(trials.shape[1]):
            x, y, z = trials[i, t, 0], trials[i, t, 1], trials[i, t, 2]
            norm = math.sqrt(x * x + y * y + z * z)
            x, y, z = x / norm, y / norm, z / norm
            trial_f, trial_s = _cost(stacked, owners[i], x, y, z, 0.0)
            if trial_f < best_f:
                best_f, best_s, bx, by, bz = trial_f, trial_s, x, y, z
        v[i, 0], v[i, 1], v[i, 2] = bx, by, bz
        f[i] = best_f
        s[i] = best_s


@numba.njit(**_OPTIONS)
def _refine(stacked, owners, v, tangents, stencil, f, s):
    """Best point of the pattern ``stencil`` (S, k) of tangent offsets around each seed, in place
    in v (N, 3), with its f and s in ``f``, ``s`` (N,)."""
    dimension = stencil.shape[1]
    trials = np.empty((v.shape[0], stencil.shape[0], 3))
    for i in range(v.shape[0]):
        for o in range(stencil.shape[0]):
            x, y, z = v[i, 0], v[i, 1], v[i, 2]
            for d in range(dimension):
                x += tangents[i, 0, d] * stencil[o, d]
                y += tangents[i, 1, d] * stencil[o, d]
                z += tangents[i, 2, d] * stencil[o, d]
            trials[i, o, 0], trials[i, o, 1], trials[i, o, 2] = x, y, z
    _move_to_best_trials(stacked, owners, trials, v, f, s)


@numba.njit(**_OPTIONS)
def _row(stacked, j, vx, vy, vz, tangents0, i, floor, with_hessian, gradient, hessian, work, b):
    """Derivatives of the pulled-back cost of source j at v (``reduced_cost_derivatives``).

    Fills ``gradient`` (k,) and, if ``with_hessian``, ``hessian`` (k, k); the tangents
    ``tangents0[i]`` (3, k) are projected onto the tangent plane at v; on return ``b`` (5, k)
    holds B = J T (its rows 0-2 are the projected tangents, which map tangent coordinates to a
    step in the local frame); ``work`` (6, 5) is scratch.  ``floor`` is 0 (reduced cost) or 1
    (the saturated piece f(1, v)).  Returns the ratio p / q (the unclipped optimal s).

    With r = dL/dphi = 2 s (s H phi - h) and J = dphi/dv, the Euclidean gradient is J^T r and the
    Hessian 2 s^2 J^T H J + 2 r_4 e3 e3^T (phi_4 = c^2), minus, where s is not clipped, the
    envelope term (2/q) u u^T with u = J^T (h - 2 s H phi); the retraction adds -(v . J^T r) T^T T.
    """
    dimension = tangents0.shape[2]
    c2 = vz * vz
    phi = (vx, vy, vz, c2, 1.0)
    p = stacked[j, 0, 0] * vx + stacked[j, 0, 1] * vy + stacked[j, 0, 2] * vz
    p += stacked[j, 0, 3] * c2 + stacked[j, 0, 4]
    q = 0.0
    # work[5] holds H phi
    for a in range(5):
        row = stacked[j, 1 + a, 0] * vx + stacked[j, 1 + a, 1] * vy + stacked[j, 1 + a, 2] * vz
        row += stacked[j, 1 + a, 3] * c2 + stacked[j, 1 + a, 4]
        work[5, a] = row
        q += phi[a] * row
    ratio = p / (q + _TINY)
    s = max(min(max(ratio, 0.0), 1.0), floor)
    two_s = 2.0 * s
    r0 = two_s * (s * work[5, 0] - stacked[j, 0, 0])
    r1 = two_s * (s * work[5, 1] - stacked[j, 0, 1])
    r2 = two_s * (s * work[5, 2] - stacked[j, 0, 2])
    r3 = two_s * (s * work[5, 3] - stacked[j, 0, 3])
    # r_4 (the constant feature's) is not needed: the constant's row of B = J T is zero.
    # Tangents projected onto the plane at v; B = J T: rows u1, u2, c are T, c^2 gives 2 c T_z.
    for d in range(dimension):
        along = vx * tangents0[i, 0, d] + vy * tangents0[i, 1, d] + vz * tangents0[i, 2, d]
        b[0, d] = tangents0[i, 0, d] - vx * along
        b[1, d] = tangents0[i, 1, d] - vy * along
        b[2, d] = tangents0[i, 2, d] - vz * along
        b[3, d] = 2.0 * vz * b[2, d]
        b[4, d] = 0.0
        gradient[d] = r0 * b[0, d] + r1 * b[1, d] + r2 * b[2, d] + r3 * b[3, d]
    if with_hessian:
        radial = vx * r0 + vy * r1 + vz * r2 + 2.0 * c2 * r3
        free = 1.0 - floor
        envelope = 2.0 / (q + _TINY) if (ratio > 0.0 and ratio < free) else 0.0
        scale = two_s * s
        # u = h - 2 s H phi overwrites H phi (rows 0-3 of B are all the Hessian needs)
        for a in range(4):
            work[5, a] = stacked[j, 0, a] - two_s * work[5, a]
        for a in range(4):
            for c in range(4):
                work[a, c] = scale * stacked[j, 1 + a, c] - envelope * work[5, a] * work[5, c]
        work[0, 0] -= radial
        work[1, 1] -= radial
        work[2, 2] += 2.0 * r3 - radial
        for d in range(dimension):
            for e in range(dimension):
                total = 0.0
                for a in range(4):  # row 4 of B is zero
                    inner = 0.0
                    for c in range(4):
                        inner += work[a, c] * b[c, e]
                    total += b[a, d] * inner
                hessian[d, e] = total
    return ratio


@numba.njit(**_OPTIONS)
def _newton_step(gradient, hessian, step):
    """Trust-region Newton step -(H + shift I)^-1 g into ``step`` (k = 1 or 2); returns the
    lowest eigenvalue of H.

    The shift lifts the lowest eigenvalue of H to at least max(|g| / _MAX_STEP, a small fraction
    of the largest), which makes the step a descent direction no longer than about _MAX_STEP and
    leaves well-conditioned Newton steps untouched.
    """
    if gradient.shape[0] == 1:
        curvature = hessian[0, 0]
        lowest = max(abs(gradient[0]) / _MAX_STEP, 1e-3 * abs(curvature) + 1e-12)
        step[0] = -gradient[0] / max(curvature, lowest)
        return curvature
    a, b, c = hessian[0, 0], hessian[0, 1], hessian[1, 1]
    g0, g1 = gradient[0], gradient[1]
    mean = 0.5 * (a + c)
    radius = math.hypot(0.5 * (a - c), b)
    lowest = max(math.hypot(g0, g1) / _MAX_STEP, 1e-3 * (abs(mean) + radius) + 1e-12)
    shift = max(lowest - mean + radius, 0.0)
    a += shift
    c += shift
    inverse_determinant = 1.0 / (a * c - b * b)
    step[0] = (b * g1 - c * g0) * inverse_determinant
    step[1] = (b * g0 - a * g1) * inverse_determinant
    return mean - radius


@numba.njit(**_OPTIONS)
def _polish(stacked, owners, v, tangents0, f, strength):
    """Batched Riemannian Newton with a parallel backtracking line search, in place on v (N, 3),
    f and strength (N,).

    Each candidate is searched along the Newton step of its reduced cost and along that of its
    saturated piece f(1, v): the reduced cost is only C^1 where m reaches its bound, and near that
    kink the reduced Hessian misleads (a narrow valley whose floor is at m = m_max); the saturated
    piece's step goes straight to it.  Both steps are tried at lengths 0, 1, 1/2, ..., 1/16 and the
    best point is kept, so the cost never increases.  The loop ends after ``_ITERATIONS`` steps,
    once every candidate that could still win (within ``_IRRELEVANT_MARGIN`` of the best) is
    converged (the Newton model predicts a decrease below ``_CONVERGED_DECREASE`` where the cost
    is convex), or when nothing moves any more.
    """
    count = v.shape[0]
    dimension = tangents0.shape[2]
    gradient = np.empty(dimension)
    hessian = np.empty((dimension, dimension))
    coordinates = np.empty(dimension)
    work = np.empty((6, 5))
    b = np.empty((5, dimension))
    steps = np.empty((count, 2, 3))  # the two pieces' steps in the local frame
    trials = np.empty((count, 2 * _TRIAL_LENGTHS, 3))  # the line search's points
    f_before = np.empty(count)
    half_inverse_curvature = np.empty(count)  # 1 / (2 lambda_min) at the last point
    have_curvature = False
    # Flags as runtime values: a constant argument would make numba compile _row once per value.
    with_hessian = dimension > 0
    without_hessian = not with_hessian
    for _ in range(_ITERATIONS):
        best_f = np.inf
        for i in range(count):
            best_f = min(best_f, f[i])
        threshold = best_f + _IRRELEVANT_MARGIN
        if have_curvature:
            # Cheap test first: with the curvature of the previous point (a small step away),
            # |g|^2 / (2 lambda) bounds the decrease left; a factor 4 covers its change.
            converged = True
            for i in range(count):
                if not f[i] <= threshold:
                    continue
                _row(stacked, owners[i], v[i, 0], v[i, 1], v[i, 2], tangents0, i, 0.0,
                     without_hessian, gradient, hessian, work, b)  # fmt: skip
                bound = 0.0
                for d in range(dimension):
                    bound += gradient[d] * gradient[d]
                if not bound * half_inverse_curvature[i] < 0.25 * _CONVERGED_DECREASE:
                    converged = False
                    break
            if converged:
                break
        converged = True
        for i in range(count):
            lowest0 = lowest1 = ratio0 = predicted = 0.0
            for piece in range(2):
                ratio = _row(stacked, owners[i], v[i, 0], v[i, 1], v[i, 2], tangents0, i,
                             float(piece), with_hessian, gradient, hessian, work, b)  # fmt: skip
                lowest = _newton_step(gradient, hessian, coordinates)
                for axis in range(3):
                    total = 0.0
                    for d in range(dimension):
                        total += b[axis, d] * coordinates[d]
                    steps[i, piece, axis] = total
                if piece == 0:
                    lowest0 = lowest
                    ratio0 = ratio
                    for d in range(dimension):
                        predicted -= 0.5 * gradient[d] * coordinates[d]
                else:
                    lowest1 = lowest
            # The reduced cost's lowest curvature; near the kink at m_max (p/q close to 1) the
            # lower of its two pieces' (the step may cross it); unknown (huge bound) unless > 0.
            curvature = min(lowest0, lowest1) if ratio0 > 0.9 else lowest0
            half_inverse_curvature[i] = 0.5 / max(curvature, 1e-9) if curvature > 1e-9 else 1e300
            # Converged: where the reduced cost is convex the Newton model predicts the decrease
            # left, -g.d/2 for the (lifted) Newton step d.
            if f[i] <= threshold and not (predicted < _CONVERGED_DECREASE and lowest0 > -1e-12):
                converged = False
        have_curvature = True
        if converged:
            break
        for i in range(count):
            f_before[i] = f[i]
            for piece in range(2):
                for t in range(_TRIAL_LENGTHS):
                    length = 0.0 if t == 0 else 2.0 ** (1 - t)
                    for axis in range(3):
                        point = v[i, axis] + length * steps[i, piece, axis]
                        trials[i, piece * _TRIAL_LENGTHS + t, axis] = point
        _move_to_best_trials(stacked, owners, trials, v, f, strength)
        moved = False
        for i in range(count):
            if not (f_before[i] - f[i] < 1e-14):
                moved = True
        if not moved:
            break


@numba.njit(**_OPTIONS)
def _build(rho_hat, magnitudes, local_basis, transform, target, factor, unit, frames,
           wrench_basis, scaled, stacked):  # fmt: skip
    """Frames, K_i (world wrench per A^2 m^4 of each feature), scaled K_i, and [h; H] per source,
    into the given arrays (the fields of ``inverse.InverseProblem``); ``factor`` is
    m_max^2 / |y| and ``unit`` 1 / |y| (both 0 for a zero target).  Returns False if anything
    overflowed."""
    local = np.empty((6, 5))
    finite = True
    for j in range(rho_hat.shape[0]):
        # A Householder reflection maps e3 to m = sign(z) rho_hat (w = m + e3 never degenerates,
        # as m_z >= 0); negating it and the sign of two columns makes it a rotation with third
        # column rho_hat.  Any rotation about rho_hat would do: the model is symmetric about rho.
        sign = math.copysign(1.0, rho_hat[j, 2])
        w0, w1, w2 = sign * rho_hat[j, 0], sign * rho_hat[j, 1], sign * rho_hat[j, 2] + 1.0
        scale = 1.0 / w2
        for a in range(3):
            wa = w0 if a == 0 else (w1 if a == 1 else w2)
            for c in range(3):
                wc = w0 if c == 0 else (w1 if c == 1 else w2)
                value = wa * scale * wc - (1.0 if a == c else 0.0)
                frames[j, a, c] = value * sign if c > 0 else value
        for row in range(6):
            for feature in range(5):
                total = 0.0
                for magnitude in range(5):
                    total += magnitudes[j, magnitude] * local_basis[magnitude, 5 * row + feature]
                local[row, feature] = total
        for half in range(2):  # force, torque: rotate the local vectors into the world frame
            for a in range(3):
                for feature in range(5):
                    total = 0.0
                    for c in range(3):
                        total += frames[j, a, c] * local[3 * half + c, feature]
                    wrench_basis[j, 3 * half + a, feature] = total
        for a in range(6):
            for feature in range(5):
                total = 0.0
                for c in range(6):
                    total += transform[a, c] * wrench_basis[j, c, feature]
                scaled[j, a, feature] = total * factor
        for feature in range(5):
            total = 0.0
            for a in range(6):
                total += target[a] * scaled[j, a, feature]
            stacked[j, 0, feature] = total * unit
            for other in range(5):
                total = 0.0
                for a in range(6):
                    total += scaled[j, a, feature] * scaled[j, a, other]
                stacked[j, 1 + feature, other] = total
        for a in range(6):
            for feature in range(5):
                if not math.isfinite(stacked[j, a, feature]):
                    finite = False
                if not math.isfinite(wrench_basis[j, a, feature]):
                    finite = False
    return finite


@numba.njit(**_OPTIONS)
def _search_continuous(stacked, grid, grid_features, grid_pairs, grid_tangents, grid_neighbours,
                       separation_cos, second_seed_margin, stencil, per_source, local_v):  # fmt: skip
    """Eqs. 17-18 on the sphere: returns (position, s) of the best candidate, its local axis in
    ``local_v`` (3,) and the best cost of every source in ``per_source`` (k,)."""
    count = stacked.shape[0]
    points = grid.shape[0]
    grid_f = np.empty((count, points))
    grid_s = np.empty((count, points))
    _grid_costs(stacked, grid_features, grid_pairs, grid_f, grid_s)
    # Seeds 0..count-1: the best grid point of each source; then second seeds: the best grid point
    # of a source away from its first, if it is a local minimum of the grid and nearly as good as
    # the best of all sources (a near-tie that the grid's coarse ranking could get wrong).
    owners = np.empty(2 * count, dtype=np.int64)
    seeds = np.empty(2 * count, dtype=np.int64)
    lowest_first = np.inf
    for j in range(count):
        best = _first_minimum(grid_f, j)
        owners[j] = j
        seeds[j] = best
        lowest_first = min(lowest_first, grid_f[j, best])
    total = count
    for j in range(count):
        anchor = seeds[j]
        second = -1
        for g in range(points):
            dot = grid[g, 0] * grid[anchor, 0] + grid[g, 1] * grid[anchor, 1]
            dot += grid[g, 2] * grid[anchor, 2]
            if dot >= separation_cos:
                continue
            if second < 0 or grid_f[j, g] < grid_f[j, second]:
                second = g
        if second < 0:
            continue
        value = grid_f[j, second]
        if not value < lowest_first + second_seed_margin:
            continue
        is_local_minimum = True
        for n in range(grid_neighbours.shape[1]):
            if grid_f[j, grid_neighbours[second, n]] < value:
                is_local_minimum = False
        if is_local_minimum:
            owners[total] = j
            seeds[total] = second
            total += 1
    dimension = grid_tangents.shape[2]
    v = np.empty((total, 3))
    tangents = np.empty((total, 3, dimension))
    for i in range(total):
        for a in range(3):
            v[i, a] = grid[seeds[i], a]
            for d in range(dimension):
                tangents[i, a, d] = grid_tangents[seeds[i], a, d]
    f = np.empty(total)
    s = np.empty(total)
    _refine(stacked, owners, v, tangents, stencil, f, s)
    _polish(stacked, owners, v, tangents, f, s)
    best = 0
    for i in range(1, total):
        if f[i] < f[best]:
            best = i
    for j in range(count):
        per_source[j] = f[j]
    for i in range(count, total):
        per_source[owners[i]] = min(per_source[owners[i]], f[i])
    for a in range(3):
        local_v[a] = v[best, a]
    return owners[best], s[best]


@numba.njit(**_OPTIONS)
def _search_discrete(stacked, equator, equator_features, equator_pairs, equator_tangents, stencil,
                     poles, pole_features, pole_pairs, per_source, local_v):  # fmt: skip
    """The Pham-2021 restriction (theta in {0, 90, 180} degrees): the two poles and a 1-D search
    on the equator of each source's frame; same outputs as ``_search_continuous``."""
    count = stacked.shape[0]
    points = equator.shape[0]
    equator_f = np.empty((count, points))
    equator_s = np.empty((count, points))
    _grid_costs(stacked, equator_features, equator_pairs, equator_f, equator_s)
    owners = np.empty(count, dtype=np.int64)
    v = np.empty((count, 3))
    tangents = np.empty((count, 3, 1))
    for j in range(count):
        seed = _first_minimum(equator_f, j)
        owners[j] = j
        for a in range(3):
            v[j, a] = equator[seed, a]
            tangents[j, a, 0] = equator_tangents[seed, a, 0]
    f = np.empty(count)
    s = np.empty(count)
    _refine(stacked, owners, v, tangents, stencil, f, s)
    _polish(stacked, owners, v, tangents, f, s)
    pole_f = np.empty((count, 2))
    pole_s = np.empty((count, 2))
    _grid_costs(stacked, pole_features, pole_pairs, pole_f, pole_s)
    best = 0
    best_mode = 0
    for j in range(count):
        mode = 0
        per_source[j] = f[j]
        for pole in range(2):  # theta = 0, then theta = 180 degrees
            if pole_f[j, pole] < per_source[j]:
                per_source[j] = pole_f[j, pole]
                mode = pole + 1
        if j == 0 or per_source[j] < per_source[best]:
            best = j
            best_mode = mode
    for a in range(3):
        local_v[a] = v[best, a] if best_mode == 0 else poles[best_mode - 1, a]
    return best, s[best] if best_mode == 0 else pole_s[best, best_mode - 1]


_F8_1 = types.float64[::1]
_F8_2 = types.float64[:, ::1]
_F8_3 = types.float64[:, :, ::1]


#: The argument types of ``solve`` (C-contiguous float64 arrays, int64 grid neighbours).
ARGUMENT_TYPES = (
    _F8_2,  # rho_hat (k, 3)
    _F8_2,  # magnitudes (k, 5)
    _F8_2,  # local_basis (5, 30)
    _F8_2,  # transform (6, 6)
    _F8_1,  # target (6,)
    types.float64,  # max_dipole
    types.int64,  # mode
    _F8_2,  # grid (G, 3)
    _F8_2,  # grid_features (5, G)
    _F8_2,  # grid_pairs (15, G)
    _F8_3,  # grid_tangents (G, 3, 2)
    types.int64[:, ::1],  # grid_neighbours (G, 8)
    types.float64,  # separation_cos
    types.float64,  # second_seed_margin
    _F8_2,  # sphere_stencil (S, 2)
    _F8_2,  # equator (E, 3)
    _F8_2,  # equator_features (5, E)
    _F8_2,  # equator_pairs (15, E)
    _F8_3,  # equator_tangents (E, 3, 1)
    _F8_2,  # equator_stencil (S, 1)
    _F8_2,  # poles (2, 3)
    _F8_2,  # pole_features (5, 2)
    _F8_2,  # pole_pairs (15, 2)
)
#: The full signature of ``solve`` (the ahead-of-time build needs the return type too).
SIGNATURE = types.Tuple(
    (types.boolean, types.int64, types.float64, types.float64, _F8_1, _F8_1, _F8_1) + (_F8_3,) * 4
)(*ARGUMENT_TYPES)


def solve_python(rho_hat, magnitudes, local_basis, transform, target, max_dipole, mode, grid,
          grid_features, grid_pairs, grid_tangents, grid_neighbours, separation_cos,
          second_seed_margin, sphere_stencil, equator, equator_features, equator_pairs,
          equator_tangents, equator_stencil, poles, pole_features, pole_pairs):  # fmt: skip
    """One call of Eq. 17 or Eq. 18 (the transform A and target y decide which).

    Returns (finite, position, s, cost, omega_hat (3,), wrench (6,), per_source (k,), frames
    (k, 3, 3), wrench_basis (k, 6, 5), scaled (k, 6, 5), stacked (k, 6, 5)): ``finite`` False if
    the model overflowed (nothing else is meaningful then); ``position`` indexes the rows of
    ``rho_hat``; s = m^2 / m_max^2; ``cost`` = ||y - A w||^2 of the returned command, ``wrench``
    its world wrench w, ``omega_hat`` its world axis; ``per_source`` the best scaled cost (cost /
    |y|^2) per source.  For a zero target the command is m = 0 with the axis rho_hat of row 0; for
    ``mode`` BUILD only the last four are computed.
    """
    count = rho_hat.shape[0]
    norm = 0.0
    for a in range(6):
        norm += target[a] * target[a]
    norm = math.sqrt(norm)
    frames = np.empty((count, 3, 3))
    wrench_basis = np.empty((count, 6, 5))
    scaled = np.empty((count, 6, 5))
    stacked = np.empty((count, 6, 5))
    factor = max_dipole * max_dipole / norm if norm > 0.0 else 0.0
    unit = 1.0 / norm if norm > 0.0 else 0.0
    finite = _build(rho_hat, magnitudes, local_basis, transform, target, factor, unit, frames,
                    wrench_basis, scaled, stacked)  # fmt: skip
    per_source = np.zeros(count)
    local_v = np.zeros(3)
    local_v[2] = 1.0
    omega_hat = np.zeros(3)
    wrench = np.zeros(6)
    position = 0
    s = 0.0
    cost = 0.0
    if not finite or mode == BUILD:
        return (finite, position, s, cost, omega_hat, wrench, per_source, frames, wrench_basis,
                scaled, stacked)  # fmt: skip
    if norm > 0.0:
        if mode == DISCRETE:
            position, s = _search_discrete(stacked, equator, equator_features, equator_pairs,
                                           equator_tangents, equator_stencil, poles,
                                           pole_features, pole_pairs, per_source, local_v)  # fmt: skip
        else:
            position, s = _search_continuous(stacked, grid, grid_features, grid_pairs,
                                             grid_tangents, grid_neighbours, separation_cos,
                                             second_seed_margin, sphere_stencil, per_source,
                                             local_v)  # fmt: skip
    # The command in the world frame, its wrench (Eqs. 2-16 through K_i) and its cost.
    length = 0.0
    for a in range(3):
        total = 0.0
        for c in range(3):
            total += frames[position, a, c] * local_v[c]
        omega_hat[a] = total
        length += total * total
    length = math.sqrt(length)
    for a in range(3):
        omega_hat[a] /= length
    x = y = z = 0.0
    for c in range(3):
        x += omega_hat[c] * frames[position, c, 0]
        y += omega_hat[c] * frames[position, c, 1]
        z += omega_hat[c] * frames[position, c, 2]
    phi = (x, y, z, z * z, 1.0)
    strength_squared = max_dipole * max_dipole * s
    for a in range(6):
        total = 0.0
        for feature in range(5):
            total += wrench_basis[position, a, feature] * phi[feature]
        wrench[a] = strength_squared * total
    for a in range(6):
        residual = target[a]
        for c in range(6):
            residual -= transform[a, c] * wrench[c]
        cost += residual * residual
    return (finite, position, s, cost, omega_hat, wrench, per_source, frames, wrench_basis,
            scaled, stacked)  # fmt: skip


_COMPILED = None


def jit_solve():
    """``solve_python`` compiled by numba's JIT for ``SIGNATURE`` (on the first call, or loaded
    from numba's cache): the fallback where the ahead-of-time module is missing or stale."""
    global _COMPILED
    if _COMPILED is None:
        _COMPILED = numba.njit(SIGNATURE, **_OPTIONS)(solve_python)
    return _COMPILED


def reduced_cost_derivatives(stacked, j, v, tangents, saturated):
    """The compiled derivatives at one point, for tests: (f, s, gradient (k,), hessian (k, k)).

    f and s are the reduced cost and optimal s of source j (with ``saturated``, f(1, v) and s = 1)
    at the unit local direction v (3,); gradient and hessian are those of the pulled-back cost
    f((v + T d) / |v + T d|) at d = 0, for tangents T (3, k) at v.
    """
    stacked = np.ascontiguousarray(stacked, dtype=float)
    tangents = np.ascontiguousarray(np.asarray(tangents, dtype=float)[None])
    dimension = tangents.shape[2]
    gradient = np.empty(dimension)
    hessian = np.empty((dimension, dimension))
    x, y, z = (float(value) for value in v)
    floor = 1.0 if saturated else 0.0
    _row(stacked, int(j), x, y, z, tangents, 0, floor, dimension > 0, gradient, hessian,
         np.empty((6, 5)), np.empty((5, dimension)))  # fmt: skip
    f, s = _cost(stacked, int(j), x, y, z, floor)
    return f, s, gradient, hessian
