"""Eq. 22, batch identification: lambda* = argmin over the box of the loss (+ weighted Eq. 25).

Projected Gauss-Newton (Levenberg-Marquardt damped) with Armijo backtracking, in the scaled
variables z (§5.4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eddy_drake.estimation.data import ModelSpec, from_scaled
from eddy_drake.estimation.losses import _as_batch, _checked_scaled, _objective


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
