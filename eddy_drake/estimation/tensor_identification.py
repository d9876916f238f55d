"""Online identification of the anisotropic response and the mass (§6; Eqs. 20, 21, 23, 25).

The unknowns are x = (theta, mu): theta the body-frame response of ``physics.tensor_response``
(12 or 72 real numbers) and mu = (m, I_x, I_y, I_z) the object's mass and the diagonal of its
inertia, M(mu) = M_added + diag(m, m, m, I_x, I_y, I_z) (the raft's M_added known, as in Eq. 19).
The world wrench is w = G(x, command) theta, so Eq. 21's residual for an acceleration sample a

    r = M(mu) a - G theta - d(v) = A x - b,   A = [-G, diag(a) S],   b = d(v) - M_added a,

(S: mu -> the six diagonal entries, d the drag of Eq. 24) is linear in x jointly.  The rows are
weighted by Q / M_hat^2 with M_hat the prior's mass (``TensorSpec.nominal_mass``): Eq. 20's
acceleration units at the nominal mass (Q: ``scenario.build.identification_weights``, in
acceleration_scale units), while the residual stays linear in the mass.  A sample averages
``acceleration_horizon`` consecutive pairs as the sphere estimator does: a = (v[k+n] - v[k]) /
(n dt) against the mean of the n bases and drags (exact: each is linear in x).

What the data determine.  Without drag (b = 0, free flight) x and s x fit every sample alike: only
the ratio of response to mass, M^-1 theta, is identified, and the prior (Eq. 25) sets the scale.  In
the tank the drag is known, b != 0, and the scale is identified.  In the tank's plane the inertias
I_x, I_y are never excited (their accelerations are weighted 0) and stay at the prior.  And the
observed acceleration multiplies the unknown mass in Eq. 21: its noise (the tracker's finite
differences) is noise in a regressor, which biases the identified mass toward zero (errors in
variables).  So the mass is held at the prior by default (``TensorSpec.estimate_mass``): with mu
fixed the weighted residual (M_hat a - G theta - d) / M_hat is Eq. 20's, the noise is in the
target only, and theta is estimated without that bias.

The step (Eq. 23 for a quadratic loss).  With exponential forgetting lambda per sample the loss
after sample t is

    L_t(x) = sum_k lambda^(t-k) |A_k x - b_k|_W^2 + sum_i w_i ((x_i - x_p,i) / s_i)^2,

(the prior of Eq. 25 about x_p, not forgotten; s_i its scale: max |theta_p| for theta, mu_p for
mu, so 1 / sqrt(w_i) is a relative standard deviation; w_i the prior weight of theta's entries
and a separate one of the mass's).  L_t is quadratic, so the regularised
recursive least squares x_t = argmin L_t, from the accumulated J_t = sum lambda^(t-k) A^T W A and
h_t = sum lambda^(t-k) A^T W b, is the exact Gauss-Newton step: (J_t + w_p S^-2) x_t = h_t +
w_p S^-2 x_p (w_p S^-2 the diagonal of the w_i / s_i^2).  The mass is kept positive: an entry of mu below ``MASS_FLOOR`` of its prior is
held there and the rest solved again (the bound-constrained minimiser when one pass suffices).

Information (the excitation's trigger).  The same accumulation with lambda_b = 1 - 1 / batch_size
is the recent excitation; its eigenvalues in relative units (s_i x) restricted to the directions the
long memory has excited (the workspace's structurally unseen directions, e.g. I_x in the tank,
would keep the smallest eigenvalue at 0 for ever) are the ``information`` summary.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from eddy_drake.common.validation import as_finite_array
from eddy_drake.physics import tensor_response
from eddy_drake.physics.dynamics import DragCoefficients, drag_wrench

#: mu = (m, I_x, I_y, I_z).
MASS_SIZE = 4
#: S: mu -> the diagonal of the mass matrix.
_MASS_MAP = np.zeros((6, MASS_SIZE))
_MASS_MAP[0:3, 0] = 1.0
_MASS_MAP[3, 1] = _MASS_MAP[4, 2] = _MASS_MAP[5, 3] = 1.0
#: The smallest mass (and inertia) the estimate takes, relative to the prior's.
MASS_FLOOR = 0.05
#: Directions of the long-memory information below this fraction of its largest eigenvalue are
#: the unexcited ones the information summary leaves out.
EXCITED_FRACTION = 1e-9


def mass_diagonal(mass_parameters) -> np.ndarray:
    """(6,) diag(m, m, m, I_x, I_y, I_z) of mu (4,)."""
    return _MASS_MAP @ np.asarray(mass_parameters, dtype=float)


@dataclass(frozen=True)
class TensorSpec:
    """What the tensor identification assumes.

    Attributes:
        order: the response's order (``tensor_response.ORDERS``).
        prior_theta: theta_p (P,), the prior's centre and the start.
        prior_mass: mu_p (4,) = (m, I_x, I_y, I_z), the object alone (kg, kg m^2), > 0.
        added_mass_diagonal: (6,) the known extra mass (the raft).
        drag: Eq. 24's coefficients (the tank), or None.
        weights: Q (6,) of Eq. 20 (acceleration units).
        prior_weight: w_p on theta (module docstring); 0: no prior.
        mass_prior_weight: w_p on mu.
        estimate_mass: mu is identified; False holds it at the prior (then the loss is Eq. 20
            itself, module docstring).
        memory_samples: 1 / (1 - lambda), the forgetting's memory in samples.
        batch_size: the information summary's memory in samples.
        acceleration_horizon: pairs per sample (module docstring).
    """

    order: int
    prior_theta: np.ndarray
    prior_mass: np.ndarray
    added_mass_diagonal: np.ndarray = field(default_factory=lambda: np.zeros(6))
    drag: DragCoefficients | None = None
    weights: np.ndarray = field(default_factory=lambda: np.ones(6))
    prior_weight: float = 1.0
    mass_prior_weight: float = 100.0
    estimate_mass: bool = False
    memory_samples: float = 300.0
    batch_size: int = 25
    acceleration_horizon: int = 1

    def __post_init__(self):
        set_ = object.__setattr__
        count = tensor_response.parameter_count(self.order)
        theta = as_finite_array("prior_theta", self.prior_theta).reshape(-1)
        if theta.size != count:
            raise ValueError(f"prior_theta: expected {count} values (got {theta.size})")
        set_(self, "prior_theta", theta)
        mass = as_finite_array("prior_mass", self.prior_mass).reshape(-1)
        if mass.shape != (MASS_SIZE,) or np.any(mass <= 0.0):
            raise ValueError(f"prior_mass: expected 4 values > 0 (got {mass!r})")
        set_(self, "prior_mass", mass)
        added = as_finite_array("added_mass_diagonal", self.added_mass_diagonal).reshape(-1)
        if added.shape != (6,) or np.any(added < 0.0):
            raise ValueError(f"added_mass_diagonal: expected 6 values >= 0 (got {added!r})")
        set_(self, "added_mass_diagonal", added)
        weights = as_finite_array("weights", self.weights).reshape(-1)
        if weights.shape != (6,) or np.any(weights < 0.0) or not np.any(weights > 0.0):
            raise ValueError(f"weights: expected 6 values >= 0, not all 0 (got {weights!r})")
        set_(self, "weights", weights)
        for name in ("prior_weight", "mass_prior_weight"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: must be finite and >= 0 (got {value!r})")
        if not self.memory_samples >= 1.0:
            raise ValueError(f"memory_samples: must be >= 1 (got {self.memory_samples!r})")
        if int(self.batch_size) < 1 or int(self.acceleration_horizon) < 1:
            raise ValueError("batch_size, acceleration_horizon: must be >= 1")
        set_(self, "batch_size", int(self.batch_size))
        set_(self, "acceleration_horizon", int(self.acceleration_horizon))
        theta_scale = float(np.max(np.abs(theta))) if np.any(theta != 0.0) else 1.0
        set_(self, "_scales", np.concatenate([np.full(count, theta_scale), mass]))

    @property
    def theta_count(self) -> int:
        return self.prior_theta.size

    @property
    def unknown_count(self) -> int:
        return self.theta_count + MASS_SIZE

    @property
    def prior(self) -> np.ndarray:
        """x_p = (theta_p, mu_p)."""
        return np.concatenate([self.prior_theta, self.prior_mass])

    @property
    def scales(self) -> np.ndarray:
        """s (P + 4,): the relative units of the prior and the information."""
        return self._scales  # type: ignore[attr-defined]

    @property
    def nominal_mass(self) -> np.ndarray:
        """M_hat (6,): the prior's mass matrix diagonal with the added mass."""
        return self.added_mass_diagonal + mass_diagonal(self.prior_mass)

    @property
    def prior_diagonal(self) -> np.ndarray:
        """w_p / s_i^2 (P + 4,): the prior's weights (theta's, then the mass's)."""
        weights = np.full(self.unknown_count, float(self.prior_weight))
        weights[self.theta_count :] = self.mass_prior_weight
        return weights / self.scales**2

    @property
    def forgetting(self) -> float:
        return 1.0 - 1.0 / float(self.memory_samples)


def sample_rows(spec: TensorSpec, basis, drag, acceleration) -> tuple[np.ndarray, np.ndarray]:
    """(A (6, P + 4), b (6,)) of one sample (module docstring), unweighted.

    Args:
        basis: (6, P) the mean wrench basis G over the sample's pairs.
        drag: (6,) the mean drag over them (zeros without drag).
        acceleration: (6,) the sample's observed acceleration.
    """
    acceleration = np.asarray(acceleration, dtype=float)
    matrix = np.concatenate([-np.asarray(basis, dtype=float), acceleration[:, None] * _MASS_MAP], 1)
    return matrix, np.asarray(drag, dtype=float) - spec.added_mass_diagonal * acceleration


def row_weights(spec: TensorSpec) -> np.ndarray:
    """W (6,) = Q / M_hat^2: Eq. 20's weights on Eq. 21's residual at the nominal mass."""
    return spec.weights / spec.nominal_mass**2


def drag_of(spec: TensorSpec, velocity) -> np.ndarray:
    """Eq. 24's drag (6,) at the velocity, zeros without drag."""
    return np.zeros(6) if spec.drag is None else drag_wrench(np.asarray(velocity, float), spec.drag)


def accumulate(information, vector, matrix, target, weights, forgetting) -> None:
    """J <- lambda J + A^T W A, h <- lambda h + A^T W b, in place."""
    weighted = matrix * weights[:, None]
    information *= forgetting
    information += matrix.T @ weighted
    vector *= forgetting
    vector += weighted.T @ target


def solve(spec: TensorSpec, information, vector, previous) -> np.ndarray:
    """argmin L_t (module docstring) with every mass entry >= ``MASS_FLOOR`` x its prior (an
    active set: an entry below its floor is fixed there and the rest solved again);
    ``previous`` if the system is singular."""
    prior_diagonal = spec.prior_diagonal
    matrix = information + np.diag(prior_diagonal)
    right = vector + prior_diagonal * spec.prior
    scales = spec.scales  # equilibrated: the entries differ by orders of magnitude
    floor = np.concatenate([np.full(spec.theta_count, -np.inf), MASS_FLOOR * spec.prior_mass])
    fixed = np.zeros(spec.unknown_count, dtype=bool)
    solution = np.where(np.isfinite(floor), floor, 0.0)
    if not spec.estimate_mass:
        fixed[spec.theta_count :] = True
        solution[spec.theta_count :] = spec.prior_mass
    for _ in range(MASS_SIZE + 1):
        free = ~fixed
        reduced = (matrix[np.ix_(free, free)] * scales[free, None]) * scales[None, free]
        rhs = right[free] - matrix[np.ix_(free, fixed)] @ solution[fixed]
        try:
            solution[free] = scales[free] * np.linalg.solve(reduced, scales[free] * rhs)
        except np.linalg.LinAlgError:
            return np.asarray(previous, dtype=float).copy()
        below = free & (solution < floor)
        if not below.any():
            break
        solution[below] = floor[below]
        fixed |= below
    if not np.all(np.isfinite(solution)):
        return np.asarray(previous, dtype=float).copy()
    return solution


def information_summary(spec: TensorSpec, recent, memory) -> tuple[float, float, float]:
    """(smallest, largest, condition) of the recent information in relative units, on the
    directions the long memory has excited (module docstring); NaN before any data."""
    count = spec.unknown_count if spec.estimate_mass else spec.theta_count
    scales = spec.scales[:count]
    memory, recent = memory[:count, :count], recent[:count, :count]
    long = memory * scales[:, None] * scales[None, :]
    values, vectors = np.linalg.eigh(long)
    if not values[-1] > 0.0:
        return np.nan, np.nan, np.nan
    excited = vectors[:, values > EXCITED_FRACTION * values[-1]]
    short = excited.T @ (recent * scales[:, None] * scales[None, :]) @ excited
    eigenvalues = np.linalg.eigvalsh(short)
    smallest, largest = float(eigenvalues[0]), float(eigenvalues[-1])
    condition = largest / smallest if smallest > 0.0 else np.inf
    return smallest, largest, condition
