"""Arbitrary conductors by finite elements (NGSolve): a linear response to external fields, cached.

The object (``shapes`` spec + conductivity, optionally ferromagnetic inserts) sits in a
quasi-static external field that is source-free near it, so B_ext = grad Phi with Phi harmonic.
Near the body origin Phi is expanded in regular solid harmonics, B_ext(x) = sum_l c_l b_l(x) with
b_l(x) = (grad h_l)(x / ell), h_l real harmonic homogeneous polynomials of degree n = 1..L+1
(orthonormal on the unit sphere), ell the body's bounding radius: n = 1 is the uniform field.
Its vector potential is a_l = b_l x x / (n + 1) (Poincare gauge; curl a_l = b_l for a divergence-free
field homogeneous of degree n - 1).

Per basis field k of degree <= L the reduced-potential eddy-current problem (time-harmonic
e^{j w t}, unknown A_r in H(curl) on a box around the body, A_r = 0 on its faces) is solved:

    int nu curl A_r . curl v + j w int_body sigma A_r . v + eps int_air A_r . v
        = -j w int_body sigma a_k . v - int_iron (nu_iron - nu_0) b_k . curl v,

J_k = -j w sigma (A_r + a_k) in the conductor (the gradient part of the space in the conductor
carries the electric scalar potential; eps = 1e-6 / mu0 regularises the air).  The time-averaged
wrench of the field with coefficients c (phasors, m(t) = Re[M e^{j w t}]) is the quadratic form

    f   = 1/2 Re sum_kl c_k conj(c_l) F_kl,   F_kl = int J_k x b_l dV,
    tau = 1/2 Re sum_kl c_k conj(c_l) T_kl,   T_kl = int x x (J_k x b_l) dV   (about the origin),

with l running one degree higher than k (a force needs the field's gradient; at L = 1 this is
exactly the induced-dipole force (m . grad) B).  The self-field exerts no net force.  With an
iron insert J x B misses the force on the magnetisation, so the wrench is taken from the Maxwell
stress of the total field on a spherical shell in air around the body, written as a volume
integral with a smooth cutoff chi (f = -int T grad chi dV, tau = -int x x (T grad chi) dV): only the
cross term between the reaction field B_r,k = curl A_r,k and b_l remains,
T_kl = (1/mu0) [B_r,k (b_l . n) + b_l (B_r,k . n) - (B_r,k . b_l) n].

A point dipole M at s has Phi = -mu0/(4 pi) M . d / |d|^3, d = x - s; its coefficients are the
projection of Phi on a sphere of radius a < |s| (Gauss product quadrature; Phi's harmonic of degree
n scales as a^n, so c_n = ell^{n-1} a^{-n} <Phi h_n>).  ``direct_wrench`` solves the same problem in
the dipoles' actual field (no expansion) on the same mesh, to measure the truncation.

Responses are cached as .npz under a hash of (shape, sigma, frequency, L, mesh parameters, code
version): first the files shipped in ``eddy_drake/fem_responses``, then the user cache directory
(``EDDY_DRAKE_FEM_CACHE`` or ~/.cache/eddy_drake/fem).  ngsolve is imported only to compute.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eddy_drake import shapes
from eddy_drake.atomic_io import atomic_save_npz

MU0 = 4e-7 * np.pi
#: Bumped whenever the computation changes what a cached response means.
CODE_VERSION = "fem-1"
SHIPPED_DIR = Path(__file__).with_name("fem_responses")

#: Default mesh parameters (see ``MeshParameters``); the tests use a coarser set.
_QUADRATURE_THETA = 16
#: The linear solver: BDDC-preconditioned CG (complex symmetric), or an ngsolve direct solver name.
SPARSE_SOLVER = "sparsecholesky"


@dataclass(frozen=True)
class MeshParameters:
    """Discretisation: HCurl ``order``, element sizes relative to the bounding radius ell.

    ``body_h``: max element size in the conductor and inserts (x ell, capped by ``feature_h`` x the
    thinnest feature), ``air_h``: in the air (x ell), ``box``: the outer box's half-size (x ell),
    ``shell``: the Maxwell-stress shell's radii (x ell).
    """

    order: int = 2
    body_h: float = 0.25
    feature_h: float = 1.0
    air_h: float = 1.5
    box: float = 5.0
    shell: tuple[float, float] = (1.25, 2.0)
    curve: int = 3
    grading: float = 0.7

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
        }


DEFAULT_MESH = MeshParameters()
COARSE_MESH = MeshParameters(order=2, body_h=0.3, feature_h=3.0, air_h=2.5, box=5.0, curve=2)


# ---------------------------------------------------------------------------------------------
# Harmonic basis (numpy)


@functools.lru_cache(maxsize=16)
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
    exps = np.array(_monomials(n))
    return np.prod(points[:, None, :] ** exps[None, :, :], axis=-1)


@functools.lru_cache(maxsize=16)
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
    points, weights = sphere_quadrature()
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


def _gradient_coefficients(n: int) -> np.ndarray:
    """(2n+1, 3, M_{n-1}) monomial coefficients of grad h_nm."""
    basis = harmonic_basis(n)
    lower = {e: k for k, e in enumerate(_monomials(n - 1))}
    out = np.zeros((basis.shape[0], 3, len(lower)))
    for k, (i, j, m) in enumerate(_monomials(n)):
        for axis, p in enumerate((i, j, m)):
            if p >= 1:
                e = [i, j, m]
                e[axis] -= 1
                out[:, axis, lower[tuple(e)]] += p * basis[:, k]
    return out


def basis_fields(points, degree: int, scale: float) -> np.ndarray:
    """(P, N, 3) basis fields b_l(x) = (grad h_l)(x / scale) of degrees 1..degree at points (P, 3)."""
    x = np.asarray(points, dtype=float).reshape(-1, 3) / scale
    out = []
    for n in range(1, degree + 1):
        grad = _gradient_coefficients(n)
        values = _monomial_values(n - 1, x)  # (P, M)
        out.append(np.einsum("pm,kam->pka", values, grad))
    return np.concatenate(out, axis=1)


def dipole_coefficients(source_positions, dipole_phasors, degree: int, scale: float) -> np.ndarray:
    """(N,) complex coefficients c of the point dipoles' field B = sum c_l b_l about the origin.

    Sources at ``source_positions`` (S, 3) with phasors ``dipole_phasors`` (S, 3) complex, both in
    the frame of the expansion; every source must be away from the origin.
    """
    s = np.asarray(source_positions, dtype=float).reshape(-1, 3)
    m = np.asarray(dipole_phasors, dtype=complex).reshape(-1, 3)
    if s.shape != m.shape:
        raise ValueError(
            f"dipole_phasors: expected one phasor per source {s.shape} (got {m.shape})"
        )
    distance = np.sqrt(np.einsum("ij,ij->i", s, s))
    if np.any(distance <= 0.0):
        raise ValueError("source_positions: a source sits at the expansion centre")
    points, weighted, degrees = _projection_table(degree)
    radius = 0.25 * distance  # the degree-n alias is (radius / distance)^(2 n_theta - n)
    x = radius[:, None, None] * points[None, :, :]  # (S, Q, 3)
    d = x - s[:, None, :]
    r2 = np.einsum("sqi,sqi->sq", d, d)
    phi = -MU0 / (4.0 * np.pi) * np.einsum("si,sqi->sq", m, d) / (r2 * np.sqrt(r2))
    factor = scale ** (degrees - 1.0)[None, :] / radius[:, None] ** degrees[None, :]  # (S, N)
    # einsum, not @: a BLAS call on arrays this small costs more than the work (thread start-up).
    return np.einsum("sn,sn->n", factor, np.einsum("sq,qn->sn", phi, weighted))


@functools.lru_cache(maxsize=8)
def _projection_table(degree: int):
    """Quadrature points (Q, 3), weights x basis values (Q, N) and each field's degree (N,)."""
    points, weights = sphere_quadrature()
    tables = [_monomial_values(n, points) @ harmonic_basis(n).T for n in range(1, degree + 1)]
    degrees = np.concatenate([np.full(2 * n + 1, float(n)) for n in range(1, degree + 1)])
    return points, weights[:, None] * np.concatenate(tables, axis=1), degrees


# ---------------------------------------------------------------------------------------------
# The response and its evaluation (numpy)


@dataclass
class Response:
    """The linear response of one object at one frequency: wrench quadratic forms (body frame)."""

    force: np.ndarray  # (3, N_L, N_{L+1}) complex, F_kl
    torque: np.ndarray  # (3, N_L, N_{L+1}) complex, T_kl about the body origin
    loss: np.ndarray  # (N_L, N_L) complex, int J_k . conj(J_l) / sigma (Joule loss 1/2 c^T Q c*)
    degree: int  # L
    scale: float  # ell, m
    frequency_hz: float
    metadata: dict

    def wrench_from_coefficients(self, c) -> np.ndarray:
        """(6,) body-frame [f, tau] for expansion coefficients c (N_{L+1},) complex."""
        c = np.asarray(c, dtype=complex)
        n = self.force.shape[1]
        a, b = c[:n], np.conj(c[: self.force.shape[2]])
        f = 0.5 * np.real(np.einsum("ikl,k,l->i", self.force, a, b))
        t = 0.5 * np.real(np.einsum("ikl,k,l->i", self.torque, a, b))
        return np.concatenate([f, t])

    def joule_loss(self, c) -> float:
        """Time-averaged Joule loss, W, for coefficients c."""
        a = np.asarray(c, dtype=complex)[: self.loss.shape[0]]
        return float(0.5 * np.real(a @ self.loss @ np.conj(a)))

    def truncated(self, degree: int) -> Response:
        """The same response kept to multipole order ``degree`` <= L."""
        if not 1 <= degree <= self.degree:
            raise ValueError(f"degree: must be in 1..{self.degree} (got {degree})")
        n, n1 = basis_size(degree), basis_size(degree + 1)
        return Response(
            self.force[:, :n, :n1],
            self.torque[:, :n, :n1],
            self.loss[:n, :n],
            degree,
            self.scale,
            self.frequency_hz,
            dict(self.metadata),
        )

    def wrench(self, body_position, body_rotation, source_positions, dipole_phasors) -> np.ndarray:
        """(6,) [f, tau about the body origin], world frame, from point dipoles (world frame)."""
        rotation = np.asarray(body_rotation, dtype=float).reshape(3, 3)
        lever = np.asarray(source_positions, dtype=float).reshape(-1, 3) - body_position
        s = np.einsum("si,ij->sj", lever, rotation)
        m = np.einsum(
            "si,ij->sj", np.asarray(dipole_phasors, dtype=complex).reshape(-1, 3), rotation
        )
        c = dipole_coefficients(s, m, self.degree + 1, self.scale)
        body = self.wrench_from_coefficients(c).reshape(2, 3)
        return np.einsum("ij,kj->ki", rotation, body).reshape(6)


def _cache_key(shape, conductivity, frequency_hz, degree, mesh: MeshParameters) -> str:
    payload = {
        "shape": shapes.normalize_shape(shape),
        "conductivity": float(conductivity),
        "frequency_hz": float(frequency_hz),
        "degree": int(degree),
        "mesh": mesh.key(),
        "code": CODE_VERSION,
    }
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def cache_dir() -> Path:
    return Path(
        os.environ.get("EDDY_DRAKE_FEM_CACHE", Path.home() / ".cache" / "eddy_drake" / "fem")
    )


def _save(path: Path, response: Response) -> None:
    atomic_save_npz(
        path,
        force=response.force,
        torque=response.torque,
        loss=response.loss,
        degree=np.array(response.degree),
        scale=np.array(response.scale),
        frequency_hz=np.array(response.frequency_hz),
        metadata=np.array(json.dumps(response.metadata, sort_keys=True)),
    )


def load_response(path) -> Response:
    with np.load(path, allow_pickle=False) as data:
        return Response(
            data["force"],
            data["torque"],
            data["loss"],
            int(data["degree"]),
            float(data["scale"]),
            float(data["frequency_hz"]),
            json.loads(str(data["metadata"])),
        )


def _check_inputs(conductivity, frequency_hz, degree):
    sigma = float(conductivity)
    if not np.isfinite(sigma) or sigma <= 0.0:
        raise ValueError(f"conductivity: must be a positive number (got {conductivity!r})")
    f = float(frequency_hz)
    if not np.isfinite(f) or f <= 0.0:
        raise ValueError(f"frequency_hz: must be a positive number (got {frequency_hz!r})")
    if int(degree) != degree or not 1 <= int(degree) <= 6:
        raise ValueError(f"degree: must be an integer in 1..6 (got {degree!r})")
    return sigma, f, int(degree)


def response(
    shape,
    conductivity: float,
    *,
    frequency_hz: float = 15.0,
    degree: int = 3,
    mesh: MeshParameters = DEFAULT_MESH,
    cache: bool = True,
    progress=None,
) -> Response:
    """The object's response (cached on disk; computed with NGSolve when missing)."""
    sigma, f, degree = _check_inputs(conductivity, frequency_hz, degree)
    shapes.normalize_shape(shape)
    key = _cache_key(shape, sigma, f, degree, mesh)
    for folder in (SHIPPED_DIR, cache_dir()):
        path = folder / f"{key}.npz"
        if path.exists():
            return load_response(path)
    solver = Solver(shape, sigma, f, mesh, progress=progress)
    result = solver.response(degree)
    result.metadata["key"] = key
    if cache:
        _save(cache_dir() / f"{key}.npz", result)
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
    frequency_hz: float = 15.0,
    degree: int = 3,
    mesh: MeshParameters = DEFAULT_MESH,
) -> np.ndarray:
    """(6,) time-averaged [f, tau about the body origin], world frame, on the object ``shape``.

    Sources: point dipoles at ``source_positions`` (S, 3) with phasors ``dipole_phasors`` (S, 3),
    m_i(t) = Re[M_i e^{j w t}] (``phasors_from_rotating``).  The response is computed once
    (NGSolve) and cached.
    """
    from eddy_drake import rotations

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
        return occ.Sphere(occ.Pnt(0, 0, 0), spec["radius"])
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


def _placed(solid, part: dict):
    from netgen import occ

    roll, pitch, yaw = part["rpy_deg"]
    origin = occ.Pnt(0, 0, 0)
    for axis, angle in ((occ.X, roll), (occ.Y, pitch), (occ.Z, yaw)):
        if angle != 0.0:
            solid = solid.Rotate(occ.Axis(origin, axis), angle)
    return solid.Move(tuple(part["offset"]))


def _thinnest_feature(spec: dict) -> float:
    kind = spec["kind"]
    if kind == "sphere":
        return 2.0 * spec["radius"]
    if kind in ("box",):
        return min(spec["size"])
    if kind == "cylinder":
        return min(2.0 * spec["radius"], spec["length"])
    if kind == "open_box":
        # Thin walls carry in-plane currents: flat elements of about six thicknesses resolve them
        # (a finer rule fills the cavity with small elements: 387k dofs for the library box).
        return 6.0 * spec["wall_thickness"]
    if kind == "square_frame":
        return min(spec["bar_width"], spec["bar_height"])
    return min(_thinnest_feature(p["shape"]) for p in spec["parts"])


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

        ell = self.scale
        conductor_spec = {k: v for k, v in self.shape.items() if k != "inserts"}
        body = _occ_solid(conductor_spec)
        feature = _thinnest_feature(conductor_spec)
        body_h = min(mesh.body_h * ell, mesh.feature_h * feature)
        inserts = []
        self.mu_r = []
        for k, insert in enumerate(self.shape.get("inserts", [])):
            piece = _placed(_occ_solid(insert["shape"]), insert)
            body = body - piece
            piece.mat(f"iron{k}")
            piece.maxh = min(body_h, mesh.feature_h * _thinnest_feature(insert["shape"]))
            inserts.append(piece)
            self.mu_r.append(insert["mu_r"])
        body.mat("body")
        body.maxh = body_h
        half = mesh.box * ell
        box = occ.Box(occ.Pnt(-half, -half, -half), occ.Pnt(half, half, half))
        box.faces.name = "outer"
        solids = []
        if inserts:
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
            air = inner - body
            solids += [far, shell]
        else:
            air = box - body
        for piece in inserts:
            air = air - piece
        air.mat("air")
        air.maxh = mesh.air_h * ell
        geometry = occ.OCCGeometry(occ.Glue([*solids, air, body, *inserts]))
        ngmesh = geometry.GenerateMesh(maxh=mesh.air_h * ell, grading=mesh.grading)
        self.mesh = ng.Mesh(ngmesh)
        self.mesh.Curve(mesh.curve)
        self.iron = "|".join(f"iron{k}" for k in range(len(inserts)))
        nu0 = 1.0 / MU0
        nu_values = {"air": nu0, "body": nu0}
        for k, mu_r in enumerate(self.mu_r):
            nu_values[f"iron{k}"] = nu0 / mu_r
        nu = self.mesh.MaterialCF(nu_values, default=nu0)
        sigma_cf = self.mesh.MaterialCF({"body": self.sigma}, default=0.0)
        eps = self.mesh.MaterialCF({"body": 0.0}, default=1e-6 * nu0)
        # High-order gradients only in the conductor (its electric scalar potential); the air
        # needs none (the regularisation keeps its lowest-order gradients in check).
        gradient_domains = [name == "body" for name in self.mesh.GetMaterials()]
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
        self._progress(
            f"mesh: {self.mesh.ne} elements, {self.fes.ndof} dofs, body h {body_h * 1e3:.1f} mm"
        )
        inverse = inverse or SPARSE_SOLVER
        if inverse == "bddc":
            pre = ng.Preconditioner(a, "bddc")
        with ng.TaskManager():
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
        self._progress(f"assembled and factorised in {self.setup_seconds:.1f} s")

    # -- coefficient functions of the analytic fields --
    def _basis_cf(self, degree: int):
        """Lists of ngsolve CFs (b_l, a_l) for l of degrees 1..degree."""
        ng = self._ng
        X = ng.CF((ng.x, ng.y, ng.z))
        xs = (ng.x / self.scale, ng.y / self.scale, ng.z / self.scale)
        fields, potentials = [], []
        for n in range(1, degree + 1):
            grad = _gradient_coefficients(n)
            monos = [
                xs[0] ** i * xs[1] ** j * xs[2] ** k if n > 1 else ng.CF(1.0)
                for (i, j, k) in _monomials(n - 1)
            ]
            for row in grad:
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
            -1j * self.omega * self.sigma * a_ext * v * ng.dx(definedon=self.mesh.Materials("body"))
        )
        if self.iron:
            f += (
                -(self._nu - self._nu0)
                * b_ext
                * ng.curl(v)
                * ng.dx(definedon=self.mesh.Materials(self.iron))
            )
        gf = ng.GridFunction(self.fes)
        with ng.TaskManager():
            f.Assemble()
            gf.vec.data = self._inverse * f.vec
        return gf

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

    def use_stress(self) -> bool:
        return bool(self.iron)

    def response(self, degree: int, *, stress: bool | None = None) -> Response:
        """Solve for each basis field of degree <= L and integrate the quadratic forms."""
        ng = self._ng
        stress = self.use_stress() if stress is None else stress
        t0 = time.perf_counter()
        fields, potentials = self._basis_cf(degree + 1)
        n_resp = basis_size(degree)
        X = ng.CF((ng.x, ng.y, ng.z))
        body = self.mesh.Materials("body")
        force = np.zeros((3, n_resp, len(fields)), dtype=complex)
        torque = np.zeros_like(force)
        currents = []
        normal, weight = self._shell_weight()
        for k in range(n_resp):
            gf = self._solve(potentials[k], fields[k])
            current = -1j * self.omega * self.sigma * (gf + potentials[k])
            currents.append(current)
            parts = []
            for b in fields:
                if stress:
                    br = ng.curl(gf)
                    t = (br * (b * normal) + b * (br * normal) - (br * b) * normal) / MU0
                    parts += [weight * t, weight * ng.Cross(X, t)]
                else:
                    jxb = ng.Cross(current, b)
                    parts += [jxb, ng.Cross(X, jxb)]
            cf = ng.CF(tuple(parts))
            with ng.TaskManager():
                if stress:
                    values = ng.Integrate(cf, self.mesh, **self._shell_region())
                else:
                    values = ng.Integrate(
                        cf, self.mesh, definedon=body, order=2 * self.params.order + 2
                    )
            values = np.asarray(values, dtype=complex).reshape(len(fields), 2, 3)
            force[:, k, :] = values[:, 0, :].T
            torque[:, k, :] = values[:, 1, :].T
            self._progress(f"basis field {k + 1}/{n_resp} solved")
        loss = np.zeros((n_resp, n_resp), dtype=complex)
        for k in range(n_resp):
            parts = [currents[k] * ng.Conj(currents[l]) for l in range(n_resp)]
            with ng.TaskManager():
                values = ng.Integrate(
                    ng.CF(tuple(parts)), self.mesh, definedon=body, order=2 * self.params.order + 2
                )
            loss[k] = np.asarray(values, dtype=complex) / self.sigma
        seconds = time.perf_counter() - t0
        metadata = {
            "shape": self.shape,
            "conductivity": self.sigma,
            "mesh": self.params.key(),
            "elements": int(self.mesh.ne),
            "dofs": int(self.fes.ndof),
            "setup_seconds": round(self.setup_seconds, 2),
            "solve_seconds": round(seconds, 2),
            "stress": bool(stress),
            "code": CODE_VERSION,
            "ngsolve": ng.__version__,
        }
        return Response(force, torque, loss, degree, self.scale, self.frequency_hz, metadata)

    def direct_wrench(
        self, source_positions, dipole_phasors, *, stress: bool | None = None
    ) -> np.ndarray:
        """(6,) body-frame [f, tau about the origin] in the point dipoles' actual field (no expansion).

        Sources and phasors in the body frame; the sources must lie outside the stress shell when
        ``stress`` (the default with inserts).
        """
        ng = self._ng
        stress = self.use_stress() if stress is None else stress
        s = np.asarray(source_positions, dtype=float).reshape(-1, 3)
        m = np.asarray(dipole_phasors, dtype=complex).reshape(-1, 3)
        X = ng.CF((ng.x, ng.y, ng.z))
        a_ext = ng.CF((0.0, 0.0, 0.0))
        b_re = ng.CF((0.0, 0.0, 0.0))
        b_im = ng.CF((0.0, 0.0, 0.0))
        for position, moment in zip(s, m, strict=True):
            d = X - ng.CF(tuple(position))
            r2 = d * d
            r3 = r2 * ng.sqrt(r2)
            for part, sink in ((moment.real, "re"), (moment.imag, "im")):
                mm = ng.CF(tuple(part))
                field = MU0 / (4 * np.pi) * (3.0 * d * (mm * d) / (r2 * r3) - mm / r3)
                if sink == "re":
                    b_re = b_re + field
                    a_ext = a_ext + MU0 / (4 * np.pi) * ng.Cross(mm, d) / r3
                else:
                    b_im = b_im + field
                    a_ext = a_ext + 1j * MU0 / (4 * np.pi) * ng.Cross(mm, d) / r3
        b_ext = b_re + 1j * b_im
        b_conj = b_re - 1j * b_im
        gf = self._solve(a_ext, b_ext)
        if stress:
            normal, weight = self._shell_weight()
            br = ng.curl(gf)
            t = (br * (b_conj * normal) + b_conj * (br * normal) - (br * b_conj) * normal) / MU0
            cf = ng.CF((weight * t, weight * ng.Cross(X, t)))
            with ng.TaskManager():
                values = ng.Integrate(cf, self.mesh, **self._shell_region())
        else:
            current = -1j * self.omega * self.sigma * (gf + a_ext)
            jxb = ng.Cross(current, b_conj)
            cf = ng.CF((jxb, ng.Cross(X, jxb)))
            with ng.TaskManager():
                values = ng.Integrate(
                    cf,
                    self.mesh,
                    definedon=self.mesh.Materials("body"),
                    order=2 * self.params.order + 2,
                )
        return 0.5 * np.real(np.asarray(values, dtype=complex))


# ---------------------------------------------------------------------------------------------
# The shipped world objects

#: Multipole order of the shipped responses (error against L: analysis/fem_responses.py): L = 4
#: for compact objects, L = 6 for those whose bounding radius exceeds ``LARGE_OBJECT_RADIUS``
#: (the expansion about the body origin converges as (ell / rho)^L).
LIBRARY_DEGREE = 4
LARGE_OBJECT_DEGREE = 6
LARGE_OBJECT_RADIUS = 0.04


def world_degree(shape) -> int:
    """The multipole order the world uses for ``shape`` (module constants above)."""
    spec = shapes.normalize_shape(shape)
    if spec.get("inserts"):
        # The Maxwell-stress integrals cost several times J x B's: the iron boxes stay at L = 4.
        return LIBRARY_DEGREE
    large = shapes.bounding_radius(spec) > LARGE_OBJECT_RADIUS
    return LARGE_OBJECT_DEGREE if large else LIBRARY_DEGREE


def library_conductor(name: str):
    """(shape, conductivity) of a library object (``shapes.library_shape_names()``), or None."""
    from eddy_drake import objects

    key = str(name).replace("aluminium", "aluminum")
    if key not in shapes.library_shape_names():
        return None
    return shapes.library_shape(key), objects.material(shapes.library_material(key)).conductivity


def is_shipped(shape, conductivity, frequency_hz: float = 15.0) -> bool:
    """Whether the package ships the world's response of this object at this frequency."""
    degree = world_degree(shape)
    return response_path_for_shipping(
        shape, conductivity, frequency_hz, degree, DEFAULT_MESH
    ).exists()


class WorldObject:
    """The simulated world's wrench on one FEM object from rotating-dipole commands.

    Responses are loaded (shipped files, then the cache) per frequency on first use; a frequency
    without a response is computed with NGSolve (an error says how to install it when missing).
    """

    def __init__(self, shape, conductivity: float, *, degree: int | None = None, mesh=DEFAULT_MESH):
        self.shape = shapes.normalize_shape(shape)
        degree = world_degree(self.shape) if degree is None else degree
        self.conductivity, _, self.degree = _check_inputs(conductivity, 15.0, degree)
        self.mesh = mesh
        self.scale = shapes.bounding_radius(self.shape)
        self._responses: dict[float, Response] = {}

    def response_at(self, frequency_hz: float) -> Response:
        key = round(float(frequency_hz), 9)
        if key not in self._responses:
            try:
                self._responses[key] = response(
                    self.shape,
                    self.conductivity,
                    frequency_hz=key,
                    degree=self.degree,
                    mesh=self.mesh,
                )
            except ImportError as error:
                raise RuntimeError(
                    f"frequency_hz: no FEM response of this object at {key} Hz is shipped or "
                    "cached, and computing one needs ngsolve (pip install -e '.[fem]')"
                ) from error
        return self._responses[key]

    def wrench(self, body_position, body_rotation, source_positions, dipole_phasors, frequency_hz):
        """(6,) world-frame [f, tau] about the body origin from phasors at one frequency.

        A source closer to the body origin than 1.05 x its bounding radius (inside the body's
        expansion sphere, where no real source fits) is moved out radially to that distance.
        """
        position = np.asarray(body_position, dtype=float)
        sources = np.asarray(source_positions, dtype=float).reshape(-1, 3)
        lever = sources - position
        distance = np.sqrt(np.einsum("ij,ij->i", lever, lever))
        floor = 1.05 * self.scale
        if np.any(distance < floor):
            stretch = np.where(distance < floor, floor / np.maximum(distance, 1e-12 * floor), 1.0)
            sources = position + lever * stretch[:, None]
        return self.response_at(frequency_hz).wrench(
            position, body_rotation, sources, dipole_phasors
        )
