"""Compiled (numba) kernel of the known-shape one-source inverse (``eddy_drake.control.response_inverse``).

That module documents the problem; per usable source j the scaled wrench of a rotating dipole about
the unit axis w is the quadratic g_j(w) (6,), g_jk(w) = w^T Q_jk w + b_jk . w, and the cost

    f(s, w) = |y - s g_j(w)|^2 = 1 - 2 s p + s^2 q,   p = y . g_j(w), q = |g_j(w)|^2,  |y| = 1,

with s = m^2 / m_max^2 in [0, 1], its best value s*(w) = clip(p / q, 0, 1) for each axis.  ``solve``

1. evaluates f(s*(w), w) of every source on a fixed direction grid and seeds each source at its
   best ``SEEDS_PER_SOURCE`` local minima of the grid (a grid point no worse than its neighbours).
   On the grid g_jk is linear in nine coefficients of the forms: with the grid's features
   phi(w) = (w0^2, w1^2, w2^2, w0 w1, w0 w2, w1 w2, w0, w1, w2) (``response_inverse.grid_features``),
   g_jk(w) = phi(w) . c_jk, c_jk = (Q_00, Q_11, Q_22, Q_01 + Q_10, Q_02 + Q_20, Q_12 + Q_21, b), so
   every grid point of every source is one matrix product (``grid_costs``);
2. polishes every seed by Newton steps on the sphere in tangent coordinates d (retraction
   w <- (w + T d) / |w + T d|), with the exact Hessian of the reduced cost (the envelope term
   -H_sd H_ds / H_ss where s* is inside (0, 1)) and, as a second trial, that of f at s fixed (the
   saturated piece, where the reduced cost is only C^1), each lifted to be positive definite and
   capped at ``MAX_STEP`` rad; a backtracking line search over lengths 1, 1/2, ..., 1/16 of both
   keeps the best point, so the cost never increases; it stops when no trial lowers the cost by
   more than ``CONVERGED_DECREASE``;
3. returns the best source, s, cost and axis.

Derivatives at w (T (3, 2) an orthonormal tangent basis, J_k = 2 Q_k w + b_k, G = [J_k . T]
(6, 2), r = y - s g): df/ds = -2 r . g, d2f/ds2 = 2 q, df/dd = -2 s G^T r,
d2f/dd2 = 2 s^2 G^T G - 2 s sum_k r_k (2 T^T Q_k T - (J_k . w) I) (the retraction's second-order
term w (-|d|^2 / 2)), d2f/ds dd = -2 G^T r + 2 s G^T g.

Scalar loops and small fixed arrays (no numpy array expressions) for a short compile;
``cache=True`` stores the machine code beside this file (or in numba's cache directory).
"""

from __future__ import annotations

import math

import numba
import numpy as np

_TINY = 1e-300
MAX_STEP = 0.3
CONVERGED_DECREASE = 1e-12
ITERATIONS = 12
SEEDS_PER_SOURCE = 2
_LINE_SEARCH = 5  # lengths 1, 1/2, 1/4, 1/8, 1/16
_OPTIONS = dict(cache=True, error_model="numpy")


@numba.njit(**_OPTIONS)
def _wrench(quadratic, linear, j, w, out):
    """g_j(w) (6,) into ``out``."""
    for k in range(6):
        total = 0.0
        for a in range(3):
            row = linear[j, k, a]
            for b in range(3):
                row += quadratic[j, k, a, b] * w[b]
            total += w[a] * row
        out[k] = total


@numba.njit(**_OPTIONS)
def _reduced_cost(quadratic, linear, target, j, w, g):
    """(f(s*, w), s*) of source j at the unit axis w; ``g`` receives g_j(w)."""
    _wrench(quadratic, linear, j, w, g)
    p = 0.0
    q = 0.0
    for k in range(6):
        p += target[k] * g[k]
        q += g[k] * g[k]
    s = min(max(p / (q + _TINY), 0.0), 1.0)
    return 1.0 + s * (s * q - 2.0 * p), s


@numba.njit(**_OPTIONS)
def _tangents(w, t):
    """An orthonormal tangent basis t (3, 2) at the unit vector w."""
    if abs(w[0]) < 0.9:
        hx, hy, hz = 1.0, 0.0, 0.0
    else:
        hx, hy, hz = 0.0, 1.0, 0.0
    # t0 = normalise(h x w), t1 = w x t0
    ax = hy * w[2] - hz * w[1]
    ay = hz * w[0] - hx * w[2]
    az = hx * w[1] - hy * w[0]
    norm = math.sqrt(ax * ax + ay * ay + az * az)
    ax, ay, az = ax / norm, ay / norm, az / norm
    t[0, 0], t[1, 0], t[2, 0] = ax, ay, az
    t[0, 1] = w[1] * az - w[2] * ay
    t[1, 1] = w[2] * ax - w[0] * az
    t[2, 1] = w[0] * ay - w[1] * ax


@numba.njit(**_OPTIONS)
def _newton_direction(h00, h01, h11, g0, g1, scale, out):
    """-H^-1 g for the 2 x 2 symmetric H lifted to be positive definite, capped at MAX_STEP."""
    half_trace = 0.5 * (h00 + h11)
    radius = math.sqrt(0.25 * (h00 - h11) ** 2 + h01 * h01)
    smallest = half_trace - radius
    floor = 1e-9 * max(scale, _TINY)
    if smallest < floor:
        shift = floor - smallest
        h00 += shift
        h11 += shift
    det = h00 * h11 - h01 * h01
    d0 = -(h11 * g0 - h01 * g1) / det
    d1 = -(-h01 * g0 + h00 * g1) / det
    length = math.sqrt(d0 * d0 + d1 * d1)
    if length > MAX_STEP:
        d0 *= MAX_STEP / length
        d1 *= MAX_STEP / length
    out[0] = d0
    out[1] = d1


@numba.njit(**_OPTIONS)
def _polish(quadratic, linear, target, j, w):
    """Newton on the sphere from w (3,), overwritten with the best axis; returns (f, s)."""
    g = np.empty(6)
    jac = np.empty((6, 3))
    gt = np.empty((6, 2))
    t = np.empty((3, 2))
    qt = np.empty((2, 2))
    steps = np.empty((2, 2))
    trial = np.empty(3)
    best_w = np.empty(3)
    f, s = _reduced_cost(quadratic, linear, target, j, w, g)
    for _ in range(ITERATIONS):
        if s <= 0.0:  # no axis pushes towards the target here: f = 1 is flat
            break
        _tangents(w, t)
        for k in range(6):
            for a in range(3):
                value = linear[j, k, a]
                for b in range(3):
                    value += 2.0 * quadratic[j, k, a, b] * w[b]
                jac[k, a] = value
            for c in range(2):
                gt[k, c] = jac[k, 0] * t[0, c] + jac[k, 1] * t[1, c] + jac[k, 2] * t[2, c]
        grad0 = 0.0
        grad1 = 0.0
        hdd00 = hdd01 = hdd11 = 0.0
        hsd0 = hsd1 = 0.0
        q = 0.0
        for k in range(6):
            r = target[k] - s * g[k]
            q += g[k] * g[k]
            grad0 += -2.0 * s * gt[k, 0] * r
            grad1 += -2.0 * s * gt[k, 1] * r
            hsd0 += -2.0 * gt[k, 0] * r + 2.0 * s * gt[k, 0] * g[k]
            hsd1 += -2.0 * gt[k, 1] * r + 2.0 * s * gt[k, 1] * g[k]
            normal = jac[k, 0] * w[0] + jac[k, 1] * w[1] + jac[k, 2] * w[2]
            for c in range(2):
                for e in range(2):
                    value = 0.0
                    for a in range(3):
                        for b in range(3):
                            value += t[a, c] * quadratic[j, k, a, b] * t[b, e]
                    qt[c, e] = 2.0 * value
            hdd00 += 2.0 * s * s * gt[k, 0] * gt[k, 0] - 2.0 * s * r * (qt[0, 0] - normal)
            hdd01 += 2.0 * s * s * gt[k, 0] * gt[k, 1] - 2.0 * s * r * qt[0, 1]
            hdd11 += 2.0 * s * s * gt[k, 1] * gt[k, 1] - 2.0 * s * r * (qt[1, 1] - normal)
        scale = abs(hdd00) + abs(hdd11) + 2.0 * q
        _newton_direction(hdd00, hdd01, hdd11, grad0, grad1, scale, steps[1])
        if s < 1.0:
            hss = 2.0 * q + _TINY
            _newton_direction(
                hdd00 - hsd0 * hsd0 / hss,
                hdd01 - hsd0 * hsd1 / hss,
                hdd11 - hsd1 * hsd1 / hss,
                grad0,
                grad1,
                scale,
                steps[0],
            )
            trials = 2
        else:
            steps[0, 0] = steps[1, 0]
            steps[0, 1] = steps[1, 1]
            trials = 1
        best_f = f
        for a in range(3):
            best_w[a] = w[a]
        for which in range(trials):
            length = 1.0
            for _ in range(_LINE_SEARCH):
                for a in range(3):
                    trial[a] = w[a] + length * (
                        t[a, 0] * steps[which, 0] + t[a, 1] * steps[which, 1]
                    )
                norm = math.sqrt(trial[0] ** 2 + trial[1] ** 2 + trial[2] ** 2)
                for a in range(3):
                    trial[a] /= norm
                value, _ = _reduced_cost(quadratic, linear, target, j, trial, g)
                if value < best_f:
                    best_f = value
                    for a in range(3):
                        best_w[a] = trial[a]
                    break
                length *= 0.5
        decrease = f - best_f
        for a in range(3):
            w[a] = best_w[a]
        f, s = _reduced_cost(quadratic, linear, target, j, w, g)
        if decrease <= CONVERGED_DECREASE:
            break
    return f, s


@numba.njit(**_OPTIONS)
def grid_costs(quadratic, linear, target, features):
    """f(s*(w), w) (k, G) of every source at every grid direction (step 1): features (G, 9)."""
    count = quadratic.shape[0]
    coefficients = np.empty((9, 6 * count))
    for j in range(count):
        for k in range(6):
            column = 6 * j + k
            q = quadratic[j, k]
            coefficients[0, column] = q[0, 0]
            coefficients[1, column] = q[1, 1]
            coefficients[2, column] = q[2, 2]
            coefficients[3, column] = q[0, 1] + q[1, 0]
            coefficients[4, column] = q[0, 2] + q[2, 0]
            coefficients[5, column] = q[1, 2] + q[2, 1]
            for a in range(3):
                coefficients[6 + a, column] = linear[j, k, a]
    values = features @ coefficients  # (G, 6k)
    size = features.shape[0]
    costs = np.empty((count, size))
    for i in range(size):
        for j in range(count):
            p = 0.0
            q = 0.0
            for k in range(6):
                g = values[i, 6 * j + k]
                p += target[k] * g
                q += g * g
            s = min(max(p / (q + _TINY), 0.0), 1.0)
            costs[j, i] = 1.0 + s * (s * q - 2.0 * p)
    return costs


@numba.njit(**_OPTIONS)
def solve(quadratic, linear, target, grid, features, neighbours):
    """(source position, s, cost, axis (3,)) of the best command over the k sources.

    quadratic (k, 6, 3, 3), linear (k, 6, 3): the scaled g_j; target (6,) unit; grid (G, 3) unit
    directions, features (G, 9) their ``grid_features``; neighbours (G, N) indices of each grid
    point's nearest grid points.
    """
    count = quadratic.shape[0]
    size = grid.shape[0]
    costs = grid_costs(quadratic, linear, target, features)
    w = np.empty(3)
    best_source = 0
    best_cost = math.inf
    best_s = 0.0
    best_axis = np.zeros(3)
    best_axis[2] = 1.0
    chosen = np.empty(SEEDS_PER_SOURCE, dtype=np.int64)
    for j in range(count):
        found = 0
        for _ in range(SEEDS_PER_SOURCE):
            pick = -1
            for i in range(size):
                value = costs[j, i]
                if pick >= 0 and value >= costs[j, pick]:
                    continue
                taken = False
                for c in range(found):
                    if chosen[c] == i:
                        taken = True
                if taken:
                    continue
                local = True
                for n in range(neighbours.shape[1]):
                    if costs[j, neighbours[i, n]] < value:
                        local = False
                        break
                if local:
                    pick = i
            if pick < 0:
                break
            chosen[found] = pick
            found += 1
        for c in range(found):
            for a in range(3):
                w[a] = grid[chosen[c], a]
            f, s = _polish(quadratic, linear, target, j, w)
            if f < best_cost:
                best_cost, best_s, best_source = f, s, j
                for a in range(3):
                    best_axis[a] = w[a]
    if best_cost > 1.0:  # nothing found below doing nothing (every source pushes away)
        best_cost = 1.0
        best_s = 0.0
    return best_source, best_s, best_cost, best_axis
