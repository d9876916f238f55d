"""Compiled (numba) kernels of ``eddy_drake.inverse``: the same Eqs. 17-18 algorithm, loop by loop.

``eddy_drake.inverse`` solves the reduced problem of its module docstring -- per source a 5-vector h
and a 5 x 5 H with the scaled cost f(s, v) = 1 - 2 s h.phi(v) + s^2 phi(v)^T H phi(v),
phi(v) = (u1, u2, c, c^2, 1) -- by grid seeding, a stencil refinement and a batched Riemannian
Newton polish.  In numpy the time of one solve is the overhead of ~200 array calls on arrays of a
few dozen numbers; here the same steps are scalar loops compiled by numba (``cache=True``: the
machine code is stored in ``__pycache__`` after the first call, which compiles for a few seconds;
nothing is compiled at import).

The steps, thresholds and stopping rule are those of ``inverse.solve_continuous`` /
``inverse.solve_discrete`` / ``inverse.polish`` (see their docstrings for the reasons):

1. cost of every source on the fixed grid (s in closed form, clipped to [0, 1]); best grid point
   per source, and a second seed at least ``separation_cos`` away that is a local minimum of the
   grid within ``second_seed_margin`` of the best grid value of all sources;
2. best point of the stencil pattern around every seed;
3. Newton on the sphere, each candidate along the steps of its reduced cost and of its saturated
   piece f(1, v), line search over lengths 0, 1, 1/2, ..., 1/16 of both, the two convergence tests
   (|g|^2 / (2 lambda) with the previous curvature, then the Newton model's predicted decrease),
   and the "nothing moves" exit.

Preconditions (checked by the caller, ``eddy_drake.inverse``): ``stacked`` is (k, 6, 5) float64,
finite, with H symmetric positive semidefinite; grids are unit vectors with matching tangents.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_TINY = 1e-300
_MAX_STEP = 0.3
_CONVERGED_DECREASE = 1e-7
_IRRELEVANT_MARGIN = 0.1
_ITERATIONS = 6
_LENGTHS = (0.0, 1.0, 0.5, 0.25, 0.125, 0.0625)


@numba.njit(cache=True)
def _cost(stacked, j, x, y, z):
    """Reduced cost f and optimal s of source j at the unit local direction (x, y, z)."""
    c2 = z * z
    h = stacked[j]
    p = h[0, 0] * x + h[0, 1] * y + h[0, 2] * z + h[0, 3] * c2 + h[0, 4]
    q0 = h[1, 0] * x + h[1, 1] * y + h[1, 2] * z + h[1, 3] * c2 + h[1, 4]
    q1 = h[2, 0] * x + h[2, 1] * y + h[2, 2] * z + h[2, 3] * c2 + h[2, 4]
    q2 = h[3, 0] * x + h[3, 1] * y + h[3, 2] * z + h[3, 3] * c2 + h[3, 4]
    q3 = h[4, 0] * x + h[4, 1] * y + h[4, 2] * z + h[4, 3] * c2 + h[4, 4]
    q4 = h[5, 0] * x + h[5, 1] * y + h[5, 2] * z + h[5, 3] * c2 + h[5, 4]
    q = x * q0 + y * q1 + z * q2 + c2 * q3 + q4
    s = min(max(p / (q + _TINY), 0.0), 1.0)
    return 1.0 + s * (s * q - 2.0 * p), s


# fastmath (reassociation, no NaN/Inf semantics; inputs are finite) lets the loop over G vectorise.
@numba.njit(cache=True, fastmath=True)
def _grid_costs(stacked, features_t, pairs_t):
    """f and s (k, G) of every source on a fixed grid, given its features (5, G) and pair
    products phi_a phi_b, a <= b, (15, G) (transposed so that the loop over G vectorises)."""
    count = stacked.shape[0]
    points = features_t.shape[1]
    grid_f = np.empty((count, points))
    grid_s = np.empty((count, points))
    quadratic = np.empty(15)
    for j in range(count):
        column = 0
        for a in range(5):
            for b in range(a, 5):
                quadratic[column] = (1.0 if a == b else 2.0) * stacked[j, 1 + a, b]
                column += 1
        l0, l1, l2, l3, l4 = (
            stacked[j, 0, 0],
            stacked[j, 0, 1],
            stacked[j, 0, 2],
            stacked[j, 0, 3],
            stacked[j, 0, 4],
        )
        for g in range(points):
            p = (
                l0 * features_t[0, g]
                + l1 * features_t[1, g]
                + l2 * features_t[2, g]
                + l3 * features_t[3, g]
                + l4 * features_t[4, g]
            )
            q = 0.0
            for a in range(15):
                q += quadratic[a] * pairs_t[a, g]
            s = p / (q + _TINY)
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            grid_f[j, g] = 1.0 + s * (s * q - 2.0 * p)
            grid_s[j, g] = s
    return grid_f, grid_s


@numba.njit(cache=True)
def _refine(stacked, owners, v, tangents, stencil):
    """Best point of the pattern ``stencil`` (S, k) of tangent offsets around each seed, in place
    in v (N, 3); returns (f, s) (N,) there."""
    count = v.shape[0]
    dimension = stencil.shape[1]
    f = np.empty(count)
    s = np.empty(count)
    for i in range(count):
        best_f = np.inf
        best_s = 0.0
        bx = by = bz = 0.0
        for o in range(stencil.shape[0]):
            x, y, z = v[i, 0], v[i, 1], v[i, 2]
            for d in range(dimension):
                x += tangents[i, 0, d] * stencil[o, d]
                y += tangents[i, 1, d] * stencil[o, d]
                z += tangents[i, 2, d] * stencil[o, d]
            norm = math.sqrt(x * x + y * y + z * z)
            x, y, z = x / norm, y / norm, z / norm
            trial_f, trial_s = _cost(stacked, owners[i], x, y, z)
            if trial_f < best_f:
                best_f, best_s, bx, by, bz = trial_f, trial_s, x, y, z
        v[i, 0], v[i, 1], v[i, 2] = bx, by, bz
        f[i] = best_f
        s[i] = best_s
    return f, s


@numba.njit(cache=True)
def _row(stacked, j, vx, vy, vz, tangents0, floor, with_hessian, gradient, hessian, work, b):
    """Derivatives of one Newton row (``inverse.reduced_cost_derivatives``).

    Fills ``gradient`` (k,) and, if ``with_hessian``, ``hessian`` (k, k); ``tangents0`` (3, k) are
    projected onto the tangent plane at v; on return ``b`` (5, k) holds B = J T (its rows 0-2
    are the projected tangents, which map tangent coordinates to a step in the local frame);
    ``work`` (5, 5) is scratch.  ``floor`` is 0 (reduced cost) or 1 (saturated piece f(1, v)).
    Returns the ratio p / q (the unclipped optimal s).
    """
    dimension = tangents0.shape[1]
    c2 = vz * vz
    h = stacked[j]
    phi0, phi1, phi2, phi3 = vx, vy, vz, c2
    p = h[0, 0] * phi0 + h[0, 1] * phi1 + h[0, 2] * phi2 + h[0, 3] * phi3 + h[0, 4]
    hp0 = h[1, 0] * phi0 + h[1, 1] * phi1 + h[1, 2] * phi2 + h[1, 3] * phi3 + h[1, 4]
    hp1 = h[2, 0] * phi0 + h[2, 1] * phi1 + h[2, 2] * phi2 + h[2, 3] * phi3 + h[2, 4]
    hp2 = h[3, 0] * phi0 + h[3, 1] * phi1 + h[3, 2] * phi2 + h[3, 3] * phi3 + h[3, 4]
    hp3 = h[4, 0] * phi0 + h[4, 1] * phi1 + h[4, 2] * phi2 + h[4, 3] * phi3 + h[4, 4]
    hp4 = h[5, 0] * phi0 + h[5, 1] * phi1 + h[5, 2] * phi2 + h[5, 3] * phi3 + h[5, 4]
    q = phi0 * hp0 + phi1 * hp1 + phi2 * hp2 + phi3 * hp3 + hp4
    ratio = p / (q + _TINY)
    s = max(min(max(ratio, 0.0), 1.0), floor)
    two_s = 2.0 * s
    r0 = two_s * (s * hp0 - h[0, 0])
    r1 = two_s * (s * hp1 - h[0, 1])
    r2 = two_s * (s * hp2 - h[0, 2])
    r3 = two_s * (s * hp3 - h[0, 3])
    # r_4 (the constant feature's) is not needed: the constant's row of B = J T is zero.
    # Tangents projected onto the plane at v; B = J T: rows u1, u2, c are T, c^2 gives 2 c T_z.
    for d in range(dimension):
        along = vx * tangents0[0, d] + vy * tangents0[1, d] + vz * tangents0[2, d]
        b[0, d] = tangents0[0, d] - vx * along
        b[1, d] = tangents0[1, d] - vy * along
        b[2, d] = tangents0[2, d] - vz * along
        b[3, d] = 2.0 * vz * b[2, d]
        b[4, d] = 0.0
        gradient[d] = r0 * b[0, d] + r1 * b[1, d] + r2 * b[2, d] + r3 * b[3, d]
    if with_hessian:
        u0 = h[0, 0] - two_s * hp0
        u1 = h[0, 1] - two_s * hp1
        u2 = h[0, 2] - two_s * hp2
        u3 = h[0, 3] - two_s * hp3
        u4 = h[0, 4] - two_s * hp4
        radial = phi0 * r0 + phi1 * r1 + phi2 * r2 + 2.0 * phi3 * r3
        free = 1.0 - floor
        envelope = 2.0 / (q + _TINY) if (ratio > 0.0 and ratio < free) else 0.0
        u = (u0, u1, u2, u3, u4)
        scale = two_s * s
        for a in range(5):
            for c in range(5):
                work[a, c] = scale * h[1 + a, c] - envelope * u[a] * u[c]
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


@numba.njit(cache=True)
def _newton_step(gradient, hessian, step):
    """Trust-region Newton step into ``step`` (k = 1 or 2); returns the lowest eigenvalue of H
    (``inverse._newton_steps``)."""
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


@numba.njit(cache=True)
def _polish(stacked, owners, v, tangents0, f, strength):
    """Batched Riemannian Newton of ``inverse.polish``, in place on v (N, 3), f, strength (N,)."""
    count = v.shape[0]
    dimension = tangents0.shape[2]
    gradient = np.empty(dimension)
    hessian = np.empty((dimension, dimension))
    coordinates = np.empty(dimension)
    work = np.empty((5, 5))
    b = np.empty((5, dimension))
    steps = np.empty((count, 2, 3))  # the two pieces' steps in the local frame
    gradient0 = np.empty((count, dimension))
    half_inverse_curvature = np.empty(count)
    have_curvature = False
    for _ in range(_ITERATIONS):
        best_f = f.min()
        relevant = np.empty(count, dtype=np.bool_)
        for i in range(count):
            relevant[i] = f[i] <= best_f + _IRRELEVANT_MARGIN
        if have_curvature:
            # Cheap test with the previous point's curvature (factor 4 for its change).
            converged = True
            for i in range(count):
                _row(
                    stacked,
                    owners[i],
                    v[i, 0],
                    v[i, 1],
                    v[i, 2],
                    tangents0[i],
                    0.0,
                    False,
                    gradient,
                    hessian,
                    work,
                    b,
                )
                bound = 0.0
                for d in range(dimension):
                    bound += gradient[d] * gradient[d]
                if relevant[i] and not (
                    bound * half_inverse_curvature[i] < 0.25 * _CONVERGED_DECREASE
                ):
                    converged = False
                    break
            if converged:
                break
        converged = True
        for i in range(count):
            lowest_pieces = np.empty(2)
            ratio0 = 0.0
            predicted = 0.0
            for piece in range(2):
                ratio = _row(
                    stacked,
                    owners[i],
                    v[i, 0],
                    v[i, 1],
                    v[i, 2],
                    tangents0[i],
                    float(piece),
                    True,
                    gradient,
                    hessian,
                    work,
                    b,
                )
                lowest_pieces[piece] = _newton_step(gradient, hessian, coordinates)
                for axis in range(3):
                    total = 0.0
                    for d in range(dimension):
                        total += b[axis, d] * coordinates[d]
                    steps[i, piece, axis] = total
                if piece == 0:
                    ratio0 = ratio
                    for d in range(dimension):
                        gradient0[i, d] = gradient[d]
                        predicted -= 0.5 * gradient[d] * coordinates[d]
            curvature = lowest_pieces[0]
            if ratio0 > 0.9:
                curvature = min(lowest_pieces[0], lowest_pieces[1])
            half_inverse_curvature[i] = 0.5 / max(curvature, 1e-9) if curvature > 1e-9 else 1e300
            if relevant[i] and not (predicted < _CONVERGED_DECREASE and lowest_pieces[0] > -1e-12):
                converged = False
        have_curvature = True
        if converged:
            break
        moved = False
        for i in range(count):
            f_before = f[i]
            best_trial = np.inf
            best_s = 0.0
            bx = by = bz = 0.0
            for piece in range(2):
                for length in _LENGTHS:
                    x = v[i, 0] + length * steps[i, piece, 0]
                    y = v[i, 1] + length * steps[i, piece, 1]
                    z = v[i, 2] + length * steps[i, piece, 2]
                    norm = math.sqrt(x * x + y * y + z * z)
                    x, y, z = x / norm, y / norm, z / norm
                    trial_f, trial_s = _cost(stacked, owners[i], x, y, z)
                    if trial_f < best_trial:
                        best_trial, best_s, bx, by, bz = trial_f, trial_s, x, y, z
            v[i, 0], v[i, 1], v[i, 2] = bx, by, bz
            f[i] = best_trial
            strength[i] = best_s
            if not (f_before - best_trial < 1e-14):
                moved = True
        if not moved:
            break


@numba.njit(cache=True)
def solve_continuous(
    stacked,
    grid,
    grid_features,
    grid_pairs,
    grid_tangents,
    grid_neighbours,
    separation_cos,
    second_seed_margin,
    stencil,
):
    """Compiled ``inverse.solve_continuous``: (position, local direction (3,), s, f per source)."""
    count = stacked.shape[0]
    points = grid.shape[0]
    grid_f, _ = _grid_costs(stacked, grid_features, grid_pairs)
    first = np.empty(count, dtype=np.int64)
    for j in range(count):
        best = 0
        for g in range(1, points):
            if grid_f[j, g] < grid_f[j, best]:
                best = g
        first[j] = best
    lowest_first = np.inf
    for j in range(count):
        lowest_first = min(lowest_first, grid_f[j, first[j]])
    # Second seeds: the best grid point of a source away from its first, if it is a local
    # minimum of the grid and nearly as good as the best of all sources.
    extra = np.empty(count, dtype=np.int64)
    extra_seed = np.empty(count, dtype=np.int64)
    extras = 0
    for j in range(count):
        anchor = first[j]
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
            extra[extras] = j
            extra_seed[extras] = second
            extras += 1
    total = count + extras
    owners = np.empty(total, dtype=np.int64)
    seeds = np.empty(total, dtype=np.int64)
    for j in range(count):
        owners[j] = j
        seeds[j] = first[j]
    for e in range(extras):
        owners[count + e] = extra[e]
        seeds[count + e] = extra_seed[e]
    v = np.empty((total, 3))
    tangents = np.empty((total, 3, grid_tangents.shape[2]))
    for i in range(total):
        v[i] = grid[seeds[i]]
        tangents[i] = grid_tangents[seeds[i]]
    f, s = _refine(stacked, owners, v, tangents, stencil)
    _polish(stacked, owners, v, tangents, f, s)
    best = 0
    for i in range(1, total):
        if f[i] < f[best]:
            best = i
    per_source = f[:count].copy()
    for e in range(extras):
        per_source[extra[e]] = min(per_source[extra[e]], f[count + e])
    return owners[best], v[best].copy(), s[best], per_source


@numba.njit(cache=True)
def solve_discrete(
    stacked,
    equator,
    equator_features,
    equator_pairs,
    equator_tangents,
    poles,
    pole_features,
    pole_pairs,
    stencil,
):
    """Compiled ``inverse.solve_discrete`` (theta in {0, 90, 180} degrees); same return."""
    count = stacked.shape[0]
    equator_f, _ = _grid_costs(stacked, equator_features, equator_pairs)
    owners = np.arange(count)
    v = np.empty((count, 3))
    tangents = np.empty((count, 3, equator_tangents.shape[2]))
    for j in range(count):
        seed = 0
        for g in range(1, equator.shape[0]):
            if equator_f[j, g] < equator_f[j, seed]:
                seed = g
        v[j] = equator[seed]
        tangents[j] = equator_tangents[seed]
    f, s = _refine(stacked, owners, v, tangents, stencil)
    _polish(stacked, owners, v, tangents, f, s)
    pole_f, pole_s = _grid_costs(stacked, pole_features, pole_pairs)
    per_source = np.empty(count)
    mode = np.empty(count, dtype=np.int64)
    for j in range(count):
        mode[j] = 0
        per_source[j] = f[j]
        for pole in range(2):  # theta = 0, then theta = 180 degrees
            if pole_f[j, pole] < per_source[j]:
                per_source[j] = pole_f[j, pole]
                mode[j] = pole + 1
    best = 0
    for j in range(1, count):
        if per_source[j] < per_source[best]:
            best = j
    if mode[best] == 0:
        return best, v[best].copy(), s[best], per_source
    pole = mode[best] - 1
    return best, poles[pole].copy(), pole_s[best, pole], per_source


@numba.njit(cache=True)
def build_problem(rho_hat, magnitudes, local_basis, transform, target, target_norm, max_dipole):
    """Compiled per-source preparation of ``inverse._build_problem`` (target_norm > 0).

    Args:
        rho_hat: (k, 3) unit vectors from the sources to the object.
        magnitudes: (k, 5) Eq. 1 magnitudes per A^2 m^4 (F0, T0, F90, Fphi, Ttheta).
        local_basis: (5, 30) ``inverse._LOCAL_BASIS``.
        transform: A as a (6, 6) matrix.
        target: (6,) y.

    Returns:
        (frames (k, 3, 3), wrench_basis (k, 6, 5), scaled (k, 6, 5), stacked (k, 6, 5), finite):
        as the fields of ``inverse.InverseProblem``; ``finite`` is False if anything overflowed.
    """
    count = rho_hat.shape[0]
    frames = np.empty((count, 3, 3))
    wrench_basis = np.empty((count, 6, 5))
    scaled = np.empty((count, 6, 5))
    stacked = np.empty((count, 6, 5))
    local = np.empty((6, 5))
    factor = max_dipole * max_dipole / target_norm
    finite = True
    for j in range(count):
        # Householder frame of ``inverse.orthonormal_frames``: third column rho_hat.
        sign = math.copysign(1.0, rho_hat[j, 2])
        m0, m1, m2 = sign * rho_hat[j, 0], sign * rho_hat[j, 1], sign * rho_hat[j, 2]
        w = (m0, m1, m2 + 1.0)
        scale = 1.0 / (1.0 + m2)
        for a in range(3):
            for b in range(3):
                value = w[a] * scale * w[b] - (1.0 if a == b else 0.0)
                frames[j, a, b] = value * sign if b > 0 else value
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
                    for b in range(3):
                        total += frames[j, a, b] * local[3 * half + b, feature]
                    wrench_basis[j, 3 * half + a, feature] = total
        for a in range(6):
            for feature in range(5):
                total = 0.0
                for b in range(6):
                    total += transform[a, b] * wrench_basis[j, b, feature]
                scaled[j, a, feature] = total * factor
        for feature in range(5):
            total = 0.0
            for a in range(6):
                total += target[a] * scaled[j, a, feature]
            stacked[j, 0, feature] = total / target_norm
            for other in range(5):
                total = 0.0
                for a in range(6):
                    total += scaled[j, a, feature] * scaled[j, a, other]
                stacked[j, 1 + feature, other] = total
        for a in range(6):
            for feature in range(5):
                if not math.isfinite(stacked[j, a, feature]):
                    finite = False
    return frames, wrench_basis, scaled, stacked, finite
