"""Eq. 23, the online update: one projected gradient step per control period (§5.4-5.5).

The step runs on a mini-batch of the latest k pairs, plain or with momentum (Qian 1999), its length
by backtracking (Armijo), projected onto the bounds of §5.4, optionally with the prior of Eq. 25.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from eddy_drake.common.options import IdentificationMethod, choices
from eddy_drake.common.validation import as_positive_array
from eddy_drake.estimation.data import ModelSpec, from_scaled, to_scaled
from eddy_drake.estimation.losses import _as_batch, _objective_terms

METHODS = choices(IdentificationMethod)


# The online line search stops once the predicted decrease falls below this fraction of the loss.
_NEGLIGIBLE_RELATIVE_DECREASE = 1e-12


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

    method: IdentificationMethod = "momentum"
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
