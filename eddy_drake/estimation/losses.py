"""The identification's losses with gradients and Gauss-Newton Hessians (Eqs. 20, 21, 25).

* Eq. 20, the acceleration (inverse-dynamics) loss
  ``L_a = sum_k || (v[k+1] - v[k]) / dt - M(lambda)^-1 (w(x[k], lambda, eta[k]) + drag(v[k])) ||_Q^2``,
  and Eq. 21, the wrench (forward-dynamics) loss
  ``L_w = sum_k || M(lambda) (v[k+1] - v[k]) / dt - w(x[k], lambda, eta[k]) - drag(v[k]) ||_Q^2``,
  with M(lambda) of Eq. 19, the drag of Eq. 24 (zero when the spec has none) and forward
  differences of the velocities.
* Eq. 25, the prior L_p = ||lambda_p - lambda||^2, added with a weight.

Every gradient and Hessian returned here is with respect to the scaled variables z
(``data.to_scaled``).  ``prepare_batch`` gathers the parameter-free arrays of a batch once
(``PreparedBatch``); every evaluation reuses them (see ``kernels`` for the factoring).

Superposed commands (§6): with every source's dipole phasor at once the model is the dipole-order
one (``superposition.DipoleOrderModel``, the model the superposition controller inverts), whose
wrench is w = G_k (Re a, Im a) with a(r, sigma) the sphere's polarizability and G_k the
parameter-free basis of ``superposition.polarizability_basis``: the same factoring, with two
magnitudes instead of five (``phasor_magnitudes``).  ``IdentificationData.phasors`` selects it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eddy_drake.common.validation import as_positive_array
from eddy_drake.estimation.data import (
    SIGMA_SCALE,
    IdentificationData,
    ModelSpec,
    from_scaled,
    to_scaled,
)
from eddy_drake.estimation.kernels import (
    _add_prior,
    _horizon_starts,
    _loss_derivatives,
    _loss_value,
    _mass_diagonal,
    _prepare_rows,
    _prior_value,
    _unit_loss,
    _unit_magnitudes_into,
    _unit_objective,
    _window_means,
)
from eddy_drake.physics.dynamics import drag_wrench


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
    if data.phasors is None:
        arrays = _batch_arrays(max(data.size - 1, 0))
        count = _prepare_rows(
            data.positions,
            data.velocities,
            data.source_positions,
            data.omega_hats,
            data.dipole_strengths,
            data.valid,
            data.command_valid,
            np.ones(data.size, dtype=bool),
            float(data.dt),
            _row_settings(spec),
            arrays,
        )
        return _filled_batch(arrays, count)
    horizon = int(spec.acceleration_horizon)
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


def _row_settings(spec: ModelSpec) -> tuple:
    """What ``kernels._prepare_rows`` takes from the spec: (Eq. 1's c4, ``_drag_parameters``, the
    acceleration horizon)."""
    c4 = np.ascontiguousarray(spec.table.c4, dtype=float)
    return c4, _drag_parameters(spec), int(spec.acceleration_horizon)


def _batch_arrays(count: int) -> tuple:
    """The arrays ``kernels._prepare_rows`` fills for up to ``count`` pairs: (pair indices
    (scratch), basis (count, 6, 5), accelerations and drag (count, 6))."""
    return (
        np.empty(count, dtype=np.int64),
        np.empty((count, 6, 5)),
        np.empty((count, 6)),
        np.empty((count, 6)),
    )


def _filled_batch(arrays: tuple, count: int) -> PreparedBatch:
    """The PreparedBatch of the first ``count`` rows of ``_batch_arrays``' arrays (views)."""
    _, basis, accelerations, drag = arrays
    return PreparedBatch(basis[:count], accelerations[:count], drag[:count])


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


def _prepare_phasor_pairs(data: IdentificationData, spec: ModelSpec, pairs) -> PreparedBatch:
    """One PreparedBatch row per usable pair of superposed commands (``pairs``: usable_pairs())."""
    from eddy_drake.physics.superposition import polarizability_basis

    basis = polarizability_basis(data.phasor_sources, data.positions[pairs], data.phasors[pairs])
    accelerations = (data.velocities[pairs + 1] - data.velocities[pairs]) / data.dt
    velocities = data.velocities[pairs]
    drag = np.zeros_like(velocities) if spec.drag is None else drag_wrench(velocities, spec.drag)
    return PreparedBatch(basis, accelerations, drag, superposed=True)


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


def _fit_inputs(batch: PreparedBatch, spec: ModelSpec, acceleration_loss: bool) -> tuple:
    """What the compiled losses take from a batch and its spec: (basis, accelerations, drag, the
    weights Q, Eq. 20 (True) or Eq. 21)."""
    return batch.basis, batch.accelerations, batch.drag, spec.weights, acceleration_loss


def _sphere_inputs(spec: ModelSpec) -> tuple:
    """What the compiled one-source model takes from the spec: (the added mass, the fixed density,
    ``data._unit_log_magnitude_rows``, the frequency)."""
    return spec.added_mass_diagonal, spec.density, spec._unit_rows, spec.frequency_hz


def _evaluate(z, batch: PreparedBatch, spec: ModelSpec, loss: str, derivatives: bool):
    """Eq. 20 or 21 summed over the batch: (value, gradient, Gauss-Newton Hessian) or value only."""
    n = len(z)
    if batch.count == 0:
        return (0.0, np.zeros(n), np.zeros((n, n))) if derivatives else 0.0
    fit = _fit_inputs(batch, spec, loss == "acceleration")
    gradient, hessian = np.empty(n), np.empty((n, n))
    if not batch.superposed:
        z = np.asarray(z, dtype=float)
        value = _unit_loss(z, fit, _sphere_inputs(spec), derivatives, gradient, hessian)
        return (value, gradient, hessian) if derivatives else value
    magnitudes, d_magnitudes = phasor_magnitudes(z, spec, derivatives=derivatives)
    if d_magnitudes is not None and d_magnitudes.shape[1] < n:  # the wrench ignores gamma
        d_magnitudes = np.pad(d_magnitudes, ((0, 0), (0, n - d_magnitudes.shape[1])))
    mass, d_mass = np.empty(6), np.empty((n, 6))
    _mass_diagonal(np.asarray(z, dtype=float), spec.added_mass_diagonal, spec.density, mass, d_mass)
    if not derivatives:
        return _loss_value(fit, magnitudes, mass)
    d_magnitudes = np.ascontiguousarray(d_magnitudes)
    value = _loss_derivatives(fit, magnitudes, d_magnitudes, mass, d_mass, gradient, hessian)
    return value, gradient, hessian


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
        _fit_inputs(batch, spec, spec.loss == "acceleration"),
        _sphere_inputs(spec),
        spec.scaled_prior_center,
        prior_weight,
        gradient,
        hessian,
        data_hessian,
    )
    return value, gradient, hessian, data_hessian
