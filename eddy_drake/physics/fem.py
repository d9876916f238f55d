"""Arbitrary conductors by finite elements (NGSolve): a linear response to external fields, cached.

The object (``shapes`` spec + conductivity, optionally ferromagnetic inserts) sits in a
quasi-static external field that is source-free near it, so B_ext = grad Phi with Phi harmonic.
Over the conductor the field is represented by real harmonic polynomial fields about the body
origin, b_l(x) = (grad h_l)(x / ell), h_l of degree n = 1..L (orthonormal on the unit sphere; ell
the bounding radius; n = 1 is the uniform field), with vector potentials a_l = b_l x x / (n + 1)
(Poincare gauge; curl a_l = b_l for a divergence-free field homogeneous of degree n - 1).

Per basis field k the reduced-potential eddy-current problem (time-harmonic e^{j w t}, unknown
A_r in H(curl) on a box around the body, A_r = 0 on its faces) is solved once (one factorisation,
one back-substitution per field):

    int nu curl A_r . curl v + j w int_body sigma A_r . v + eps int_air A_r . v
        = -j w int_body sigma a_k . v - int_iron (nu_iron - nu_0) b_k . curl v,

sigma piecewise constant (one mesh region per conductivity, ``shapes.conductor_pieces``; touching
regions share their interface, so the current crosses it), J_k = -j w sigma (A_r + a_k) in the conductor (the gradient part of the space in the conductor
carries the electric scalar potential; eps = 1e-6 / mu0 regularises the air), and in an insert the
magnetisation M_k = (nu_0 - nu_iron)(b_k + curl A_r).  The time-averaged wrench of the field
sum_k c_k b_k (phasors, m(t) = Re[M e^{j w t}]) is the external field's force on the body's free
and bound currents (the self-field exerts no net force or torque):

    f   = 1/2 Re sum_kl c_k conj(c_l) F_kl,   F_kl = int_body J_k x b_l + int_iron (grad b_l) M_k,
    tau = 1/2 Re sum_kl c_k conj(c_l) T_kl,
    T_kl = int_body x x (J_k x b_l) + int_iron [x x ((grad b_l) M_k) + M_k x b_l]   (about the origin),

the Kelvin force (M . grad) B on the magnetisation (curl b_l = 0); only the Hermitian part of
F_kl and T_kl enters, and is stored.  (A Maxwell-stress shell in air, the earlier method, stays
available in ``direct_wrench`` as a cross-check.)

Evaluation (the fit): the sources' field is sampled at fixed points spread over the conductor,
its inserts and the holes of closed loops (a loop's current answers the flux through its hole),
and fitted by least squares in the basis (truncated SVD: the modes W = V S^-1 with singular value
above ``FIT_RCOND`` of the largest; the stored forms are in these orthonormal modes).  The fit's
relative residual over the points, not a series' convergence radius, bounds the error, and every
evaluation returns it; ``WorldObject`` refuses fields it cannot fit (``FitError``).  The points
inside a loop's hole matter: the flux there drives the loop current.  A harmonic
polynomial of degree n about any centre is one of degree n about the origin, so more expansion
centres would add no field the basis lacks; least squares over the conductor instead of a
projection on a sphere about the origin is what reaches large, flat or hollow bodies (a thin
frame's fit converges in the distance to its bars, not to its bounding sphere).

``direct_wrench`` solves the same problem in the dipoles' actual field (no fit) on the same mesh,
with the same quadrature, to measure the fit's error alone.

Responses are cached as .npz under a hash of (shape, sigma, frequency, L, mesh parameters, code
version), its floats rounded to ``content_keys.KEY_DIGITS`` significant digits so that the key is
the same on every machine (a computed shape's last bits depend on the BLAS kernel): first the
files shipped in ``eddy_drake/physics/fem_responses``, then the user cache directory
(``EDDY_DRAKE_FEM_CACHE`` or ~/.cache/eddy_drake/fem).  ngsolve is imported only to compute.
Each file carries the key it was stored under (``key``) and the SHA-256 of its stored arrays
(``digest``: names, dtypes, shapes and bytes as stored, so no float computed at load time enters
it), checked on load: a shipped file that fails (unreadable, truncated, edited, or another object's
response under this name) is an error naming it (``ResponseFileError``); a cached one is recomputed
with a warning (or, without ngsolve, the error names it).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from eddy_drake.common import content_keys
from eddy_drake.common.atomic_io import atomic_save_npz
from eddy_drake.common.kernel_arrays import kernel_array
from eddy_drake.common.layouts import DIPOLE_COMMAND_WIDTH
from eddy_drake.common.progress import ProgressLine
from eddy_drake.physics import mesh_files, object_library, shapes
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ

MU0 = 4e-7 * np.pi
#: Bumped whenever the computation changes what a cached response means.
CODE_VERSION = "fem-2"
SHIPPED_DIR = Path(__file__).with_name("fem_responses")

#: Gauss-Legendre nodes in cos(theta) of the sphere rule that orthonormalises the harmonics.
_QUADRATURE_THETA = 16
#: The linear solver: BDDC-preconditioned CG (complex symmetric), or an ngsolve direct solver name.
SPARSE_SOLVER = "sparsecholesky"
#: Fit: sample points per basis field (at least ``FIT_POINTS_MIN``), and the truncated SVD's
#: relative singular-value floor (the basis is nearly dependent on thin or flat bodies).
FIT_POINTS_PER_FIELD = 3
FIT_POINTS_MIN = 400
FIT_RCOND = 1e-6
#: Evaluation points per element (tetrahedral rule of this order) for the wrench integrals.
QUADRATURE_ORDER = 6
#: Integration-point chunk for the quadratic forms (memory ~ N x chunk x 3 complex).
_CHUNK = 20000


@dataclass(frozen=True)
class MeshParameters:
    """Discretisation: HCurl ``order``, element sizes relative to the bounding radius ell.

    ``body_h``: max element size in the conductor and inserts (x ell, capped by ``feature_h`` x the
    thinnest feature), ``air_h``: in the air (x ell), ``box``: the outer box's half-size (x ell),
    ``shell``: the radii (x ell) of the Maxwell-stress shell of ``direct_wrench(method="stress")``,
    its own mesh region only when ``stress_shell``.
    """

    order: int = 2
    body_h: float = 0.25
    feature_h: float = 1.0
    air_h: float = 1.5
    box: float = 5.0
    shell: tuple[float, float] = (1.25, 2.0)
    curve: int = 3
    grading: float = 0.7
    stress_shell: bool = False

    def key(self) -> dict:
        return {
            "order": int(self.order),
            "body_h": float(self.body_h),
            "feature_h": float(self.feature_h),
            "air_h": float(self.air_h),
            "box": float(self.box),
            "shell": [float(v) for v in self.shell],
            "curve": int(self.curve),
            "grading": float(self.grading),
            "stress_shell": bool(self.stress_shell),
        }


DEFAULT_MESH = MeshParameters()
COARSE_MESH = MeshParameters(order=2, body_h=0.3, feature_h=3.0, air_h=2.5, box=5.0, curve=2)


def _tasks(ng):
    """NGSolve's TaskManager (threads), unless ``EDDY_DRAKE_FEM_THREADS=0``: on a machine loaded
    well beyond its cores the threads spin at barriers and cost more CPU than they save."""
    import contextlib

    if os.environ.get("EDDY_DRAKE_FEM_THREADS", "1") == "0":
        return contextlib.nullcontext()
    return ng.TaskManager()


class FitError(ValueError):
    """The sources' field cannot be fitted over the conductor to the world's tolerance."""


class FemUnavailableError(RuntimeError):
    """A response is neither shipped nor cached and ngsolve, which computes it, is missing."""


#: Install hint of ``FemUnavailableError``.
INSTALL_HINT = "pip install -e '.[fem]'"


# ---------------------------------------------------------------------------------------------
# Harmonic basis (numpy)


@functools.lru_cache(maxsize=32)
def _monomials(n: int) -> tuple[tuple[int, int, int], ...]:
    return tuple((i, j, n - i - j) for i in range(n, -1, -1) for j in range(n - i, -1, -1))


@functools.lru_cache(maxsize=4)
def sphere_quadrature(n_theta: int = _QUADRATURE_THETA) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre in cos(theta) x uniform azimuth: points (Q, 3) on the unit sphere, weights
    summing to 1; exact for polynomials of degree <= 2 n_theta - 1."""
    nodes, weights = np.polynomial.legendre.leggauss(n_theta)
    phi = 2.0 * np.pi * (np.arange(2 * n_theta) + 0.5) / (2 * n_theta)
    ct, ph = np.meshgrid(nodes, phi, indexing="ij")
    st = np.sqrt(1.0 - ct**2)
    points = np.stack([st * np.cos(ph), st * np.sin(ph), ct], axis=-1).reshape(-1, 3)
    w = np.repeat(weights / 2.0, 2 * n_theta) / (2 * n_theta)
    return points, w


def _monomial_values(n: int, points: np.ndarray) -> np.ndarray:
    """(P, M_n) values of the degree-n monomials at points (P, 3)."""
    if n == 0:
        return np.ones((len(points), 1))
    exps = np.array(_monomials(n))
    return np.prod(points[:, None, :] ** exps[None, :, :], axis=-1)


@functools.lru_cache(maxsize=32)
def harmonic_basis(n: int) -> np.ndarray:
    """(2n+1, M_n) monomial coefficients of real harmonic polynomials of degree n, orthonormal in
    the mean over the unit sphere; canonical: Gram-Schmidt of the monomials' harmonic projections
    in a fixed order."""
    exps = _monomials(n)
    size = len(exps)
    if n == 0:
        return np.ones((1, 1))
    # Laplacian: degree n -> n - 2.
    lower = {e: k for k, e in enumerate(_monomials(n - 2))} if n >= 2 else {}
    lap = np.zeros((len(lower), size))
    for k, (i, j, m) in enumerate(exps):
        for axis, p in enumerate((i, j, m)):
            if p >= 2:
                e = [i, j, m]
                e[axis] -= 2
                lap[lower[tuple(e)], k] += p * (p - 1)
    if n >= 2:
        _, s, vt = np.linalg.svd(lap)
        null = vt[len(lower) :].T  # (M_n, 2n+1)
    else:
        null = np.eye(size)
    points, weights = sphere_quadrature(max(_QUADRATURE_THETA, n + 2))
    values = _monomial_values(n, points)
    gram = values.T @ (weights[:, None] * values)  # monomials' sphere inner products
    # Orthogonal projection (sphere inner product) onto the harmonic subspace.
    projector = null @ np.linalg.solve(null.T @ gram @ null, null.T @ gram)
    basis = []
    for k in range(size):
        v = projector[:, k].copy()
        for b in basis:
            v -= (b @ gram @ v) * b
        norm = np.sqrt(max(v @ gram @ v, 0.0))
        if norm > 1e-8:
            basis.append(v / norm)
        if len(basis) == 2 * n + 1:
            break
    return np.array(basis)


def basis_size(degree: int) -> int:
    """Number of basis fields of degrees 1..degree: (degree + 1)^2 - 1."""
    return (int(degree) + 1) ** 2 - 1


def basis_degrees(degree: int) -> np.ndarray:
    """(N,) the polynomial degree n of each basis field (its field is of degree n - 1)."""
    return np.concatenate([np.full(2 * n + 1, n) for n in range(1, int(degree) + 1)])


def _differentiate(coefficients: np.ndarray, n: int) -> np.ndarray:
    """(..., 3, M_{n-1}) monomial coefficients of the three partial derivatives of polynomials of
    degree n given by coefficients (..., M_n)."""
    lower = {e: k for k, e in enumerate(_monomials(n - 1))}
    out = np.zeros((*coefficients.shape[:-1], 3, len(lower)))
    for k, (i, j, m) in enumerate(_monomials(n)):
        for axis, p in enumerate((i, j, m)):
            if p >= 1:
                e = [i, j, m]
                e[axis] -= 1
                out[..., axis, lower[tuple(e)]] += p * coefficients[..., k]
    return out


@functools.lru_cache(maxsize=32)
def _gradient_coefficients(n: int) -> np.ndarray:
    """(2n+1, 3, M_{n-1}) monomial coefficients of grad h_nm."""
    return _differentiate(harmonic_basis(n), n)


@functools.lru_cache(maxsize=32)
def _hessian_coefficients(n: int) -> np.ndarray:
    """(2n+1, 3, 3, M_{n-2}) monomial coefficients of d_j d_i h_nm (n >= 2)."""
    return _differentiate(_gradient_coefficients(n), n - 1)


def basis_fields(points, degree: int, scale: float) -> np.ndarray:
    """(P, N, 3) basis fields b_l(x) = (grad h_l)(x / scale) of degrees 1..degree at points (P, 3)."""
    x = np.asarray(points, dtype=float).reshape(-1, 3) / scale
    out = []
    for n in range(1, degree + 1):
        values = _monomial_values(n - 1, x)  # (P, M)
        out.append(np.einsum("pm,kam->pka", values, _gradient_coefficients(n)))
    return np.concatenate(out, axis=1)


def basis_potentials(points, degree: int, scale: float, fields=None) -> np.ndarray:
    """(P, N, 3) vector potentials a_l = b_l x x / (n + 1) at points (P, 3)."""
    x = np.asarray(points, dtype=float).reshape(-1, 3)
    b = basis_fields(x, degree, scale) if fields is None else fields
    return np.cross(b, x[:, None, :]) / (basis_degrees(degree) + 1.0)[None, :, None]


def basis_gradients(points, degree: int, scale: float) -> np.ndarray:
    """(P, N, 3, 3) field gradients d_j b_{l,i} at points (P, 3) (symmetric: curl b = 0)."""
    x = np.asarray(points, dtype=float).reshape(-1, 3) / scale
    out = [np.zeros((len(x), 3, 3, 3))]  # the uniform fields
    for n in range(2, degree + 1):
        values = _monomial_values(n - 2, x)
        out.append(np.einsum("pm,kijm->pkij", values, _hessian_coefficients(n)) / scale)
    return np.concatenate(out, axis=1)


def dipole_fields(points, source_positions, dipole_phasors, *, gradient: bool = False):
    """Point dipoles' summed B (P, 3) and vector potential A (P, 3) at points, complex phasors;
    with ``gradient`` also dB_i/dx_j (P, 3, 3)."""
    x = np.asarray(points, dtype=float).reshape(-1, 3)
    s = np.asarray(source_positions, dtype=float).reshape(-1, 3)
    m = np.asarray(dipole_phasors, dtype=complex).reshape(-1, 3)
    if s.shape != m.shape:
        raise ValueError(
            f"dipole_phasors: expected one phasor per source {s.shape} (got {m.shape})"
        )
    k = MU0 / (4.0 * np.pi)
    d = x[None, :, :] - s[:, None, :]  # (S, P, 3)
    r2 = np.einsum("spi,spi->sp", d, d)
    inv_r3 = 1.0 / (r2 * np.sqrt(r2))
    md = np.einsum("si,spi->sp", m, d)
    b = k * (3.0 * d * (md * inv_r3 / r2)[..., None] - m[:, None, :] * inv_r3[..., None])
    a = k * np.cross(m[:, None, :], d) * inv_r3[..., None]
    if not gradient:
        return b.sum(axis=0), a.sum(axis=0)
    inv_r5 = inv_r3 / r2
    eye = np.eye(3)
    g = (
        3.0
        * (
            md[..., None, None] * eye
            + d[..., :, None] * m[:, None, None, :]
            + m[:, None, :, None] * d[..., None, :]
        )
        * inv_r5[..., None, None]
    )
    g -= 15.0 * (md * inv_r5 / r2)[..., None, None] * d[..., :, None] * d[..., None, :]
    return b.sum(axis=0), a.sum(axis=0), k * g.sum(axis=0)


#: Fit points in a closed loop's hole per point in the conductor: the hole carries the flux that
#: drives the loop current (without it a frame's wrench is off by order one), but only its mean
#: normal field matters there, so the conductor gets most of the points (chosen on the frame's
#: worst error against direct solves at the 6-DOF layout: analysis/notes/fem.md).
HOLE_SHARE = 0.25


def _has_loops(spec: dict) -> bool:
    if spec["kind"] == "square_frame":
        return True
    if spec["kind"] == "mesh":
        return shapes.mesh_geometry(spec).loops > 0
    return spec["kind"] == "union" and any(_has_loops(p["shape"]) for p in spec["parts"])


def _halton_points(spec: dict, count: int, keep, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    ell = shapes.bounding_radius(spec)
    sampler = qmc.Halton(3, scramble=True, seed=seed)
    found, total = [], 0
    for _ in range(2000):
        trial = (2.0 * sampler.random(4096) - 1.0) * ell
        chosen = trial[keep(trial)]
        found.append(chosen)
        total += len(chosen)
        if total >= count:
            return np.concatenate(found)[:count]
    raise ValueError("shape: too thin to sample fit points (its volume is ~0)")


def fit_points(shape, count: int) -> np.ndarray:
    """Quasi-random points (Halton, fixed seeds) where the fitted field must hold: ``count``
    spread uniformly over the conductor and its inserts, and ``HOLE_SHARE`` x count over the holes
    of closed loops."""
    spec = shapes.normalize_shape(shape)
    points = _halton_points(
        spec, count, lambda x: shapes.contains(spec, x, include_inserts=True), seed=0
    )
    if not _has_loops(spec):
        return points

    def in_hole(x):
        filled = shapes.contains(spec, x, include_inserts=True, fill_loops=True)
        return filled & ~shapes.contains(spec, x, include_inserts=True)

    holes = _halton_points(spec, int(round(HOLE_SHARE * count)), in_hole, seed=1)
    return np.concatenate([points, holes])


def fit_count(degree: int) -> int:
    return max(FIT_POINTS_MIN, FIT_POINTS_PER_FIELD * basis_size(degree))


def fit_modes(points, degree: int, scale: float, rcond: float = FIT_RCOND) -> np.ndarray:
    """(N, K) W = V S^-1 of the truncated SVD of the basis sampled at the fit points: the fields
    b W are orthonormal over the points (so a sampled field's least-squares coefficients are its
    inner products with them)."""
    samples = basis_fields(points, degree, scale).transpose(0, 2, 1).reshape(-1, basis_size(degree))
    _, s, vt = np.linalg.svd(samples, full_matrices=False)
    keep = s > rcond * s[0]
    return vt[keep].T / s[keep]


def _pack_hermitian(h: np.ndarray) -> np.ndarray:
    """Hermitian (..., K, K) -> real (..., K, K): Re on and above the diagonal, Im below."""
    upper = np.triu(np.ones(h.shape[-2:], dtype=bool))
    return np.where(upper, h.real, h.imag)


def _unpack_hermitian(p: np.ndarray) -> np.ndarray:
    upper = np.triu(p)
    lower = np.tril(p, -1)
    real = upper + np.swapaxes(np.triu(p, 1), -1, -2)
    return real + 1j * (lower - np.swapaxes(lower, -1, -2))


def _hermitian_part(f: np.ndarray) -> np.ndarray:
    return 0.5 * (f + np.conj(np.swapaxes(f, -1, -2)))


# ---------------------------------------------------------------------------------------------
# The response and its evaluation (numpy)


@dataclass
class Response:
    """The linear response of one object at one frequency, in the fit's orthonormal modes.

    ``force`` / ``torque`` (3, K, K) and ``loss`` (K, K): Hermitian quadratic forms (body frame;
    f = 1/2 Re d^T F d*, the Joule loss 1/2 d^T Q d*), ``fit_points`` (Q, 3) and ``modes`` (N, K)
    the fit (module docstring), ``degree`` L, ``scale`` ell in m.
    """

    force: np.ndarray
    torque: np.ndarray
    loss: np.ndarray
    degree: int
    scale: float
    frequency_hz: float
    metadata: dict
    fit_points: np.ndarray
    modes: np.ndarray
    _projector: np.ndarray | None = field(default=None, repr=False)
    _forms: np.ndarray | None = field(default=None, repr=False)
    _kernel_arrays: tuple | None = field(default=None, repr=False)

    @property
    def projector(self) -> np.ndarray:
        """(K, 3Q) the modes sampled at the fit points (orthonormal rows)."""
        if self._projector is None:
            samples = basis_fields(self.fit_points, self.degree, self.scale)
            u = samples.transpose(0, 2, 1).reshape(-1, samples.shape[1]) @ self.modes
            self._projector = np.ascontiguousarray(u.T)
        return self._projector

    def fit(self, field_at_points) -> tuple[np.ndarray, float]:
        """Mode coefficients d (K,) complex of a field sampled at ``fit_points`` (Q, 3), and the
        fit's relative residual over the points."""
        values = np.asarray(field_at_points, dtype=complex).reshape(-1)
        # One (K, 3Q) x (3Q, 2) product for the real and imaginary parts (measured faster than
        # einsum here, also on the loaded machine).
        parts = self.projector.dot(np.stack([values.real, values.imag], axis=1))
        d = parts[:, 0] + 1j * parts[:, 1]
        total = np.vdot(values, values).real
        residual = np.sqrt(max(total - np.vdot(d, d).real, 0.0) / total) if total > 0 else 0.0
        return d, float(residual)

    def wrench_from_coefficients(self, d) -> np.ndarray:
        """(6,) body-frame [f, tau] for mode coefficients d (K,) complex."""
        d = np.asarray(d, dtype=complex)
        if self._forms is None:
            self._forms = np.ascontiguousarray(np.concatenate([self.force, self.torque]))
        # Two two-operand einsums: a three-operand one does not contract pairwise (4x slower).
        return 0.5 * np.real(np.einsum("ik,k->i", np.einsum("ikl,l->ik", self._forms, d.conj()), d))

    def joule_loss(self, d) -> float:
        """Time-averaged Joule loss, W, for mode coefficients d."""
        d = np.asarray(d, dtype=complex)
        return float(0.5 * np.real(d @ self.loss @ np.conj(d)))

    def uniform_field_coefficients(self, field) -> np.ndarray:
        """Mode coefficients of the uniform field ``field`` (3,) complex, T."""
        values = np.broadcast_to(np.asarray(field, dtype=complex), self.fit_points.shape)
        return self.fit(values)[0]

    def body_wrench(self, body_sources, body_phasors) -> tuple[np.ndarray, float]:
        """(6,) body-frame wrench and the fit residual, sources and phasors in the body frame."""
        b, _ = dipole_fields(self.fit_points, body_sources, body_phasors)
        d, residual = self.fit(b)
        return self.wrench_from_coefficients(d), residual

    def wrench_and_residual(self, body_position, body_rotation, source_positions, dipole_phasors):
        """(6,) [f, tau about the body origin], world frame, from point dipoles (world frame), and
        the fit's relative residual (compiled: ``fem_kernels.response_wrench``, the arithmetic of
        ``numpy_wrench_and_residual`` in one pass)."""
        out = np.empty(6)
        residual, _ = self.compiled_wrench(
            body_position, body_rotation, source_positions, dipole_phasors, 0.0, out
        )
        return out, residual

    def compiled_wrench(
        self, body_position, body_rotation, source_positions, dipole_phasors, floor, out
    ) -> tuple[float, float]:
        """``fem_kernels.response_wrench`` into ``out`` (6,): (residual, nearest source's
        distance), sources nearer than ``floor`` moved out to it."""
        from eddy_drake.physics import fem_kernels

        points, projector, forms = self.compiled_arrays()
        residual, nearest = fem_kernels.response_wrench(
            kernel_array(body_position).reshape(3),
            kernel_array(body_rotation).reshape(3, 3),
            kernel_array(source_positions).reshape(-1, 3),
            kernel_array(dipole_phasors, complex).reshape(-1, 3),
            points,
            projector,
            forms,
            float(floor),
            out,
        )
        return float(residual), float(nearest)

    def compiled_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(fit points (3, Q), U^T (K, 3Q), T (6K, K)) for ``fem_kernels.response_wrench``, made
        once in memory on first use (the stored file and its digest stay as they are).

        The points are float64 and component-major, and the projector's columns are permuted to
        match (column c Q + q: component c at point q); the projector and the stacked forms
        T_i = Re F_i + Im F_i (``fem_kernels`` docstring) are float32.  The evaluation streams
        both once per source, so their size sets its cost; float32 halves it (and doubles the
        lanes of each multiply-add), and its rounding moves the wrench by float32's relative
        precision, orders of magnitude below the response's own error against a direct solve.
        """
        if self._kernel_arrays is None:
            count = len(self.fit_points)
            forms = np.concatenate([self.force, self.torque])
            modes = forms.shape[1]
            permuted = np.asarray(self.projector).reshape(modes, count, 3).transpose(0, 2, 1)
            self._kernel_arrays = (
                np.ascontiguousarray(np.asarray(self.fit_points, dtype=float).T),
                np.ascontiguousarray(permuted.reshape(modes, 3 * count), dtype=np.float32),
                np.ascontiguousarray(
                    (forms.real + forms.imag).reshape(6 * modes, modes), dtype=np.float32
                ),
            )
        return self._kernel_arrays

    def numpy_wrench_and_residual(
        self, body_position, body_rotation, source_positions, dipole_phasors
    ):
        """``wrench_and_residual`` in numpy (the reference the compiled kernel is tested against)."""
        rotation = np.asarray(body_rotation, dtype=float).reshape(3, 3)
        lever = np.asarray(source_positions, dtype=float).reshape(-1, 3) - body_position
        s = np.einsum("si,ij->sj", lever, rotation)
        m = np.einsum(
            "si,ij->sj", np.asarray(dipole_phasors, dtype=complex).reshape(-1, 3), rotation
        )
        body, residual = self.body_wrench(s, m)
        return np.einsum("ij,kj->ki", rotation, body.reshape(2, 3)).reshape(6), residual

    def wrench(self, body_position, body_rotation, source_positions, dipole_phasors) -> np.ndarray:
        """(6,) [f, tau about the body origin], world frame, from point dipoles (world frame)."""
        return self.wrench_and_residual(
            body_position, body_rotation, source_positions, dipole_phasors
        )[0]


def _cache_key(shape, conductivity, frequency_hz, degree, mesh: MeshParameters) -> str:
    return key_of_inputs(
        {
            "shape": shapes.content_form(shape),
            "conductivity": float(conductivity),
            "frequency_hz": float(frequency_hz),
            "degree": int(degree),
            "mesh": mesh.key(),
            "code": CODE_VERSION,
        }
    )


def response_key(shape, conductivity, frequency_hz, degree, mesh: MeshParameters = DEFAULT_MESH):
    """The file key (name) of the response of these inputs: the same on every machine."""
    sigma, f, degree = _check_inputs(conductivity, frequency_hz, degree)
    return _cache_key(shape, sigma, f, degree, mesh)


def key_of_inputs(inputs: dict) -> str:
    """The 20-hex-digit file key of a response's inputs (shape, conductivity, frequency_hz, degree,
    mesh, code), its floats rounded first (``content_keys``): a computed shape such as the scrap's
    principal-frame offsets differs in its last bits between BLAS kernels, its key does not."""
    text = json.dumps(content_keys.key_data(inputs), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def cache_dir() -> Path:
    return Path(
        os.environ.get("EDDY_DRAKE_FEM_CACHE", Path.home() / ".cache" / "eddy_drake" / "fem")
    )


class ResponseFileError(ValueError):
    """A response file that cannot be trusted; the message names the file and why."""


def read_response_arrays(path, key: str | None = None) -> dict[str, np.ndarray]:
    """The arrays of the response file ``path``, checked (``content_keys.read_sealed_npz``):
    readable, its digest matching, its stored key ``key`` (default: the file's name).  Raises
    ``ResponseFileError`` naming the file."""
    path = Path(path)
    arrays, problem = content_keys.read_sealed_npz(path, path.stem if key is None else key)
    if problem is not None:
        raise ResponseFileError(f"FEM response {str(path)!r}: {problem}")
    return arrays


def _save(path: Path, response: Response) -> None:
    arrays = dict(
        # float32: the modes are orthonormal over the fit points, so d is of the field's size and
        # the forms' entries need no more than single precision (the files stay small).
        force=_pack_hermitian(response.force).astype(np.float32),
        torque=_pack_hermitian(response.torque).astype(np.float32),
        loss=_pack_hermitian(response.loss).astype(np.float32),
        degree=np.array(response.degree),
        scale=np.array(response.scale),
        frequency_hz=np.array(response.frequency_hz),
        metadata=np.array(json.dumps(response.metadata, sort_keys=True)),
        fit_points=response.fit_points,
        modes=response.modes.astype(np.float32),
    )
    # The file's name is its key (``_cache_key``): the key stored inside is compared on load.
    atomic_save_npz(path, **content_keys.seal_arrays(arrays, Path(path).stem))


def load_response(path, key: str | None = None) -> Response:
    """The response stored at ``path`` (checked by ``read_response_arrays`` against ``key``,
    default the file's name); ``ResponseFileError`` naming the file when it cannot be trusted."""
    data = read_response_arrays(path, key)
    try:
        return Response(
            _unpack_hermitian(data["force"].astype(float)),
            _unpack_hermitian(data["torque"].astype(float)),
            _unpack_hermitian(data["loss"].astype(float)),
            int(data["degree"]),
            float(data["scale"]),
            float(data["frequency_hz"]),
            json.loads(str(data["metadata"])),
            data["fit_points"].astype(float),
            data["modes"].astype(float),
        )
    except (KeyError, ValueError, TypeError, IndexError) as error:
        raise ResponseFileError(
            f"FEM response {str(path)!r}: not a response ({type(error).__name__}: {error})"
        ) from None


def _check_inputs(conductivity, frequency_hz, degree):
    sigma = float(conductivity)
    if not np.isfinite(sigma) or sigma <= 0.0:
        raise ValueError(f"conductivity: must be a positive number (got {conductivity!r})")
    f = float(frequency_hz)
    if not np.isfinite(f) or f <= 0.0:
        raise ValueError(f"frequency_hz: must be a positive number (got {frequency_hz!r})")
    if int(degree) != degree or not 1 <= int(degree) <= MAX_DEGREE:
        raise ValueError(f"degree: must be an integer in 1..{MAX_DEGREE} (got {degree!r})")
    return sigma, f, int(degree)


MAX_DEGREE = 14


@dataclass(frozen=True)
class StoredResponse:
    """Where the response of some inputs is stored (``stored_response``).

    ``response`` is None unless ``origin`` is ``shipped`` or ``cached``; ``path`` is the file
    found, else the user cache's file to write; ``problem`` the error of a ``damaged`` cache file.
    """

    key: str
    response: Response | None
    path: Path
    origin: str  # "shipped", "cached", "damaged" (a cache file that fails its check), "missing"
    problem: ResponseFileError | None = None


def stored_response(
    shape, conductivity, frequency_hz, degree, mesh: MeshParameters = DEFAULT_MESH
) -> StoredResponse:
    """The response of these inputs as the package ships it, else the user cache holds it (each
    file checked against its key and digest; a bad shipped file is an error naming it)."""
    sigma, f, degree = _check_inputs(conductivity, frequency_hz, degree)
    key = _cache_key(shapes.normalize_shape(shape), sigma, f, degree, mesh)
    shipped = SHIPPED_DIR / f"{key}.npz"
    if shipped.exists():
        return StoredResponse(key, load_response(shipped, key), shipped, "shipped")
    cached = cache_dir() / f"{key}.npz"
    if cached.exists():
        try:
            return StoredResponse(key, load_response(cached, key), cached, "cached")
        except ResponseFileError as error:
            return StoredResponse(key, None, cached, "damaged", error)
    return StoredResponse(key, None, cached, "missing")


def response(
    shape,
    conductivity: float,
    *,
    frequency_hz: float = DEFAULT_FREQUENCY_HZ,
    degree: int = 4,
    mesh: MeshParameters = DEFAULT_MESH,
    cache: bool = True,
    progress=None,
    name: str | None = None,
) -> Response:
    """The object's response: shipped, cached, or computed with NGSolve on first use and cached.

    ``progress``: None (a one-line bar with an ETA on stderr when it is a terminal:
    ``common.progress.ProgressLine``), False (quiet), a ``ProgressLine``, or a callable taking
    one message; ``name`` names the object in the bar and the errors.  A computed response is
    written once it is whole (``atomic_save_npz``: an interrupted solve leaves no file) and sealed
    with its key and digest (a damaged cache file is recomputed, module docstring).

    Raises:
        FemUnavailableError: the response must be computed and ngsolve is not installed.
        ValueError: an input out of range, or a feature thinner than the mesh resolves
            (``check_resolvable``, naming it).
    """
    sigma, f, degree = _check_inputs(conductivity, frequency_hz, degree)
    spec = shapes.normalize_shape(shape)
    stored = stored_response(spec, sigma, f, degree, mesh)
    if stored.response is not None:
        return stored.response
    key, cached, bad_cache = stored.key, stored.path, stored.problem
    if bad_cache is not None:
        warnings.warn(f"{bad_cache}; recomputing it", RuntimeWarning, stacklevel=2)
    label = name or f"{spec['kind']} (sigma {sigma:.3g} S/m)"
    check_resolvable(spec)
    if progress is None:
        progress = ProgressLine(f"FEM response of {label} at {f:g} Hz")
    try:
        solver = Solver(spec, sigma, f, mesh, progress=progress or None)
    except ImportError as error:
        if bad_cache is not None:
            raise ResponseFileError(
                f"{bad_cache}; recomputing it needs ngsolve ({INSTALL_HINT})"
            ) from error
        raise FemUnavailableError(
            f"the FEM response of {label} at {f:g} Hz is neither shipped nor cached, and "
            f"computing it needs ngsolve, which is not installed: {INSTALL_HINT}"
        ) from error
    result = solver.response(degree)
    result.metadata["key"] = key
    if name is not None:  # ``eddy-drake fem --list`` shows it
        result.metadata["name"] = str(name)
    if cache:
        _save(cached, result)
    if isinstance(progress, ProgressLine):
        progress.finish(f"computed ({result.metadata.get('dofs', '?')} dofs)")
    return result


def response_path_for_shipping(shape, conductivity, frequency_hz, degree, mesh) -> Path:
    """Where a shipped response file for these inputs lives in the package."""
    return SHIPPED_DIR / f"{_cache_key(shape, conductivity, frequency_hz, degree, mesh)}.npz"


def save_response(path, result: Response) -> None:
    _save(Path(path), result)


def phasors_from_rotating(omega_hat, dipole_strength) -> np.ndarray:
    """M = m (u - j v) of a dipole of strength m rotating about omega_hat = u x v (u, v: any
    right-handed pair orthogonal to omega_hat; the time origin is immaterial to the average)."""
    w = np.asarray(omega_hat, dtype=float).reshape(-1, 3)
    w = w / np.linalg.norm(w, axis=1, keepdims=True)
    helper = np.where(np.abs(w[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(helper, w)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(w, u)
    return np.asarray(dipole_strength, dtype=float).reshape(-1, 1) * (u - 1j * v)


def object_wrench(
    shape,
    conductivity: float,
    body_position,
    body_quaternion_wxyz,
    source_positions,
    dipole_phasors,
    *,
    frequency_hz: float = DEFAULT_FREQUENCY_HZ,
    degree: int = 4,
    mesh: MeshParameters = DEFAULT_MESH,
) -> np.ndarray:
    """(6,) time-averaged [f, tau about the body origin], world frame, on the object ``shape``.

    Sources: point dipoles at ``source_positions`` (S, 3) with phasors ``dipole_phasors`` (S, 3),
    m_i(t) = Re[M_i e^{j w t}] (``phasors_from_rotating``).  The response is computed once
    (NGSolve) and cached.
    """
    from eddy_drake.common import rotations

    result = response(shape, conductivity, frequency_hz=frequency_hz, degree=degree, mesh=mesh)
    rotation = rotations.quaternion_to_matrix(np.asarray(body_quaternion_wxyz, dtype=float))
    return result.wrench(
        np.asarray(body_position, dtype=float), rotation, source_positions, dipole_phasors
    )


# ---------------------------------------------------------------------------------------------
# The FEM (NGSolve, imported lazily)


def _occ_solid(spec: dict):
    from netgen import occ

    kind = spec["kind"]
    if kind == "sphere":
        solid = occ.Sphere(occ.Pnt(0, 0, 0), spec["radius"])
        if "inner_radius" in spec:  # a hollow sphere
            return solid - occ.Sphere(occ.Pnt(0, 0, 0), spec["inner_radius"])
        return solid
    if kind == "box":
        a, b, c = (0.5 * s for s in spec["size"])
        return occ.Box(occ.Pnt(-a, -b, -c), occ.Pnt(a, b, c))
    if kind == "cylinder":
        r, length = spec["radius"], spec["length"]
        axis = {"x": occ.X, "y": occ.Y, "z": occ.Z}[spec["axis"]]
        base = {"x": (-0.5 * length, 0, 0), "y": (0, -0.5 * length, 0), "z": (0, 0, -0.5 * length)}
        return occ.Cylinder(occ.Pnt(*base[spec["axis"]]), axis, r, length)
    if kind == "open_box":
        a, b, c = spec["size"]
        t = spec["wall_thickness"]
        outer = occ.Box(occ.Pnt(-a / 2, -b / 2, -c / 2), occ.Pnt(a / 2, b / 2, c / 2))
        cavity = occ.Box(
            occ.Pnt(-a / 2 + t, -b / 2 + t, -c / 2 + t), occ.Pnt(a / 2 - t, b / 2 - t, c)
        )
        return outer - cavity
    if kind == "mesh":
        return mesh_files.occ_solid(shapes.mesh_geometry(spec))
    if kind == "square_frame":
        s, w, h = spec["side"], spec["bar_width"], spec["bar_height"]
        outer = occ.Box(
            occ.Pnt(-(s + w) / 2, -(s + w) / 2, -h / 2), occ.Pnt((s + w) / 2, (s + w) / 2, h / 2)
        )
        inner = occ.Box(
            occ.Pnt(-(s - w) / 2, -(s - w) / 2, -h), occ.Pnt((s - w) / 2, (s - w) / 2, h)
        )
        return outer - inner
    solid = None
    for part in spec["parts"]:
        piece = _placed(_occ_solid(part["shape"]), part)
        solid = piece if solid is None else solid + piece
    return solid


def _conductor_regions(conductor_spec: dict, conductivity: float) -> list:
    """[(region name, sigma, OCC solid)]: one region per conductivity (``shapes.conductor_pieces``).

    One conductivity gives the single region "body" (the whole solid as ``_occ_solid`` builds it).
    Regions are disjoint: where conductors of different sigma overlap, the one whose sigma comes
    later (by first appearance) keeps the shared volume.
    """
    pieces = shapes.conductor_pieces(conductor_spec, conductivity)
    sigmas = list(dict.fromkeys(sigma for sigma, _, _ in pieces))
    if len(sigmas) == 1:
        return [("body", sigmas[0], _occ_solid(conductor_spec))]
    groups = []
    for sigma in sigmas:
        group = None
        for piece_sigma, leaf, chain in pieces:
            if piece_sigma != sigma:
                continue
            solid = _occ_solid(leaf)
            for part in chain:
                solid = _placed(solid, part)
            group = solid if group is None else group + solid
        groups.append(group)
    regions = []
    for k, (sigma, group) in enumerate(zip(sigmas, groups, strict=True)):
        for later in groups[k + 1 :]:
            group = group - later
        regions.append(("body" if k == 0 else f"body{k}", sigma, group))
    return regions


def _placed(solid, part: dict):
    from netgen import occ

    roll, pitch, yaw = part["rpy_deg"]
    origin = occ.Pnt(0, 0, 0)
    for axis, angle in ((occ.X, roll), (occ.Y, pitch), (occ.Z, yaw)):
        if angle != 0.0:
            solid = solid.Rotate(occ.Axis(origin, axis), angle)
    return solid.Move(tuple(part["offset"]))


#: A conducting insert is meshed to resolve its skin: elements of at most delta divided by this
#: (a third: chosen from the conducting permeable sphere's convergence against its closed form,
#: on the docs' Meshes page, where half was not enough); one that would need more than MAX_SKIN_ELEMENTS
#: tetrahedra so is refused (``_skin_element_size``).
SKIN_ELEMENTS_PER_DEPTH = 3.0
MAX_SKIN_ELEMENTS = 200_000


def skin_depth(omega: float, mu_r: float, conductivity: float) -> float:
    """delta = sqrt(2 / (w mu0 mu_r sigma)), m."""
    return float(np.sqrt(2.0 / (omega * MU0 * mu_r * conductivity)))


def _skin_element_size(name: str, insert: dict, omega: float) -> float:
    """The element size that resolves a conducting insert's skin (``SKIN_ELEMENTS_PER_DEPTH``); ValueError naming the
    insert and delta when that many elements (a regular tetrahedron of edge h holds h^3 / (6 sqrt 2))
    exceed ``MAX_SKIN_ELEMENTS``."""
    delta = skin_depth(omega, insert["mu_r"], insert["conductivity"])
    size = delta / SKIN_ELEMENTS_PER_DEPTH
    count = shapes.volume(insert["shape"]) / (size**3 / (6.0 * np.sqrt(2.0)))
    if count > MAX_SKIN_ELEMENTS:
        raise ValueError(
            f"{name}: its skin depth delta = {delta * 1e3:.3g} mm (sigma {insert['conductivity']:.3g} "
            f"S/m, mu_r {insert['mu_r']:.3g}) needs elements of {size * 1e3:.3g} mm, "
            f"about {count:.3g} in the insert (more than the {MAX_SKIN_ELEMENTS} the FEM takes); "
            "lower its conductivity or make it smaller"
        )
    return size


#: Thin walls carry in-plane currents: flat elements of about this many wall thicknesses resolve
#: them (a finer rule fills the cavity with small elements: 387k dofs for the library box).
WALL_ELEMENT_THICKNESSES = 6.0


def _features(spec: dict, name: str, inserts: bool = False) -> list[tuple[float, str, bool]]:
    """The dimensions of the normalised ``spec`` that can be thin (with ``inserts``: its inserts'
    and its parts' inserts' too), by kind: (size m, the field that sets it, a wall).  A wall (a
    shell's, an open box's) is its thickness; a mesh's is its mean thickness 2 V / A (a plate's
    thickness, a third of a cube's side); an assembly's are its parts'."""
    features = _own_features(spec, name, inserts)
    if inserts:
        features += [
            feature
            for k, insert in enumerate(spec.get("inserts", []))
            for feature in _features(insert["shape"], f"{name}.inserts[{k}].shape", True)
        ]
    return features


def _own_features(spec: dict, name: str, inserts: bool) -> list[tuple[float, str, bool]]:
    """``_features`` of the conductor itself (its parts' with their inserts when ``inserts``)."""
    kind = spec["kind"]
    if kind == "sphere":
        features = [(2.0 * spec["radius"], f"{name}.radius", False)]
        if spec.get("inner_radius", 0.0) > 0.0:  # a shell: its wall
            wall = spec["radius"] - spec["inner_radius"]
            features.append((wall, f"{name}.inner_radius", True))
        return features
    if kind == "box":
        return [(size, f"{name}.size[{k}]", False) for k, size in enumerate(spec["size"])]
    if kind == "cylinder":
        return [
            (2.0 * spec["radius"], f"{name}.radius", False),
            (spec["length"], f"{name}.length", False),
        ]
    if kind == "open_box":
        return [(spec["wall_thickness"], f"{name}.wall_thickness", True)]
    if kind == "square_frame":
        return [
            (spec["bar_width"], f"{name}.bar_width", False),
            (spec["bar_height"], f"{name}.bar_height", False),
        ]
    if kind == "mesh":
        geometry = shapes.mesh_geometry(spec)
        return [(2.0 * geometry.volume / geometry.area, f"{name}.file", False)]
    return [
        feature
        for k, part in enumerate(spec["parts"])
        for feature in _features(part["shape"], f"{name}.parts[{k}].shape", inserts)
    ]


def _element_feature(spec: dict) -> float:
    """The size the mesher's elements follow (x ``MeshParameters.feature_h``) in the conductor of
    ``spec`` (inserts not included): its thinnest feature, a wall counted as
    ``WALL_ELEMENT_THICKNESSES`` thicknesses."""
    return min(
        size * (WALL_ELEMENT_THICKNESSES if wall else 1.0)
        for size, _, wall in _features(spec, "shape")
    )


#: The thinnest feature (bar, wall, sphere, ...) the mesh resolves, as a share of the bounding
#: radius ell: the elements along a thin wall or bar number ~ (ell / feature)^2, so a thinner one
#: makes a mesh of hundreds of thousands of unknowns (the library's thinnest wall is ell / 40).
MIN_FEATURE_SHARE = 1.0 / 100.0


def thinnest_feature(spec: dict, name: str = "shape") -> tuple[float, str]:
    """(size m, the field that sets it) of the thinnest feature of the normalised ``spec``, its
    inserts (of any kind) and its parts' inserts included; the first named on a tie."""
    size, field_name, _ = min(_features(spec, name, inserts=True), key=lambda item: item[0])
    return size, field_name


def check_resolvable(spec) -> None:
    """ValueError naming the feature when one is thinner than ``MIN_FEATURE_SHARE`` x ell."""
    spec = shapes.normalize_shape(spec)
    ell = shapes.bounding_radius(spec)
    size, field_name = thinnest_feature(spec)
    floor = MIN_FEATURE_SHARE * ell
    if size < floor:
        raise ValueError(
            f"{field_name}: {size * 1e3:.3g} mm is thinner than the FEM mesh resolves for an "
            f"object of bounding radius {ell * 1e3:.3g} mm (at least {floor * 1e3:.3g} mm, "
            f"fem.MIN_FEATURE_SHARE x ell); thicken it or model the object without it"
        )


class Solver:
    """One mesh and one factorised system for an object at one frequency."""

    def __init__(
        self, shape, conductivity, frequency_hz, mesh=DEFAULT_MESH, *, progress=None, inverse=None
    ):
        import ngsolve as ng
        from netgen import occ

        self._ng = ng
        self.shape = shapes.normalize_shape(shape)
        self.sigma = float(conductivity)
        self.frequency_hz = float(frequency_hz)
        self.omega = 2.0 * np.pi * self.frequency_hz
        self.params = mesh
        self.scale = shapes.bounding_radius(self.shape)
        self._progress = progress or (lambda message: None)
        t0 = time.perf_counter()
        self._report("meshing")

        ell = self.scale
        conductor_spec = {k: v for k, v in self.shape.items() if k != "inserts"}
        body_h = min(mesh.body_h * ell, mesh.feature_h * _element_feature(conductor_spec))
        regions = _conductor_regions(conductor_spec, self.sigma)
        inserts = []
        self.mu_r = []
        conducting_iron = {}
        for k, insert in enumerate(self.shape.get("inserts", [])):
            piece = _placed(_occ_solid(insert["shape"]), insert)
            regions = [(name, sigma, solid - piece) for name, sigma, solid in regions]
            piece.mat(f"iron{k}")
            piece.maxh = min(body_h, mesh.feature_h * _element_feature(insert["shape"]))
            if insert["conductivity"] > 0.0:
                piece.maxh = min(
                    piece.maxh, _skin_element_size(f"shape.inserts[{k}]", insert, self.omega)
                )
                conducting_iron[f"iron{k}"] = insert["conductivity"]
            inserts.append(piece)
            self.mu_r.append(insert["mu_r"])
        bodies = []
        for name, _, solid in regions:
            solid.mat(name)
            solid.maxh = body_h
            bodies.append(solid)
        #: The conductors' regions (a regex of their names: conducting inserts too) and each one's
        #: conductivity.
        self._sigma_values = {name: sigma for name, sigma, _ in regions} | conducting_iron
        self._conductor = "|".join(self._sigma_values)
        half = mesh.box * ell
        box = occ.Box(occ.Pnt(-half, -half, -half), occ.Pnt(half, half, half))
        box.faces.name = "outer"
        solids = []
        if mesh.stress_shell:
            # The Maxwell-stress shell as its own region, so its integrals skip the rest.
            r1, r2 = (factor * ell for factor in mesh.shell)
            inner = occ.Sphere(occ.Pnt(0, 0, 0), r1)
            outer = occ.Sphere(occ.Pnt(0, 0, 0), r2)
            shell = outer - inner
            shell.mat("shell")
            shell.maxh = 0.5 * (r2 - r1)
            far = box - outer
            far.mat("air")
            far.maxh = mesh.air_h * ell
            air = inner
            solids += [far, shell]
        else:
            air = box
        for piece in [*bodies, *inserts]:
            air = air - piece
        air.mat("air")
        air.maxh = mesh.air_h * ell
        geometry = occ.OCCGeometry(occ.Glue([*solids, air, *bodies, *inserts]))
        ngmesh = geometry.GenerateMesh(maxh=mesh.air_h * ell, grading=mesh.grading)
        self.mesh = ng.Mesh(ngmesh)
        self.mesh.Curve(mesh.curve)
        self.iron = "|".join(f"iron{k}" for k in range(len(inserts)))
        nu0 = 1.0 / MU0
        nu_values = {f"iron{k}": nu0 / mu_r for k, mu_r in enumerate(self.mu_r)}
        nu = self.mesh.MaterialCF(nu_values, default=nu0)
        # One coefficient over all conductors: touching regions of different sigma share their
        # faces' tangential dofs, so the current flows from one into the other.
        sigma_cf = self.mesh.MaterialCF(self._sigma_values, default=0.0)
        eps = self.mesh.MaterialCF({name: 0.0 for name in self._sigma_values}, default=1e-6 * nu0)
        self._sigma_cf = sigma_cf
        # High-order gradients only in the conductors (their electric scalar potential); the air
        # needs none (the regularisation keeps its lowest-order gradients in check).
        gradient_domains = [name in self._sigma_values for name in self.mesh.GetMaterials()]
        self.fes = ng.HCurl(
            self.mesh,
            order=mesh.order,
            dirichlet="outer",
            complex=True,
            gradientdomains=gradient_domains,
        )
        u, v = self.fes.TnT()
        a = ng.BilinearForm(self.fes, symmetric=True)
        a += nu * ng.curl(u) * ng.curl(v) * ng.dx
        a += (1j * self.omega * sigma_cf + eps) * u * v * ng.dx
        self._report(
            f"mesh: {self.mesh.ne} elements, {self.fes.ndof} dofs, body h {body_h * 1e3:.1f} mm; "
            "factorising"
        )
        inverse = inverse or SPARSE_SOLVER
        if inverse == "bddc":
            pre = ng.Preconditioner(a, "bddc")
        with _tasks(ng):
            a.Assemble()
            if inverse == "bddc":
                self._inverse = ng.solvers.CGSolver(
                    a.mat, pre.mat, tol=1e-9, maxiter=2000, conjugate=False
                )
            else:
                self._inverse = a.mat.Inverse(self.fes.FreeDofs(), inverse=inverse)
        self._u, self._v = u, v
        self._nu = nu
        self._nu0 = nu0
        self.setup_seconds = time.perf_counter() - t0
        self._report(f"assembled and factorised in {self.setup_seconds:.1f} s")

    def _report(self, message: str, step: tuple[int, int] | None = None) -> None:
        """A stage (or the ``step`` = (done, total) of the basis fields) to the progress: a
        ``ProgressLine`` draws its bar, any other callable gets the message."""
        if isinstance(self._progress, ProgressLine):
            if step is None:
                self._progress.stage(message)
            else:
                self._progress.step(*step, message)
        else:
            self._progress(message)

    # -- coefficient functions of the analytic fields --
    def _basis_cf(self, degree: int):
        """Lists of ngsolve CFs (b_l, a_l) for l of degrees 1..degree."""
        ng = self._ng
        X = ng.CF((ng.x, ng.y, ng.z))
        xs = (ng.x / self.scale, ng.y / self.scale, ng.z / self.scale)
        fields, potentials = [], []
        powers = [[ng.CF(1.0)] for _ in range(3)]
        for n in range(1, degree + 1):
            for axis in range(3):
                while len(powers[axis]) < n:
                    powers[axis].append(powers[axis][-1] * xs[axis])
            monos = [
                powers[0][i] * powers[1][j] * powers[2][k] if n > 1 else ng.CF(1.0)
                for (i, j, k) in _monomials(n - 1)
            ]
            for row in _gradient_coefficients(n):
                comps = []
                for axis in range(3):
                    terms = [c * mono for c, mono in zip(row[axis], monos, strict=True) if c != 0.0]
                    comps.append(sum(terms[1:], terms[0]) if terms else ng.CF(0.0))
                b = ng.CF(tuple(comps))
                fields.append(b)
                potentials.append(ng.Cross(b, X) / (n + 1))
        return fields, potentials

    def _solve(self, a_ext, b_ext):
        """A_r for an external field (a_ext, b_ext): returns the GridFunction."""
        ng = self._ng
        v = self._v
        f = ng.LinearForm(self.fes)
        f += (
            -1j
            * self.omega
            * self._sigma_cf
            * a_ext
            * v
            * ng.dx(definedon=self.mesh.Materials(self._conductor))
        )
        if self.iron:
            f += (
                -(self._nu - self._nu0)
                * b_ext
                * ng.curl(v)
                * ng.dx(definedon=self.mesh.Materials(self.iron))
            )
        gf = ng.GridFunction(self.fes)
        with _tasks(ng):
            f.Assemble()
            gf.vec.data = self._inverse * f.vec
        return gf

    @functools.cached_property
    def _quadrature(self) -> dict:
        """Integration points (mapped, positions (P, 3), weights (P,)) of the conductor and of the
        inserts: the wrench integrals are sums over them (numpy)."""
        ng = self._ng
        rule = ng.IntegrationRule(ng.ET.TET, QUADRATURE_ORDER)
        reference = np.array(rule.weights)
        jacobian = ng.specialcf.JacobianMatrix(3)
        X = ng.CF((ng.x, ng.y, ng.z))
        out = {}
        for name, region in (("body", self._conductor), ("iron", self.iron)):
            if not region:
                continue
            mips = self.mesh.MapToAllElements(rule, self.mesh.Materials(region))
            det = np.abs(np.linalg.det(np.asarray(jacobian(mips)).reshape(-1, 3, 3)))
            weights = np.tile(reference, len(mips) // len(reference)) * det
            out[name] = (mips, np.asarray(X(mips)), weights)
        out["sigma"] = np.asarray(self._sigma_cf(out["body"][0])).reshape(-1)
        if self.iron:
            mips = out["iron"][0]
            out["nu_iron"] = np.asarray(self._nu(mips)).reshape(-1)
        return out

    def _fields_at(self, gf, region: str, chunk: slice):
        """The reaction at a chunk of integration points: A_r (conductor) or curl A_r (iron)."""
        ng = self._ng
        mips = self._quadrature[region][0][chunk]
        cf = gf if region == "body" else ng.curl(gf)
        return np.asarray(cf(mips)).reshape(-1, 3)

    @staticmethod
    def _chunks(count: int):
        return [slice(i, min(i + _CHUNK, count)) for i in range(0, count, _CHUNK)]

    def basis_forms(self, degree: int):
        """(force (3, N, N), torque (3, N, N), loss (N, N)) of the polynomial basis, F_kl of the
        module docstring (not yet Hermitian), one back-substitution per field."""
        ng = self._ng
        fields, potentials = self._basis_cf(degree)
        n = len(fields)
        gf = ng.GridFunction(self.fes)
        solutions = np.zeros((n, self.fes.ndof), dtype=complex)
        self._report(f"basis field 0/{n}", step=(0, n))
        for k in range(n):
            solutions[k] = self._solve(potentials[k], fields[k]).vec.FV().NumPy()
            self._report(f"basis field {k + 1}/{n} solved", step=(k + 1, n))
        force = np.zeros((3, n, n), dtype=complex)
        torque = np.zeros_like(force)
        loss = np.zeros((n, n), dtype=complex)
        quadrature = self._quadrature
        _, points, weights = quadrature["body"]
        for chunk in self._chunks(len(points)):
            x, w = points[chunk], weights[chunk]
            sigma = quadrature["sigma"][chunk]
            b = basis_fields(x, degree, self.scale)  # (C, N, 3)
            a = basis_potentials(x, degree, self.scale, fields=b)
            current = np.empty((n, len(x), 3), dtype=complex)
            for k in range(n):
                gf.vec.FV().NumPy()[:] = solutions[k]
                current[k] = (
                    -1j
                    * self.omega
                    * sigma[:, None]
                    * (self._fields_at(gf, "body", chunk) + a[:, k])
                )
            f, t, q = _current_forms(current, b, x, w, resistivity=1.0 / sigma)
            force += f
            torque += t
            loss += q
        if self.iron:
            _, points, weights = quadrature["iron"]
            for chunk in self._chunks(len(points)):
                x, w = points[chunk], weights[chunk]
                b = basis_fields(x, degree, self.scale)
                grad = basis_gradients(x, degree, self.scale)
                factor = (self._nu0 - quadrature["nu_iron"][chunk])[None, :, None]
                magnetisation = np.empty((n, len(x), 3), dtype=complex)
                for k in range(n):
                    gf.vec.FV().NumPy()[:] = solutions[k]
                    magnetisation[k] = factor[0] * (self._fields_at(gf, "iron", chunk) + b[:, k])
                f, t = _magnetisation_forms(magnetisation, b, grad, x, w)
                force += f
                torque += t
        self._report(f"quadratic forms of {n} basis fields integrated")
        return force, torque, loss

    def response(self, degree: int, *, forms=None, fit_points_=None) -> Response:
        """The response to fields of degree <= L, fitted over the object (module docstring).

        ``forms``: the ``basis_forms`` of a degree >= L (the lower-degree blocks are reused).
        """
        ng = self._ng
        t0 = time.perf_counter()
        forms = self.basis_forms(degree) if forms is None else forms
        n = basis_size(degree)
        force, torque, loss = (
            forms[0][:, :n, :n],
            forms[1][:, :n, :n],
            forms[2][:n, :n],
        )
        points = fit_points(self.shape, fit_count(degree)) if fit_points_ is None else fit_points_
        modes = fit_modes(points, degree, self.scale)
        transform = lambda f: _hermitian_part(modes.T @ f @ modes)  # noqa: E731
        seconds = time.perf_counter() - t0
        metadata = {
            "shape": shapes.content_form(self.shape),
            "conductivity": self.sigma,
            "mesh": self.params.key(),
            "elements": int(self.mesh.ne),
            "dofs": int(self.fes.ndof),
            "setup_seconds": round(self.setup_seconds, 2),
            "solve_seconds": round(seconds, 2),
            "basis_fields": n,
            "modes": int(modes.shape[1]),
            "fit_points": len(points),
            "code": CODE_VERSION,
            "ngsolve": ng.__version__,
        }
        return Response(
            np.stack([transform(f) for f in force]),
            np.stack([transform(f) for f in torque]),
            transform(loss),
            degree,
            self.scale,
            self.frequency_hz,
            metadata,
            points,
            modes,
        )

    def _shell_weight(self):
        """(n_hat CF, |grad chi| CF): the smooth cutoff's gradient on the stress shell."""
        ng = self._ng
        r1, r2 = (s * self.scale for s in self.params.shell)
        r = ng.sqrt(ng.x**2 + ng.y**2 + ng.z**2)
        width = r2 - r1
        bump = np.pi / (2.0 * width) * ng.sin(np.pi * (r - r1) / width)
        weight = ng.IfPos(r - r1, ng.IfPos(r2 - r, bump, 0.0), 0.0)
        normal = ng.CF((ng.x, ng.y, ng.z)) / r
        return normal, weight

    def _shell_region(self) -> dict:
        """Integrate's keywords for the stress shell: its own region when the mesh has one."""
        keywords = {"order": 2 * self.params.order + 2}
        if "shell" in self.mesh.GetMaterials():
            keywords["definedon"] = self.mesh.Materials("shell")
        return keywords

    def _dipole_cf(self, source_positions, dipole_phasors):
        """ngsolve CFs (A, B, conj B) of point dipoles (body frame)."""
        ng = self._ng
        X = ng.CF((ng.x, ng.y, ng.z))
        a_ext = ng.CF((0.0, 0.0, 0.0))
        b_re = ng.CF((0.0, 0.0, 0.0))
        b_im = ng.CF((0.0, 0.0, 0.0))
        for position, moment in zip(source_positions, dipole_phasors, strict=True):
            d = X - ng.CF(tuple(position))
            r2 = d * d
            r3 = r2 * ng.sqrt(r2)
            for part, sink in ((moment.real, "re"), (moment.imag, "im")):
                mm = ng.CF(tuple(part))
                field_cf = MU0 / (4 * np.pi) * (3.0 * d * (mm * d) / (r2 * r3) - mm / r3)
                if sink == "re":
                    b_re = b_re + field_cf
                    a_ext = a_ext + MU0 / (4 * np.pi) * ng.Cross(mm, d) / r3
                else:
                    b_im = b_im + field_cf
                    a_ext = a_ext + 1j * MU0 / (4 * np.pi) * ng.Cross(mm, d) / r3
        return a_ext, b_re + 1j * b_im, b_re - 1j * b_im

    def direct_wrench(
        self, source_positions, dipole_phasors, *, method: str = "volume"
    ) -> np.ndarray:
        """(6,) body-frame [f, tau about the origin] in the point dipoles' actual field (no fit).

        ``method``: "volume" (J x B in the conductor + the Kelvin force on the magnetisation, the
        same integrals and points as the response) or "stress" (the Maxwell stress of the total
        field on a shell 1.25-2 ell in air; the sources must lie outside it).
        """
        ng = self._ng
        s = np.asarray(source_positions, dtype=float).reshape(-1, 3)
        m = np.asarray(dipole_phasors, dtype=complex).reshape(-1, 3)
        a_ext, b_ext, b_conj = self._dipole_cf(s, m)
        gf = self._solve(a_ext, b_ext)
        if method == "stress":
            X = ng.CF((ng.x, ng.y, ng.z))
            normal, weight = self._shell_weight()
            br = ng.curl(gf)
            t = (br * (b_conj * normal) + b_conj * (br * normal) - (br * b_conj) * normal) / MU0
            cf = ng.CF((weight * t, weight * ng.Cross(X, t)))
            with _tasks(ng):
                values = ng.Integrate(cf, self.mesh, **self._shell_region())
            return 0.5 * np.real(np.asarray(values, dtype=complex))
        if method != "volume":
            raise ValueError(f"method: must be 'volume' or 'stress' (got {method!r})")
        return self._volume_wrench_and_loss(gf, s, m)[0]

    def direct_wrench_and_loss(self, source_positions, dipole_phasors) -> tuple[np.ndarray, float]:
        """``direct_wrench`` (method "volume") and the time-averaged Joule loss
        1/2 int |J|^2 / sigma (W) of the same solve, for the energy balance."""
        s = np.asarray(source_positions, dtype=float).reshape(-1, 3)
        m = np.asarray(dipole_phasors, dtype=complex).reshape(-1, 3)
        a_ext, b_ext, _ = self._dipole_cf(s, m)
        return self._volume_wrench_and_loss(self._solve(a_ext, b_ext), s, m)

    def _volume_wrench_and_loss(self, gf, s, m) -> tuple[np.ndarray, float]:
        quadrature = self._quadrature
        total = np.zeros(6)
        joule = 0.0
        _, points, weights = quadrature["body"]
        for chunk in self._chunks(len(points)):
            x, w = points[chunk], weights[chunk]
            b, a = dipole_fields(x, s, m)
            sigma = quadrature["sigma"][chunk]
            current = -1j * self.omega * sigma[:, None] * (self._fields_at(gf, "body", chunk) + a)
            f, t, loss = _current_forms(current[None], b[:, None, :], x, w, 1.0 / sigma)
            total += 0.5 * np.real(np.concatenate([f[:, 0, 0], t[:, 0, 0]]))
            joule += 0.5 * float(np.real(loss[0, 0]))
        if self.iron:
            _, points, weights = quadrature["iron"]
            for chunk in self._chunks(len(points)):
                x, w = points[chunk], weights[chunk]
                b, _, grad = dipole_fields(x, s, m, gradient=True)
                factor = (self._nu0 - quadrature["nu_iron"][chunk])[:, None]
                magnetisation = factor * (self._fields_at(gf, "iron", chunk) + b)
                f, t = _magnetisation_forms(magnetisation[None], b[:, None], grad[:, None], x, w)
                total += 0.5 * np.real(np.concatenate([f[:, 0, 0], t[:, 0, 0]]))
        return total, joule


def _current_forms(current, fields, x, w, resistivity=None):
    """Sums over points of J_k x conj(b_l), x x (J_k x conj(b_l)) (3, K, L) and J_k . conj(J_l) / sigma
    (K, K): current (K, P, 3) complex, fields (P, L, 3) (complex for a direct solve), x (P, 3),
    ``resistivity`` 1 / sigma (P,) (None: 1)."""
    jw = current * w[None, :, None]
    bc = np.conj(np.moveaxis(fields, 1, 0))  # (L, P, 3)
    force = np.empty((3, current.shape[0], bc.shape[0]), dtype=complex)
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        force[i] = jw[:, :, j] @ bc[:, :, k].T - jw[:, :, k] @ bc[:, :, j].T
    # x x (J x b) = J (x . b) - b (x . J)
    xb = np.einsum("pi,lpi->lp", x, bc)
    xj = np.einsum("pi,kpi->kp", x, jw)
    torque = np.stack([jw[:, :, i] @ xb.T - xj @ bc[:, :, i].T for i in range(3)])
    jr = jw if resistivity is None else jw * np.asarray(resistivity)[None, :, None]
    loss = sum(jr[:, :, i] @ np.conj(current[:, :, i]).T for i in range(3))
    return force, torque, loss


def _contract_points(mw, g):
    """sum_{p, j} mw[k, p, j] g[p, l, i, j] as (i, k, l): one matrix product over the points and
    the component (``einsum("kpj,plij->ikl")``, which does not use BLAS)."""
    count, points, _ = mw.shape
    modes = g.shape[1]
    left = mw.reshape(count, points * 3)
    right = np.ascontiguousarray(np.transpose(g, (0, 3, 1, 2))).reshape(points * 3, modes * 3)
    return np.moveaxis((left @ right).reshape(count, modes, 3), 2, 0)


def _magnetisation_forms(magnetisation, fields, gradients, x, w):
    """Sums over points of conj(grad b_l) M_k and x x (conj(grad b_l) M_k) + M_k x conj(b_l),
    (3, K, L): magnetisation (K, P, 3), fields (P, L, 3), gradients (P, L, 3, 3) d_j b_i."""
    mw = magnetisation * w[None, :, None]
    g = np.conj(gradients)
    bc = np.conj(fields)
    force = _contract_points(mw, g)
    # x x (G M): (x x G)_{i j} = eps_ipq x_p G_qj
    xg = np.cross(x[:, None, :, None], g, axis=2)
    torque = _contract_points(mw, xg)
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        torque[i] += mw[:, :, j] @ bc[:, :, k] - mw[:, :, k] @ bc[:, :, j]
    return force, torque


# ---------------------------------------------------------------------------------------------
# The shipped world objects

#: Basis degree L of the shipped responses by bounding radius ell (error against L:
#: analysis/beyond/fem_responses.py): the fit over the conductor must hold for sources ~0.1 m away.
WORLD_DEGREES = ((0.035, 6), (0.055, 8), (0.065, 10), (float("inf"), 12))
#: The world refuses a field whose fit residual over the conductor exceeds the object's limit
#: (``FitError``), at most this.
FIT_RESIDUAL_LIMIT = 0.02
#: Per shipped object: 3 % over the largest wrench error per unit fit residual measured for
#: sources close to it (fitted against direct solves on the same mesh, 1.06-1.6 bounding radii
#: along 26 directions: analysis/beyond/close_sources.py, whose record a test holds these to),
#: rounded down, capped at ``FIT_RESIDUAL_LIMIT``: every measured case they answer is within 3 %.
FIT_RESIDUAL_LIMITS = {
    "aluminum_box": 0.014,
    "aluminum_box_iron_12g": 0.0037,
    "aluminum_box_iron_40g": 0.010,
    "aluminum_box_iron_40g_conducting": 0.010,
    "aluminum_cylinder": 0.02,
    "aluminum_extrusions": 0.015,
    "aluminum_structure": 0.02,
    "copper_cuboid": 0.02,
    "copper_scrap": 0.017,
}
#: Other objects: the smallest measured limit of the conductors, and of the objects with iron
#: inserts (the magnetisation force answers the field's gradient, which the fit misses more).
CONDUCTOR_FIT_RESIDUAL_LIMIT = 0.014
INSERT_FIT_RESIDUAL_LIMIT = 0.0037


def fit_residual_limit(shape, name: str | None = None) -> float:
    """The fit residual above which the world refuses an object's wrench (``FitError``):
    ``FIT_RESIDUAL_LIMITS[name]`` for a measured library object, else the default of its kind."""
    if name in FIT_RESIDUAL_LIMITS:
        return FIT_RESIDUAL_LIMITS[name]
    if shapes.normalize_shape(shape).get("inserts"):
        return INSERT_FIT_RESIDUAL_LIMIT
    return CONDUCTOR_FIT_RESIDUAL_LIMIT


def world_degree(shape) -> int:
    """The basis degree the world uses for ``shape`` (``WORLD_DEGREES``)."""
    radius = shapes.bounding_radius(shapes.normalize_shape(shape))
    return next(degree for limit, degree in WORLD_DEGREES if radius <= limit)


def library_conductor(name: str):
    """(shape, conductivity) of a library object (``object_library.library_shape_names()``), or None."""
    from eddy_drake.physics import objects

    key = str(name).replace("aluminium", "aluminum")
    if key not in object_library.library_shape_names():
        return None
    return object_library.library_shape(key), objects.material(
        object_library.library_material(key)
    ).conductivity


def is_shipped(shape, conductivity, frequency_hz: float = DEFAULT_FREQUENCY_HZ) -> bool:
    """Whether the package ships the world's response of this object at this frequency."""
    degree = world_degree(shape)
    return response_path_for_shipping(
        shape, conductivity, frequency_hz, degree, DEFAULT_MESH
    ).exists()


def _shaped(array: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``array`` reshaped to ``shape`` (a view), skipping the call when it already is."""
    return array if array.shape == shape else array.reshape(shape)


class WorldObject:
    """The simulated world's wrench on one FEM object from rotating-dipole commands.

    Responses are loaded (shipped files, then the cache) per frequency on first use; a frequency
    without a response is computed with NGSolve, with a progress bar on a terminal
    (``FemUnavailableError`` says how to install it when missing).
    """

    def __init__(
        self,
        shape,
        conductivity: float,
        *,
        degree: int | None = None,
        mesh=DEFAULT_MESH,
        name: str | None = None,
        residual_limit: float | None = None,
    ):
        self.shape = shapes.normalize_shape(shape)
        degree = world_degree(self.shape) if degree is None else degree
        # The frequency comes with each query (``response_at``): only sigma and the degree are checked.
        self.conductivity, _, self.degree = _check_inputs(
            conductivity, DEFAULT_FREQUENCY_HZ, degree
        )
        self.mesh = mesh
        self.scale = shapes.bounding_radius(self.shape)
        self.name = name or f"{self.shape['kind']} (sigma {self.conductivity:.3g} S/m)"
        self.residual_limit = (
            fit_residual_limit(self.shape, name) if residual_limit is None else residual_limit
        )
        self.last_residual = 0.0
        self._responses: dict[float, Response] = {}

    def response_at(self, frequency_hz: float) -> Response:
        key = round(float(frequency_hz), 9)
        if key not in self._responses:
            self._responses[key] = response(
                self.shape,
                self.conductivity,
                frequency_hz=key,
                degree=self.degree,
                mesh=self.mesh,
                name=self.name,
            )
        return self._responses[key]

    def wrench(self, body_position, body_rotation, source_positions, dipole_phasors, frequency_hz):
        """(6,) world-frame [f, tau] about the body origin from phasors at one frequency.

        A source closer to the body origin than 1.05 x its bounding radius (where no real source
        fits) is moved out radially to that distance.  Raises ``FitError`` (naming the object and
        the source's distance) when the sources' field cannot be fitted over the conductor within
        its ``residual_limit`` (``fit_residual_limit``): a point dipole that close to the body is
        outside what the response represents (and, within centimetres of a real coil, outside
        what a point dipole means).
        """
        result = np.empty(6)
        residual, nearest = self.response_at(frequency_hz).compiled_wrench(
            body_position,
            body_rotation,
            source_positions,
            dipole_phasors,
            1.05 * self.scale,
            result,
        )
        self._check_fit(residual, nearest)
        return result

    def commands_wrench(self, body_position, body_rotation, source_positions, commands):
        """(6,) world-frame [f, tau] of rotating sources, each on its own (the driver activates
        one at a time), summed: ``commands`` (S x 5,) rows [m, omega_hat (3), frequency_hz] of the
        sources at ``source_positions`` (S, 3), m > 0 active; ``wrench`` of each source's
        phasor (``phasors_from_rotating``) in one compiled pass per frequency, the frequencies
        in increasing order (``fem_kernels.commands_wrench``), with the same floor and
        ``FitError``."""
        from eddy_drake.physics import fem_kernels

        # Reshaped only when needed: this runs at every evaluation of the world.
        position = _shaped(kernel_array(body_position), (3,))
        rotation = _shaped(kernel_array(body_rotation), (3, 3))
        positions = kernel_array(source_positions)
        if positions.ndim != 2:
            positions = positions.reshape(-1, 3)
        commands = kernel_array(commands)
        if commands.ndim != 1:
            commands = commands.reshape(-1)
        if positions.shape[0] * DIPOLE_COMMAND_WIDTH != commands.shape[0]:
            raise ValueError(
                f"commands: {commands.shape[0]} values for {positions.shape[0]} sources (each "
                f"source takes {DIPOLE_COMMAND_WIDTH}: m, omega_hat, frequency_hz)"
            )
        total = np.zeros(6)
        found, frequency = fem_kernels.next_frequency(commands, -np.inf)
        while found:
            points, projector, forms = self.response_at(frequency).compiled_arrays()
            residual, nearest, found, frequency = fem_kernels.commands_wrench(
                position,
                rotation,
                positions,
                commands,
                frequency,
                points,
                projector,
                forms,
                1.05 * self.scale,
                self.residual_limit,
                total,
            )
            self._check_fit(residual, nearest)
        return total

    def _check_fit(self, residual: float, nearest: float) -> None:
        self.last_residual = residual
        if residual > self.residual_limit:
            raise FitError(
                f"object {self.name}: a source {nearest:.3f} m from the body origin "
                f"(bounding radius {self.scale:.3f} m) makes a field the FEM response fits only to "
                f"{100 * residual:.1f} % over the conductor (limit "
                f"{100 * self.residual_limit:.2g} %): the world's wrench would be wrong; keep the "
                "object farther from the sources (or pass a residual_limit knowingly)"
            )
