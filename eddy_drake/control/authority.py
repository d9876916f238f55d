"""Actuation authority of a source layout over a sphere: the largest wrench in each direction.

For a sphere at a point and a wrench direction e (6,), the authority is the largest e . w any
command within the limits produces (the other components free):

* one at a time (the paper's actuation): one source, one rotating dipole of strength m <= m_max.
  Every model's one-source wrench is m^2 g_i(omega_hat) (Eq. 1 and Eqs. 2-16 for Table 1's sets;
  ``physics_model`` for the dipole-order model; ``exact`` for the sphere's multipole solution), so
  the largest e . w is m_max^2 max_i max_omega e . g_i(omega).  ``one_at_a_time`` takes the inner
  maximum on a Fibonacci grid of ``AXES`` axes; ``one_at_a_time_exact`` takes it exactly: e . g_i is
  a quadratic polynomial in omega_hat on the unit sphere (Eqs. 8-16 are quadratic in
  c = omega_hat . rho_hat and linear in omega_hat x rho_hat; a rotating phasor M = m (u - j v)
  gives Re(M^H H M) = m^2 (tr A - omega^T A omega + 2 b . omega) for H = A + jB, B x = b x x), so
  the maximum over the sphere is a trust-region problem with no duality gap:
  max_|w|=1 w^T Q w + b . w = min_{l >= lambda_max(Q)} l + b^T (l I - Q)^-1 b / 4, a convex 1-D
  minimisation solved by bisection (the hard case, b orthogonal to Q's top eigenvector, included).
  The quadratic is fitted exactly from the model at the icosahedron's 12 vertices.
* superposition (the paper's §6): every source's phasor at once within the per-source dipole cap,
  the largest e . w = max x^T S_e x over the bounds, S_e = sum_k e_k P_k (``superposition``'s real
  block form): solved by ``superposition_kernels.solve_hybrid`` as the least-squares problem of an
  unreachable target along e alone.  Maximising an indefinite quadratic form is itself nonconvex;
  the solver's result is a lower bound of the true authority.

Directions: ``planar_force_directions`` (unit forces in the xy plane) and ``torque_directions``
(tank: +-tau_z; 6-DOF: +-tau_x, +-tau_y, +-tau_z).  The guaranteed authority of a point is the
smallest over its directions.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from eddy_drake.common.options import CoefficientSet, OneSourceModel, choices
from eddy_drake.common.validation import as_finite_array, as_positive_array
from eddy_drake.control import superposition_kernels
from eddy_drake.control.inverse import fibonacci_sphere
from eddy_drake.control.superposition_inverse import _real_block_form
from eddy_drake.physics import physics_model, wrench_model
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ

#: Axes of the Fibonacci grid per source of ``one_at_a_time``.
AXES = 2000
#: Planar force directions per point (every 30 degrees).
PLANAR_DIRECTIONS = 12
#: One-source wrench models: the dipole-order model, the exact world, Table 1's sets (Eq. 1).
ONE_SOURCE_MODELS = choices(OneSourceModel)
SETTINGS = ("tank", "6dof")

_GRID_AXES = fibonacci_sphere(AXES)
# Points per chunk of the broadcast (points x sources x axes) evaluation.
_CHUNK = 200_000


def planar_force_directions(count: int = PLANAR_DIRECTIONS) -> np.ndarray:
    """(count, 6) unit forces at angles 2 pi k / count in the xy plane."""
    count = int(count)
    if count < 1:
        raise ValueError(f"count: at least one planar direction (got {count})")
    angles = 2 * np.pi * np.arange(count) / count
    force = np.zeros((count, 6))
    force[:, 0], force[:, 1] = np.cos(angles), np.sin(angles)
    return force


def torque_directions(setting: str) -> np.ndarray:
    """Unit torques: tank (2, 6) +-tau_z; 6-DOF (6, 6) +-tau_x, +-tau_y, +-tau_z."""
    if setting == "tank":
        torque = np.zeros((2, 6))
        torque[0, 5], torque[1, 5] = 1.0, -1.0
    elif setting == "6dof":
        torque = np.zeros((6, 6))
        for axis in range(3):
            torque[2 * axis, 3 + axis] = 1.0
            torque[2 * axis + 1, 3 + axis] = -1.0
    else:
        raise ValueError(f"setting: expected one of {SETTINGS}, got {setting!r}")
    return torque


def wrench_directions(setting: str, count: int = PLANAR_DIRECTIONS):
    """(planar force directions, torque directions) of a setting ("tank" or "6dof")."""
    return planar_force_directions(count), torque_directions(setting)


def one_source_wrench(model, rho, axes, radius, conductivity, frequency_hz):
    """Unit-dipole wrench (..., 6) of one source at rho (source -> sphere) for axes (..., 3):
    ``model`` one of ``ONE_SOURCE_MODELS`` or ``physics_fit`` (Eq. 1 fitted to the dipole-order
    model, a controller's coefficient set)."""
    if model == "dipole_order":
        return physics_model.sphere_wrench(
            rho, axes, 1.0, radius, conductivity, frequency_hz=frequency_hz
        )
    if model == "exact":
        from eddy_drake.physics import exact  # numba-compiled; only when asked

        rho, axes = np.broadcast_arrays(rho, axes)  # its leading shape is rho's
        return exact.sphere_wrench(rho, axes, 1.0, radius, conductivity, frequency_hz=frequency_hz)
    if model in choices(CoefficientSet):
        return wrench_model.sphere_wrench(
            rho, axes, 1.0, radius, conductivity, frequency_hz=frequency_hz, coefficients=model
        )
    raise ValueError(f"model: expected one of {(*ONE_SOURCE_MODELS, 'physics_fit')}, got {model!r}")


def _checked(source_positions, spheres, directions, radius, conductivity, max_dipole, model):
    sources = as_finite_array("source_positions", source_positions).reshape(-1, 3)
    spheres = as_finite_array("spheres", spheres)
    if spheres.shape[-1:] != (3,):
        raise ValueError(f"spheres: expected (..., 3) positions, got shape {spheres.shape}")
    directions = as_finite_array("directions", directions).reshape(-1, 6)
    radius = float(as_positive_array("radius", radius))
    conductivity = float(as_positive_array("conductivity", conductivity))
    max_dipole = float(as_positive_array("max_dipole", max_dipole))
    if model not in ONE_SOURCE_MODELS:
        raise ValueError(f"model: expected one of {ONE_SOURCE_MODELS}, got {model!r}")
    return sources, spheres, directions, radius, conductivity, max_dipole


def one_at_a_time(
    source_positions,
    spheres,
    directions,
    *,
    radius,
    conductivity,
    max_dipole,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    model: OneSourceModel = "dipole_order",
    axes=None,
) -> np.ndarray:
    """Largest e . w over one rotating source at m_max on a grid of axes, (..., d).

    Args:
        source_positions: (n, 3) source centres, m.
        spheres: (..., 3) sphere centres, m.
        directions: (d, 6) wrench directions e.
        radius, conductivity: the sphere's r (m) and sigma (S/m).
        max_dipole: m_max, A m^2.
        frequency_hz: the rotation frequency, Hz.
        model: one of ``ONE_SOURCE_MODELS``.
        axes: (a, 3) unit axes searched (default: ``AXES`` Fibonacci axes).
    """
    sources, spheres, directions, radius, conductivity, max_dipole = _checked(
        source_positions, spheres, directions, radius, conductivity, max_dipole, model
    )
    grid = _GRID_AXES if axes is None else as_finite_array("axes", axes).reshape(-1, 3)
    points = spheres.reshape(-1, 3)
    best = np.full((len(points), len(directions)), -np.inf)
    step = max(1, _CHUNK // (len(grid) * len(sources)))
    for start in range(0, len(points), step):
        chunk = points[start : start + step]
        rho = chunk[:, None, None, :] - sources[None, :, None, :]  # (p, n, 1, 3)
        unit = one_source_wrench(model, rho, grid, radius, conductivity, frequency_hz)
        best[start : start + step] = (unit @ directions.T).max(axis=(1, 2))
    return (max_dipole**2 * best).reshape(spheres.shape[:-1] + (len(directions),))


# The 12 vertices of the icosahedron determine a quadratic on the sphere exactly: their 6 axes are
# equiangular lines (unisolvent for the quadratic form), the antipodal pairs give the linear part.
def _fit_axes() -> np.ndarray:
    phi = 0.5 * (1 + np.sqrt(5.0))
    vertices = []
    for a in (1.0, -1.0):
        for b in (phi, -phi):
            vertices += [(0.0, a, b), (a, b, 0.0), (b, 0.0, a)]
    vertices = np.array(vertices)
    return vertices / np.linalg.norm(vertices, axis=1, keepdims=True)


_FIT_AXES = _fit_axes()


def _quadratic_features(w):
    """Basis of quadratics on the unit sphere: 1, wx, wy, wz, wx^2 - wz^2, wy^2 - wz^2, wxwy,
    wxwz, wywz (wz^2 = 1 - wx^2 - wy^2 absorbed)."""
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    one = np.ones_like(x)
    return np.stack([one, x, y, z, x * x - z * z, y * y - z * z, x * y, x * z, y * z], axis=-1)


_FIT = np.linalg.pinv(_quadratic_features(_FIT_AXES))  # (9, 12)


def _quadratic_of(coefficients):
    """Q (..., 3, 3), b (..., 3), c (...) of c + w^T Q w + b . w from the 9 fitted coefficients."""
    c0, bx, by, bz, qxx, qyy, qxy, qxz, qyz = np.moveaxis(coefficients, -1, 0)
    q = np.zeros(coefficients.shape[:-1] + (3, 3))
    q[..., 0, 0], q[..., 1, 1], q[..., 2, 2] = qxx, qyy, -(qxx + qyy)
    q[..., 0, 1] = q[..., 1, 0] = 0.5 * qxy
    q[..., 0, 2] = q[..., 2, 0] = 0.5 * qxz
    q[..., 1, 2] = q[..., 2, 1] = 0.5 * qyz
    # w^T diag(qxx, qyy, -(qxx + qyy)) w = qxx (x^2 - z^2) + qyy (y^2 - z^2), the features' terms.
    return q, np.stack([bx, by, bz], axis=-1), c0


@numba.njit(cache=True)
def _sphere_maxima(q, b, iterations, out):
    """max over unit w of w^T Q w + b . w per row (``sphere_maximum``): a cyclic Jacobi
    eigensolver of the 3 x 3 Q, then the trust-region dual by bisection, in units of the row's own
    scale (unit-dipole wrenches are ~1e-10: their squares would underflow)."""
    a = np.empty((3, 3))
    v = np.empty((3, 3))
    lam = np.empty(3)
    c2 = np.empty(3)
    for n in range(q.shape[0]):
        scale = 0.0
        for i in range(3):
            scale = max(scale, abs(b[n, i]))
            for j in range(3):
                scale = max(scale, abs(q[n, i, j]))
        if scale == 0.0:
            out[n] = 0.0
            continue
        for i in range(3):
            for j in range(3):
                a[i, j] = 0.5 * (q[n, i, j] + q[n, j, i]) / scale
                v[i, j] = 1.0 if i == j else 0.0
        for _ in range(20):
            off = a[0, 1] ** 2 + a[0, 2] ** 2 + a[1, 2] ** 2
            if off < 1e-30:
                break
            for p, r in ((0, 1), (0, 2), (1, 2)):
                if a[p, r] == 0.0:
                    continue
                theta = 0.5 * (a[r, r] - a[p, p]) / a[p, r]
                t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(3):  # A <- J^T A J, V <- V J
                    akp, akr = a[k, p], a[k, r]
                    a[k, p], a[k, r] = c * akp - s * akr, s * akp + c * akr
                for k in range(3):
                    apk, ark = a[p, k], a[r, k]
                    a[p, k], a[r, k] = c * apk - s * ark, s * apk + c * ark
                for k in range(3):
                    vkp, vkr = v[k, p], v[k, r]
                    v[k, p], v[k, r] = c * vkp - s * vkr, s * vkp + c * vkr
        top = max(a[0, 0], max(a[1, 1], a[2, 2]))
        total = 0.0
        for i in range(3):
            lam[i] = top - a[i, i]  # the gaps, >= 0
            projection = (v[0, i] * b[n, 0] + v[1, i] * b[n, 1] + v[2, i] * b[n, 2]) / scale
            c2[i] = 0.25 * projection * projection
            total += c2[i]
        lo, hi = 0.0, math.sqrt(total) + 1e-12
        for _ in range(iterations):
            t = 0.5 * (lo + hi)
            slope = 1.0
            for i in range(3):
                if c2[i] > 0.0:
                    d = t + lam[i]
                    slope -= c2[i] / (d * d)
            if slope > 0.0:
                hi = t
            else:
                lo = t
        value = top + hi
        for i in range(3):
            if c2[i] > 0.0:
                value += c2[i] / (hi + lam[i])
        out[n] = value * scale


def sphere_maximum(q, b, c=0.0, *, iterations: int = 64) -> np.ndarray:
    """max over unit w of c + w^T Q w + b . w, broadcasting over leading axes (exact, no gap).

    The trust-region dual: min over l >= lambda_max(Q) of l + sum_i b_i'^2 / (4 (l - q_i)) in Q's
    eigenbasis, convex in l; its minimiser lies in [lambda_max, lambda_max + |b| / 2] and is found by
    bisection of the derivative (``iterations`` halvings).  The hard case (b' = 0 on the top
    eigenvector) is the boundary l = lambda_max.
    """
    q = np.asarray(q, dtype=float)
    b = np.asarray(b, dtype=float)
    shape = np.broadcast_shapes(q.shape[:-2], b.shape[:-1])
    rows = int(np.prod(shape, dtype=int))
    out = np.empty(rows)
    _sphere_maxima(
        np.require(np.broadcast_to(q, shape + (3, 3)).reshape(rows, 3, 3), float, ["C", "W"]),
        np.require(np.broadcast_to(b, shape + (3,)).reshape(rows, 3), float, ["C", "W"]),
        int(iterations),
        out,
    )
    return out.reshape(shape) + c


def one_source_quadratics(
    source_positions,
    spheres,
    directions,
    *,
    radius,
    conductivity,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    model,
):
    """e . g_i(w) = c + w^T Q w + b . w per (point, source, direction) for unit dipoles.

    Returns Q (..., n, d, 3, 3), b (..., n, d, 3), c (..., n, d).
    """
    sources, spheres, directions, radius, conductivity, _ = _checked(
        source_positions, spheres, directions, radius, conductivity, 1.0, model
    )
    rho = spheres[..., None, None, :] - sources[:, None, :]  # (..., n, 1, 3)
    unit = one_source_wrench(model, rho, _FIT_AXES, radius, conductivity, frequency_hz)
    values = unit @ directions.T  # (..., n, 12, d)
    coefficients = np.einsum("fa,...ad->...df", _FIT, values)  # (..., n, d, 9)
    return _quadratic_of(coefficients)


def one_at_a_time_exact(
    source_positions,
    spheres,
    directions,
    *,
    radius,
    conductivity,
    max_dipole,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    model: OneSourceModel = "dipole_order",
    per_source: bool = False,
) -> np.ndarray:
    """Largest e . w over one rotating source at m_max, the axis maximum exact, (..., d).

    Same arguments as ``one_at_a_time`` (no grid); ``per_source`` returns (..., n, d) instead of
    the best source.  Not clipped at zero: a negative value is a direction no source can push.
    """
    max_dipole = float(as_positive_array("max_dipole", max_dipole))
    q, b, c = one_source_quadratics(
        source_positions,
        spheres,
        directions,
        radius=radius,
        conductivity=conductivity,
        frequency_hz=frequency_hz,
        model=model,
    )
    best = max_dipole**2 * sphere_maximum(q, b, c)
    return best if per_source else best.max(axis=-2)


def superposition_authority(matrices, directions, starts, *, max_dipole) -> np.ndarray:
    """Largest e . w over every source's phasor within the dipole cap, (d,) (a lower bound).

    Args:
        matrices: Hermitian (6, 3n, 3n) wrench forms of a model's ``wrench_matrices``.
        directions: (d, 6) wrench directions.
        starts: ``starts(S, count)`` -> (s, 6n) solver seeds (``seed_maker``).
        max_dipole: the per-source cap, A m^2.
    """
    count = matrices.shape[1] // 3
    cap = float(as_positive_array("max_dipole", max_dipole))
    values = []
    for e in directions:
        form = np.einsum("k,kab->ab", e, matrices) * cap * cap
        real = _real_block_form(np.concatenate([form[None], np.zeros((5, *form.shape))], axis=0))
        scale = float(np.abs(np.linalg.eigvalsh(real[0])).max())
        if scale == 0.0:
            values.append(0.0)
            continue
        p = np.ascontiguousarray(real / scale)
        target = np.zeros(6)
        target[0] = 10.0 * 2 * count  # beyond x^T S x <= |S| |x|^2 <= 2 n: unreachable
        seeds = starts(p[0], count)
        x, _ = superposition_kernels.solve_hybrid(p, target, seeds, count, 8, 4, 60, 30, 1e-10)
        x = superposition_kernels.project(x, count)
        values.append(float(x @ p[0] @ x) * scale)
    return np.array(values)


def superposition_lower_bound(matrices, directions, *, max_dipole) -> np.ndarray:
    """A cheap lower bound of the superposition authority, (d,): the leading eigenvector x of each
    S_e scaled into the per-source cap (every 3 x 2 block [Re M_i, Im M_i] of spectral norm <= 1,
    the peak dipole over the cycle <= m_max), cap^2 x^T S_e x.  It is one feasible command, so it
    never exceeds the true authority; ``one_at_a_time_exact`` is another, take the larger."""
    cap = float(as_positive_array("max_dipole", max_dipole))
    count = matrices.shape[1] // 3
    real = _real_block_form(np.asarray(matrices))  # (6, 6n, 6n)
    forms = np.einsum("dk,kab->dab", np.asarray(directions, dtype=float), real)
    eigenvalues, vectors = np.linalg.eigh(forms)
    top, vector = eigenvalues[:, -1], vectors[:, :, -1]  # (d,), (d, 6n)
    blocks = vector.reshape(len(forms), count, 2, 3).transpose(0, 1, 3, 2)  # (d, n, 3, 2)
    peak = np.linalg.norm(blocks, ord=2, axis=(-2, -1)).max(axis=1)
    return cap * cap * top / np.square(peak)


def seed_maker(rng):
    """Seeds of ``superposition_authority``: S's top eigenvectors, their per-source normalisation,
    each source's own top eigenvector, and two random starts from ``rng``."""

    def starts(s, count):
        _, vectors = np.linalg.eigh(s)
        seeds = [vectors[:, -1], vectors[:, -3]]
        leading = vectors[:, -1].reshape(count, 6)
        norms = np.linalg.norm(leading, axis=1, keepdims=True)
        seeds.append((leading / np.where(norms > 0, norms, 1)).reshape(-1))
        for i in range(count):
            _, local = np.linalg.eigh(s[6 * i : 6 * i + 6, 6 * i : 6 * i + 6])
            seed = np.zeros(6 * count)
            seed[6 * i : 6 * i + 6] = local[:, -1]
            seeds.append(seed)
        seeds.extend(rng.normal(size=(2, 6 * count)))
        return np.ascontiguousarray(np.array(seeds))

    return starts
