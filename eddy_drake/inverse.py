"""Inverting the wrench model: the control policies of Eqs. 17-18 and the Pham-2021 baseline.

Eq. 17 (wrench policy) and Eq. 18 (inverse-dynamics policy) pick one source i, a dipole strength
m in [0, m_max] and a rotation axis (psi, xi) of Eq. 8 that minimise

    ||y - A w_i(m, omega_hat)||^2      with  y = Q^1/2 w_des,  A = Q^1/2          (Eq. 17)
                                          or  y = Q^1/2 a_des,  A = Q^1/2 M^-1     (Eq. 18)

where Q = diag(weights).  The paper solves this with two Newton starts per source; those miss the
global optimum in ~5% of states (PERF_NOTES.md).  This module uses the structure of the model instead.

Structure.  In a frame of source i with rho_hat = e3 and omega_hat = v = (u1, u2, c) on the unit
sphere, the wrench of Eqs. 2-16 is m^2 times

    g(v) = (Fphi u2, -Fphi u1, F90 - (F90 - F0) c^2, -Ttheta u1, -Ttheta u2, T0 c),

which is linear in the five features phi(v) = (u1, u2, c, c^2, 1): A w_i = m^2 K_i phi(v) with a 6x5
matrix K_i fixed for the call.  With s = m^2 / m_max^2 in [0, 1] and everything scaled by |y|, the
cost divided by |y|^2 is

    f(s, v) = 1 - 2 s p(v) + s^2 q(v),   p = h_i . phi,  q = phi^T H_i phi,  h_i = K_i^T y, H_i = K_i^T K_i,

so the best s for a direction is the clipped closed form s*(v) = clip(p/q, 0, 1), and what is left
is a two-dimensional problem on the sphere per source: the reduced cost f(v) = f(s*(v), v), which is
C^1 (envelope theorem) and equals 1 - p^2/q where s* is not clipped.

Algorithm (all sources in the same few array operations; in Python the time is call overhead):

1. Seed: a fixed Fibonacci lattice of 512 directions, precomputed in the local frame so that it
   serves every source and every call; p and q on it are two small matrix products, s* and f follow.
   The best direction of each source seeds that source; a second seed is added where another
   basin of a source comes within 0.02 of the best grid value (near-ties that the grid's coarse
   ranking could get wrong).  (The paper's two fixed starts per source end in a local minimum in
   ~5% of states; the grid puts a seed in the global basin.)
2. Refine: the best of a 9 x 9 pattern of directions around each seed (half width 0.1 rad).
3. Polish: Riemannian Newton steps on the sphere in tangent coordinates d, retraction
   v <- (v + T d)/|v + T d|, exact Hessian of the reduced cost (envelope term included), lifted to
   be positive definite (a trust region of 0.3 rad).  Each candidate also takes the Newton step of
   its saturated piece f(1, v) (near m = m_max the reduced cost is only C^1 and its Hessian
   misleads).  A backtracking line search evaluates step lengths 0, 1, 1/2, ..., 1/16 of both steps
   at once and keeps the best, so the cost never increases.  It stops when, for every candidate
   that can still win, the cost is locally convex and the Newton model predicts a decrease below
   1e-7 |y|^2 (typically after one or two steps); after a step, |g|^2 / (2 lambda_min) with the
   previous point's curvature is tried first, which saves the Hessian when it already suffices.
4. The source with the lowest cost wins.  psi and xi are read off its axis (no projection needed:
   the sphere has no bounds), and m's bound is exact through the clip.

Measured (analysis/bench_inverse.py, four sources, numpy backend): 0.3-0.4 ms per solve with warm
caches, ~0.7 ms for a cold call (numba backend: below); the returned cost was within 1e-7 |y|^2 of an independent dense-grid global
optimum in each of 6000 random states (2-6 sources, tank and 6-DOF, both policies).

The Pham-2021 baseline (``solve_*_discrete``) is the same problem with theta, the angle between
omega_hat and rho_hat, restricted to 0, 90 or 180 degrees: the two poles of the local frame and a
one-dimensional search on its equator (any axis in the plane orthogonal to rho).

Backends.  The public solvers take ``backend="numba" | "numpy" | None`` (None: ``DEFAULT_BACKEND``,
"numba" when numba is installed).  "numba" runs the same steps as the numpy kernels below, with the
same constants and stopping rule, as compiled scalar loops (``eddy_drake.inverse_kernels``), and
builds the per-source frames, K_i, h and H in one compiled call; validation stays here.  numba is
imported and the kernels compiled on the first solve, not at import (``cache=True`` keeps the
machine code in ``__pycache__`` for later processes: ~10 s to compile, ~0.5 s to load).
Measured: 0.09 ms per solve with four sources (best of 5; 0.27 ms for a cold single call), 60x
faster than Drake SNOPT multistart in the same run; the compiled parts take ~0.03 ms, the rest is
validation, the Eq. 1 magnitudes and the result in numpy.

Public functions validate their inputs (ValueError naming the argument); the array kernels below them
are the hot path and document their preconditions instead.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass

import numpy as np

from eddy_drake.validation import (
    CONDUCTIVITY_RANGE,
    FREQUENCY_RANGE,
    LENGTH_RANGE,
    MAX_DIPOLE_STRENGTH,
    MAX_WEIGHT,
    MAX_WRENCH,
    check_magnitude,
)
from eddy_drake.wrench_model import (
    CanonicalCoefficients,
    canonical_magnitudes_per_dipole_squared,
    coefficient_set,
)

#: Directions of the seeding grid per source (Fibonacci lattice, mean spacing ~0.16 rad).
GRID_DIRECTIONS = 512
#: Directions of the seeding grid on the equator of the discrete baseline.
EQUATOR_DIRECTIONS = 48
#: Most Newton iterations after seeding (one or two are typical: each squares the distance).
NEWTON_ITERATIONS = 6
#: Step lengths tried at once by the line search (the current point, length 0, is always kept).
_STEP_LENGTHS = np.array([1.0, 0.5, 0.25, 0.125, 0.0625])
#: Longest tangent step, rad: beyond this the quadratic model is not trusted.
_MAX_STEP = 0.3
#: A second seed of a source is at least this far (rad) from its first, and no more than this
#: (relative cost) above the best grid value.
_SEPARATION = 0.4
_SEPARATION_COS = math.cos(_SEPARATION)
_SECOND_SEED_MARGIN = 0.02
# Guards the closed form s = p / q where q vanishes (then p vanishes too, by Cauchy-Schwarz).
_TINY = 1e-300


# ---------------------------------------------------------------------------------------------
# Fixed data: features, grids, the local wrench basis.
# ---------------------------------------------------------------------------------------------


def _features(v: np.ndarray) -> np.ndarray:
    """phi(v) = (u1, u2, c, c^2, 1) for directions v (..., 3) in the local frame, shape (..., 5)."""
    return np.concatenate((v, v[..., 2:3] ** 2, np.ones_like(v[..., :1])), axis=-1)


_PAIR_ROWS, _PAIR_COLUMNS = np.triu_indices(5)
# q = phi^T H phi = sum over j <= k of (2 - [j == k]) H_jk phi_j phi_k
_PAIR_MULTIPLICITY = np.where(_PAIR_ROWS == _PAIR_COLUMNS, 1.0, 2.0)


def _pair_features(phi: np.ndarray) -> np.ndarray:
    """Products phi_j phi_k for j <= k, shape (..., 15), so that q on a grid is one matrix product."""
    return phi[..., _PAIR_ROWS] * phi[..., _PAIR_COLUMNS]


def fibonacci_sphere(count: int) -> np.ndarray:
    """``count`` nearly uniform unit vectors (Fibonacci lattice), shape (count, 3)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    planar = np.sqrt(1.0 - z * z)
    azimuth = np.pi * (1.0 + np.sqrt(5.0)) * k
    return np.column_stack([planar * np.cos(azimuth), planar * np.sin(azimuth), z])


_GRID = fibonacci_sphere(GRID_DIRECTIONS)
_GRID_FEATURES = _features(_GRID)
_GRID_PAIRS = _pair_features(_GRID_FEATURES)

_EQUATOR_ANGLES = 2.0 * np.pi * np.arange(EQUATOR_DIRECTIONS) / EQUATOR_DIRECTIONS
_EQUATOR = np.column_stack(
    [np.cos(_EQUATOR_ANGLES), np.sin(_EQUATOR_ANGLES), np.zeros(EQUATOR_DIRECTIONS)]
)
_EQUATOR_FEATURES = _features(_EQUATOR)
_EQUATOR_PAIRS = _pair_features(_EQUATOR_FEATURES)
_POLES = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])  # theta = 0 and theta = 180 degrees
_POLE_FEATURES = _features(_POLES)
_POLE_PAIRS = _pair_features(_POLE_FEATURES)


def _local_basis_tensor() -> np.ndarray:
    """Constant (5, 30) map from the Eq. 1 magnitudes to the local per-feature wrench basis.

    magnitudes (F0, T0, F90, Fphi, Ttheta) @ this, reshaped (2, 3, 5), is [force | torque] x
    [x, y, z] x features (u1, u2, c, c^2, 1) of g(v) in the module docstring.
    """
    basis = np.zeros((5, 2, 3, 5))
    f0, t0, f90, fphi, ttheta = range(5)
    u1, u2, c, c2, one = range(5)
    force, torque = 0, 1
    basis[fphi, force, 0, u2] = 1.0
    basis[fphi, force, 1, u1] = -1.0
    basis[f0, force, 2, c2] = 1.0
    basis[f90, force, 2, c2] = -1.0
    basis[f90, force, 2, one] = 1.0
    basis[ttheta, torque, 0, u1] = -1.0
    basis[ttheta, torque, 1, u2] = -1.0
    basis[t0, torque, 2, c] = 1.0
    return basis.reshape(5, 30)


_LOCAL_BASIS = _local_basis_tensor()
_EYE3 = np.eye(3)
_E3 = np.array([0.0, 0.0, 1.0])


def orthonormal_frames(rho_hat: np.ndarray) -> np.ndarray:
    """Right-handed frames [e1 e2 rho_hat] (columns), shape (n, 3, 3), for unit vectors (n, 3).

    A Householder reflection maps e3 to m = sign(z) rho_hat (w = m + e3 never degenerates, as
    m_z >= 0); negating it and the sign of two columns makes it a rotation with third column
    rho_hat.  Any rotation about rho_hat would do: the model is symmetric about rho.
    """
    sign = np.copysign(1.0, rho_hat[:, 2])
    m = rho_hat * sign[:, None]
    w = m + _E3
    frames = (w / (1.0 + m[:, 2:3]))[:, :, None] * w[:, None, :] - _EYE3  # -(I - 2 w w^T/|w|^2)
    frames[:, :, 1:] *= sign[:, None, None]
    return frames


# The 8 nearest lattice points of each lattice point (to recognise local minima of the grid), and
# +inf for the pairs closer than _SEPARATION (to look for a second seed away from the first).
_GRID_NEIGHBOURS = np.argsort(-(_GRID @ _GRID.T), axis=1)[:, 1:9]
_NEAR_PENALTY = np.where(_GRID @ _GRID.T >= _SEPARATION_COS, np.inf, 0.0)
_GRID_TANGENTS = np.ascontiguousarray(orthonormal_frames(_GRID)[:, :, :2])
# The unit tangent of the local equator (the plane orthogonal to rho) at each of its grid points.
_EQUATOR_TANGENTS = np.column_stack(
    [-np.sin(_EQUATOR_ANGLES), np.cos(_EQUATOR_ANGLES), np.zeros(EQUATOR_DIRECTIONS)]
)[:, :, None]


# ---------------------------------------------------------------------------------------------
# The problem of one call, scaled.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class InverseProblem:
    """One state's Eq. 17 or Eq. 18, reduced to the quadratic forms of the module docstring.

    Attributes:
        sources: (k,) original indices of the usable (active) sources.
        frames: (k, 3, 3) local frames [e1 e2 rho_hat] of those sources (columns, world frame).
        wrench_basis: (k, 6, 5) world wrench per A^2 m^4 of each feature of phi(v).
        target: (6,) y = Q^1/2 w_des (Eq. 17) or Q^1/2 a_des (Eq. 18).
        transform: A, (6,) diagonal or (6, 6): the cost is ||target - A w||^2.
        target_norm: |y| (the cost scale: the cost of m = 0 is target_norm^2).
        scaled: (k, 6, 5) K_i m_max^2 / |y|: the scaled residual is y/|y| - s K_i phi(v).
        stacked: (k, 6, 5) per source h (row 0) and H (rows 1-5) of the scaled problem
            (cost / |y|^2 as a function of s = m^2 / m_max^2 and the local direction v).
        max_dipole: m_max, A m^2.
        source_count: number of sources including the inactive ones.
    """

    sources: np.ndarray
    frames: np.ndarray
    wrench_basis: np.ndarray
    target: np.ndarray
    transform: np.ndarray
    target_norm: float
    scaled: np.ndarray
    stacked: np.ndarray
    max_dipole: float
    source_count: int

    @property
    def linear(self) -> np.ndarray:
        """h (k, 5): p(v) = h . phi(v)."""
        return self.stacked[:, 0]

    @property
    def quadratic(self) -> np.ndarray:
        """H (k, 5, 5): q(v) = phi(v)^T H phi(v)."""
        return self.stacked[:, 1:]

    def scaled_residual(self, position: int, command) -> tuple[np.ndarray, np.ndarray]:
        """Residual of the scaled problem and its Jacobian, for general-purpose solvers.

        Args:
            position: index into ``sources`` (an active source).
            command: (3,) x = (m / m_max, psi, xi), the Eq. 8 angles in the world frame.

        Returns:
            (e (6,), de/dx (6, 3)) with e = y/|y| - (m/m_max)^2 K phi(v), v the local axis; the
            cost of Eq. 17/18 is |y|^2 |e|^2.  Preconditions: target_norm > 0.
        """
        m, psi, xi = float(command[0]), float(command[1]), float(command[2])
        sin_psi, cos_psi, sin_xi, cos_xi = (
            math.sin(psi),
            math.cos(psi),
            math.sin(xi),
            math.cos(xi),
        )
        axes = (
            np.array(
                [
                    [sin_psi * cos_xi, sin_psi * sin_xi, cos_psi],
                    [cos_psi * cos_xi, cos_psi * sin_xi, -sin_psi],  # d omega / d psi
                    [-sin_psi * sin_xi, sin_psi * cos_xi, 0.0],  # d omega / d xi
                ]
            )
            @ self.frames[position]
        )  # rows: v, dv/dpsi, dv/dxi in the local frame
        v = axes[0]
        phi = np.array([v[0], v[1], v[2], v[2] * v[2], 1.0])
        # dphi/d(psi, xi): the first three features follow v, c^2 gives 2 c dc.
        d_phi = np.zeros((5, 2))
        d_phi[:3] = axes[1:].T
        d_phi[3] = 2.0 * v[2] * axes[1:, 2]
        scaled = self.scaled[position]
        wrench = scaled @ phi
        residual = self.target / self.target_norm - (m * m) * wrench
        jacobian = np.empty((6, 3))
        jacobian[:, 0] = -2.0 * m * wrench
        jacobian[:, 1:] = -(m * m) * (scaled @ d_phi)
        return residual, jacobian

    def wrench(self, position: int, dipole_strength, omega_hat) -> np.ndarray:
        """World wrench (..., 6) of active source number ``position`` (index into ``sources``)."""
        local = np.asarray(omega_hat, dtype=float) @ self.frames[position]
        features = _features(local)
        return np.square(dipole_strength)[..., None] * (features @ self.wrench_basis[position].T)

    def cost(self, position: int, dipole_strength, omega_hat) -> np.ndarray:
        """The Q-weighted squared error of Eq. 17/18 for a command of active source ``position``."""
        residual = self.target - _apply_transform_vector(
            self.transform, self.wrench(position, dipole_strength, omega_hat)
        )
        return np.sum(residual * residual, axis=-1)


def _apply_transform(transform: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """A @ basis for basis (k, 6, 5), with A diagonal (6,) or full (6, 6)."""
    if transform.ndim == 1:
        return transform[:, None] * basis
    return transform @ basis


def _apply_transform_vector(transform: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """A @ wrench for wrench (..., 6)."""
    if transform.ndim == 1:
        return transform * wrench
    return wrench @ transform.T


def _build_problem(
    rho,
    distance,
    target,
    transform,
    radius,
    conductivity,
    max_dipole,
    frequency_hz,
    table,
    sources,
    source_count,
    compiled=False,
) -> InverseProblem:
    """Precomputes everything of one call.  Preconditions: validated inputs, distance > radius.

    ``compiled``: the per-source products in one compiled call (``inverse_kernels``) instead of
    numpy's ~15 small array calls; the same numbers up to rounding.
    """
    rho_hat = rho / distance[:, None]
    magnitudes = canonical_magnitudes_per_dipole_squared(
        distance, radius, conductivity, frequency_hz, table
    )
    target_norm = math.sqrt(float(target @ target))
    if compiled and target_norm > 0.0:
        from eddy_drake import inverse_kernels

        matrix = np.diag(transform) if transform.ndim == 1 else transform
        frames, wrench_basis, scaled, stacked, finite = inverse_kernels.build_problem(
            rho_hat, magnitudes, _LOCAL_BASIS, matrix, target, target_norm, max_dipole
        )
        if not finite:
            raise ValueError(
                "radius/conductivity/frequency_hz: the model's wrench overflows float64 here"
            )
    else:
        frames = orthonormal_frames(rho_hat)
        local = (magnitudes @ _LOCAL_BASIS).reshape(-1, 2, 3, 5)
        wrench_basis = (frames[:, None] @ local).reshape(-1, 6, 5)
    if target_norm == 0.0:
        scaled = stacked = np.zeros((len(sources), 6, 5))
    elif not compiled:
        scaled = _apply_transform(transform, wrench_basis) * (max_dipole**2 / target_norm)
        linear = (target / target_norm) @ scaled  # h = K^T y / |y|
        stacked = np.concatenate((linear[:, None, :], scaled.transpose(0, 2, 1) @ scaled), axis=1)
        if not np.isfinite(stacked).all():
            raise ValueError(
                "radius/conductivity/frequency_hz: the model's wrench overflows float64 here"
            )
    return InverseProblem(
        sources,
        frames,
        wrench_basis,
        target,
        transform,
        target_norm,
        scaled,
        stacked,
        max_dipole,
        source_count,
    )


# ---------------------------------------------------------------------------------------------
# Kernels (hot path).
# ---------------------------------------------------------------------------------------------


def _grid_costs(linear, quadratic, grid_features, grid_pairs):
    """Reduced cost f and optimal s on a fixed grid, both (G, k), for all k sources at once."""
    p = grid_features @ linear.T
    q = grid_pairs @ (quadratic[:, _PAIR_ROWS, _PAIR_COLUMNS] * _PAIR_MULTIPLICITY).T
    s = np.minimum(np.maximum(p / (q + _TINY), 0.0), 1.0)
    return 1.0 + s * (s * q - 2.0 * p), s


def _evaluate(stacked, v):
    """Reduced cost and optimal s at directions v (N, L, 3); stacked (N, 6, 5) = [h; H] per row.

    One (L, 4) @ (4, 6) product per candidate gives p and H phi at all L directions (the constant
    feature phi_5 = 1 is added as a column).
    """
    phi = np.concatenate((v, v[..., 2:3] ** 2), axis=-1)  # (N, L, 4): features without the 1
    wp = phi @ stacked[:, :, :4].transpose(0, 2, 1) + stacked[:, None, :, 4]  # (N, L, 6)
    p = wp[..., 0]
    q = (phi * wp[..., 1:5]).sum(axis=-1) + wp[..., 5]
    s = np.minimum(np.maximum(p / (q + _TINY), 0.0), 1.0)
    return 1.0 + s * (s * q - 2.0 * p), s


# (u1, u2, c, c^2, 1) . r with c^2 counted twice is v . (J^T r), the radial part of the gradient.
_RADIAL_WEIGHTS = np.array([1.0, 1.0, 1.0, 2.0, 0.0])
_DIAGONAL_3 = np.arange(3)


def reduced_cost_derivatives(stacked, v, tangents, saturated=None):
    """Reduced cost f(v) = min over s in [0, 1] of f(s, v), and its derivatives on the sphere.

    Args:
        stacked: (N, 6, 5) per row: h in row 0, H (symmetric positive semidefinite) in rows 1-5.
        v: (N, 3) unit directions in the local frame.
        tangents: (N, 3, k) tangent vectors spanning the search space at v (k = 2 on the sphere;
            k = 1 along a great circle through v); need not be orthonormal.
        saturated: optional (N,) of 0 or 1; 1 evaluates the saturated piece f(1, v) instead (the
            smooth function that the reduced cost follows where m is at its bound).

    Returns:
        (f (N,), s (N,), gradient (N, k), hessian (N, k, k)): value, optimal s, and the first and
        second derivatives with respect to d of the pulled-back cost f((v + T d) / |v + T d|) at
        d = 0.

    With r = dL/dphi = 2 s (s H phi - h) and J = dphi/dv, the Euclidean gradient is J^T r and the
    Hessian 2 s^2 J^T H J + 2 r_4 e3 e3^T (phi_4 = c^2), minus, where s is not clipped, the
    envelope term (2/q) u u^T with u = J^T (h - 2 s H phi); the retraction adds -(v . J^T r) T^T T.
    """
    count = len(v)
    floor = np.zeros(count) if saturated is None else np.asarray(saturated, dtype=float)
    phi = np.concatenate((v, v[:, 2:3] ** 2, np.ones((count, 1))), axis=1)
    wp = (stacked @ phi[:, :, None])[:, :, 0]
    h_phi, p = wp[:, 1:], wp[:, 0]
    q = (phi[:, None, :] @ h_phi[:, :, None])[:, 0, 0]
    ratio = p / (q + _TINY)
    s = np.maximum(np.minimum(np.maximum(ratio, 0.0), 1.0), floor)
    f = 1.0 + s * (s * q - 2.0 * p)
    gradient, hessian = _derivatives(stacked, v, tangents, phi, h_phi, q, ratio, s, 1.0 - floor)
    return f, s, gradient, hessian


def _derivatives(stacked, v, tangents, phi, h_phi, q, ratio, s, free, zeros=None):
    """Gradient (N, k) and Hessian (N, k, k) of ``reduced_cost_derivatives`` (its docstring)."""
    gradient, partial = _gradient(stacked, v, tangents, h_phi, s, zeros)
    return gradient, _hessian(stacked, phi, q, ratio, s, free, partial)


def _gradient(stacked, v, tangents, h_phi, s, zeros=None):
    """Gradient (N, k), and the terms that the Hessian reuses."""
    linear = stacked[:, 0]
    two_s = 2.0 * s
    r = two_s[:, None] * (s[:, None] * h_phi - linear)
    # B = J T: rows u1, u2, c are T itself, c^2 gives 2 c T_z, the constant feature gives 0.
    t_z = tangents[:, 2:3, :]
    if zeros is None:
        zeros = np.zeros_like(t_z)
    b = np.concatenate((tangents, (2.0 * v[:, 2, None, None]) * t_z, zeros), axis=1)
    gradient = (r[:, None, :] @ b)[:, 0]
    return gradient, (b, r, two_s, h_phi, linear)


def _hessian(stacked, phi, q, ratio, s, free, partial):
    """Hessian (N, k, k) from the terms of ``_gradient``."""
    b, r, two_s, h_phi, linear = partial
    u = linear - two_s[:, None] * h_phi
    radial = ((phi * _RADIAL_WEIGHTS)[:, None, :] @ r[:, :, None])[:, :, 0]  # (N, 1)
    # The envelope term exists where s = p/q is not clipped (never on the saturated piece).
    envelope = np.where((ratio > 0.0) & (ratio < free), 2.0 / (q + _TINY), 0.0)
    # All terms are B^T X B (B's first three rows are T): X = 2 s^2 H - envelope u u^T, plus
    # -(v . grad) T^T T + 2 r_4 T_z^T T_z on the diagonal of the u1, u2, c block.
    x = (two_s * s)[:, None, None] * stacked[:, 1:] - (envelope[:, None] * u)[:, :, None] * u[
        :, None, :
    ]
    x[:, _DIAGONAL_3, _DIAGONAL_3] += np.concatenate(
        (-radial, -radial, 2.0 * r[:, 3:4] - radial), axis=1
    )
    return b.transpose(0, 2, 1) @ x @ b


def _newton_steps(gradient, hessian):
    """Trust-region Newton steps -(H + shift I)^-1 g (k = 1 or 2 tangent coordinates) and the
    lowest eigenvalue of H.

    The shift lifts the lowest eigenvalue of H to at least max(|g| / _MAX_STEP, a small fraction
    of the largest), which makes the step a descent direction no longer than about _MAX_STEP and
    leaves well-conditioned Newton steps untouched.
    """
    if gradient.shape[1] == 1:
        curvature = hessian[:, 0, 0]
        lowest = np.maximum(np.abs(gradient[:, 0]) / _MAX_STEP, 1e-3 * np.abs(curvature) + 1e-12)
        return -gradient / np.maximum(curvature, lowest)[:, None], curvature
    a, b, c = hessian[:, 0, 0], hessian[:, 0, 1], hessian[:, 1, 1]
    g0, g1 = gradient[:, 0], gradient[:, 1]
    mean = 0.5 * (a + c)
    radius = np.hypot(0.5 * (a - c), b)
    lowest = np.maximum(np.hypot(g0, g1) / _MAX_STEP, 1e-3 * (np.abs(mean) + radius) + 1e-12)
    shift = np.maximum(lowest - mean + radius, 0.0)
    a = a + shift
    c = c + shift
    inverse_determinant = 1.0 / (a * c - b * b)
    step = np.empty_like(gradient)
    np.multiply(b * g1 - c * g0, inverse_determinant, out=step[:, 0])
    np.multiply(b * g0 - a * g1, inverse_determinant, out=step[:, 1])
    return step, mean - radius


def _stencil(half_width: float, points_per_side: int, dimension: int) -> np.ndarray:
    """Offsets (S, k) of a square (k = 2) or linear (k = 1) pattern, centre included."""
    ticks = np.linspace(-half_width, half_width, points_per_side)
    if dimension == 1:
        return ticks[:, None]
    first, second = np.meshgrid(ticks, ticks, indexing="ij")
    return np.column_stack([first.ravel(), second.ravel()])


# Local refinement of the seeds before Newton: the pattern covers the cell of a grid point (the
# farthest point of the sphere from the 512-point lattice is ~0.09 rad away; the equator grid's
# half spacing is 0.065 rad) and leaves each seed within ~0.02 rad of the minimum, from where one
# Newton step usually converges.
_SPHERE_STENCIL = _stencil(0.1, 9, 2)
_EQUATOR_STENCIL = _stencil(0.07, 7, 1)
_SPHERE_STENCIL_T = _SPHERE_STENCIL.T.copy()
_EQUATOR_STENCIL_T = _EQUATOR_STENCIL.T.copy()
#: The search ends when the Newton model predicts less than this (relative) decrease.
_CONVERGED_DECREASE = 1e-7
#: Candidates this much (relative cost) above the best one no longer hold up termination.
_IRRELEVANT_MARGIN = 0.1
# Step lengths of the line search per piece; 0 keeps the current point among the trials.
_TRIAL_LENGTHS = np.concatenate(([0.0], _STEP_LENGTHS))


def _row_constants(rows: int):
    """Per-row constants of the doubled Newton batch: row 2i follows the reduced cost, row 2i + 1
    its saturated piece (s floored at 1).  Returns (s floor, 1 - floor, ones (rows, 1))."""
    pieces = np.tile(np.array([0.0, 1.0]), rows // 2)
    return pieces, 1.0 - pieces, np.ones((rows, 1))


# Built once for up to 32 candidates and sliced per call (slicing is free, building is not).
_ROW_CONSTANTS = _row_constants(64)


def refine(stacked, v, seed_tangents, stencil_t):
    """Best point of a pattern of directions around each seed (the seed included): (v, f, s)."""
    trial = v[:, None, :] + (seed_tangents @ stencil_t).transpose(0, 2, 1)
    trial = trial / np.sqrt((trial[..., None, :] @ trial[..., :, None])[..., 0])
    trial_f, trial_s = _evaluate(stacked, trial)
    best = trial_f.argmin(axis=1)
    rows = np.arange(len(v))
    return trial[rows, best], trial_f[rows, best], trial_s[rows, best]


def polish(stacked, v, seed_tangents, f, strength, iterations=NEWTON_ITERATIONS):
    """Batched Riemannian Newton with a parallel backtracking line search.

    Each candidate is searched twice per iteration: along the Newton step of the reduced cost and
    along that of its saturated piece f(1, v).  The reduced cost is only C^1 where m reaches its
    bound, and near that kink the reduced Hessian misleads (a narrow valley whose floor is at
    m = m_max); the saturated piece's step goes straight to it.  Both steps are tried at lengths
    0, 1, 1/2, ..., 1/16 in one batch and the best point of all is kept, so the cost never
    increases.

    Args:
        stacked: (N, 6, 5) [h; H] per candidate.
        v: (N, 3) unit starting directions (local frames).
        seed_tangents: (N, 3, k) tangent vectors at the starting directions; they are projected
            onto the tangent plane of each iterate (a valid, not orthonormal, basis nearby).
        f: (N,) reduced cost at the starting directions.
        strength: (N,) optimal s = m^2 / m_max^2 there.
        iterations: at most this many Newton steps; the loop ends earlier once every candidate
            that could still win is converged (the Newton model predicts a decrease below
            ``_CONVERGED_DECREASE`` where the cost is convex), or nothing moves any more.

    Returns:
        (v, f, s) at the end.
    """
    count = len(v)
    rows = np.arange(count)
    constants = _ROW_CONSTANTS if 2 * count <= 64 else _row_constants(2 * count)
    pieces, free, ones = (constant[: 2 * count] for constant in constants)
    zeros = np.zeros((2 * count, 1, seed_tangents.shape[2]))
    doubled = stacked.repeat(2, axis=0)
    tangents0 = seed_tangents.repeat(2, axis=0)
    trials = 2 * len(_TRIAL_LENGTHS)
    half_inverse_curvature = None  # 1 / (2 lambda_min) of the reduced Hessian at the last point
    for _ in range(iterations):
        both = v.repeat(2, axis=0)
        phi = np.concatenate((both, both[:, 2:3] ** 2, ones), axis=1)
        wp = (doubled @ phi[:, :, None])[:, :, 0]
        h_phi = wp[:, 1:]
        q = (phi[:, None, :] @ h_phi[:, :, None])[:, 0, 0]
        ratio = wp[:, 0] / (q + _TINY)
        s = np.maximum(np.minimum(np.maximum(ratio, 0.0), 1.0), pieces)
        tangents = tangents0 - both[:, :, None] * (both[:, None, :] @ tangents0)
        gradient, partial = _gradient(doubled, both, tangents, h_phi, s, zeros)
        relevant = f <= f.min() + _IRRELEVANT_MARGIN
        if half_inverse_curvature is not None:
            # Cheap test first: with the curvature of the previous point (a small step away),
            # |g|^2 / (2 lambda) bounds the decrease left; a factor 4 covers its change.
            bound = (gradient[::2] ** 2).sum(axis=1) * half_inverse_curvature
            if ((bound < 0.25 * _CONVERGED_DECREASE) | ~relevant).all():
                break
        hessian = _hessian(doubled, phi, q, ratio, s, free, partial)
        steps, lowest = _newton_steps(gradient, hessian)
        # The reduced cost's lowest curvature; near the kink at m_max (p/q close to 1) the lower
        # of its two pieces' (the step may cross it); unknown (a huge bound) unless positive.
        curvature = np.where(ratio[::2] > 0.9, np.minimum(lowest[::2], lowest[1::2]), lowest[::2])
        half_inverse_curvature = np.where(
            curvature > 1e-9, 0.5 / np.maximum(curvature, 1e-9), 1e300
        )
        # Converged: where the reduced cost is convex the Newton model predicts the decrease
        # left, -g.d/2 for the (lifted) Newton step d; below _CONVERGED_DECREASE for every
        # candidate that can still win, the current points are final.
        predicted = -0.5 * (gradient[::2] * steps[::2]).sum(axis=1)
        if (((predicted < _CONVERGED_DECREASE) & (lowest[::2] > -1e-12)) | ~relevant).all():
            break
        step = (tangents @ steps[:, :, None])[:, :, 0]
        trial = both[:, None, :] + _TRIAL_LENGTHS[None, :, None] * step[:, None, :]
        trial = trial / np.sqrt((trial[..., None, :] @ trial[..., :, None])[..., 0])
        trial_f, trial_s = _evaluate(doubled, trial)
        trial_f = trial_f.reshape(count, trials)
        best = trial_f.argmin(axis=1)
        v = trial.reshape(count, trials, 3)[rows, best]
        f_before, f = f, trial_f[rows, best]
        strength = trial_s.reshape(count, trials)[rows, best]
        if (f_before - f < 1e-14).all():  # nothing moves any more
            break
    return v, f, strength


def solve_continuous(problem: InverseProblem):
    """Kernel of Eqs. 17-18: (position in ``problem.sources``, local direction, s, f per source).

    Seeds: the best grid direction of every source, plus, for a source whose best direction at
    least _SEPARATION rad from its first is a local minimum of the grid within
    _SECOND_SEED_MARGIN of the best grid value of all sources, that direction too.  A second
    basin whose minimum is nearly as low (closer than the grid's discretisation error) is then
    polished rather than lost to the grid's coarse ranking; there are rarely more than one or two.
    """
    count = len(problem.sources)
    columns = np.arange(count)
    grid_f, _ = _grid_costs(problem.linear, problem.quadratic, _GRID_FEATURES, _GRID_PAIRS)
    first = grid_f.argmin(axis=0)
    second = (_NEAR_PENALTY[first] + grid_f.T).argmin(axis=1)
    second_f = grid_f[second, columns]
    first_f = grid_f[first, columns]
    extra = np.flatnonzero(
        (second_f < first_f.min() + _SECOND_SEED_MARGIN)
        & (second_f <= grid_f[_GRID_NEIGHBOURS[second], columns[:, None]].min(axis=1))
    )
    seeds = np.concatenate((first, second[extra]))
    owners = np.concatenate((columns, extra))
    stacked = problem.stacked[owners]
    tangents = _GRID_TANGENTS[seeds]
    v, f, s = refine(stacked, _GRID[seeds], tangents, _SPHERE_STENCIL_T)
    v, f, s = polish(stacked, v, tangents, f, s)
    best = int(f.argmin())
    per_source = f[:count].copy()
    np.minimum.at(per_source, extra, f[count:])
    return int(owners[best]), v[best], float(s[best]), per_source


def solve_discrete(problem: InverseProblem):
    """Kernel of the Pham-2021 restriction: theta in {0, 90, 180} degrees; same return as above."""
    equator_f, _ = _grid_costs(problem.linear, problem.quadratic, _EQUATOR_FEATURES, _EQUATOR_PAIRS)
    seeds = equator_f.argmin(axis=0)
    columns = np.arange(len(seeds))
    tangents = _EQUATOR_TANGENTS[seeds]
    v, f, s = refine(problem.stacked, _EQUATOR[seeds], tangents, _EQUATOR_STENCIL_T)
    v, f, s = polish(problem.stacked, v, tangents, f, s)
    pole_f, pole_s = _grid_costs(problem.linear, problem.quadratic, _POLE_FEATURES, _POLE_PAIRS)
    all_f = np.vstack([f[None], pole_f])  # (3, k): theta 90 (polished), theta 0, theta 180
    mode = all_f.argmin(axis=0)
    per_source = all_f[mode, columns]
    best = int(per_source.argmin())
    if mode[best] == 0:
        return best, v[best], float(s[best]), per_source
    return best, _POLES[mode[best] - 1], float(pole_s[mode[best] - 1, best]), per_source


# ---------------------------------------------------------------------------------------------
# Result and validation.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class InverseResult:
    """The command of Eq. 17/18 and how good it is.

    Attributes:
        source_index: 0-based index of the chosen source (into ``source_positions``).
        dipole_strength: m, A m^2, in [0, max_dipole].
        psi: polar angle of the rotation axis from +z (Eq. 8), in [0, pi].
        xi: azimuth of the rotation axis about z from +x (Eq. 8), in [-pi, pi].
        omega_hat: (3,) unit rotation axis (Eq. 8 of psi, xi).
        cost: the Q-weighted squared error of Eq. 17 (wrench) or Eq. 18 (acceleration).
        saturated: True when m is at its bound max_dipole.
        wrench: (6,) world wrench [f; tau] (N, N m) the command produces (Eqs. 1-16).
        target_cost: the cost of doing nothing (m = 0), ||Q^1/2 y||^2; cost / target_cost is the
            relative error.
        source_costs: (n,) the best cost reachable with each source alone (inf where inactive).
    """

    source_index: int
    dipole_strength: float
    psi: float
    xi: float
    omega_hat: np.ndarray
    cost: float
    saturated: bool
    wrench: np.ndarray
    target_cost: float
    source_costs: np.ndarray


def _result(problem: InverseProblem, position: int, local_v, s, per_source_f) -> InverseResult:
    omega_hat = problem.frames[position] @ local_v
    omega_hat = omega_hat / math.sqrt(float(omega_hat @ omega_hat))
    dipole_strength = problem.max_dipole * math.sqrt(s)
    wrench = (dipole_strength * dipole_strength) * (
        problem.wrench_basis[position] @ _features(omega_hat @ problem.frames[position])
    )
    residual = problem.target - _apply_transform_vector(problem.transform, wrench)
    target_cost = problem.target_norm**2
    source_costs = np.full(problem.source_count, np.inf)
    source_costs[problem.sources] = per_source_f * target_cost
    x, y, z = float(omega_hat[0]), float(omega_hat[1]), float(omega_hat[2])
    return InverseResult(
        source_index=int(problem.sources[position]),
        dipole_strength=dipole_strength,
        psi=math.atan2(math.hypot(x, y), z),
        xi=math.atan2(y, x),
        omega_hat=omega_hat,
        cost=float(residual @ residual),
        saturated=s >= 1.0,
        wrench=wrench,
        target_cost=target_cost,
        source_costs=source_costs,
    )


def _zero_result(problem: InverseProblem) -> InverseResult:
    """m = 0 (zero target or all weights zero): nothing to do; the axis is rho_hat by convention."""
    return _result(problem, 0, np.array([0.0, 0.0, 1.0]), 0.0, np.zeros(len(problem.sources)))


def _float_array(name: str, value, shape: tuple[int, ...] | None) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name}: expected numbers, got {value!r}") from error
    if shape is not None and array.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {array.shape}")
    return array


def _positive_scalar(name: str, value) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name}: expected a number, got {value!r}") from error
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{name}: must be finite and > 0 (got {value!r})")
    return number


def _check_finite(named_arrays) -> None:
    # One test over all values in the common case; the per-argument scan names the culprit.
    if np.isfinite(np.concatenate([array.ravel() for _, array in named_arrays])).all():
        return
    for name, array in named_arrays:
        if not np.isfinite(array).all():
            raise ValueError(f"{name}: must be finite (got NaN or Inf in {array!r})")


def _check_ranges(positions, position, desired, desired_name, weights, max_dipole) -> None:
    """Finite but overflowing inputs (a wrench of 1e154, a position 1e62 m away) gave silent NaN;
    ``validation``'s ranges keep every product of the solver finite (issue 9)."""
    check_magnitude("source_positions", positions, LENGTH_RANGE[1])
    check_magnitude("object_position", position, LENGTH_RANGE[1])
    check_magnitude(desired_name, desired, MAX_WRENCH)
    check_magnitude("weights", weights, MAX_WEIGHT)
    check_magnitude("max_dipole", max_dipole, MAX_DIPOLE_STRENGTH)


def _mass_transform(weights_sqrt: np.ndarray, mass_matrix) -> np.ndarray:
    """A = Q^1/2 M^-1 for a diagonal (6,) or full (6, 6) mass matrix, validated."""
    mass = _float_array("mass_matrix", mass_matrix, None)
    if mass.shape == (6,):
        if not (np.isfinite(mass).all() and (mass > 0.0).all()):
            raise ValueError(f"mass_matrix: diagonal entries must be finite and > 0 (got {mass!r})")
        return weights_sqrt / mass
    if mass.shape != (6, 6):
        raise ValueError(f"mass_matrix: expected shape (6,) or (6, 6), got {mass.shape}")
    if not np.isfinite(mass).all():
        raise ValueError("mass_matrix: must be finite (got NaN or Inf)")
    if not np.allclose(mass, mass.T, rtol=1e-9, atol=1e-12 * np.abs(mass).max()):
        raise ValueError("mass_matrix: must be symmetric")
    try:
        np.linalg.cholesky(mass)
    except np.linalg.LinAlgError:
        raise ValueError("mass_matrix: must be positive definite") from None
    return weights_sqrt[:, None] * np.linalg.inv(mass)


def _prepare(
    source_positions,
    object_position,
    desired,
    desired_name,
    weights,
    radius,
    conductivity,
    mass_matrix,
    max_dipole,
    frequency_hz,
    coefficients,
    active,
    backend=None,
) -> InverseProblem:
    """Validates the public arguments and builds the scaled problem (Eq. 17 or, with a mass
    matrix, Eq. 18)."""
    positions = _float_array("source_positions", source_positions, None)
    if positions.ndim == 1 and positions.shape == (3,):
        positions = positions[None]
    if positions.ndim != 2 or positions.shape[1] != 3 or len(positions) == 0:
        raise ValueError(f"source_positions: expected shape (n, 3), got {positions.shape}")
    position = _float_array("object_position", object_position, (3,))
    desired = _float_array(desired_name, desired, (6,))
    weights = _float_array("weights", weights, (6,))
    _check_finite(
        (
            ("source_positions", positions),
            ("object_position", position),
            (desired_name, desired),
            ("weights", weights),
        )
    )
    if (weights < 0.0).any():
        raise ValueError(f"weights: the diagonal of Q must be >= 0 (got {weights!r})")
    radius = _positive_scalar("radius", radius)
    conductivity = _positive_scalar("conductivity", conductivity)
    max_dipole = _positive_scalar("max_dipole", max_dipole)
    frequency_hz = _positive_scalar("frequency_hz", frequency_hz)
    _check_ranges(positions, position, desired, desired_name, weights, max_dipole)
    check_magnitude("radius", radius, LENGTH_RANGE[1], LENGTH_RANGE[0])
    check_magnitude("conductivity", conductivity, CONDUCTIVITY_RANGE[1])
    check_magnitude("frequency_hz", frequency_hz, FREQUENCY_RANGE[1])
    table: CanonicalCoefficients = coefficient_set(coefficients)
    count = len(positions)
    if active is None:
        sources = np.arange(count)
    else:
        mask = np.asarray(active)
        if mask.shape != (count,) or mask.dtype != bool:
            raise ValueError(
                f"active: expected a boolean mask of shape ({count},), got {mask.dtype} "
                f"{mask.shape}"
            )
        sources = np.flatnonzero(mask)
        if len(sources) == 0:
            raise ValueError("active: no usable source (every entry is False)")
        positions = positions[sources]
    rho = position - positions
    distance = np.sqrt((rho * rho).sum(axis=1))
    if (distance <= radius).any():
        inside = sources[distance <= radius].tolist()
        raise ValueError(
            f"source_positions: sources {inside} lie inside the sphere (|rho| <= radius = "
            f"{radius}); the model needs |rho| > r and is trustworthy for |rho| > 1.5 r"
        )
    weights_sqrt = np.sqrt(weights)
    if mass_matrix is None:
        transform = weights_sqrt
    else:
        transform = _mass_transform(weights_sqrt, mass_matrix)
    return _build_problem(
        rho,
        distance,
        weights_sqrt * desired,
        transform,
        radius,
        conductivity,
        max_dipole,
        frequency_hz,
        table,
        sources,
        count,
        _backend_name(backend) == "numba",
    )


# ---------------------------------------------------------------------------------------------
# Backends: the numpy kernels above, or the same algorithm compiled by numba.
# ---------------------------------------------------------------------------------------------

#: Backend names accepted by the public functions' ``backend`` keyword.
BACKENDS = ("numba", "numpy")
#: The default backend: "numba" where numba is installed (no import or compile happens here:
#: ``eddy_drake.inverse_kernels`` is imported, and compiled, on the first solve that uses it).
DEFAULT_BACKEND = "numba" if importlib.util.find_spec("numba") is not None else "numpy"


def _compiled_continuous(problem: InverseProblem):
    from eddy_drake import inverse_kernels

    position, local_v, s, per_source = inverse_kernels.solve_continuous(
        problem.stacked,
        _GRID,
        _GRID_FEATURES_T,
        _GRID_PAIRS_T,
        _GRID_TANGENTS,
        _GRID_NEIGHBOURS,
        _SEPARATION_COS,
        _SECOND_SEED_MARGIN,
        _SPHERE_STENCIL,
    )
    return int(position), local_v, float(s), per_source


def _compiled_discrete(problem: InverseProblem):
    from eddy_drake import inverse_kernels

    position, local_v, s, per_source = inverse_kernels.solve_discrete(
        problem.stacked,
        _EQUATOR,
        _EQUATOR_FEATURES_T,
        _EQUATOR_PAIRS_T,
        _EQUATOR_TANGENTS_C,
        _POLES,
        _POLE_FEATURES_T,
        _POLE_PAIRS_T,
        _EQUATOR_STENCIL,
    )
    return int(position), local_v, float(s), per_source


# The grids transposed (feature-major) and contiguous, as the compiled kernels take them.
_GRID_FEATURES_T = np.ascontiguousarray(_GRID_FEATURES.T)
_GRID_PAIRS_T = np.ascontiguousarray(_GRID_PAIRS.T)
_EQUATOR_FEATURES_T = np.ascontiguousarray(_EQUATOR_FEATURES.T)
_EQUATOR_PAIRS_T = np.ascontiguousarray(_EQUATOR_PAIRS.T)
_EQUATOR_TANGENTS_C = np.ascontiguousarray(_EQUATOR_TANGENTS)
_POLE_FEATURES_T = np.ascontiguousarray(_POLE_FEATURES.T)
_POLE_PAIRS_T = np.ascontiguousarray(_POLE_PAIRS.T)

_KERNELS = {
    ("continuous", "numpy"): solve_continuous,
    ("discrete", "numpy"): solve_discrete,
    ("continuous", "numba"): _compiled_continuous,
    ("discrete", "numba"): _compiled_discrete,
}


def _backend_name(backend: str | None) -> str:
    backend = DEFAULT_BACKEND if backend is None else backend
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS} or None, got {backend!r}")
    if backend == "numba" and DEFAULT_BACKEND != "numba":
        raise ValueError("backend: 'numba' requested but numba is not installed")
    return backend


def _kernel(kind: str, backend: str | None):
    return _KERNELS[kind, _backend_name(backend)]


def _solve(problem: InverseProblem, kernel) -> InverseResult:
    if problem.target_norm == 0.0:
        return _zero_result(problem)
    position, local_v, s, per_source_f = kernel(problem)
    return _result(problem, position, local_v, s, per_source_f)


# ---------------------------------------------------------------------------------------------
# Public API.
# ---------------------------------------------------------------------------------------------


def prepare_wrench_problem(
    source_positions,
    object_position,
    desired_wrench,
    weights,
    radius,
    conductivity,
    *,
    max_dipole=40.0,
    frequency_hz=15.0,
    coefficients="experiment",
    active=None,
    backend=None,
) -> InverseProblem:
    """The validated, scaled problem of Eq. 17 (for benchmarks and custom solvers); ``backend``
    picks who computes the per-source products (as in ``solve_wrench``)."""
    return _prepare(
        source_positions,
        object_position,
        desired_wrench,
        "desired_wrench",
        weights,
        radius,
        conductivity,
        None,
        max_dipole,
        frequency_hz,
        coefficients,
        active,
        backend,
    )


def prepare_acceleration_problem(
    source_positions,
    object_position,
    desired_acceleration,
    weights,
    radius,
    conductivity,
    mass_matrix,
    *,
    max_dipole=40.0,
    frequency_hz=15.0,
    coefficients="experiment",
    active=None,
    backend=None,
) -> InverseProblem:
    """The validated, scaled problem of Eq. 18 (for benchmarks and custom solvers); ``backend``
    as in ``solve_wrench``."""
    if mass_matrix is None:
        raise ValueError("mass_matrix: required for the inverse-dynamics policy (Eq. 18)")
    return _prepare(
        source_positions,
        object_position,
        desired_acceleration,
        "desired_acceleration",
        weights,
        radius,
        conductivity,
        mass_matrix,
        max_dipole,
        frequency_hz,
        coefficients,
        active,
        backend,
    )


def solve_wrench(
    source_positions,
    object_position,
    desired_wrench,
    weights,
    radius,
    conductivity,
    *,
    max_dipole=40.0,
    frequency_hz=15.0,
    coefficients="experiment",
    active=None,
    backend=None,
) -> InverseResult:
    """Wrench control policy, Eq. 17: the single-source command closest to ``desired_wrench``.

    Args:
        source_positions: (n, 3) source centres P_i, m (world frame).
        object_position: (3,) sphere centre P_c, m.
        desired_wrench: (6,) [f; tau] wanted at the sphere centre, N and N m.
        weights: (6,) diagonal of Q (>= 0); a zero weight drops that component (the 3-DOF tank
            weighs fx, fy, tau_z only).
        radius: sphere radius r, m (> 0, and every active source must be farther than r).
        conductivity: sigma, S/m (> 0).
        max_dipole: m_max, A m^2.
        frequency_hz: dipole rotation frequency (Eq. 1), Hz.
        coefficients: Table 1 set, "experiment" or "fea".
        active: optional (n,) boolean mask of usable sources (a failed source is excluded).
        backend: "numba" (compiled kernel), "numpy", or None for ``DEFAULT_BACKEND``; both run
            the same algorithm and return the same result up to rounding.

    Returns:
        The InverseResult; its cost is the Q-weighted squared wrench error.

    Raises:
        ValueError: naming the argument, for non-finite values, wrong shapes, non-positive
            radius/conductivity/max_dipole/frequency_hz, negative weights, a source inside the
            sphere, an ``active`` mask with no usable source, or an unknown ``backend``.
    """
    problem = _prepare(
        source_positions,
        object_position,
        desired_wrench,
        "desired_wrench",
        weights,
        radius,
        conductivity,
        None,
        max_dipole,
        frequency_hz,
        coefficients,
        active,
        backend,
    )
    return _solve(problem, _kernel("continuous", backend))


def solve_acceleration(
    source_positions,
    object_position,
    desired_acceleration,
    weights,
    radius,
    conductivity,
    mass_matrix,
    *,
    max_dipole=40.0,
    frequency_hz=15.0,
    coefficients="experiment",
    active=None,
    backend=None,
) -> InverseResult:
    """Inverse-dynamics control policy, Eq. 18: minimises ||a_des - M^-1 w||^2_Q.

    Args:
        desired_acceleration: (6,) [linear; angular] acceleration wanted, m/s^2 and rad/s^2.
        mass_matrix: M, a (6,) diagonal (Eq. 19, plus the raft) or a symmetric positive definite
            (6, 6) matrix.
        Others: as ``solve_wrench``.

    Returns:
        The InverseResult; its cost is the Q-weighted squared acceleration error.
    """
    problem = prepare_acceleration_problem(
        source_positions,
        object_position,
        desired_acceleration,
        weights,
        radius,
        conductivity,
        mass_matrix,
        max_dipole=max_dipole,
        frequency_hz=frequency_hz,
        coefficients=coefficients,
        active=active,
        backend=backend,
    )
    return _solve(problem, _kernel("continuous", backend))


def solve_wrench_discrete(
    source_positions,
    object_position,
    desired_wrench,
    weights,
    radius,
    conductivity,
    *,
    max_dipole=40.0,
    frequency_hz=15.0,
    coefficients="experiment",
    active=None,
    backend=None,
) -> InverseResult:
    """Pham et al. (2021) baseline of Eq. 17: theta restricted to 0, 90 or 180 degrees.

    Same arguments and result as ``solve_wrench``; the axis is rho_hat, -rho_hat or any axis in
    the plane orthogonal to rho.
    """
    problem = _prepare(
        source_positions,
        object_position,
        desired_wrench,
        "desired_wrench",
        weights,
        radius,
        conductivity,
        None,
        max_dipole,
        frequency_hz,
        coefficients,
        active,
        backend,
    )
    return _solve(problem, _kernel("discrete", backend))


def solve_acceleration_discrete(
    source_positions,
    object_position,
    desired_acceleration,
    weights,
    radius,
    conductivity,
    mass_matrix,
    *,
    max_dipole=40.0,
    frequency_hz=15.0,
    coefficients="experiment",
    active=None,
    backend=None,
) -> InverseResult:
    """Pham et al. (2021) baseline of Eq. 18: theta restricted to 0, 90 or 180 degrees."""
    problem = prepare_acceleration_problem(
        source_positions,
        object_position,
        desired_acceleration,
        weights,
        radius,
        conductivity,
        mass_matrix,
        max_dipole=max_dipole,
        frequency_hz=frequency_hz,
        coefficients=coefficients,
        active=active,
        backend=backend,
    )
    return _solve(problem, _kernel("discrete", backend))
