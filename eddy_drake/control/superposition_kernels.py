"""Compiled (numba) kernels of the superposition inverse (``eddy_drake.control.superposition_inverse``).

The problem, scaled (see that module): x in R^N (N = 6 n, per source the 3 x 2 block
X_i = [Re M_i, Im M_i] / c), the scaled wrench q_k(x) = x^T P_k x, the cost f(x) = |y - q(x)|^2 with
|y| = 1, and per source the spectral-norm bound ||X_i||_2 <= 1 (the peak dipole over the cycle at
most the cap c).

Per start: projected Levenberg-Marquardt with an active set.  The Jacobian is J = 2 [P_k x]_k
(6 x N, N >> 6), so the damped step d = T J^T (J T J^T + mu I)^-1 e is a 6 x 6 solve; T projects
out the outward normals of the sources at their bound (u_j v_j^T for each singular direction at
sigma = 1 that the unconstrained step would push outward), and the new point is the Euclidean
projection onto the bounds (singular values clipped at 1).  After every accepted step the common
scale of x takes its closed-form optimum: q(t x) = t^2 q(x), so s = t^2 enters linearly and the best
s is clip(y . q / q . q, 0, 1 / max_i sigma_1(X_i)^2).

Power term (``power_weight`` lambda > 0): f(x) = |y - q(x)|^2 + lambda x^T W x with W the scaled coil
power form (symmetric, positive semidefinite).  Its gradient 2 lambda W x and Hessian 2 lambda W enter
every stage: the LM step becomes the N x N Gauss-Newton system T (J^T J + lambda W + mu I) T d =
T (J^T e - lambda W x) on the free directions (for lambda = 0 the same step as the 6 x 6 form, by the
push-through identity), the closed-form scale s = (y . q - lambda x^T W x / 2) / q . q, and the
Newton and barrier Hessians.  With lambda = 0 every stage skips the term and runs exactly the
arithmetic of the problem without it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_ACTIVE = 1.0 - 1e-7  # a singular value this close to the bound counts as at the bound


@njit(cache=True)
def _block_svd(block):
    """(sigma (2,), v (2, 2) columns, u (3, 2) columns) of a 3 x 2 block, sigma descending."""
    g00 = block[0, 0] ** 2 + block[1, 0] ** 2 + block[2, 0] ** 2
    g11 = block[0, 1] ** 2 + block[1, 1] ** 2 + block[2, 1] ** 2
    g01 = block[0, 0] * block[0, 1] + block[1, 0] * block[1, 1] + block[2, 0] * block[2, 1]
    half_trace = 0.5 * (g00 + g11)
    radius = np.sqrt(0.25 * (g00 - g11) ** 2 + g01 * g01)
    lam = np.array([half_trace + radius, max(half_trace - radius, 0.0)])
    v = np.empty((2, 2))
    if radius > 1e-300:
        # Eigenvector of the larger eigenvalue: (g01, lam0 - g00) or (lam0 - g11, g01).
        a0, a1 = g01, lam[0] - g00
        b0, b1 = lam[0] - g11, g01
        if a0 * a0 + a1 * a1 >= b0 * b0 + b1 * b1:
            norm = np.sqrt(a0 * a0 + a1 * a1)
            v[0, 0], v[1, 0] = a0 / norm, a1 / norm
        else:
            norm = np.sqrt(b0 * b0 + b1 * b1)
            v[0, 0], v[1, 0] = b0 / norm, b1 / norm
    else:
        v[0, 0], v[1, 0] = 1.0, 0.0
    v[0, 1], v[1, 1] = -v[1, 0], v[0, 0]
    sigma = np.sqrt(lam)
    return sigma, v


@njit(cache=True)
def _source_block(x, i, block):
    """Source i's 3 x 2 block X_i = [Re M_i, Im M_i] of x (N,) into ``block``."""
    for r in range(3):
        block[r, 0] = x[6 * i + r]
        block[r, 1] = x[6 * i + 3 + r]


@njit(cache=True)
def project(x, count):
    """Euclidean projection onto ||X_i||_2 <= 1 for every source (singular values clipped)."""
    out = x.copy()
    block = np.empty((3, 2))
    for i in range(count):
        _source_block(x, i, block)
        sigma, v = _block_svd(block)
        if sigma[0] <= 1.0:
            continue
        # X (I + sum_j (f_j - 1) v_j v_j^T), f_j = min(1, 1 / sigma_j)
        for j in range(2):
            f = 1.0 if sigma[j] <= 1.0 else 1.0 / sigma[j]
            if f == 1.0:
                continue
            for r in range(3):
                xv = block[r, 0] * v[0, j] + block[r, 1] * v[1, j]
                out[6 * i + r] += (f - 1.0) * xv * v[0, j]
                out[6 * i + 3 + r] += (f - 1.0) * xv * v[1, j]
    return out


@njit(cache=True)
def largest_singular_value(x, count):
    worst = 0.0
    block = np.empty((3, 2))
    for i in range(count):
        _source_block(x, i, block)
        sigma, _ = _block_svd(block)
        worst = max(worst, sigma[0])
    return worst


@njit(cache=True)
def evaluate(p, x):
    """(q (6,), px (6, N)) with q_k = x^T P_k x and px[k] = P_k x."""
    size = x.shape[0]
    px = np.zeros((6, size))
    q = np.zeros(6)
    for k in range(6):
        for a in range(size):
            total = 0.0
            for b in range(size):
                total += p[k, a, b] * x[b]
            px[k, a] = total
        q[k] = np.dot(px[k], x)
    return q, px


@njit(cache=True)
def _cost(y, q):
    total = 0.0
    for k in range(6):
        total += (y[k] - q[k]) ** 2
    return total


@njit(cache=True)
def _objective(y, q, x, power, power_weight):
    """|y - q|^2 + lambda x^T W x (the tracking cost alone when lambda = 0)."""
    total = _cost(y, q)
    if power_weight > 0.0:
        total += power_weight * np.dot(x, power @ x)
    return total


@njit(cache=True)
def best_scale(p, y, x, count, power, power_weight):
    """x scaled by the optimal common factor (closed form in s = t^2, clipped to the bounds)."""
    q, _ = evaluate(p, x)
    qq = np.dot(q, q)
    yq = np.dot(y, q)
    if power_weight > 0.0:
        yq -= 0.5 * power_weight * np.dot(x, power @ x)  # d/ds of s lambda x^T W x
    worst = largest_singular_value(x, count)
    if worst <= 0.0 or qq <= 0.0:
        return x
    upper = 1.0 / (worst * worst)
    s = yq / qq
    if s <= 0.0:
        s = 1e-2 * upper  # pointing away: keep a small start rather than the stationary x = 0
    s = min(s, upper)
    return x * np.sqrt(s)


@njit(cache=True)
def _outward_normals(x, direction, count, normals, normal_count, held):
    """Appends to ``normals`` the outward normals, for ``direction``, of the sources at their bound
    not yet ``held``; returns the new count."""
    block = np.empty((3, 2))
    step = np.empty((3, 2))
    for i in range(count):
        if held[i]:
            continue
        _source_block(x, i, block)
        _source_block(direction, i, step)
        sigma, v = _block_svd(block)
        if sigma[0] < _ACTIVE:
            continue
        if sigma[1] >= _ACTIVE:
            # Circular at the bound: any basis diagonalises X^T X = I; take the one of
            # sym(X^T dX), whose positive eigen-directions are the outward ones.
            s00 = s11 = s01 = 0.0
            for r in range(3):
                s00 += block[r, 0] * step[r, 0]
                s11 += block[r, 1] * step[r, 1]
                s01 += 0.5 * (block[r, 0] * step[r, 1] + block[r, 1] * step[r, 0])
            half = 0.5 * (s00 + s11)
            radius = np.sqrt(0.25 * (s00 - s11) ** 2 + s01 * s01)
            eig = (half + radius, half - radius)
            a0, a1 = s01, eig[0] - s00
            b0, b1 = eig[0] - s11, s01
            if a0 * a0 + a1 * a1 >= b0 * b0 + b1 * b1 and a0 * a0 + a1 * a1 > 0.0:
                norm = np.sqrt(a0 * a0 + a1 * a1)
                v[0, 0], v[1, 0] = a0 / norm, a1 / norm
            elif b0 * b0 + b1 * b1 > 0.0:
                norm = np.sqrt(b0 * b0 + b1 * b1)
                v[0, 0], v[1, 0] = b0 / norm, b1 / norm
            v[0, 1], v[1, 1] = -v[1, 0], v[0, 0]
            active = 2
        else:
            active = 1
        for j in range(active):
            # normal u_j v_j^T with u_j = X v_j / sigma_j; outward when <normal, dX> > 0
            normal = np.zeros(6)
            for r in range(3):
                u = (block[r, 0] * v[0, j] + block[r, 1] * v[1, j]) / sigma[j]
                normal[r] = u * v[0, j]
                normal[3 + r] = u * v[1, j]
            along = 0.0
            for r in range(6):
                along += normal[r] * direction[6 * i + r]
            if along > 0.0:
                normals[normal_count, :] = 0.0
                normals[normal_count, 6 * i : 6 * i + 6] = normal
                normal_count += 1
                held[i] = True
    return normal_count


@njit(cache=True)
def _step(jac, e, mu, normals, normal_count):
    """d = T J^T (J T J^T + mu I)^-1 e, T = I - sum n n^T over the (orthonormal) normals."""
    size = jac.shape[1]
    reduced = jac.copy()
    for c in range(normal_count):
        for k in range(6):
            along = np.dot(reduced[k], normals[c])
            reduced[k] -= along * normals[c]
    gram = reduced @ reduced.T
    for k in range(6):
        gram[k, k] += mu
    solution = np.linalg.solve(gram, e)
    d = np.zeros(size)
    for k in range(6):
        d += solution[k] * reduced[k]
    return d


@njit(cache=True)
def _step_with_power(jac, e, mu, normals, normal_count, x, power, power_weight):
    """The Gauss-Newton step of |e - J d|^2 + lambda (x + d)^T W (x + d) + mu |d|^2 over d = T d:
    (T H T + I - T) d = T g, H = J^T J + lambda W + mu I, g = J^T e - lambda W x (N x N)."""
    size = jac.shape[1]
    hess = jac.T @ jac + power_weight * power
    grad = jac.T @ e - power_weight * (power @ x)
    for a in range(size):
        hess[a, a] += mu
    if normal_count > 0:
        projector = np.eye(size)
        for c in range(normal_count):
            projector -= np.outer(normals[c], normals[c])
        hess = projector @ hess @ projector + (np.eye(size) - projector)
        grad = projector @ grad
    return np.linalg.solve(hess, grad)


@njit(cache=True)
def _lm_step(jac, e, mu, normals, normal_count, x, power, power_weight):
    if power_weight > 0.0:
        return _step_with_power(jac, e, mu, normals, normal_count, x, power, power_weight)
    return _step(jac, e, mu, normals, normal_count)


@njit(cache=True)
def levenberg_marquardt(p, y, x, count, iterations, tolerance, power, power_weight):
    """Projected, active-set LM from x; returns (x, f, iterations used)."""
    size = x.shape[0]
    x = best_scale(p, y, project(x, count), count, power, power_weight)
    q, px = evaluate(p, x)
    f = _objective(y, q, x, power, power_weight)
    mu = 1e-3
    normals = np.zeros((2 * count, size))
    used = 0
    quiet = 0
    for it in range(iterations):
        used = it + 1
        if f < 1e-16:
            break
        e = y - q
        jac = 2.0 * px
        # Unconstrained step first; the normals it pushes against are then held fixed (twice: a
        # reduced step can push against a bound the first one did not).
        held = np.zeros(count, dtype=np.bool_)
        # np.int64(0), not 0: numba types a literal argument as its own specialisation and would
        # compile the step and everything it calls twice.
        normal_count = np.int64(0)
        d = _lm_step(jac, e, mu, normals, normal_count, x, power, power_weight)
        for _ in range(2):
            added = _outward_normals(x, d, count, normals, normal_count, held)
            if added == normal_count:
                break
            normal_count = added
            d = _lm_step(jac, e, mu, normals, normal_count, x, power, power_weight)
        candidate = project(x + d, count)
        q_new, px_new = evaluate(p, candidate)
        f_new = _objective(y, q_new, candidate, power, power_weight)
        if f_new < f:
            scaled = best_scale(p, y, candidate, count, power, power_weight)
            q_s, px_s = evaluate(p, scaled)
            f_s = _objective(y, q_s, scaled, power, power_weight)
            if f_s < f_new:
                candidate, q_new, px_new, f_new = scaled, q_s, px_s, f_s
            decrease = f - f_new
            x, q, px, f = candidate, q_new, px_new, f_new
            mu = max(mu / 3.0, 1e-9)
            if decrease < tolerance * (f + 1e-12):
                quiet += 1
                if quiet >= 2:
                    break
            else:
                quiet = 0
        else:
            mu *= 8.0
            if mu > 1e8:
                break
    return x, f, used


# ---------------------------------------------------------------------------------------------
# Newton polish: saturated sources on their extreme points (circular dipoles at the cap).
# ---------------------------------------------------------------------------------------------


@njit(cache=True)
def _cross_matrix_into(out, row, col, vector, sign):
    # out[row:row+3, col:col+3] = sign * [vector]x
    out[row + 0, col + 1] += -sign * vector[2]
    out[row + 0, col + 2] += sign * vector[1]
    out[row + 1, col + 0] += sign * vector[2]
    out[row + 1, col + 2] += -sign * vector[0]
    out[row + 2, col + 0] += -sign * vector[1]
    out[row + 2, col + 1] += sign * vector[0]


@njit(cache=True)
def _rotate(vector, omega):
    """Exp([omega]x) vector (Rodrigues)."""
    angle = np.sqrt(omega[0] ** 2 + omega[1] ** 2 + omega[2] ** 2)
    if angle < 1e-12:
        return vector + np.cross(omega, vector)
    axis = omega / angle
    c, s = np.cos(angle), np.sin(angle)
    return vector * c + np.cross(axis, vector) * s + axis * np.dot(axis, vector) * (1.0 - c)


@njit(cache=True)
def orthonormalize(x, count, circular):
    """The nearest circular dipole at the cap (polar factor of X_i) for each ``circular`` source."""
    out = x.copy()
    for i in range(count):
        if not circular[i]:
            continue
        a = x[6 * i : 6 * i + 3].copy()
        b = x[6 * i + 3 : 6 * i + 6].copy()
        if np.dot(a, a) + np.dot(b, b) < 1e-24:
            a = np.array([1.0, 0.0, 0.0])
            b = np.array([0.0, 1.0, 0.0])
        # Polar factor of [a b] = X (X^T X)^-1/2 via the 2 x 2 eigen-decomposition.
        block = np.empty((3, 2))
        block[:, 0] = a
        block[:, 1] = b
        sigma, v = _block_svd(block)
        if sigma[1] < 1e-9:  # rank one: complete with a perpendicular direction
            u0 = (block @ v[:, 0]) / sigma[0]
            helper = np.array([1.0, 0.0, 0.0]) if abs(u0[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            u1 = helper - np.dot(helper, u0) * u0
            u1 /= np.sqrt(np.dot(u1, u1))
        else:
            u0 = (block @ v[:, 0]) / sigma[0]
            u1 = (block @ v[:, 1]) / sigma[1]
        for r in range(3):
            out[6 * i + r] = u0[r] * v[0, 0] + u1[r] * v[0, 1]
            out[6 * i + 3 + r] = u0[r] * v[1, 0] + u1[r] * v[1, 1]
    return out


@njit(cache=True)
def newton_polish(p, y, x, count, circular, iterations, tolerance, power, power_weight):
    """Newton with the exact Hessian; ``circular`` sources move on X^T X = I (rotations, 3 dof),
    the others freely (6 dof, projected onto their bound).  Returns (x, f)."""
    size = x.shape[0]
    x = orthonormalize(x, count, circular)
    x = project(x, count)
    q, px = evaluate(p, x)
    f = _objective(y, q, x, power, power_weight)
    offsets = np.zeros(count + 1, dtype=np.int64)
    for i in range(count):
        offsets[i + 1] = offsets[i] + (3 if circular[i] else 6)
    dof = offsets[count]
    for _ in range(iterations):
        e = y - q
        grad_x = np.zeros(size)
        hess_x = np.zeros((size, size))
        for k in range(6):
            for a in range(size):
                grad_x[a] -= 4.0 * e[k] * px[k, a]
                for b in range(size):
                    hess_x[a, b] += 8.0 * px[k, a] * px[k, b] - 4.0 * e[k] * p[k, a, b]
        if power_weight > 0.0:
            grad_x += 2.0 * power_weight * (power @ x)
            hess_x += 2.0 * power_weight * power
        tangent = np.zeros((size, dof))
        for i in range(count):
            col = offsets[i]
            if circular[i]:
                _cross_matrix_into(tangent, 6 * i, col, x[6 * i : 6 * i + 3], -1.0)
                _cross_matrix_into(tangent, 6 * i + 3, col, x[6 * i + 3 : 6 * i + 6], -1.0)
            else:
                for r in range(6):
                    tangent[6 * i + r, col + r] = 1.0
        grad = tangent.T @ grad_x
        hess = tangent.T @ hess_x @ tangent
        for i in range(count):
            if not circular[i]:
                continue
            col = offsets[i]
            for part in range(2):
                vec = x[6 * i + 3 * part : 6 * i + 3 * part + 3]
                g = grad_x[6 * i + 3 * part : 6 * i + 3 * part + 3]
                gv = np.dot(g, vec)
                for l in range(3):
                    for m in range(3):
                        hess[col + l, col + m] += 0.5 * (g[m] * vec[l] + g[l] * vec[m])
                    hess[col + l, col + l] -= gv
        eigenvalues, eigenvectors = np.linalg.eigh(hess)
        shift = max(0.0, -eigenvalues[0]) + 1e-9 * max(1.0, abs(eigenvalues[-1]))
        coefficients = -(eigenvectors.T @ grad) / (eigenvalues + shift)
        step = eigenvectors @ coefficients
        predicted = -0.5 * np.dot(grad, step)
        if predicted < tolerance * (f + 1e-12):
            break
        improved = False
        length = 1.0
        for _ in range(8):
            candidate = x.copy()
            for i in range(count):
                col = offsets[i]
                if circular[i]:
                    omega = length * step[col : col + 3]
                    candidate[6 * i : 6 * i + 3] = _rotate(x[6 * i : 6 * i + 3], omega)
                    candidate[6 * i + 3 : 6 * i + 6] = _rotate(x[6 * i + 3 : 6 * i + 6], omega)
                else:
                    for r in range(6):
                        candidate[6 * i + r] += length * step[col + r]
            candidate = project(orthonormalize(candidate, count, circular), count)
            q_new, px_new = evaluate(p, candidate)
            f_new = _objective(y, q_new, candidate, power, power_weight)
            if f_new < f:
                x, q, px, f = candidate, q_new, px_new, f_new
                improved = True
                break
            length *= 0.5
        if not improved:
            break
    return x, f


@njit(cache=True)
def wants_more(p, y, x, count, power, power_weight):
    """Per source: True when scaling that source up would lower the cost (d f / d t < 0)."""
    q, px = evaluate(p, x)
    e = y - q
    out = np.zeros(count, dtype=np.bool_)
    wx = power @ x if power_weight > 0.0 else x
    for i in range(count):
        # d/dt f(x with x_i -> (1 + t) x_i) at 0 = -4 sum_k e_k (P_k x) . x_i (+ 2 lambda x_i . (W x)_i)
        total = 0.0
        for k in range(6):
            for r in range(6):
                total += e[k] * px[k, 6 * i + r] * x[6 * i + r]
        slope = -4.0 * total
        if power_weight > 0.0:
            slope += 2.0 * power_weight * np.dot(x[6 * i : 6 * i + 6], wx[6 * i : 6 * i + 6])
        out[i] = slope < 0.0
    return out


@njit(cache=True)
def solve_hybrid(p, y, seeds, count, race, keep, lm, newton, tolerance):
    """``solve_hybrid_with_power`` without the power term (lambda = 0)."""
    # A (1, 1) power matrix made here, never read: a module-level array would reach the kernel
    # as a read-only global, a second specialisation of the whole solver to compile.
    return solve_hybrid_with_power(
        p, y, seeds, count, race, keep, lm, newton, tolerance, np.zeros((1, 1)), 0.0
    )


@njit(cache=True)
def solve_hybrid_with_power(
    p,
    y,
    seeds,
    count,
    race_iterations,
    keep,
    lm_iterations,
    newton_iterations,
    tolerance,
    power,
    power_weight,
):
    """Race the seeds with LM; the best ``keep`` continue with LM, then each is polished by Newton
    with its saturated sources on circular dipoles at the cap (and once more after releasing the
    sources that would rather shrink).  ``power`` W (N, N) with weight lambda (0: unused, any
    shape).  Returns the best (x, f)."""
    starts = seeds.shape[0]
    size = seeds.shape[1]
    raced = np.empty((starts, size))
    costs = np.empty(starts)
    for s in range(starts):
        x, f, _ = levenberg_marquardt(
            p, y, seeds[s], count, race_iterations, tolerance, power, power_weight
        )
        raced[s] = x
        costs[s] = f
    order = np.argsort(costs)
    best_x = raced[order[0]].copy()
    best_f = costs[order[0]]
    for r in range(min(keep, starts)):
        x, f, _ = levenberg_marquardt(
            p, y, raced[order[r]], count, lm_iterations, tolerance, power, power_weight
        )
        if f < best_f:
            best_f, best_x = f, x
        if f < 1e-14:
            break
        block = np.empty((3, 2))
        circular = np.zeros(count, dtype=np.bool_)
        for i in range(count):
            _source_block(x, i, block)
            sigma, _ = _block_svd(block)
            circular[i] = sigma[0] > 0.999
        for _attempt in range(2):
            # With a power term the optimum is often inside the caps with a nonzero residual,
            # where Gauss-Newton converges only linearly: polish it by Newton too.
            if not circular.any() and power_weight <= 0.0:
                break
            xp, fp = newton_polish(
                p, y, x, count, circular, newton_iterations, tolerance, power, power_weight
            )
            if fp < best_f:
                best_f, best_x = fp, xp
            more = wants_more(p, y, xp, count, power, power_weight)
            changed = False
            for i in range(count):
                if circular[i] and not more[i]:
                    circular[i] = False
                    changed = True
            if not changed:
                break
            x = xp
    return best_x, best_f


# ---------------------------------------------------------------------------------------------
# Interior-point polish: a log barrier on the caps.
# ---------------------------------------------------------------------------------------------


@njit(cache=True)
def _barrier_parts(x, count, want_hessian, grad, hess):
    """phi(x) = -sum_i log det(I - X_i^T X_i) (inf outside the bounds); adds its gradient (and, if
    ``want_hessian``, its block-diagonal Hessian) into ``grad`` and ``hess``.

    With A = I - X^T X: grad_X phi = 2 X A^-1 and the Hessian applied to dX is
    2 dX A^-1 + 2 X A^-1 (dX^T X + X^T dX) A^-1.  phi is convex: -log det of the Schur complement
    of [[I, X], [X^T, I]], affine in X."""
    total = 0.0
    for i in range(count):
        a = x[6 * i : 6 * i + 3]
        b = x[6 * i + 3 : 6 * i + 6]
        g00 = np.dot(a, a)
        g11 = np.dot(b, b)
        g01 = np.dot(a, b)
        a00 = 1.0 - g00
        a11 = 1.0 - g11
        a01 = -g01
        det = a00 * a11 - a01 * a01
        if a00 <= 0.0 or det <= 0.0:
            return np.inf
        total -= np.log(det)
        # Ainv
        i00 = a11 / det
        i11 = a00 / det
        i01 = -a01 / det
        # grad = 2 X Ainv: columns: col0 = 2 (a i00 + b i01), col1 = 2 (a i01 + b i11)
        for r in range(3):
            grad[6 * i + r] += 2.0 * (a[r] * i00 + b[r] * i01)
            grad[6 * i + 3 + r] += 2.0 * (a[r] * i01 + b[r] * i11)
        if want_hessian:
            # H[dX] = 2 dX Ainv + 2 X Ainv (dX^T X + X^T dX) Ainv
            xa0 = np.empty(3)
            xa1 = np.empty(3)
            for r in range(3):
                xa0[r] = a[r] * i00 + b[r] * i01  # (X Ainv) col 0
                xa1[r] = a[r] * i01 + b[r] * i11
            for c in range(6):
                da = np.zeros(3)
                db = np.zeros(3)
                if c < 3:
                    da[c] = 1.0
                else:
                    db[c - 3] = 1.0
                # dG = dX^T X + X^T dX (2x2)
                d00 = 2.0 * np.dot(da, a)
                d11 = 2.0 * np.dot(db, b)
                d01 = np.dot(da, b) + np.dot(a, db)
                # S = dG Ainv... we need Ainv dG Ainv: M = Ainv dG Ainv
                # t = dG Ainv
                t00 = d00 * i00 + d01 * i01
                t01 = d00 * i01 + d01 * i11
                t10 = d01 * i00 + d11 * i01
                t11 = d01 * i01 + d11 * i11
                m00 = i00 * t00 + i01 * t10
                m01 = i00 * t01 + i01 * t11
                m10 = i01 * t00 + i11 * t10
                m11 = i01 * t01 + i11 * t11
                for r in range(3):
                    col0 = 2.0 * (da[r] * i00 + db[r] * i01) + 2.0 * (a[r] * m00 + b[r] * m10)
                    col1 = 2.0 * (da[r] * i01 + db[r] * i11) + 2.0 * (a[r] * m01 + b[r] * m11)
                    hess[6 * i + r, 6 * i + c] += col0
                    hess[6 * i + 3 + r, 6 * i + c] += col1
    return total


@njit(cache=True)
def barrier_newton(
    p, y, x, count, mu_start, mu_end, shrink, iterations, stage_tolerance, power, power_weight
):
    """Log-barrier path f(x) + mu phi(x), mu from ``mu_start`` down by ``shrink`` to ``mu_end``,
    each stage by Newton with the exact Hessian (eigenvalues replaced by their absolute values,
    a trust in the curvature of the cap that the active-set LM lacks) and a backtracking line
    search that stays strictly inside the bounds.  Returns (x, f(x)); x strictly feasible."""
    size = x.shape[0]
    mu = mu_start
    while True:
        for _ in range(iterations):
            q, px = evaluate(p, x)
            e = y - q
            grad = np.zeros(size)
            hess = np.zeros((size, size))
            phi = _barrier_parts(x, count, np.bool_(True), grad, hess)  # not literal (above)
            grad *= mu
            hess *= mu
            f = _objective(y, q, x, power, power_weight)
            value = f + mu * phi
            for k in range(6):
                for a in range(size):
                    grad[a] -= 4.0 * e[k] * px[k, a]
                    for b in range(size):
                        hess[a, b] += 8.0 * px[k, a] * px[k, b] - 4.0 * e[k] * p[k, a, b]
            if power_weight > 0.0:
                grad += 2.0 * power_weight * (power @ x)
                hess += 2.0 * power_weight * power
            w, v = np.linalg.eigh(hess)
            floor = 1e-10 * max(1.0, abs(w[-1]))
            coeff = -(v.T @ grad) / np.maximum(np.abs(w), floor)
            step = v @ coeff
            slope = np.dot(grad, step)
            if -slope < (stage_tolerance if mu > mu_end else 1e-14):
                break
            t = 1.0
            accepted = False
            for _ls in range(30):
                cand = x + t * step
                dummy_g = np.zeros(size)
                dummy_h = np.zeros((1, 1))
                phi_c = _barrier_parts(cand, count, np.bool_(False), dummy_g, dummy_h)
                if np.isfinite(phi_c):
                    qc, _ = evaluate(p, cand)
                    vc = _objective(y, qc, cand, power, power_weight) + mu * phi_c
                    if vc <= value + 1e-4 * t * slope:
                        x = cand
                        accepted = True
                        break
                t *= 0.5
            if not accepted:
                break
        if mu <= mu_end:
            break
        mu = mu * shrink
    q, _ = evaluate(p, x)
    return x, _objective(y, q, x, power, power_weight)
