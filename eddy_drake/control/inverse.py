"""Inverting the wrench model: the control policies of Eqs. 17-18 and the Pham-2021 baseline.

Eq. 17 (wrench policy) and Eq. 18 (inverse-dynamics policy) pick one source i, a dipole strength
m in [0, m_max] and a rotation axis (psi, xi) of Eq. 8 that minimise

    ||y - A w_i(m, omega_hat)||^2      with  y = Q^1/2 w_des,  A = Q^1/2          (Eq. 17)
                                          or  y = Q^1/2 a_des,  A = Q^1/2 M^-1     (Eq. 18)

where Q = diag(weights).  One entry point: ``solve(model, object_position, desired, radius,
conductivity, mass_matrix=None)``, where the ``InverseModel`` holds what stays fixed between control
steps (sources, Table 1 set, Q, m_max, frequency, policy, the discrete restriction, planar or
6-DOF) and the arguments what the state and the estimator supply every step.  ``solve_command``
is the controller's form of the same solve (the command alone, for inputs it has checked; its
per-call set-up compiled in ``inverse_setup``).  ``prepare`` returns the scaled problem for
general-purpose solvers (the benchmark's scipy and Drake peers).

The paper solves this with two Newton starts per source; those miss the global optimum in some
states (the docs' benchmark page has the share).  This module uses the structure of the model
instead.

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

Algorithm (``eddy_drake.control.inverse_kernels``, compiled with numba, the one implementation):

1. Seed: a fixed Fibonacci lattice of 512 directions, precomputed in the local frame so that it
   serves every source and every call; p and q on it give s* and f.  The best direction of each
   source seeds that source; a second seed is added where another basin of a source comes within
   0.02 of the best grid value (near-ties that the grid's coarse ranking could get wrong).  (The
   paper's two fixed starts per source end in a local minimum in ~5% of states; the grid puts a
   seed in the global basin.)
2. Refine: the best of a 9 x 9 pattern of directions around each seed (half width 0.1 rad).
3. Polish: Riemannian Newton steps on the sphere in tangent coordinates d, retraction
   v <- (v + T d)/|v + T d|, exact Hessian of the reduced cost (envelope term included), lifted to
   be positive definite (a trust region of 0.3 rad).  Each candidate also takes the Newton step of
   its saturated piece f(1, v) (near m = m_max the reduced cost is only C^1 and its Hessian
   misleads).  A backtracking line search evaluates step lengths 0, 1, 1/2, ..., 1/16 of both steps
   and keeps the best, so the cost never increases.  It stops when, for every candidate that can
   still win, the cost is locally convex and the Newton model predicts a decrease below
   1e-7 |y|^2 (typically after one or two steps); after a step, |g|^2 / (2 lambda_min) with the
   previous point's curvature is tried first, which saves the Hessian when it already suffices.
4. The source with the lowest cost wins.  psi and xi are read off its axis (no projection needed:
   the sphere has no bounds), and m's bound is exact through the clip.

The Pham-2021 baseline (``InverseModel(discrete=True)``) is the same problem with theta, the angle
between omega_hat and rho_hat, restricted to 0, 90 or 180 degrees: the two poles of the local frame
and a one-dimensional search on its equator (any axis in the plane orthogonal to rho).

numba is imported, and the kernel compiled or loaded from numba's cache, on the first solve, not at
import.  The ahead-of-time module is imported only after its file's SHA-256 matches the digest
record setup.py wrote beside it (``aot_extension_problem``): a truncated or replaced build falls
back to the JIT with a warning instead of crashing the process.  Validation (ValueError naming the argument) and the Eq. 1 magnitudes stay in numpy here;
measured times are in analysis/notes/inverse.md.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.machinery
import importlib.util
import json
import math
import os
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eddy_drake.common import content_keys
from eddy_drake.common.options import ControllerCoefficients, Policy, choices
from eddy_drake.common.validation import (
    CONDUCTIVITY_RANGE,
    FREQUENCY_RANGE,
    LENGTH_RANGE,
    MAX_DIPOLE_STRENGTH,
    MAX_WEIGHT,
    MAX_WRENCH,
    check_magnitude,
)
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ, DEFAULT_MAX_DIPOLE
from eddy_drake.physics.wrench_model import (
    CanonicalCoefficients,
    coefficient_set,
    log_magnitude_offsets,
    magnitudes_from_log_offsets,
)

#: The control policies: Eq. 17 (the wanted quantity is a wrench) and Eq. 18 (an acceleration).
POLICIES = choices(Policy)
#: Directions of the seeding grid per source (Fibonacci lattice, mean spacing ~0.16 rad).
GRID_DIRECTIONS = 512
#: Directions of the seeding grid on the equator of the discrete baseline.
EQUATOR_DIRECTIONS = 48
#: Components a planar (3-DOF tank) problem weighs: fx, fy, tau_z.
PLANAR_WEIGHT_MASK = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1.0])
#: A second seed of a source is at least this far (rad) from its first, and no more than this
#: (relative cost) above the best grid value.
_SEPARATION = 0.4
_SECOND_SEED_MARGIN = 0.02


# ---------------------------------------------------------------------------------------------
# Fixed data: features, grids, the local wrench basis (the kernel's read-only inputs).
# ---------------------------------------------------------------------------------------------


def _features(v: np.ndarray) -> np.ndarray:
    """phi(v) = (u1, u2, c, c^2, 1) for directions v (..., 3) in the local frame, shape (..., 5)."""
    return np.concatenate((v, v[..., 2:3] ** 2, np.ones_like(v[..., :1])), axis=-1)


def _pair_features_t(directions: np.ndarray) -> np.ndarray:
    """Products phi_j phi_k for j <= k, transposed (15, G), so that q on a grid is one sum."""
    phi = _features(directions)
    rows, columns = np.triu_indices(5)
    return np.ascontiguousarray((phi[:, rows] * phi[:, columns]).T)


def fibonacci_sphere(count: int) -> np.ndarray:
    """``count`` nearly uniform unit vectors (Fibonacci lattice), shape (count, 3)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    planar = np.sqrt(1.0 - z * z)
    azimuth = np.pi * (1.0 + np.sqrt(5.0)) * k
    return np.column_stack([planar * np.cos(azimuth), planar * np.sin(azimuth), z])


def _tangent_bases(directions: np.ndarray) -> np.ndarray:
    """Two orthonormal tangents (G, 3, 2) at unit vectors (G, 3) (the first two columns of a
    Householder frame whose third column is the direction)."""
    sign = np.copysign(1.0, directions[:, 2])
    w = directions * sign[:, None]
    w[:, 2] += 1.0
    frames = (w / w[:, 2:3])[:, :, None] * w[:, None, :] - np.eye(3)
    frames[:, :, 1:] *= sign[:, None, None]  # a rotation (the reflection made right-handed)
    return np.ascontiguousarray(frames[:, :, :2])


def _stencil(half_width: float, points_per_side: int, dimension: int) -> np.ndarray:
    """Offsets (S, k) of a square (k = 2) or linear (k = 1) pattern, centre included."""
    ticks = np.linspace(-half_width, half_width, points_per_side)
    if dimension == 1:
        return np.ascontiguousarray(ticks[:, None])
    first, second = np.meshgrid(ticks, ticks, indexing="ij")
    return np.column_stack([first.ravel(), second.ravel()])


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


def _fixed_data() -> tuple:
    """The kernel's grid arguments, in its order (``inverse_kernels.solve``)."""
    grid = fibonacci_sphere(GRID_DIRECTIONS)
    # The 8 nearest lattice points of each lattice point (to recognise local minima of the grid).
    neighbours = np.ascontiguousarray(np.argsort(-(grid @ grid.T), axis=1)[:, 1:9])
    angles = 2.0 * np.pi * np.arange(EQUATOR_DIRECTIONS) / EQUATOR_DIRECTIONS
    equator = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(EQUATOR_DIRECTIONS)])
    # The unit tangent of the local equator (the plane orthogonal to rho) at each of its points.
    equator_tangents = np.ascontiguousarray(
        np.column_stack([-np.sin(angles), np.cos(angles), np.zeros(EQUATOR_DIRECTIONS)])[:, :, None]
    )
    poles = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])  # theta = 0 and theta = 180 degrees
    # Local refinement of the seeds before Newton: the pattern covers the cell of a grid point
    # (the farthest point of the sphere from the 512-point lattice is ~0.09 rad away; the
    # equator grid's half spacing is 0.065 rad) and leaves each seed within ~0.02 rad of the
    # minimum, from where one Newton step usually converges.
    return (
        grid,
        np.ascontiguousarray(_features(grid).T),
        _pair_features_t(grid),
        _tangent_bases(grid),
        neighbours.astype(np.int64),
        math.cos(_SEPARATION),
        _SECOND_SEED_MARGIN,
        _stencil(0.1, 9, 2),
        equator,
        np.ascontiguousarray(_features(equator).T),
        _pair_features_t(equator),
        equator_tangents,
        _stencil(0.07, 7, 1),
        poles,
        np.ascontiguousarray(_features(poles).T),
        _pair_features_t(poles),
    )


_FIXED = _fixed_data()
_LOCAL_BASIS = _local_basis_tensor()
_KERNEL = None
_COMMAND_ARGUMENTS = None  # inverse_setup.command_arguments, imported on the first solve_command
_NO_MASS = np.empty(0)
#: Where the kernel came from, once a solve has run: "ahead-of-time" (the extension module
#: ``eddy_drake.control._inverse_aot`` built at install from ``inverse_kernels.py``) or "jit" (numba
#: compiles ``inverse_kernels.solve_python`` in this process, or loads it from numba's cache).
kernel_origin: str | None = None


def kernel_source_digest() -> int:
    """The first 60 bits of the SHA-256 of ``inverse_kernels.py``: the ahead-of-time module
    records the digest of the source it was built from, so that a stale build is never used."""
    source = Path(__file__).with_name("inverse_kernels.py").read_bytes()
    return int(hashlib.sha256(source).hexdigest()[:15], 16)


#: The ahead-of-time module's name, and the suffix of the digest record setup.py writes beside it.
AOT_MODULE = "eddy_drake.control._inverse_aot"
AOT_DIGEST_SUFFIX = ".digest.json"


def aot_extension_path() -> Path | None:
    """The file the import system would load for ``AOT_MODULE`` (None when none is built)."""
    folder = Path(__file__).parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = folder / f"_inverse_aot{suffix}"
        if path.is_file():
            return path
    return None


def aot_extension_problem(path: Path) -> str | None:
    """Why the built module at ``path`` must not be imported, or None: its digest record (written
    by setup.py) must exist, name the current ``inverse_kernels.py`` and match the file's SHA-256
    (a truncated or replaced file would be mapped by the import and crash the process, SIGBUS)."""
    record_path = path.with_name(path.name + AOT_DIGEST_SUFFIX)
    try:
        record = json.loads(record_path.read_bytes()[:4096].decode("utf-8"))
        expected, source = str(record["sha256"]), int(record["source_digest"])
    except FileNotFoundError:
        return f"no digest record beside it ({record_path.name})"
    except (OSError, ValueError, KeyError, TypeError):
        return f"its digest record {record_path.name} is unreadable"
    if source != kernel_source_digest():
        return "it was built from another version of inverse_kernels.py"
    try:
        digest = content_keys.file_sha256(path)
    except OSError as error:
        return f"it cannot be read ({error.strerror})"
    if digest != expected:
        return "its content does not match its digest (truncated or replaced)"
    return None


def _verified_aot_module():
    """``AOT_MODULE`` if it is built and its file passes ``aot_extension_problem`` (checked before
    the import), else None (with a warning when a built file is refused)."""
    module = sys.modules.get(AOT_MODULE)
    if module is not None:  # imported already (checked then): nothing left to map
        return module
    path = aot_extension_path()
    if path is None:  # not built (a plain checkout, or no compiler at install)
        return None
    problem = aot_extension_problem(path)
    if problem is not None:
        warnings.warn(
            f"{path.name}: {problem}; compiling with numba instead (reinstall the package to "
            "rebuild it)",
            RuntimeWarning,
            stacklevel=4,
        )
        return None
    try:  # the verified file itself, not whatever the import system would find by name
        spec = importlib.util.spec_from_file_location(AOT_MODULE, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except ImportError:
        return None
    sys.modules[AOT_MODULE] = module
    return module


def _kernel():
    """The compiled ``inverse_kernels.solve``: the ahead-of-time build where it is present, its
    file matches the digest recorded at build and it was built from the current source, else
    numba's JIT (imported and compiled on first use).  EDDY_DRAKE_INVERSE_KERNEL=jit forces the
    JIT (to compare the two)."""
    global _KERNEL, kernel_origin
    if _KERNEL is None:
        choice = os.environ.get("EDDY_DRAKE_INVERSE_KERNEL", "auto")
        if choice not in ("auto", "jit"):
            raise ValueError(f"EDDY_DRAKE_INVERSE_KERNEL: 'auto' or 'jit' (got {choice!r})")
        _inverse_aot = None if choice == "jit" else _verified_aot_module()
        if _inverse_aot is not None and _inverse_aot.source_digest() == kernel_source_digest():
            _KERNEL, kernel_origin = _inverse_aot.solve, "ahead-of-time"
        else:
            if _inverse_aot is not None:
                warnings.warn(
                    "eddy_drake.control._inverse_aot was built from another version of "
                    "inverse_kernels.py; compiling with numba instead (reinstall the package to "
                    "rebuild it)",
                    RuntimeWarning,
                    stacklevel=3,
                )
            from eddy_drake.control import inverse_kernels

            _KERNEL, kernel_origin = inverse_kernels.jit_solve(), "jit"
    return _KERNEL


# ---------------------------------------------------------------------------------------------
# The model, the problem of one call, the result.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class InverseModel:
    """What Eq. 17 or Eq. 18 keeps fixed from one control step to the next.

    Validated on construction (ValueError naming the field); arrays are stored as read-only copies.

    Attributes:
        source_positions: (n, 3) source centres P_i, m (world frame).
        weights: (6,) diagonal of Q (>= 0); a zero weight drops that component.  With ``planar``
            the weights of fz, tau_x and tau_y are set to zero.
        policy: "wrench" (Eq. 17: ``solve`` is given a desired wrench [f; tau], N and N m) or
            "inverse_dynamics" (Eq. 18: a desired acceleration [a; alpha], m/s^2 and rad/s^2,
            and the mass matrix).
        discrete: the Pham et al. (2021) baseline: theta restricted to 0, 90 or 180 degrees (the
            axis is rho_hat, -rho_hat or any axis in the plane orthogonal to rho).
        max_dipole: m_max, A m^2 (> 0).
        frequency_hz: dipole rotation frequency (Eq. 1), Hz (> 0).
        coefficients: the Table 1 set, "experiment" or "fea" (or a ``CanonicalCoefficients``),
            or "exact": Eqs. 2-16 with the exact sphere's five magnitudes at each distance
            (``exact.canonical_magnitudes_per_dipole_squared``; valid in the near field).
        active: optional (n,) boolean mask of usable sources (a failed source is excluded).
        planar: the 3-DOF tank: the object floats on the plane z = 0 (the water surface; its z is
            taken as 0) and only fx, fy and tau_z are weighed.
    """

    source_positions: np.ndarray
    weights: np.ndarray
    policy: Policy = "wrench"
    discrete: bool = False
    max_dipole: float = DEFAULT_MAX_DIPOLE
    frequency_hz: float = DEFAULT_FREQUENCY_HZ
    coefficients: ControllerCoefficients | CanonicalCoefficients = "experiment"
    active: np.ndarray | None = None
    planar: bool = False

    def __post_init__(self):
        positions = _float_array("source_positions", self.source_positions, None)
        if positions.shape == (3,):
            positions = positions[None]
        if positions.ndim != 2 or positions.shape[1] != 3 or len(positions) == 0:
            raise ValueError(f"source_positions: expected shape (n, 3), got {positions.shape}")
        _check_finite((("source_positions", positions),))
        check_magnitude("source_positions", positions, LENGTH_RANGE[1])
        weights = _float_array("weights", self.weights, (6,)).copy()
        _check_finite((("weights", weights),))
        check_magnitude("weights", weights, MAX_WEIGHT)
        if (weights < 0.0).any():
            raise ValueError(f"weights: the diagonal of Q must be >= 0 (got {weights!r})")
        if self.policy not in POLICIES:
            raise ValueError(f"policy: must be one of {list(POLICIES)} (got {self.policy!r})")
        for name in ("discrete", "planar"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name}: expected True or False (got {getattr(self, name)!r})")
        if self.planar:
            weights = weights * PLANAR_WEIGHT_MASK
        count = len(positions)
        if self.active is None:
            active = None
            sources = np.arange(count)
        else:
            active = np.array(self.active)
            if active.shape != (count,) or active.dtype != bool:
                raise ValueError(
                    f"active: expected a boolean mask of shape ({count},), got {active.dtype} "
                    f"{active.shape}"
                )
            sources = np.flatnonzero(active)
            if len(sources) == 0:
                raise ValueError("active: no usable source (every entry is False)")
            active.setflags(write=False)
        positions = positions.copy()
        positions.setflags(write=False)
        weights.setflags(write=False)
        sources.setflags(write=False)
        set_field = object.__setattr__
        set_field(self, "source_positions", positions)
        set_field(self, "weights", weights)
        set_field(self, "active", active)
        set_field(self, "discrete", bool(self.discrete))
        set_field(self, "planar", bool(self.planar))
        max_dipole = _positive_scalar("max_dipole", self.max_dipole)
        frequency_hz = _positive_scalar("frequency_hz", self.frequency_hz)
        check_magnitude("max_dipole", max_dipole, MAX_DIPOLE_STRENGTH)
        check_magnitude("frequency_hz", frequency_hz, FREQUENCY_RANGE[1])
        set_field(self, "max_dipole", max_dipole)
        set_field(self, "frequency_hz", frequency_hz)
        # Derived once here, used on every solve.
        exact_magnitudes = isinstance(self.coefficients, str) and self.coefficients == "exact"
        set_field(self, "_table", None if exact_magnitudes else coefficient_set(self.coefficients))
        set_field(self, "_sources", sources)
        set_field(self, "_usable_positions", np.ascontiguousarray(positions[sources]))
        weights_sqrt = np.sqrt(weights)
        set_field(self, "_weights_sqrt", weights_sqrt)
        # A of Eq. 17, shared by every solve: the kernel only reads it (it stays writeable
        # because the JIT kernel's signature takes writeable arrays).
        set_field(self, "_wrench_transform", np.diag(weights_sqrt))
        # solve_command's set-up writes here: rho_hat, |rho|, y, A of Eq. 18 (off-diagonal 0).
        usable = len(sources)
        set_field(
            self,
            "_buffers",
            (np.empty((usable, 3)), np.empty(usable), np.empty(6), np.zeros((6, 6))),
        )
        # (radius, conductivity, frequency) -> Eq. 1's distance-free log magnitudes (solve's cache).
        set_field(self, "_log_offsets", {})

    @property
    def source_count(self) -> int:
        """Number of sources, including the inactive ones."""
        return len(self.source_positions)


@dataclass(frozen=True)
class InverseProblem:
    """One state's Eq. 17 or Eq. 18, reduced to the quadratic forms of the module docstring
    (``prepare``; for general-purpose solvers and tests).

    Attributes:
        sources: (k,) original indices of the usable (active) sources.
        frames: (k, 3, 3) local frames [e1 e2 rho_hat] of those sources (columns, world frame).
        wrench_basis: (k, 6, 5) world wrench per A^2 m^4 of each feature of phi(v).
        target: (6,) y = Q^1/2 w_des (Eq. 17) or Q^1/2 a_des (Eq. 18).
        transform: A (6, 6): the cost is ||target - A w||^2.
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
        sin_psi, cos_psi = math.sin(psi), math.cos(psi)
        sin_xi, cos_xi = math.sin(xi), math.cos(xi)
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
        residual = (
            self.target - self.wrench(position, dipole_strength, omega_hat) @ self.transform.T
        )
        return np.sum(residual * residual, axis=-1)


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


# ---------------------------------------------------------------------------------------------
# The entry point.
# ---------------------------------------------------------------------------------------------


def solve(
    model: InverseModel, object_position, desired, radius, conductivity, mass_matrix=None
) -> InverseResult:
    """The single-source command closest to ``desired`` (Eq. 17 or Eq. 18, as ``model.policy``).

    Args:
        model: the sources, their Table 1 model, Q, m_max, the policy and the restriction.
        object_position: (3,) sphere centre P_c, m (with ``model.planar`` its z is taken as 0).
        desired: (6,) the wanted wrench [f; tau] (N, N m; policy "wrench") or spatial
            acceleration [a; alpha] (m/s^2, rad/s^2; policy "inverse_dynamics").
        radius: sphere radius r, m (> 0, and every active source must be farther than r).
        conductivity: sigma, S/m (> 0).
        mass_matrix: M of Eq. 18 (policy "inverse_dynamics" only): a (6,) diagonal (Eq. 19, plus
            the raft) or a symmetric positive definite (6, 6) matrix.

    Returns:
        The InverseResult; its cost is the Q-weighted squared wrench or acceleration error.

    Raises:
        ValueError: naming the argument, for non-finite values, wrong shapes, a non-positive
            radius/conductivity, a source inside the sphere, a missing, superfluous or invalid
            mass matrix, or a model whose wrench overflows float64.
    """
    arguments = _kernel_arguments(
        model, object_position, desired, radius, conductivity, mass_matrix
    )
    position, s, cost, omega_hat, wrench, per_source = _solve_kernel(model, arguments)
    target = arguments[4]
    target_cost = float(target @ target)
    source_costs = np.full(model.source_count, np.inf)
    source_costs[model._sources] = per_source * target_cost
    psi, xi = _axis_angles(omega_hat)
    return InverseResult(
        source_index=int(model._sources[position]),
        dipole_strength=model.max_dipole * math.sqrt(s),
        psi=psi,
        xi=xi,
        omega_hat=omega_hat,
        cost=float(cost),
        saturated=s >= 1.0,
        wrench=wrench,
        target_cost=target_cost,
        source_costs=source_costs,
    )


def solve_command(
    model: InverseModel,
    object_position,
    desired,
    radius: float,
    conductivity: float,
    mass_diagonal=None,
    frequency_hz: float | None = None,
) -> tuple[int, float, float, float, float]:
    """``solve``'s command alone, (source_index, dipole_strength, psi, xi, cost), for a caller
    that has checked its inputs: the controller, every control period.

    Preconditions: ``object_position`` (3) and ``desired`` (6) finite floats (sequences or
    arrays), ``radius`` and ``conductivity`` floats, ``mass_diagonal`` None (policy "wrench") or
    the (6,) diagonal of M (policy "inverse_dynamics").  What ``solve`` rejects (a value out of
    ``validation``'s ranges, a mass entry not > 0, a source inside the sphere, an overflowing
    wrench) raises the same ValueError, through ``solve``.  It writes buffers the model keeps:
    not for concurrent calls on one model from several threads (the controller owns its model).

    ``frequency_hz`` (default ``model.frequency_hz``) evaluates the model at another rotation
    frequency (the controller's motion-induced shift) without building another model: the
    result of ``solve`` on ``dataclasses.replace(model, frequency_hz=...)``.
    """
    if frequency_hz is None:
        frequency_hz = model.frequency_hz
    if (
        (mass_diagonal is None) != (model.policy == "wrench")
        or not _within_ranges(object_position, desired, radius, conductivity)
        or not conductivity > 0.0
        or not 0.0 < frequency_hz <= FREQUENCY_RANGE[1]
    ):
        # Not the controller's case: solve's checks name the culprit (or it solves).
        return _solve_checked(
            model, frequency_hz, object_position, desired, radius, conductivity, mass_diagonal
        )
    if model._table is None:  # "exact" magnitudes: the general set-up
        if mass_diagonal is not None and not all(0.0 < m < math.inf for m in mass_diagonal):
            return _solve_checked(
                model, frequency_hz, object_position, desired, radius, conductivity, mass_diagonal
            )
        if mass_diagonal is None:
            transform = model._wrench_transform
        else:
            transform = _diagonal_mass_transform(
                model._weights_sqrt, np.asarray(mass_diagonal, dtype=float)
            )
        arguments = _unchecked_arguments(
            model,
            np.asarray(object_position, dtype=float),
            np.asarray(desired, dtype=float),
            radius,
            conductivity,
            transform,
            frequency_hz,
        )
    else:
        global _COMMAND_ARGUMENTS
        if _COMMAND_ARGUMENTS is None:
            from eddy_drake.control.inverse_setup import command_arguments as _COMMAND_ARGUMENTS
        rho_hat, distances, target, transform = model._buffers
        if mass_diagonal is None:
            mass_diagonal, transform = _NO_MASS, model._wrench_transform
        x, y, z = _floats(object_position)
        if not _COMMAND_ARGUMENTS(
            x,
            y,
            0.0 if model.planar else z,
            model._usable_positions,
            radius,
            np.asarray(desired, dtype=float),
            model._weights_sqrt,
            np.asarray(mass_diagonal, dtype=float),
            rho_hat,
            distances,
            target,
            transform,
        ):
            # A source inside the sphere, or a mass entry not > 0: solve names it.
            return _solve_checked(
                model, frequency_hz, object_position, desired, radius, conductivity, mass_diagonal
            )
        offsets = _log_offsets(model, radius, conductivity, frequency_hz)
        magnitudes = magnitudes_from_log_offsets(offsets, distances, model._table)
        arguments = (rho_hat, magnitudes, _LOCAL_BASIS, transform, target)
    position, s, cost, omega_hat, _, _ = _solve_kernel(model, arguments)
    psi, xi = _axis_angles(omega_hat)
    return (
        int(model._sources[position]),
        model.max_dipole * math.sqrt(s),
        psi,
        xi,
        float(cost),
    )


def _solve_checked(
    model, frequency_hz, object_position, desired, radius, conductivity, mass_diagonal
) -> tuple[int, float, float, float, float]:
    """``solve_command`` through ``solve`` (its checks and errors)."""
    if frequency_hz != model.frequency_hz:
        model = dataclasses.replace(model, frequency_hz=frequency_hz)
    result = solve(model, object_position, desired, radius, conductivity, mass_diagonal)
    return (result.source_index, result.dipole_strength, result.psi, result.xi, result.cost)


def _solve_kernel(model: InverseModel, arguments) -> tuple:
    """The kernel on ``_kernel_arguments``' tuple: (position among the usable sources, s, cost,
    omega_hat, wrench, per-source relative costs); ValueError where the wrench overflows."""
    mode = 2 if model.discrete else 1  # inverse_kernels.DISCRETE / CONTINUOUS
    finite, position, s, cost, omega_hat, wrench, per_source, *_ = _kernel()(
        *arguments, model.max_dipole, mode, *_FIXED
    )
    if not finite:
        raise _overflow_error()
    return position, s, cost, omega_hat, wrench, per_source


def _axis_angles(omega_hat) -> tuple[float, float]:
    """(psi, xi) of Eq. 8 of a unit axis."""
    x, y, z = float(omega_hat[0]), float(omega_hat[1]), float(omega_hat[2])
    return math.atan2(math.hypot(x, y), z), math.atan2(y, x)


def prepare(
    model: InverseModel, object_position, desired, radius, conductivity, mass_matrix=None
) -> InverseProblem:
    """The validated, scaled problem that ``solve`` would solve (arguments and errors as there),
    for general-purpose solvers, benchmarks and tests."""
    arguments = _kernel_arguments(
        model, object_position, desired, radius, conductivity, mass_matrix
    )
    finite, *_, frames, wrench_basis, scaled, stacked = _kernel()(
        *arguments,
        model.max_dipole,
        0,
        *_FIXED,  # inverse_kernels.BUILD
    )
    if not finite:
        raise _overflow_error()
    _, _, _, transform, target = arguments
    return InverseProblem(
        sources=model._sources,
        frames=frames,
        wrench_basis=wrench_basis,
        target=target,
        transform=np.array(transform),  # the model's own for Eq. 17: the caller gets a copy
        target_norm=math.sqrt(float(target @ target)),
        scaled=scaled,
        stacked=stacked,
        max_dipole=model.max_dipole,
        source_count=model.source_count,
    )


# ---------------------------------------------------------------------------------------------
# Validation and the per-call inputs of the kernel.
# ---------------------------------------------------------------------------------------------


def _kernel_arguments(model, object_position, desired, radius, conductivity, mass_matrix):
    """(rho_hat, magnitudes, local basis, A (6, 6), y) of one call, validated."""
    if not isinstance(model, InverseModel):
        raise ValueError(f"model: expected an InverseModel, got {type(model).__name__}")
    position = _float_array("object_position", object_position, (3,))
    desired = _float_array("desired", desired, (6,))
    radius = _positive_scalar("radius", radius)
    conductivity = _positive_scalar("conductivity", conductivity)
    if not _within_ranges(position, desired, radius, conductivity):
        # Finite but overflowing inputs (a wrench of 1e154, a position 1e62 m away) gave silent
        # NaN: ``validation``'s ranges keep the kernel's products finite.  These name
        # the culprit; ``_within_ranges`` is the same test in one pass (every solve passes it).
        _check_finite((("object_position", position), ("desired", desired)))
        check_magnitude("object_position", position, LENGTH_RANGE[1])
        check_magnitude("desired", desired, MAX_WRENCH)
        check_magnitude("radius", radius, LENGTH_RANGE[1], LENGTH_RANGE[0])
        check_magnitude("conductivity", conductivity, CONDUCTIVITY_RANGE[1])
    weights_sqrt = model._weights_sqrt
    if model.policy == "wrench":
        if mass_matrix is not None:
            raise ValueError(
                "mass_matrix: only the inverse-dynamics policy (Eq. 18) takes a mass matrix"
            )
        transform = model._wrench_transform
    else:
        if mass_matrix is None:
            raise ValueError("mass_matrix: required for the inverse-dynamics policy (Eq. 18)")
        transform = _mass_transform(weights_sqrt, mass_matrix)
    return _unchecked_arguments(
        model, position, desired, radius, conductivity, transform, model.frequency_hz
    )


def _unchecked_arguments(model, position, desired, radius, conductivity, transform, frequency_hz):
    """``_kernel_arguments`` after its checks (floats and (3,), (6,) arrays in range, A given);
    still raises where a source lies inside the sphere."""
    if model.planar:
        position = np.array([position[0], position[1], 0.0])
    rho = position - model._usable_positions
    distance = np.sqrt((rho * rho).sum(axis=1))
    if (distance <= radius).any():
        inside = model._sources[distance <= radius].tolist()
        raise ValueError(
            f"source_positions: sources {inside} lie inside the sphere (|rho| <= radius = "
            f"{radius}); the model needs |rho| > r and is trustworthy for |rho| > 1.5 r"
        )
    if model._table is None:  # "exact": the sphere's multipole solution
        from eddy_drake.physics import exact

        magnitudes = exact.canonical_magnitudes_per_dipole_squared(
            distance, radius, conductivity, frequency_hz
        )
    else:
        offsets = _log_offsets(model, radius, conductivity, frequency_hz)
        magnitudes = magnitudes_from_log_offsets(offsets, distance, model._table)
    return (
        rho / distance[:, None],
        np.ascontiguousarray(magnitudes),
        _LOCAL_BASIS,
        transform,
        model._weights_sqrt * desired,
    )


def _log_offsets(model, radius: float, conductivity: float, frequency_hz: float) -> np.ndarray:
    """Eq. 1's distance-free part (5,), once per sphere: r and sigma change only when estimated."""
    key = (radius, conductivity, frequency_hz)
    offsets = model._log_offsets.get(key)
    if offsets is None:
        if len(model._log_offsets) >= 64:
            model._log_offsets.clear()
        offsets = log_magnitude_offsets(
            radius, conductivity, frequency_hz, model._table, derivative=False
        )[0]
        model._log_offsets[key] = offsets
    return offsets


def _within_ranges(position, desired, radius: float, conductivity: float) -> bool:
    """Every check of ``_kernel_arguments``'s ranges at once (NaN fails every comparison)."""
    high = LENGTH_RANGE[1]
    return (
        all(abs(value) <= high for value in _floats(position))
        and all(abs(value) <= MAX_WRENCH for value in _floats(desired))
        and LENGTH_RANGE[0] <= radius <= high
        and conductivity <= CONDUCTIVITY_RANGE[1]
    )


def _floats(values) -> list:
    return values.tolist() if isinstance(values, np.ndarray) else values


def _overflow_error() -> ValueError:
    return ValueError("radius/conductivity/frequency_hz: the model's wrench overflows float64 here")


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
    if all(np.isfinite(array).all() for _, array in named_arrays):
        return
    for name, array in named_arrays:
        if not np.isfinite(array).all():
            raise ValueError(f"{name}: must be finite (got NaN or Inf in {array!r})")


def _mass_transform(weights_sqrt: np.ndarray, mass_matrix) -> np.ndarray:
    """A = Q^1/2 M^-1 (6, 6) for a diagonal (6,) or full (6, 6) mass matrix, validated."""
    mass = _float_array("mass_matrix", mass_matrix, None)
    if mass.shape == (6,):
        if not (np.isfinite(mass).all() and (mass > 0.0).all()):
            raise ValueError(f"mass_matrix: diagonal entries must be finite and > 0 (got {mass!r})")
        return _diagonal_mass_transform(weights_sqrt, mass)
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
    return np.ascontiguousarray(weights_sqrt[:, None] * np.linalg.inv(mass))


def _diagonal_mass_transform(weights_sqrt: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """A = Q^1/2 M^-1 for a diagonal M (6,) (unchecked)."""
    return np.diag(weights_sqrt / mass)
