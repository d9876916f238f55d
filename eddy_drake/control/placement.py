"""Source placement (the paper's §6): fixed source positions that maximise the worst-case authority
over a task's path, within mounting limits.

The problem.  Path points x_k (the scenario's reference sampled along its arc length, corners
included), wrench directions e_d in groups g (forces; torques when the task turns the object) and a
mount (``PlaneMount``: a rectangle on the plane z = depth under the tank; ``ShellMount``: a
spherical shell c + [r_min, r_max] around the 6-DOF workspace; both with a minimum distance between
sources).  The placement maximises

    J(P) = min_g min_{k, d in g} A(P; x_k, e_d) / R_g,    R_g = min_{k, d in g} A(P0; x_k, e_d)

the worst-case authority relative to the default layout P0's (so J(P0) = 1, and force and torque
are unit-free), where A is ``eddy_drake.control.authority``'s largest e . w:

* one at a time (the paper's actuation): max over sources of the exact axis maximum
  (``authority.one_at_a_time_exact``), for the chosen one-source model (the world's exact sphere,
  the dipole-order model or a Table 1 set);
* superposition: a lower bound, the better of one at a time and the leading eigenvector of each
  S_e scaled into the per-source dipole cap (``authority.superposition_lower_bound``).

Nonconvexity.  A is a maximum over sources of maxima over axes and J a minimum over path points and
directions: J is nonsmooth and has many local optima (every permutation and every symmetry image of
an optimum is one).  The optimiser is a multistart: the default layout, symmetric variants of it
(scaled, rotated, rings; for the shell, rotated maximal-separation sets) and seeded random starts,
each refined on a smooth surrogate, the soft-min -tau log mean exp(-a / tau) over (k, d) of the
soft-max tau_s log sum exp(A_i / tau_s) over sources (finite-difference gradients), in two stages:
L-BFGS-B at tau = 0.1 with a quadratic penalty on source pairs closer than the minimum separation,
then SLSQP at tau = 0.02 with the separations as hard constraints.  Every start and every refined point that respects the mount is scored by
the true J; the best is returned, so the result is never worse than the default start (when the
default respects the mount).  The spread of the refined values is reported: a global optimum is
not certified.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np
from scipy.optimize import minimize

from eddy_drake.common.options import Actuation, OneSourceModel, choices
from eddy_drake.common.validation import as_finite_array
from eddy_drake.control import authority
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ, DEFAULT_MAX_DIPOLE
from eddy_drake.physics.sources import equidistant_layout

#: Minimum distance between two source centres, m (the Omnimagnet's body; the paper gives no size).
DEFAULT_MIN_SEPARATION = 0.08
#: Path samples along the arc length (the waypoints are added to them).
DEFAULT_PATH_POINTS = 40
ACTUATIONS = choices(Actuation)
MODEL_CHOICES = ("world", "controller")
_TAUS = (0.1, 0.02)
#: A layout is within the mount when no limit is exceeded by more than this, m.
FEASIBILITY_TOLERANCE = 1e-6
_SOURCE_TAU = 0.02
_PENALTY = 1e3


class PlacementError(ValueError):
    """A bad placement setting; the message names the field or flag."""


# ---------------------------------------------------------------------------------------------
# Mounts.


def _described(mount) -> dict:
    """A mount for the JSON results: its kind, then each field (every one a length, m) as
    ``<field>_m`` in the field order, the centre as a list."""
    described = {"kind": mount.kind}
    for mount_field in fields(mount):
        value = getattr(mount, mount_field.name)
        described[f"{mount_field.name}_m"] = list(value) if np.ndim(value) else value
    return described


@dataclass(frozen=True)
class PlaneMount:
    """Sources on the plane z = depth, within |x - cx| <= half_x and |y - cy| <= half_y."""

    depth: float
    half_x: float
    half_y: float
    center: tuple[float, float] = (0.0, 0.0)
    min_separation: float = DEFAULT_MIN_SEPARATION

    kind = "plane"

    def parameters_per_source(self) -> int:
        return 2

    def positions(self, params: np.ndarray) -> np.ndarray:
        xy = np.asarray(params, dtype=float).reshape(-1, 2)
        return np.column_stack([xy, np.full(len(xy), self.depth)])

    def params_of(self, positions: np.ndarray) -> np.ndarray:
        return np.asarray(positions, dtype=float)[:, :2].reshape(-1)

    def bounds(self, count: int):
        cx, cy = self.center
        one = [(cx - self.half_x, cx + self.half_x), (cy - self.half_y, cy + self.half_y)]
        return one * count

    def project(self, positions: np.ndarray) -> np.ndarray:
        cx, cy = self.center
        p = np.array(positions, dtype=float)
        p[:, 0] = np.clip(p[:, 0], cx - self.half_x, cx + self.half_x)
        p[:, 1] = np.clip(p[:, 1], cy - self.half_y, cy + self.half_y)
        p[:, 2] = self.depth
        return p

    def violation(self, positions: np.ndarray) -> float:
        """How far (m) the positions are outside the mount (0: inside), separation included."""
        p = np.asarray(positions, dtype=float)
        cx, cy = self.center
        out = max(
            float(np.abs(p[:, 2] - self.depth).max()),
            float((np.abs(p[:, 0] - cx) - self.half_x).max()),
            float((np.abs(p[:, 1] - cy) - self.half_y).max()),
        )
        return max(out, _separation_shortfall(p, self.min_separation), 0.0)

    def describe(self) -> dict:
        return _described(self)


@dataclass(frozen=True)
class ShellMount:
    """Sources at r_min <= |p - center| <= r_max (r_min = r_max: on a sphere)."""

    r_min: float
    r_max: float
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    min_separation: float = DEFAULT_MIN_SEPARATION

    kind = "shell"

    def parameters_per_source(self) -> int:
        return 3 if self.r_max == self.r_min else 4

    def positions(self, params: np.ndarray) -> np.ndarray:
        k = self.parameters_per_source()
        block = np.asarray(params, dtype=float).reshape(-1, k)
        u = block[:, :3]
        norms = np.linalg.norm(u, axis=1, keepdims=True)
        unit = u / np.where(norms > 1e-12, norms, 1.0)
        if k == 3:
            radius = np.full((len(u), 1), self.r_min)
        else:
            radius = self.r_min + (self.r_max - self.r_min) * 0.5 * (1 + np.tanh(block[:, 3:4]))
        return np.asarray(self.center) + radius * unit

    def params_of(self, positions: np.ndarray) -> np.ndarray:
        rel = np.asarray(positions, dtype=float) - np.asarray(self.center)
        radius = np.linalg.norm(rel, axis=1, keepdims=True)
        unit = rel / np.where(radius > 0, radius, 1.0)
        if self.parameters_per_source() == 3:
            return unit.reshape(-1)
        share = np.clip((radius - self.r_min) / (self.r_max - self.r_min), 1e-6, 1 - 1e-6)
        return np.hstack([unit, np.arctanh(2 * share - 1)]).reshape(-1)

    def bounds(self, count: int):
        return None

    def project(self, positions: np.ndarray) -> np.ndarray:
        return self.positions(self.params_of(positions))

    def violation(self, positions: np.ndarray) -> float:
        p = np.asarray(positions, dtype=float)
        radius = np.linalg.norm(p - np.asarray(self.center), axis=1)
        out = max(float((self.r_min - radius).max()), float((radius - self.r_max).max()))
        return max(out, _separation_shortfall(p, self.min_separation), 0.0)

    def describe(self) -> dict:
        return _described(self)


Mount = PlaneMount | ShellMount


def _pair_distances(positions):
    i, j = np.triu_indices(len(positions), 1)
    return np.linalg.norm(positions[i] - positions[j], axis=1)


def _separation_constraint(mount):
    """SLSQP's inequality: (|p_i - p_j|^2 - s^2) / s^2 >= 0 for every pair."""

    def constraint(params):
        positions = mount.positions(params)
        return np.square(_pair_distances(positions) / mount.min_separation) - 1.0

    return constraint


def _separation_shortfall(positions, separation) -> float:
    if len(positions) < 2:
        return 0.0
    return max(0.0, float(separation - _pair_distances(positions).min()))


# ---------------------------------------------------------------------------------------------
# The problem.


@dataclass(frozen=True)
class PlacementProblem:
    """Everything the optimiser needs (``scenario.placement_problem.problem_from_scenario`` builds it from a scenario).

    Args:
        path: (k, 3) path points, m.
        force_directions: (d_f, 6) unit force directions.
        torque_directions: (d_t, 6) unit torque directions (empty: the task needs no torque).
        mount: a ``PlaneMount`` or ``ShellMount``.
        count: the number of sources to place.
        default_positions: (n0, 3) the scenario's layout (the reference R_g and the first start).
        radius, conductivity: the sphere's r (m) and sigma (S/m).
        max_dipole: m_max, A m^2; frequency_hz: the drive frequency.
        model: the one-source model (``authority.ONE_SOURCE_MODELS``).
        actuation: "one_at_a_time" or "superposition".
    """

    path: np.ndarray
    force_directions: np.ndarray
    torque_directions: np.ndarray
    mount: Mount
    count: int
    default_positions: np.ndarray
    radius: float
    conductivity: float
    max_dipole: float = DEFAULT_MAX_DIPOLE
    frequency_hz: float = DEFAULT_FREQUENCY_HZ
    model: OneSourceModel = "exact"
    actuation: Actuation = "one_at_a_time"
    arc: np.ndarray | None = None  # (k,) arc length of each path point, m (for plots)
    notes: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.actuation not in ACTUATIONS:
            raise PlacementError(f"actuation: expected one of {ACTUATIONS}, got {self.actuation!r}")
        if self.model not in authority.ONE_SOURCE_MODELS:
            raise PlacementError(
                f"model: expected one of {authority.ONE_SOURCE_MODELS}, got {self.model!r}"
            )
        if int(self.count) < 1:
            raise PlacementError(f"--count: at least one source (got {self.count})")
        object.__setattr__(self, "count", int(self.count))
        path = as_finite_array("path", self.path).reshape(-1, 3)
        object.__setattr__(self, "path", path)

    @property
    def directions(self) -> np.ndarray:
        return np.vstack([self.force_directions, self.torque_directions])

    @property
    def groups(self) -> list[slice]:
        nf = len(self.force_directions)
        groups = [slice(0, nf)]
        if len(self.torque_directions):
            groups.append(slice(nf, nf + len(self.torque_directions)))
        return groups

    def per_source(self, positions: np.ndarray) -> np.ndarray:
        """One-at-a-time authority of each source (k, n, d) (N or N m)."""
        return authority.one_at_a_time_exact(
            positions,
            self.path,
            self.directions,
            radius=self.radius,
            conductivity=self.conductivity,
            max_dipole=self.max_dipole,
            frequency_hz=self.frequency_hz,
            model=self.model,
            per_source=True,
        )

    def table(self, positions: np.ndarray) -> np.ndarray:
        """Authority (k, d) of a layout along the path, clipped at 0 (m = 0 gives no wrench)."""
        one = self.per_source(positions).max(axis=1)
        if self.actuation == "superposition":
            one = np.maximum(one, self._superposition(positions))
        return np.maximum(one, 0.0)

    def _superposition(self, positions):
        from eddy_drake.physics import superposition as sp

        name = "exact" if self.model == "exact" else "dipole_order"
        model = sp.make_model(
            name, positions, self.radius, self.conductivity, frequency_hz=self.frequency_hz
        )
        return np.array(
            [
                authority.superposition_lower_bound(
                    model.wrench_matrices(x), self.directions, max_dipole=self.max_dipole
                )
                for x in self.path
            ]
        )

    def worst_cases(self, positions: np.ndarray) -> np.ndarray:
        """Per group the worst authority over the path and its directions, (g,) (N, N m)."""
        table = self.table(positions)
        return np.array([table[:, g].min() for g in self.groups])

    def references(self) -> np.ndarray:
        """R_g: the default layout's worst cases (floored at 1e-3 of its median, never 0)."""
        table = self.table(self.default_positions)
        refs = []
        for g in self.groups:
            block = table[:, g]
            floor = 1e-3 * max(float(np.median(block)), 1e-30)
            refs.append(max(float(block.min()), floor))
        return np.array(refs)


def score(problem: PlacementProblem, positions, references=None) -> float:
    """J(P): the worst-case authority relative to the default's (see the module docstring)."""
    refs = problem.references() if references is None else references
    return float((problem.worst_cases(positions) / refs).min())


def _surrogate(problem, references, tau):
    """(value, gradient) of the smooth surrogate to minimise (module docstring).

    One at a time, a source's parameters move only its own authority, so the finite-difference
    gradient re-evaluates one source per parameter (n times cheaper than the whole layout).
    """
    mount = problem.mount
    per = mount.parameters_per_source()
    scale = np.concatenate(
        [np.full(g.stop - g.start, r) for g, r in zip(problem.groups, references, strict=True)]
    )
    superposing = problem.actuation == "superposition"

    def smooth(a, positions, params):
        top = a.max(axis=1, keepdims=True)
        soft = top[:, 0] + _SOURCE_TAU * np.log(np.exp((a - top) / _SOURCE_TAU).sum(axis=1))
        if superposing:
            soft = np.maximum(soft, problem._superposition(positions) / scale)
        low = soft.min()
        value = low - tau * np.log(np.mean(np.exp(-(soft - low) / tau)))
        shortfall = 0.0
        if len(positions) > 1:
            gap = np.maximum(mount.min_separation - _pair_distances(positions), 0.0)
            shortfall = float(np.sum(np.square(gap / mount.min_separation)))
        if mount.kind == "shell":
            norms = np.linalg.norm(np.asarray(params).reshape(-1, per)[:, :3], axis=1)
            shortfall += 1e-2 * float(np.sum(np.square(norms - 1.0)))
        return -value + _PENALTY * shortfall

    def objective(params):
        params = np.asarray(params, dtype=float)
        positions = mount.positions(params)
        a = problem.per_source(positions) / scale  # (k, n, d)
        value = smooth(a, positions, params)
        gradient = np.empty_like(params)
        step = 1e-6
        for j in range(params.size):
            shifted = params.copy()
            shifted[j] += step
            moved = mount.positions(shifted)
            source = j // per
            b = a.copy()
            b[:, source : source + 1] = (
                problem.per_source(moved[source : source + 1]) / scale[None, None, :]
            )
            gradient[j] = (smooth(b, moved, shifted) - value) / step
        return value, gradient

    return objective


# ---------------------------------------------------------------------------------------------
# Starts.


def _rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def starts(problem: PlacementProblem, total: int, rng) -> list[tuple[str, np.ndarray]]:
    """(label, positions) of the starts: the default, symmetric variants, then random ones."""
    mount, n = problem.mount, problem.count
    out: list[tuple[str, np.ndarray]] = []
    if len(problem.default_positions) == n:
        out.append(("default", mount.project(problem.default_positions)))
    if mount.kind == "plane":
        cx, cy = mount.center
        reach = min(mount.half_x, mount.half_y)
        default_r = np.median(
            np.hypot(problem.default_positions[:, 0] - cx, problem.default_positions[:, 1] - cy)
        )
        for share in (0.5, 0.75, 1.25, 1.5):
            for phase in (np.pi / n, 0.0):
                radius = min(share * default_r, np.sqrt(2) * reach)
                angles = phase + 2 * np.pi * np.arange(n) / n
                ring = np.column_stack(
                    [cx + radius * np.cos(angles), cy + radius * np.sin(angles), np.zeros(n)]
                )
                out.append((f"ring r={radius:.3f} phase={phase:.2f}", mount.project(ring)))
        while len(out) < total:
            xy = rng.uniform(-1, 1, size=(n, 2)) * [mount.half_x, mount.half_y] + [cx, cy]
            out.append(("random", mount.project(np.column_stack([xy, np.zeros(n)]))))
    else:
        centre = np.asarray(mount.center)
        radius = 0.5 * (mount.r_min + mount.r_max)
        if 2 <= n <= 6:
            base = equidistant_layout(n, 1.0).positions
            out.append(("maximal separation", centre + radius * base))
            for _ in range(3):
                out.append(
                    ("rotated maximal separation", centre + radius * base @ _rotation(rng).T)
                )
        while len(out) < total:
            u = rng.normal(size=(n, 3))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            share = rng.uniform(0, 1, size=(n, 1))
            r = mount.r_min + (mount.r_max - mount.r_min) * share
            out.append(("random", centre + r * u))
    return out[: max(total, 1)]


# ---------------------------------------------------------------------------------------------
# The optimiser.


@dataclass
class PlacementResult:
    positions: np.ndarray
    score: float
    default_score: float
    default_within_limits: bool
    references: np.ndarray
    starts: list[dict]
    evaluations: int

    def as_dict(self) -> dict:
        return {
            "positions_m": self.positions.tolist(),
            "score": self.score,
            "default_score": self.default_score,
            "default_within_limits": self.default_within_limits,
            "references": self.references.tolist(),
            "starts": self.starts,
            "evaluations": self.evaluations,
        }


def optimise(
    problem: PlacementProblem,
    *,
    total_starts: int = 12,
    seed: int = 0,
    max_iterations: int = 60,
    progress: bool = False,
) -> PlacementResult:
    """Multistart, L-BFGS-B then SLSQP (module docstring); the best feasible layout by the true J.

    Args:
        total_starts: starts (the default and symmetric ones first, then seeded random ones).
        seed: seed of the random starts (and of the rotations of the 6-DOF symmetric starts).
        max_iterations: per stage and start.
        progress: a tqdm bar over the starts.
    """
    from tqdm import tqdm

    rng = np.random.default_rng(seed)
    references = problem.references()
    mount = problem.mount
    tolerance = FEASIBILITY_TOLERANCE
    default_feasible = mount.violation(problem.default_positions) <= tolerance
    default_score = score(problem, problem.default_positions, references)
    best_positions, best_score = None, -np.inf
    if default_feasible and len(problem.default_positions) == problem.count:
        best_positions, best_score = problem.default_positions.copy(), default_score
    records = []
    evaluations = 0
    for label, start in tqdm(
        starts(problem, total_starts, rng), desc="place: starts", disable=not progress
    ):
        start = np.round(start, 9)
        params = mount.params_of(start)
        start_score = score(problem, start, references)
        # Stage 1: L-BFGS-B on the penalised surrogate; stage 2: SLSQP with the separations as
        # hard constraints (the penalty alone leaves them short by a fraction of a millimetre).
        result = minimize(
            _surrogate(problem, references, _TAUS[0]),
            params,
            jac=True,
            method="L-BFGS-B",
            bounds=mount.bounds(problem.count),
            options={"maxiter": max_iterations},
        )
        evaluations += int(result.nfev)
        constraints = []
        if problem.count > 1:
            constraints.append({"type": "ineq", "fun": _separation_constraint(mount)})
        refined = minimize(
            _surrogate(problem, references, _TAUS[1]),
            result.x,
            jac=True,
            method="SLSQP",
            bounds=mount.bounds(problem.count),
            constraints=constraints,
            options={"maxiter": max_iterations},
        )
        evaluations += int(refined.nfev)
        params = refined.x
        # Nanometre digits: the YAML override writes these, so the file is the layout scored.
        positions = np.round(mount.project(mount.positions(params)), 9)
        feasible = mount.violation(positions) <= tolerance
        final = score(problem, positions, references)
        records.append(
            {
                "start": label,
                "start_score": start_score,
                "refined_score": final,
                "refined_within_limits": bool(feasible),
            }
        )
        for candidate, value, ok in (
            (start, start_score, mount.violation(start) <= tolerance),
            (positions, final, feasible),
        ):
            if ok and value > best_score:
                best_positions, best_score = np.array(candidate), value
    if best_positions is None:
        raise PlacementError(
            "mount: no start or refined layout respects the mounting limits (min separation "
            f"{mount.min_separation} m for {problem.count} sources may not fit)"
        )
    return PlacementResult(
        positions=best_positions,
        score=float(best_score),
        default_score=float(default_score),
        default_within_limits=bool(default_feasible),
        references=references,
        starts=records,
        evaluations=evaluations,
    )


# ---------------------------------------------------------------------------------------------
# From a scenario.


def cube_directions() -> np.ndarray:
    """(26, 6) unit forces toward the faces, edges and corners of a cube."""
    grid = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij")).reshape(3, -1).T
    grid = grid[np.any(grid != 0, axis=1)].astype(float)
    force = np.zeros((len(grid), 6))
    force[:, :3] = grid / np.linalg.norm(grid, axis=1, keepdims=True)
    return force


def path_points(trajectory, count: int = DEFAULT_PATH_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """(points (k, 3), arc lengths (k,)) along the waypoint polyline in order: ``count`` equally
    spaced in arc length plus the waypoints themselves (corners are where the task stops)."""
    waypoints = np.asarray(trajectory.positions, dtype=float)
    steps = np.linalg.norm(np.diff(waypoints, axis=0), axis=1) if len(waypoints) > 1 else []
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] == 0.0:
        return waypoints[:1].copy(), np.zeros(1)
    samples = np.unique(np.round(np.concatenate([np.linspace(0, arc[-1], int(count)), arc]), 12))
    # Repeated arc values (turns in place) are one point, so interp is unambiguous there.
    points = np.column_stack([np.interp(samples, arc, waypoints[:, i]) for i in range(3)])
    return points, samples
