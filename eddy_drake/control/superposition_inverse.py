"""Eqs. 17-18 over every source at once: the superposition inverse (the paper's §6).

The command is the stacked phasor M in C^{3n} (``eddy_drake.physics.superposition``), the wrench
w_k = Re(M^H H_k M) for the Hermitian H_k of a wrench model at the object's pose, and the policy
minimises, as Eq. 17 (wrench) or Eq. 18 (inverse dynamics),

    ||y - A w(M)||^2,   y = Q^1/2 w_des, A = Q^1/2   or   y = Q^1/2 a_des, A = Q^1/2 M_b^-1,

subject to every hardware limit (``eddy_drake.rig.phasor_drive``), plus, with a power weight
lambda > 0 (``controller.power_weight``), the coil power as a cost:

    ||y - A w(M)||^2 + |y|^2 P(M) min(lambda / P_ref, PRICE_CAP / P_min(y)),
    P(M) = Re(M^H W M) = sum_coils R_c |I_c|^2 / 2,

W the driver's current mapping (``phasor_drive.power_matrix``), P_ref the power of one source's
rotating dipole at the cap (``phasor_drive.reference_power``) and P_min(y) the least power whose
wrench reaches the target's size along it, min {P(M) : yhat . A w(M) = |y|} (``least_power``).
lambda is dimensionless: at lambda = 1 spending one source's full power costs as much as missing
the whole target (the cost of M = 0).  The cap: pushing with the least-power shape a fraction s of
the way to the target costs (1 - s)^2 + mu s, mu = lambda P_min / P_ref, so the push is 1 - mu / 2
and none from mu = 2 on.  P_min grows with |y| (the power a target needs does), so against P_ref
alone a weight that leaves the small targets near the goal untouched stops pushing on large ones,
and an object that drifts grows its targets until it is not pushed at all.  Priced at most
PRICE_CAP / P_min (mu <= 1), the push is never less than half the least-power one.  Where no
command pushes along the target (P_min infinite) the term stays lambda P / P_ref; the best
command there is none.

With the default hardware the dipole cap implies the others, so the limits are exactly ||[Re M_i, Im M_i]||_2 <= m_max per source (the
peak dipole over the cycle; the largest singular value of the 3 x 2 block): a convex, compact set.
With other limits the cap is replaced by ``phasor_drive.effective_dipole_cap``, a conservative inner
bound, and the driver's ``limit_phasors`` stays the authority.  The cost is a quartic in M (a
quadratic form of quadratic forms): a nonconvex QCQP.

Scaled problem.  x = (per source Re M_i, Im M_i) / c in R^{6n} (c the cap), the scaled wrench
q_k(x) = x^T P_k x with P_k the real form of (c^2 / |y|) sum_l A_kl H_l, and f(x) = |y/|y| - q(x)|^2,
the cost in units of |y|^2 (the cost of M = 0); the bound is ||X_i||_2 <= 1.  The power term is
lambda x^T W_s x with W_s = (c^2 / P_ref) times the real form of W (for equal coil resistances
W_s = I / 2: one circular dipole at the cap, X_i^T X_i = I, has x^T W_s x = 1), scaled by
PRICE_CAP / mu where mu = lambda p_min > PRICE_CAP.  With S = sum_k yhat_k P_k, yhat . q(x) =
x^T S x, so p_min = P_min / P_ref = 1 / nu_max, nu_max the largest eigenvalue of S v = nu W_s v.

Algorithm (``superposition_kernels``, compiled):

1. Seeds: with S = sum_k yhat_k P_k, yhat . q(x) = x^T S x is the wrench component along the
   target, so the leading eigenvectors of S are the shapes that push hardest towards it.  Seeds are
   the three leading eigenvectors of S (one of each phase-rotated pair), the leading eigenvector of
   each source's own block S_ii (the one-at-a-time commands), the first eigenvector with every
   source scaled to its bound, the command one source at a time would pick (``one_at_a_time``)
   and ``RANDOM_SEEDS`` fixed pseudo-random points; each is projected and scaled.
2. Every seed takes a few projected Levenberg-Marquardt steps (6 x 6 solves: six residuals, 6n
   unknowns); the best few continue.  Each step holds the sources at their bound whose outward
   normal the step pushes against (an active set), projects onto the bounds, and then sets the
   common scale in closed form: q(t x) = t^2 q(x), so s = t^2 is linear and its best value is
   clip(yhat . q / q . q, 0, 1 / max_i sigma_1(X_i)^2), as in the one-source solver.
3. Newton polish with the exact Hessian.  The extreme points of a source's bound are the circular
   dipoles at the cap (X_i^T X_i = I), and that is where a saturated source's optimum sat in every
   dense multistart solution we inspected; so the sources the LM point has at the bound are moved
   onto them (polar factor) and optimised as rotations (3 dof each, exact Riemannian Hessian), the
   others freely; a source that would rather shrink is released and the polish repeated once.
   The best point of all wins (the polish may not beat its LM start; then the start is kept).
4. Interior-point polish (unless the target is met, f < 1e-12): from the best point pulled
   inside the caps (``BARRIER_PULL``), a log-barrier path f(x) - mu sum_i log det(I - X_i^T X_i),
   mu from ``BARRIER_START`` to ``BARRIER_END``, each stage by Newton with the exact Hessians of
   the cost and of the barrier.  The misses of steps 1-3 against a dense multistart reference
   were saturated states whose optimum has a source on a face of its cap (sigma_1 = 1 > sigma_2)
   or that the active-set LM stalls short of; the barrier sees the cap's curvature and reaches
   them from the best point found.  The better of the two points wins.
5. Never worse than one source at a time on its own objective: if the one-source command (its
   strength rescaled in closed form for the power term, as in step 2) costs less than the point
   found, it is the answer.

Measured numbers (time, agreement with a dense multistart reference) are in README and
analysis/notes/superposition.md (analysis/benchmarks/bench_superposition.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eddy_drake.common.validation import as_finite_array
from eddy_drake.control import direction_grid
from eddy_drake.physics.response_wrench import rotating_forms
from eddy_drake.physics.sources import OmnimagnetLimits
from eddy_drake.rig.phasor_drive import (
    coil_power,
    effective_dipole_cap,
    power_matrix,
    reference_power,
)

#: Seeds raced for ``RACE_ITERATIONS`` steps each; the best ``KEEP`` continue.
RACE_ITERATIONS = 8
KEEP = 4
#: Most LM steps of a kept start, and its relative stopping decrease (two steps in a row).
ITERATIONS = 60
TOLERANCE = 1e-9
#: Most Newton steps of the polish with the saturated sources on circular dipoles at the cap.
NEWTON_ITERATIONS = 30
RANDOM_SEEDS = 4
#: Interior-point polish (step 4): start pulled to this fraction of the best point, the barrier
#: weight from START down by SHRINK per stage to END, at most ITERATIONS Newton steps per stage,
#: a stage ends when the predicted decrease is below STAGE_TOLERANCE (units of |y|^2).
BARRIER_PULL = 0.95
BARRIER_START = 1e-3
BARRIER_END = 1e-9
BARRIER_SHRINK = 1e-2
BARRIER_ITERATIONS = 20
BARRIER_STAGE_TOLERANCE = 1e-8
#: The most the power term charges for the least power that reaches the target, in units of the
#: cost of missing it (module docstring: 1 keeps every push at least half the least-power one).
PRICE_CAP = 1.0


@dataclass(frozen=True)
class SuperpositionProblem:
    """One state's scaled problem (module docstring).

    Attributes:
        real_matrices: (6, 6k, 6k) P_k of the scaled problem over the k active sources.
        target: (6,) y.  transform: A, (6,) diagonal or (6, 6).
        target_norm: |y|.  cap: c, A m^2.  sources: (k,) active source indices.
        source_count: n.  matrices: (6, 3n, 3n) H_k of the model (all sources).
        power_weight: lambda (0: no power term).  scaled_power: (6k, 6k) W_s ((1, 1) zeros when
        lambda = 0).  orientations: (n, 3, 3) world_R_magnet.  limits: the hardware limits.
    """

    real_matrices: np.ndarray
    target: np.ndarray
    transform: np.ndarray
    target_norm: float
    cap: float
    sources: np.ndarray
    source_count: int
    matrices: np.ndarray
    power_weight: float = 0.0
    scaled_power: np.ndarray = None  # type: ignore[assignment]
    orientations: np.ndarray = None  # type: ignore[assignment]
    limits: OmnimagnetLimits = None  # type: ignore[assignment]

    def phasors(self, x) -> np.ndarray:
        """Scaled variables (6k,) -> phasors (n, 3) complex (zero for inactive sources)."""
        blocks = np.asarray(x, dtype=float).reshape(-1, 6) * self.cap
        out = np.zeros((self.source_count, 3), dtype=complex)
        out[self.sources] = blocks[:, :3] + 1j * blocks[:, 3:]
        return out

    def variables(self, phasors) -> np.ndarray:
        """Phasors (n, 3) -> scaled variables (6k,) of the active sources."""
        m = np.asarray(phasors, dtype=complex).reshape(-1, 3)[self.sources] / self.cap
        return np.concatenate((m.real, m.imag), axis=1).reshape(-1)

    def wrench(self, phasors) -> np.ndarray:
        m = np.asarray(phasors, dtype=complex).reshape(-1)
        return np.real(np.einsum("a,kab,b->k", m.conj(), self.matrices, m))

    def cost(self, phasors) -> float:
        """||y - A w||^2 in original units."""
        w = self.wrench(phasors)
        applied = self.transform * w if self.transform.ndim == 1 else self.transform @ w
        residual = self.target - applied
        return float(residual @ residual)

    def scaled_cost(self, x) -> float:
        """f(x) = cost / |y|^2, plus lambda x^T W_s x with a power weight (no feasibility check)."""
        x = np.asarray(x, dtype=float)
        q = np.einsum("a,kab,b->k", x, self.real_matrices, x)
        residual = self.target / self.target_norm - q
        value = float(residual @ residual)
        if self.power_weight > 0.0:
            value += self.power_weight * float(x @ self.scaled_power @ x)
        return value

    def power(self, phasors) -> float:
        """The coil power of the phasors, W (``phasor_drive.coil_power``)."""
        limits = self.limits if self.limits is not None else OmnimagnetLimits()
        orientations = (
            self.orientations
            if self.orientations is not None
            else np.broadcast_to(np.eye(3), (self.source_count, 3, 3))
        )
        return float(np.sum(coil_power(np.reshape(phasors, (-1, 3)), orientations, limits)))


@dataclass(frozen=True)
class SuperpositionResult:
    """The phasor command of Eq. 17/18 over every source, and how good it is.

    Attributes:
        phasors: (n, 3) complex dipole phasors, A m^2 (world frame; zero for inactive sources).
        wrench: (6,) the wrench they produce under the model, N and N m.
        cost: ||y - A w||^2.  target_cost: ||y||^2 (the cost of doing nothing).
        dipole_peaks: (n,) peak |m_i(t)| over the cycle, A m^2.
        saturated: (n,) True where a source is at its cap.
        power: the coil power sum_coils R_c |I_c|^2 / 2 of the phasors, W.
    """

    phasors: np.ndarray
    wrench: np.ndarray
    cost: float
    target_cost: float
    dipole_peaks: np.ndarray
    saturated: np.ndarray
    power: float = 0.0


def _real_block_form(matrices: np.ndarray) -> np.ndarray:
    """Real P (k, 6n, 6n) with Re(M^H H M) = x^T P x, x = per source (Re M_i, Im M_i)."""
    h = 0.5 * (matrices + np.conj(np.swapaxes(matrices, -1, -2)))
    forms, count = h.shape[0], h.shape[-1] // 3
    blocks = h.reshape(forms, count, 3, count, 3)
    re, im = blocks.real, blocks.imag
    top = np.concatenate((re, -im), axis=4)
    bottom = np.concatenate((im, re), axis=4)
    return np.concatenate((top, bottom), axis=2).reshape(forms, 6 * count, 6 * count)


def _transform(weights, mass_matrix):
    """A = Q^1/2 (the wrench policy, ``mass_matrix`` None) or Q^1/2 M^-1 (Eq. 18): (6,) for a
    diagonal mass, else (6, 6)."""
    weights = as_finite_array("weights", weights).reshape(-1)
    if weights.shape != (6,) or not (weights >= 0.0).all():
        raise ValueError(f"weights: expected 6 entries >= 0, got {weights!r}")
    root = np.sqrt(weights)
    if mass_matrix is None:
        return root
    mass = as_finite_array("mass_matrix", mass_matrix)
    if mass.shape == (6,):
        if not (mass > 0.0).all():
            raise ValueError(f"mass_matrix: diagonal entries must be > 0 (got {mass!r})")
        return root / mass
    if mass.shape != (6, 6):
        raise ValueError(f"mass_matrix: expected shape (6,) or (6, 6), got {mass.shape}")
    return root[:, None] * np.linalg.inv(mass)


def prepare(
    matrices,
    desired,
    weights,
    *,
    mass_matrix=None,
    limits: OmnimagnetLimits | None = None,
    active=None,
    power_weight: float = 0.0,
    orientations=None,
    coil_resistances=None,
) -> SuperpositionProblem:
    """The validated, scaled problem for model matrices H (6, 3n, 3n) at the object's pose.

    Args:
        matrices: H_k from a model's ``wrench_matrices``.
        desired: (6,) desired wrench (Eq. 17) or, with ``mass_matrix``, acceleration (Eq. 18).
        weights: (6,) diagonal of Q (>= 0).
        mass_matrix: (6,) or (6, 6) for Eq. 18, None for Eq. 17.
        limits: hardware limits (default ``OmnimagnetLimits()``).
        active: optional (n,) boolean mask of usable sources.
        power_weight: lambda >= 0 of the power term (module docstring; 0: none).
        orientations: (n, 3, 3) world_R_magnet of the sources (default identity; with equal coil
            resistances the power does not depend on them).
        coil_resistances: optional (3,) or (n, 3) ohm (default ``limits.coil_resistance_ohm``).
    """
    matrices = np.asarray(matrices, dtype=complex)
    if matrices.ndim != 3 or matrices.shape[0] != 6 or matrices.shape[1] != matrices.shape[2]:
        raise ValueError(f"matrices: expected shape (6, 3n, 3n), got {matrices.shape}")
    if matrices.shape[1] % 3 or not np.all(np.isfinite(matrices)):
        raise ValueError("matrices: expected finite (6, 3n, 3n)")
    count = matrices.shape[1] // 3
    desired = as_finite_array("desired", desired).reshape(-1)
    if desired.shape != (6,):
        raise ValueError(f"desired: expected 6 entries, got {desired.shape}")
    transform = _transform(weights, mass_matrix)
    limits = limits if limits is not None else OmnimagnetLimits()
    cap = effective_dipole_cap(limits)
    if active is None:
        sources = np.arange(count)
    else:
        mask = np.asarray(active)
        if mask.shape != (count,) or mask.dtype != bool:
            raise ValueError(f"active: expected a boolean mask of shape ({count},)")
        sources = np.flatnonzero(mask)
        if len(sources) == 0:
            raise ValueError("active: no usable source (every entry is False)")
    target = np.sqrt(as_finite_array("weights", weights).reshape(6)) * desired
    target_norm = float(np.linalg.norm(target))
    index = (3 * sources[:, None] + np.arange(3)).reshape(-1)
    reduced = matrices[:, index][:, :, index]
    applied = (
        transform[:, None, None] * reduced
        if transform.ndim == 1
        else np.einsum("kl,lab->kab", transform, reduced)
    )
    scale = cap * cap / target_norm if target_norm > 0.0 else 0.0
    power_weight = float(power_weight)
    if not np.isfinite(power_weight) or power_weight < 0.0:
        raise ValueError(f"power_weight: expected a finite value >= 0, got {power_weight!r}")
    orientations = (
        np.broadcast_to(np.eye(3), (count, 3, 3)).copy()
        if orientations is None
        else as_finite_array("orientations", orientations).reshape(count, 3, 3)
    )
    real_matrices = np.ascontiguousarray(_real_block_form(applied * scale))
    scaled_power = np.zeros((1, 1))
    if power_weight > 0.0:
        form = power_matrix(orientations, limits, coil_resistances=coil_resistances)
        reduced_form = form[index][:, index] * (
            cap * cap / reference_power(limits, coil_resistances=coil_resistances)
        )
        scaled_power = _real_block_form(reduced_form[None])[0]
        if target_norm > 0.0:
            least = least_power(real_matrices, target / target_norm, scaled_power)
            if np.isfinite(least) and power_weight * least > PRICE_CAP:
                scaled_power = scaled_power * (PRICE_CAP / (power_weight * least))
        scaled_power = np.ascontiguousarray(scaled_power)
    return SuperpositionProblem(
        real_matrices=real_matrices,
        target=target,
        transform=transform,
        target_norm=target_norm,
        cap=cap,
        sources=sources,
        source_count=count,
        matrices=matrices,
        power_weight=power_weight,
        scaled_power=scaled_power,
        orientations=orientations,
        limits=limits,
    )


def least_power(real_matrices, unit_target, scaled_power) -> float:
    """min x^T W x subject to yhat . q(x) = 1 (module docstring: P_min in the units of W), inf when
    no x pushes along yhat (x^T S x <= 0 for every x).

    Args:
        real_matrices: (6, N, N) P_k of the scaled problem.  unit_target: (6,) yhat.
        scaled_power: (N, N) W, symmetric positive definite.
    """
    s = np.einsum("k,kab->ab", unit_target, real_matrices)
    factor = np.linalg.cholesky(scaled_power)  # W = L L^T: x = L^-T z turns it into eigh(S')
    inverse = np.linalg.inv(factor)
    largest = float(np.linalg.eigvalsh(inverse @ (0.5 * (s + s.T)) @ inverse.T)[-1])
    return 1.0 / largest if largest > 0.0 else np.inf


def seeds(problem: SuperpositionProblem, single=None) -> np.ndarray:
    """The starts of step 1 of the module docstring, (s, 6k); ``single``: the one-source command
    (``one_at_a_time``, computed when not given)."""
    p = problem.real_matrices
    count = p.shape[1] // 6
    yhat = problem.target / problem.target_norm
    s = np.einsum("k,kab->ab", yhat, p)
    _, vectors = np.linalg.eigh(s)
    starts = [vectors[:, -1], vectors[:, -3]]
    if vectors.shape[1] >= 6:
        starts.append(vectors[:, -5])
    leading = vectors[:, -1].reshape(count, 6)
    norms = np.linalg.norm(leading, axis=1, keepdims=True)
    starts.append((leading / np.where(norms > 0.0, norms, 1.0)).reshape(-1))
    for i in range(count):
        block = s[6 * i : 6 * i + 6, 6 * i : 6 * i + 6]
        _, local = np.linalg.eigh(block)
        start = np.zeros(6 * count)
        start[6 * i : 6 * i + 6] = local[:, -1]
        starts.append(start)
    starts.append(one_at_a_time(problem) if single is None else single)
    rng = np.random.default_rng(12345)
    starts.extend(rng.normal(size=(RANDOM_SEEDS, 6 * count)))
    return np.ascontiguousarray(np.array(starts))


def one_at_a_time(problem: SuperpositionProblem) -> np.ndarray:
    """The one-source command of Eqs. 17-18 on the problem's own model, as scaled variables (6k,).

    Source i rotating about the unit axis w at s = m^2 / c^2 has the scaled phasor
    sqrt(s) (u - j v), u x v = w, and the scaled wrench s G_i(w) with G_i the quadratic of its
    diagonal block (``response_wrench.rotating_forms``); the best source, axis and s of the
    tracking residual alone (no power term: the command one source at a time would pick) come
    from the known-shape inverse's kernel (``response_kernels.solve``).
    """
    from eddy_drake.control import response_kernels  # compiled on first use

    p = problem.real_matrices
    count = p.shape[1] // 6
    blocks = np.empty((count, 6, 3, 3), dtype=complex)
    for i in range(count):
        rows = slice(6 * i, 6 * i + 3)
        blocks[i] = p[:, rows, rows] + 1j * p[:, 6 * i + 3 : 6 * i + 6, rows]
    quadratic, linear = rotating_forms(blocks)
    j, s, _, axis = response_kernels.solve(
        quadratic,
        linear,
        problem.target / problem.target_norm,
        direction_grid.GRID,
        direction_grid.GRID_FEATURES,
        direction_grid.GRID_NEIGHBOURS,
    )
    axis = np.asarray(axis) / np.linalg.norm(axis)
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    x = np.zeros(6 * count)
    x[6 * j : 6 * j + 6] = np.sqrt(s) * np.concatenate((u, -v))
    return x


def solve(problem: SuperpositionProblem) -> SuperpositionResult:
    """The best phasors found for the problem (compiled multistart, module docstring)."""
    from eddy_drake.control import superposition_kernels as kernels  # compiled on the first solve

    count = len(problem.sources)
    if problem.target_norm == 0.0:
        x = np.zeros(6 * count)
    else:
        single = one_at_a_time(problem)
        x, _ = kernels.solve_hybrid_with_power(
            problem.real_matrices,
            problem.target / problem.target_norm,
            seeds(problem, single),
            count,
            RACE_ITERATIONS,
            KEEP,
            ITERATIONS,
            NEWTON_ITERATIONS,
            TOLERANCE,
            problem.scaled_power,
            problem.power_weight,
        )
        x = kernels.project(x, count)  # exact feasibility (the kernel's points already are)
        y = problem.target / problem.target_norm
        f = problem.scaled_cost(x)
        if f > 1e-12:
            polished, _ = kernels.barrier_newton(
                problem.real_matrices,
                y,
                BARRIER_PULL * x,
                count,
                BARRIER_START,
                BARRIER_END,
                BARRIER_SHRINK,
                BARRIER_ITERATIONS,
                BARRIER_STAGE_TOLERANCE,
                problem.scaled_power,
                problem.power_weight,
            )
            polished = kernels.project(polished, count)
            if problem.scaled_cost(polished) < f:
                x = polished
        # Step 5: never worse than the one-source command on this objective.
        single = kernels.best_scale(
            problem.real_matrices,
            y,
            single,
            count,
            problem.scaled_power,
            problem.power_weight,
        )
        if problem.scaled_cost(single) < problem.scaled_cost(x):
            x = single
    phasors = problem.phasors(x)
    m = phasors
    norm_squared = np.sum(np.abs(m) ** 2, axis=1)
    peaks = np.sqrt(0.5 * (norm_squared + np.abs(np.sum(m * m, axis=1))))
    return SuperpositionResult(
        phasors=phasors,
        wrench=problem.wrench(phasors),
        cost=problem.cost(phasors),
        target_cost=problem.target_norm**2,
        dipole_peaks=peaks,
        saturated=peaks >= problem.cap * (1.0 - 1e-6),
        power=problem.power(phasors),
    )


def solve_forms(matrices, desired, weights, **options) -> SuperpositionResult:
    """``solve(prepare(matrices, desired, weights, **options))``: the superposed step on the forms
    H_k (6, 3n, 3n) an object model gives at its pose, the one path of every model (the
    controller's, ``response_inverse.KnownShapeInverse``, ``tensor_inverse.TensorInverse``)."""
    return solve(prepare(matrices, desired, weights, **options))


def solve_wrench(model, object_position, desired_wrench, weights, **options):
    """Eq. 17 over every source at once for a wrench model at ``object_position``."""
    return solve_forms(model.wrench_matrices(object_position), desired_wrench, weights, **options)


def solve_acceleration(
    model, object_position, desired_acceleration, weights, mass_matrix, **options
):
    """Eq. 18 over every source at once for a wrench model at ``object_position``."""
    if mass_matrix is None:
        raise ValueError("mass_matrix: required for the inverse-dynamics policy (Eq. 18)")
    return solve_forms(
        model.wrench_matrices(object_position),
        desired_acceleration,
        weights,
        mass_matrix=mass_matrix,
        **options,
    )
