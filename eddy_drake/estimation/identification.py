"""Identifying the sphere parameters lambda = (r, sigma) from observed motion (Sec. 4, §5.3-5.5).

Implements, with the paper's numbering (Tabor et al.):

* Eq. 19 with the raft (§5.1): M(lambda) = M_added + M_sphere(r, gamma), gamma fixed (the paper
  uses copper's 8940 kg/m^3 even for aluminium).
* Eq. 20, the acceleration (inverse-dynamics) loss
  ``L_a = sum_k || (v[k+1] - v[k]) / dt - M(lambda)^-1 (w(x[k], lambda, eta[k]) + drag(v[k])) ||_Q^2``,
  and Eq. 21, the wrench (forward-dynamics) loss
  ``L_w = sum_k || M(lambda) (v[k+1] - v[k]) / dt - w(x[k], lambda, eta[k]) - drag(v[k]) ||_Q^2``,
  with the drag of Eq. 24 (zero when the spec has none) and forward differences of the velocities.
* Eq. 22, batch identification: projected Gauss-Newton (Levenberg-damped) with backtracking.
* Eq. 23, the online update: one projected gradient step per control period on a mini-batch of the
  latest k pairs, plain or with momentum (Qian 1999), step length by backtracking (Armijo).
* Eq. 25, the prior L_p = ||lambda_p - lambda||^2, added with a weight.

The optimiser works in the scaled variables z = (r, sigma * 1e-9) (§5.4), so both are O(0.01-0.1);
every gradient and Hessian returned here is with respect to z.  Bounds (§5.4): r in [0.001, 0.1] m,
sigma in [2e6, 8e7] S/m.

Beyond the paper (§6, identifiability): with ``ModelSpec.density_bounds`` set, the density gamma of
Eq. 19 is a third parameter, lambda = (r, sigma, gamma), z = (r, sigma * 1e-9, gamma * 1e-5), bounded
and with its own prior centre (``prior_density``) in Eq. 25.  The wrench does not depend on gamma,
only M(lambda) does.  ``information`` returns the Gauss-Newton information J^T W J of the loss over a
batch (half its Hessian), with its eigenvalues in relative units (d ln lambda), the measure of
excitation the estimator outputs.

Why this is fast: Eq. 1 depends on the distance only through the factor (rho/r)^-c4, so each of the
five canonical magnitudes of sample k factors as ``m_k^2 d_k^-c4_j E_j(r, sigma)`` where E_j is the
magnitude at unit distance and unit dipole.  The wrench is therefore ``w_k = G_k @ E(lambda)`` with
a parameter-free (6, 5) matrix G_k (the Eqs. 2-16 basis scaled by m^2 d^-c4) built once per batch.
A loss evaluation costs one Eq. 1 call on five numbers plus a (P, 6, 5) product, whatever the batch.
E and dE/dlambda come from the model's own log-space Eq. 1, so the identification cannot drift from
the simulator's wrench model (the tests check both against ``parameter_jacobian_unchecked``).
The estimator's step runs in compiled kernels that the general functions share: ``BufferBatch``
(the batch straight from the sample buffer, the kernels of ``prepare_batch``), one call per
objective evaluation (``_unit_objective``: Eq. 1 at unit distance, Eq. 19, the loss sums, Eq. 25),
``record_sample`` and ``information_summary_into``; Eq. 1 and Eq. 19 of one sphere are compiled
copies of ``wrench_model``'s and ``objects``' formulas, checked against them in
tests/test_fast_paths.py.

Superposed commands (§6, issue 12): with every source's dipole phasor at once the model is the
dipole-order one (``superposition.DipoleOrderModel``, the model the superposition controller inverts),
whose wrench is w = G_k (Re a, Im a) with a(r, sigma) the sphere's polarizability and G_k the
parameter-free basis of ``superposition.polarizability_basis``: the same factoring, with two
magnitudes instead of five (``phasor_magnitudes``).  ``IdentificationData.phasors`` selects it.

Sample alignment (``record_sample``): row j of the estimator's buffer holds the state at t_j and the
command that acted during [t_j, t_{j+1}); the pair (j, j+1) uses it.  The command's own time stamp
decides which row a command belongs to, see ``record_sample``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numba
import numpy as np

from eddy_drake.common.validation import as_finite_array, as_positive_array
from eddy_drake.physics import wrench_model
from eddy_drake.physics.dynamics import DragCoefficients, _drag_rows, drag_wrench
from eddy_drake.physics.objects import sphere_mass_diagonal_one
from eddy_drake.physics.wrench_kernels import wrench_basis_rows

#: sigma is optimised as sigma * SIGMA_SCALE so that both variables are O(0.01-0.1) (§5.4).
SIGMA_SCALE = 1e-9
#: gamma (when estimated) as gamma * DENSITY_SCALE: copper's 8940 kg/m^3 is 0.0894.
DENSITY_SCALE = 1e-5
_SCALES = np.array([1.0, SIGMA_SCALE, DENSITY_SCALE])
#: (choice) gamma in [2000, 20000] kg/m^3 when estimated: aluminium (2700) to tungsten (19300).
DEFAULT_DENSITY_BOUNDS = (2000.0, 20000.0)
#: The paper's bounds (§5.4): r in [0.001, 0.1] m, sigma in [2e6, 8e7] S/m.
DEFAULT_RADIUS_BOUNDS = (0.001, 0.1)
DEFAULT_CONDUCTIVITY_BOUNDS = (2e6, 8e7)
LOSSES = ("acceleration", "wrench")
METHODS = ("gradient", "momentum")
# The online line search stops once the predicted decrease falls below this fraction of the loss.
_NEGLIGIBLE_RELATIVE_DECREASE = 1e-12

# ---------------------------------------------------------------------------------------------
# Data and model specification.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class IdentificationData:
    """K samples of observed motion and the commands that caused it.

    Sample k holds the state at t_k and the command that acted during [t_k, t_k + dt).  The pair
    (k, k+1) enters Eqs. 20-21 with the acceleration (v[k+1] - v[k]) / dt, the position of sample k
    and the command of sample k; it is usable only if both samples are valid, the command of sample
    k is valid, and all of those numbers are finite.  Entries of unusable samples may be garbage.

    Attributes:
        positions: (K, 3) object position (the sphere centre), world frame, m.
        velocities: (K, 6) [v (3), omega (3)], world frame, m/s and rad/s.
        source_positions: (K, 3) position of the source active during sample k.
        omega_hats: (K, 3) unit rotation axis of that source's dipole (Eq. 8).
        dipole_strengths: (K,) m, A m^2.
        valid: (K,) bool, the state of sample k is a good observation.
        dt: the sample period (the controller's update period of Eq. 20), s.
        command_valid: (K,) bool, the command of sample k is known and was applied (None: all).
        phasors: optional (K, n, 3) complex: every source's dipole phasor during sample k
            (superposition); the wrench model is then the dipole-order one and
            ``source_positions``, ``omega_hats``, ``dipole_strengths`` are unused.
        phasor_sources: (n, 3) source positions, required with ``phasors``.
    """

    positions: np.ndarray
    velocities: np.ndarray
    source_positions: np.ndarray
    omega_hats: np.ndarray
    dipole_strengths: np.ndarray
    valid: np.ndarray
    dt: float
    command_valid: np.ndarray | None = None
    phasors: np.ndarray | None = None
    phasor_sources: np.ndarray | None = None

    def __post_init__(self):
        positions = np.asarray(self.positions, dtype=float)
        if self.phasors is not None:
            phasors = np.asarray(self.phasors, dtype=complex)
            if self.phasor_sources is None:
                raise ValueError("phasor_sources: required with phasors")
            sources = as_finite_array("phasor_sources", self.phasor_sources).reshape(-1, 3)
            if phasors.shape != (len(positions), len(sources), 3):
                raise ValueError(
                    f"phasors: expected shape {(len(positions), len(sources), 3)}, "
                    f"got {phasors.shape}"
                )
            object.__setattr__(self, "phasors", phasors)
            object.__setattr__(self, "phasor_sources", sources)
        count = positions.shape[0] if positions.ndim == 2 else -1
        expected = {
            "positions": (positions, (count, 3)),
            "velocities": (np.asarray(self.velocities, dtype=float), (count, 6)),
            "source_positions": (np.asarray(self.source_positions, dtype=float), (count, 3)),
            "omega_hats": (np.asarray(self.omega_hats, dtype=float), (count, 3)),
            "dipole_strengths": (np.asarray(self.dipole_strengths, dtype=float), (count,)),
            "valid": (np.asarray(self.valid, dtype=bool), (count,)),
        }
        if self.command_valid is None:
            expected["command_valid"] = (np.ones(max(count, 0), dtype=bool), (count,))
        else:
            expected["command_valid"] = (np.asarray(self.command_valid, dtype=bool), (count,))
        for name, (array, shape) in expected.items():
            if count < 0 or array.shape != shape:
                raise ValueError(
                    f"{name}: expected shape {shape if count >= 0 else '(K, 3)'}, got {array.shape}"
                )
            object.__setattr__(self, name, array)
        object.__setattr__(self, "dt", float(as_positive_array("dt", self.dt)))

    @property
    def size(self) -> int:
        return len(self.positions)

    def usable_pairs(self) -> np.ndarray:
        """Indices k whose pair (k, k+1) enters the losses, ascending."""
        if self.size < 2:
            return np.zeros(0, dtype=int)
        if self.phasors is None:
            finite_phasors = np.ones(self.size, dtype=bool)
        else:
            finite_phasors = np.isfinite(self.phasors.real).all(axis=(1, 2)) & np.isfinite(
                self.phasors.imag
            ).all(axis=(1, 2))
        pairs = np.empty(self.size - 1, dtype=np.int64)
        count = _usable_pair_indices(
            self.positions,
            self.velocities,
            self.source_positions,
            self.omega_hats,
            self.dipole_strengths,
            self.valid,
            self.command_valid,
            finite_phasors,
            pairs,
        )
        return pairs[:count]

    def accelerations(self) -> np.ndarray:
        """(K-1, 6) forward differences (v[k+1] - v[k]) / dt of Eqs. 20-21 (garbage if unusable)."""
        with np.errstate(invalid="ignore", over="ignore"):
            return np.diff(self.velocities, axis=0) / self.dt

    def latest(self, pair_count: int) -> IdentificationData:
        """The last ``pair_count + 1`` samples: the mini-batch of the latest ``pair_count``."""
        start = max(self.size - int(pair_count) - 1, 0)
        return IdentificationData(
            self.positions[start:],
            self.velocities[start:],
            self.source_positions[start:],
            self.omega_hats[start:],
            self.dipole_strengths[start:],
            self.valid[start:],
            self.dt,
            self.command_valid[start:],
            None if self.phasors is None else self.phasors[start:],
            self.phasor_sources,
        )


def _bounds_pair(name: str, value) -> tuple[float, float]:
    low, high = (float(v) for v in as_positive_array(name, value).reshape(2))
    if not low < high:
        raise ValueError(f"{name}: expected (low, high) with 0 < low < high (got {value!r})")
    return low, high


@dataclass(frozen=True)
class ModelSpec:
    """What the identification assumes about the object and the world.

    Attributes:
        density: gamma of Eq. 19, kg/m^3 (fixed; the paper uses copper's even for aluminium).
        frequency_hz: the dipoles' rotation frequency (Eq. 1).
        coefficients: Table 1 set, "fea" or "experiment".
        added_mass_diagonal: (6,) known mass added to Eq. 19, e.g. ``RAFT_MASS_MATRIX_DIAGONAL``.
        drag: Eq. 24 coefficients if the world has drag (the tank), else None.
        weights: (6,) diagonal of Q on [x, y, z, roll, pitch, yaw] residuals (accelerations for
            L_a, wrenches for L_w).  The tank observes only (x, y, yaw): weight the others 0.
        loss: "acceleration" (Eq. 20, the paper's choice, §5.3) or "wrench" (Eq. 21).
        acceleration_horizon: pairs averaged into one sample (see ``prepare_batch``); 1 = Eq. 20.
        prior_center: (r, sigma) lambda_p of Eq. 25 in physical units (None: the middle of the
            bounds, as in §5.4).
        prior_weight: the weight of L_p (in scaled variables) when a prior is used.
        radius_bounds, conductivity_bounds: the box of §5.4.
        density_bounds: None (gamma fixed at ``density``, the paper) or (low, high) kg/m^3: gamma is
            then the third parameter (§6), started and pulled by Eq. 25 towards ``prior_density``.
        prior_density: Eq. 25's centre for gamma (None: ``density``); only with density_bounds.
    """

    density: float = 8940.0
    frequency_hz: float = 15.0
    coefficients: str = "fea"
    added_mass_diagonal: np.ndarray = field(default_factory=lambda: np.zeros(6))
    drag: DragCoefficients | None = None
    weights: np.ndarray = field(default_factory=lambda: np.ones(6))
    loss: str = "acceleration"
    acceleration_horizon: int = 1
    prior_center: tuple[float, float] | None = None
    prior_weight: float = 1e-5
    radius_bounds: tuple[float, float] = DEFAULT_RADIUS_BOUNDS
    conductivity_bounds: tuple[float, float] = DEFAULT_CONDUCTIVITY_BOUNDS
    density_bounds: tuple[float, float] | None = None
    prior_density: float | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "density", float(as_positive_array("density", self.density)))
        set_(self, "frequency_hz", float(as_positive_array("frequency_hz", self.frequency_hz)))
        set_(self, "_table", wrench_model.coefficient_set(self.coefficients))
        set_(self, "_unit_rows", _unit_log_magnitude_rows(self._table))
        added = as_finite_array("added_mass_diagonal", self.added_mass_diagonal)
        if added.shape != (6,) or np.any(added < 0.0):
            raise ValueError(f"added_mass_diagonal: expected 6 values >= 0 (got {added!r})")
        set_(self, "added_mass_diagonal", added)
        if self.drag is not None and not isinstance(self.drag, DragCoefficients):
            raise ValueError(f"drag: expected DragCoefficients or None (got {self.drag!r})")
        if int(self.acceleration_horizon) < 1:
            raise ValueError(
                f"acceleration_horizon: must be >= 1 (got {self.acceleration_horizon!r})"
            )
        set_(self, "acceleration_horizon", int(self.acceleration_horizon))
        weights = as_finite_array("weights", self.weights)
        if weights.shape != (6,) or np.any(weights < 0.0) or not np.any(weights > 0.0):
            raise ValueError(f"weights: expected 6 values >= 0, not all 0 (got {weights!r})")
        set_(self, "weights", weights)
        if self.loss not in LOSSES:
            raise ValueError(f"loss: must be one of {list(LOSSES)} (got {self.loss!r})")
        radius_bounds = _bounds_pair("radius_bounds", self.radius_bounds)
        conductivity_bounds = _bounds_pair("conductivity_bounds", self.conductivity_bounds)
        set_(self, "radius_bounds", radius_bounds)
        set_(self, "conductivity_bounds", conductivity_bounds)
        lower = to_scaled((radius_bounds[0], conductivity_bounds[0]))
        upper = to_scaled((radius_bounds[1], conductivity_bounds[1]))
        if self.prior_center is None:
            center = 0.5 * (lower + upper)
        else:
            center = to_scaled(as_positive_array("prior_center", self.prior_center).reshape(2))
            if np.any(center < lower) or np.any(center > upper):
                raise ValueError(
                    f"prior_center: must lie within the bounds (got {self.prior_center})"
                )
        set_(self, "prior_center", tuple(float(v) for v in from_scaled(center)))
        if self.density_bounds is not None:
            density_bounds = _bounds_pair("density_bounds", self.density_bounds)
            set_(self, "density_bounds", density_bounds)
            prior_density = self.density if self.prior_density is None else self.prior_density
            prior_density = float(as_positive_array("prior_density", prior_density))
            if not density_bounds[0] <= prior_density <= density_bounds[1]:
                raise ValueError(
                    f"prior_density: must lie within density_bounds {density_bounds} "
                    f"(got {prior_density})"
                )
            set_(self, "prior_density", prior_density)
            lower = np.append(lower, density_bounds[0] * DENSITY_SCALE)
            upper = np.append(upper, density_bounds[1] * DENSITY_SCALE)
            center = np.append(center, prior_density * DENSITY_SCALE)
        elif self.prior_density is not None:
            raise ValueError("prior_density: only with density_bounds (gamma estimated)")
        set_(self, "_lower", lower)
        set_(self, "_upper", upper)
        set_(self, "_prior_center", center)
        if not (np.isfinite(self.prior_weight) and self.prior_weight >= 0.0):
            raise ValueError(f"prior_weight: must be finite and >= 0 (got {self.prior_weight!r})")
        set_(self, "prior_weight", float(self.prior_weight))

    @property
    def table(self) -> wrench_model.CanonicalCoefficients:
        return self._table  # type: ignore[attr-defined]

    @property
    def estimates_density(self) -> bool:
        return self.density_bounds is not None

    @property
    def parameter_count(self) -> int:
        """2: (r, sigma); 3: (r, sigma, gamma) when the density is estimated."""
        return 3 if self.density_bounds is not None else 2

    def full_parameters(self, params) -> np.ndarray:
        """(r, sigma, gamma) physical: the spec's fixed density appended to a 2-vector."""
        params = np.asarray(params, dtype=float).reshape(-1)
        return params.copy() if params.size == 3 else np.append(params, self.density)

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds in scaled variables (r, sigma * 1e-9[, gamma * 1e-5])."""
        return self._lower  # type: ignore[attr-defined]

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds in scaled variables."""
        return self._upper  # type: ignore[attr-defined]

    @property
    def scaled_prior_center(self) -> np.ndarray:
        return self._prior_center  # type: ignore[attr-defined]

    def with_frequency(self, frequency_hz: float) -> ModelSpec:
        return dataclasses.replace(self, frequency_hz=frequency_hz)

    def clip(self, params) -> np.ndarray:
        """Physical (r, sigma[, gamma]) projected onto the bounds."""
        return from_scaled(np.clip(to_scaled(params), self.lower, self.upper))


def to_scaled(params) -> np.ndarray:
    """(r, sigma[, gamma]) -> z = (r, sigma * 1e-9[, gamma * 1e-5]), the optimiser's variables."""
    params = np.asarray(params, dtype=float)
    return params * _SCALES[: params.shape[-1]]


def from_scaled(z) -> np.ndarray:
    """z = (r, sigma * 1e-9[, gamma * 1e-5]) -> (r, sigma[, gamma])."""
    z = np.asarray(z, dtype=float)
    return z / _SCALES[: z.shape[-1]]


# ---------------------------------------------------------------------------------------------
# Losses (Eqs. 20, 21, 25) with gradients and Gauss-Newton Hessians.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LossEvaluation:
    """A loss, its gradient (n,) and Gauss-Newton Hessian (n, n) w.r.t. z (n = 2 or 3)."""

    value: float
    gradient: np.ndarray
    hessian: np.ndarray


@dataclass(frozen=True)
class PreparedBatch:
    """Parameter-free arrays of the usable pairs of a batch (see the module docstring).

    Attributes:
        basis: (P, 6, 5) wrench per unit-distance magnitude E_j: w_p = basis[p] @ E(lambda).
        accelerations: (P, 6) observed forward-difference accelerations.
        drag: (P, 6) Eq. 24 drag at v[k] (zeros without drag).
        superposed: the basis is ``superposition.polarizability_basis`` (P, 6, 2) of phasor
            commands, against (Re a, Im a), instead of Eq. 1's (P, 6, 5).
    """

    basis: np.ndarray
    accelerations: np.ndarray
    drag: np.ndarray
    superposed: bool = False

    @property
    def count(self) -> int:
        return len(self.accelerations)


def prepare_batch(data: IdentificationData, spec: ModelSpec) -> PreparedBatch:
    """Gathers the usable pairs of ``data`` into the arrays every loss evaluation reuses.

    With ``spec.acceleration_horizon`` n > 1, every run of n consecutive usable pairs becomes one
    sample: the mean of their accelerations, (v[k+n] - v[k]) / (n dt), against the mean of their
    predicted accelerations (exact, since the prediction is linear in the basis and the drag for
    fixed lambda).  n = 1 is Eq. 20 as written.  A longer baseline raises the acceleration's
    signal-to-noise ratio n-fold when velocities come from a smoothing tracker (beyond the paper).
    """
    horizon = int(spec.acceleration_horizon)
    if data.phasors is None:
        rows = max(data.size - 1, 0)
        basis, accelerations, drag = (
            np.empty((rows, 6, 5)),
            np.empty((rows, 6)),
            np.empty((rows, 6)),
        )
        count = _prepare_rows(
            data.positions,
            data.velocities,
            data.source_positions,
            data.omega_hats,
            data.dipole_strengths,
            data.valid,
            data.command_valid,
            np.ones(data.size, dtype=bool),
            np.ascontiguousarray(spec.table.c4, dtype=float),
            float(data.dt),
            _drag_parameters(spec),
            horizon,
            np.empty(rows, dtype=np.int64),
            basis,
            accelerations,
            drag,
        )
        return PreparedBatch(basis[:count], accelerations[:count], drag[:count])
    pairs = data.usable_pairs()
    batch = _prepare_phasor_pairs(data, spec, pairs)
    if horizon <= 1 or batch.count == 0:
        return batch
    starts = np.empty(len(pairs), dtype=np.int64)
    starts = starts[: _horizon_starts(pairs, horizon, starts)]

    def window_mean(values):
        out = np.empty((starts.size,) + values.shape[1:])
        _window_means(
            np.ascontiguousarray(values).reshape(len(values), -1),
            starts,
            horizon,
            out.reshape(starts.size, -1),
        )
        return out

    return PreparedBatch(
        window_mean(batch.basis),
        window_mean(batch.accelerations),
        window_mean(batch.drag),
        batch.superposed,
    )


def _drag_parameters(spec: ModelSpec) -> np.ndarray:
    """[has drag, a, c, b, d] of Eq. 24 for the compiled batch (zeros without drag)."""
    c = spec.drag
    if c is None:
        return np.zeros(5)
    return np.array(
        [
            1.0,
            c.linear_translational,
            c.quadratic_translational,
            c.linear_rotational,
            c.quadratic_rotational,
        ]
    )


@numba.njit(cache=True)
def _usable_pair_indices(
    positions, velocities, sources, axes, dipoles, valid, command_valid, finite_extra, out
):
    """The usable pairs (``IdentificationData.usable_pairs``) into out, ascending; returns their
    count.  ``valid`` and ``command_valid`` are flags compared with 0.5 (bools, or a buffer's 0/1
    columns); ``finite_extra`` (K,) bool, a command's further numbers are finite (phasors)."""
    count = 0
    previous_good = False
    for k in range(positions.shape[0]):
        good = valid[k] > 0.5
        for a in range(3):
            good = good and math.isfinite(positions[k, a])
        for a in range(6):
            good = good and math.isfinite(velocities[k, a])
        if k > 0 and previous_good and good:
            j = k - 1
            command_ok = command_valid[j] > 0.5 and finite_extra[j] and math.isfinite(dipoles[j])
            for a in range(3):
                command_ok = (
                    command_ok and math.isfinite(sources[j, a]) and math.isfinite(axes[j, a])
                )
            if command_ok:
                out[count] = j
                count += 1
        previous_good = good
    return count


@numba.njit(cache=True)
def _horizon_starts(pairs, horizon, out):
    """Windows of ``horizon`` consecutive pairs with no dropped pair inside: their first indices
    into ``pairs`` into out; returns their count."""
    count = 0
    for s in range(pairs.shape[0] - horizon + 1):
        if pairs[s + horizon - 1] - pairs[s] == horizon - 1:
            out[count] = s
            count += 1
    return count


@numba.njit(cache=True)
def _prepare_rows(
    positions,
    velocities,
    sources,
    axes,
    dipoles,
    valid,
    command_valid,
    finite_extra,
    c4,
    dt,
    drag_parameters,
    horizon,
    pairs,
    basis,
    accelerations,
    drag,
):
    """``prepare_batch`` of one-source commands into basis (>= P, 6, 5), accelerations and drag
    (>= P, 6); returns P, the rows filled (pairs: scratch of K - 1 indices)."""
    count = _usable_pair_indices(
        positions, velocities, sources, axes, dipoles, valid, command_valid, finite_extra, pairs
    )
    _pair_rows(
        positions, velocities, sources, axes, dipoles, pairs[:count], c4, dt, basis, accelerations
    )
    for p in range(count):
        if drag_parameters[0] > 0.0:
            k = pairs[p]
            _drag_rows(
                velocities[k : k + 1],
                drag_parameters[1],
                drag_parameters[2],
                drag_parameters[3],
                drag_parameters[4],
                drag[p : p + 1],
            )
        else:
            drag[p, :] = 0.0
    if horizon <= 1 or count == 0:
        return count
    # In place: window s reads rows starts[s] >= s onwards and is written to row s.
    starts = np.empty(count, dtype=np.int64)
    windows = _horizon_starts(pairs[:count], horizon, starts)
    flat_basis = basis.reshape(basis.shape[0], -1)
    _window_means(flat_basis, starts[:windows], horizon, flat_basis)
    _window_means(accelerations, starts[:windows], horizon, accelerations)
    _window_means(drag, starts[:windows], horizon, drag)
    return windows


@numba.njit(cache=True)
def _window_means(values, starts, horizon, out):
    """out[s] = mean of values[starts[s] : starts[s] + horizon] (rows of (P, m)); out may be
    values itself (row s is written after every window reading it)."""
    for s in range(starts.shape[0]):
        for c in range(values.shape[1]):
            total = 0.0
            for k in range(starts[s], starts[s] + horizon):
                total += values[k, c]
            out[s, c] = total / horizon


@numba.njit(cache=True)
def _pair_rows(positions, velocities, sources, axes, dipoles, pairs, c4, dt, basis, accelerations):
    """Per usable pair k: Eq. 2-16's basis (``wrench_model._wrench_basis_rows``) times m^2 d^-c4
    (Eq. 1's distance and dipole part) into basis (P, 6, 5), and (v[k+1] - v[k]) / dt into
    accelerations (P, 6)."""
    rho_hat = np.empty((1, 3))
    omega_hat = np.empty((1, 3))
    row = np.empty((1, 6, 5))
    for p in range(pairs.shape[0]):
        k = pairs[p]
        squared_distance = 0.0
        squared_axis = 0.0
        for a in range(3):
            rho_hat[0, a] = positions[k, a] - sources[k, a]
            squared_distance += rho_hat[0, a] * rho_hat[0, a]
            squared_axis += axes[k, a] * axes[k, a]
        distance, axis_norm = math.sqrt(squared_distance), math.sqrt(squared_axis)
        for a in range(3):
            rho_hat[0, a] /= distance
            omega_hat[0, a] = axes[k, a] / axis_norm
        wrench_basis_rows(rho_hat, omega_hat, row)
        log_inverse_distance = -0.5 * math.log(squared_distance)
        for j in range(5):
            scale = dipoles[k] * dipoles[k] * math.exp(log_inverse_distance * c4[j])
            for i in range(6):
                basis[p, i, j] = row[0, i, j] * scale
        for i in range(6):
            accelerations[p, i] = (velocities[k + 1, i] - velocities[k, i]) / dt


def _prepare_phasor_pairs(data: IdentificationData, spec: ModelSpec, pairs) -> PreparedBatch:
    """One PreparedBatch row per usable pair of superposed commands (``pairs``: usable_pairs())."""
    from eddy_drake.physics.superposition import polarizability_basis

    basis = polarizability_basis(data.phasor_sources, data.positions[pairs], data.phasors[pairs])
    accelerations = (data.velocities[pairs + 1] - data.velocities[pairs]) / data.dt
    velocities = data.velocities[pairs]
    drag = np.zeros_like(velocities) if spec.drag is None else drag_wrench(velocities, spec.drag)
    return PreparedBatch(basis, accelerations, drag, superposed=True)


def _unit_log_magnitude_rows(table: wrench_model.CanonicalCoefficients) -> np.ndarray:
    """(6, 5) rows [ln c0, c1, c2, c3, c4, c5] of ``table`` for ``_unit_log_magnitudes_one``."""
    return np.ascontiguousarray(
        np.stack([np.log(table.c0), table.c1, table.c2, table.c3, table.c4, table.c5])
    )


_LOG_MU0 = float(np.log(wrench_model.MU0))
_LN10 = float(wrench_model.LN10)
_MU0 = float(wrench_model.MU0)
_MIN_SKIN_PARAMETER = wrench_model._MIN_SKIN_PARAMETER
_MAX_LOG_MAGNITUDE = wrench_model._MAX_LOG_MAGNITUDE


@numba.njit(cache=True)
def _unit_log_magnitudes_one(radius, conductivity, frequency_hz, rows, log_out, dlog_out):
    """``wrench_model.log_canonical_magnitudes(1.0, radius, conductivity, frequency_hz, table)``
    of one sphere, compiled, into log_out (5,) and dlog_out (5,); ``rows`` from
    ``_unit_log_magnitude_rows``.  The formula of ``wrench_model.log_magnitude_offsets`` (a scalar
    fast path here because wrench_model stays free of numba; tests/test_fast_paths.py checks that
    they agree)."""
    skin = conductivity * _MU0 * frequency_hz * radius * radius
    log_radius, log_x = math.log(radius), math.log(max(skin, _MIN_SKIN_PARAMETER))
    for j in range(5):
        x_pow_c2 = math.exp(rows[2, j] * log_x)
        log_c0_x = rows[0, j] + log_x
        offset = (
            rows[1, j] * x_pow_c2 * log_c0_x
            + rows[3, j] * _LN10
            + _LOG_MU0
            + (rows[4, j] - rows[5, j]) * log_radius
        )
        log_out[j] = min(offset, _MAX_LOG_MAGNITUDE)  # ln d = 0 at unit distance
        dlog_out[j] = rows[1, j] * x_pow_c2 * (rows[2, j] * log_c0_x + 1.0)


def unit_magnitudes(z, spec: ModelSpec, *, derivatives: bool):
    """E(lambda) (5,): Eq. 1 at unit distance and unit dipole, and dE/dz (5, 2) if asked.

    The sensitivities are those of ``wrench_model.sphere_wrench_parameter_jacobian``:
    dlnE/dlnr = 2 G + c4 - c5 and dlnE/dlnsigma = G, with G = dlnE/dlnX from the model's own
    log-space Eq. 1 (one call on five numbers instead of the full per-sample Jacobian).

    Preconditions (not checked): z inside the bounds.
    """
    z = np.asarray(z, dtype=float)
    values, d_values = np.empty(5), np.empty((5, len(z)))
    _unit_magnitudes_into(z, spec._unit_rows, spec.frequency_hz, values, d_values)
    return values, (d_values if derivatives else None)


@numba.njit(cache=True)
def _unit_magnitudes_into(z, rows, frequency_hz, values, d_values):
    """``unit_magnitudes`` into values (5,) and d_values (5, n) (zeros in the gamma column: the
    wrench does not depend on it); rows: ``_unit_log_magnitude_rows``."""
    radius = z[0]
    log_values, dlog_dlogx = np.empty(5), np.empty(5)
    # The model's log-space core returns dlnE/dlnX alongside lnE, which the public functions only
    # expose through the per-sample Jacobian (slower here).
    _unit_log_magnitudes_one(radius, z[1] / SIGMA_SCALE, frequency_hz, rows, log_values, dlog_dlogx)
    for j in range(5):
        values[j] = math.exp(log_values[j])
        d_values[j, 0] = values[j] * (2.0 * dlog_dlogx[j] + rows[4, j] - rows[5, j]) / radius
        d_values[j, 1] = values[j] * dlog_dlogx[j] / z[1]  # d/d(sigma * 1e-9)
        for c in range(2, d_values.shape[1]):
            d_values[j, c] = 0.0


@numba.njit(cache=True)
def _mass_diagonal(z, added_mass, fixed_density, mass, d_mass):
    """Eq. 19's M(lambda) (6,) with the added mass, and d M / d z (n, 6) into the outputs: r (row
    0) and, with n == 3, gamma (row 2; M_sphere is linear in gamma)."""
    n = z.shape[0]
    density = z[2] / DENSITY_SCALE if n == 3 else fixed_density
    sphere, d_sphere = np.empty(6), np.empty(6)
    sphere_mass_diagonal_one(z[0], density, sphere, d_sphere)
    d_mass[:] = 0.0
    for i in range(6):
        mass[i] = added_mass[i] + sphere[i]
        d_mass[0, i] = d_sphere[i]
    if n == 3:  # d M / d(gamma * 1e-5) = M_sphere(r, 1) / 1e-5
        sphere_mass_diagonal_one(z[0], 1.0, sphere, d_sphere)
        for i in range(6):
            d_mass[2, i] = sphere[i] / DENSITY_SCALE


@numba.njit(cache=True)
def _unit_loss(
    z,
    basis,
    accelerations,
    drag,
    weights,
    added_mass,
    fixed_density,
    rows,
    frequency_hz,
    acceleration_loss,
    derivatives,
    gradient,
    hessian,
):
    """``_evaluate`` of a one-source batch in one compiled call: the value, and with
    ``derivatives`` the gradient and Gauss-Newton Hessian into the outputs."""
    n = z.shape[0]
    magnitudes, d_magnitudes = np.empty(5), np.empty((5, n))
    _unit_magnitudes_into(z, rows, frequency_hz, magnitudes, d_magnitudes)
    mass, d_mass = np.empty(6), np.empty((n, 6))
    _mass_diagonal(z, added_mass, fixed_density, mass, d_mass)
    if not derivatives:
        return _loss_value(basis, accelerations, drag, weights, magnitudes, mass, acceleration_loss)
    return _loss_derivatives(
        basis,
        accelerations,
        drag,
        weights,
        magnitudes,
        d_magnitudes,
        mass,
        d_mass,
        acceleration_loss,
        gradient,
        hessian,
    )


def phasor_magnitudes(z, spec: ModelSpec, *, derivatives: bool):
    """(Re a, Im a) (2,) of the sphere's polarizability (``physics_model.polarizability``) and its
    derivatives (2, 2) w.r.t. z, the magnitudes of a superposed batch.

    a = -2 pi r^3 S(ka) with ka proportional to r sqrt(sigma), so with s = dlnS/dln(ka):
    dln a/dln r = 3 + s and dln a/dln sigma = s / 2; s by a central difference in ln(ka)
    (S is analytic; the error is ~1e-10 relative).

    Preconditions (not checked): z inside the bounds.
    """
    from eddy_drake.physics import physics_model

    radius = z[0]
    conductivity = z[1] / SIGMA_SCALE
    alpha = complex(physics_model.polarizability_unchecked(radius, conductivity, spec.frequency_hz))
    values = np.array([alpha.real, alpha.imag])
    if not derivatives:
        return values, None
    ka = (1.0 + 1.0j) * radius / physics_model.skin_depth(conductivity, spec.frequency_hz)
    step = 1e-5
    up, down = physics_model.screening_function(ka * np.exp(np.array([step, -step])))
    slope = (np.log(up) - np.log(down)) / (2.0 * step)
    d_alpha_dr = alpha * (3.0 + slope) / radius
    d_alpha_dz1 = alpha * slope / (2.0 * z[1])
    d_values = np.array([[d_alpha_dr.real, d_alpha_dz1.real], [d_alpha_dr.imag, d_alpha_dz1.imag]])
    return values, d_values


def _evaluate(z, batch: PreparedBatch, spec: ModelSpec, loss: str, derivatives: bool):
    """Eq. 20 or 21 summed over the batch: (value, gradient, Gauss-Newton Hessian) or value only."""
    n = len(z)
    if batch.count == 0:
        return (0.0, np.zeros(n), np.zeros((n, n))) if derivatives else 0.0
    acceleration_loss = loss == "acceleration"
    gradient, hessian = np.empty(n), np.empty((n, n))
    if not batch.superposed:
        value = _unit_loss(
            np.asarray(z, dtype=float),
            batch.basis,
            batch.accelerations,
            batch.drag,
            spec.weights,
            spec.added_mass_diagonal,
            spec.density,
            spec._unit_rows,
            spec.frequency_hz,
            acceleration_loss,
            derivatives,
            gradient,
            hessian,
        )
        return (value, gradient, hessian) if derivatives else value
    magnitudes, d_magnitudes = phasor_magnitudes(z, spec, derivatives=derivatives)
    if d_magnitudes is not None and d_magnitudes.shape[1] < n:  # the wrench ignores gamma
        d_magnitudes = np.pad(d_magnitudes, ((0, 0), (0, n - d_magnitudes.shape[1])))
    mass, d_mass = np.empty(6), np.empty((n, 6))
    _mass_diagonal(np.asarray(z, dtype=float), spec.added_mass_diagonal, spec.density, mass, d_mass)
    if not derivatives:
        return _loss_value(
            batch.basis,
            batch.accelerations,
            batch.drag,
            spec.weights,
            magnitudes,
            mass,
            acceleration_loss,
        )
    value = _loss_derivatives(
        batch.basis,
        batch.accelerations,
        batch.drag,
        spec.weights,
        magnitudes,
        np.ascontiguousarray(d_magnitudes),
        mass,
        d_mass,
        acceleration_loss,
        gradient,
        hessian,
    )
    return value, gradient, hessian


@numba.njit(cache=True)
def _residual_row(
    basis, accelerations, drag, magnitudes, mass, acceleration_loss, p, residual, total
):
    """residual (6,) of pair p (Eq. 20: a - (w + drag) / M; Eq. 21: M a - (w + drag)) and
    total (6,) = w + drag, with w = basis[p] @ magnitudes."""
    for i in range(6):
        wrench = 0.0
        for j in range(basis.shape[2]):
            wrench += basis[p, i, j] * magnitudes[j]
        total[i] = wrench + drag[p, i]
        if acceleration_loss:
            residual[i] = accelerations[p, i] - total[i] / mass[i]
        else:
            residual[i] = mass[i] * accelerations[p, i] - total[i]


@numba.njit(cache=True)
def _loss_value(basis, accelerations, drag, weights, magnitudes, mass, acceleration_loss):
    """sum_p residual_p^T W residual_p (``_residual_row``)."""
    residual = np.empty(6)
    total = np.empty(6)
    value = 0.0
    for p in range(basis.shape[0]):
        _residual_row(
            basis, accelerations, drag, magnitudes, mass, acceleration_loss, p, residual, total
        )
        for i in range(6):
            value += weights[i] * residual[i] * residual[i]
    return value


@numba.njit(cache=True)
def _loss_derivatives(
    basis,
    accelerations,
    drag,
    weights,
    magnitudes,
    d_magnitudes,
    mass,
    d_mass,
    acceleration_loss,
    gradient,
    hessian,
):
    """The loss, its gradient (n,) and Gauss-Newton Hessian (n, n) w.r.t. z into the outputs:
    d residual / d z = -(basis @ dE/dz) (/ M) plus the mass's own dependence (d_mass (n, 6), rows
    of zeros for the parameters M does not depend on)."""
    n = gradient.shape[0]
    residual = np.empty(6)
    total = np.empty(6)
    d_residual = np.empty((6, n))
    gradient[:] = 0.0
    hessian[:] = 0.0
    value = 0.0
    for p in range(basis.shape[0]):
        _residual_row(
            basis, accelerations, drag, magnitudes, mass, acceleration_loss, p, residual, total
        )
        for i in range(6):
            for c in range(n):
                d_wrench = 0.0
                for j in range(basis.shape[2]):
                    d_wrench += basis[p, i, j] * d_magnitudes[j, c]
                if acceleration_loss:
                    d_residual[i, c] = -d_wrench / mass[i] + total[i] * d_mass[c, i] / (
                        mass[i] * mass[i]
                    )
                else:
                    d_residual[i, c] = -d_wrench + accelerations[p, i] * d_mass[c, i]
            weighted = weights[i] * residual[i]
            value += weighted * residual[i]
            for c in range(n):
                gradient[c] += 2.0 * weighted * d_residual[i, c]
                for d in range(n):
                    hessian[c, d] += 2.0 * weights[i] * d_residual[i, c] * d_residual[i, d]
    return value


def _as_batch(data, spec: ModelSpec) -> PreparedBatch:
    return data if isinstance(data, PreparedBatch) else prepare_batch(data, spec)


def _checked_scaled(params, spec: ModelSpec) -> np.ndarray:
    params = as_positive_array("params", params).reshape(-1)
    if params.size != spec.parameter_count:
        names = "(r, sigma, gamma)" if spec.estimates_density else "(r, sigma)"
        raise ValueError(f"params: expected {names} (got {tuple(params)})")
    z = to_scaled(params)
    if np.any(z < spec.lower) or np.any(z > spec.upper):
        density = f", gamma in {spec.density_bounds}" if spec.estimates_density else ""
        raise ValueError(
            f"params: must lie within r in {spec.radius_bounds}, sigma in "
            f"{spec.conductivity_bounds}{density} (got {tuple(from_scaled(z))})"
        )
    return z


def acceleration_loss(params, data, spec: ModelSpec) -> LossEvaluation:
    """L_a of Eq. 20 summed over the usable pairs of ``data`` (IdentificationData or PreparedBatch).

    ``params`` is (r, sigma) in physical units; the derivatives are w.r.t. z = (r, sigma * 1e-9).
    """
    z = _checked_scaled(params, spec)
    return LossEvaluation(*_evaluate(z, _as_batch(data, spec), spec, "acceleration", True))


def wrench_loss(params, data, spec: ModelSpec) -> LossEvaluation:
    """L_w of Eq. 21 summed over the usable pairs; derivatives w.r.t. z = (r, sigma * 1e-9)."""
    z = _checked_scaled(params, spec)
    return LossEvaluation(*_evaluate(z, _as_batch(data, spec), spec, "wrench", True))


def prior_loss(params, spec: ModelSpec) -> LossEvaluation:
    """L_p of Eq. 25, ||z_p - z||^2 in scaled variables (unweighted), with its derivatives."""
    z = _checked_scaled(params, spec)
    offset = z - spec.scaled_prior_center
    return LossEvaluation(float(offset @ offset), 2.0 * offset, 2.0 * np.eye(len(z)))


def objective(params, data, spec: ModelSpec, *, prior_weight: float = 0.0) -> LossEvaluation:
    """The spec's loss (Eq. 20 or 21) plus ``prior_weight`` times Eq. 25."""
    z = _checked_scaled(params, spec)
    return LossEvaluation(*_objective(z, _as_batch(data, spec), spec, prior_weight, True))


@dataclass(frozen=True)
class Information:
    """How much a batch says about lambda: the Gauss-Newton information of the loss (§6).

    Attributes:
        matrix: (n, n) J^T W J of the loss's residuals w.r.t. z (half the Gauss-Newton Hessian of
            Eq. 20 or 21, without the prior).
        relative: (n, n) the same w.r.t. ln lambda (diag(z) matrix diag(z)): each parameter in its
            own scale, so the entries compare across r, sigma and gamma.
        eigenvalues: (n,) of ``relative``, ascending.
        relative_std: (n,) sqrt(diag(relative^-1)): the relative standard error of each parameter
            if the residuals were independent with unit variance in the loss's units (Cramer-Rao;
            inf where ``relative`` is singular).  The tracker's errors are correlated, so read it
            as a scale, not as a confidence interval.
    """

    matrix: np.ndarray
    relative: np.ndarray
    eigenvalues: np.ndarray
    relative_std: np.ndarray

    @property
    def smallest(self) -> float:
        """The smallest eigenvalue of ``relative``: the information of the worst direction."""
        return float(self.eigenvalues[0])

    @property
    def condition(self) -> float:
        """Largest over smallest eigenvalue of ``relative`` (inf when singular)."""
        smallest = self.eigenvalues[0]
        return float(self.eigenvalues[-1] / smallest) if smallest > 0.0 else math.inf


def information_from_hessian(z, hessian) -> Information:
    """``Information`` of a data loss's Gauss-Newton Hessian (w.r.t. z) at z."""
    hessian = np.asarray(hessian, dtype=float)
    n = len(hessian)
    matrix, relative = np.empty((n, n)), np.empty((n, n))
    eigenvalues, relative_std = np.empty(n), np.empty(n)
    _information_into(
        np.asarray(z, dtype=float), hessian, matrix, relative, eigenvalues, relative_std
    )
    return Information(matrix, relative, eigenvalues, relative_std)


@numba.njit(cache=True)
def _information_into(z, hessian, matrix, relative, eigenvalues, relative_std):
    """``information_from_hessian``'s arrays into the outputs (LAPACK's symmetric eigenvalues and
    a solve against the identity, as numpy's eigvalsh and inv)."""
    n = z.shape[0]
    for i in range(n):
        for j in range(n):
            matrix[i, j] = 0.5 * hessian[i, j]
    for i in range(n):
        for j in range(n):
            relative[i, j] = 0.5 * (matrix[i, j] * (z[i] * z[j]) + matrix[j, i] * (z[j] * z[i]))
    eigenvalues[:] = np.linalg.eigvalsh(relative)
    if eigenvalues[0] > 1e-12 * max(eigenvalues[n - 1], 1e-300):
        inverse = np.linalg.solve(relative, np.eye(n))
        for i in range(n):
            relative_std[i] = math.sqrt(max(inverse[i, i], 0.0))
    else:
        relative_std[:] = math.inf


def information_summary_into(params, hessian, out) -> None:
    """``information_from_hessian(to_scaled(params), hessian)`` summarised into out[: 3 + n]: the
    smallest and largest eigenvalue of ``relative``, its ``condition`` and ``relative_std`` (the
    estimator's ``information`` port, every period, without the intermediate arrays)."""
    _information_summary(np.asarray(params, dtype=float), _SCALES, hessian, out)


@numba.njit(cache=True)
def _information_summary(params, scales, hessian, out):
    n = params.shape[0]
    z = np.empty(n)
    for i in range(n):
        z[i] = params[i] * scales[i]  # to_scaled
    matrix, relative = np.empty((n, n)), np.empty((n, n))
    eigenvalues, relative_std = np.empty(n), np.empty(n)
    _information_into(z, hessian, matrix, relative, eigenvalues, relative_std)
    smallest = eigenvalues[0]
    out[0], out[1] = smallest, eigenvalues[n - 1]
    out[2] = eigenvalues[n - 1] / smallest if smallest > 0.0 else math.inf  # Information.condition
    for i in range(n):
        out[3 + i] = relative_std[i]


def information(params, data, spec: ModelSpec) -> Information:
    """The Gauss-Newton information of ``spec``'s loss (Eq. 20 or 21) over the usable pairs of
    ``data`` (IdentificationData or PreparedBatch) at ``params``, without the prior (§6).

    ``params`` on a bound to rounding (an optimiser's projected step, converted back and forth
    between scaled and physical units) is accepted and clipped onto it.
    """
    params = as_positive_array("params", params).reshape(-1)
    span = spec.upper - spec.lower
    if params.size == spec.parameter_count:
        z = to_scaled(params)
        inside = (z >= spec.lower - 1e-12 * span) & (z <= spec.upper + 1e-12 * span)
        if np.all(inside):
            params = from_scaled(np.clip(z, spec.lower, spec.upper))
    z = _checked_scaled(params, spec)
    _, _, hessian = _evaluate(z, _as_batch(data, spec), spec, spec.loss, True)
    return information_from_hessian(z, hessian)


def _objective(z, batch, spec: ModelSpec, prior_weight: float, derivatives: bool):
    result = _evaluate(z, batch, spec, spec.loss, derivatives)
    if not derivatives:
        return result + _prior_term(z, spec, prior_weight)
    return _with_prior(z, *result, spec, prior_weight)


def _prior_term(z, spec: ModelSpec, prior_weight: float):
    """``prior_weight`` times Eq. 25 at z."""
    return _prior_value(np.asarray(z, dtype=float), spec.scaled_prior_center, prior_weight)


def _with_prior(z, value, gradient, hessian, spec: ModelSpec, prior_weight: float):
    """A data loss's (value, gradient, Hessian) plus ``prior_weight`` times Eq. 25's."""
    gradient, hessian = np.array(gradient, dtype=float), np.array(hessian, dtype=float)
    value = _add_prior(
        np.asarray(z, dtype=float), spec.scaled_prior_center, prior_weight, value, gradient, hessian
    )
    return value, gradient, hessian


@numba.njit(cache=True)
def _prior_value(z, center, weight):
    """weight ||z - z_p||^2 (Eq. 25, scaled variables)."""
    total = 0.0
    for i in range(z.shape[0]):
        total += (z[i] - center[i]) * (z[i] - center[i])
    return weight * total


@numba.njit(cache=True)
def _add_prior(z, center, weight, value, gradient, hessian):
    """Adds weight times Eq. 25 to the gradient and Hessian in place; returns value plus it."""
    for i in range(z.shape[0]):
        gradient[i] += 2.0 * weight * (z[i] - center[i])
        hessian[i, i] += 2.0 * weight
    return value + _prior_value(z, center, weight)


def _objective_terms(z, batch: PreparedBatch, spec: ModelSpec, prior_weight: float):
    """The objective with the weighted prior (value, gradient, Hessian) and the data loss's
    Hessian alone, at z (n,) float, for a non-empty batch (one compiled call for one source)."""
    n = len(z)
    gradient, hessian, data_hessian = np.empty(n), np.empty((n, n)), np.empty((n, n))
    if batch.superposed:
        data_value, data_gradient, data_hessian = _evaluate(z, batch, spec, spec.loss, True)
        return (
            *_with_prior(z, data_value, data_gradient, data_hessian, spec, prior_weight),
            data_hessian,
        )
    value = _unit_objective(
        z,
        batch.basis,
        batch.accelerations,
        batch.drag,
        spec.weights,
        spec.added_mass_diagonal,
        spec.density,
        spec._unit_rows,
        spec.frequency_hz,
        spec.loss == "acceleration",
        spec.scaled_prior_center,
        prior_weight,
        gradient,
        hessian,
        data_hessian,
    )
    return value, gradient, hessian, data_hessian


@numba.njit(cache=True)
def _unit_objective(
    z,
    basis,
    accelerations,
    drag,
    weights,
    added_mass,
    fixed_density,
    rows,
    frequency_hz,
    acceleration_loss,
    center,
    prior_weight,
    gradient,
    hessian,
    data_hessian,
):
    """``_objective_terms`` of a one-source batch: the data loss (``_unit_loss``) plus the prior."""
    value = _unit_loss(
        z,
        basis,
        accelerations,
        drag,
        weights,
        added_mass,
        fixed_density,
        rows,
        frequency_hz,
        acceleration_loss,
        True,
        gradient,
        data_hessian,
    )
    hessian[:, :] = data_hessian
    return _add_prior(z, center, prior_weight, value, gradient, hessian)


# ---------------------------------------------------------------------------------------------
# Eq. 22: batch identification.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BatchOptions:
    """Projected Gauss-Newton settings for Eq. 22.

    Attributes:
        max_iterations: Newton iterations at most.
        max_step: the longest Newton step (max norm, scaled units: 1 cm in r, 1e7 S/m in sigma).
            Far from a fit the Gauss-Newton model is poor and a full step can jump over the
            nearest basin to a bound (seen in the tank from the paper's start r = 0.01 m).
        step_tolerance: stop when a step moves z by less than this (max norm, scaled units).
        relative_tolerance: stop when the loss falls by less than this fraction in one iteration.
        damping: initial Levenberg-Marquardt damping, relative to diag(H).
        backtracking_factor, max_backtracks, armijo: the line search.
    """

    max_iterations: int = 200
    max_step: float = 0.01
    step_tolerance: float = 1e-12
    relative_tolerance: float = 1e-14
    damping: float = 1e-6
    backtracking_factor: float = 0.5
    max_backtracks: int = 40
    armijo: float = 1e-4


@dataclass(frozen=True)
class BatchResult:
    """Outcome of ``batch_identify``.

    Attributes:
        radius, conductivity: the identified lambda, m and S/m.
        loss: the final objective (data loss plus weighted prior).
        iterations: Newton iterations taken.
        converged: a stopping test passed before ``max_iterations``.
        history: (iterations + 1, n + 1) rows [r, sigma, (gamma,) objective] from the start.
        density: the identified gamma when it is estimated, else None.
    """

    radius: float
    conductivity: float
    loss: float
    iterations: int
    converged: bool
    history: np.ndarray
    density: float | None = None

    @property
    def params(self) -> np.ndarray:
        """(r, sigma), or (r, sigma, gamma) when the density is estimated."""
        if self.density is None:
            return np.array([self.radius, self.conductivity])
        return np.array([self.radius, self.conductivity, self.density])


def _free_variables(z, gradient, spec: ModelSpec) -> np.ndarray:
    """Variables not held at a bound by a gradient pushing outward (the projected method's set)."""
    span = spec.upper - spec.lower
    at_lower = (z <= spec.lower + 1e-12 * span) & (gradient > 0.0)
    at_upper = (z >= spec.upper - 1e-12 * span) & (gradient < 0.0)
    return ~(at_lower | at_upper)


def _damped_newton_trial(z, value, gradient, hessian, free, batch, spec, weight, options, damping):
    """A Levenberg-Marquardt-damped projected Newton step with Armijo backtracking.

    Returns (accepted z or None, updated damping).  The damping falls after a full step and rises
    (x100) whenever the damped direction is not a descent direction or its line search fails.
    """
    sub_hessian = hessian[np.ix_(free, free)]
    diagonal = np.diag(np.maximum(np.diag(sub_hessian), 1e-300))
    for _ in range(8):
        step = np.zeros(len(z))
        step[free] = -np.linalg.solve(sub_hessian + damping * diagonal, gradient[free])
        step *= min(1.0, options.max_step / max(np.max(np.abs(step)), 1e-300))
        if np.all(np.isfinite(step)) and gradient @ step < 0.0:
            scale = 1.0
            for _ in range(options.max_backtracks + 1):
                trial = np.clip(z + scale * step, spec.lower, spec.upper)
                slope = gradient @ (trial - z)
                if (
                    slope < 0.0
                    and _objective(trial, batch, spec, weight, False)
                    <= value + options.armijo * slope
                ):
                    if scale == 1.0:
                        damping = max(0.1 * damping, 1e-12)
                    return trial, damping
                scale *= options.backtracking_factor
        damping *= 100.0
    return None, damping


def batch_identify(
    data,
    spec: ModelSpec,
    initial_params,
    *,
    use_prior: bool = False,
    prior_weight: float | None = None,
    options: BatchOptions = BatchOptions(),
) -> BatchResult:
    """Eq. 22: lambda* = argmin over the box of sum_k L(lambda, k) (+ weighted Eq. 25).

    Projected Newton with the Gauss-Newton Hessian and Levenberg-Marquardt damping: variables held
    at a bound by the gradient are fixed, the others take the damped Newton step, and a
    backtracking line search along the projected path enforces the Armijo decrease.

    Args:
        data: IdentificationData (or a PreparedBatch of it).
        spec: the model; ``spec.loss`` picks Eq. 20 or 21.
        initial_params: starting (r, sigma) (with gamma: (r, sigma, gamma)), inside the bounds.
        use_prior: add ``prior_weight`` (default ``spec.prior_weight``) times Eq. 25.
        options: iteration limits and tolerances.
    """
    batch = _as_batch(data, spec)
    z = _checked_scaled(initial_params, spec)
    weight = (spec.prior_weight if prior_weight is None else float(prior_weight)) * use_prior
    value, gradient, hessian = _objective(z, batch, spec, weight, True)
    history = [np.array([*from_scaled(z), value])]
    damping = options.damping
    converged = False
    iterations = 0
    while iterations < options.max_iterations:
        free = _free_variables(z, gradient, spec)
        if not np.any(gradient[free] != 0.0):
            converged = True  # the projected gradient vanishes: a KKT point of the box
            break
        trial, damping = _damped_newton_trial(
            z, value, gradient, hessian, free, batch, spec, weight, options, damping
        )
        if trial is None:
            converged = True  # no decrease is possible within floating point: a minimum
            break
        iterations += 1
        move = trial - z
        previous = value
        z = trial
        value, gradient, hessian = _objective(z, batch, spec, weight, True)
        history.append(np.array([*from_scaled(z), value]))
        if np.max(np.abs(move)) < options.step_tolerance or (
            previous - value <= options.relative_tolerance * abs(previous)
        ):
            converged = True
            break
    params = from_scaled(z)
    return BatchResult(
        float(params[0]),
        float(params[1]),
        float(value),
        iterations,
        converged,
        np.array(history),
        float(params[2]) if len(params) == 3 else None,
    )


# ---------------------------------------------------------------------------------------------
# Eq. 23: the online update.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class OnlineOptions:
    """Settings of the single step per control period (Eq. 23).

    Attributes:
        method: "gradient" (plain projected gradient) or "momentum" (Qian 1999).
        momentum: beta of the momentum update v <- beta v - alpha g.
        initial_step: cap (max norm, scaled units: m for r, 1e9 S/m for sigma) on the gradient
            part of the first trial.  The first trial's step length is the minimiser of the
            Gauss-Newton model along -g (the Cauchy step), alpha_0 = g.g / g.H g, capped at
            initial_step / |g|_inf: independent of the loss's units and of the batch size, and
            accepted at once in almost every period.
        backtracking_factor: the trial step is multiplied by this until Armijo holds.
        max_backtracks: trials at most per direction (the search also stops once the predicted
            decrease is below 1e-12 of the loss, where rounding decides).
        armijo: sufficient-decrease constant c1.
        use_prior: add the weighted Eq. 25 (the paper's final choice, §5.4-5.5).
        prior_weight: the weight of Eq. 25 (None: ``spec.prior_weight``).
    """

    method: str = "momentum"
    momentum: float = 0.9
    initial_step: float = 0.002
    backtracking_factor: float = 0.5
    max_backtracks: int = 8
    armijo: float = 1e-4
    use_prior: bool = True
    prior_weight: float | None = None

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method: must be one of {list(METHODS)} (got {self.method!r})")
        if not 0.0 <= self.momentum < 1.0:
            raise ValueError(f"momentum: must be in [0, 1) (got {self.momentum!r})")
        as_positive_array("initial_step", self.initial_step)
        if not 0.0 < self.backtracking_factor < 1.0:
            raise ValueError(
                f"backtracking_factor: must be in (0, 1) (got {self.backtracking_factor!r})"
            )
        if int(self.max_backtracks) < 0:
            raise ValueError(f"max_backtracks: must be >= 0 (got {self.max_backtracks!r})")
        if not 0.0 < self.armijo < 1.0:
            raise ValueError(f"armijo: must be in (0, 1) (got {self.armijo!r})")
        if self.prior_weight is not None and not (
            np.isfinite(self.prior_weight) and self.prior_weight >= 0.0
        ):
            raise ValueError(f"prior_weight: must be finite and >= 0 (got {self.prior_weight!r})")


@dataclass(frozen=True)
class OnlineStepInfo:
    """What one ``online_step`` did.

    Attributes:
        pairs: usable pairs in the mini-batch (0: no step was attempted).
        loss_before, loss_after: the mini-batch objective at the old and new parameters.
        step_scale: the accepted line-search factor t (0: no acceptable step).
        evaluations: objective evaluations in the line search.
        used_momentum: the accepted direction included the momentum term.
    """

    pairs: int
    loss_before: float
    loss_after: float
    step_scale: float
    evaluations: int
    used_momentum: bool
    #: The data loss's Gauss-Newton Hessian (w.r.t. z, without the prior) at the new parameters:
    #: ``information_from_hessian(to_scaled(new_params), data_hessian)`` is ``information`` there
    #: (None when no step was attempted).
    data_hessian: np.ndarray | None = field(default=None, compare=False)


def online_step(params, momentum, batch, spec: ModelSpec, options: OnlineOptions):
    """One projected (momentum) gradient step of Eq. 23 on a mini-batch; a pure function.

    The momentum direction p = beta v - alpha_0 g (alpha_0: see ``OnlineOptions.initial_step``) is
    tried first when it is a descent direction; if its line search fails, the plain gradient
    direction -alpha_0 g is tried (momentum reset).
    Each trial is projected onto the bounds and must satisfy Armijo,
    L(z_new) <= L(z) + c1 g . (z_new - z), with g . (z_new - z) < 0.  The new momentum is the move
    actually made (so a bound stops it).  Without usable pairs, nothing changes.

    Preconditions (not checked, hot path): ``params`` (n,) physical (r, sigma[, gamma]) inside
    the bounds, ``momentum`` (n,) in scaled units (zeros to start).

    Args:
        params: current (r, sigma).
        momentum: the previous move v in scaled units.
        batch: IdentificationData (e.g. the latest 25 pairs) or its PreparedBatch.
        spec: the model.
        options: the method and the line search.

    Returns:
        (new_params (2,) physical, new_momentum (2,) scaled, OnlineStepInfo).
    """
    batch = _as_batch(batch, spec)
    params = np.asarray(params, dtype=float)
    momentum = np.asarray(momentum, dtype=float)
    if batch.count == 0:
        return params.copy(), momentum.copy(), OnlineStepInfo(0, 0.0, 0.0, 0.0, 0, False)
    weight = 0.0
    if options.use_prior:
        weight = spec.prior_weight if options.prior_weight is None else options.prior_weight
    z = to_scaled(params)
    value, gradient, hessian, data_hessian = _objective_terms(z, batch, spec, weight)
    # The n = 2 or 3 vectors in plain floats from here: numpy's per-call cost would dominate.
    g, n = gradient.tolist(), len(z)
    gradient_size = max(abs(v) for v in g)
    if not gradient_size > 0.0:
        return (
            params.copy(),
            momentum.copy(),
            OnlineStepInfo(batch.count, value, value, 0.0, 0, False, data_hessian),
        )
    # First trial: the minimiser of the Gauss-Newton model along -g (Cauchy step), capped so that
    # the gradient part moves no variable by more than initial_step.
    h = hessian.tolist()
    curvature = sum(sum(g[i] * h[i][j] for i in range(n)) * g[j] for j in range(n))
    step_length = options.initial_step / gradient_size
    if curvature > 0.0:
        step_length = min(step_length, sum(v * v for v in g) / curvature)
    gradient_part = [-step_length * v for v in g]
    directions = []
    if options.method == "momentum":
        heavy_ball = [
            options.momentum * m + p for m, p in zip(momentum.tolist(), gradient_part, strict=True)
        ]
        if sum(a * b for a, b in zip(g, heavy_ball, strict=True)) < 0.0:
            directions.append((heavy_ball, True))
    directions.append((gradient_part, False))
    evaluations = 0
    start, lower, upper = z.tolist(), spec.lower.tolist(), spec.upper.tolist()
    # Below this first-order decrease, rounding in L decides Armijo: the step is converged.
    negligible = _NEGLIGIBLE_RELATIVE_DECREASE * value
    for direction, with_momentum in directions:
        scale = 1.0
        for _ in range(int(options.max_backtracks) + 1):
            trial = [
                min(max(start[i] + scale * direction[i], lower[i]), upper[i]) for i in range(n)
            ]
            move = [trial[i] - start[i] for i in range(n)]
            slope = sum(g[i] * move[i] for i in range(n))
            if -slope <= negligible:
                break
            if slope < 0.0:
                # With derivatives: the accepted trial's Hessian is the information there.
                trial_z = np.array(trial)
                trial_value, _, _, trial_hessian = _objective_terms(trial_z, batch, spec, weight)
                evaluations += 1
                if trial_value <= value + options.armijo * slope:
                    new_momentum = np.array(move) if options.method == "momentum" else np.zeros(n)
                    return (
                        from_scaled(trial_z),
                        new_momentum,
                        OnlineStepInfo(
                            batch.count,
                            value,
                            trial_value,
                            scale,
                            evaluations,
                            with_momentum,
                            trial_hessian,
                        ),
                    )
            scale *= options.backtracking_factor
    return (
        params.copy(),
        np.zeros(n),
        OnlineStepInfo(batch.count, value, value, 0.0, evaluations, False, data_hessian),
    )


# ---------------------------------------------------------------------------------------------
# The estimator's sample buffer (pure functions on one array, so a Drake Context can hold it).
# ---------------------------------------------------------------------------------------------

#: Columns of one buffer row.
ROW_POSITION = slice(0, 3)
ROW_VELOCITY = slice(3, 9)
ROW_SOURCE_POSITION = slice(9, 12)
ROW_OMEGA_HAT = slice(12, 15)
ROW_DIPOLE = 15
ROW_STATE_VALID = 16
ROW_COMMAND_VALID = 17
ROW_WIDTH = 18
# Integer starts of the slices above, for the compiled kernels.
ROW_POSITION_START, ROW_VELOCITY_START, ROW_COMMAND_START = 0, 3, 9


def empty_sample_buffer(capacity: int, *, source_count: int = 0) -> np.ndarray:
    """A buffer of ``capacity`` rows, all invalid; rows are chronological, the newest last.

    ``source_count`` > 0: rows with room for every source's phasor (superposed commands)."""
    if int(capacity) < 2:
        raise ValueError(f"capacity: a buffer needs >= 2 samples for one pair (got {capacity})")
    return np.zeros((int(capacity), ROW_WIDTH + 6 * int(source_count)))


_NO_PHASORS = np.zeros(0)


def record_sample(
    buffer,
    *,
    time: float,
    previous_time: float,
    position,
    velocity,
    command_source_position,
    command_omega_hat,
    command_dipole: float,
    command_valid: bool,
    command_time: float,
    tolerance: float,
    command_phasors=None,
    out=None,
) -> np.ndarray:
    """Appends the sample at ``time`` and files the command where it acted; returns the new buffer.

    ``command_phasors`` (n, 3) complex: a superposed command (every source's phasor); the buffer
    then has ``ROW_WIDTH + 6 n`` columns (``empty_sample_buffer(capacity, source_count=n)``), the
    phasors packed as ``layouts.pack_phasors`` after the ``ROW_WIDTH`` columns, and the one-source
    fields are ignored (pass zeros).

    Row j holds the state at t_j and the command held during [t_j, t_{j+1}).  A command stamped t_c
    (when its controller computed it) and read at t_k has acted since t_c, so:

    * t_c <= t_{k-1} + tol (a sample-and-hold controller updated at the same instants, as in
      Drake's simultaneous discrete updates): it acted during [t_{k-1}, t_k), the previous row's.
    * t_c >= t_k - tol (the command is already the one computed now): it acts from t_k, the new
      row's (the next call confirms it or, if a newer one arrives, leaves it standing).
    * in between: the command changed during [t_{k-1}, t_k), so the previous row's pair is mixed
      and marked invalid; the new row waits for the next call.

    The new row's command stays invalid until known.  A state with NaN or a command with NaN or
    ``command_valid`` False is marked invalid (its pairs are skipped).

    ``out``: an array of the buffer's shape (not the buffer itself) to write the new buffer into
    (returned); None allocates it.

    Preconditions (not checked, hot path): ``buffer`` from ``empty_sample_buffer``;
    ``previous_time`` the time of the newest row (NaN if the buffer is empty).
    """
    buffer = np.asarray(buffer, dtype=float)
    new = np.empty_like(buffer) if out is None else out
    extra = _NO_PHASORS
    if command_phasors is not None:
        m = np.asarray(command_phasors, dtype=complex).reshape(-1, 3)
        extra = np.concatenate((m.real, m.imag), axis=1).reshape(-1)
        if extra.size != buffer.shape[1] - ROW_WIDTH:
            raise ValueError(
                f"command_phasors: {m.shape[0]} sources for a buffer of "
                f"{(buffer.shape[1] - ROW_WIDTH) // 6}"
            )
    _record_into(
        buffer,
        new,
        float(time),
        float(previous_time),
        np.asarray(position, dtype=float),
        np.asarray(velocity, dtype=float),
        np.asarray(command_source_position, dtype=float),
        np.asarray(command_omega_hat, dtype=float),
        float(command_dipole),
        extra,
        bool(command_valid),
        float(command_time),
        float(tolerance),
    )
    return new


@numba.njit(cache=True)
def _record_into(
    buffer,
    new,
    time,
    previous_time,
    position,
    velocity,
    source,
    axis,
    dipole,
    extra,
    command_valid,
    command_time,
    tolerance,
):
    """``record_sample`` into ``new`` (the buffer's shape); extra = the packed phasors (empty for
    one-source commands)."""
    rows = buffer.shape[0]
    for r in range(rows - 1):
        new[r, :] = buffer[r + 1, :]
    row = new[rows - 1]
    row[:] = 0.0
    state_ok = True
    for a in range(3):
        state_ok = state_ok and math.isfinite(position[a])
    for a in range(6):
        state_ok = state_ok and math.isfinite(velocity[a])
    if state_ok:
        row[ROW_POSITION_START : ROW_POSITION_START + 3] = position
        row[ROW_VELOCITY_START : ROW_VELOCITY_START + 6] = velocity
    row[ROW_STATE_VALID] = 1.0 if state_ok else 0.0
    command = np.empty(7)  # the row's source (3), axis (3), m
    command[0:3], command[3:6], command[6] = source, axis, dipole
    command_ok = command_valid and math.isfinite(command_time) and dipole >= 0.0
    for value in command:
        command_ok = command_ok and math.isfinite(value)
    for value in extra:
        command_ok = command_ok and math.isfinite(value)
    has_previous = math.isfinite(previous_time)
    target = -1
    if has_previous and command_time <= previous_time + tolerance:
        target = rows - 2  # it acted during [t_{k-1}, t_k): the previous row's
    elif command_time >= time - tolerance:
        target = rows - 1  # it acts from t_k: the new row's
    elif has_previous:
        new[rows - 2, ROW_COMMAND_VALID] = 0.0  # it changed during [t_{k-1}, t_k): a mixed pair
    if target >= 0:
        for c in range(command.shape[0]):
            new[target, ROW_COMMAND_START + c] = command[c] if command_ok else 0.0
        for c in range(extra.shape[0]):
            new[target, ROW_WIDTH + c] = extra[c] if command_ok else 0.0
        new[target, ROW_COMMAND_VALID] = 1.0 if command_ok else 0.0


class BufferBatch:
    """``prepare_batch(data_from_buffer(buffer, dt), spec)`` for a buffer of one-source commands,
    in one compiled pass into arrays allocated once (the estimator's step, every period).

    The PreparedBatch that ``prepare`` returns views those arrays: the next call overwrites it.
    """

    def __init__(self, capacity: int, spec: ModelSpec):
        rows = int(capacity) - 1
        self._basis, self._accelerations = np.empty((rows, 6, 5)), np.empty((rows, 6))
        self._drag, self._pairs = np.empty((rows, 6)), np.empty(rows, dtype=np.int64)
        self._finite = np.ones(int(capacity), dtype=bool)
        self._c4 = np.ascontiguousarray(spec.table.c4, dtype=float)
        self._drag_parameters = _drag_parameters(spec)
        self._horizon = int(spec.acceleration_horizon)

    def prepare(self, buffer: np.ndarray, dt: float) -> PreparedBatch:
        """``buffer``: (capacity, ROW_WIDTH) from ``record_sample``; ``dt`` > 0 (not checked)."""
        count = _prepare_buffer_rows(
            buffer,
            self._finite,
            self._c4,
            dt,
            self._drag_parameters,
            self._horizon,
            self._pairs,
            self._basis,
            self._accelerations,
            self._drag,
        )
        return PreparedBatch(self._basis[:count], self._accelerations[:count], self._drag[:count])


@numba.njit(cache=True)
def _prepare_buffer_rows(
    buffer, finite, c4, dt, drag_parameters, horizon, pairs, basis, accelerations, drag
):
    """``_prepare_rows`` of a buffer's columns (one dispatch from Python instead of seven views)."""
    p, v, c = ROW_POSITION_START, ROW_VELOCITY_START, ROW_COMMAND_START
    return _prepare_rows(
        buffer[:, p : p + 3],
        buffer[:, v : v + 6],
        buffer[:, c : c + 3],
        buffer[:, c + 3 : c + 6],
        buffer[:, ROW_DIPOLE],
        buffer[:, ROW_STATE_VALID],
        buffer[:, ROW_COMMAND_VALID],
        finite,
        c4,
        dt,
        drag_parameters,
        horizon,
        pairs,
        basis,
        accelerations,
        drag,
    )


def data_from_buffer(buffer, dt: float, phasor_sources=None) -> IdentificationData:
    """The buffer's rows as IdentificationData (invalid rows included, masked); with
    ``phasor_sources`` (n, 3) the rows' phasor columns are the commands (superposition)."""
    buffer = np.asarray(buffer, dtype=float)
    phasors = None
    if phasor_sources is not None:
        packed = buffer[:, ROW_WIDTH:].reshape(len(buffer), -1, 6)
        phasors = packed[:, :, :3] + 1j * packed[:, :, 3:]
    return IdentificationData(
        buffer[:, ROW_POSITION],
        buffer[:, ROW_VELOCITY],
        buffer[:, ROW_SOURCE_POSITION],
        buffer[:, ROW_OMEGA_HAT],
        buffer[:, ROW_DIPOLE],
        buffer[:, ROW_STATE_VALID] > 0.5,
        dt,
        buffer[:, ROW_COMMAND_VALID] > 0.5,
        phasors,
        phasor_sources,
    )
