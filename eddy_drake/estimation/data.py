"""What the identification observes and what it assumes (Sec. 4, §5.3-5.4, Eq. 19).

* ``IdentificationData``: K samples of observed motion and the commands that caused it; the pair
  (k, k+1) enters Eqs. 20-21 when both states and the command of sample k are usable.
* ``ModelSpec``: the object and the world the losses assume: Eq. 19 with the raft (§5.1),
  M(lambda) = M_added + M_sphere(r, gamma), gamma fixed (the paper uses copper's 8940 kg/m^3 even
  for aluminium); Eq. 1's frequency and Table 1 set; Eq. 24's drag; the weights Q; the loss
  (Eq. 20 or 21); the box of §5.4 and the centre of the prior (Eq. 25).
* The optimiser's variables z = (r, sigma * 1e-9) (§5.4), so both are O(0.01-0.1):
  ``to_scaled`` and ``from_scaled``.  Bounds (§5.4): r in [0.001, 0.1] m, sigma in [2e6, 8e7] S/m.

Beyond the paper (§6, identifiability): with ``ModelSpec.density_bounds`` set, the density gamma of
Eq. 19 is a third parameter, lambda = (r, sigma, gamma), z = (r, sigma * 1e-9, gamma * 1e-5), bounded
and with its own prior centre (``prior_density``) in Eq. 25.  The wrench does not depend on gamma,
only M(lambda) does.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numba
import numpy as np

from eddy_drake.common.layouts import FLAG_THRESHOLD
from eddy_drake.common.options import CoefficientSet, IdentificationLoss, choices
from eddy_drake.common.validation import as_finite_array, as_positive_array
from eddy_drake.physics import wrench_model
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ
from eddy_drake.physics.dynamics import DragCoefficients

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


LOSSES = choices(IdentificationLoss)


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
    frequency_hz: float = DEFAULT_FREQUENCY_HZ
    coefficients: CoefficientSet = "fea"
    added_mass_diagonal: np.ndarray = field(default_factory=lambda: np.zeros(6))
    drag: DragCoefficients | None = None
    weights: np.ndarray = field(default_factory=lambda: np.ones(6))
    loss: IdentificationLoss = "acceleration"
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
        good = valid[k] > FLAG_THRESHOLD
        for a in range(3):
            good = good and math.isfinite(positions[k, a])
        for a in range(6):
            good = good and math.isfinite(velocities[k, a])
        if k > 0 and previous_good and good:
            j = k - 1
            command_ok = (
                command_valid[j] > FLAG_THRESHOLD and finite_extra[j] and math.isfinite(dipoles[j])
            )
            for a in range(3):
                command_ok = (
                    command_ok and math.isfinite(sources[j, a]) and math.isfinite(axes[j, a])
                )
            if command_ok:
                out[count] = j
                count += 1
        previous_good = good
    return count


def _unit_log_magnitude_rows(table: wrench_model.CanonicalCoefficients) -> np.ndarray:
    """(6, 5) rows [ln c0, c1, c2, c3, c4, c5] of ``table`` for ``_unit_log_magnitudes_one``."""
    return np.ascontiguousarray(
        np.stack([np.log(table.c0), table.c1, table.c2, table.c3, table.c4, table.c5])
    )
