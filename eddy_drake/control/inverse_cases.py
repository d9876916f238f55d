"""Random states of the inverse problem (Eq. 17, wrench, and Eq. 18, inverse dynamics): the one
generator that the solver's tests and its benchmark both draw from.

A state is a source layout (the 4-source tank, or n = 2...6 equidistant sources at 0.1 m), an
object position (in the tank's plane, or in a 0.03 m ball), a copper or aluminium sphere of radius
0.01-0.03 m, a policy and a target, weighted least squares in Eq. 17/18's form.  The target is
either reachable (one source's wrench, Eqs. 1-16, for a random command), what two sources would
do together (rarely reachable by one), or random at the scale of the largest canonical magnitudes
(Eq. 1); the weights are the inverse squares of those scales, each moved by up to a decade.  Under
the inverse-dynamics policy the target is the acceleration M^-1 w (mass matrix Eq. 19, plus the
raft's in the tank), optionally with a full symmetric positive definite M.
"""

from __future__ import annotations

import math

import numpy as np

from eddy_drake.physics.objects import RAFT_MASS_MATRIX_DIAGONAL, sphere_mass_matrix_diagonal
from eddy_drake.physics.sources import equidistant_layout, tank_layout
from eddy_drake.physics.wrench_model import canonical_magnitudes, sphere_wrench

__all__ = [
    "KINDS",
    "LAYOUTS",
    "MATERIALS",
    "POLICIES",
    "random_case",
    "random_unit",
    "separated_best",
]

#: "tank" (4 sources, 3-DOF) or "eqN" (N equidistant sources, 6-DOF).
LAYOUTS = ("tank", "eq2", "eq3", "eq4", "eq5", "eq6")
POLICIES = ("wrench", "acceleration")
KINDS = ("reachable", "random", "pair")
#: (conductivity S/m, density kg/m^3): copper, aluminium.
MATERIALS = ((5.8e7, 8940.0), (2.5e7, 2700.0))


def random_unit(rng: np.random.Generator, count: int | None = None) -> np.ndarray:
    """A uniformly random unit vector (3,), or ``count`` of them (count, 3)."""
    if count is None:
        vector = rng.normal(size=3)
        return vector / np.linalg.norm(vector)
    vectors = rng.normal(size=(count, 3))
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


def random_case(
    rng: np.random.Generator,
    layout: str,
    *,
    max_dipole: float,
    coefficients: str,
    policy: str | None = None,
    kind: str | None = None,
    full_mass_probability: float = 0.0,
) -> dict:
    """A random state of ``layout`` (see ``LAYOUTS``) for dipoles up to ``max_dipole`` (A m^2) under
    Table 1's set ``coefficients``; ``policy`` and ``kind`` random unless given.

    ``full_mass_probability``: under the acceleration policy, the chance of a full symmetric
    positive definite mass matrix (products of inertia, coupling) instead of the diagonal one; at 0
    the generator draws nothing for it, so a stream without that option stays as it was.

    Returns a dict: ``source_positions`` (n, 3), ``object_position`` (3,), ``target`` (6,),
    ``weights`` (6,; tau_x, tau_y and f_z zero in the tank), ``radius``, ``conductivity``,
    ``mass_matrix`` (diagonal (6,) or full (6, 6) under the acceleration policy, else None),
    ``policy``, ``layout``, ``kind``.
    """
    if layout == "tank":
        positions = tank_layout().positions
        obj = np.array([*rng.uniform(-0.06, 0.06, 2), 0.0])
    else:
        positions = equidistant_layout(int(layout[2:]), 0.1).positions
        obj = random_unit(rng) * 0.03 * rng.uniform() ** (1 / 3)
    radius = rng.uniform(0.01, 0.03)
    conductivity, density = MATERIALS[rng.integers(len(MATERIALS))]
    magnitudes = canonical_magnitudes(
        max_dipole,
        np.linalg.norm(obj - positions, axis=1),
        radius,
        conductivity,
        coefficients=coefficients,
    )
    force_scale, torque_scale = magnitudes[:, [0, 2, 3]].max(), magnitudes[:, [1, 4]].max()
    policy = policy or POLICIES[rng.integers(len(POLICIES))]
    mass = sphere_mass_matrix_diagonal(radius, density)
    if layout == "tank":
        mass = mass + RAFT_MASS_MATRIX_DIAGONAL
    mass_matrix = mass
    if policy == "acceleration" and full_mass_probability > 0.0:
        if rng.uniform() < full_mass_probability:
            basis = np.linalg.qr(rng.normal(size=(6, 6)))[0]
            coupling = basis @ np.diag(rng.uniform(-1.0, 1.0, 6)) @ basis.T
            mass_matrix = np.diag(mass) + 0.2 * np.sqrt(np.outer(mass, mass)) * coupling
            mass_matrix = 0.5 * (mass_matrix + mass_matrix.T)
            if np.linalg.eigvalsh(mass_matrix).min() <= 0.0:
                mass_matrix = mass

    def commanded_wrench(source):
        return sphere_wrench(
            obj - positions[source],
            random_unit(rng),
            rng.uniform(0.0, max_dipole),
            radius,
            conductivity,
            coefficients=coefficients,
        )

    kind = kind or KINDS[rng.integers(len(KINDS))]
    if kind == "reachable":
        wrench = commanded_wrench(rng.integers(len(positions)))
    elif kind == "pair":
        first, second = rng.choice(len(positions), 2, replace=False)
        wrench = commanded_wrench(first) + commanded_wrench(second)
    else:
        scales = np.r_[np.full(3, force_scale), np.full(3, torque_scale)]
        wrench = rng.normal(size=6) * scales * 10 ** rng.uniform(-1.5, 0.5)
    weights = np.r_[np.full(3, force_scale**-2), np.full(3, torque_scale**-2)]
    weights = weights * 10 ** rng.uniform(-1.0, 1.0, 6)
    if layout == "tank":
        weights[[2, 3, 4]] = 0.0  # 3-DOF: fx, fy, tau_z only
    if policy == "acceleration":
        if np.ndim(mass_matrix) == 1:
            target = wrench / mass_matrix
        else:
            target = np.linalg.solve(mass_matrix, wrench)
        weights = (
            weights * np.r_[np.full(3, mass[:3].mean() ** 2), np.full(3, mass[3:].mean() ** 2)]
        )
    else:
        target = wrench
    return {
        "source_positions": positions,
        "object_position": obj,
        "target": target,
        "weights": weights,
        "radius": radius,
        "conductivity": conductivity,
        "mass_matrix": mass_matrix if policy == "acceleration" else None,
        "policy": policy,
        "layout": layout,
        "kind": kind,
    }


def separated_best(
    costs: np.ndarray, directions: np.ndarray, count: int, min_angle_rad: float = 0.3
) -> list[int]:
    """The indices of up to ``count`` lowest ``costs`` whose ``directions`` (G, 3; unit) are
    pairwise more than ``min_angle_rad`` apart, best first: the starts of a reference optimum over a
    dense grid of axes, one per basin rather than several in the same one."""
    chosen: list[int] = []
    for index in np.argsort(costs):
        if all(directions[index] @ directions[other] < math.cos(min_angle_rad) for other in chosen):
            chosen.append(int(index))
        if len(chosen) == count:
            break
    return chosen
