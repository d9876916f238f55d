"""How much a batch says about the parameters: the Gauss-Newton information of the loss (§6).

``information`` returns the Gauss-Newton information J^T W J of the loss (Eq. 20 or 21) over a batch
(half its Hessian), with its eigenvalues in relative units (d ln lambda), the measure of excitation
the estimator outputs; ``information_summary_into`` is its compiled summary for the estimator's
``information`` port, every period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from eddy_drake.common.validation import as_positive_array
from eddy_drake.estimation.data import _SCALES, ModelSpec, from_scaled, to_scaled
from eddy_drake.estimation.losses import _as_batch, _checked_scaled, _evaluate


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
