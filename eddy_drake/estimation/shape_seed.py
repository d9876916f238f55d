"""The shape-seeded start (§6): the sphere parameters (r, sigma) that best fit a geometry's response.

The paper's §6 proposes better initial object parameters from a geometry estimate.  Given the
wrench a shape's response produces (the FEM world's, ``fem.WorldObject``, or any other answer for
a known shape), the seed samples ``SAMPLE_COUNT`` source-object configurations over the workspace
(object position uniform in the workspace box, orientation uniform (yaw only when planar), one
source at a time with a uniformly random rotation axis, a fixed ``SEED``) and fits the controller's
sphere model (Eqs. 2-16 through Eq. 1's magnitudes, the controller's coefficient set) to those
wrenches with the batch identification itself (``batch.batch_identify``, Eq. 22 on Eq. 21):

    L_w = sum_p || M(lambda) a_p - w(x_p, lambda, eta_p) - d_p ||_Q^2  with a_p = 0, d_p = -w_true,p,

which is sum_p || w_true,p - w(x_p, lambda, eta_p) ||_Q^2: Eq. 21 with the observed wrench in
place of the drag, so the mass (and the density) drops out.  Q normalises each wrench component by
its mean square over the samples, so forces and torques count alike and the loss is a sum of
relative squared errors.

The fit's residual is reported per component, relative: ||w_true,k - w_k|| / ||w_true,k|| over the
samples.  The information at the optimum (``information.information``) is that of the same loss;
``prior_weight`` turns it into Eq. 25's weight (its docstring says how).

The tensor seed (``fit_tensor``): the identified anisotropic response of
``physics.tensor_response`` is linear in its unknowns, w_p = G_p theta, so the same configurations
and the same Q give theta by weighted linear least squares,

    theta* = argmin_theta sum_p || w_true,p - G_p theta ||_Q^2,

solved by the SVD with the singular values below ``TENSOR_RCOND`` of the largest dropped: the
minimum-norm theta, zero along what the workspace does not excite (yaw-only orientations in the
tank leave part of the tensor unseen).  Its residual is reported as the sphere's.

A seed costs FEM evaluations: ``cached_shape_seed`` stores it under the content key of its inputs
(``common.content_keys``), written atomically and sealed with its digest, verified on load (a file
that fails is recomputed and replaced).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eddy_drake.common import content_keys, rotations
from eddy_drake.common.atomic_io import atomic_save_npz
from eddy_drake.common.options import CoefficientSet
from eddy_drake.estimation.batch import batch_identify
from eddy_drake.estimation.data import IdentificationData, ModelSpec, from_scaled, to_scaled
from eddy_drake.estimation.information import Information, information, information_from_hessian
from eddy_drake.estimation.losses import prepare_batch, unit_magnitudes
from eddy_drake.physics import fem, object_library, shapes, tensor_response
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ

#: Source-object configurations the seed samples (one wrench of 6 components each).
SAMPLE_COUNT = 400

#: The sampling's random seed (the seed is a deterministic function of its inputs).
SEED = 0

#: The cache's code version: bump it when the seed's algorithm changes (old files then miss).
CODE_VERSION = "seed-1"

#: The largest Eq. 25 weight a seed gives (the scenario's bound on ``estimator.prior_weight``).
MAX_PRIOR_WEIGHT = 1e9

#: The tensor seed's cache version (with ``CODE_VERSION``): bump it when its fit changes.
TENSOR_CODE_VERSION = "tensor-1"

#: The tensor fit's relative singular-value floor (directions below it are left at zero).
TENSOR_RCOND = 1e-8

#: The dipole strength of the sampled commands, A m^2: the sphere model's wrench and the
#: response's are both quadratic in it, so it only sets the wrenches' unit.
SAMPLE_DIPOLE = 1.0


@dataclass(frozen=True)
class Workspace:
    """Where the seed samples configurations.

    Attributes:
        source_positions: (n, 3) the sources, m.
        lower, upper: (3,) the box the object's position is drawn from, m (lower <= upper).
        planar: orientations about z only (the tank's raft), else uniform over SO(3).
    """

    source_positions: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    planar: bool = False

    def __post_init__(self):
        sources = np.asarray(self.source_positions, dtype=float)
        if sources.ndim != 2 or sources.shape[1] != 3 or len(sources) == 0:
            raise ValueError(f"source_positions: expected shape (n, 3), got {sources.shape}")
        lower = np.asarray(self.lower, dtype=float).reshape(3)
        upper = np.asarray(self.upper, dtype=float).reshape(3)
        if not (np.isfinite(sources).all() and np.isfinite(lower).all()):
            raise ValueError("source_positions, lower: must be finite")
        if not (np.isfinite(upper).all() and np.all(lower <= upper)):
            raise ValueError(f"lower, upper: expected lower <= upper (got {lower}, {upper})")
        object.__setattr__(self, "source_positions", sources)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "planar", bool(self.planar))


@dataclass(frozen=True)
class Configurations:
    """Sampled configurations: object positions (N, 3), rotations (N, 3, 3) world_R_body, the
    active source's position (N, 3) and its unit rotation axis (N, 3)."""

    positions: np.ndarray
    rotations: np.ndarray
    sources: np.ndarray
    omega_hats: np.ndarray

    @property
    def count(self) -> int:
        return len(self.positions)


@dataclass(frozen=True)
class ShapeSeed:
    """The sphere that best fits a shape's response over a workspace.

    Attributes:
        radius, conductivity: the fitted (r, sigma), m and S/m.
        residual: (6,) relative residual per wrench component [f, tau] (module docstring).
        information: the loss's Gauss-Newton information at the optimum (``Information``).
        samples: the configurations that entered the fit.
        converged: the batch identification's stopping test passed.
    """

    radius: float
    conductivity: float
    residual: np.ndarray
    information: Information
    samples: int
    converged: bool

    @property
    def params(self) -> np.ndarray:
        return np.array([self.radius, self.conductivity])


def sample_configurations(
    workspace: Workspace, count: int = SAMPLE_COUNT, seed: int = SEED
) -> Configurations:
    """``count`` configurations drawn from ``workspace`` with ``numpy.random.default_rng(seed)``."""
    if int(count) < 2:
        raise ValueError(f"count: at least 2 (got {count!r})")
    rng = np.random.default_rng(int(seed))
    count = int(count)
    positions = workspace.lower + rng.random((count, 3)) * (workspace.upper - workspace.lower)
    if workspace.planar:
        yaw = rng.uniform(-np.pi, np.pi, count)
        quaternions = np.column_stack(
            [np.cos(yaw / 2), np.zeros(count), np.zeros(count), np.sin(yaw / 2)]
        )
    else:  # uniform on SO(3): a normalised 4D Gaussian
        quaternions = rng.standard_normal((count, 4))
        quaternions /= np.linalg.norm(quaternions, axis=1, keepdims=True)
    matrices = np.stack([rotations.quaternion_to_matrix(q) for q in quaternions])
    sources = workspace.source_positions[rng.integers(len(workspace.source_positions), size=count)]
    axes = rng.standard_normal((count, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return Configurations(positions, matrices, sources, axes)


def fem_wrenches(shape, conductivity: float, configurations: Configurations, frequency_hz: float):
    """(wrenches (N, 6), kept (N,) bool): the FEM world's wrench (``fem.WorldObject.wrench``) at
    each configuration; a configuration the world refuses (``fem.FitError``: a source too close
    for the response) is not kept."""
    world = fem.WorldObject(shapes.normalize_shape(shape), conductivity)
    wrenches = np.zeros((configurations.count, 6))
    kept = np.zeros(configurations.count, dtype=bool)
    phasors = fem.phasors_from_rotating(configurations.omega_hats, SAMPLE_DIPOLE)
    for i in range(configurations.count):
        try:
            wrenches[i] = world.wrench(
                configurations.positions[i],
                configurations.rotations[i],
                configurations.sources[i : i + 1],
                phasors[i : i + 1],
                frequency_hz,
            )
        except fem.FitError:
            continue
        kept[i] = True
    return wrenches, kept


def _checked_wrenches(wrenches, configurations: Configurations) -> np.ndarray:
    """The wrenches to fit, (N, 6) finite and not all zero (ValueError naming them if not)."""
    wrenches = np.asarray(wrenches, dtype=float)
    if wrenches.shape != (configurations.count, 6) or not np.isfinite(wrenches).all():
        raise ValueError(f"wrenches: expected finite (N, 6) with N = {configurations.count}")
    if not np.any(wrenches != 0.0):
        raise ValueError("wrenches: all zero (the shape gives no wrench to fit)")
    return wrenches


def _component_weights(wrenches: np.ndarray) -> np.ndarray:
    """Q (6,): 1 / mean square of each component (0 for a component that is zero throughout)."""
    mean_square = np.mean(wrenches**2, axis=0)
    scale = np.max(mean_square)
    return np.where(mean_square > 1e-24 * scale, 1.0 / np.maximum(mean_square, 1e-300), 0.0)


def _fit_spec(wrenches, coefficients: CoefficientSet, frequency_hz: float) -> ModelSpec:
    return ModelSpec(
        frequency_hz=frequency_hz,
        coefficients=coefficients,
        weights=_component_weights(wrenches),
        loss="wrench",
    )


def _wrench_batch(configurations: Configurations, wrenches: np.ndarray, spec: ModelSpec):
    """The PreparedBatch of Eq. 21 whose loss is sum_p ||w_true,p - w_p||_Q^2 (module docstring):
    each configuration a pair of samples at rest, the observed wrench as the drag's negative."""
    count = configurations.count
    doubled = np.repeat(np.arange(count), 2)
    command_valid = np.tile([True, False], count)  # pairs (2i, 2i + 1) only
    data = IdentificationData(
        positions=configurations.positions[doubled],
        velocities=np.zeros((2 * count, 6)),
        source_positions=configurations.sources[doubled],
        omega_hats=configurations.omega_hats[doubled],
        dipole_strengths=np.full(2 * count, SAMPLE_DIPOLE),
        valid=np.ones(2 * count, dtype=bool),
        dt=1.0,
        command_valid=command_valid,
    )
    batch = prepare_batch(data, spec)
    return dataclasses.replace(batch, drag=-np.asarray(wrenches, dtype=float))


def _starts(shape, conductivity: float, spec: ModelSpec) -> list[np.ndarray]:
    """The fit's starts: the equivalent-volume sphere of the material, and the box's middle."""
    radius = object_library.equal_volume_radius(shapes.volume(shape))
    return [spec.clip([radius, conductivity]), from_scaled(0.5 * (spec.lower + spec.upper))]


def fit_sphere(
    configurations: Configurations,
    wrenches,
    *,
    coefficients: CoefficientSet = "fea",
    frequency_hz: float = DEFAULT_FREQUENCY_HZ,
    starts,
) -> ShapeSeed:
    """The sphere model's (r, sigma) fitted to ``wrenches`` (N, 6) at ``configurations`` by Eq. 22
    on Eq. 21 (module docstring) from each of ``starts`` ((r, sigma) pairs); the lowest loss wins."""
    wrenches = _checked_wrenches(wrenches, configurations)
    spec = _fit_spec(wrenches, coefficients, frequency_hz)
    batch = _wrench_batch(configurations, wrenches, spec)
    results = [batch_identify(batch, spec, spec.clip(start)) for start in starts]
    best = min(results, key=lambda result: result.loss)
    params = best.params
    z = to_scaled(params)
    predicted = np.einsum("pij,j->pi", batch.basis, _magnitudes(z, spec))
    residual = relative_residual(wrenches, predicted)
    return ShapeSeed(
        float(params[0]),
        float(params[1]),
        residual,
        information(params, batch, spec),
        configurations.count,
        best.converged,
    )


@dataclass(frozen=True)
class TensorSeed:
    """The anisotropic response (``physics.tensor_response``) that best fits a shape's response.

    Attributes:
        order: the response's order (1 or 2); symmetric: R~ symmetric (reciprocity).
        theta: the fitted parameters (``tensor_response`` layout).
        residual: (6,) relative residual per wrench component [f, tau] (module docstring).
        information: G^T Q G (P, P) of the fit, Q the component weights.
        rank: the directions of theta the configurations determine (``TENSOR_RCOND``).
        samples: the configurations that entered the fit.
    """

    order: int
    symmetric: bool
    theta: np.ndarray
    residual: np.ndarray
    information: np.ndarray
    rank: int
    samples: int


def tensor_basis(configurations: Configurations, order: int, symmetric: bool = True) -> np.ndarray:
    """(N, 6, P): the world wrench basis G_p of each configuration (one source rotating at
    ``SAMPLE_DIPOLE``), w_p = G_p theta."""
    phasors = fem.phasors_from_rotating(configurations.omega_hats, SAMPLE_DIPOLE)
    rows = []
    for i in range(configurations.count):
        model = tensor_response.TensorResponseModel(
            configurations.sources[i : i + 1], order, symmetric
        )
        rows.append(
            model.basis(configurations.positions[i], configurations.rotations[i], phasors[i])
        )
    return np.stack(rows)


def relative_residual(wrenches, predicted) -> np.ndarray:
    """(6,) ||w_true,k - w_k|| / ||w_true,k|| over the samples (0 for a component that is zero)."""
    error = np.sqrt(np.sum((np.asarray(wrenches) - predicted) ** 2, axis=0))
    size = np.sqrt(np.sum(np.asarray(wrenches) ** 2, axis=0))
    return np.where(size > 0.0, error / np.maximum(size, 1e-300), 0.0)


def fit_tensor(
    configurations: Configurations, wrenches, order: int = 1, symmetric: bool = True
) -> TensorSeed:
    """theta of ``order`` fitted to ``wrenches`` (N, 6) at ``configurations`` by weighted linear
    least squares (module docstring)."""
    wrenches = _checked_wrenches(wrenches, configurations)
    basis = tensor_basis(configurations, order, symmetric)
    return fit_tensor_basis(basis, wrenches, order, symmetric)


def fit_tensor_basis(basis, wrenches, order: int = 1, symmetric: bool = True) -> TensorSeed:
    """``fit_tensor`` on the wrench bases G_p (N, 6, P) of any commands (one source rotating, or
    superposed phasors: ``TensorResponseModel.basis``) and the wrenches w_p (N, 6) there, each
    component weighted by 1 / its mean square."""
    basis = np.asarray(basis, dtype=float)
    wrenches = np.asarray(wrenches, dtype=float)
    root = np.sqrt(_component_weights(wrenches))
    matrix = (root[None, :, None] * basis).reshape(-1, basis.shape[-1])
    target = (root[None, :] * wrenches).reshape(-1)
    theta, _, rank, _ = np.linalg.lstsq(matrix, target, rcond=TENSOR_RCOND)
    predicted = np.einsum("pkj,j->pk", basis, theta)
    return TensorSeed(
        order,
        symmetric,
        theta,
        relative_residual(wrenches, predicted),
        matrix.T @ matrix,
        int(rank),
        len(wrenches),
    )


def _magnitudes(z, spec: ModelSpec) -> np.ndarray:
    return unit_magnitudes(z, spec, derivatives=False)[0]


@dataclass(frozen=True)
class SeedOptions:
    """How a seed is computed: Eq. 1's ``coefficients`` set of the sphere model, the drive's
    ``frequency_hz``, the sample ``count`` and the sampling's random ``seed``."""

    coefficients: CoefficientSet = "fea"
    frequency_hz: float = DEFAULT_FREQUENCY_HZ
    count: int = SAMPLE_COUNT
    seed: int = SEED


def fem_samples(
    shape, conductivity: float, workspace: Workspace, options: SeedOptions = SeedOptions()
) -> tuple[Configurations, np.ndarray]:
    """The configurations of ``workspace`` the FEM world answers and its wrenches there (N, 6)."""
    configurations = sample_configurations(workspace, options.count, options.seed)
    wrenches, kept = fem_wrenches(shape, conductivity, configurations, options.frequency_hz)
    if np.count_nonzero(kept) < 2:
        raise ValueError(
            "workspace: the FEM world refuses nearly every sampled configuration (sources too "
            "close to the object)"
        )
    configurations = Configurations(
        configurations.positions[kept],
        configurations.rotations[kept],
        configurations.sources[kept],
        configurations.omega_hats[kept],
    )
    return configurations, wrenches[kept]


def shape_seed(
    shape, conductivity: float, workspace: Workspace, options: SeedOptions = SeedOptions()
) -> ShapeSeed:
    """The seed of ``shape`` (a shape spec) of ``conductivity`` over ``workspace``: the FEM world's
    wrenches at ``options.count`` sampled configurations, fitted by ``fit_sphere``."""
    configurations, wrenches = fem_samples(shape, conductivity, workspace, options)
    return fit_shape_sphere(shape, conductivity, configurations, wrenches, options)


def fit_shape_sphere(
    shape, conductivity: float, configurations: Configurations, wrenches, options: SeedOptions
) -> ShapeSeed:
    """``fit_sphere`` of ``shape``'s wrenches from the seed's starts (the equivalent-volume sphere
    of the material and the box's middle)."""
    coefficients, frequency_hz = options.coefficients, options.frequency_hz
    return fit_sphere(
        configurations,
        wrenches,
        coefficients=coefficients,
        frequency_hz=frequency_hz,
        starts=_starts(shape, conductivity, _fit_spec(wrenches, coefficients, frequency_hz)),
    )


def sphere_wrenches(
    params, configurations: Configurations, options: SeedOptions = SeedOptions()
) -> np.ndarray:
    """(N, 6) the sphere model's wrenches (Eq. 1's magnitudes, ``options.coefficients``) of
    (r, sigma) ``params`` at ``configurations``: what ``fit_sphere`` predicts."""
    spec = _fit_spec(np.ones((1, 6)), options.coefficients, options.frequency_hz)
    batch = _wrench_batch(configurations, np.zeros((configurations.count, 6)), spec)
    return np.einsum("pij,j->pi", batch.basis, _magnitudes(to_scaled(params), spec))


def prior_weight(seed: ShapeSeed) -> float:
    """Eq. 25's weight from the seed (a choice): 1 / s^2 with s the largest prior "std" of z.

    The fit's residual is model mismatch, not noise: it does not average out over samples.  So
    the std of each scaled parameter is taken as the Cramer-Rao one of a single configuration
    whose normalised wrench error is the fit's RMS relative residual e:
    s_i^2 = e^2 N (J^T Q J)^-1_ii (``information.matrix`` is J^T Q J over the N samples).  The
    estimator's prior weight is 1 / s^2 in its scaled variables (a weight of 1e4 is a std of
    0.01), with s the larger of the two (the weight is isotropic).  A shape the sphere model
    fits poorly gets a weak prior; an exact sphere a firm one.

    A singular information (a direction the fit does not determine) gives 0 (no prior); a
    perfect fit gives ``MAX_PRIOR_WEIGHT``.
    """
    matrix = seed.information.matrix
    error = float(np.sqrt(np.mean(np.asarray(seed.residual) ** 2)))
    if not seed.information.eigenvalues[0] > 0.0:
        return 0.0
    variances = error**2 * seed.samples * np.diag(np.linalg.inv(matrix))
    largest = float(np.max(variances))
    if not np.isfinite(largest):
        return 0.0
    return MAX_PRIOR_WEIGHT if largest <= 1.0 / MAX_PRIOR_WEIGHT else 1.0 / largest


def seed_cache_dir() -> Path:
    """Where seeds are cached: ``EDDY_DRAKE_SEED_CACHE``, else ~/.cache/eddy_drake/seeds."""
    return Path(
        os.environ.get("EDDY_DRAKE_SEED_CACHE", Path.home() / ".cache" / "eddy_drake" / "seeds")
    )


def seed_key(shape, conductivity, workspace: Workspace, options: SeedOptions) -> str:
    """The 20-hex-digit content key of a seed's inputs (floats rounded, ``content_keys``)."""
    inputs = {
        "shape": shapes.normalize_shape(shape),
        "conductivity": float(conductivity),
        "sources": workspace.source_positions,
        "lower": workspace.lower,
        "upper": workspace.upper,
        "planar": workspace.planar,
        "options": dataclasses.asdict(options),
        "code": CODE_VERSION,
    }
    text = json.dumps(content_keys.key_data(inputs), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def cached_shape_seed(
    shape,
    conductivity: float,
    workspace: Workspace,
    options: SeedOptions = SeedOptions(),
    *,
    cache_dir=None,
) -> ShapeSeed:
    """``shape_seed``, loaded from the cache (``cache_dir``, default ``seed_cache_dir()``) when a
    verified file of its inputs' key exists, else computed and stored (atomically, sealed)."""
    key = seed_key(shape, conductivity, workspace, options)
    return _cached(
        key,
        lambda: shape_seed(shape, conductivity, workspace, options),
        _seed_arrays,
        _seed_from_arrays,
        cache_dir,
    )


def cached_tensor_seed(
    shape,
    conductivity: float,
    workspace: Workspace,
    options: SeedOptions = SeedOptions(),
    order: int = 1,
    *,
    cache_dir=None,
) -> TensorSeed:
    """``fit_tensor`` of ``shape``'s FEM wrenches over ``workspace`` (``fem_samples``), cached as
    ``cached_shape_seed`` under its inputs' key with the order."""
    base = seed_key(shape, conductivity, workspace, options)
    key = hashlib.sha256(f"{base}:{TENSOR_CODE_VERSION}:{int(order)}".encode()).hexdigest()[:20]

    def compute() -> TensorSeed:
        configurations, wrenches = fem_samples(shape, conductivity, workspace, options)
        return fit_tensor(configurations, wrenches, order)

    return _cached(key, compute, _tensor_arrays, _tensor_from_arrays, cache_dir)


def _cached(key: str, compute, to_arrays, from_arrays, cache_dir):
    """The seed stored under ``key`` if its file verifies, else ``compute()`` stored there."""
    path = Path(seed_cache_dir() if cache_dir is None else cache_dir) / f"{key}.npz"
    if path.exists():
        arrays, _ = content_keys.read_sealed_npz(path, key)
        if arrays is not None:
            return from_arrays(arrays)
    result = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_save_npz(path, **content_keys.seal_arrays(to_arrays(result), key))
    return result


def _tensor_arrays(result: TensorSeed) -> dict[str, np.ndarray]:
    return {
        "order": np.array(result.order),
        "symmetric": np.array(result.symmetric),
        "theta": np.asarray(result.theta, dtype=float),
        "residual": np.asarray(result.residual, dtype=float),
        "information": np.asarray(result.information, dtype=float),
        "rank": np.array(result.rank),
        "samples": np.array(result.samples),
    }


def _tensor_from_arrays(arrays: dict) -> TensorSeed:
    return TensorSeed(
        int(arrays["order"]),
        bool(arrays["symmetric"]),
        np.asarray(arrays["theta"], dtype=float),
        np.asarray(arrays["residual"], dtype=float),
        np.asarray(arrays["information"], dtype=float),
        int(arrays["rank"]),
        int(arrays["samples"]),
    )


def _seed_arrays(result: ShapeSeed) -> dict[str, np.ndarray]:
    return {
        "params": result.params,
        "residual": np.asarray(result.residual, dtype=float),
        "information": np.asarray(result.information.matrix, dtype=float),
        "samples": np.array(result.samples),
        "converged": np.array(result.converged),
    }


def _seed_from_arrays(arrays: dict) -> ShapeSeed:
    params = np.asarray(arrays["params"], dtype=float)
    z = to_scaled(params)
    return ShapeSeed(
        float(params[0]),
        float(params[1]),
        np.asarray(arrays["residual"], dtype=float),
        information_from_hessian(z, 2.0 * np.asarray(arrays["information"], dtype=float)),
        int(arrays["samples"]),
        bool(arrays["converged"]),
    )
