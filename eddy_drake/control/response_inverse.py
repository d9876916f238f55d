"""Eqs. 17-18 one source at a time on a known object's response (``controller.object_model: response``).

The sphere inverse (``eddy_drake.control.inverse``) inverts Eqs. 2-16, the wrench of one
equivalent sphere.  Here the model is the object's own FEM response at its estimated pose
(``eddy_drake.physics.response_wrench``): source i rotating about the unit axis w with strength m
gives the world wrench m^2 g_i(w), g_ik(w) = w^T Q_ik w + b_ik . w (``response_wrench``'s module
docstring derives Q and b from the diagonal block of the superposition forms H_k).  Eq. 17 / 18
picks the source, m in [0, m_max] and w minimising

    ||y - A m^2 g_i(w)||^2,   y = Q^1/2 w_des, A = Q^1/2   or   y = Q^1/2 a_des, A = Q^1/2 M^-1,

as in ``inverse``.  Scaled by s = m^2 / m_max^2 and |y| the cost is f(s, w) = |yhat - s G_i(w)|^2
with G_i = (m_max^2 / |y|) A g_i, still a quadratic in w, s* = clip(yhat . G / |G|^2, 0, 1) in
closed form for each axis, and a two-dimensional problem on the sphere per source is left: a
direction grid seeds it and Newton steps on the sphere polish it (``response_kernels``, compiled
with numba, its docstring has the derivatives).  ``psi`` and ``xi`` of Eq. 8 are read off the
winning axis, as the one-source driver takes them.

What the sphere inverse's model needs from the estimator (r, sigma, and Eq. 19's mass) the known
shape replaces: the forms come from the response, and the mass matrix for Eq. 18 is the caller's
(the known body's, ``scenario.build.known_mass_diagonal``).  ``KnownShapeInverse`` is one control
step on it, one source at a time (``solve``) or superposed (the same forms H_k given to
``superposition_inverse``, §6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from eddy_drake.control import superposition_inverse
from eddy_drake.control.direction_grid import (  # noqa: F401 (grid_features: re-exported)
    GRID,
    GRID_FEATURES,
    GRID_NEIGHBOURS,
    grid_features,
)
from eddy_drake.control.inverse import InverseModel, _axis_angles
from eddy_drake.control.superposition_inverse import _transform
from eddy_drake.physics import fem
from eddy_drake.physics.response_wrench import ResponseWrenchModel
from eddy_drake.physics.sources import OmnimagnetLimits

# The seeding grid lives in ``direction_grid`` (shared with ``superposition_inverse``).
_GRID, _GRID_FEATURES, _NEIGHBOURS = GRID, GRID_FEATURES, GRID_NEIGHBOURS


@dataclass(frozen=True)
class ResponseResult:
    """The one-source command of Eq. 17/18 on the known object's response.

    Attributes:
        source_index: the source to drive (index among all sources).
        dipole_strength: m, A m^2.  omega_hat: (3,) the rotation axis, world frame.
        psi, xi: omega_hat's angles (Eq. 8).
        cost: ||y - A w||^2.  target_cost: ||y||^2 (the cost of doing nothing).
        saturated: m at m_max.  wrench: (6,) the modelled world wrench, N and N m.
    """

    source_index: int
    dipole_strength: float
    omega_hat: np.ndarray
    psi: float
    xi: float
    cost: float
    target_cost: float
    saturated: bool
    wrench: np.ndarray


def _kernel():
    from eddy_drake.control import response_kernels  # numba: compiled (or loaded) on first use

    return response_kernels.solve


def scaled_forms(model: InverseModel, quadratic, linear, desired, mass_matrix=None):
    """(Q (k, 6, 3, 3), b (k, 6, 3), yhat (6,), |y|, A) of the scaled problem over the usable
    sources: G_j(w) = w^T Q_jk w + b_jk . w is (m_max^2 / |y|) A g_j(w)."""
    if (mass_matrix is None) != (model.policy == "wrench"):
        raise ValueError(
            "mass_matrix: the inverse-dynamics policy (Eq. 18) needs it, the wrench policy "
            "(Eq. 17) takes none"
        )
    quadratic = np.asarray(quadratic, dtype=float)
    linear = np.asarray(linear, dtype=float)
    count = model.source_count
    if quadratic.shape != (count, 6, 3, 3) or linear.shape != (count, 6, 3):
        raise ValueError(
            f"quadratic/linear: expected ({count}, 6, 3, 3) and ({count}, 6, 3), got "
            f"{quadratic.shape} and {linear.shape}"
        )
    desired = np.asarray(desired, dtype=float).reshape(6)
    transform = _transform(model.weights, mass_matrix)
    target = np.sqrt(model.weights) * desired
    target_norm = math.sqrt(float(target @ target))
    if model.active is not None:
        sources = np.flatnonzero(model.active)
        quadratic, linear = quadratic[sources], linear[sources]
    factor = model.max_dipole**2 / target_norm if target_norm > 0.0 else 0.0
    if transform.ndim == 1:  # a diagonal A: scale the wrench components (no matrix product)
        matrix = np.diag(transform)
        scale = (factor * transform)[:, None]
        scaled_quadratic = scale[:, :, None] * quadratic
        scaled_linear = scale * linear
    else:
        matrix = transform
        scaled_quadratic = factor * np.einsum("kl,jlab->jkab", matrix, quadratic)
        scaled_linear = factor * np.einsum("kl,jla->jka", matrix, linear)
    unit = target / target_norm if target_norm > 0.0 else target
    return (
        scaled_quadratic,  # contiguous: products of contiguous arrays
        scaled_linear,
        unit,
        target_norm,
        matrix,
    )


def dense_search_cost(scaled_quadratic, scaled_linear, unit_target, directions) -> float:
    """The least scaled cost over the unit axes ``directions`` (G, 3) of every source, s in closed
    form per axis (``scaled_forms``' arrays): a brute-force reference for the solver."""
    g = np.einsum("ga,jkab,gb->jgk", directions, scaled_quadratic, directions)
    g += np.einsum("jka,ga->jgk", scaled_linear, directions)
    p = g @ unit_target
    q = np.sum(g * g, axis=-1)
    s = np.clip(p / np.maximum(q, 1e-300), 0.0, 1.0)
    return float(np.min(1.0 - 2.0 * s * p + s * s * q))


def solve(model: InverseModel, quadratic, linear, desired, mass_matrix=None) -> ResponseResult:
    """Eq. 17 (``model.policy`` "wrench", ``desired`` a wrench) or Eq. 18 ("inverse_dynamics",
    ``desired`` an acceleration, ``mass_matrix`` (6,) or (6, 6)) on the forms g_i (unscaled, per
    A^2 m^4, world frame: ``response_wrench.rotating_forms``) of every source."""
    scaled_q, scaled_b, unit, target_norm, _ = scaled_forms(
        model, quadratic, linear, desired, mass_matrix
    )
    sources = (
        np.arange(model.source_count) if model.active is None else np.flatnonzero(model.active)
    )
    if target_norm == 0.0:
        position, s, relative_cost, axis = 0, 0.0, 1.0, np.array([0.0, 0.0, 1.0])
    else:
        position, s, relative_cost, axis = _kernel()(
            scaled_q, scaled_b, unit, _GRID, _GRID_FEATURES, _NEIGHBOURS
        )
    source = int(sources[position])
    dipole = model.max_dipole * math.sqrt(s)
    q, b = np.asarray(quadratic, dtype=float)[source], np.asarray(linear, dtype=float)[source]
    wrench = dipole**2 * ((q @ axis + b) @ axis)  # w^T Q_k w + b_k . w
    psi, xi = _axis_angles(axis)
    return ResponseResult(
        source_index=source,
        dipole_strength=dipole,
        omega_hat=np.array(axis),
        psi=psi,
        xi=xi,
        cost=float(relative_cost) * target_norm**2,
        target_cost=target_norm**2,
        saturated=s >= 1.0,
        wrench=wrench,
    )


class KnownShapeInverse:
    """One control step of Eq. 17/18 on a known shape's FEM response (the controller's core).

    Args:
        response: the shape's ``fem.Response`` at the drive frequency.
        model: the sources, weights, policy, m_max and usable sources (``inverse.InverseModel``;
            its Table 1 set, frequency, discrete and planar settings play no part here but the
            planar weights).
        limits: the hardware limits of the superposed command (``superposition_inverse``).
    """

    def __init__(
        self, response: fem.Response, model: InverseModel, limits: OmnimagnetLimits | None = None
    ):
        self.inverse_model = model
        # Single precision: the forms are stored so; the fit's products are the step's cost.
        self.wrench_model = ResponseWrenchModel(
            response, model.source_positions, single_precision=True
        )
        self.limits = limits if limits is not None else OmnimagnetLimits()

    def one_source(self, position, rotation, desired, mass_diagonal=None) -> ResponseResult:
        """The one-source command at the object's pose (``rotation``: world_R_body)."""
        quadratic, linear = self.wrench_model.rotating_forms(position, rotation)
        return solve(self.inverse_model, quadratic, linear, desired, mass_diagonal)

    def superposed(self, position, rotation, desired, mass_diagonal=None, power_weight=0.0):
        """Every source's phasor at once (``superposition_inverse.SuperpositionResult``), with the
        coil power term of weight ``power_weight`` (``superposition_inverse.prepare``; 0: none)."""
        return superposition_inverse.solve_forms(
            self.wrench_model.wrench_matrices(position, rotation),
            desired,
            self.inverse_model.weights,
            mass_matrix=mass_diagonal,
            limits=self.limits,
            active=self.inverse_model.active,
            power_weight=power_weight,
        )
